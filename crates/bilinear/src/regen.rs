//! Regeneration with dense identity weights: the fitted identity's 20
//! expressions (morph targets) and the base mesh, at a cost that does not grow
//! with the number of template identities used.
//!
//! # What is computed
//! For identity weights α (any real values) and expression weights β, with
//! the identity blends `B_e = Σ_i α_i V_{i,e}`:
//!
//! ```text
//! base     M   = Σ_e β_e B_e
//! target   T_e = B_e − M          (regen's morph targets before posing)
//! ```
//!
//! # How
//! Split `V_{i,e} = V_{i,0} + Δ_{i,e}` (neutral + expression delta) and
//! precompute, in [`crate::BilinearModel::from_template`]:
//!
//! * the neutral identity modes `G_k = Σ_i U_{ik} (V_{i,0} − V̄_0)` for the
//!   model's `U_r`, so that for α in the model's span (`α = (Σα/n)·1 + U_r a`,
//!   every fit of this crate) `B_0 = (Σα) V̄_0 + Σ_k a_k G_k`: `r·3V`
//!   multiply-adds; any other α is blended directly over its non-zero entries;
//! * per expression e ≥ 1 the vertices it moves, `A_e` (those where some
//!   identity's delta is non-zero), the mean delta `Δ̄_e` on them, and the
//!   identity-dependent part `Δ_{i,e} − Δ̄_e = Σ_m W_{m,i} Q_{m,e}` with W
//!   orthonormal rows from the identity-mode Gram matrix of the deltas (modes
//!   below the relative tolerance dropped, checked on every entry through the
//!   residual energy). Then `B_e − B_0 = (Σα) Δ̄_e + Σ_m (W_m·α) Q_{m,e}` on `A_e`
//!   for **any** α: `(1 + ρ)·3|A_e|` each.
//!
//! On the default template ρ = 0 (its expressions are identity-independent
//! deltas) and `|A_e|` averages 45 % of the vertices, so the 20 identity
//! blends cost about `r + 9` neutral-mesh blends instead of `n·E = 3000`.

use crate::{BilinearError, BilinearModel};
use dlm::LANDMARK_COUNT;
use nalgebra::{DMatrix, SymmetricEigen};
use rayon::prelude::*;
use template::TemplateDb;

/// The precomputed mesh part of a model (see the module docs).
#[derive(Debug, Clone)]
pub(crate) struct MeshBasis {
    /// `V̄_0`, `3V`.
    pub(crate) nbar: Vec<f32>,
    /// `G_k`, `r × 3V`.
    pub(crate) g: Vec<f32>,
    /// `A_e` per expression (empty for e = 0).
    pub(crate) active: Vec<Vec<u32>>,
    /// `Δ̄_e` on `A_e`, `3|A_e|`.
    pub(crate) dbar: Vec<Vec<f32>>,
    /// ρ: identity-dependent delta modes.
    pub(crate) rho: usize,
    /// `W`, `ρ × n` row-major.
    pub(crate) w: Vec<f64>,
    /// `Q_{m,e}` on `A_e`: per e, `ρ × 3|A_e|`.
    pub(crate) dq: Vec<Vec<f32>>,
    /// Relative residual energy of the low-rank delta part (≤ tolerance²).
    pub(crate) residual: f64,
}

/// Vertices per sampled column block of the delta Gram matrix.
const SAMPLED_VERTICES: usize = 2500;

impl MeshBasis {
    pub(crate) fn build(db: &TemplateDb, u: &DMatrix<f64>, tolerance: f64) -> Self {
        let (n, ne, nv) = (
            db.identity_count(),
            db.expression_count(),
            db.vertex_count(),
        );
        let r = u.ncols();
        // Neutral modes through one GEMM: Nᵀ (3V × n, column i = identity i).
        let mut nt = DMatrix::<f64>::zeros(3 * nv, n);
        for (i, mut col) in nt.column_iter_mut().enumerate() {
            for (c, x) in col.iter_mut().zip(db.vertices(i, 0).as_flattened()) {
                *c = f64::from(*x);
            }
        }
        let nbar64 = row_means(&nt);
        let gt = &nt * u;
        drop(nt);
        // Σ_i U_ik = 0, so N U = (N − V̄ 1ᵀ) U; remove the rounding of that zero anyway.
        let usum: Vec<f64> = u.column_iter().map(|c| c.sum()).collect();
        let mut g = vec![0f32; r * 3 * nv];
        for k in 0..r {
            for c in 0..3 * nv {
                g[k * 3 * nv + c] = (gt[(c, k)] - usum[k] * nbar64[c]) as f32;
            }
        }

        // The deltas of expression e at `verts`, centred by `mean` when given:
        // 3|verts| × n, column i = identity i.
        let delta = |e: usize, verts: &[u32]| -> DMatrix<f64> {
            let mut d = DMatrix::<f64>::zeros(3 * verts.len(), n);
            for (i, mut col) in d.column_iter_mut().enumerate() {
                let (ve, v0) = (db.vertices(i, e), db.vertices(i, 0));
                for (k, &v) in verts.iter().enumerate() {
                    let (p, q) = (ve[v as usize], v0[v as usize]);
                    for c in 0..3 {
                        col[3 * k + c] = f64::from(p[c]) - f64::from(q[c]);
                    }
                }
            }
            d
        };
        let centre = |d: &mut DMatrix<f64>, mean: &[f64]| {
            for mut col in d.column_iter_mut() {
                for (x, m) in col.iter_mut().zip(mean) {
                    *x -= m;
                }
            }
        };
        // Pass 1: active sets, mean deltas, energies, sampled Gram of the centred deltas.
        struct Pass1 {
            active: Vec<u32>,
            dbar: Vec<f64>,
            gram: DMatrix<f64>,
            sampled_energy: f64,
            total: f64,
            centred: f64,
        }
        let pass1: Vec<Pass1> = (1..ne)
            .into_par_iter()
            .map(|e| {
                let mut moved = vec![false; nv];
                for i in 0..n {
                    let (ve, v0) = (db.vertices(i, e), db.vertices(i, 0));
                    for ((m, p), q) in moved.iter_mut().zip(ve).zip(v0) {
                        *m |= p != q;
                    }
                }
                let active: Vec<u32> = (0..nv as u32).filter(|&v| moved[v as usize]).collect();
                // Mean and energies streamed from the meshes; the Gram matrix
                // from a sample of the active vertices only.
                let mut sum = vec![0.0f64; 3 * active.len()];
                let mut total = 0.0;
                for i in 0..n {
                    let (ve, v0) = (db.vertices(i, e), db.vertices(i, 0));
                    for (s, &v) in sum.chunks_exact_mut(3).zip(&active) {
                        let (p, q) = (ve[v as usize], v0[v as usize]);
                        for c in 0..3 {
                            let d = f64::from(p[c]) - f64::from(q[c]);
                            s[c] += d;
                            total += d * d;
                        }
                    }
                }
                let dbar: Vec<f64> = sum.iter().map(|x| x / n as f64).collect();
                let centred = (total - n as f64 * dbar.iter().map(|x| x * x).sum::<f64>()).max(0.0);
                let stride = (active.len() * (ne - 1) / SAMPLED_VERTICES).max(1);
                let picks: Vec<usize> = (0..active.len()).step_by(stride).collect();
                let verts: Vec<u32> = picks.iter().map(|&k| active[k]).collect();
                let means: Vec<f64> = picks
                    .iter()
                    .flat_map(|&k| dbar[3 * k..3 * k + 3].iter().copied())
                    .collect();
                let mut ds = delta(e, &verts);
                centre(&mut ds, &means);
                let sampled_energy = total * (verts.len() as f64 / active.len().max(1) as f64);
                Pass1 {
                    active,
                    dbar,
                    gram: ds.transpose() * &ds,
                    sampled_energy,
                    total,
                    centred,
                }
            })
            .collect();
        let mut gram = DMatrix::<f64>::zeros(n, n);
        let (mut sampled, mut total, mut centred) = (0.0, 0.0, 0.0);
        for p in &pass1 {
            gram += &p.gram;
            sampled += p.sampled_energy;
            total += p.total;
            centred += p.centred;
        }
        let modes = |gram: &DMatrix<f64>, energy: f64| -> (usize, Vec<f64>) {
            let eig = SymmetricEigen::new(gram.clone());
            let mut keep: Vec<usize> = (0..n)
                .filter(|&k| eig.eigenvalues[k] > tolerance * tolerance * energy)
                .collect();
            keep.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
            let mut w = vec![0.0; keep.len() * n];
            for (m, &k) in keep.iter().enumerate() {
                for i in 0..n {
                    w[m * n + i] = eig.eigenvectors[(i, k)];
                }
            }
            (keep.len(), w)
        };
        let (mut rho, mut w) = modes(&gram, sampled.max(1e-300));

        // Pass 2 (only with identity-dependent deltas): Q = Δ' Wᵀ on all active
        // vertices, with the residual energy ‖Δ'‖² − ‖Q‖².
        let pass2 = |rho: usize, w: &[f64]| -> (Vec<Vec<f32>>, f64) {
            if rho == 0 {
                return (vec![Vec::new(); pass1.len()], centred);
            }
            let wt = DMatrix::from_row_slice(rho, n, w).transpose();
            let out: Vec<(Vec<f32>, f64)> = pass1
                .par_iter()
                .enumerate()
                .map(|(k, p)| {
                    let mut d = delta(k + 1, &p.active);
                    centre(&mut d, &p.dbar);
                    // Q_e (3|A_e| × ρ), stored ρ-major.
                    let q = &d * &wt;
                    let kept = q.iter().map(|x| x * x).sum::<f64>();
                    let mut qv = vec![0f32; rho * d.nrows()];
                    for m in 0..rho {
                        for c in 0..d.nrows() {
                            qv[m * d.nrows() + c] = q[(c, m)] as f32;
                        }
                    }
                    (qv, (p.centred - kept).max(0.0))
                })
                .collect();
            let resid = out.iter().map(|o| o.1).sum();
            (out.into_iter().map(|o| o.0).collect(), resid)
        };
        let (mut dq, mut resid) = pass2(rho, &w);
        if resid > 4.0 * tolerance * tolerance * total {
            // The sample missed a mode: the full Gram matrix.
            let mut gram = DMatrix::<f64>::zeros(n, n);
            for (k, p) in pass1.iter().enumerate() {
                let mut d = delta(k + 1, &p.active);
                centre(&mut d, &p.dbar);
                gram += d.transpose() * &d;
            }
            (rho, w) = modes(&gram, total);
            (dq, resid) = pass2(rho, &w);
        }
        let mut active = vec![Vec::new()];
        let mut dbar = vec![Vec::new()];
        for p in pass1 {
            active.push(p.active);
            dbar.push(p.dbar.iter().map(|&x| x as f32).collect());
        }
        dq.insert(0, Vec::new());
        Self {
            nbar: nbar64.iter().map(|&x| x as f32).collect(),
            g,
            active,
            dbar,
            rho,
            w,
            dq,
            residual: if total > 0.0 { resid / total } else { 0.0 },
        }
    }
}

/// A face part's identity meshes through the model's identity modes: the
/// mean `Ā = (1/n) Σ_i A_i` and `G_k = Σ_i U_ik A_i` (`Σ_i U_ik = 0`, so
/// `G_k = Σ_i U_ik (A_i − Ā)`), so that for α in the span
/// `Σ_i α_i A_i = (Σα) Ā + Σ_k a_k G_k`: `r + 1` part blends instead of one
/// per non-zero identity weight (all n for a fit of this crate).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PartBasis {
    /// `Ā`, `3m`.
    mean: Vec<f32>,
    /// `G_k`, `r × 3m`.
    g: Vec<f32>,
}

impl PartBasis {
    /// The basis of `part` (n identities, the model's `U_r`): `Gᵀ = Aᵀ U`
    /// as one matrix product (`Aᵀ`: `3m × n`, column i = identity i).
    pub(crate) fn build(part: &model::FacePart, u: &DMatrix<f64>) -> Self {
        let n = u.nrows();
        let m3 = 3 * part.vertex_count();
        let ids = part.identities().as_flattened();
        let at = DMatrix::from_fn(m3, n, |c, i| f64::from(ids[i * m3 + c]));
        let gt = &at * u;
        let mean = at.column_mean();
        let mut g = vec![0f32; u.ncols() * m3];
        for (k, col) in gt.column_iter().enumerate() {
            for (y, x) in g[k * m3..(k + 1) * m3].iter_mut().zip(col.iter()) {
                *y = *x as f32;
            }
        }
        Self {
            mean: mean.iter().map(|&x| x as f32).collect(),
            g,
        }
    }
}

/// The mesh of identity weights α and expression weights β: see the module docs.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshBlend {
    /// `M = Σ_e β_e B_e`, head frame (unposed), one position per vertex.
    pub base: Vec<[f32; 3]>,
    /// `T_e = B_e − M` per template expression (unposed).
    pub targets: Vec<Vec<[f32; 3]>>,
    /// The 68 landmark vertices of M in f64.
    pub landmarks: [[f64; 3]; LANDMARK_COUNT],
    /// Whether the neutral blend went through the identity modes (true) or
    /// directly over the non-zero identity weights (false).
    pub through_basis: bool,
}

impl BilinearModel {
    /// [`BilinearError::TemplateMismatch`] unless `db` has the model's name and counts.
    pub(crate) fn check_template(&self, db: &TemplateDb) -> Result<(), BilinearError> {
        if db.name() != self.template
            || db.identity_count() != self.identities
            || db.expression_count() != self.expressions
            || db.vertex_count() != self.vertex_count
        {
            return Err(BilinearError::TemplateMismatch {
                model: format!(
                    "{} ({}×{}, {} vertices)",
                    self.template, self.identities, self.expressions, self.vertex_count
                ),
                given: format!(
                    "{} ({}×{}, {} vertices)",
                    db.name(),
                    db.identity_count(),
                    db.expression_count(),
                    db.vertex_count()
                ),
            });
        }
        Ok(())
    }

    /// The rank ρ of the identity-dependent expression deltas on the mesh and
    /// the relative residual energy of dropping the rest (see [`crate::regen`]);
    /// `None` without the mesh part.
    #[must_use]
    pub fn mesh_delta_rank(&self) -> Option<(usize, f64)> {
        self.mesh.as_ref().map(|m| (m.rho, m.residual))
    }

    /// The coefficients `a = U_rᵀ α` of identity weights α, their sum,
    /// whether α is in the model's span (`α = (Σα/n)·1 + U_r a` to 1e-9), and
    /// whether a blend should go through the modes (in the span, and at
    /// least as many non-zero weights as modes, so the modes cost no more).
    fn span(&self, alpha: &[f64]) -> Span {
        let n = self.identities;
        let sa: f64 = alpha.iter().sum();
        let a: Vec<f64> = (0..self.rank)
            .map(|k| (0..n).map(|i| self.u[(i, k)] * alpha[i]).sum())
            .collect();
        let amax = alpha.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let in_span = (0..n).all(|i| {
            let back = sa / n as f64 + (0..self.rank).map(|k| self.u[(i, k)] * a[k]).sum::<f64>();
            (back - alpha[i]).abs() <= 1e-9 * amax.max(1e-300)
        });
        let used = alpha.iter().filter(|&&x| x != 0.0).count();
        Span {
            a,
            sa,
            in_span,
            through_basis: in_span && self.rank <= used,
        }
    }

    /// The 68 landmarks `Σ_i Σ_e α_i β_e L_{i,e}` in f64 (weights checked by
    /// the caller): through the model's landmark rows for its own α (sum 1,
    /// in the span: the model is exact there, to rounding and the dropped
    /// `ΔH` energy, see [`crate::basis`]), otherwise blended from `db`.
    pub(crate) fn landmarks_of(
        &self,
        db: &TemplateDb,
        alpha: &[f64],
        beta: &[f64],
    ) -> [[f64; 3]; LANDMARK_COUNT] {
        let Span { a, sa, in_span, .. } = self.span(alpha);
        if in_span && (sa - 1.0).abs() <= 1e-12 {
            self.landmark_rows(&a, beta)
        } else {
            direct_landmarks(db, alpha, beta)
        }
    }

    /// Every part's `P(α, β) = (Σβ) Σ_i α_i A_i + (Σα) Σ_e β_e D_e` (see
    /// [`model::FacePart`]; `bases` built for `parts`): the identity blends
    /// through the bases when [`Span::through_basis`], else each part's own
    /// blend ([`model::FacePart::try_blend`]).
    ///
    /// # Errors
    /// [`model::FitError::WeightCount`] when the weights do not match the parts.
    pub(crate) fn part_blends(
        &self,
        parts: &[model::FacePart],
        bases: &[PartBasis],
        alpha: &[f64],
        beta: &[f64],
    ) -> Result<Vec<Vec<[f32; 3]>>, model::FitError> {
        let span = self.span(alpha);
        if !span.through_basis {
            return parts.iter().map(|p| p.try_blend(alpha, beta)).collect();
        }
        let (sa, sb) = (span.sa, beta.iter().sum::<f64>());
        Ok(parts
            .iter()
            .zip(bases)
            .map(|(part, basis)| {
                let m3 = 3 * part.vertex_count();
                let mut out = vec![[0f32; 3]; part.vertex_count()];
                let flat = out.as_flattened_mut();
                axpy32(flat, (sb * sa) as f32, &basis.mean);
                let c: Vec<f32> = span.a.iter().map(|&ak| (sb * ak) as f32).collect();
                add_combination32(flat, &c, &basis.g);
                let d = part.expressions().as_flattened();
                for (e, &b) in beta.iter().enumerate() {
                    if b != 0.0 {
                        axpy32(flat, (sa * b) as f32, &d[e * m3..(e + 1) * m3]);
                    }
                }
                out
            })
            .collect())
    }

    /// The neutral identity blend `B_0` and the expression deltas
    /// `D_e = B_e − B_0` on `A_e` of identity weights α (checked by the caller).
    fn identity_parts(&self, db: &TemplateDb, alpha: &[f64]) -> IdentityParts {
        let Some(mb) = self.mesh.as_ref() else {
            unreachable!("checked by the callers")
        };
        let (n, ne, nv) = (self.identities, self.expressions, self.vertex_count);
        let Span {
            a,
            sa,
            in_span,
            through_basis,
        } = self.span(alpha);
        // B_0.
        let mut b0 = vec![0f32; 3 * nv];
        if through_basis {
            axpy32(&mut b0, sa as f32, &mb.nbar);
            let c: Vec<f32> = a.iter().map(|&ak| ak as f32).collect();
            add_combination32(&mut b0, &c, &mb.g);
        } else {
            for (i, &w) in alpha.iter().enumerate() {
                if w != 0.0 {
                    axpy32(&mut b0, w as f32, db.vertices(i, 0).as_flattened());
                }
            }
        }
        // D_e = B_e − B_0 on A_e.
        let wa: Vec<f32> = (0..mb.rho)
            .map(|m| (0..n).map(|i| mb.w[m * n + i] * alpha[i]).sum::<f64>() as f32)
            .collect();
        let sa32 = sa as f32;
        let deltas: Vec<Vec<[f32; 3]>> = (0..ne)
            .map(|e| {
                if e == 0 {
                    return Vec::new();
                }
                let len = mb.dbar[e].len();
                // (Σα) Δ̄_e written once (no zero fill), then the modes.
                let mut d: Vec<[f32; 3]> = mb.dbar[e]
                    .chunks_exact(3)
                    .map(|c| [sa32 * c[0], sa32 * c[1], sa32 * c[2]])
                    .collect();
                for (m, &w) in wa.iter().enumerate() {
                    axpy32(d.as_flattened_mut(), w, &mb.dq[e][m * len..(m + 1) * len]);
                }
                d
            })
            .collect();
        IdentityParts {
            b0,
            deltas,
            a,
            sa,
            in_span,
            through_basis,
        }
    }

    fn check_blend(
        &self,
        db: &TemplateDb,
        alpha: &[f64],
        beta: Option<&[f64]>,
    ) -> Result<(), BilinearError> {
        if self.mesh.is_none() {
            return Err(BilinearError::NoMeshBasis);
        }
        self.check_template(db)?;
        crate::basis::check_weights("identity", alpha, self.identities)?;
        if let Some(beta) = beta {
            crate::basis::check_weights("expression", beta, self.expressions)?;
        }
        Ok(())
    }

    /// The identity blends `B_e = Σ_i α_i V_{i,e}` of every expression e
    /// (expression-major, `E × V` points) into `out`, overwriting it: `B_0`
    /// through the identity modes (see [`crate::regen`]), then `B_e = B_0 + D_e`
    /// on the vertices expression e moves.
    ///
    /// # Errors
    /// As [`BilinearModel::blend_mesh`]; [`BilinearError::InvalidWeights`]
    /// when `out` does not hold `E × V` points.
    pub fn identity_blends(
        &self,
        db: &TemplateDb,
        alpha: &[f64],
        out: &mut [[f32; 3]],
    ) -> Result<(), BilinearError> {
        self.check_blend(db, alpha, None)?;
        let (ne, nv) = (self.expressions, self.vertex_count);
        if out.len() != ne * nv {
            return Err(BilinearError::InvalidWeights {
                kind: "identity",
                problem: format!("an output of {} points for {ne} × {nv}", out.len()),
            });
        }
        let Some(mb) = self.mesh.as_ref() else {
            return Err(BilinearError::NoMeshBasis);
        };
        let parts = self.identity_parts(db, alpha);
        for (e, chunk) in out.chunks_exact_mut(nv.max(1)).enumerate() {
            let flat = chunk.as_flattened_mut();
            flat.copy_from_slice(&parts.b0);
            if e > 0 {
                scatter_axpy(flat, 1.0, &mb.active[e], parts.deltas[e].as_flattened());
            }
        }
        Ok(())
    }

    /// The neutral identity blend `B_0` into `neutral` (`V` points) and the
    /// offsets `B_e − B_0` of each expression on its support `A_e` (see
    /// [`model::FaceModel::try_expression_offsets`]), through the identity
    /// modes like [`BilinearModel::identity_blends`] but without the dense
    /// blends.
    ///
    /// # Errors
    /// As [`BilinearModel::identity_blends`]; [`BilinearError::InvalidWeights`]
    /// when `neutral` does not hold `V` points.
    pub fn expression_offsets(
        &self,
        db: &TemplateDb,
        alpha: &[f64],
        neutral: &mut [[f32; 3]],
    ) -> Result<Vec<model::ExpressionOffsets>, BilinearError> {
        self.check_blend(db, alpha, None)?;
        if neutral.len() != self.vertex_count {
            return Err(BilinearError::InvalidWeights {
                kind: "identity",
                problem: format!(
                    "an output of {} points for {} vertices",
                    neutral.len(),
                    self.vertex_count
                ),
            });
        }
        let Some(mb) = self.mesh.as_ref() else {
            return Err(BilinearError::NoMeshBasis);
        };
        let parts = self.identity_parts(db, alpha);
        neutral.as_flattened_mut().copy_from_slice(&parts.b0);
        Ok(parts
            .deltas
            .into_iter()
            .enumerate()
            .map(|(e, d)| {
                if e == 0 {
                    return (Vec::new(), Vec::new());
                }
                (mb.active[e].clone(), d)
            })
            .collect())
    }

    /// Adds `M(α, β) = Σ_e β_e B_e` to `out` (`V` points), through the identity
    /// modes like [`BilinearModel::identity_blends`].
    ///
    /// # Errors
    /// As [`BilinearModel::blend_mesh`]; [`BilinearError::InvalidWeights`]
    /// when `out` does not hold `V` points.
    pub fn add_blend(
        &self,
        db: &TemplateDb,
        alpha: &[f64],
        beta: &[f64],
        out: &mut [[f32; 3]],
    ) -> Result<(), BilinearError> {
        self.check_blend(db, alpha, Some(beta))?;
        if out.len() != self.vertex_count {
            return Err(BilinearError::InvalidWeights {
                kind: "identity",
                problem: format!(
                    "an output of {} points for {} vertices",
                    out.len(),
                    self.vertex_count
                ),
            });
        }
        let Some(mb) = self.mesh.as_ref() else {
            return Err(BilinearError::NoMeshBasis);
        };
        let parts = self.identity_parts(db, alpha);
        let sb: f64 = beta.iter().sum();
        let flat = out.as_flattened_mut();
        axpy32(flat, sb as f32, &parts.b0);
        for e in 1..self.expressions {
            let b = beta[e] as f32;
            if b != 0.0 {
                scatter_axpy(flat, b, &mb.active[e], parts.deltas[e].as_flattened());
            }
        }
        Ok(())
    }

    /// The base mesh and the morph targets of weights α, β (see [`crate::regen`]).
    ///
    /// # Errors
    /// [`BilinearError::NoMeshBasis`]; [`BilinearError::TemplateMismatch`] when
    /// `db` is not the template of the model; [`BilinearError::InvalidWeights`]
    /// for weights of the wrong length or non-finite.
    pub fn blend_mesh(
        &self,
        db: &TemplateDb,
        alpha: &[f64],
        beta: &[f64],
    ) -> Result<MeshBlend, BilinearError> {
        self.check_blend(db, alpha, Some(beta))?;
        let Some(mb) = self.mesh.as_ref() else {
            return Err(BilinearError::NoMeshBasis);
        };
        let ne = self.expressions;
        let sb: f64 = beta.iter().sum();
        let IdentityParts {
            b0,
            deltas,
            a,
            sa,
            in_span,
            through_basis,
        } = self.identity_parts(db, alpha);
        // M = sβ B_0 + Σ_{e≥1} β_e D_e.
        let mut base = b0.clone();
        base.iter_mut().for_each(|x| *x *= sb as f32);
        for e in 1..ne {
            let b = beta[e] as f32;
            if b != 0.0 {
                scatter_axpy(&mut base, b, &mb.active[e], deltas[e].as_flattened());
            }
        }
        let targets: Vec<Vec<[f32; 3]>> = (0..ne)
            .map(|e| {
                let mut t: Vec<f32> = b0.iter().zip(&base).map(|(b, m)| b - m).collect();
                if e > 0 {
                    scatter_axpy(&mut t, 1.0, &mb.active[e], deltas[e].as_flattened());
                }
                to_points(t)
            })
            .collect();
        // Landmarks in f64: the model is exact for its own α (sum 1, in the span).
        let landmarks = if in_span && (sa - 1.0).abs() <= 1e-12 {
            self.landmark_rows(&a, beta)
        } else {
            direct_landmarks(db, alpha, beta)
        };
        Ok(MeshBlend {
            base: to_points(base),
            targets,
            landmarks,
            through_basis,
        })
    }
}

/// Identity weights α in the model's coordinates.
struct Span {
    /// `a = U_rᵀ α`.
    a: Vec<f64>,
    /// `Σ α`.
    sa: f64,
    /// `α = (Σα/n)·1 + U_r a`.
    in_span: bool,
    /// In the span, with at least `r` non-zero weights: blend through the modes.
    through_basis: bool,
}

/// `B_0` and the `D_e` of some α, with its coefficients.
struct IdentityParts {
    b0: Vec<f32>,
    /// `D_e` on `A_e`, one offset per vertex of `A_e` (empty for e = 0).
    deltas: Vec<Vec<[f32; 3]>>,
    a: Vec<f64>,
    sa: f64,
    in_span: bool,
    through_basis: bool,
}

/// `Σ_i Σ_e α_i β_e L_{i,e}` over the non-zero weights.
fn direct_landmarks(db: &TemplateDb, alpha: &[f64], beta: &[f64]) -> [[f64; 3]; LANDMARK_COUNT] {
    let mut out = [[0.0; 3]; LANDMARK_COUNT];
    for (i, &a) in alpha.iter().enumerate() {
        for (e, &b) in beta.iter().enumerate() {
            let w = a * b;
            if w != 0.0 {
                for (o, p) in out.iter_mut().zip(db.landmarks(i, e)) {
                    for c in 0..3 {
                        o[c] += w * p[c];
                    }
                }
            }
        }
    }
    out
}

fn to_points(v: Vec<f32>) -> Vec<[f32; 3]> {
    v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

/// `y += a·x`, written so that it vectorises.
#[inline]
fn axpy32(y: &mut [f32], a: f32, x: &[f32]) {
    for (y, x) in y.iter_mut().zip(x) {
        *y += a * x;
    }
}

/// `y += Σ_k c_k·x_k` for the rows `x_k` of `modes` (`c.len() × y.len()`,
/// row-major): the same sums, rounded in the same order, as one [`axpy32`] per
/// mode, but four modes per pass over `y`, so `y` is read and written a
/// quarter as often.
///
/// # Panics
/// When `modes` holds fewer than `c.len()` rows of `y.len()` values.
fn add_combination32(y: &mut [f32], c: &[f32], modes: &[f32]) {
    let len = y.len();
    let mut quads = c.chunks_exact(4);
    let mut k = 0;
    for q in &mut quads {
        let x = |j: usize| &modes[(k + j) * len..(k + j + 1) * len];
        let (x0, x1, x2, x3) = (x(0), x(1), x(2), x(3));
        for ((((y, a), b), d), e) in y.iter_mut().zip(x0).zip(x1).zip(x2).zip(x3) {
            *y = (((*y + q[0] * a) + q[1] * b) + q[2] * d) + q[3] * e;
        }
        k += 4;
    }
    for &ck in quads.remainder() {
        axpy32(y, ck, &modes[k * len..(k + 1) * len]);
        k += 1;
    }
}

/// `y[3v + c] += a·x[3k + c]` for the k-th vertex v of `verts`.
#[inline]
fn scatter_axpy(y: &mut [f32], a: f32, verts: &[u32], x: &[f32]) {
    for (&v, d) in verts.iter().zip(x.chunks_exact(3)) {
        let o = 3 * v as usize;
        y[o] += a * d[0];
        y[o + 1] += a * d[1];
        y[o + 2] += a * d[2];
    }
}

/// The mean of each row of a column-major matrix, summed column by column.
pub(crate) fn row_means(m: &DMatrix<f64>) -> Vec<f64> {
    let mut s = vec![0.0; m.nrows()];
    if m.nrows() == 0 {
        return s;
    }
    for col in m.as_slice().chunks_exact(m.nrows()) {
        for (a, x) in s.iter_mut().zip(col) {
            *a += x;
        }
    }
    let n = m.ncols().max(1) as f64;
    s.iter_mut().for_each(|x| *x /= n);
    s
}

#[cfg(test)]
mod tests {
    use super::{add_combination32, axpy32};
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn a_combination_is_one_axpy_per_mode_to_the_bit(
            modes in 0usize..10,
            len in 0usize..40,
            seed in prop::collection::vec(-1.0f32..1.0, 10 * 40 + 10 + 40),
        ) {
            let (c, rest) = seed.split_at(10);
            let (y0, x) = rest.split_at(40);
            let (c, x, y0) = (&c[..modes], &x[..modes * len], &y0[..len]);
            let mut want = y0.to_vec();
            for (k, &ck) in c.iter().enumerate() {
                axpy32(&mut want, ck, &x[k * len..(k + 1) * len]);
            }
            let mut got = y0.to_vec();
            add_combination32(&mut got, c, x);
            let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            prop_assert_eq!(bits(&got), bits(&want));
        }
    }
}
