//! Extra parts of a face model: eyeballs, teeth, tongue, mouth interior, a
//! neck cap — geometry with its own vertices beside the face mesh, so the
//! face's vertex count, landmark vertices and morph targets do not change.
//!
//! A part's meshes are additive in identity and expression, as the default
//! template's sources are (`mesh(i, e) = identity_i + expression_e`):
//!
//! ```text
//! P_{i,e} = A_i + D_e          (A_i: identity i, neutral; D_e: the offsets of expression e)
//! P(α, β) = Σ_i Σ_e α_i β_e P_{i,e} = (Σ_e β_e) Σ_i α_i A_i + (Σ_i α_i) Σ_e β_e D_e
//! ```
//!
//! which costs `I + E` part blends instead of `I · E`. Vertices listed in
//! [`FacePart::welded`] repeat a face vertex (a neck cap's rim): writers take
//! them from the regenerated face, so the part closes on the face exactly.

use crate::FitError;

/// What a part is made of (writers give each its own material).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PartMaterial {
    /// The white of an eye.
    Sclera,
    /// The iris.
    Iris,
    /// The pupil.
    Pupil,
    /// Teeth.
    Teeth,
    /// The tongue.
    Tongue,
    /// The dark inside of the mouth.
    MouthInterior,
    /// Skin (a neck cap).
    Skin,
}

impl PartMaterial {
    /// Every material, in declaration order.
    pub const ALL: [PartMaterial; 7] = [
        Self::Sclera,
        Self::Iris,
        Self::Pupil,
        Self::Teeth,
        Self::Tongue,
        Self::MouthInterior,
        Self::Skin,
    ];

    /// Its name (`sclera`, `iris`, …, as in the serialised form).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Sclera => "sclera",
            Self::Iris => "iris",
            Self::Pupil => "pupil",
            Self::Teeth => "teeth",
            Self::Tongue => "tongue",
            Self::MouthInterior => "mouth_interior",
            Self::Skin => "skin",
        }
    }

    /// The material of a name ([`PartMaterial::name`]).
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }

    /// The colour writers use, sRGB 8-bit (the skin colour is a default:
    /// writers with a photo take the photo's).
    #[must_use]
    pub fn colour(self) -> [u8; 3] {
        match self {
            Self::Sclera => [222, 216, 206],
            Self::Iris => [88, 66, 48],
            Self::Pupil => [12, 10, 10],
            Self::Teeth => [226, 218, 196],
            Self::Tongue => [160, 72, 72],
            Self::MouthInterior => [48, 16, 16],
            Self::Skin => [205, 160, 135],
        }
    }
}

/// One extra part of a face model (see the module docs): a triangle mesh of
/// its own vertices, additive in identity and expression.
#[derive(Debug, Clone, PartialEq)]
pub struct FacePart {
    name: String,
    material: PartMaterial,
    vertex_count: usize,
    triangles: Vec<[u32; 3]>,
    identities: Vec<[f32; 3]>,
    expressions: Vec<[f32; 3]>,
    welded: Vec<(u32, u32)>,
    /// Per expression e, the vertices where `D_e ≠ D_0` (increasing).
    support: Vec<Vec<u32>>,
}

impl FacePart {
    /// A part of `vertex_count` vertices: `identities` holds `A_i` (identity
    /// `i` is `identities[i·m ..][..m]`), `expressions` holds `D_e` likewise;
    /// `welded` pairs (part vertex, face vertex) that repeat a face vertex.
    ///
    /// # Errors
    /// A message when the lengths are not multiples of `vertex_count`, a
    /// triangle or welded index is out of range, or a value is not finite.
    pub fn try_new(
        name: String,
        material: PartMaterial,
        vertex_count: usize,
        triangles: Vec<[u32; 3]>,
        identities: Vec<[f32; 3]>,
        expressions: Vec<[f32; 3]>,
        welded: Vec<(u32, u32)>,
    ) -> Result<Self, String> {
        let m = vertex_count;
        if m == 0 || identities.len() % m != 0 || expressions.len() % m != 0 {
            return Err(format!(
                "part {name}: {} identity and {} expression positions for {m} vertices",
                identities.len(),
                expressions.len()
            ));
        }
        if triangles.iter().flatten().any(|&v| v as usize >= m) {
            return Err(format!("part {name}: a triangle vertex is ≥ {m}"));
        }
        if welded.iter().any(|&(p, _)| p as usize >= m) {
            return Err(format!("part {name}: a welded vertex is ≥ {m}"));
        }
        let finite = identities
            .iter()
            .chain(&expressions)
            .flatten()
            .all(|c| c.is_finite());
        if !finite {
            return Err(format!("part {name}: a position is not finite"));
        }
        let d0 = expressions.get(..m).unwrap_or_default();
        let support = expressions
            .chunks_exact(m)
            .map(|de| {
                (0..m as u32)
                    .filter(|&k| de[k as usize] != d0[k as usize])
                    .collect()
            })
            .collect();
        Ok(Self {
            name,
            material,
            vertex_count,
            triangles,
            identities,
            expressions,
            welded,
            support,
        })
    }

    /// The part's name, e.g. `left eye iris`.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.name
    }
    /// What it is made of.
    #[must_use]
    pub fn material(&self) -> PartMaterial {
        self.material
    }
    /// Its vertex count `m`.
    #[must_use]
    pub fn vertex_count(&self) -> usize {
        self.vertex_count
    }
    /// Its triangles (counter-clockwise seen from outside; a mouth interior
    /// faces inward, so a viewer culling back faces shows its far wall).
    #[must_use]
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }
    /// Number of identities `I` (of `A_i`).
    #[must_use]
    pub fn identity_count(&self) -> usize {
        self.identities.len() / self.vertex_count
    }
    /// Number of expressions `E` (of `D_e`).
    #[must_use]
    pub fn expression_count(&self) -> usize {
        self.expressions.len() / self.vertex_count
    }
    /// All `A_i`, identity-major.
    #[must_use]
    pub fn identities(&self) -> &[[f32; 3]] {
        &self.identities
    }
    /// All `D_e`, expression-major.
    #[must_use]
    pub fn expressions(&self) -> &[[f32; 3]] {
        &self.expressions
    }
    /// The vertices expression `e` moves relative to expression 0 (where
    /// `D_e ≠ D_0`, increasing; computed once when the part is made): the
    /// support of the morph target `B_e − B_0 = (Σ_i α_i)(D_e − D_0)`.
    /// Empty for `e = 0`, for an expression that leaves the part alone,
    /// and for `e` out of range.
    #[must_use]
    pub fn expression_support(&self, e: usize) -> &[u32] {
        self.support.get(e).map_or(&[], Vec::as_slice)
    }
    /// (part vertex, face vertex) pairs: part vertices that repeat a face vertex.
    #[must_use]
    pub fn welded(&self) -> &[(u32, u32)] {
        &self.welded
    }

    fn check(&self, alpha: &[f64], beta: &[f64]) -> Result<(), FitError> {
        let (ni, ne) = (self.identity_count(), self.expression_count());
        if alpha.len() != ni || beta.len() != ne {
            return Err(FitError::WeightCount {
                identity_weights: alpha.len(),
                expression_weights: beta.len(),
                identities: ni,
                expressions: ne,
            });
        }
        Ok(())
    }

    /// `P(α, β)` (module docs), f32, one position per part vertex.
    ///
    /// # Errors
    /// [`FitError::WeightCount`] when the weights do not match the part's counts.
    pub fn try_blend(&self, alpha: &[f64], beta: &[f64]) -> Result<Vec<[f32; 3]>, FitError> {
        self.check(alpha, beta)?;
        let (sa, sb) = (alpha.iter().sum::<f64>(), beta.iter().sum::<f64>());
        let mut out = vec![[0.0f32; 3]; self.vertex_count];
        self.add(&self.identities, alpha, sb, &mut out);
        self.add(&self.expressions, beta, sa, &mut out);
        Ok(out)
    }

    /// The part's identity blends `B_e = P(α, δ_e) = Σ_i α_i A_i + (Σ_i α_i) D_e`,
    /// one position list per expression (what morph targets are made of).
    ///
    /// # Errors
    /// [`FitError::WeightCount`] when α does not match the part's identities.
    pub fn try_identity_blends(&self, alpha: &[f64]) -> Result<Vec<Vec<[f32; 3]>>, FitError> {
        let ne = self.expression_count();
        self.check(alpha, &vec![0.0; ne])?;
        let sa = alpha.iter().sum::<f64>();
        let mut base = vec![[0.0f32; 3]; self.vertex_count];
        self.add(&self.identities, alpha, 1.0, &mut base);
        Ok(self
            .expressions
            .chunks_exact(self.vertex_count)
            .map(|d| {
                base.iter()
                    .zip(d)
                    .map(|(b, d)| [0, 1, 2].map(|k| b[k] + (sa as f32) * d[k]))
                    .collect()
            })
            .collect())
    }

    /// `out += gain · Σ_k w_k · meshes_k`, zero weights skipped.
    fn add(&self, meshes: &[[f32; 3]], weights: &[f64], gain: f64, out: &mut [[f32; 3]]) {
        for (mesh, &w) in meshes.chunks_exact(self.vertex_count).zip(weights) {
            let w = (w * gain) as f32;
            if w == 0.0 {
                continue;
            }
            // Flat, so it vectorises.
            for (o, p) in out.as_flattened_mut().iter_mut().zip(mesh.as_flattened()) {
                *o += w * p;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two identities × three expressions of a two-vertex part.
    fn part() -> FacePart {
        FacePart::try_new(
            "p".into(),
            PartMaterial::Teeth,
            2,
            vec![],
            vec![
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [3.0, 0.0, 0.0],
                [0.0, 3.0, 0.0],
            ],
            vec![
                [0.0; 3],
                [0.0; 3],
                [0.0, 0.0, 1.0],
                [0.0, 0.0, 0.0],
                [0.0, 0.0, 0.0],
                [0.0, 0.0, 2.0],
            ],
            vec![],
        )
        .unwrap()
    }

    #[test]
    #[allow(clippy::needless_range_loop)]
    fn blend_is_the_double_sum_of_additive_meshes() {
        let p = part();
        let (alpha, beta) = ([0.25, 0.75], [0.5, 0.3, 0.2]);
        let got = p.try_blend(&alpha, &beta).unwrap();
        // Σ_i Σ_e α_i β_e (A_i + D_e), written out.
        let mut want = [[0.0f64; 3]; 2];
        for (i, &a) in alpha.iter().enumerate() {
            for (e, &b) in beta.iter().enumerate() {
                for v in 0..2 {
                    for k in 0..3 {
                        want[v][k] += a
                            * b
                            * f64::from(
                                p.identities()[i * 2 + v][k] + p.expressions()[e * 2 + v][k],
                            );
                    }
                }
            }
        }
        for v in 0..2 {
            for k in 0..3 {
                assert!(
                    (f64::from(got[v][k]) - want[v][k]).abs() < 1e-6,
                    "{got:?} {want:?}"
                );
            }
        }
        let blends = p.try_identity_blends(&alpha).unwrap();
        assert_eq!(blends.len(), 3);
        assert_eq!(blends[1], p.try_blend(&alpha, &[0.0, 1.0, 0.0]).unwrap());
        assert!(p.try_blend(&alpha, &[1.0]).is_err());
    }

    #[test]
    fn bad_parts_are_refused() {
        let bad = |m: usize, t: Vec<[u32; 3]>, w: Vec<(u32, u32)>| {
            FacePart::try_new(
                "b".into(),
                PartMaterial::Iris,
                m,
                t,
                vec![[0.0; 3]; 4],
                vec![[0.0; 3]; 4],
                w,
            )
        };
        assert!(bad(3, vec![], vec![]).is_err());
        assert!(bad(2, vec![[0, 1, 2]], vec![]).is_err());
        assert!(bad(2, vec![], vec![(2, 0)]).is_err());
        assert!(bad(2, vec![[0, 1, 1]], vec![(1, 7)]).is_ok());
        for m in PartMaterial::ALL {
            assert_eq!(PartMaterial::from_name(m.name()), Some(m));
        }
    }
}
