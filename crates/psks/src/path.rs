//! The path search (Algorithm 1 per direction, Algorithm 3 around them).
//!
//! The state is separable, as Algorithm 2 regenerates it: identity weights α,
//! expression weights β (each ≥ 0, sum 1) and the view direction v. The fitted
//! landmark set is the bilinear blend `X(α, β) = Σ_i Σ_e α_i β_e X_{i,e}` of the raw
//! template landmarks. A geodesic step (Eq. 10, step k) from X towards a
//! candidate B — `B = Σ_i α_i X_{i,e}` for expression e, `B = Σ_e β_e X_{i,e}` for
//! identity i — is, up to translation and scale (which the energy ignores), the
//! blend `(1 − λ) X + λ B` with λ from [`crate::energy::geodesic_blend`]; so it is
//! `β ← (1 − λ) β + λ δ_e` or `α ← (1 − λ) α + λ δ_i`, exactly.
//!
//! Each direction (Algorithm 1): evaluate the step towards every candidate at the
//! current view, take the lowest energy, keep it only when the energy falls (by
//! more than the tolerance), repeat until no candidate improves. Around them
//! (Algorithm 3): expression → identity → rotation, until a whole round lowers
//! nothing; then optionally halve k and go on. Rotation is the exact best view for
//! the current shape ([`crate::view`]), recomputed after every accepted step.

use crate::details::{Direction, PathStep};
use crate::energy::{
    K, Moments, Shape, Source, blend_into, blend_moments, energy_of_score, geodesic_blend, gram,
    moments, score,
};
use crate::options::PsksOptions;
use crate::pose::{Mat3, Vec3};
use crate::prepared::Prepared;
use crate::view::ROTATION_ITERATIONS;
use rayon::prelude::*;
/// Candidate sets are scored in parallel only from this size: a step's work
/// (~150 candidates × ~200 flops) is shorter than a rayon fork-join on a busy
/// machine, so the path search runs on the caller's thread (batch callers
/// parallelise over faces instead; a fitter is `Sync`).
const PARALLEL_CANDIDATES: usize = 4096;

/// The outcome of a path search (or of a refinement round): the weights, the
/// view and the record.
#[derive(Debug, Clone)]
pub(crate) struct PathOutcome {
    pub alpha: Vec<f64>,
    pub beta: Vec<f64>,
    pub view: Vec3,
    pub path: Vec<PathStep>,
    pub history: Vec<f64>,
}

struct State<'s> {
    source: &'s Source,
    options: &'s PsksOptions,
    alpha: Vec<f64>,
    beta: Vec<f64>,
    shape: Box<Shape>,
    m: Moments,
    view: Vec3,
    score: f64,
    energy: f64,
    k: f64,
    path: Vec<PathStep>,
    history: Vec<f64>,
}

impl State<'_> {
    fn energy_of(&self, s: f64) -> f64 {
        energy_of_score(self.source.variant, s)
    }

    fn full(&self) -> bool {
        self.path.len() >= self.options.max_iterations
    }

    /// The rotation direction: the exact best view for the current shape.
    fn rotate(&mut self) -> bool {
        if !self.options.refine_rotation || self.full() {
            return false;
        }
        let (variant, m) = (self.source.variant, self.m);
        let (v, s) = crate::view::refine(|v| score(variant, &m, v), self.view, ROTATION_ITERATIONS);
        let e = self.energy_of(s);
        if e < self.energy - self.options.tolerance {
            let theta = v.dot(&self.view).clamp(-1.0, 1.0).acos();
            self.record(Direction::Rotation, 0, theta, e);
            self.view = v;
            self.score = s;
            true
        } else {
            false
        }
    }

    fn record(&mut self, direction: Direction, candidate: usize, theta: f64, e: f64) {
        self.path.push(PathStep {
            direction,
            candidate,
            k: if direction == Direction::Rotation {
                0.0
            } else {
                self.k
            },
            theta,
            energy_before: self.energy,
            energy_after: e,
        });
        self.history.push(e);
        self.energy = e;
    }

    /// Algorithm 1 along one direction with fixed candidates; true when a step was kept.
    ///
    /// The cross moments `C_{X,B_i}` of the current shape X with every candidate are
    /// kept up to date instead of recomputed: a step `X ← (1 − λ) X + λ B_c` turns
    /// them into `(1 − λ) C_{X,B_i} + λ C_{B_c,B_i}`, and the row `C_{B_c,·}` is
    /// computed once per candidate that is ever chosen (the same few are chosen
    /// again and again), so a step costs O(candidates), not O(candidates × 68).
    fn direction(&mut self, direction: Direction, candidates: &[(Box<Shape>, Moments)]) -> bool {
        let n = candidates.len();
        let par = n >= PARALLEL_CANDIDATES;
        let shape = &*self.shape;
        let mut cross: Vec<Mat3> = if par {
            candidates
                .par_iter()
                .with_min_len(16)
                .map(|(b, _)| gram(shape, b))
                .collect()
        } else {
            candidates.iter().map(|(b, _)| gram(shape, b)).collect()
        };
        let mut rows: Vec<Option<Vec<Mat3>>> = vec![None; n];
        let mut any = false;
        while !self.full() {
            let variant = self.source.variant;
            let (m, view, k) = (&self.m, self.view, self.k);
            let tr = |c: &Mat3| c[(0, 0)] + c[(1, 1)] + c[(2, 2)];
            let cross_ref = &cross;
            let eval = |(i, (_, mb)): (usize, &(Box<Shape>, Moments))| {
                let c_ab = &cross_ref[i];
                match geodesic_blend(tr(&m.c), tr(&mb.c), tr(c_ab), k) {
                    Some((lambda, theta)) => {
                        let mm = blend_moments(m, mb, c_ab, lambda);
                        (score(variant, &mm, view), i, lambda, theta)
                    }
                    None => (f64::NEG_INFINITY, i, 0.0, 0.0),
                }
            };
            let pick = |a: (f64, usize, f64, f64), b: (f64, usize, f64, f64)| {
                if b.0 > a.0 || (b.0 == a.0 && b.1 < a.1) {
                    b
                } else {
                    a
                }
            };
            let none = (f64::NEG_INFINITY, usize::MAX, 0.0, 0.0);
            let best = if par {
                candidates
                    .par_iter()
                    .enumerate()
                    .with_min_len(32)
                    .map(eval)
                    .reduce(|| none, pick)
            } else {
                candidates.iter().enumerate().map(eval).fold(none, pick)
            };
            let (s, c, lambda, theta) = best;
            if c == usize::MAX || !s.is_finite() {
                break;
            }
            let e = self.energy_of(s);
            if !(e < self.energy - self.options.tolerance) {
                break;
            }
            let weights = match direction {
                Direction::Expression => &mut self.beta,
                _ => &mut self.alpha,
            };
            weights.iter_mut().for_each(|x| *x *= 1.0 - lambda);
            weights[c] += lambda;
            blend_into(&mut self.shape[..], &candidates[c].0[..], lambda);
            let row = rows[c].get_or_insert_with(|| {
                let bc = &*candidates[c].0;
                if par {
                    candidates
                        .par_iter()
                        .with_min_len(16)
                        .map(|(b, _)| gram(bc, b))
                        .collect()
                } else {
                    candidates.iter().map(|(b, _)| gram(bc, b)).collect()
                }
            });
            for (x, r) in cross.iter_mut().zip(row.iter()) {
                x.zip_apply(r, |x, r| *x = (1.0 - lambda) * *x + lambda * r);
            }
            self.m = moments(self.source, &self.shape);
            self.score = score(variant, &self.m, self.view);
            let e = self.energy_of(self.score);
            self.record(direction, c, theta, e);
            self.rotate();
            any = true;
        }
        any
    }
}

/// Blends of relative template shapes: `Σ_n weight_n · shape(n)`, with moments.
fn blend_set<F: Fn(usize) -> usize + Sync>(
    p: &Prepared,
    source: &Source,
    weights: &[f64],
    index: F,
) -> (Box<Shape>, Moments) {
    let mut s: Box<Shape> = Box::new([0.0; 3 * K]);
    for (n, &wt) in weights.iter().enumerate() {
        if wt != 0.0 {
            for (x, y) in s.iter_mut().zip(p.rel[index(n)].iter()) {
                *x += wt * y;
            }
        }
    }
    let m = moments(source, &s);
    (s, m)
}

/// Runs the path search from template (identity, expression) seen from `view`.
pub(crate) fn search(
    p: &Prepared,
    source: &Source,
    options: &PsksOptions,
    start: (usize, usize),
    view: Vec3,
) -> PathOutcome {
    let (ni, ne) = (p.identities, p.expressions);
    let mut alpha = vec![0.0; ni];
    let mut beta = vec![0.0; ne];
    alpha[start.0] = 1.0;
    beta[start.1] = 1.0;
    let shape = Box::new(p.rel[start.0 * ne + start.1]);
    let m = moments(source, &shape);
    let sc = score(source.variant, &m, view);
    let energy = energy_of_score(source.variant, sc);
    let mut st = State {
        source,
        options,
        alpha,
        beta,
        shape,
        m,
        view,
        score: sc,
        energy,
        k: options.step,
        path: Vec::new(),
        history: vec![energy],
    };
    st.rotate();
    let mut halvings = options.step_halvings;
    loop {
        let before = st.path.len();
        // Expression direction: candidates Σ_i α_i X_{i,e}, fixed while α is.
        let expr: Vec<_> = (0..ne)
            .map(|e| blend_set(p, source, &st.alpha, |i| i * ne + e))
            .collect();
        st.direction(Direction::Expression, &expr);
        // Identity direction: candidates Σ_e β_e X_{i,e}, fixed while β is.
        let ids: Vec<_> = if ni > 1 {
            (0..ni)
                .map(|i| blend_set(p, source, &st.beta, |e| i * ne + e))
                .collect()
        } else {
            Vec::new()
        };
        st.direction(Direction::Identity, &ids);
        st.rotate();
        if st.full() {
            break;
        }
        if st.path.len() == before {
            if halvings == 0 {
                break;
            }
            halvings -= 1;
            st.k *= 0.5;
        }
    }
    PathOutcome {
        alpha: st.alpha,
        beta: st.beta,
        view: st.view,
        path: st.path,
        history: st.history,
    }
}
