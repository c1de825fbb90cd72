//! Template specs: which database to use, as the CLI and `kfm::fit` name it.

use crate::TemplateError;
use crate::facewarehouse::is_facewarehouse_root;
use crate::synthetic::{SyntheticSpec, SyntheticSpecError};
use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

/// Which template database to use.
///
/// Written (see [`TemplateSpec::parse`]) as `default`,
/// `synthetic:IDSxEXPRS[xVERTICES][:SEED]`, or a path: a folder with
/// `Tester_<n>` sub-folders is a FaceWarehouse root, any other folder an OBJ
/// folder `identity/expression.obj`, a file a prepared cache. The prefixes
/// `facewarehouse:`, `obj:` and `cache:` force the kind of a path.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum TemplateSpec {
    /// kfm's default model (CC0, built from the anny wheel on first use).
    #[default]
    Default,
    /// A synthetic database.
    Synthetic(SyntheticSpec),
    /// FaceWarehouse as distributed.
    FaceWarehouse {
        /// The folder holding `Tester_1`, `Tester_2`, ….
        root: PathBuf,
        /// The landmark index file; `None`: [`crate::LoadOptions::landmarks`],
        /// then `root/landmarks.json` or `root/landmarks.txt`.
        landmarks: Option<PathBuf>,
    },
    /// A folder of OBJ files `identity/expression.obj`.
    ObjFolder {
        /// The folder holding one sub-folder per identity.
        root: PathBuf,
        /// The landmark index file; `None`: [`crate::LoadOptions::landmarks`],
        /// then `root/landmarks.json` or `root/landmarks.txt`.
        landmarks: Option<PathBuf>,
    },
    /// A prepared cache file (from `kfm template prepare` or [`crate::cache::write_cache`]).
    Cache(PathBuf),
}

impl TemplateSpec {
    /// Parses a spec (see the type docs); paths are classified by looking at
    /// the file system.
    ///
    /// # Errors
    /// [`TemplateError::Spec`] for an empty text, a bad synthetic spec, or a
    /// path that does not exist.
    pub fn parse(text: &str) -> Result<Self, TemplateError> {
        let bad = |reason: String| TemplateError::Spec {
            spec: text.to_owned(),
            reason,
        };
        let t = text.trim();
        if t.is_empty() {
            return Err(bad("empty template spec".into()));
        }
        if t.eq_ignore_ascii_case("default") {
            return Ok(Self::Default);
        }
        if let Some(s) = t.strip_prefix("synthetic:") {
            let spec: SyntheticSpec = s
                .parse()
                .map_err(|e: SyntheticSpecError| bad(e.to_string()))?;
            // Over a sanity cap: refused now, before any work (a zero size is
            // reported when generating, as before).
            if let Err(e @ SyntheticSpecError::TooLarge { .. }) = spec.check() {
                return Err(bad(e.to_string()));
            }
            return Ok(Self::Synthetic(spec));
        }
        let existing = |p: &str| -> Result<PathBuf, TemplateError> {
            let path = PathBuf::from(p);
            if path.exists() {
                Ok(path)
            } else {
                Err(bad(format!("{}: no such file or folder", path.display())))
            }
        };
        if let Some(p) = t.strip_prefix("facewarehouse:") {
            return Ok(Self::FaceWarehouse {
                root: existing(p)?,
                landmarks: None,
            });
        }
        if let Some(p) = t.strip_prefix("obj:") {
            return Ok(Self::ObjFolder {
                root: existing(p)?,
                landmarks: None,
            });
        }
        if let Some(p) = t.strip_prefix("cache:") {
            return Ok(Self::Cache(existing(p)?));
        }
        let path = existing(t)?;
        Ok(Self::from_path(path))
    }

    /// Classifies an existing path: FaceWarehouse root, OBJ folder or cache file.
    #[must_use]
    pub fn from_path(path: PathBuf) -> Self {
        if path.is_dir() {
            if is_facewarehouse_root(&path) {
                Self::FaceWarehouse {
                    root: path,
                    landmarks: None,
                }
            } else {
                Self::ObjFolder {
                    root: path,
                    landmarks: None,
                }
            }
        } else {
            Self::Cache(path)
        }
    }

    /// The root folder or file of a spec read from disk.
    #[must_use]
    pub fn path(&self) -> Option<&Path> {
        match self {
            Self::Default | Self::Synthetic(_) => None,
            Self::FaceWarehouse { root, .. } | Self::ObjFolder { root, .. } => Some(root),
            Self::Cache(p) => Some(p),
        }
    }
}

impl FromStr for TemplateSpec {
    type Err = TemplateError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::parse(s)
    }
}

impl fmt::Display for TemplateSpec {
    /// `default`, `synthetic:150x20:7`, `facewarehouse:PATH`, `obj:PATH`,
    /// `cache:PATH`; parses back to the same spec except for the landmark file.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Default => f.write_str("default"),
            Self::Synthetic(s) => write!(f, "synthetic:{s}"),
            Self::FaceWarehouse { root, .. } => write!(f, "facewarehouse:{}", root.display()),
            Self::ObjFolder { root, .. } => write!(f, "obj:{}", root.display()),
            Self::Cache(p) => write!(f, "cache:{}", p.display()),
        }
    }
}
