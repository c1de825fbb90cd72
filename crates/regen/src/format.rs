//! The mesh file formats kfm writes.

use std::fmt;
use std::path::Path;
use std::str::FromStr;

/// Mesh file formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MeshFormat {
    /// glTF binary, with the fitted identity's expressions as morph targets ([`crate::write_glb`]).
    Glb,
    /// Wavefront OBJ (+ `.mtl` and the texture with a photo; [`crate::write_obj`]).
    Obj,
}

impl MeshFormat {
    /// Every format, in `--help` order.
    pub const ALL: [MeshFormat; 2] = [MeshFormat::Glb, MeshFormat::Obj];

    /// The format a file name asks for: `.glb` or `.obj` (any case).
    #[must_use]
    pub fn from_path(path: &Path) -> Option<Self> {
        path.extension()?.to_str()?.parse().ok()
    }

    /// The file extension, without the dot (also the format's name).
    #[must_use]
    pub const fn extension(self) -> &'static str {
        match self {
            Self::Glb => "glb",
            Self::Obj => "obj",
        }
    }
}

impl fmt::Display for MeshFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.extension())
    }
}

/// The error of parsing a [`MeshFormat`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown mesh format {0:?}: expected \"glb\" or \"obj\"")]
pub struct ParseMeshFormatError(pub String);

impl FromStr for MeshFormat {
    type Err = ParseMeshFormatError;

    /// A format by name or extension (`glb`, `obj`, any case).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|f| f.extension().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| ParseMeshFormatError(s.to_owned()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_extensions_round_trip() {
        for f in MeshFormat::ALL {
            assert_eq!(f.to_string().parse::<MeshFormat>(), Ok(f));
            let name = format!("face.{}", f.extension().to_uppercase());
            assert_eq!(MeshFormat::from_path(Path::new(&name)), Some(f));
        }
        assert_eq!(MeshFormat::from_path(Path::new("face.png")), None);
        assert_eq!(MeshFormat::from_path(Path::new("face")), None);
        assert!(
            "stl"
                .parse::<MeshFormat>()
                .unwrap_err()
                .to_string()
                .contains("stl")
        );
    }
}
