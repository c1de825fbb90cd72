//! The template database type: meshes in correspondence, identity × expression.

use crate::TemplateError;
use dlm::LANDMARK_COUNT;
use memmap2::Mmap;
use std::ops::Range;
use std::sync::Arc;

/// A template face database: `identities × expressions` meshes sharing one
/// topology, in one head frame (metres; +y up, +z out of the face, +x towards
/// the subject's left, i.e. glTF axes with the face looking down +z), with the
/// vertex index of each of the 68 iBUG landmarks.
///
/// Mesh (i, e) is identity `i` wearing expression `e`; expression 0 is neutral.
#[derive(Debug, Clone)]
pub struct TemplateDb {
    name: String,
    source: String,
    identity_names: Vec<String>,
    expression_names: Vec<String>,
    triangles: Vec<[u32; 3]>,
    uvs: Option<Vec<[f32; 2]>>,
    vertex_count: usize,
    landmark_vertices: [u32; LANDMARK_COUNT],
    /// Extra parts (eyeballs, teeth, …), each with its own vertices; empty
    /// for templates without them.
    parts: Vec<model::FacePart>,
    /// Positions (identity-major: mesh (i, e) is `positions[(i * E + e) * V ..][..V]`)
    /// and the landmark configurations (`landmarks[i * E + e]`, f64).
    storage: Storage,
}

/// Where the positions and landmark configurations live.
#[derive(Debug, Clone)]
enum Storage {
    /// In memory, built by [`TemplateDb::from_parts`].
    Owned {
        positions: Vec<[f32; 3]>,
        landmarks: Vec<[[f64; 3]; LANDMARK_COUNT]>,
    },
    /// In a memory-mapped prepared cache: byte ranges of its sections. The
    /// ranges were checked against the map's length and alignment when the
    /// cache was opened (see `crate::cache`).
    Mapped {
        map: Arc<Mmap>,
        positions: Range<usize>,
        landmarks: Range<usize>,
    },
}

impl TemplateDb {
    /// Builds a database from its parts; the landmark configurations are read
    /// off the meshes at `landmark_vertices`.
    ///
    /// # Errors
    /// [`TemplateError::Inconsistent`] when counts disagree, a triangle or a
    /// landmark index is out of range, or a position is not finite.
    #[allow(clippy::too_many_arguments)]
    pub fn from_parts(
        name: String,
        source: String,
        identity_names: Vec<String>,
        expression_names: Vec<String>,
        triangles: Vec<[u32; 3]>,
        uvs: Option<Vec<[f32; 2]>>,
        vertex_count: usize,
        positions: Vec<[f32; 3]>,
        landmark_vertices: [u32; LANDMARK_COUNT],
    ) -> Result<Self, TemplateError> {
        let bad = |m: String| Err(TemplateError::Inconsistent(m));
        let (ni, ne) = (identity_names.len(), expression_names.len());
        if ni == 0 || ne == 0 || vertex_count == 0 {
            return bad(format!(
                "{ni} identities × {ne} expressions × {vertex_count} vertices"
            ));
        }
        if positions.len() != ni * ne * vertex_count {
            return bad(format!(
                "{} positions for {ni} × {ne} meshes of {vertex_count} vertices",
                positions.len()
            ));
        }
        if let Some(t) = triangles
            .iter()
            .position(|t| t.iter().any(|&v| v as usize >= vertex_count))
        {
            return bad(format!("triangle {t} has a vertex index ≥ {vertex_count}"));
        }
        if let Some(uv) = &uvs {
            if uv.len() != vertex_count {
                return bad(format!(
                    "{} texture coordinates for {vertex_count} vertices",
                    uv.len()
                ));
            }
        }
        if let Some(l) = landmark_vertices
            .iter()
            .position(|&v| v as usize >= vertex_count)
        {
            return bad(format!(
                "landmark {l} is vertex {} ≥ {vertex_count}",
                landmark_vertices[l]
            ));
        }
        if let Some(p) = positions
            .iter()
            .position(|p| !p.iter().all(|c| c.is_finite()))
        {
            return bad(format!("position {p} is not finite"));
        }
        let landmarks = positions
            .chunks_exact(vertex_count)
            .map(|mesh| {
                landmark_vertices.map(|v| {
                    let p = mesh[v as usize];
                    [f64::from(p[0]), f64::from(p[1]), f64::from(p[2])]
                })
            })
            .collect();
        Ok(Self {
            name,
            source,
            identity_names,
            expression_names,
            triangles,
            uvs,
            vertex_count,
            landmark_vertices,
            parts: Vec::new(),
            storage: Storage::Owned {
                positions,
                landmarks,
            },
        })
    }

    /// Short name, e.g. `default`, `synthetic:150x20:7`.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.name
    }
    /// Where it came from (a path, a wheel, a seed).
    #[must_use]
    pub fn source(&self) -> &str {
        &self.source
    }
    /// Identity names, one per identity.
    #[must_use]
    pub fn identity_names(&self) -> &[String] {
        &self.identity_names
    }
    /// Expression names, one per expression; 0 is neutral.
    #[must_use]
    pub fn expression_names(&self) -> &[String] {
        &self.expression_names
    }
    /// Number of identities.
    #[must_use]
    pub fn identity_count(&self) -> usize {
        self.identity_names.len()
    }
    /// Number of expressions.
    #[must_use]
    pub fn expression_count(&self) -> usize {
        self.expression_names.len()
    }
    /// Vertices per mesh.
    #[must_use]
    pub fn vertex_count(&self) -> usize {
        self.vertex_count
    }
    /// The shared triangles (counter-clockwise seen from outside).
    #[must_use]
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }
    /// Per-vertex texture coordinates, when the source has them.
    #[must_use]
    pub fn uvs(&self) -> Option<&[[f32; 2]]> {
        self.uvs.as_deref()
    }
    /// The vertex of each iBUG landmark (0-based scheme of `dlm`).
    #[must_use]
    pub fn landmark_vertices(&self) -> &[u32; LANDMARK_COUNT] {
        &self.landmark_vertices
    }
    /// The extra parts (eyeballs, teeth, …; see [`model::FacePart`]); empty
    /// for templates without them.
    #[must_use]
    pub fn parts(&self) -> &[model::FacePart] {
        &self.parts
    }

    /// The database with extra parts (replacing any it had).
    ///
    /// # Errors
    /// [`TemplateError::Inconsistent`] when a part's identity or expression
    /// count differs from the database's, or a welded vertex is not a face vertex.
    pub fn with_parts(mut self, parts: Vec<model::FacePart>) -> Result<Self, TemplateError> {
        for p in &parts {
            if p.identity_count() != self.identity_count()
                || p.expression_count() != self.expression_count()
            {
                return Err(TemplateError::Inconsistent(format!(
                    "part {} has {} × {} meshes, the database {} × {}",
                    p.name(),
                    p.identity_count(),
                    p.expression_count(),
                    self.identity_count(),
                    self.expression_count()
                )));
            }
            if p.welded()
                .iter()
                .any(|&(_, f)| f as usize >= self.vertex_count)
            {
                return Err(TemplateError::Inconsistent(format!(
                    "part {}: a welded face vertex is ≥ {}",
                    p.name(),
                    self.vertex_count
                )));
            }
        }
        self.parts = parts;
        Ok(self)
    }

    /// The database in the canonical head frame ([`crate::frame`]): each
    /// identity's neutral mesh moved by the rigid motion that aligns its
    /// inner landmarks with the others' (generalized Procrustes), each
    /// expression keeping its offsets from neutral, the extra parts' identity
    /// meshes moved with their identity. Returns the motions applied.
    ///
    /// # Errors
    /// [`TemplateError::Inconsistent`] when a moved position is not finite.
    pub fn into_canonical_frame(
        self,
    ) -> Result<(Self, Vec<crate::frame::RigidMotion>), TemplateError> {
        use nalgebra::Vector3;
        let (ni, ne, nv) = (
            self.identity_count(),
            self.expression_count(),
            self.vertex_count,
        );
        let shapes: Vec<Vec<Vector3<f64>>> = (0..ni)
            .map(|i| {
                self.landmarks(i, 0)[crate::frame::ALIGNMENT_LANDMARKS]
                    .iter()
                    .map(|p| Vector3::from(*p))
                    .collect()
            })
            .collect();
        let motions = crate::frame::generalized_procrustes(&shapes);
        let v3 = |p: [f32; 3]| Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
        #[allow(clippy::cast_possible_truncation)]
        let f32s = |p: Vector3<f64>| [p.x as f32, p.y as f32, p.z as f32];
        let old = self.positions();
        let mut positions = Vec::with_capacity(old.len());
        for (i, m) in motions.iter().enumerate() {
            let base = i * ne * nv;
            let neutral = &old[base..base + nv];
            let moved: Vec<Vector3<f64>> = neutral.iter().map(|p| m.apply(v3(*p))).collect();
            for e in 0..ne {
                let mesh = &old[base + e * nv..base + (e + 1) * nv];
                positions.extend(
                    mesh.iter()
                        .zip(neutral)
                        .zip(&moved)
                        .map(|((p, n), q)| f32s(q + (v3(*p) - v3(*n)))),
                );
            }
        }
        let parts = self
            .parts
            .iter()
            .map(|part| {
                let m = part.vertex_count();
                let identities: Vec<[f32; 3]> = part
                    .identities()
                    .chunks_exact(m)
                    .zip(&motions)
                    .flat_map(|(a, motion)| a.iter().map(|p| f32s(motion.apply(v3(*p)))))
                    .collect();
                model::FacePart::try_new(
                    part.name().to_owned(),
                    part.material(),
                    m,
                    part.triangles().to_vec(),
                    identities,
                    part.expressions().to_vec(),
                    part.welded().to_vec(),
                )
                .map_err(|e| TemplateError::Inconsistent(format!("part {}: {e}", part.name())))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let db = Self::from_parts(
            self.name,
            self.source,
            self.identity_names,
            self.expression_names,
            self.triangles,
            self.uvs,
            nv,
            positions,
            self.landmark_vertices,
        )?
        .with_parts(parts)?;
        Ok((db, motions))
    }

    /// Vertex positions of mesh (identity, expression).
    ///
    /// # Panics
    /// When an index is out of range.
    #[must_use]
    pub fn vertices(&self, identity: usize, expression: usize) -> &[[f32; 3]] {
        let k = self.mesh_index(identity, expression);
        &self.positions()[k * self.vertex_count..(k + 1) * self.vertex_count]
    }
    /// The 68 landmarks of mesh (identity, expression) in the head frame.
    ///
    /// # Panics
    /// When an index is out of range.
    #[must_use]
    pub fn landmarks(&self, identity: usize, expression: usize) -> &[[f64; 3]; LANDMARK_COUNT] {
        let k = self.mesh_index(identity, expression);
        match &self.storage {
            Storage::Owned { landmarks, .. } => &landmarks[k],
            Storage::Mapped { map, landmarks, .. } => {
                let all: &[[[f64; 3]; LANDMARK_COUNT]] =
                    bytemuck::cast_slice(&map[landmarks.clone()]);
                &all[k]
            }
        }
    }

    /// All vertex positions, identity-major: mesh (i, e) is
    /// `positions()[(i·E + e)·V ..][..V]` with `E` expressions of `V` vertices.
    #[must_use]
    pub fn positions(&self) -> &[[f32; 3]] {
        match &self.storage {
            Storage::Owned { positions, .. } => positions,
            Storage::Mapped { map, positions, .. } => bytemuck::cast_slice(&map[positions.clone()]),
        }
    }

    /// Whether the positions are memory-mapped from a prepared cache (so
    /// they occupy memory only as far as they are read).
    #[must_use]
    pub fn is_memory_mapped(&self) -> bool {
        matches!(self.storage, Storage::Mapped { .. })
    }

    /// All landmark configurations as one flat slice: mesh `k = i·E + e` owns
    /// points `k·68 .. (k + 1)·68`.
    #[must_use]
    pub(crate) fn landmark_points(&self) -> &[[f64; 3]] {
        match &self.storage {
            Storage::Owned { landmarks, .. } => landmarks.as_flattened(),
            Storage::Mapped { map, landmarks, .. } => bytemuck::cast_slice(&map[landmarks.clone()]),
        }
    }

    /// Assembles a database over a memory-mapped prepared cache; `crate::cache`
    /// has checked every count, range, alignment and the metadata checksum.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn from_mapped(
        name: String,
        source: String,
        identity_names: Vec<String>,
        expression_names: Vec<String>,
        triangles: Vec<[u32; 3]>,
        uvs: Option<Vec<[f32; 2]>>,
        vertex_count: usize,
        landmark_vertices: [u32; LANDMARK_COUNT],
        map: Arc<Mmap>,
        positions: Range<usize>,
        landmarks: Range<usize>,
    ) -> Self {
        Self {
            name,
            source,
            identity_names,
            expression_names,
            triangles,
            uvs,
            vertex_count,
            landmark_vertices,
            parts: Vec::new(),
            storage: Storage::Mapped {
                map,
                positions,
                landmarks,
            },
        }
    }

    fn mesh_index(&self, identity: usize, expression: usize) -> usize {
        assert!(
            identity < self.identity_count() && expression < self.expression_count(),
            "mesh ({identity}, {expression}) out of range"
        );
        identity * self.expression_count() + expression
    }
}

/// The face model of a template database: `M(α, β) = Σ_i Σ_e α_i β_e V_{i,e}`
/// over the identity × expression grid, zero weights skipped.
///
/// The landmarks are accumulated in f64 from the f64 landmark configurations,
/// identity-major (`for i { for e { x += α_i β_e X_{i,e} } }`); the mesh in
/// f32, expression-major (`for e { for i { V += (α_i β_e) V_{i,e} } }`). Those
/// orders are part of the contract: PSKS's fitted landmarks and regen's meshes
/// are reproducible bit for bit across versions.
impl model::FaceModel for TemplateDb {
    fn name(&self) -> &str {
        TemplateDb::name(self)
    }
    fn identity_count(&self) -> usize {
        TemplateDb::identity_count(self)
    }
    fn expression_count(&self) -> usize {
        TemplateDb::expression_count(self)
    }
    fn vertex_count(&self) -> usize {
        TemplateDb::vertex_count(self)
    }
    fn identity_names(&self) -> &[String] {
        TemplateDb::identity_names(self)
    }
    fn expression_names(&self) -> &[String] {
        TemplateDb::expression_names(self)
    }
    fn triangles(&self) -> &[[u32; 3]] {
        TemplateDb::triangles(self)
    }
    fn uvs(&self) -> Option<&[[f32; 2]]> {
        TemplateDb::uvs(self)
    }
    fn landmark_vertices(&self) -> &[u32; LANDMARK_COUNT] {
        TemplateDb::landmark_vertices(self)
    }
    fn parts(&self) -> &[model::FacePart] {
        TemplateDb::parts(self)
    }

    fn try_landmarks(
        &self,
        identity_weights: &[f64],
        expression_weights: &[f64],
    ) -> Result<[[f64; 3]; LANDMARK_COUNT], model::FitError> {
        self.check_weights(identity_weights, expression_weights)?;
        let mut x = [[0.0; 3]; LANDMARK_COUNT];
        for (i, &a) in identity_weights.iter().enumerate() {
            for (e, &b) in expression_weights.iter().enumerate() {
                let w = a * b;
                if w != 0.0 {
                    for (acc, p) in x.iter_mut().zip(TemplateDb::landmarks(self, i, e)) {
                        for (acc, p) in acc.iter_mut().zip(p) {
                            *acc += w * p;
                        }
                    }
                }
            }
        }
        Ok(x)
    }

    fn try_blend_mesh(
        &self,
        identity_weights: &[f64],
        expression_weights: &[f64],
        out: &mut [[f32; 3]],
    ) -> Result<(), model::FitError> {
        self.check_weights(identity_weights, expression_weights)?;
        if out.len() != self.vertex_count {
            return Err(model::FitError::BufferLength {
                len: out.len(),
                vertices: self.vertex_count,
            });
        }
        for (e, &b) in expression_weights.iter().enumerate() {
            if b == 0.0 {
                continue;
            }
            for (i, &a) in identity_weights.iter().enumerate() {
                if a == 0.0 {
                    continue;
                }
                let w = (a * b) as f32;
                let v = self.vertices(i, e).as_flattened();
                for (y, x) in out.as_flattened_mut().iter_mut().zip(v) {
                    *y += w * x;
                }
            }
        }
        Ok(())
    }
}
