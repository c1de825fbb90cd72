//! How a glb stores its vertex data: plain `f32`, or quantised with
//! `KHR_mesh_quantization` (the default: a third of the size, the same
//! picture to a few micrometres).
//!
//! The quantised layout (every importer kfm checks reads it: three.js's stock
//! `GLTFLoader`, Blender 3.4's importer, the Khronos validator; see
//! `docs/glb-size.md`):
//!
//! - POSITION and the POSITION deltas of morph targets: normalised `i16`
//!   (`q = round(32767 · v / s)`), dequantised by a uniform `scale` `s` on the
//!   face node (the parts node, its child, shares it). `s` is the largest
//!   length of any vector written, so no component clips; the step `s / 32767`
//!   is 4 µm for a 13 cm head, and a viewer's mesh (rest plus weighted
//!   deltas) is off by at most `(1 + Σ|w|) · step / 2` per component. The
//!   scale is uniform so that normals need no correction (a non-uniform
//!   scale would skew them through the inverse transpose), and there is no
//!   offset, so the node keeps no translation (an animated take's translation
//!   channel stays the head's).
//! - NORMAL: normalised `i8` (`round(127 · n)`, about 0.5° of direction).
//! - TEXCOORD_0: normalised `u16` when every coordinate is in `[0, 1]` (the
//!   template's own layout), else `f32` (a photo's cylindrical layout has seam
//!   copies at `u > 1`, which normalised integers cannot hold).
//!
//! `EXT_meshopt_compression` would be smaller still but Blender 3.4's
//! importer refuses files that require it, and three.js needs a decoder set
//! by hand: it is not offered.

use std::fmt;
use std::str::FromStr;

/// How a glb stores its vertex data (module docs).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub enum GlbLayout {
    /// `f32` positions, normals, uvs and deltas; no extension.
    Plain,
    /// `KHR_mesh_quantization`: `i16` positions and deltas under a node scale,
    /// `i8` normals, `u16` uvs.
    #[default]
    Quantized,
}

impl GlbLayout {
    /// Every layout, in `--help` order.
    pub const ALL: [GlbLayout; 2] = [GlbLayout::Quantized, GlbLayout::Plain];

    /// The layout's name (`quantized`, `plain`).
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Plain => "plain",
            Self::Quantized => "quantized",
        }
    }
}

impl fmt::Display for GlbLayout {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The error of parsing a [`GlbLayout`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown glb layout {0:?}: expected \"quantized\" or \"plain\"")]
pub struct ParseGlbLayoutError(pub String);

impl FromStr for GlbLayout {
    type Err = ParseGlbLayoutError;

    /// A layout by name (`quantized`, `plain`, any case).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|l| l.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| ParseGlbLayoutError(s.to_owned()))
    }
}

/// The largest value of a normalised `i16`.
const I16: f32 = 32767.0;

/// The quantisation grid of one glb: positions and deltas are multiples of
/// `scale / 32767` (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Grid {
    /// The node's uniform scale, metres (the length a normalised 1 stands for).
    pub scale: f32,
}

impl Grid {
    /// The grid holding every vector of `sets` (none clips): `scale` is their
    /// longest length; 1 when all are zero or not finite (nothing to hold).
    pub fn holding<'a>(sets: impl IntoIterator<Item = &'a [[f32; 3]]>) -> Self {
        let longest = sets
            .into_iter()
            .flatten()
            .map(|v| v.iter().map(|c| c * c).sum::<f32>().sqrt())
            .fold(0.0_f32, f32::max);
        let scale = if longest.is_finite() && longest > 0.0 {
            longest
        } else {
            1.0
        };
        Self { scale }
    }

    /// `v` as normalised `i16`s.
    #[inline]
    pub fn position(&self, v: &[f32; 3]) -> [i16; 3] {
        let k = I16 / self.scale;
        // `as` saturates; the grid holds every vector, so it never has to.
        v.map(|c| (c * k).round().clamp(-I16, I16) as i16)
    }
}

/// A unit normal as normalised `i8`s.
#[inline]
pub(super) fn normal(n: &[f32; 3]) -> [i8; 3] {
    n.map(|c| (c * 127.0).round().clamp(-127.0, 127.0) as i8)
}

/// A texture coordinate as normalised `u16`s (`uv` in `[0, 1]`, see [`fits_u16`]).
#[inline]
pub(super) fn uv(uv: &[f32; 2]) -> [u16; 2] {
    uv.map(|c| (c * 65535.0).round().clamp(0.0, 65535.0) as u16)
}

/// Whether every coordinate is in `[0, 1]`, what normalised `u16` holds.
pub(super) fn fits_u16(uvs: &[[f32; 2]]) -> bool {
    uvs.iter().flatten().all(|c| (0.0..=1.0).contains(c))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_ones_are_refused() {
        for l in GlbLayout::ALL {
            assert_eq!(l.to_string().parse::<GlbLayout>(), Ok(l));
        }
        assert_eq!("PLAIN".parse::<GlbLayout>(), Ok(GlbLayout::Plain));
        assert!(
            "meshopt"
                .parse::<GlbLayout>()
                .unwrap_err()
                .to_string()
                .contains("meshopt")
        );
    }

    #[test]
    fn the_grid_holds_the_longest_vector_within_half_a_step() {
        let v = [[0.1, -0.05, 0.02], [-0.03, 0.12, 0.0]];
        let d = [[0.0, 0.0, -0.031]];
        let g = Grid::holding([&v[..], &d[..]]);
        let step = g.scale / I16;
        for p in v.iter().chain(&d) {
            let q = g.position(p);
            for c in 0..3 {
                let back = f32::from(q[c]) * step;
                assert!((back - p[c]).abs() <= 0.5 * step + 1e-9, "{p:?} → {q:?}");
            }
        }
        // The longest vector is on the grid's edge, not beyond it.
        let q = g.position(&v[1]);
        let length = q.iter().map(|&c| f64::from(c).powi(2)).sum::<f64>().sqrt();
        assert!((32766.0..=32767.5).contains(&length), "{q:?}: {length}");
        assert_eq!(Grid::holding([&[[0.0; 3]][..]]).scale, 1.0);
        assert_eq!(normal(&[1.0, -1.0, 0.0]), [127, -127, 0]);
        assert_eq!(uv(&[0.0, 1.0]), [0, 65535]);
        assert!(fits_u16(&[[0.0, 1.0]]) && !fits_u16(&[[1.01, 0.5]]));
    }
}
