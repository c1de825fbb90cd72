//! Writing a fit: the mesh, the report and the preview, all or nothing.

use crate::model::{FaceModel, Fit};
use crate::regen::{self, Durability, FaceMesh, MeshFormat, Photo, RegenError};
use kfm_io::{OutputGuard, Transaction};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// The fit report (`face.json`): the method-neutral fit plus what ties it to
/// the written mesh (the mesh fields are left out when no mesh is written).
#[derive(Debug, Serialize)]
pub struct FitReport<'a> {
    /// The fit: method, weights, camera, pose, errors, timings, method details.
    #[serde(flatten)]
    pub fit: &'a Fit,
    /// The landmark file that was fitted.
    pub input: &'a Path,
    /// Where in its file the face was, and what the file says about it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub source: Option<FaceSource<'a>>,
    /// The mesh written.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mesh: Option<&'a Path>,
    /// [`kfm_io::content_hash`] (BLAKE3, hex) of the mesh file's bytes (the
    /// `.obj` for OBJ): a report and a mesh from different runs (a run killed
    /// between the two renames) disagree here.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mesh_blake3: Option<&'a str>,
    /// 68 indices into the POSITION accessor of the glb's one primitive (the
    /// vertices as written: seam copies of a textured glb come after them;
    /// OBJ: 0-based `v` lines).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub landmark_vertices: Option<&'a [u32]>,
    /// Maps an output-mesh vertex `(x, y, z, 1)` to image pixels: the scaled
    /// orthographic projection `[[s, 0, 0, t_x], [0, −s, 0, t_y]]` (orthogonal
    /// rows of equal norm), see [`regen::image_from_model`]. A glb's vertices
    /// are in the head frame with the pose on the node: apply the node's
    /// rotation first (its scene coordinates are the output mesh).
    pub image_from_model: regen::ImageFromModel,
    /// How to read `expression_weights` ([`EXPRESSION_CONVENTION`]), in the
    /// report itself: the first expression's weight (neutral) is implied by
    /// the others and is negative when they sum above 1.
    pub expression_convention: &'static str,
    /// The weights of every expression but the first (neutral), by name, in
    /// the template's order: the glb's morph target weights, the offsets
    /// from the neutral face a viewer applies.
    pub morph_target_weights: MorphTargetWeights<'a>,
    /// ARKit's 52 blendshape coefficients of the fitted expression, by ARKit
    /// name (`c_u = Σ_e β_e · w_eu`, exact for the default template, whose
    /// expressions are made of these units; absent for other templates, whose
    /// expressions have no such decomposition). See [`crate::arkit`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub arkit: Option<std::collections::BTreeMap<&'static str, f64>>,
}

/// What a report's `expression_convention` says.
pub const EXPRESSION_CONVENTION: &str = "expression_weights sum to 1: the face is the first expression (neutral) \
     plus, for each other expression e, weight_e × (expression_e − neutral); those weights are \
     morph_target_weights, the glb's morph target weights. The neutral weight is 1 minus their sum, \
     so it is negative when they sum above 1.";

/// The weights of a fit's expressions but the first, by name, in order (a
/// JSON object whose keys keep the template's order).
#[derive(Debug, Clone, Copy)]
pub struct MorphTargetWeights<'a> {
    /// The expression names (the first is the base face).
    pub names: &'a [String],
    /// The weights, parallel to `names`.
    pub weights: &'a [f64],
}

impl Serialize for MorphTargetWeights<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = s.serialize_map(Some(self.names.len().saturating_sub(1)))?;
        for (name, w) in self.names.iter().zip(self.weights).skip(1) {
            map.serialize_entry(name, w)?;
        }
        map.end()
    }
}

/// Which morph targets a glb gets.
#[derive(Debug, Clone, Copy, Default)]
pub enum MorphTargetSet<'a> {
    /// The fitted identity's template expressions, at the fitted β (the default).
    #[default]
    Expressions,
    /// The 52 ARKit units on the fitted identity's neutral face, at the fitted
    /// ARKit coefficients (default template only; [`crate::arkit`]).
    Arkit(&'a crate::arkit::ArkitUnits),
}

/// Where a fitted face came from in its landmark file (the report's `source`).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct FaceSource<'a> {
    /// The format the file was read as (`json`, `pts`, `openface_csv`, `text`).
    #[serde(serialize_with = "format_name")]
    pub format: crate::dlm::Format,
    /// Whether the file's coordinates were normalised and scaled to pixels.
    pub normalised: bool,
    /// 0-based position of the document in a stream of several (JSON Lines
    /// on standard input); absent for a file.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub document: Option<usize>,
    /// The face's `index` in the file and the file's metadata for it
    /// (OpenFace: `line`, `frame`, `face_id`, `timestamp`, `confidence`).
    #[serde(flatten)]
    pub face: &'a crate::dlm::FaceInfo,
}

/// A format by its [`crate::dlm::Format::name`].
fn format_name<S: serde::Serializer>(f: &crate::dlm::Format, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(f.name())
}

/// Where the outputs of one fit go, and how.
#[derive(Debug, Clone, Copy)]
pub struct FitOutputs<'a> {
    /// The landmark file fitted (recorded in the report).
    pub input: &'a Path,
    /// Where in the file the face was (recorded in the report).
    pub source: Option<FaceSource<'a>>,
    /// The mesh file; `None` writes no mesh and skips regenerating it unless
    /// a preview is asked for (pose and weights only, the fastest).
    pub mesh: Option<&'a Path>,
    /// Its format.
    pub format: MeshFormat,
    /// The report file (JSON, pretty-printed); `None` writes none and the
    /// caller gets the report as one line from [`WrittenFit::report`] (for
    /// standard output or JSON Lines).
    pub report: Option<&'a Path>,
    /// A preview PNG, drawn with these input landmarks.
    pub preview: Option<(&'a Path, &'a [[f64; 2]])>,
    /// The photo: texture for the mesh and background of the preview.
    pub photo: Option<&'a Photo>,
    /// Whether each file is fsynced before its rename.
    pub durability: Durability,
    /// The glb's morph targets.
    pub morph_targets: MorphTargetSet<'a>,
    /// Write posed vertices instead of the head frame with the pose on the
    /// glb's node ([`regen::GlbOptions::bake_pose`]).
    pub bake_pose: bool,
    /// How the glb stores its vertices ([`regen::GlbLayout`]).
    pub glb_layout: regen::GlbLayout,
    /// What no output may replace besides `input` (which is always
    /// protected): the template's files and kfm's cache
    /// ([`crate::template::protect`]), other inputs. `None`: `input` only.
    pub guard: Option<&'a OutputGuard>,
}

/// Why the outputs of a fit could not be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// An output would replace the input, a file of the template, a file in
    /// kfm's cache, or another output. Nothing was written.
    #[error(transparent)]
    Refused(kfm_io::IoError),
    /// Regenerating, encoding or writing the mesh or preview failed.
    #[error(transparent)]
    Regen(#[from] RegenError),
    /// The report could not be serialised.
    #[error("{}: cannot serialise the report: {source}", path.display())]
    Report {
        /// The report file.
        path: PathBuf,
        /// The cause.
        source: serde_json::Error,
    },
    /// The regenerated mesh has a non-finite vertex position: the template's
    /// positions are damaged (see [`crate::template::repair`]). Nothing was written.
    #[error("{}: the regenerated mesh has non-finite vertex positions (a damaged template cache?)", path.display())]
    NonFinite {
        /// The mesh file that was not written.
        path: PathBuf,
    },
    /// The preview could not be encoded as PNG.
    #[error("{}: cannot encode the preview: {source}", path.display())]
    Preview {
        /// The preview file.
        path: PathBuf,
        /// The cause.
        source: image::ImageError,
    },
}

/// What [`write_fit`] made.
#[derive(Debug)]
pub struct WrittenFit {
    /// The regenerated mesh (`None` when neither a mesh nor a preview was asked for).
    pub mesh: Option<FaceMesh>,
    /// The report as one line of JSON (no newline) when
    /// [`FitOutputs::report`] is `None`; `None` when it was written to that file.
    pub report: Option<String>,
}

/// Regenerates the mesh of `fit` and writes it, the report and the preview
/// as one [`Transaction`]: everything is computed and staged in temporary
/// files first, then renamed; when anything fails, every output path is left
/// as it was (an earlier file of the same name survives). The report records
/// the mesh file's BLAKE3 hash. Returns the mesh and the report. Before
/// anything is staged, every file is checked against [`FitOutputs::guard`]
/// and `input`.
///
/// # Errors
/// See [`OutputError`]; every message names the file.
pub fn write_fit(
    template: &dyn FaceModel,
    fit: &Fit,
    outputs: &FitOutputs<'_>,
) -> Result<WrittenFit, OutputError> {
    let report_path = outputs.report.unwrap_or(outputs.input);
    let mesh = if outputs.mesh.is_some() || outputs.preview.is_some() {
        let mesh = regen::regenerate(template, fit)?;
        // One flipped bit in an unhashed cache section gives NaN meshes: cheap to
        // catch here (one pass over the vertices), before anything is written.
        if !mesh.positions().iter().flatten().all(|c| c.is_finite()) {
            return Err(OutputError::NonFinite {
                path: outputs
                    .mesh
                    .or(outputs.preview.map(|(p, _)| p))
                    .unwrap_or(report_path)
                    .to_path_buf(),
            });
        }
        Some(mesh)
    } else {
        None
    };
    // The photo baked once: the glb (or OBJ) and the preview show the same texture.
    let baked = match (outputs.photo, &mesh) {
        (Some(photo), Some(mesh)) => Some(regen::bake::bake_mesh(mesh, photo)?),
        _ => None,
    };
    // Each file as the pieces it is written from (a glb's head and BIN bytes
    // stay apart: no copy of the BIN chunk to join them).
    let files: Vec<(PathBuf, Vec<Vec<u8>>)> = match (outputs.mesh, &mesh) {
        (Some(path), Some(mesh)) => match outputs.format {
            MeshFormat::Glb => {
                let options = regen::GlbOptions {
                    bake_pose: outputs.bake_pose,
                    layout: outputs.glb_layout,
                };
                let glb = match outputs.morph_targets {
                    MorphTargetSet::Expressions => {
                        regen::glb_with_texture(mesh, baked.as_ref(), &options)?
                    }
                    MorphTargetSet::Arkit(units) => {
                        let targets = units.morph_targets(template, fit, mesh)?;
                        let arkit = mesh.clone().with_morph_targets(targets)?;
                        regen::glb_with_texture(&arkit, baked.as_ref(), &options)?
                    }
                };
                vec![(path.to_path_buf(), Vec::from(glb.into_parts()))]
            }
            MeshFormat::Obj => regen::obj_files_with_texture(path, mesh, baked.as_ref())?
                .into_iter()
                .map(|(p, bytes)| (p, vec![bytes]))
                .collect(),
        },
        _ => Vec::new(),
    };
    guard(outputs, files.iter().map(|(p, _)| p.as_path()))?;
    let mesh_blake3 = outputs.mesh.and_then(|mesh_path| {
        files
            .iter()
            .find(|(p, _)| p == mesh_path)
            .map(|(_, parts)| {
                kfm_io::content_hash_of_parts(&parts.iter().map(Vec::as_slice).collect::<Vec<_>>())
            })
    });
    let report = FitReport {
        fit,
        input: outputs.input,
        source: outputs.source,
        mesh: outputs.mesh,
        mesh_blake3: mesh_blake3.as_deref(),
        landmark_vertices: outputs
            .mesh
            .and(mesh.as_ref())
            .map(|m| &m.landmark_vertices()[..]),
        image_from_model: regen::image_from_model(fit),
        expression_convention: EXPRESSION_CONVENTION,
        morph_target_weights: MorphTargetWeights {
            names: &fit.expression_names,
            weights: &fit.expression_weights,
        },
        arkit: crate::arkit::fit_arkit(template, fit)
            .map(|c| crate::arkit::ARKIT_NAMES.iter().copied().zip(c).collect()),
    };
    let report_error = |source| OutputError::Report {
        path: report_path.to_path_buf(),
        source,
    };
    let preview = match (outputs.preview, &mesh) {
        (Some((path, landmarks)), Some(mesh)) => {
            let caption = caption(fit);
            let input = regen::PreviewInput {
                mesh,
                input_landmarks: landmarks,
                photo: outputs.photo,
                texture: baked.as_ref(),
                caption: Some(&caption),
            };
            let mut png = Vec::new();
            regen::preview(&input)?
                .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
                .map_err(|source| OutputError::Preview {
                    path: path.to_path_buf(),
                    source,
                })?;
            Some((path, png))
        }
        _ => None,
    };
    let mut tx = Transaction::new(outputs.durability);
    let stage = |tx: &mut Transaction, path: &Path, bytes: &[u8]| -> Result<(), OutputError> {
        tx.stage_bytes(path, bytes)
            .map_err(|e| OutputError::Regen(e.into()))
    };
    for (path, parts) in &files {
        tx.stage(path, |w| parts.iter().try_for_each(|p| w.write_all(p)))
            .map_err(|e| OutputError::Regen(e.into()))?;
    }
    let report = match outputs.report {
        Some(path) => {
            let mut bytes = serde_json::to_vec_pretty(&report).map_err(report_error)?;
            bytes.push(b'\n');
            stage(&mut tx, path, &bytes)?;
            None
        }
        None => Some(serde_json::to_string(&report).map_err(report_error)?),
    };
    if let Some((path, png)) = &preview {
        stage(&mut tx, path, png)?;
    }
    tx.commit().map_err(|e| OutputError::Regen(e.into()))?;
    Ok(WrittenFit { mesh, report })
}

/// Refuses, before anything is written, a file of `outputs` (the mesh's
/// `files`, the report, the preview) that would replace `outputs.input`,
/// anything `outputs.guard` holds, or another of them.
fn guard<'p>(
    outputs: &FitOutputs<'p>,
    files: impl Iterator<Item = &'p Path>,
) -> Result<(), OutputError> {
    let mut guard = outputs
        .guard
        .cloned()
        .unwrap_or_else(|| OutputGuard::new("give the outputs other names"));
    let input = outputs.input;
    if input != Path::new("-") && input != Path::new(crate::dlm::IN_MEMORY_ORIGIN) {
        guard.input(input);
    }
    let preview = outputs.preview.map(|(p, _)| p);
    for path in files.chain(outputs.report).chain(preview) {
        guard.output(path).map_err(OutputError::Refused)?;
    }
    Ok(())
}

/// One line on a fit: errors, pose and the strongest expression.
#[must_use]
pub fn caption(fit: &Fit) -> String {
    let (expression, weight) = fit
        .expression_weights
        .iter()
        .enumerate()
        // The first of equal weights wins, so the caption is deterministic.
        .max_by(|a, b| a.1.total_cmp(b.1).then(b.0.cmp(&a.0)))
        .map_or(("?", 0.0), |(e, &w)| {
            (fit.expression_names.get(e).map_or("?", String::as_str), w)
        });
    format!(
        "Kendall error {:.4}, NME {:.4}, yaw {:.1}° pitch {:.1}° roll {:.1}°, {expression} {:.0}%",
        fit.kendall_error,
        fit.nme,
        fit.pose.yaw_deg,
        fit.pose.pitch_deg,
        fit.pose.roll_deg,
        100.0 * weight
    )
}
