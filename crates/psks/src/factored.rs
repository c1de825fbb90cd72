//! The factored initial search: the closed-form energy of [`crate::energy`] per
//! template, searched over the view sphere instead of a rotation tensor.
//!
//! Roll is the phase of the complex inner product and scale cancels, so only
//! the view direction v is searched, and for a template with moments u, w, C a
//! view costs a few dozen flops.
//!
//! 1. The mean template (the average of all relative landmark sets, prepared
//!    once) is scored on the coarse view grid and its best view refined by
//!    Newton's method on the sphere ([`crate::view`]): v₁, close to the pose of
//!    every template because they share one head frame.
//! 2. Every template's u, w (2 × 68 × 3 multiply-adds, f32 over an f32 copy of the
//!    landmark sets; or, for a template whose expressions are
//!    identity-independent offsets, from the n + E − 1 sets of
//!    [`crate::prepared::Bulk::Additive`]) are scored at v₁ with its
//!    precomputed C (Kendall: through [`KendallView`]'s plane pairs, a dozen
//!    flops each), keeping the best as they come.
//! 3. The `refine_top` best are refined from v₁ in f64; the best refined view v₂
//!    re-scores all templates (u, w are view-independent, so this is cheap) and
//!    any new member of the top set is refined too.
//!
//! One search runs on the calling thread: its parts are too small to pay for
//! waking rayon's workers (measured: a single fit was 10–17 % faster and spent
//! no system time without them), and a batch is parallel over its faces.
//!
//! Every selection orders by (score descending, template index ascending), so
//! the result is deterministic.

use crate::energy::{K, KendallView, Moments, Source, linear_moments, score};
use crate::pose::Vec3;
use crate::prepared::{Bulk, Prepared};
use dlm::DlmVariant;

/// Newton iterations per refined view.
const REFINE_ITERATIONS: usize = 30;

/// A template with its best view and score.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Candidate {
    pub template: usize,
    pub view: Vec3,
    pub score: f64,
}

fn order(a: &Candidate, b: &Candidate) -> std::cmp::Ordering {
    b.score
        .total_cmp(&a.score)
        .then(a.template.cmp(&b.template))
}

#[inline]
fn dot68_f32(a: &[f32], b: &[f32]) -> f32 {
    let (a, b) = (&a[..K], &b[..K]);
    let mut acc = [0f32; 4];
    for (ca, cb) in a.chunks_exact(4).zip(b.chunks_exact(4)) {
        let (Ok(ca), Ok(cb)) = (<&[f32; 4]>::try_from(ca), <&[f32; 4]>::try_from(cb)) else {
            continue;
        };
        for l in 0..4 {
            acc[l] += ca[l] * cb[l];
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// `[u_x, u_y, u_z, w_x, w_y, w_z]` as the vectors u, w.
fn vectors(x: &[f32; 6]) -> (Vec3, Vec3) {
    let x = x.map(f64::from);
    (Vec3::new(x[0], x[1], x[2]), Vec3::new(x[3], x[4], x[5]))
}

/// Every template's u, w for one source. Only these are per template (n and
/// C are prepared): kept small, in f32 for the direct sets, so no large
/// buffer is touched for the first time on every fit.
enum Linear {
    /// Per template `t`.
    Direct(Vec<[f32; 6]>),
    /// `u_{i,e} = u(X'_{i,0}) + u(D_e)`, likewise w.
    Additive {
        neutral: Vec<(Vec3, Vec3)>,
        offsets: Vec<(Vec3, Vec3)>,
    },
}

impl Linear {
    /// `f(t, u_t, w_t)` for every template, in template order.
    fn each(&self, mut f: impl FnMut(usize, Vec3, Vec3)) {
        match self {
            Self::Direct(d) => {
                for (t, x) in d.iter().enumerate() {
                    let (u, w) = vectors(x);
                    f(t, u, w);
                }
            }
            Self::Additive { neutral, offsets } => {
                for (i, (u0, w0)) in neutral.iter().enumerate() {
                    for (e, (u, w)) in offsets.iter().enumerate() {
                        f(i * offsets.len() + e, u0 + u, w0 + w);
                    }
                }
            }
        }
    }

    /// `f(t, (p, q)_t)` for every template, in template order: the plane pair
    /// of [`KendallView`], which is linear in (u, w), so additive sets add
    /// their identity's and expression's pairs.
    fn each_plane(&self, kv: &KendallView, mut f: impl FnMut(usize, [f64; 2])) {
        match self {
            Self::Direct(_) => self.each(|t, u, w| f(t, kv.plane(u, w))),
            Self::Additive { neutral, offsets } => {
                let planes: Vec<[f64; 2]> = offsets.iter().map(|(u, w)| kv.plane(*u, *w)).collect();
                for (i, (u0, w0)) in neutral.iter().enumerate() {
                    let a = kv.plane(*u0, *w0);
                    for (e, b) in planes.iter().enumerate() {
                        f(i * planes.len() + e, [a[0] + b[0], a[1] + b[1]]);
                    }
                }
            }
        }
    }
}

/// The `k` best (score, template) pairs offered, in `order`'s order (score
/// descending, template ascending), kept as they arrive: most offers are
/// turned away by one comparison with the worst kept.
struct Best {
    k: usize,
    kept: Vec<(f64, usize)>,
}

impl Best {
    fn new(k: usize) -> Self {
        Self {
            k,
            kept: Vec::with_capacity(k + 1),
        }
    }

    fn by(a: &(f64, usize), b: &(f64, usize)) -> std::cmp::Ordering {
        b.0.total_cmp(&a.0).then(a.1.cmp(&b.1))
    }

    #[inline]
    fn offer(&mut self, score: f64, template: usize) {
        let x = (score, template);
        if self.kept.len() == self.k {
            match self.kept.last() {
                Some(worst) if Self::by(&x, worst).is_lt() => {
                    self.kept.pop();
                }
                _ => return,
            }
        }
        let at = self.kept.partition_point(|y| Self::by(y, &x).is_lt());
        self.kept.insert(at, x);
    }

    /// The score an offer must exceed to be kept (−∞ until `k` are kept):
    /// offers arrive in ascending template order, so a tie is not kept.
    #[inline]
    fn floor(&self) -> f64 {
        match self.kept.last() {
            Some(worst) if self.kept.len() == self.k => worst.0,
            _ => f64::NEG_INFINITY,
        }
    }

    /// The kept templates, best first.
    fn templates(self) -> Vec<usize> {
        self.kept.into_iter().map(|(_, t)| t).collect()
    }
}

/// The best template and view for a source DLM.
pub(crate) fn search(p: &Prepared, source: &Source, views: &[Vec3], top: usize) -> Candidate {
    let variant = source.variant;
    let top = top.max(1);
    let refine = |m: &Moments, v0: Vec3| {
        crate::view::refine(|v| score(variant, m, v), v0, REFINE_ITERATIONS)
    };

    // 1. The mean template on the coarse grid, refined.
    let mean = {
        let (u, w, n) = linear_moments(source, &p.mean);
        Moments {
            u,
            w,
            n,
            c: p.mean_gram,
        }
    };
    let start = views
        .iter()
        .fold((views[0], f64::NEG_INFINITY), |b, &v| {
            let s = score(variant, &mean, v);
            if s > b.1 { (v, s) } else { b }
        })
        .0;
    let v1 = refine(&mean, start).0;

    // 2. Every template's linear moments (f32), scored at v1.
    let (a32, b32): (Vec<f32>, Vec<f32>) = source
        .a
        .iter()
        .zip(&source.b)
        .map(|(&a, &b)| (a as f32, b as f32))
        .unzip();
    // u and w of one landmark set, `[u_x, u_y, u_z, w_x, w_y, w_z]`.
    let uw32 = |x: &[f32; 3 * K]| -> [f32; 6] {
        let col = |c: usize| &x[c * K..(c + 1) * K];
        [
            dot68_f32(&a32, col(0)),
            dot68_f32(&a32, col(1)),
            dot68_f32(&a32, col(2)),
            dot68_f32(&b32, col(0)),
            dot68_f32(&b32, col(1)),
            dot68_f32(&b32, col(2)),
        ]
    };
    let linear = match &p.bulk {
        Bulk::Direct(rel32) => Linear::Direct(rel32.iter().map(uw32).collect()),
        // u_{i,e} = u(X'_{i,0}) + u(D_e), likewise w.
        Bulk::Additive { neutral, offsets } => Linear::Additive {
            neutral: neutral.iter().map(|x| vectors(&uw32(x))).collect(),
            offsets: offsets.iter().map(|x| vectors(&uw32(x))).collect(),
        },
    };
    let top_at = |v: Vec3| -> Vec<usize> {
        let mut best = Best::new(top.min(p.nose.len()));
        match variant {
            DlmVariant::Kendall => {
                let kv = KendallView::new(v);
                linear.each_plane(&kv, |t, pq| {
                    if let Some(s) = kv.score_above(pq, &p.gram[t], best.floor()) {
                        best.offer(s, t);
                    }
                });
            }
            DlmVariant::Paper => linear.each(|t, u, w| {
                let m = Moments {
                    u,
                    w,
                    n: p.nose[t],
                    c: p.gram[t],
                };
                best.offer(score(variant, &m, v), t);
            }),
        }
        best.templates()
    };
    // 3. Exact (f64) moments and Newton refinement of the best few.
    let refine_set = |set: &[usize], v0: Vec3| -> Vec<Candidate> {
        set.iter()
            .map(|&t| {
                let (u, w, n) = linear_moments(source, &p.rel[t]);
                let m = Moments {
                    u,
                    w,
                    n,
                    c: p.gram[t],
                };
                let (v, s) = refine(&m, v0);
                Candidate {
                    template: t,
                    view: v,
                    score: s,
                }
            })
            .collect()
    };
    let first_set = top_at(v1);
    let mut refined = refine_set(&first_set, v1);
    refined.sort_by(order);
    let v2 = refined[0].view;
    let fresh: Vec<usize> = top_at(v2)
        .into_iter()
        .filter(|t| !first_set.contains(t))
        .collect();
    if !fresh.is_empty() {
        refined.extend(refine_set(&fresh, v2));
        refined.sort_by(order);
    }
    refined[0]
}

#[cfg(test)]
mod tests {
    use super::{Best, search};
    use crate::energy::{K, Source};
    use crate::pose::{head_matrix, view_of_head};
    use crate::prepared::{Bulk, Prepared};
    use dlm::DlmVariant;
    use template::TemplateDb;
    use template::synthetic::{SyntheticSpec, generate};

    /// `db` with every identity wearing identity 0's expression offsets:
    /// `V_{i,e} = V_{i,0} + (V_{0,e} − V_{0,0})`.
    fn additive(db: &TemplateDb) -> TemplateDb {
        let (n, ne) = (db.identity_count(), db.expression_count());
        let mut positions = Vec::new();
        for i in 0..n {
            for e in 0..ne {
                let (vi, ve, v0) = (db.vertices(i, 0), db.vertices(0, e), db.vertices(0, 0));
                positions.extend(
                    vi.iter()
                        .zip(ve)
                        .zip(v0)
                        .map(|((a, b), c)| [0, 1, 2].map(|k| a[k] + (b[k] - c[k]))),
                );
            }
        }
        TemplateDb::from_parts(
            db.name().to_owned(),
            db.source().to_owned(),
            db.identity_names().to_vec(),
            db.expression_names().to_vec(),
            db.triangles().to_vec(),
            db.uvs().map(<[_]>::to_vec),
            db.vertex_count(),
            positions,
            *db.landmark_vertices(),
        )
        .expect("the same layout as a valid database")
    }

    fn views() -> Vec<crate::pose::Vec3> {
        (-4..=4)
            .flat_map(|y| {
                (-2..=2).map(move |p| {
                    let (y, p) = (
                        f64::from(y) * 15f64.to_radians(),
                        f64::from(p) * 15f64.to_radians(),
                    );
                    view_of_head(&head_matrix(y, p, 0.0))
                })
            })
            .collect()
    }

    /// A template's landmarks seen at yaw 20°, pitch −10°, roll 5°, as pixels.
    fn source(db: &TemplateDb, variant: DlmVariant, i: usize, e: usize) -> Source {
        let r = head_matrix(20f64.to_radians(), (-10f64).to_radians(), 5f64.to_radians());
        let x = db.landmarks(i, e);
        let mut points = [[0.0; 2]; K];
        for (p, q) in points.iter_mut().zip(x) {
            let v = r * crate::pose::Vec3::from(*q);
            *p = [400.0 + 900.0 * v[0], 300.0 - 900.0 * v[1]];
        }
        Source::try_new(&points, variant).expect("a face")
    }

    proptest::proptest! {
        /// The running top-k keeps what sorting everything and truncating keeps,
        /// ties (to the template order) included, and its floor turns away
        /// only what it would not keep.
        #[test]
        fn the_running_best_is_the_sorted_prefix(
            scores in proptest::collection::vec(0u8..6, 0..60), k in 1usize..10,
        ) {
            let mut best = Best::new(k);
            for (t, &s) in scores.iter().enumerate() {
                // What the floor turns away, an offer would not keep.
                let (floor, before) = (best.floor(), best.kept.clone());
                best.offer(f64::from(s), t);
                if f64::from(s) <= floor {
                    proptest::prop_assert_eq!(&best.kept, &before);
                }
            }
            let mut all: Vec<(f64, usize)> =
                scores.iter().enumerate().map(|(t, &s)| (f64::from(s), t)).collect();
            all.sort_by(Best::by);
            all.truncate(k);
            proptest::prop_assert_eq!(best.templates(), all.into_iter().map(|(_, t)| t).collect::<Vec<_>>());
        }
    }

    #[test]
    fn identity_independent_expressions_are_scored_from_the_additive_sets() {
        let base = generate(&SyntheticSpec::new(12, 6, 3).with_vertices(300));
        let db = additive(&base);
        for variant in [DlmVariant::Kendall, DlmVariant::Paper] {
            let p = Prepared::try_new(&db, variant).expect("prepared");
            let Bulk::Additive { neutral, offsets } = &p.bulk else {
                panic!("{variant:?}: identity-independent offsets kept the direct sets");
            };
            assert_eq!((neutral.len(), offsets.len()), (12, 6));
            let scale = p.rel.iter().flatten().fold(0.0f64, |m, c| m.max(c.abs()));
            for (t, rel) in p.rel.iter().enumerate() {
                let (i, e) = (t / 6, t % 6);
                for (k, x) in rel.iter().enumerate() {
                    let y = f64::from(neutral[i][k]) + f64::from(offsets[e][k]);
                    assert!(
                        (x - y).abs() <= 1e-6 * scale,
                        "{variant:?} ({i}, {e})[{k}]: {x} vs {y}"
                    );
                }
            }
            // The search finds what it finds from every template's own sets.
            let direct = Prepared {
                bulk: Bulk::Direct(p.rel.iter().map(|x| x.map(|c| c as f32)).collect()),
                ..p.clone()
            };
            for (i, e) in [(3, 2), (7, 5), (0, 0)] {
                let s = source(&db, variant, i, e);
                let (a, b) = (
                    search(&p, &s, &views(), 4),
                    search(&direct, &s, &views(), 4),
                );
                assert_eq!(a.template, b.template, "{variant:?} ({i}, {e})");
                assert!(
                    (a.score - b.score).abs() <= 1e-12,
                    "{variant:?}: {a:?} vs {b:?}"
                );
            }
        }
    }

    #[test]
    fn identity_dependent_expressions_keep_every_templates_sets() {
        let base = generate(&SyntheticSpec::new(12, 6, 3).with_vertices(300));
        // One identity's expression moved by 1e-4 of the face: no longer additive.
        let mut positions = additive(&base).positions().to_vec();
        let at = (5 * 6 + 4) * base.vertex_count() + base.landmark_vertices()[48] as usize;
        positions[at][0] += 1e-4 * 0.2;
        let db = TemplateDb::from_parts(
            base.name().to_owned(),
            base.source().to_owned(),
            base.identity_names().to_vec(),
            base.expression_names().to_vec(),
            base.triangles().to_vec(),
            None,
            base.vertex_count(),
            positions,
            *base.landmark_vertices(),
        )
        .expect("valid");
        let p = Prepared::try_new(&db, DlmVariant::Kendall).expect("prepared");
        let Bulk::Direct(rel32) = &p.bulk else {
            panic!("a moved landmark was averaged away");
        };
        assert_eq!(rel32.len(), 72);
        for (x, y) in rel32.iter().zip(&p.rel) {
            assert_eq!(*x, y.map(|c| c as f32));
        }
    }
}
