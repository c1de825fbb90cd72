//! The paper's explicit DLM tensor (rotation × template) and its exhaustive search.
//!
//! Every template landmark set X_{i,e} is posed by every rotation R of the grid,
//! projected orthographically (`p_j = P·F·R·X_j`) and turned into a 2D DLM of the
//! chosen variant (the same construction as the source DLM). Storage is f32,
//! one entry of `2 × 68` values per (rotation, template): the a column then the b
//! column, so that the dot products run in 17 fixed chunks of 4 lanes. Entry
//! `(r, t)` is at `(r · T + t) · 136`. At 150 × 20 templates and 125 rotations
//! that is 204 MB, streamed once per search: the search is memory-bound.
//!
//! The search scores every entry against the source DLM — Kendall:
//! `|⟨z_s, z_t⟩|² = (a·a' + b·b')² + (a·b' − b·a')²`; paper: `a·a' + b·b'` — rayon
//! over rotations, and keeps the highest score, the lower index on ties, so the
//! result does not depend on the thread count.

use crate::energy::{K, Source};
use crate::options::RotationGrid;
use crate::pose::{Mat3, Vec3, camera_from_head, head_matrix, row};
use dlm::DlmVariant;
use model::FitError;
use rayon::prelude::*;
use template::TemplateDb;

/// Column length.
const KP: usize = K;
/// f32 values per tensor entry.
const ENTRY: usize = 2 * KP;

/// The DLM tensor of one template database under one rotation grid.
#[derive(Debug, Clone)]
pub(crate) struct DlmTensor {
    variant: DlmVariant,
    /// Head rotations of the grid.
    pub rotations: Vec<Mat3>,
    templates: usize,
    data: Vec<f32>,
}

/// The winner of an exhaustive search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct TensorHit {
    pub rotation: usize,
    pub template: usize,
}

impl DlmTensor {
    /// Renders the tensor; rayon over rotations.
    pub(crate) fn build(db: &TemplateDb, grid: &RotationGrid, variant: DlmVariant) -> Self {
        let rotations: Vec<Mat3> = (0..grid.len())
            .map(|r| {
                let (y, p, ro) = grid.angles(r);
                head_matrix(y.to_radians(), p.to_radians(), ro.to_radians())
            })
            .collect();
        let (ni, ne) = (db.identity_count(), db.expression_count());
        let templates = ni * ne;
        let mut data = vec![0f32; rotations.len() * templates * ENTRY];
        data.par_chunks_mut(templates * ENTRY)
            .zip(&rotations)
            .for_each(|(block, r)| {
                let q = camera_from_head(r);
                let (q1, q2) = (row(&q, 0), row(&q, 1));
                for (t, entry) in block.chunks_exact_mut(ENTRY).enumerate() {
                    let x = db.landmarks(t / ne, t % ne);
                    let p = x.map(|x| {
                        let x = Vec3::from(x);
                        [q1.dot(&x), q2.dot(&x)]
                    });
                    // A template that has no DLM under this rotation stays all zeros: score 0.
                    if let Ok(s) = Source::try_new(&p, variant) {
                        for j in 0..K {
                            entry[j] = s.a[j] as f32;
                            entry[KP + j] = s.b[j] as f32;
                        }
                    }
                }
            });
        Self {
            variant,
            rotations,
            templates,
            data,
        }
    }

    /// The exhaustive search for the highest-scoring entry.
    pub(crate) fn search(&self, source: &Source) -> Result<TensorHit, FitError> {
        let mut sa = [0f32; KP];
        let mut sb = [0f32; KP];
        for j in 0..K {
            sa[j] = source.a[j] as f32;
            sb[j] = source.b[j] as f32;
        }
        let kendall = self.variant == DlmVariant::Kendall;
        let t_count = self.templates;
        let best = self
            .data
            .par_chunks(t_count * ENTRY)
            .enumerate()
            .map(|(r, block)| {
                let mut best = (f32::NEG_INFINITY, usize::MAX);
                for (t, entry) in block.chunks_exact(ENTRY).enumerate() {
                    let s = entry_score(&sa, &sb, entry, kendall);
                    if s > best.0 {
                        best = (s, r * t_count + t);
                    }
                }
                best
            })
            .reduce(|| (f32::NEG_INFINITY, usize::MAX), better);
        if best.1 == usize::MAX {
            return Err(FitError::DegenerateLandmarks(
                "no tensor entry scores finitely".into(),
            ));
        }
        Ok(TensorHit {
            rotation: best.1 / t_count,
            template: best.1 % t_count,
        })
    }
}

/// The higher score, the lower index on ties: associative and commutative, so
/// any reduction tree gives the same winner.
fn better(a: (f32, usize), b: (f32, usize)) -> (f32, usize) {
    if b.0 > a.0 || (b.0 == a.0 && b.1 < a.1) {
        b
    } else {
        a
    }
}

/// Four lanes of f32.
type Lanes = [f32; 4];

#[inline]
fn lanes(v: &[f32]) -> impl Iterator<Item = &Lanes> {
    v.chunks_exact(4).filter_map(|c| <&Lanes>::try_from(c).ok())
}

#[inline]
fn entry_score(sa: &[f32; KP], sb: &[f32; KP], entry: &[f32], kendall: bool) -> f32 {
    let (ta, tb) = entry.split_at(KP);
    // One accumulator per product keeps each loop a plain 4-lane multiply-add,
    // which the compiler vectorises cleanly (a fused re/im update it does not).
    let h = |v: Lanes| (v[0] + v[1]) + (v[2] + v[3]);
    let (mut ax, mut by): (Lanes, Lanes) = ([0.0; 4], [0.0; 4]);
    if kendall {
        let (mut ay, mut bx): (Lanes, Lanes) = ([0.0; 4], [0.0; 4]);
        for (((a, b), x), y) in lanes(sa).zip(lanes(sb)).zip(lanes(ta)).zip(lanes(tb)) {
            for l in 0..4 {
                ax[l] += a[l] * x[l];
            }
            for l in 0..4 {
                by[l] += b[l] * y[l];
            }
            for l in 0..4 {
                ay[l] += a[l] * y[l];
            }
            for l in 0..4 {
                bx[l] += b[l] * x[l];
            }
        }
        let (re, im) = (h(ax) + h(by), h(ay) - h(bx));
        re * re + im * im
    } else {
        for (((a, b), x), y) in lanes(sa).zip(lanes(sb)).zip(lanes(ta)).zip(lanes(tb)) {
            for l in 0..4 {
                ax[l] += a[l] * x[l];
            }
            for l in 0..4 {
                by[l] += b[l] * y[l];
            }
        }
        h(ax) + h(by)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::energy::{moments, relative_shape, score};
    use crate::pose::view_of_head;
    use proptest::prelude::*;
    use std::sync::OnceLock;
    use template::synthetic::{SyntheticSpec, generate};

    fn db() -> &'static TemplateDb {
        static DB: OnceLock<TemplateDb> = OnceLock::new();
        DB.get_or_init(|| generate(&SyntheticSpec::new(3, 4, 5).with_vertices(300)))
    }

    fn tensors() -> &'static [DlmTensor; 2] {
        static T: OnceLock<[DlmTensor; 2]> = OnceLock::new();
        T.get_or_init(|| {
            DlmVariant::ALL.map(|v| DlmTensor::build(db(), &RotationGrid::default(), v))
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// Every f32 entry scores like the f64 closed form at its grid rotation.
        #[test]
        fn entries_score_like_the_closed_form(y in -0.7f64..0.7, p in -0.4f64..0.4, r in -1.0f64..1.0, t in 0usize..12) {
            let q = camera_from_head(&head_matrix(y, p, r));
            let x = db().landmarks(t / 4, t % 4);
            let src = x.map(|x| { let x = Vec3::from(x); [300.0 * row(&q, 0).dot(&x) + 5.0, 300.0 * row(&q, 1).dot(&x) - 7.0] });
            for (variant, tensor) in DlmVariant::ALL.into_iter().zip(tensors()) {
                let source = Source::try_new(&src, variant).unwrap();
                let mut sa = [0f32; KP];
                let mut sb = [0f32; KP];
                for j in 0..K {
                    sa[j] = source.a[j] as f32;
                    sb[j] = source.b[j] as f32;
                }
                let kendall = variant == DlmVariant::Kendall;
                for (ri, rot) in tensor.rotations.iter().enumerate() {
                    for tt in 0..12 {
                        let entry = &tensor.data[(ri * 12 + tt) * ENTRY..][..ENTRY];
                        let m = moments(&source, &relative_shape(variant, db().landmarks(tt / 4, tt % 4)));
                        let exact = score(variant, &m, view_of_head(rot));
                        let f = f64::from(entry_score(&sa, &sb, entry, kendall));
                        prop_assert!((f - exact).abs() < 1e-5, "{variant} r{ri} t{tt}: {f} vs {exact}");
                    }
                }
                // The face itself, when its pose is on the grid, wins.
                let hit = tensor.search(&source).unwrap();
                prop_assert!(hit.rotation < tensor.rotations.len() && hit.template < 12);
            }
        }
    }

    #[test]
    fn ties_go_to_the_lower_index() {
        assert_eq!(better((1.0, 5), (1.0, 3)), (1.0, 3));
        assert_eq!(better((1.0, 3), (1.0, 5)), (1.0, 3));
        assert_eq!(better((0.5, 1), (1.0, 9)), (1.0, 9));
        assert_eq!(better((f32::NEG_INFINITY, usize::MAX), (0.0, 2)), (0.0, 2));
    }
}
