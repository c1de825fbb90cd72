//! A synthetic template database of any size, seeded, needing nobody's data.
//!
//! The mean head (`head`) is a closed star-shaped surface about 25 cm tall
//! whose face passes through a hand-written 68-point mean face
//! (`mean_face`); the 68 landmark vertices are the mesh vertices nearest to
//! those points, so landmarks follow every deformation of the mesh.
//!
//! Mesh (i, e) is `I_i(p + E_e(p))` for every mean-head vertex `p`: the
//! expression field `E_e` (`expression`, FaceWarehouse's 20 expressions,
//! then seeded blends of two of them when more are asked for) moves the mean
//! face, and the linear identity model `I_i` (`identity`, seeded smooth
//! low-frequency deformations; identity 0 is the mean) reshapes the result.
//! Identities and expressions are drawn from separate streams of the seed, so
//! `10x20:7` holds the first ten identities of `150x20:7`.

mod expression;
mod head;
mod identity;
mod mean_face;
mod shape;

pub use expression::FACEWAREHOUSE_EXPRESSIONS;
pub use mean_face::MIRROR;

use crate::rng::SplitMix64;
use crate::{TemplateDb, TemplateError};
use identity::BASIS;
use nalgebra::Vector3;
use rayon::prelude::*;
use std::fmt;
use std::str::FromStr;

/// Vertices per mesh when a spec does not say: about FaceWarehouse's 11 510.
pub const DEFAULT_VERTICES: usize = 11_500;

/// Largest vertex count per mesh a spec may ask for.
pub const MAX_VERTICES: usize = 1_000_000;

/// Largest identities × expressions a spec may ask for.
pub const MAX_MESHES: usize = 100_000;

/// Largest positions section a spec may ask for, in bytes (1 GiB; the
/// paper's 150 × 20 × 11 502 is 414 MB). Generation holds about twice this.
pub const MAX_POSITION_BYTES: usize = 1 << 30;

/// Version of the generator; bumped whenever the same spec would generate
/// different meshes (prepared caches of synthetic databases key on it).
pub const GENERATOR_VERSION: u32 = 2;

/// The size and seed of a synthetic database.
///
/// Written `IDSxEXPRS[xVERTICES][:SEED]`, e.g. `150x20:7` (150 identities,
/// 20 expressions, about 11 500 vertices, seed 7); the seed defaults to 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SyntheticSpec {
    /// Number of identities (identity 0 is the mean face).
    pub identities: usize,
    /// Number of expressions (0 is neutral, 1–19 FaceWarehouse's, then blends).
    pub expressions: usize,
    /// Approximate vertices per mesh (the grid rounds it; at least 218).
    pub vertices: usize,
    /// The seed of the identities and of the blended expressions.
    pub seed: u64,
}

impl SyntheticSpec {
    /// `identities × expressions` meshes of about [`DEFAULT_VERTICES`] vertices.
    #[must_use]
    pub fn new(identities: usize, expressions: usize, seed: u64) -> Self {
        Self {
            identities,
            expressions,
            vertices: DEFAULT_VERTICES,
            seed,
        }
    }

    /// The same spec with about `vertices` vertices per mesh.
    #[must_use]
    pub fn with_vertices(self, vertices: usize) -> Self {
        Self { vertices, ..self }
    }
}

impl Default for SyntheticSpec {
    /// The paper's scale: 150 identities × 20 expressions, seed 0.
    fn default() -> Self {
        Self::new(150, 20, 0)
    }
}

/// A synthetic spec that cannot be parsed or generated.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SyntheticSpecError {
    /// The text is not `IDSxEXPRS[xVERTICES][:SEED]`.
    #[error("synthetic template `{0}`: expected IDSxEXPRS[xVERTICES][:SEED], e.g. 150x20:7")]
    Syntax(String),
    /// A size is zero.
    #[error(
        "synthetic template of {identities} identities × {expressions} expressions × {vertices} vertices: sizes must be positive"
    )]
    ZeroSize {
        /// Identities asked for.
        identities: usize,
        /// Expressions asked for.
        expressions: usize,
        /// Vertices asked for.
        vertices: usize,
    },
    /// Over a sanity cap: [`MAX_VERTICES`] vertices, [`MAX_MESHES`] meshes or
    /// [`MAX_POSITION_BYTES`] of positions (or past memory addresses).
    #[error(
        "synthetic template of {identities} × {expressions} meshes of {vertices} vertices is too large: {limit}"
    )]
    TooLarge {
        /// The limit exceeded, in words.
        limit: String,
        /// Identities asked for.
        identities: usize,
        /// Expressions asked for.
        expressions: usize,
        /// Vertices asked for.
        vertices: usize,
    },
}

impl SyntheticSpec {
    /// Checks the sanity caps ([`MAX_VERTICES`], [`MAX_MESHES`],
    /// [`MAX_POSITION_BYTES`]) and returns the exact vertex count per mesh.
    ///
    /// # Errors
    /// [`SyntheticSpecError::ZeroSize`], [`SyntheticSpecError::TooLarge`]
    /// naming the limit.
    pub fn check(&self) -> Result<usize, SyntheticSpecError> {
        let Self {
            identities: ni,
            expressions: ne,
            vertices,
            ..
        } = *self;
        if ni == 0 || ne == 0 || vertices == 0 {
            return Err(SyntheticSpecError::ZeroSize {
                identities: ni,
                expressions: ne,
                vertices,
            });
        }
        let too_large = |limit: String| SyntheticSpecError::TooLarge {
            limit,
            identities: ni,
            expressions: ne,
            vertices,
        };
        if vertices > MAX_VERTICES {
            return Err(too_large(format!(
                "at most {MAX_VERTICES} vertices per mesh"
            )));
        }
        let meshes = ni
            .checked_mul(ne)
            .filter(|&m| m <= MAX_MESHES)
            .ok_or_else(|| {
                too_large(format!(
                    "at most {MAX_MESHES} meshes (identities × expressions)"
                ))
            })?;
        let (rows, cols) = head::grid_size(vertices);
        let nv = rows * cols + 2;
        let bytes = meshes.checked_mul(nv).and_then(|n| n.checked_mul(12));
        if bytes.is_none_or(|b| b > MAX_POSITION_BYTES) {
            return Err(too_large(format!(
                "at most {} MiB of positions (identities × expressions × vertices × 12 bytes)",
                MAX_POSITION_BYTES >> 20
            )));
        }
        Ok(nv)
    }
}

impl FromStr for SyntheticSpec {
    type Err = SyntheticSpecError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || SyntheticSpecError::Syntax(s.to_owned());
        let (sizes, seed) = match s.split_once(':') {
            Some((sizes, seed)) => (sizes, seed.trim().parse::<u64>().map_err(|_| bad())?),
            None => (s, 0),
        };
        let n: Vec<usize> = sizes
            .split(['x', 'X', '×'])
            .map(|t| t.trim().parse::<usize>())
            .collect::<Result<_, _>>()
            .map_err(|_| bad())?;
        match n[..] {
            [identities, expressions] => Ok(Self::new(identities, expressions, seed)),
            [identities, expressions, vertices] => {
                Ok(Self::new(identities, expressions, seed).with_vertices(vertices))
            }
            _ => Err(bad()),
        }
    }
}

impl fmt::Display for SyntheticSpec {
    /// `IDSxEXPRS[xVERTICES]:SEED`, the vertices only when not the default;
    /// parses back to the same spec.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}x{}", self.identities, self.expressions)?;
        if self.vertices != DEFAULT_VERTICES {
            write!(f, "x{}", self.vertices)?;
        }
        write!(f, ":{}", self.seed)
    }
}

/// Generates the synthetic database of `spec`; deterministic for the spec.
///
/// # Panics
/// When a size is zero or too large (see [`try_generate`]).
#[must_use]
pub fn generate(spec: &SyntheticSpec) -> TemplateDb {
    match try_generate(spec) {
        Ok(db) => db,
        Err(e) => panic!("{e}"),
    }
}

/// Generates the synthetic database of `spec`; deterministic for the spec.
///
/// # Errors
/// [`TemplateError::Synthetic`] when a size is zero or too large.
pub fn try_generate(spec: &SyntheticSpec) -> Result<TemplateDb, TemplateError> {
    let SyntheticSpec {
        identities: ni,
        expressions: ne,
        vertices,
        seed,
    } = *spec;
    let nv = spec.check()?;
    let head = head::mean_head(vertices);

    // Separate streams for identities and blends keep both prefix-stable.
    let mut id_rng = SplitMix64::new(seed ^ 0x1D_E417_1735);
    let coefficients: Vec<[f32; BASIS]> = (0..ni)
        .map(|i| {
            std::array::from_fn(|_| {
                if i == 0 {
                    0.0
                } else {
                    id_rng.normal().clamp(-2.5, 2.5) as f32
                }
            })
        })
        .collect();
    let mut ex_rng = SplitMix64::new(seed ^ 0xE4_B2E5_5104);
    let n_named = FACEWAREHOUSE_EXPRESSIONS.len();
    let recipes: Vec<Vec<(usize, f64)>> = (0..ne)
        .map(|e| {
            if e < n_named {
                vec![(e, 1.0)]
            } else {
                let a = 1 + (ex_rng.next_u64() % (n_named as u64 - 1)) as usize;
                let b =
                    1 + (a + (ex_rng.next_u64() % (n_named as u64 - 2)) as usize) % (n_named - 1);
                vec![(a, 0.6), (b, 0.6)]
            }
        })
        .collect();
    let expression_names = recipes
        .iter()
        .map(|r| match r[..] {
            [(e, _)] => FACEWAREHOUSE_EXPRESSIONS[e].to_owned(),
            _ => r
                .iter()
                .map(|(e, _)| FACEWAREHOUSE_EXPRESSIONS[*e])
                .collect::<Vec<_>>()
                .join("+"),
        })
        .collect();

    // Per expression: the expressed mean head and the identity basis there.
    let expressed: Vec<Vec<ExpressedVertex>> = recipes
        .par_iter()
        .map(|recipe| {
            head.positions
                .iter()
                .map(|p| {
                    let q: Vector3<f64> = p + recipe
                        .iter()
                        .map(|&(e, w)| expression::displacement(e, p) * w)
                        .sum::<Vector3<f64>>();
                    (to_f32(&q), identity::basis(&q).map(|b| to_f32(&b)))
                })
                .collect()
        })
        .collect();

    let mut positions = vec![[0.0f32; 3]; ni * ne * nv];
    positions
        .par_chunks_mut(nv)
        .enumerate()
        .for_each(|(k, mesh)| {
            let (g, fields) = (&coefficients[k / ne], &expressed[k % ne]);
            for (out, (q, b)) in mesh.iter_mut().zip(fields) {
                let mut p = *q;
                for (gk, bk) in g.iter().zip(b) {
                    for c in 0..3 {
                        p[c] += gk * bk[c];
                    }
                }
                *out = p;
            }
        });

    TemplateDb::from_parts(
        format!("synthetic:{spec}"),
        format!("kfm synthetic generator v{GENERATOR_VERSION}, seed {seed}"),
        (0..ni).map(|i| format!("identity_{i:03}")).collect(),
        expression_names,
        head.triangles,
        Some(head.uvs),
        nv,
        positions,
        head.landmark_vertices,
    )
}

/// A vertex of an expressed mean head and the identity basis fields there.
type ExpressedVertex = ([f32; 3], [[f32; 3]; BASIS]);

fn to_f32(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

#[cfg(test)]
mod tests;
