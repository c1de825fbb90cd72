//! The bilinear model of a template: a reduced identity basis (Tucker / HOSVD in
//! the identity mode) × the template's own expressions.
//!
//! # The model
//! Let `V_{i,e}` be the vertices of template mesh (identity i, expression e),
//! `n` identities and `E` expressions. Centre over identities per expression,
//! `D_{i,e} = V_{i,e} − V̄_e` with `V̄_e = (1/n) Σ_i V_{i,e}`, and take the SVD of the
//! identity-mode unfolding of the **landmark** part (the 68 landmark vertices of
//! all expressions, an `n × 204·E` matrix): `D_(id) = U Σ Wᵀ`. The columns of
//! `U` are orthogonal to `1` (the rows are centred). With `r` modes kept,
//!
//! ```text
//! α(a) = 1/n + U_r a,        Σ_i α_i = 1,
//! X(a, β) = Σ_e β_e (V̄_e + Σ_k a_k H_{k,e}),   H_{k,e} = Σ_i U_{ik} D_{i,e},
//! ```
//!
//! so `X(a, β) = Σ_i Σ_e α_i β_e V_{i,e}` exactly: the reduced model is the
//! template's bilinear blend with identity weights restricted to the top-r
//! identity modes (`‖H_k‖ = σ_k`). Template identity i has `a = U_rᵀ(δ_i − 1/n)`
//! (row i of `U_r`); over the template, `a` has mean 0 and covariance `I/n`
//! (`UᵀU = I`), the prior of the fit ([`crate::FitOptions::identity_prior`]).
//! At full rank (`r = n − 1`) every template face is reproduced.
//!
//! The expression mode is kept at full rank in the template's own expression
//! coordinates β (they are blendshapes: neutral first, non-negative weights
//! make sense for them).
//!
//! # Fast evaluation
//! Write `H_{k,e} = H_{k,0} + ΔH_{k,e}`. The identity-dependence of the
//! expression deltas, `ΔH` (an `r × 3S(E−1)` matrix), has low rank ρ in every
//! template we know (0 for the default template, whose expression deltas do not
//! depend on the identity; 12 for the synthetic one), so it is stored as
//! `ΔH = C Q` (eigen-decomposition of `ΔH ΔHᵀ`, modes below a relative
//! tolerance dropped). A linear solve in `a` then costs `ρ(E + r)·3S` to set up
//! instead of `r·E·3S`.
//!
//! The rows of the model are the 68 landmark vertices followed by the jaw
//! outline candidates ([`crate::contour`]).

use crate::BilinearError;
use crate::contour::{JAW_POINTS, build_strips};
use crate::regen::MeshBasis;
use dlm::LANDMARK_COUNT;
use nalgebra::{DMatrix, SymmetricEigen};
use template::TemplateDb;

/// Options of [`BilinearModel::from_template`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct BasisOptions {
    /// Identity modes kept (capped at `identities − 1`). Default 40: see the
    /// crate docs for the measurement.
    pub identity_rank: usize,
    /// Build the jaw outline candidate strips ([`crate::contour`]).
    pub jaw_outline: bool,
    /// Candidates per jaw point besides the fixed vertex. 18 by default (12
    /// before 2026-12-17; see [`Self::strip_reach`]).
    pub strip_candidates: usize,
    /// Half height of a strip's band, as a fraction of the 3D outer inter-ocular distance.
    pub strip_band_iod: f64,
    /// How far inwards a strip reaches, as a fraction of the jaw point's
    /// distance from the midline `|x_jaw|` on the mean neutral face (measured
    /// in the section plane, see [`crate::contour`]). 0.9 by default (0.6
    /// before 2026-12-17): at |yaw| > 30° the cheek's silhouette lies further
    /// in than 0.6 reached. Chosen with 18 candidates on hold-out seeds 7 and
    /// 11 (reach 0.6, 0.8, 0.9, 1.0; 12, 18, 24 candidates; band 0.03–0.08)
    /// with [`crate::FitOptions::outline_weight`] 0.5 (means of the two
    /// seeds' medians): the 3D error with the jaw on the outline 2.10 →
    /// 2.07 % and the larger pose error at |yaw| > 30° (outline) 2.49° →
    /// 2.41° against the old strips, the fixed-jaw cells within 0.01 points;
    /// with weight 1, 2.24 → 2.17 % and 3.02° → 2.64°. Confirmed on seeds 23
    /// and 2019 (see docs/measurements.md).
    pub strip_reach: f64,
    /// Build the mesh part for regeneration ([`BilinearModel::blend_mesh`]).
    pub mesh: bool,
    /// Relative tolerance below which a singular value of the identity-dependent
    /// expression deltas is treated as rounding and dropped.
    pub tolerance: f64,
}

impl Default for BasisOptions {
    fn default() -> Self {
        Self {
            identity_rank: 40,
            jaw_outline: true,
            strip_candidates: 18,
            strip_band_iod: 0.05,
            strip_reach: 0.9,
            mesh: true,
            tolerance: 1e-6,
        }
    }
}

impl BasisOptions {
    fn validate(&self) -> Result<(), BilinearError> {
        let bad = |m: String| Err(BilinearError::InvalidBasisOptions(m));
        if self.identity_rank == 0 {
            return bad("identity_rank must be ≥ 1".into());
        }
        if self.jaw_outline && self.strip_candidates == 0 {
            return bad("strip_candidates must be ≥ 1 with jaw_outline".into());
        }
        for (name, v, lo, hi) in [
            ("strip_band_iod", self.strip_band_iod, 0.0, 1.0),
            ("strip_reach", self.strip_reach, 0.0, 1.0),
            ("tolerance", self.tolerance, 0.0, 1e-2),
        ] {
            if !(v > lo && v <= hi) {
                return bad(format!("{name} = {v} must lie in ({lo}, {hi}]"));
            }
        }
        Ok(())
    }
}

/// A template as a bilinear model: see the module docs.
#[derive(Debug, Clone)]
pub struct BilinearModel {
    pub(crate) template: String,
    pub(crate) identities: usize,
    pub(crate) expressions: usize,
    pub(crate) vertex_count: usize,
    pub(crate) identity_names: Vec<String>,
    pub(crate) expression_names: Vec<String>,
    /// Identity modes kept.
    pub(crate) rank: usize,
    /// All `n − 1` singular values of the landmark identity unfolding, descending.
    pub(crate) spectrum: Vec<f64>,
    /// `U_r`, `n × r`, column-major.
    pub(crate) u: DMatrix<f64>,
    /// Vertex of each model row: 68 landmarks, then strip candidates.
    pub(crate) rows: Vec<u32>,
    /// Per jaw point, its candidate rows (the fixed landmark row first); empty
    /// when the point has no strip.
    pub(crate) strips: Vec<Vec<usize>>,
    /// `V̄_e` at the rows: `E × 3S`.
    pub(crate) mean: Vec<f64>,
    /// `H_{k,0}`: `r × 3S`.
    pub(crate) h0: Vec<f64>,
    /// Rank ρ of `ΔH`.
    pub(crate) rho: usize,
    /// `C`: `r × ρ`, row-major (`c[k·ρ + m]`).
    pub(crate) c: Vec<f64>,
    /// `Q`: `ρ × E × 3S` (block e = 0 is zero).
    pub(crate) q: Vec<f64>,
    /// The 3D outer inter-ocular distance of the mean neutral face.
    pub(crate) iod: f64,
    pub(crate) mesh: Option<MeshBasis>,
    /// The unit depth mode `d̂` (`crate::prior`), derived from `mean` and
    /// `h0` when the model is built or read.
    pub(crate) depth: Option<Vec<f64>>,
}

impl BilinearModel {
    /// Builds the model of `db`.
    ///
    /// # Panics
    /// When [`BilinearModel::try_from_template`] fails.
    #[must_use]
    pub fn from_template(db: &TemplateDb, options: &BasisOptions) -> Self {
        match Self::try_from_template(db, options) {
            Ok(m) => m,
            Err(e) => panic!("BilinearModel::from_template: {e}"),
        }
    }

    /// Builds the model of `db` (see the module docs).
    ///
    /// # Errors
    /// [`BilinearError::InvalidBasisOptions`]; [`BilinearError::DegenerateTemplate`]
    /// when the template has fewer than two identities or its landmarks do not
    /// vary between identities.
    pub fn try_from_template(
        db: &TemplateDb,
        options: &BasisOptions,
    ) -> Result<Self, BilinearError> {
        options.validate()?;
        let (n, ne) = (db.identity_count(), db.expression_count());
        let degenerate = |problem: String| BilinearError::DegenerateTemplate {
            template: db.name().to_owned(),
            problem,
        };
        if n < 2 {
            return Err(degenerate(format!(
                "{n} identity: a bilinear model needs at least two"
            )));
        }
        // The landmark unfolding, centred per column.
        let cols = 3 * LANDMARK_COUNT * ne;
        let mut d = DMatrix::<f64>::zeros(n, cols);
        for i in 0..n {
            for e in 0..ne {
                for (j, p) in db.landmarks(i, e).iter().enumerate() {
                    for c in 0..3 {
                        d[(i, (e * LANDMARK_COUNT + j) * 3 + c)] = p[c];
                    }
                }
            }
        }
        for mut col in d.column_iter_mut() {
            let m = col.mean();
            col.add_scalar_mut(-m);
        }
        let mut gram = &d * d.transpose();
        let trace = gram.trace();
        if !(trace > 0.0 && trace.is_finite()) {
            return Err(degenerate(
                "the landmarks are the same for every identity".into(),
            ));
        }
        // The direction 1 (eigenvalue 0 of the centred Gram matrix) is lifted
        // above every other so that the kept modes are exactly orthogonal to it.
        gram.add_scalar_mut(2.0 * trace / n as f64);
        let eig = SymmetricEigen::new(gram);
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
        let order = &order[1..];
        let spectrum: Vec<f64> = order
            .iter()
            .map(|&k| eig.eigenvalues[k].max(0.0).sqrt())
            .collect();
        let rank = options.identity_rank.min(n - 1);
        let u = DMatrix::from_fn(n, rank, |i, k| eig.eigenvectors[(i, order[k])]);

        // Rows: landmarks, then strip candidates.
        let mean_neutral: Vec<[f64; 3]> = mean_mesh(db, 0);
        let lm = db.landmark_vertices();
        let iod = {
            let (a, b) = (mean_neutral[lm[36] as usize], mean_neutral[lm[45] as usize]);
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        };
        if !(iod > 0.0) {
            return Err(degenerate(
                "the outer eye corners (36, 45) of the mean face coincide".into(),
            ));
        }
        let mut rows: Vec<u32> = lm.to_vec();
        let mut strips = vec![Vec::new(); JAW_POINTS];
        if options.jaw_outline {
            for (j, cands) in build_strips(&mean_neutral, lm, iod, options)
                .into_iter()
                .enumerate()
            {
                if cands.is_empty() {
                    continue;
                }
                let mut s = vec![j];
                for v in cands {
                    s.push(rows.len());
                    rows.push(v);
                }
                strips[j] = s;
            }
        }
        let s3 = 3 * rows.len();

        // V̄_e and H_{k,e} at the rows (f64): Hᵀ (E·3S × r) = (D − V̄ 1ᵀ) U,
        // D column i = identity i at every expression and row.
        let mut dt = DMatrix::<f64>::zeros(ne * s3, n);
        for (i, mut col) in dt.column_iter_mut().enumerate() {
            for e in 0..ne {
                row_values(
                    db,
                    i,
                    e,
                    &rows,
                    &mut col.as_mut_slice()[e * s3..(e + 1) * s3],
                );
            }
        }
        let mean = crate::regen::row_means(&dt);
        for mut col in dt.column_iter_mut() {
            for (x, m) in col.iter_mut().zip(&mean) {
                *x -= m;
            }
        }
        let ht = &dt * &u;
        drop(dt);
        // Column k of Hᵀ is H_k in the layout h[(k·E + e)·3S + off].
        let h: Vec<f64> = ht.as_slice().to_vec();
        // H_{k,0} and the low-rank ΔH = C Q.
        let mut h0 = vec![0.0; rank * s3];
        for k in 0..rank {
            h0[k * s3..(k + 1) * s3].copy_from_slice(&h[k * ne * s3..(k * ne + 1) * s3]);
        }
        let dh = DMatrix::from_fn(rank, ne * s3, |k, col| {
            let (e, off) = (col / s3, col % s3);
            h[(k * ne + e) * s3 + off] - h[k * ne * s3 + off]
        });
        let energy: f64 = h.iter().map(|x| x * x).sum();
        let (rho, c, q) = low_rank(&dh, options.tolerance * options.tolerance * energy);
        let mesh = if options.mesh {
            Some(MeshBasis::build(db, &u, options.tolerance))
        } else {
            None
        };
        Ok(Self::with_depth_mode(Self {
            template: db.name().to_owned(),
            identities: n,
            expressions: ne,
            vertex_count: db.vertex_count(),
            identity_names: db.identity_names().to_vec(),
            expression_names: db.expression_names().to_vec(),
            rank,
            spectrum,
            u,
            rows,
            strips,
            mean,
            h0,
            rho,
            c,
            q,
            iod,
            mesh,
            depth: None,
        }))
    }

    /// The template's name.
    #[must_use]
    pub fn template_name(&self) -> &str {
        &self.template
    }
    /// Whether every stored number is finite (a model built from a damaged
    /// template, e.g. a NaN vertex, is not; it must not be stored or used).
    #[must_use]
    pub fn is_finite(&self) -> bool {
        let f64s = [&self.mean, &self.h0, &self.c, &self.q, &self.spectrum];
        let mesh_ok = self.mesh.as_ref().is_none_or(|m| {
            m.nbar.iter().chain(&m.g).all(|x| x.is_finite())
                && m.dbar.iter().chain(&m.dq).flatten().all(|x| x.is_finite())
                && m.w.iter().all(|x| x.is_finite())
        });
        mesh_ok
            && self.iod.is_finite()
            && self.u.iter().all(|x| x.is_finite())
            && f64s.iter().all(|v| v.iter().all(|x| x.is_finite()))
    }

    /// Template identities `n`.
    #[must_use]
    pub fn identity_count(&self) -> usize {
        self.identities
    }
    /// Template expressions `E`.
    #[must_use]
    pub fn expression_count(&self) -> usize {
        self.expressions
    }
    /// The template's identity names.
    #[must_use]
    pub fn identity_names(&self) -> &[String] {
        &self.identity_names
    }
    /// The template's expression names.
    #[must_use]
    pub fn expression_names(&self) -> &[String] {
        &self.expression_names
    }
    /// Identity modes kept, `r`.
    #[must_use]
    pub fn identity_rank(&self) -> usize {
        self.rank
    }
    /// All `n − 1` singular values σ_k of the landmark identity unfolding, descending.
    #[must_use]
    pub fn singular_values(&self) -> &[f64] {
        &self.spectrum
    }
    /// The rank ρ of the identity-dependent part of the expression deltas at the
    /// model rows (0 when the template's expressions are identity-independent deltas).
    #[must_use]
    pub fn expression_coupling_rank(&self) -> usize {
        self.rho
    }
    /// Whether the model has jaw outline strips.
    #[must_use]
    pub fn has_jaw_outline(&self) -> bool {
        self.strips.iter().any(|s| !s.is_empty())
    }
    /// The candidate vertices of jaw point `j` (0–16), the fixed landmark vertex
    /// first; empty when the point has no strip, `None` when `j ≥ 17`.
    #[must_use]
    pub fn jaw_candidates(&self, j: usize) -> Option<Vec<u32>> {
        self.strips
            .get(j)
            .map(|s| s.iter().map(|&r| self.rows[r]).collect())
    }
    /// The 3D outer inter-ocular distance of the mean neutral face (template units).
    #[must_use]
    pub fn mean_inter_ocular(&self) -> f64 {
        self.iod
    }

    /// Identity weights `α = 1/n + U_r a` (one per template identity, summing to 1).
    ///
    /// # Panics
    /// When `a.len() ≠ r`; see [`BilinearModel::try_identity_weights`].
    #[must_use]
    pub fn identity_weights(&self, a: &[f64]) -> Vec<f64> {
        match self.try_identity_weights(a) {
            Ok(w) => w,
            Err(e) => panic!("BilinearModel::identity_weights: {e}"),
        }
    }

    /// [`BilinearModel::identity_weights`] for coefficients from a user.
    ///
    /// # Errors
    /// [`BilinearError::InvalidWeights`] when `a` does not have `r` entries or
    /// has a non-finite one.
    pub fn try_identity_weights(&self, a: &[f64]) -> Result<Vec<f64>, BilinearError> {
        check_weights("identity coefficient", a, self.rank)?;
        let n = self.identities;
        Ok((0..n)
            .map(|i| 1.0 / n as f64 + (0..self.rank).map(|k| self.u[(i, k)] * a[k]).sum::<f64>())
            .collect())
    }

    /// The identity coefficients `a = U_rᵀ α` of identity weights α (the least
    /// squares coordinates of `α − (Σα/n)·1` in the kept modes).
    ///
    /// # Errors
    /// [`BilinearError::InvalidWeights`] when `alpha` has the wrong length or a
    /// non-finite entry.
    pub fn identity_coefficients(&self, alpha: &[f64]) -> Result<Vec<f64>, BilinearError> {
        check_weights("identity", alpha, self.identities)?;
        Ok((0..self.rank)
            .map(|k| {
                (0..self.identities)
                    .map(|i| self.u[(i, k)] * alpha[i])
                    .sum()
            })
            .collect())
    }

    /// Number of model rows (68 landmarks + strip candidates).
    pub(crate) fn row_count(&self) -> usize {
        self.rows.len()
    }

    /// All rows of the model.
    pub(crate) fn full_view(&self) -> RowView<'_> {
        RowView {
            s3: 3 * self.row_count(),
            mean: &self.mean,
            h0: &self.h0,
            q: &self.q,
        }
    }

    /// The model restricted to `rows` (in that order).
    pub(crate) fn subset(&self, rows: &[usize]) -> RowData {
        let (s3, t3) = (3 * self.row_count(), 3 * rows.len());
        // Block b's rows in order: `out[b·t3 + 3j ..][..3]` is row `rows[j]`
        // of block b, written once (no zero fill first).
        // Runs of consecutive rows (the 68 landmark rows, apart from re-picked
        // jaw points, are rows 0..68) are copied as one slice.
        let mut runs: Vec<(usize, usize)> = Vec::new();
        for &r in rows {
            match runs.last_mut() {
                Some((start, len)) if *start + *len == r => *len += 1,
                _ => runs.push((r, 1)),
            }
        }
        let gather = |src: &[f64], blocks: usize| {
            let mut out = Vec::with_capacity(blocks * t3);
            for block in src.chunks_exact(s3).take(blocks) {
                for &(start, len) in &runs {
                    out.extend_from_slice(&block[3 * start..3 * (start + len)]);
                }
            }
            out
        };
        RowData {
            s3: t3,
            mean: gather(&self.mean, self.expressions),
            h0: gather(&self.h0, self.rank),
            q: gather(&self.q, self.rho * self.expressions),
        }
    }

    /// Moves `data`, [`BilinearModel::subset`] at rows `old`, to rows `rows`
    /// (as many), re-gathering only the positions whose row changed: a jaw
    /// re-pick moves a few of the 68 rows, not all of them.
    pub(crate) fn update_subset(&self, data: &mut RowData, old: &[usize], rows: &[usize]) {
        debug_assert_eq!(old.len(), rows.len());
        let (s3, t3) = (3 * self.row_count(), data.s3);
        let moved: Vec<(usize, usize)> = old
            .iter()
            .zip(rows)
            .enumerate()
            .filter(|(_, (o, r))| o != r)
            .map(|(j, (_, &r))| (j, r))
            .collect();
        if moved.is_empty() {
            return;
        }
        let scatter = |dst: &mut [f64], src: &[f64]| {
            for (d, s) in dst.chunks_exact_mut(t3).zip(src.chunks_exact(s3)) {
                for &(j, r) in &moved {
                    d[3 * j..3 * j + 3].copy_from_slice(&s[3 * r..3 * r + 3]);
                }
            }
        };
        scatter(&mut data.mean, &self.mean);
        scatter(&mut data.h0, &self.h0);
        scatter(&mut data.q, &self.q);
    }

    /// `Y_k(β) = Σ_e β_e H_{k,e}` at the rows of `v` into `y` (`r × 3S`) and the base
    /// `Σ_e β_e V̄_e` into `base` (`3S`). `β` sums to `sb`.
    pub(crate) fn identity_columns(
        &self,
        v: &RowView<'_>,
        beta: &[f64],
        y: &mut [f64],
        base: &mut [f64],
    ) {
        let s3 = v.s3;
        let sb: f64 = beta.iter().sum();
        combine(base, beta, v.mean);
        for (yk, hk) in y.chunks_exact_mut(s3).zip(v.h0.chunks_exact(s3)) {
            for (y, h) in yk.iter_mut().zip(hk) {
                *y = sb * h;
            }
        }
        if self.rho > 0 {
            // Qβ_m = Σ_e β_e Q_{m,e}, then Y += C Qβ.
            let mut qb = vec![0.0; self.rho * s3];
            let len = self.expressions * s3;
            for (qm, q) in qb.chunks_exact_mut(s3).zip(v.q.chunks_exact(len)) {
                axpy_terms(
                    qm,
                    beta.iter()
                        .zip(q.chunks_exact(s3))
                        .skip(1)
                        .filter(|(b, _)| **b != 0.0)
                        .map(|(&b, q)| (b, q)),
                );
            }
            // Yᵀ (3S × r, column-major = y) += Qβᵀ (3S × ρ) · Cᵀ (ρ × r): one GEMM.
            let qbv = nalgebra::DMatrixView::from_slice(&qb, s3, self.rho);
            let ct = nalgebra::DMatrixView::from_slice(&self.c, self.rho, self.rank);
            let mut yv = nalgebra::DMatrixViewMut::from_slice(y, s3, self.rank);
            yv.gemm(1.0, &qbv, &ct, 1.0);
        }
    }

    /// `Z_e(a) = V̄_e + Σ_k a_k H_{k,e}` at the rows of `v` into `z` (`E × 3S`).
    pub(crate) fn expression_columns(&self, v: &RowView<'_>, a: &[f64], z: &mut [f64]) {
        let s3 = v.s3;
        let mut id = vec![0.0; s3];
        axpy_terms(
            &mut id,
            a.iter().zip(v.h0.chunks_exact(s3)).map(|(&ak, h)| (ak, h)),
        );
        let g: Vec<f64> = (0..self.rho)
            .map(|m| {
                (0..self.rank)
                    .map(|k| self.c[k * self.rho + m] * a[k])
                    .sum()
            })
            .collect();
        for e in 0..self.expressions {
            let ze = &mut z[e * s3..(e + 1) * s3];
            for ((z, m), i) in ze.iter_mut().zip(&v.mean[e * s3..(e + 1) * s3]).zip(&id) {
                *z = m + i;
            }
        }
        // Σ_m g_m Q_m over all expressions at once (Q_{m,0} = 0): long axpys.
        let len = self.expressions * s3;
        axpy_terms(
            z,
            g.iter().zip(v.q.chunks_exact(len)).map(|(&gm, q)| (gm, q)),
        );
    }

    /// The model at the rows of `v`, `X(a, β)` (`3S`), evaluated directly as
    /// `Σ_e β_e V̄_e + (Σ_e β_e) Σ_k a_k H_{k,0} + Σ_m g_m Σ_{e≥1} β_e Q_{m,e}`
    /// (`g = Cᵀa`): no `E × 3S` intermediate, zero weights skipped. A shorter
    /// `x` takes the first `x.len() / 3` rows only.
    pub(crate) fn evaluate_rows(&self, v: &RowView<'_>, a: &[f64], beta: &[f64], x: &mut [f64]) {
        self.evaluate_row_range(v, a, beta, 0..x.len() / 3, x);
    }

    /// [`Self::evaluate_rows`] at the rows `rows` of `v` only, into `x`
    /// (`3·rows.len()`): each entry the same sum in the same order, so the
    /// same to the bit as the whole evaluation's.
    pub(crate) fn evaluate_row_range(
        &self,
        v: &RowView<'_>,
        a: &[f64],
        beta: &[f64],
        rows: std::ops::Range<usize>,
        x: &mut [f64],
    ) {
        let (s3, start, len) = (v.s3, 3 * rows.start, x.len());
        debug_assert!(len == 3 * rows.len() && start + len <= s3);
        let block = |b: usize| b * s3 + start..b * s3 + start + len;
        x.fill(0.0);
        let sb: f64 = beta.iter().sum();
        let means = beta
            .iter()
            .enumerate()
            .filter(|&(_, &b)| b != 0.0)
            .map(|(e, &b)| (b, &v.mean[block(e)]));
        let modes = a
            .iter()
            .enumerate()
            .filter(|&(_, &ak)| ak != 0.0)
            .map(|(k, &ak)| (sb * ak, &v.h0[block(k)]));
        let coupled = (0..self.rho).flat_map(|m| {
            let gm: f64 = (0..self.rank)
                .map(|k| self.c[k * self.rho + m] * a[k])
                .sum();
            beta.iter()
                .enumerate()
                .skip(1)
                .filter(|&(_, &b)| b != 0.0)
                .map(move |(e, &b)| (gm * b, &v.q[block(m * self.expressions + e)]))
        });
        axpy_terms(x, means.chain(modes).chain(coupled));
    }

    /// `X(a, β)` at the 68 landmark rows only (the first rows of the model).
    pub(crate) fn landmark_rows(&self, a: &[f64], beta: &[f64]) -> [[f64; 3]; LANDMARK_COUNT] {
        let mut x = [0.0; 3 * LANDMARK_COUNT];
        self.evaluate_rows(&self.full_view(), a, beta, &mut x);
        std::array::from_fn(|j| [x[3 * j], x[3 * j + 1], x[3 * j + 2]])
    }

    /// The 68 landmarks `X(a, β)` of identity coefficients `a` and expression
    /// weights `β` in the template head frame.
    ///
    /// # Errors
    /// [`BilinearError::InvalidWeights`] when `a` does not have `r` entries or `β`
    /// not `E`, or either has a non-finite entry.
    pub fn landmarks(
        &self,
        a: &[f64],
        beta: &[f64],
    ) -> Result<[[f64; 3]; LANDMARK_COUNT], BilinearError> {
        check_weights("identity coefficient", a, self.rank)?;
        check_weights("expression", beta, self.expressions)?;
        Ok(self.landmark_rows(a, beta))
    }
}

/// The model data at some rows: `V̄_e` (`E × 3S`), `H_{k,0}` (`r × 3S`), `Q` (`ρ·E × 3S`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct RowView<'a> {
    pub s3: usize,
    pub mean: &'a [f64],
    pub h0: &'a [f64],
    pub q: &'a [f64],
}

/// Owned [`RowView`] data (see [`BilinearModel::subset`]).
#[derive(Debug, Clone)]
pub(crate) struct RowData {
    pub s3: usize,
    pub mean: Vec<f64>,
    pub h0: Vec<f64>,
    pub q: Vec<f64>,
}

impl RowData {
    pub(crate) fn view(&self) -> RowView<'_> {
        RowView {
            s3: self.s3,
            mean: &self.mean,
            h0: &self.h0,
            q: &self.q,
        }
    }
}

/// Checks a weight vector's length and finiteness.
pub(crate) fn check_weights(
    kind: &'static str,
    w: &[f64],
    len: usize,
) -> Result<(), BilinearError> {
    if w.len() != len {
        return Err(BilinearError::InvalidWeights {
            kind,
            problem: format!("{} values for {len}", w.len()),
        });
    }
    if let Some(k) = w.iter().position(|x| !x.is_finite()) {
        return Err(BilinearError::InvalidWeights {
            kind,
            problem: format!("entry {k} = {} is not finite", w[k]),
        });
    }
    Ok(())
}

/// `y += a·x`.
#[inline]
pub(crate) fn axpy(y: &mut [f64], a: f64, x: &[f64]) {
    for (y, x) in y.iter_mut().zip(x) {
        *y += a * x;
    }
}

/// `y += Σ_k c_k x_k` over `terms` in order: the same sums in the same order as
/// one [`axpy`] per term, so the same to the bit, but four terms per pass over
/// `y`, which is read and written a quarter as often.
pub(crate) fn axpy_terms<'a>(y: &mut [f64], terms: impl IntoIterator<Item = (f64, &'a [f64])>) {
    let mut quad: [(f64, &[f64]); 4] = [(0.0, &[]); 4];
    let mut n = 0;
    for t in terms {
        quad[n] = t;
        n += 1;
        if n == 4 {
            let [(c0, x0), (c1, x1), (c2, x2), (c3, x3)] = quad;
            for ((((y, a), b), d), e) in y.iter_mut().zip(x0).zip(x1).zip(x2).zip(x3) {
                *y = (((*y + c0 * a) + c1 * b) + c2 * d) + c3 * e;
            }
            n = 0;
        }
    }
    for &(c, x) in &quad[..n] {
        axpy(y, c, x);
    }
}

/// `y = Σ_e c_e x_e` over the `y.len()`-long blocks `x_e` of `blocks`, the
/// zero weights skipped ([`axpy_terms`] in block order).
pub(crate) fn combine(y: &mut [f64], weights: &[f64], blocks: &[f64]) {
    y.fill(0.0);
    let len = y.len();
    axpy_terms(
        y,
        weights
            .iter()
            .zip(blocks.chunks_exact(len))
            .filter(|(c, _)| **c != 0.0)
            .map(|(&c, x)| (c, x)),
    );
}

/// Mean over identities of mesh (·, e), f64.
#[must_use]
pub fn mean_mesh(db: &TemplateDb, e: usize) -> Vec<[f64; 3]> {
    let n = db.identity_count();
    let mut m = vec![[0.0; 3]; db.vertex_count()];
    for i in 0..n {
        for (m, p) in m.iter_mut().zip(db.vertices(i, e)) {
            m[0] += f64::from(p[0]);
            m[1] += f64::from(p[1]);
            m[2] += f64::from(p[2]);
        }
    }
    for p in &mut m {
        *p = p.map(|c| c / n as f64);
    }
    m
}

/// The values at the model rows of mesh (i, e): the 68 landmarks from the
/// template's f64 landmarks, the other rows from its f32 vertices
/// (`x` holds `3·rows.len()` values).
pub fn row_values(db: &TemplateDb, i: usize, e: usize, rows: &[u32], x: &mut [f64]) {
    let lm = db.landmarks(i, e);
    let v = db.vertices(i, e);
    for (r, &vert) in rows.iter().enumerate() {
        let p = if r < LANDMARK_COUNT {
            lm[r]
        } else {
            v[vert as usize].map(f64::from)
        };
        x[3 * r..3 * r + 3].copy_from_slice(&p);
    }
}

/// `M ≈ C Q` for an `r × N` matrix: `C` the eigenvectors of `M Mᵀ` whose
/// eigenvalues exceed `threshold` (row-major `r × ρ`), `Q = Cᵀ M` (`ρ × N`).
fn low_rank(m: &DMatrix<f64>, threshold: f64) -> (usize, Vec<f64>, Vec<f64>) {
    let r = m.nrows();
    let eig = SymmetricEigen::new(m * m.transpose());
    let mut keep: Vec<usize> = (0..r).filter(|&k| eig.eigenvalues[k] > threshold).collect();
    keep.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let rho = keep.len();
    let cmat = DMatrix::from_fn(r, rho, |k, j| eig.eigenvectors[(k, keep[j])]);
    let q = cmat.transpose() * m;
    let mut c = vec![0.0; r * rho];
    for k in 0..r {
        for j in 0..rho {
            c[k * rho + j] = cmat[(k, j)];
        }
    }
    // Row-major Q: ρ × N.
    let mut qv = vec![0.0; rho * m.ncols()];
    for j in 0..rho {
        for col in 0..m.ncols() {
            qv[j * m.ncols() + col] = q[(j, col)];
        }
    }
    (rho, c, qv)
}

#[cfg(test)]
mod tests {
    use super::{BasisOptions, BilinearModel, RowData, axpy, axpy_terms};
    use proptest::prelude::*;
    use template::synthetic::{SyntheticSpec, generate};

    fn parts(d: &RowData) -> (usize, &[f64], &[f64], &[f64]) {
        (d.s3, &d.mean, &d.h0, &d.q)
    }

    proptest! {
        /// Four terms per pass are one axpy per term, to the bit.
        #[test]
        fn a_sum_of_terms_is_one_axpy_per_term_to_the_bit(
            c in proptest::collection::vec(-3.0f64..3.0, 0..10),
            y0 in proptest::collection::vec(-1.0f64..1.0, 1..40),
            seed in 0u64..1000,
        ) {
            let len = y0.len();
            let xs: Vec<Vec<f64>> = (0..c.len())
                .map(|k| (0..len).map(|i| (((seed + 31 * k as u64 + 7 * i as u64) % 97) as f64 - 48.0) / 17.0).collect())
                .collect();
            let mut want = y0.clone();
            for (ck, x) in c.iter().zip(&xs) {
                axpy(&mut want, *ck, x);
            }
            let mut got = y0;
            axpy_terms(&mut got, c.iter().zip(&xs).map(|(&ck, x)| (ck, &x[..])));
            prop_assert_eq!(got.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), want.iter().map(|v| v.to_bits()).collect::<Vec<_>>());
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        /// The model at a range of rows is those rows of the whole
        /// evaluation, to the bit.
        #[test]
        fn a_row_range_is_those_rows_of_the_whole_evaluation_to_the_bit(
            a in proptest::collection::vec(-2.0f64..2.0, 9),
            beta in proptest::collection::vec(-0.5f64..1.0, 6),
            start in 0usize..10_000,
            len in 0usize..200,
        ) {
            let db = generate(&SyntheticSpec::new(10, 6, 5).with_vertices(500));
            let m = BilinearModel::from_template(&db, &BasisOptions::default());
            prop_assert!(m.rho > 0 && m.row_count() > 68, "a model with coupling and strips");
            let a = &a[..m.rank];
            let n = m.row_count();
            let start = start % n;
            let end = (start + len).min(n);
            let mut whole = vec![0.0; 3 * n];
            m.evaluate_rows(&m.full_view(), a, &beta, &mut whole);
            let mut part = vec![f64::NAN; 3 * (end - start)];
            m.evaluate_row_range(&m.full_view(), a, &beta, start..end, &mut part);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            prop_assert_eq!(bits(&part), bits(&whole[3 * start..3 * end]));
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        /// A subset holds its rows of every block, and moving one to new rows
        /// in place gathers what a fresh subset of those rows gathers, for
        /// rows moved, kept and swapped.
        #[test]
        fn a_subset_and_an_updated_subset_hold_their_rows(
            picks in proptest::collection::vec((0usize..68, 0usize..1000), 0..12),
        ) {
            let db = generate(&SyntheticSpec::new(10, 6, 5).with_vertices(500));
            let m = BilinearModel::from_template(&db, &BasisOptions::default());
            prop_assert!(m.rho > 0 && m.row_count() > 68, "a model with coupling and strips");
            let old: Vec<usize> = (0..68).collect();
            let mut rows = old.clone();
            for (j, r) in picks {
                rows[j] = r % m.row_count();
            }
            let mut data = m.subset(&old);
            m.update_subset(&mut data, &old, &rows);
            let fresh = m.subset(&rows);
            prop_assert_eq!(parts(&data), parts(&fresh));
            // And a subset is its rows, block by block.
            let s3 = 3 * m.row_count();
            for (sub, full) in [(&fresh.mean, &m.mean), (&fresh.h0, &m.h0), (&fresh.q, &m.q)] {
                prop_assert_eq!(sub.len() / fresh.s3, full.len() / s3);
                for (b, block) in sub.chunks_exact(fresh.s3).enumerate() {
                    for (j, &r) in rows.iter().enumerate() {
                        prop_assert_eq!(&block[3 * j..3 * j + 3], &full[b * s3 + 3 * r..b * s3 + 3 * r + 3]);
                    }
                }
            }
        }
    }
}
