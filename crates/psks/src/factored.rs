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
//!    landmark sets, rayon over chunks) are scored at v₁ with its precomputed C.
//! 3. The `refine_top` best are refined from v₁ in f64; the best refined view v₂
//!    re-scores all templates (u, w are view-independent, so this is cheap) and
//!    any new member of the top set is refined too.
//!
//! Every selection orders by (score descending, template index ascending), so
//! the result is deterministic.

use crate::energy::{K, Moments, Source, linear_moments, score};
use crate::pose::Vec3;
use crate::prepared::Prepared;
use rayon::prelude::*;

/// Newton iterations per refined view.
const REFINE_ITERATIONS: usize = 30;
/// Templates per rayon task.
const CHUNK: usize = 128;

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
    let moments: Vec<Moments> = p
        .rel32
        .par_iter()
        .with_min_len(CHUNK)
        .enumerate()
        .map(|(t, x)| {
            let col = |c: usize| &x[c * K..(c + 1) * K];
            let u = Vec3::from_fn(|c, _| f64::from(dot68_f32(&a32, col(c))));
            let w = Vec3::from_fn(|c, _| f64::from(dot68_f32(&b32, col(c))));
            Moments {
                u,
                w,
                n: p.nose[t],
                c: p.gram[t],
            }
        })
        .collect();
    let top_at = |v: Vec3| -> Vec<usize> {
        let mut all: Vec<Candidate> = moments
            .iter()
            .enumerate()
            .map(|(t, m)| Candidate {
                template: t,
                view: v,
                score: score(variant, m, v),
            })
            .collect();
        let k = top.min(all.len());
        all.select_nth_unstable_by(k - 1, order);
        all.truncate(k);
        all.sort_by(order);
        all.into_iter().map(|c| c.template).collect()
    };
    // 3. Exact (f64) moments and Newton refinement of the best few.
    let refine_set = |set: &[usize], v0: Vec3| -> Vec<Candidate> {
        set.par_iter()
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
