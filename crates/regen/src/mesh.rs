//! Regeneration (Algorithm 2): the mesh of a fit, posed into the photo's camera frame.
//!
//! # The regenerated mesh
//! With identity weights α (one per template identity) and expression weights β
//! (one per template expression), the fitted mesh in the template head frame is
//!
//! ```text
//! M(α, β) = Σ_i Σ_e α_i β_e V_{i,e}
//! ```
//!
//! where `V_{i,e}` are the vertices of template mesh (identity i, expression e).
//! This is Algorithm 2's replay in closed form: every geodesic step of the path
//! search is a step of the weight vectors (see `psks`'s `path` module docs), so the recorded
//! path ends at exactly these weights. The bilinear form factors as
//! `M = Σ_e β_e B_e` with the *identity blends* `B_e = Σ_i α_i V_{i,e}` —
//! Algorithm 2's "facial expression set FL" of the fitted identity — which are
//! also the mesh's morph targets.
//!
//! The blends go through the [`FaceModel`] trait (any model, any real
//! weights; zero weights cost nothing), never through a fitting method. The
//! morph targets are the sparse offsets `B_e − B_0` of
//! [`FaceModel::try_expression_offsets`], which a model with a reduced
//! identity basis implements on each expression's precomputed support at a
//! cost independent of how many identity weights are non-zero (e.g. `bilinear::ReducedFaceModel`, what the
//! `psks-prior` fitter hands out as its face model): regen itself depends on
//! `model` only.
//!
//! # Posing
//! The output mesh lives in the photo's camera frame in glTF axes (+x right,
//! +y up, +z toward the camera, metres): `v_out = R_head · v`. With the camera
//! convention of [`model::Camera`] (`pixel = s · P · F · R_head · X + t`,
//! `F = diag(1, −1, −1)`), an output vertex `(x, y, z)` lands on pixel
//! `(s·x + t_x, −s·y + t_y)`: that is [`image_from_model`].
//!
//! # Precision
//! Positions are stored as f32 (what glTF stores); the 68 landmark vertices are
//! also kept in f64 ([`FaceMesh::landmarks`]), accumulated from the template's
//! f64 landmarks, so the fitted landmarks are reproduced to rounding error.

use crate::RegenError;
use dlm::LANDMARK_COUNT;
use model::{FaceModel, Fit};
use nalgebra::{Matrix3, Rotation3, Vector3};
use template::TemplateDb;

/// A 2×4 matrix taking a homogeneous output-mesh vertex `(x, y, z, 1)` to image pixels.
pub type ImageFromModel = [[f64; 4]; 2];

/// Below this (metres) a morph delta component counts as zero. A face is
/// about 0.2 m across, so this is 5·10⁻⁷ of its size — far below anything
/// visible, and above the f32 rounding of a blend difference (~1e-8) — so a
/// vertex whose delta is below it in every component is stored as not moving.
pub const ZERO_DELTA: f32 = 1e-7;

/// One morph target's POSITION deltas, sparse: the vertices it moves (strictly
/// increasing indices) and their deltas; every other vertex has delta zero.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TargetDelta {
    indices: Vec<u32>,
    values: Vec<[f32; 3]>,
}

impl TargetDelta {
    /// The sparse form of a dense delta list: the vertices with a component
    /// above [`ZERO_DELTA`] in magnitude.
    #[must_use]
    pub fn from_dense(deltas: &[[f32; 3]]) -> Self {
        let mut t = Self::default();
        for (i, d) in deltas.iter().enumerate() {
            t.push(i as u32, *d);
        }
        t
    }
    /// The sparse list `(vertices, deltas)` of a [`FaceModel`]'s expression
    /// offsets, without the vertices that do not move (below [`ZERO_DELTA`]).
    fn try_from_sparse(
        vertices: Vec<u32>,
        deltas: Vec<[f32; 3]>,
        vertex_count: usize,
    ) -> Result<Self, RegenError> {
        let increasing = vertices.windows(2).all(|w| w[0] < w[1]);
        if vertices.len() != deltas.len()
            || !increasing
            || vertices.last().is_some_and(|&l| l as usize >= vertex_count)
        {
            return Err(RegenError::InvalidFit(
                "the model's expression offsets are not increasing vertices with one offset each"
                    .to_owned(),
            ));
        }
        let (mut indices, mut values) = (vertices, deltas);
        // Usually every offset moves: nothing to remove (checked branch-free).
        if values.iter().fold(true, |all, &d| all & moves(d)) {
            return Ok(Self { indices, values });
        }
        let first = values
            .iter()
            .position(|&d| !moves(d))
            .unwrap_or(values.len());
        // Branch-free compaction from there: every entry is copied to `kept`,
        // which advances only past the moving ones (kept ≤ k, so nothing
        // unread is overwritten).
        let mut kept = first;
        for k in first..indices.len() {
            let (i, d) = (indices[k], values[k]);
            indices[kept] = i;
            values[kept] = d;
            kept += usize::from(moves(d));
        }
        indices.truncate(kept);
        values.truncate(kept);
        Ok(Self { indices, values })
    }
    /// Appends vertex `i`'s delta when it moves (callers push in increasing `i`).
    fn push(&mut self, i: u32, d: [f32; 3]) {
        if moves(d) {
            debug_assert!(self.indices.last().is_none_or(|&l| l < i));
            self.indices.push(i);
            self.values.push(d);
        }
    }
    /// The moved vertices, strictly increasing.
    #[must_use]
    pub fn indices(&self) -> &[u32] {
        &self.indices
    }
    /// The delta of each moved vertex (same order as [`TargetDelta::indices`]).
    #[must_use]
    pub fn values(&self) -> &[[f32; 3]] {
        &self.values
    }
    /// True when the target moves no vertex.
    #[must_use]
    pub fn is_zero(&self) -> bool {
        self.indices.is_empty()
    }
    /// The delta of vertex `i` (zero when it does not move).
    #[must_use]
    pub fn get(&self, i: u32) -> [f32; 3] {
        self.indices
            .binary_search(&i)
            .map_or([0.0; 3], |k| self.values[k])
    }
    /// The dense form: one delta per vertex of `vertices`.
    ///
    /// # Panics
    /// When an index is ≥ `vertices`.
    #[must_use]
    pub fn to_dense(&self, vertices: usize) -> Vec<[f32; 3]> {
        let mut out = vec![[0.0; 3]; vertices];
        for (&i, v) in self.indices.iter().zip(&self.values) {
            out[i as usize] = *v;
        }
        out
    }
    /// `out[i] += w · delta_i` for the moved vertices.
    fn add_to(&self, w: f32, out: &mut [[f32; 3]]) {
        for (&i, v) in self.indices.iter().zip(&self.values) {
            let o = &mut out[i as usize];
            for k in 0..3 {
                o[k] += w * v[k];
            }
        }
    }
    /// Appends the seam copies of a laid-out mesh: copy `j` (vertex `n + j`)
    /// of original `duplicates[j]` repeats its delta.
    pub(crate) fn extend_with_copies(&mut self, n: usize, duplicates: &[u32]) {
        for (j, &o) in duplicates.iter().enumerate() {
            let d = self.get(o);
            self.push((n + j) as u32, d);
        }
    }
    /// The deltas rotated by `r`.
    pub(crate) fn rotate(&mut self, r: &Matrix3<f32>) {
        for v in &mut self.values {
            *v = (r * Vector3::from(*v)).into();
        }
    }
}

/// Whether a component of `d` exceeds [`ZERO_DELTA`] in magnitude (a NaN
/// component never does), without branches.
fn moves(d: [f32; 3]) -> bool {
    d[0].abs().max(d[1].abs()).max(d[2].abs()) > ZERO_DELTA
}

/// `positions − Σ_t w_t · delta_t`: the rest positions at which `targets` at
/// `weights` show `positions`.
pub(crate) fn rest_of(
    positions: &[[f32; 3]],
    weights: &[f32],
    targets: &[TargetDelta],
) -> Vec<[f32; 3]> {
    let mut rest = positions.to_vec();
    for (t, &w) in targets.iter().zip(weights) {
        if w != 0.0 {
            t.add_to(-w, &mut rest);
        }
    }
    rest
}

/// The fitted identity's expressions as morph targets of the output mesh.
///
/// Target `e` is the POSITION delta `R_head · (B_e − B_0)` of the identity
/// blend `B_e = Σ_i α_i V_{i,e}` from the identity's blend of the template's
/// first expression `B_0` (the default template's `neutral`), so a target
/// moves only the vertices its expression moves (the default template's
/// expressions are local: stored sparse). The default weights are the fitted
/// β, and the rest positions the writers store are
/// `M − Σ_e β_e · delta_e` (see [`MorphTargets::rest_positions`]), which is
/// `(Σ_e β_e) · R_head · B_0`, the fitted identity's neutral face when β sums
/// to 1 (a fit's does). So with the default weights a viewer shows
/// `rest + Σ_e β_e · delta_e = M`, the fitted mesh, exactly (to f32
/// rounding), and (for β summing to 1) the weight vector "1 on expression
/// e" shows the fitted identity wearing expression e. The first expression's
/// own target is zero (writers leave it out).
///
/// Other target sets (the 52 ARKit units of the default template, built by
/// `kfm`) come through [`MorphTargets::try_new`] and
/// [`FaceMesh::with_morph_targets`]; they may carry their own rest positions
/// (the mesh the deltas start from, e.g. the fitted identity's neutral face).
#[derive(Debug, Clone, PartialEq)]
pub struct MorphTargets {
    names: Vec<String>,
    weights: Vec<f32>,
    deltas: Vec<TargetDelta>,
    rest: Option<Vec<[f32; 3]>>,
    vertices: usize,
}

impl MorphTargets {
    /// Targets from parts: one name, default weight and per-vertex POSITION
    /// delta list (posed like the mesh, metres) per target, and the rest
    /// positions the deltas apply to (`None`: the rest at which the default
    /// weights show the mesh's own positions, [`MorphTargets::rest_positions`]).
    /// The writers store the rest positions as the mesh and the deltas as
    /// targets (sparse: components within [`ZERO_DELTA`] of zero are
    /// stored as zero), so with the default weights a viewer shows
    /// `rest + Σ_t w_t · delta_t`.
    ///
    /// # Errors
    /// [`RegenError::InvalidFit`] when the lists differ in length, or a delta
    /// list or the rest positions do not have `vertices` entries, or a value is not finite.
    pub fn try_new(
        names: Vec<String>,
        weights: Vec<f32>,
        deltas: Vec<Vec<[f32; 3]>>,
        rest: Option<Vec<[f32; 3]>>,
        vertices: usize,
    ) -> Result<Self, RegenError> {
        let bad = |m: String| Err(RegenError::InvalidFit(format!("morph targets: {m}")));
        if names.len() != weights.len() || names.len() != deltas.len() {
            return bad(format!(
                "{} names, {} weights and {} delta lists",
                names.len(),
                weights.len(),
                deltas.len()
            ));
        }
        if let Some(t) = deltas.iter().position(|d| d.len() != vertices) {
            return bad(format!(
                "target {} has {} deltas for {vertices} vertices",
                names[t],
                deltas[t].len()
            ));
        }
        if rest.as_ref().is_some_and(|r| r.len() != vertices) {
            return bad(format!("the rest positions do not have {vertices} entries"));
        }
        let finite = weights.iter().all(|w| w.is_finite())
            && deltas.iter().flatten().flatten().all(|c| c.is_finite())
            && rest.iter().flatten().flatten().all(|c| c.is_finite());
        if !finite {
            return bad("a weight, delta or rest position is not finite".to_owned());
        }
        Ok(Self {
            names,
            weights,
            deltas: deltas.iter().map(|d| TargetDelta::from_dense(d)).collect(),
            rest,
            vertices,
        })
    }
    /// The same targets on other rest positions.
    ///
    /// # Errors
    /// [`RegenError::InvalidFit`] when `rest` does not have one position per
    /// vertex or is not finite.
    pub fn try_with_rest(mut self, rest: Vec<[f32; 3]>) -> Result<Self, RegenError> {
        if rest.len() != self.vertices || !rest.iter().flatten().all(|c| c.is_finite()) {
            return Err(RegenError::InvalidFit(format!(
                "morph targets: the rest positions are not {} finite points",
                self.vertices
            )));
        }
        self.rest = Some(rest);
        Ok(self)
    }
    /// The rest positions the deltas apply to, when given explicitly.
    #[must_use]
    pub fn rest(&self) -> Option<&[[f32; 3]]> {
        self.rest.as_deref()
    }
    /// The rest positions written for a mesh at `positions`: the explicit
    /// ones, or else `positions − Σ_t w_t · delta_t`, at which the default
    /// weights show `positions`.
    #[must_use]
    pub fn rest_positions(&self, positions: &[[f32; 3]]) -> Vec<[f32; 3]> {
        match &self.rest {
            Some(r) => r.clone(),
            None => rest_of(positions, &self.weights, &self.deltas),
        }
    }
    /// Target names (the template's expression names).
    #[must_use]
    pub fn names(&self) -> &[String] {
        &self.names
    }
    /// Default weights (the fitted β).
    #[must_use]
    pub fn weights(&self) -> &[f32] {
        &self.weights
    }
    /// Per target, its POSITION deltas (posed, metres), sparse.
    #[must_use]
    pub fn deltas(&self) -> &[TargetDelta] {
        &self.deltas
    }
    /// Per target, one POSITION delta per vertex (dense copies of [`MorphTargets::deltas`]).
    #[must_use]
    pub fn dense_deltas(&self) -> Vec<Vec<[f32; 3]>> {
        self.deltas
            .iter()
            .map(|d| d.to_dense(self.vertices))
            .collect()
    }
    /// Number of targets.
    #[must_use]
    pub fn len(&self) -> usize {
        self.names.len()
    }
    /// True when there are no targets.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }
}

/// One extra part of a regenerated mesh (an eyeball piece, teeth, the mouth
/// interior, the neck cap; see [`model::FacePart`]), posed like the face.
#[derive(Debug, Clone, PartialEq)]
pub struct PartMesh {
    name: String,
    material: model::PartMaterial,
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    triangles: Vec<[u32; 3]>,
    deltas: Option<Vec<TargetDelta>>,
}

impl PartMesh {
    /// The part's name (`left eye iris`, `lower teeth`, …).
    #[must_use]
    pub fn name(&self) -> &str {
        &self.name
    }
    /// What it is made of.
    #[must_use]
    pub fn material(&self) -> model::PartMaterial {
        self.material
    }
    /// Vertex positions (posed like the face's), metres.
    #[must_use]
    pub fn positions(&self) -> &[[f32; 3]] {
        &self.positions
    }
    /// Unit vertex normals.
    #[must_use]
    pub fn normals(&self) -> &[[f32; 3]] {
        &self.normals
    }
    /// Triangles into [`PartMesh::positions`].
    #[must_use]
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }
    /// Per morph target of the face (the template's expressions, in
    /// [`MorphTargets`] order), this part's POSITION deltas (sparse; zero for
    /// a part the expression does not move); `None` when the face's targets
    /// are another set (the part then stays as regenerated). Writers store
    /// the part's rest positions `positions − Σ_e β_e · delta_e` like the face's.
    #[must_use]
    pub fn deltas(&self) -> Option<&[TargetDelta]> {
        self.deltas.as_deref()
    }
}

/// A triangle mesh ready to be written: the regenerated face of a fit (posed
/// into the photo's camera frame), or a plain template mesh, with the
/// model's extra parts ([`FaceMesh::parts`]).
#[derive(Debug, Clone, PartialEq)]
pub struct FaceMesh {
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    triangles: Vec<[u32; 3]>,
    uvs: Option<Vec<[f32; 2]>>,
    landmark_vertices: [u32; LANDMARK_COUNT],
    landmarks: [[f64; 3]; LANDMARK_COUNT],
    image_from_model: Option<ImageFromModel>,
    perspective: Option<model::Perspective>,
    morph_targets: Option<MorphTargets>,
    pose: Option<Rotation3<f64>>,
    parts: Vec<PartMesh>,
}

impl FaceMesh {
    /// The unposed mesh (identity, expression) of a template, in the head frame,
    /// without a camera or morph targets (for `kfm template export`).
    ///
    /// # Panics
    /// When an index is out of range; see [`FaceMesh::try_from_template`].
    #[must_use]
    pub fn from_template(template: &TemplateDb, identity: usize, expression: usize) -> Self {
        match Self::try_from_template(template, identity, expression) {
            Ok(mesh) => mesh,
            Err(e) => panic!("FaceMesh::from_template: {e}"),
        }
    }

    /// [`FaceMesh::from_template`] for indices that come from a user.
    ///
    /// # Errors
    /// [`RegenError::MeshOutOfRange`] when `identity` or `expression` is not in the template.
    pub fn try_from_template(
        template: &TemplateDb,
        identity: usize,
        expression: usize,
    ) -> Result<Self, RegenError> {
        if identity >= template.identity_count() || expression >= template.expression_count() {
            return Err(RegenError::MeshOutOfRange {
                identity,
                expression,
                template: template.name().to_owned(),
                identities: template.identity_count(),
                expressions: template.expression_count(),
            });
        }
        let positions = template.vertices(identity, expression).to_vec();
        let normals = vertex_normals(&positions, template.triangles());
        let one_hot = |k: usize, n: usize| {
            let mut w = vec![0.0; n];
            w[k] = 1.0;
            w
        };
        let (alpha, beta) = (
            one_hot(identity, template.identity_count()),
            one_hot(expression, template.expression_count()),
        );
        let parts = template
            .parts()
            .iter()
            .map(|part| {
                let mut p = part
                    .try_blend(&alpha, &beta)
                    .map_err(|e| RegenError::InvalidFit(e.to_string()))?;
                for &(k, v) in part.welded() {
                    p[k as usize] = positions[v as usize];
                }
                let mut mesh = PartMesh::new(part, p, None);
                mesh.weld_normals(part, &normals);
                Ok(mesh)
            })
            .collect::<Result<_, RegenError>>()?;
        Ok(Self {
            positions,
            normals,
            triangles: template.triangles().to_vec(),
            uvs: template.uvs().map(<[_]>::to_vec),
            landmark_vertices: *template.landmark_vertices(),
            landmarks: *template.landmarks(identity, expression),
            image_from_model: None,
            perspective: None,
            morph_targets: None,
            pose: None,
            parts,
        })
    }

    /// Vertex positions, metres (f32).
    #[must_use]
    pub fn positions(&self) -> &[[f32; 3]] {
        &self.positions
    }
    /// Unit vertex normals (area-weighted average of the adjacent face normals).
    #[must_use]
    pub fn normals(&self) -> &[[f32; 3]] {
        &self.normals
    }
    /// Triangles, counter-clockwise seen from outside.
    #[must_use]
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }
    /// The template's texture coordinates, when it has them.
    #[must_use]
    pub fn uvs(&self) -> Option<&[[f32; 2]]> {
        self.uvs.as_deref()
    }
    /// The vertex of each iBUG landmark: 68 indices into [`FaceMesh::positions`].
    #[must_use]
    pub fn landmark_vertices(&self) -> &[u32; LANDMARK_COUNT] {
        &self.landmark_vertices
    }
    /// The 68 landmark vertices in f64 (same frame as the positions).
    #[must_use]
    pub fn landmarks(&self) -> &[[f64; 3]; LANDMARK_COUNT] {
        &self.landmarks
    }
    /// The camera: output vertex → image pixels, when the mesh comes from a fit.
    #[must_use]
    pub fn image_from_model(&self) -> Option<&ImageFromModel> {
        self.image_from_model.as_ref()
    }
    /// The perspective part of the fit's camera, when the method estimated
    /// one (then the glb also holds a glTF camera, see [`crate::glb`]).
    #[must_use]
    pub fn perspective(&self) -> Option<&model::Perspective> {
        self.perspective.as_ref()
    }
    /// The morph targets, when regenerated with them.
    #[must_use]
    pub fn morph_targets(&self) -> Option<&MorphTargets> {
        self.morph_targets.as_ref()
    }
    /// The head pose `R_head` the positions are posed with (`positions = R_head ·
    /// head-frame vertex`), when the mesh comes from a fit. The glb writer puts it
    /// on the node and writes the head-frame vertices.
    #[must_use]
    pub fn pose(&self) -> Option<&Rotation3<f64>> {
        self.pose.as_ref()
    }
    /// The mesh with other morph targets (see [`MorphTargets::try_new`]).
    ///
    /// # Errors
    /// [`RegenError::InvalidFit`] when the targets do not have one delta per vertex.
    pub fn with_morph_targets(mut self, targets: MorphTargets) -> Result<Self, RegenError> {
        let n = self.positions.len();
        if targets.vertices != n {
            return Err(RegenError::InvalidFit(format!(
                "morph targets: {} vertices for a mesh of {n}",
                targets.vertices
            )));
        }
        self.morph_targets = Some(targets);
        // The parts' deltas follow the template's expressions, not these targets.
        for p in &mut self.parts {
            p.deltas = None;
        }
        Ok(self)
    }
    /// The model's extra parts (eyeballs, teeth, …), posed like the face;
    /// empty for models without them.
    #[must_use]
    pub fn parts(&self) -> &[PartMesh] {
        &self.parts
    }
    /// The landmarks projected into the image (the fitted landmarks), pixels,
    /// through the fit's whole camera ([`project_with`]: perspective when the
    /// fit has a perspective part).
    #[must_use]
    pub fn projected_landmarks(&self) -> Option<[[f64; 2]; LANDMARK_COUNT]> {
        let m = self.image_from_model?;
        let q = self.perspective.as_ref();
        Some(self.landmarks.map(|p| project_with(&m, q, p)))
    }
    /// Every vertex in the image: `[x, y]` in pixels and the depth `z` (glTF
    /// camera axes: larger is nearer), for texturing and z-buffering.
    #[must_use]
    pub fn projected_vertices(&self) -> Option<Vec<[f64; 3]>> {
        let m = self.image_from_model?;
        let q = self.perspective.as_ref();
        let pixels = self.positions.iter().map(|p| {
            let p = p.map(f64::from);
            let [x, y] = project_with(&m, q, p);
            [x, y, p[2]]
        });
        Some(pixels.collect())
    }
}

/// Options of [`regenerate_with`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RegenOptions {
    /// Compute the fitted identity's expressions as morph targets (costs one
    /// identity blend per template expression instead of per used expression).
    pub morph_targets: bool,
}

impl Default for RegenOptions {
    fn default() -> Self {
        Self {
            morph_targets: true,
        }
    }
}

/// The camera of a fit: the 2×4 scaled orthographic projection taking a
/// homogeneous output-mesh vertex to image pixels,
/// `[[s, 0, 0, t_x], [0, −s, 0, t_y]]` (rows orthogonal, of equal norm `s`).
///
/// It is `s · P · F` of the [`model::Camera`] convention applied after posing:
/// the output mesh is already `R_head · X`, and `F = diag(1, −1, −1)` turns
/// glTF's +y up into the image's +y down ([`model::Camera::image_from_model`]).
#[must_use]
pub fn image_from_model(fit: &Fit) -> ImageFromModel {
    fit.camera.image_from_model()
}

/// Applies a 2×4 camera to a point: `m · (p, 1)`.
#[must_use]
pub fn project(m: &ImageFromModel, p: [f64; 3]) -> [f64; 2] {
    let row = |r: &[f64; 4]| r[0] * p[0] + r[1] * p[1] + r[2] * p[2] + r[3];
    [row(&m[0]), row(&m[1])]
}

/// A posed point in the image through a fit's whole camera: the 2×4
/// orthographic part `m` ([`project`]) or, when the fit has one, the
/// perspective part about the head origin that `m` places at `(m₀₃, m₁₃)`
/// ([`model::Perspective::project_posed`]). Both agree at the head origin.
#[must_use]
pub fn project_with(
    m: &ImageFromModel,
    perspective: Option<&model::Perspective>,
    p: [f64; 3],
) -> [f64; 2] {
    match perspective {
        None => project(m, p),
        Some(q) => q.project_posed([m[0][3], m[1][3]], p),
    }
}

/// The largest Σ|α_i| · Σ|β_e| a fit may have: a bound on how far the blend
/// can reach beyond the template meshes (a fit's own weights sum to 1 each;
/// an edited fit may extrapolate, but not so far that the f32 positions or the
/// preview overflow).
pub const MAX_BLEND_GAIN: f64 = 1e6;

/// Regenerates the mesh of a fit with the default [`RegenOptions`] (with morph targets).
///
/// # Errors
/// As [`regenerate_with`].
pub fn regenerate(model: &dyn FaceModel, fit: &Fit) -> Result<FaceMesh, RegenError> {
    regenerate_with(model, fit, &RegenOptions::default())
}

/// Regenerates the mesh of a fit: `R_head · Σ_i Σ_e α_i β_e V_{i,e}` with its
/// vertex normals, the model's triangles, texture coordinates and landmark
/// vertices, the camera [`image_from_model`], and (optionally) the fitted
/// identity's expressions as morph targets. See the module docs.
///
/// Zero weights are skipped, so a sparse fit costs only its used meshes.
///
/// # Errors
/// - [`RegenError::WeightCount`] when α or β do not match the template's counts;
/// - [`RegenError::NameMismatch`] when the fit lists identity or expression names
///   that differ from the template's;
/// - [`RegenError::InvalidFit`] for a non-finite weight, weights so large that
///   the blend is no face (Σ|α_i| · Σ|β_e| > [`MAX_BLEND_GAIN`]), a scale that
///   is not positive and finite, a non-finite translation, or a `rotation`
///   that is not a rotation (a non-finite entry, ‖RᵀR − I‖ > 1e-6 or det R < 0).
pub fn regenerate_with(
    model: &dyn FaceModel,
    fit: &Fit,
    options: &RegenOptions,
) -> Result<FaceMesh, RegenError> {
    check_fit(model, fit)?;
    let r = *fit.camera.rotation.matrix();
    let v = model.vertex_count();
    let (alpha, beta) = (&fit.identity_weights, &fit.expression_weights);
    let blend_error = |e: model::FitError| RegenError::InvalidFit(e.to_string());

    let mut base = vec![[0.0f32; 3]; v];
    let mut face_deltas: Option<Vec<TargetDelta>> = None;
    if options.morph_targets && model.expression_count() > 0 {
        // The identity's blend of the first expression B_0 and the sparse
        // offsets B_e − B_0 (through the model, which may know each
        // expression's support); M = Σ_e β_e B_e = (Σ_e β_e) B_0 + Σ_e β_e (B_e − B_0).
        let mut b0 = vec![[0.0f32; 3]; v];
        let offsets = model
            .try_expression_offsets(alpha, &mut b0)
            .map_err(blend_error)?;
        let deltas = offsets
            .into_iter()
            .map(|(vs, ds)| TargetDelta::try_from_sparse(vs, ds, v))
            .collect::<Result<Vec<_>, _>>()?;
        if deltas.len() != model.expression_count() {
            return Err(RegenError::InvalidFit(format!(
                "the model gave {} expression offsets for {} expressions",
                deltas.len(),
                model.expression_count()
            )));
        }
        let b0 = &b0[..];
        let sb = beta.iter().sum::<f64>() as f32;
        for (y, x) in base.iter_mut().zip(b0) {
            *y = x.map(|c| sb * c);
        }
        for (t, &b) in deltas.iter().zip(beta) {
            if b != 0.0 {
                t.add_to(b as f32, &mut base);
            }
        }
        face_deltas = Some(deltas);
    } else {
        model
            .try_blend_mesh(alpha, beta, &mut base)
            .map_err(blend_error)?;
    }
    let blends = model
        .try_part_blends(alpha, beta)
        .map_err(|e| RegenError::InvalidFit(format!("parts: {e}")))?;
    if blends.len() != model.parts().len() {
        return Err(RegenError::InvalidFit(format!(
            "the model gave {} part blends for {} parts",
            blends.len(),
            model.parts().len()
        )));
    }
    let mut parts: Vec<PartMesh> = model
        .parts()
        .iter()
        .zip(blends)
        .map(|(part, p)| regenerate_part(part, p, alpha, &base, face_deltas.as_deref(), &r))
        .collect::<Result<_, _>>()?;
    let morph_targets = face_deltas.map(|mut deltas| {
        // Deltas are small (centimetres): rotating them in f32 loses nothing visible.
        let r32: Matrix3<f32> = r.cast();
        for t in &mut deltas {
            t.rotate(&r32);
        }
        MorphTargets {
            names: model.expression_names().to_vec(),
            weights: beta.iter().map(|&b| b as f32).collect(),
            deltas,
            rest: None,
            vertices: v,
        }
    });
    for p in &mut base {
        *p = (r * Vector3::from(*p).cast::<f64>()).cast::<f32>().into();
    }
    let normals = vertex_normals(&base, model.triangles());
    for (mesh, part) in parts.iter_mut().zip(model.parts()) {
        mesh.weld_normals(part, &normals);
    }

    // The landmarks in f64 from the model's f64 landmark blend.
    let landmarks = model
        .try_landmarks(alpha, beta)
        .map_err(blend_error)?
        .map(|l| (r * Vector3::from(l)).into());

    Ok(FaceMesh {
        positions: base,
        normals,
        triangles: model.triangles().to_vec(),
        uvs: model.uvs().map(<[_]>::to_vec),
        landmark_vertices: *model.landmark_vertices(),
        landmarks,
        image_from_model: Some(image_from_model(fit)),
        perspective: fit.camera.perspective,
        morph_targets,
        pose: Some(fit.camera.rotation),
        parts,
    })
}

impl PartMesh {
    /// A part at head-frame positions `p`, posed by nothing, with `deltas`.
    fn new(part: &model::FacePart, p: Vec<[f32; 3]>, deltas: Option<Vec<TargetDelta>>) -> Self {
        Self {
            name: part.name().to_owned(),
            material: part.material(),
            normals: vertex_normals(&p, part.triangles()),
            positions: p,
            triangles: part.triangles().to_vec(),
            deltas,
        }
    }

    /// Gives the welded vertices the face's `normals` (of the same pose), so
    /// the part's shading continues the face's where they meet (the neck
    /// cap's rim shows no crease).
    fn weld_normals(&mut self, part: &model::FacePart, normals: &[[f32; 3]]) {
        for &(k, v) in part.welded() {
            if let (Some(n), Some(&f)) = (self.normals.get_mut(k as usize), normals.get(v as usize))
            {
                *n = f;
            }
        }
    }
}

/// A part of a fit: `R_head · P(α, β)` and, with the face's head-frame
/// targets `face_deltas`, its targets `R_head · (B_e − B_0)` per expression.
/// A part is additive ([`model::FacePart`]: `B_e = Σ_i α_i A_i + (Σ_i α_i) D_e`),
/// so `B_e − B_0 = (Σ_i α_i)(D_e − D_0)`, zero wherever the expression does
/// not move the part (the eyeballs never move). `p` is the model's
/// `P(α, β)` ([`FaceModel::try_part_blends`]); welded vertices take the
/// face's head-frame position `face` and its deltas.
fn regenerate_part(
    part: &model::FacePart,
    mut p: Vec<[f32; 3]>,
    alpha: &[f64],
    face: &[[f32; 3]],
    face_deltas: Option<&[TargetDelta]>,
    r: &Matrix3<f64>,
) -> Result<PartMesh, RegenError> {
    if p.len() != part.vertex_count() {
        return Err(RegenError::InvalidFit(format!(
            "part {}: a blend of {} positions for {} vertices",
            part.name(),
            p.len(),
            part.vertex_count()
        )));
    }
    for &(k, v) in part.welded() {
        p[k as usize] = face[v as usize];
    }
    let deltas = face_deltas.map(|fd| {
        let (m, sa) = (part.vertex_count(), alpha.iter().sum::<f64>() as f32);
        let r32: Matrix3<f32> = r.cast();
        let d0 = part.expressions().get(..m).unwrap_or_default();
        // The welded vertices by part vertex, to merge with each support.
        let mut welded = part.welded().to_vec();
        welded.sort_unstable_by_key(|&(k, _)| k);
        let mut is_welded = vec![false; m];
        for &(k, _) in &welded {
            is_welded[k as usize] = true;
        }
        part.expressions()
            .chunks_exact(m.max(1))
            .zip(fd)
            .enumerate()
            .map(|(e, (de, face_t))| {
                // The moved vertices (precomputed per part, increasing), the
                // welded ones replaced by the face's delta: two increasing
                // lists merged.
                let mut t = TargetDelta::default();
                let mut rest = welded.as_slice();
                for &k in part.expression_support(e) {
                    if is_welded[k as usize] {
                        continue;
                    }
                    while let Some((&(wk, fv), tail)) = rest.split_first().filter(|w| w.0.0 < k) {
                        t.push(wk, face_t.get(fv));
                        rest = tail;
                    }
                    let (x, y) = (de[k as usize], d0[k as usize]);
                    t.push(k, [0, 1, 2].map(|c| sa * (x[c] - y[c])));
                }
                for &(wk, fv) in rest {
                    t.push(wk, face_t.get(fv));
                }
                t.rotate(&r32);
                t
            })
            .collect()
    });
    for q in &mut p {
        *q = (r * Vector3::from(*q).cast::<f64>()).cast::<f32>().into();
    }
    Ok(PartMesh::new(part, p, deltas))
}

/// Area-weighted unit vertex normals: the sum of the (unnormalised) cross
/// products of the adjacent triangles, normalised. A vertex that no triangle
/// with area uses gets +z (glTF requires unit normals).
///
/// # Panics
/// When a triangle has a vertex index ≥ `positions.len()` (a [`TemplateDb`]'s
/// triangles are checked against its vertex count when it is built or opened).
#[must_use]
pub fn vertex_normals(positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> Vec<[f32; 3]> {
    let mut acc = vec![Vector3::<f32>::zeros(); positions.len()];
    for t in triangles {
        let [a, b, c] = t.map(|i| Vector3::from(positions[i as usize]));
        // |u × w| is twice the area: the weighting the doc promises.
        let n = (b - a).cross(&(c - a));
        for &i in t {
            acc[i as usize] += n;
        }
    }
    acc.into_iter()
        .map(|n| {
            let len = n.norm();
            if len > 0.0 && len.is_finite() {
                (n / len).into()
            } else {
                [0.0, 0.0, 1.0]
            }
        })
        .collect()
}

fn check_fit(template: &dyn FaceModel, fit: &Fit) -> Result<(), RegenError> {
    let (ni, ne) = (template.identity_count(), template.expression_count());
    let (alpha, beta) = (&fit.identity_weights, &fit.expression_weights);
    if alpha.len() != ni || beta.len() != ne {
        return Err(RegenError::WeightCount {
            template: template.name().to_owned(),
            alpha: alpha.len(),
            beta: beta.len(),
            identities: ni,
            expressions: ne,
        });
    }
    for (kind, names, expected) in [
        ("identity", &fit.identity_names, template.identity_names()),
        (
            "expression",
            &fit.expression_names,
            template.expression_names(),
        ),
    ] {
        // An empty list means "not recorded" (e.g. a hand-written fit).
        if names.is_empty() {
            continue;
        }
        let first_diff =
            (0..names.len().max(expected.len())).find(|&k| names.get(k) != expected.get(k));
        if let Some(index) = first_diff {
            return Err(RegenError::NameMismatch {
                kind,
                index,
                fit: names.get(index).cloned().unwrap_or_default(),
                expected: expected.get(index).cloned().unwrap_or_default(),
                template: template.name().to_owned(),
            });
        }
    }
    let invalid = |m: String| Err(RegenError::InvalidFit(m));
    if let Some(i) = alpha.iter().position(|a| !a.is_finite()) {
        return invalid(format!(
            "identity weight α[{i}] = {} is not finite",
            alpha[i]
        ));
    }
    if let Some(e) = beta.iter().position(|b| !b.is_finite()) {
        return invalid(format!(
            "expression weight β[{e}] = {} is not finite",
            beta[e]
        ));
    }
    let gain =
        alpha.iter().map(|a| a.abs()).sum::<f64>() * beta.iter().map(|b| b.abs()).sum::<f64>();
    if gain.is_nan() || gain > MAX_BLEND_GAIN {
        return invalid(format!(
            "the weights blend the template meshes with gain Σ|α|·Σ|β| = {gain:.3e}, more than {MAX_BLEND_GAIN:.0e}"
        ));
    }
    let camera = &fit.camera;
    if !(camera.scale.is_finite() && camera.scale > 0.0) {
        return invalid(format!("scale {} is not a positive number", camera.scale));
    }
    if !camera.translation.iter().all(|t| t.is_finite()) {
        return invalid(format!(
            "translation {:?} is not finite",
            camera.translation
        ));
    }
    if let Some(p) = camera.perspective {
        let finite = p.focal_px.is_finite()
            && p.depth.is_finite()
            && p.principal_point.iter().all(|c| c.is_finite());
        if !(finite && p.focal_px > 0.0 && p.depth > 0.0) {
            return invalid(format!("the perspective part {p:?} is not a camera"));
        }
    }
    let r = camera.rotation_rows();
    if let Some(problem) = model::rotation_problem(&r) {
        return invalid(problem);
    }
    // A report holds the pose twice (angles and matrix); a user who edits one
    // and not the other must hear about it rather than get the old pose.
    let p = fit.pose;
    if ![p.yaw_deg, p.pitch_deg, p.roll_deg]
        .iter()
        .all(|a| a.is_finite())
    {
        return invalid(format!("the pose {p:?} has a non-finite angle"));
    }
    let from_pose = p.rotation();
    let apart = (from_pose.matrix() - camera.rotation.matrix()).amax();
    if apart > 1e-6 {
        return invalid(format!(
            "the pose (yaw {:.3}°, pitch {:.3}°, roll {:.3}°) and the rotation matrix disagree \
             (by {apart:.1e}): edit both, or take the rotation from the angles with \
             model::head_rotation",
            p.yaw_deg, p.pitch_deg, p.roll_deg
        ));
    }
    Ok(())
}
