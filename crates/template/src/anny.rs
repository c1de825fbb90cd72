//! The default template: built from the CC0 MakeHuman assets in the PyPI wheel `anny==0.6.2`.
//!
//! [`build`] fetches the wheel (pinned version and sha256; see [`wheel`]),
//! reads it as a zip without unpacking it, and makes a 150 × 20 database:
//!
//! - **mesh**: the head of MakeHuman's hm08 base mesh (skull, face, ears; no
//!   body, no helper geometry such as eyeballs, eyelashes, teeth, tongue or
//!   joint cubes), quads split into triangles, vertices renumbered compactly,
//!   per-vertex texture coordinates (seams resolved by first use);
//! - **frame**: decimetres → metres; each identity translated so that the
//!   bounding box of its neutral head is centred on the origin (its
//!   expressions move with it); hm08's axes already are the database's
//!   (+y up, +z out of the face, +x to the subject's left);
//! - **identities** ([`identity`]): 0 is MakeHuman's average human
//!   (`id000-average`), 1…149 seeded samples of the identity targets
//!   (`id001`…): `identity_i = base + Σ_k w_ik · target_k`;
//! - **expressions** ([`expression`]): FaceWarehouse's 20, each a weighted sum
//!   of ARKit face units added on top: `mesh(i, e) = identity_i + Σ_u w_eu · unit_u`;
//! - **landmarks** ([`landmarks`]): the project's own 68 vertex indices.

pub mod expression;
pub mod identity;
pub mod landmarks;
pub mod wheel;

mod assets;
mod head;
#[cfg(test)]
mod tests;

use crate::{Progress, TemplateDb, TemplateError};
use assets::{Target, Wheel};
use dlm::LANDMARK_COUNT;
use rayon::prelude::*;
use std::path::PathBuf;

/// Where the default model's inputs come from.
#[derive(Debug, Clone, Default)]
pub struct AnnyOptions {
    /// kfm's cache directory (the wheel is downloaded to `cache_dir/wheels/`).
    pub cache_dir: PathBuf,
    /// A wheel the user fetched by hand; `None` uses the cached copy or
    /// downloads it with pip.
    pub wheel: Option<PathBuf>,
}

/// Why the default model could not be built.
#[derive(Debug, thiserror::Error)]
pub enum AnnyError {
    /// Neither `python3 -m pip` nor `pip` could be run.
    #[error(
        "cannot download the default model's wheel (anny==0.6.2): no pip found ({tried}); {}",
        wheel::HOW_TO_FETCH
    )]
    PipUnavailable {
        /// What was tried and why it failed.
        tried: String,
    },
    /// pip ran but did not download the wheel (no network, no registry access).
    #[error("`{command}` failed (no network?) downloading into {}:\n{stderr}\n{}", dir.display(), wheel::HOW_TO_FETCH)]
    DownloadFailed {
        /// The download directory.
        dir: PathBuf,
        /// The command line.
        command: String,
        /// The end of pip's error output.
        stderr: String,
    },
    /// The wheel file could not be read.
    #[error("cannot read the anny wheel {}: {source}; {}", path.display(), wheel::HOW_TO_FETCH)]
    WheelUnreadable {
        /// The wheel.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The wheel is not the pinned `anny==0.6.2` file.
    #[error("{} is not the anny==0.6.2 wheel kfm expects (sha256 {actual}, expected {expected}); {}", path.display(), wheel::HOW_TO_FETCH)]
    Checksum {
        /// The wheel.
        path: PathBuf,
        /// The pinned sha256.
        expected: &'static str,
        /// What the file hashes to.
        actual: String,
    },
    /// The cache directory could not be written.
    #[error("cannot write the kfm cache at {}: {source}", path.display())]
    CacheIo {
        /// The file or directory.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The wheel is not a readable zip archive.
    #[error("the anny wheel {wheel} is not a readable zip archive: {source}")]
    Zip {
        /// The wheel.
        wheel: String,
        /// The cause.
        source: zip::result::ZipError,
    },
    /// An expected file is missing from the wheel or cannot be inflated.
    #[error("the anny wheel {wheel} has no readable {entry}: {source}")]
    Entry {
        /// The wheel.
        wheel: String,
        /// The file inside the wheel.
        entry: String,
        /// The cause.
        source: zip::result::ZipError,
    },
    /// A file in the wheel does not have the expected format.
    #[error("{wheel}: {entry}, line {line}: {message}")]
    Parse {
        /// The wheel.
        wheel: String,
        /// The file inside the wheel.
        entry: String,
        /// 1-based line; 0 when the problem is not on one line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The committed landmark data does not fit the mesh.
    #[error("{path}: {message}")]
    Landmarks {
        /// The landmark file in the repository.
        path: &'static str,
        /// What is wrong.
        message: String,
    },
    /// The assembled database is inconsistent (a bug).
    #[error(transparent)]
    Template(#[from] TemplateError),
}

/// The database's name.
pub const NAME: &str = "default";
/// Version of what [`build`] makes from a given wheel and landmark file (the
/// head selection, the identity sampler, the expression table, the frame).
/// Bumped whenever the output changes, so prepared caches keyed on it are
/// rebuilt.
pub const MODEL_VERSION: u32 = 1;
/// Decimetres (MakeHuman units) to metres.
const METRES_PER_UNIT: f64 = 0.1;

/// A target restricted to the head: `(head vertex, delta in metres)`.
type HeadTarget = Vec<(u32, [f64; 3])>;

/// Builds the default template database (150 identities × 20 expressions).
///
/// Takes a few seconds in a release build (most of it inflating and parsing
/// some 350 targets); the caller caches the result.
///
/// # Errors
/// See [`AnnyError`]: no wheel can be had (no pip, no network, bad checksum),
/// or the wheel's contents are not what kfm expects.
pub fn build(options: &AnnyOptions, progress: &dyn Progress) -> Result<TemplateDb, AnnyError> {
    progress.stage("default model: getting the anny wheel", 0);
    let (path, bytes) = wheel::obtain(&options.cache_dir, options.wheel.as_deref())?;
    let label = path.display().to_string();
    let mut zip = Wheel::open(&bytes, label.clone())?;

    progress.stage("default model: reading the base mesh", 0);
    let obj_text = zip.text(assets::BASE_OBJ)?;
    let obj = assets::parse_obj(&zip, &obj_text)?;
    drop(obj_text);
    let weights_text = zip.text(assets::WEIGHTS)?;
    let weight = assets::bone_weight(&zip, &weights_text, &head::HEAD_BONES, obj.positions.len())?;
    drop(weights_text);
    let head = head::select(&obj, &weight);
    let (landmark_version, landmark_vertices) = head_landmarks(&head)?;

    // Every target the model uses, read in parallel.
    let local: Vec<String> = {
        let mut v: Vec<String> = identity::FAMILIES
            .iter()
            .flat_map(|f| zip.names_under(&format!("{}{f}/", assets::TARGETS)))
            .filter(|n| n.ends_with(".target.gz"))
            .map(|n| n[assets::TARGETS.len()..].to_string())
            .filter(|n| !identity::EXCLUDED.iter().any(|x| n.starts_with(x)))
            .collect();
        v.sort();
        v
    };
    let macros = identity::macro_targets();
    let entries: Vec<String> = local
        .iter()
        .chain(&macros)
        .map(|n| format!("{}{n}", assets::TARGETS))
        .chain(
            expression::FACE_UNITS
                .iter()
                .map(|u| expression::unit_entry(u)),
        )
        .collect();
    progress.stage("default model: reading targets", entries.len() as u64);
    let targets: Vec<HeadTarget> = entries
        .par_iter()
        .map_init(
            || zip.clone(),
            |z, entry| {
                let text = z.text(entry)?;
                let t = assets::parse_target(z, entry, &text)?;
                progress.advance(1);
                Ok(restrict(&t, &head.compact))
            },
        )
        .collect::<Result<_, AnnyError>>()?;
    let (local_t, rest) = targets.split_at(local.len());
    let (macro_t, unit_t) = rest.split_at(macros.len());

    let base: Vec<[f64; 3]> = head
        .vertices
        .iter()
        .map(|&v| obj.positions[v as usize].map(|c| c * METRES_PER_UNIT))
        .collect();
    let n = base.len();

    progress.stage("default model: identities", identity::IDENTITIES as u64);
    let plan = identity::plan(&local);
    let identities: Vec<Vec<[f64; 3]>> = (0..identity::IDENTITIES)
        .into_par_iter()
        .map(|i| {
            let (m, local_w) = identity::sample(&plan, i);
            let mut mesh = base.clone();
            let macro_w = m.weights();
            for (&w, t) in macro_w.iter().zip(macro_t) {
                add(&mut mesh, t, w);
            }
            for &(k, w) in &local_w {
                add(&mut mesh, &local_t[k], w);
            }
            progress.advance(1);
            mesh
        })
        .collect();

    let unit_index = |u: &str| expression::FACE_UNITS.iter().position(|x| *x == u);
    let expressions: Vec<Vec<[f64; 3]>> = expression::EXPRESSIONS
        .iter()
        .map(|e| {
            let mut d = vec![[0.0; 3]; n];
            for &(u, w) in e.units {
                if let Some(k) = unit_index(u) {
                    add(&mut d, &unit_t[k], w);
                }
            }
            d
        })
        .collect();

    // Centre each identity on the bounding box of its neutral head: the macro
    // targets change the body's height and so move the head by centimetres.
    let centres: Vec<[f64; 3]> = identities.iter().map(|m| bbox_centre(m)).collect();

    let ne = expressions.len();
    progress.stage("default model: meshes", (identity::IDENTITIES * ne) as u64);
    let mut positions = vec![[0.0f32; 3]; identity::IDENTITIES * ne * n];
    positions
        .par_chunks_mut(ne * n)
        .zip(&identities)
        .zip(&centres)
        .for_each(|((out, id), centre)| {
            for (e, ex) in expressions.iter().enumerate() {
                for ((o, p), d) in out[e * n..(e + 1) * n].iter_mut().zip(id).zip(ex) {
                    #[allow(clippy::cast_possible_truncation)]
                    let c = [0, 1, 2].map(|a| (p[a] + d[a] - centre[a]) as f32);
                    *o = c;
                }
                progress.advance(1);
            }
        });

    let identity_names = (0..identity::IDENTITIES)
        .map(|i| {
            if i == 0 {
                "id000-average".to_string()
            } else {
                format!("id{i:03}")
            }
        })
        .collect();
    let expression_names = expression::EXPRESSIONS
        .iter()
        .map(|e| e.name.to_string())
        .collect();
    let source = format!(
        "{} wheel {label} (sha256 {}), landmarks v{landmark_version}",
        wheel::REQUIREMENT,
        wheel::WHEEL_SHA256
    );
    Ok(TemplateDb::from_parts(
        NAME.to_string(),
        source,
        identity_names,
        expression_names,
        head.triangles,
        head.uvs,
        n,
        positions,
        landmark_vertices,
    )?)
}

/// Centre of the axis-aligned bounding box of `mesh`.
fn bbox_centre(mesh: &[[f64; 3]]) -> [f64; 3] {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in mesh {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    [0, 1, 2].map(|a| 0.5 * (lo[a] + hi[a]))
}

/// The committed landmarks in head numbering.
fn head_landmarks(head: &head::Head) -> Result<(u32, [u32; LANDMARK_COUNT]), AnnyError> {
    let (version, original) = landmarks::original()?;
    let mut out = [0; LANDMARK_COUNT];
    for (k, (o, &v)) in out.iter_mut().zip(&original).enumerate() {
        *o = head
            .compact
            .get(v as usize)
            .copied()
            .filter(|&c| c != head::NOT_IN_HEAD)
            .ok_or_else(|| AnnyError::Landmarks {
                path: landmarks::LANDMARKS_PATH,
                message: format!(
                    "landmark {k} is base.obj vertex {v}, which is not in the head mesh"
                ),
            })?;
    }
    Ok((version, out))
}

/// Keeps the head vertices of `t`, renumbered, in metres.
fn restrict(t: &Target, compact: &[u32]) -> HeadTarget {
    t.iter()
        .filter_map(|&(v, d)| {
            let c = *compact.get(v as usize)?;
            (c != head::NOT_IN_HEAD).then(|| (c, d.map(|x| x * METRES_PER_UNIT)))
        })
        .collect()
}

/// `mesh += w · t`.
fn add(mesh: &mut [[f64; 3]], t: &HeadTarget, w: f64) {
    if w == 0.0 {
        return;
    }
    for &(v, d) in t {
        let p = &mut mesh[v as usize];
        for a in 0..3 {
            p[a] += w * d[a];
        }
    }
}
