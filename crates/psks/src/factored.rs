//! The factored initial search: the closed-form energy of [`crate::energy`] per
//! template, searched over the view sphere instead of a rotation tensor.
//!
//! 1. For every template t compute its moments u_t, w_t (2 × 68 × 3 multiply-adds;
//!    C_t and the nose axis are precomputed) and score a coarse grid of views
//!    (a few dozen flops each); roll is the phase of the complex inner product and
//!    scale cancels, so neither is searched.
//! 2. Refine the view of the `refine_top` best templates by Newton's method on
//!    the sphere ([`crate::view`]); the best refined view v* is then close to the
//!    optimum of every template.
//! 3. Score all templates at v*, refine the `refine_top` best again, keep the best.
//!
//! rayon runs over chunks of templates; every selection orders by (score
//! descending, template index ascending), so the result is deterministic.

use crate::energy::{Moments, Source, linear_moments, score};
use crate::fitter::Prepared;
use crate::pose::Vec3;
use rayon::prelude::*;

/// Newton iterations per refined view.
const REFINE_ITERATIONS: usize = 30;
/// Templates per rayon task.
const CHUNK: usize = 64;

/// A template with its best view and score.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Candidate {
    pub template: usize,
    pub view: Vec3,
    pub score: f64,
}

fn order(a: &Candidate, b: &Candidate) -> std::cmp::Ordering {
    b.score.total_cmp(&a.score).then(a.template.cmp(&b.template))
}

/// The best template and view for a source DLM.
pub(crate) fn search(p: &Prepared, source: &Source, views: &[Vec3], top: usize) -> Candidate {
    let variant = source.variant;
    let count = p.rel.len();
    // Moments of every template against this source.
    let moments: Vec<Moments> = (0..count)
        .into_par_iter()
        .with_min_len(CHUNK)
        .map(|t| {
            let (u, w, _) = linear_moments(source, &p.rel[t]);
            Moments { u, w, n: p.nose[t], c: p.gram[t] }
        })
        .collect();
    let best_on = |views: &[Vec3]| -> Vec<Candidate> {
        (0..count)
            .into_par_iter()
            .with_min_len(CHUNK)
            .map(|t| {
                let mut best = Candidate { template: t, view: views[0], score: f64::NEG_INFINITY };
                for &v in views {
                    let s = score(variant, &moments[t], v);
                    if s > best.score {
                        best = Candidate { template: t, view: v, score: s };
                    }
                }
                best
            })
            .collect()
    };
    let refine_best = |mut all: Vec<Candidate>| -> Candidate {
        all.sort_by(order);
        all.truncate(top.max(1));
        let mut refined: Vec<Candidate> = all
            .par_iter()
            .map(|c| {
                let m = &moments[c.template];
                let (v, s) = crate::view::refine(|v| score(variant, m, v), c.view, REFINE_ITERATIONS);
                Candidate { template: c.template, view: v, score: s }
            })
            .collect();
        refined.sort_by(order);
        refined[0]
    };
    let first = refine_best(best_on(views));
    let second = refine_best(best_on(&[first.view]));
    if order(&second, &first).is_le() { second } else { first }
}
