//! The 150 identities: seeded samples of MakeHuman's identity targets.
//!
//! Identity 0 is MakeHuman's average human: the three race targets at 1/3
//! each, gender 0.5 (female and male halves), young, average muscle and
//! weight. Identity `i ≥ 1` draws, from a [`SplitMix64`] stream seeded with
//! `SEED + i`, in this order:
//!
//! - the macro model: gender `g ~ U(0,1)` (female `1 − g`, male `g`), age
//!   `t ~ U(0, 0.5)` between young (`1 − t`) and old (`t`), body weight
//!   `w ~ U(−0.5, 0.5)` (towards max or min weight by `|w|`), race shares a
//!   flat Dirichlet (normalised `−ln u`). Target weights are the products,
//!   as in MakeHuman: `race · gender · age` for `{race}-{gender}-{age}` and
//!   `gender · age · |w|` for `universal-{gender}-{age}-averagemuscle-{min|max}weight`;
//! - every opposite pair of a local target (`…-decr`/`…-incr`, `down`/`up`,
//!   `in`/`out`, `backward`/`forward`, `compress`/`uncompress`,
//!   `concave`/`convex`) one triangular `s ∈ (−A, A)`, `A` = [`PAIR_AMPLITUDE`],
//!   applied to the `incr` side when `s > 0` and the `decr` side at `−s`
//!   otherwise; left (`l-`) and right (`r-`) targets share their draw, so
//!   faces are mirror-symmetric;
//! - per family, one of its unpaired shape targets (`head-oval`, `chin-triangle`,
//!   `ear-shape-round`, …) at a weight `U(0, `[`SINGLE_MAX`]`)`.
//!
//! The families are the folders [`FAMILIES`] of `anny/data/mpfb2/targets/`,
//! less [`EXCLUDED`]: sideways shifts of the nose, mouth and head break the
//! face's mirror symmetry (which the landmark scheme and kfm's checks rely
//! on), and translating the whole head is undone by centring each identity.

/// Base seed of the identity streams.
pub const SEED: u64 = 0x6b66_6d5f_616e_6e79;
/// Number of identities.
pub const IDENTITIES: usize = 150;
/// Folders of local identity targets.
pub const FAMILIES: [&str; 9] = [
    "head", "nose", "mouth", "eyes", "eyebrows", "chin", "cheek", "forehead", "ears",
];
/// Largest weight of an opposite pair.
pub const PAIR_AMPLITUDE: f64 = 0.5;
/// Largest weight of a family's unpaired shape target.
pub const SINGLE_MAX: f64 = 0.6;
/// Largest share of "old" in the age blend.
pub const OLD_MAX: f64 = 0.5;
/// Largest body-weight deviation.
pub const WEIGHT_MAX: f64 = 0.5;
/// The race targets of the macro model.
pub const RACES: [&str; 3] = ["african", "asian", "caucasian"];
/// Local targets left out (entry-name prefixes under `targets/`).
pub const EXCLUDED: [&str; 5] = [
    "head/head-trans-",
    "mouth/mouth-trans-in",
    "mouth/mouth-trans-out",
    "nose/nose-trans-in",
    "nose/nose-trans-out",
];
use crate::rng::SplitMix64;

const OPPOSITES: [(&str, &str); 6] = [
    ("decr", "incr"),
    ("down", "up"),
    ("in", "out"),
    ("backward", "forward"),
    ("compress", "uncompress"),
    ("concave", "convex"),
];
const GENDERS: [&str; 2] = ["female", "male"];
const AGES: [&str; 2] = ["young", "old"];

/// The macro-model target entries (under `targets/`), in a fixed order.
#[must_use]
pub fn macro_targets() -> Vec<String> {
    let mut v = Vec::new();
    for r in RACES {
        for g in GENDERS {
            for a in AGES {
                v.push(format!("macrodetails/{r}-{g}-{a}.target.gz"));
            }
        }
    }
    for g in GENDERS {
        for a in AGES {
            for w in ["minweight", "maxweight"] {
                v.push(format!(
                    "macrodetails/universal-{g}-{a}-averagemuscle-{w}.target.gz"
                ));
            }
        }
    }
    v
}

/// The macro parameters of one identity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Macro {
    /// Share of each of [`RACES`] (sum 1).
    pub race: [f64; 3],
    /// 0 female … 1 male.
    pub gender: f64,
    /// 0 young … 1 old.
    pub old: f64,
    /// −1 min weight … 0 average … 1 max weight.
    pub weight: f64,
}

impl Macro {
    /// MakeHuman's default human.
    pub const AVERAGE: Self = Self {
        race: [1.0 / 3.0; 3],
        gender: 0.5,
        old: 0.0,
        weight: 0.0,
    };

    /// Weights of [`macro_targets`], same order.
    #[must_use]
    pub fn weights(&self) -> Vec<f64> {
        let g = [1.0 - self.gender, self.gender];
        let a = [1.0 - self.old, self.old];
        let mut v = Vec::with_capacity(20);
        for r in self.race {
            for gw in g {
                for aw in a {
                    v.push(r * gw * aw);
                }
            }
        }
        let (lo, hi) = if self.weight < 0.0 {
            (-self.weight, 0.0)
        } else {
            (0.0, self.weight)
        };
        for gw in g {
            for aw in a {
                v.extend([gw * aw * lo, gw * aw * hi]);
            }
        }
        v
    }
}

/// How the local targets are sampled: built from their entry names by [`plan`].
#[derive(Debug, Clone, Default)]
pub struct Plan {
    /// `(negative targets, positive targets)`: indices into the name list; the
    /// left and right versions share one draw.
    pub pairs: Vec<(Vec<usize>, Vec<usize>)>,
    /// Per family, its alternatives, each a list of target indices (l and r).
    pub singles: Vec<Vec<Vec<usize>>>,
}

/// Groups local target entries (`family/stem.target.gz`) into opposite pairs
/// and per-family alternatives. `names` must be sorted (the draw order
/// follows it).
#[must_use]
pub fn plan(names: &[String]) -> Plan {
    use std::collections::BTreeMap;
    let stem = |n: &str| -> (String, String) {
        let (family, file) = n.split_once('/').unwrap_or(("", n));
        let file = file.strip_suffix(".target.gz").unwrap_or(file);
        (family.to_string(), file.to_string())
    };
    // side-free key: "l-eye-bag-decr" and "r-eye-bag-decr" → "eye-bag-decr"
    let unsided = |s: &str| {
        s.strip_prefix("l-")
            .or_else(|| s.strip_prefix("r-"))
            .unwrap_or(s)
            .to_string()
    };
    let mut by_key: BTreeMap<(String, String), Vec<usize>> = BTreeMap::new();
    for (k, n) in names.iter().enumerate() {
        let (family, file) = stem(n);
        by_key.entry((family, unsided(&file))).or_default().push(k);
    }
    let mut out = Plan::default();
    let mut singles: BTreeMap<String, Vec<Vec<usize>>> = BTreeMap::new();
    for ((family, key), targets) in &by_key {
        let (base, suffix) = key.rsplit_once('-').unwrap_or(("", key));
        let partner = |s: &str| by_key.get(&(family.clone(), format!("{base}-{s}")));
        if let Some(pos) = OPPOSITES
            .iter()
            .find(|o| o.0 == suffix)
            .and_then(|o| partner(o.1))
        {
            out.pairs.push((targets.clone(), pos.clone()));
        } else if OPPOSITES
            .iter()
            .any(|o| o.1 == suffix && partner(o.0).is_some())
        {
            // the positive half of a pair already taken
        } else {
            singles
                .entry(family.clone())
                .or_default()
                .push(targets.clone());
        }
    }
    out.singles = singles.into_values().collect();
    out
}

/// The macro parameters and the local target weights (`(index, weight)`) of
/// identity `i` (identity 0: [`Macro::AVERAGE`], no local targets).
#[must_use]
pub fn sample(plan: &Plan, i: usize) -> (Macro, Vec<(usize, f64)>) {
    if i == 0 {
        return (Macro::AVERAGE, Vec::new());
    }
    let mut rng = SplitMix64::new(SEED.wrapping_add(i as u64));
    let gender = rng.uniform();
    let old = OLD_MAX * rng.uniform();
    let weight = WEIGHT_MAX * (2.0 * rng.uniform() - 1.0);
    // 1 − u ∈ (0, 1], so the logarithm is finite
    let mut race = [0.0; 3].map(|_: f64| -(1.0 - rng.uniform()).ln());
    let sum: f64 = race.iter().sum();
    race = race.map(|r| if sum > 0.0 { r / sum } else { 1.0 / 3.0 });
    let mut local = Vec::new();
    for (neg, pos) in &plan.pairs {
        let s = PAIR_AMPLITUDE * (rng.uniform() + rng.uniform() - 1.0);
        let (side, w) = if s > 0.0 { (pos, s) } else { (neg, -s) };
        local.extend(side.iter().map(|&t| (t, w)));
    }
    for family in &plan.singles {
        #[allow(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            clippy::cast_precision_loss
        )]
        let k = ((rng.uniform() * family.len() as f64) as usize).min(family.len() - 1);
        let w = SINGLE_MAX * rng.uniform();
        local.extend(family[k].iter().map(|&t| (t, w)));
    }
    (
        Macro {
            race,
            gender,
            old,
            weight,
        },
        local,
    )
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn names() -> Vec<String> {
        let mut v: Vec<String> = [
            "ears/l-ear-lobe-decr",
            "ears/l-ear-lobe-incr",
            "ears/r-ear-lobe-decr",
            "ears/r-ear-lobe-incr",
            "ears/l-ear-shape-round",
            "ears/r-ear-shape-round",
            "ears/l-ear-shape-square",
            "ears/r-ear-shape-square",
            "nose/nose-trans-down",
            "nose/nose-trans-up",
            "chin/chin-triangle",
        ]
        .iter()
        .map(|s| format!("{s}.target.gz"))
        .collect();
        v.sort();
        v
    }

    #[test]
    fn plan_pairs_opposites_and_shares_sides() {
        let n = names();
        let p = plan(&n);
        assert_eq!(p.pairs.len(), 2);
        for (neg, pos) in &p.pairs {
            assert!(
                neg.iter().all(
                    |&k| n[k].ends_with("-decr.target.gz") || n[k].ends_with("-down.target.gz")
                )
            );
            assert!(
                pos.iter()
                    .all(|&k| n[k].ends_with("-incr.target.gz") || n[k].ends_with("-up.target.gz"))
            );
        }
        let lobe = p
            .pairs
            .iter()
            .find(|(neg, _)| n[neg[0]].contains("lobe"))
            .unwrap();
        assert_eq!((lobe.0.len(), lobe.1.len()), (2, 2));
        // ears: two alternatives of two sides each; chin: one
        let mut sizes: Vec<usize> = p.singles.iter().map(Vec::len).collect();
        sizes.sort_unstable();
        assert_eq!(sizes, vec![1, 2]);
    }

    #[test]
    fn average_macro_is_makehumans_default() {
        let w = Macro::AVERAGE.weights();
        assert_eq!(w.len(), macro_targets().len());
        // race·gender·young = 1/3·1/2 for the six young race targets, 0 elsewhere
        let names = macro_targets();
        for (n, w) in names.iter().zip(&w) {
            let expect = if n.ends_with("-young.target.gz") && !n.contains("universal") {
                1.0 / 6.0
            } else {
                0.0
            };
            assert!((w - expect).abs() < 1e-12, "{n}: {w}");
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]
        #[test]
        fn samples_are_moderate_and_deterministic(i in 1usize..10_000) {
            let p = plan(&names());
            let (m, local) = sample(&p, i);
            prop_assert_eq!(sample(&p, i), (m, local.clone()));
            prop_assert!((m.race.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            prop_assert!(m.race.iter().all(|&r| (0.0..=1.0).contains(&r)));
            prop_assert!((0.0..=1.0).contains(&m.gender) && (0.0..=OLD_MAX).contains(&m.old));
            prop_assert!(m.weight.abs() <= WEIGHT_MAX);
            prop_assert!(local.iter().all(|&(_, w)| (0.0..=SINGLE_MAX.max(PAIR_AMPLITUDE)).contains(&w)));
            // left and right of a pair always carry the same weight
            let lobe: Vec<f64> = local.iter().filter(|(k, _)| names()[*k].contains("lobe")).map(|x| x.1).collect();
            prop_assert_eq!(lobe.len(), 2);
            prop_assert_eq!(lobe[0], lobe[1]);
            let mw: f64 = m.weights().iter().sum();
            prop_assert!((mw - 1.0 - m.weight.abs()).abs() < 1e-9);
        }

        #[test]
        fn uniform_is_in_unit_interval(seed in any::<u64>()) {
            let mut r = SplitMix64::new(seed);
            for _ in 0..64 {
                let u = r.uniform();
                prop_assert!((0.0..1.0).contains(&u));
            }
        }
    }

    #[test]
    fn splitmix_reference_values() {
        // First outputs for seed 1234567 of the reference C implementation.
        let mut r = SplitMix64::new(1_234_567);
        assert_eq!(r.next_u64(), 6_457_827_717_110_365_317);
        assert_eq!(r.next_u64(), 3_203_168_211_198_807_973);
    }
}
