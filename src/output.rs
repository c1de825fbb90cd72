//! Writing a fit: the mesh, the report and the preview, all or nothing.

use crate::model::{FaceModel, Fit};
use crate::regen::{self, Durability, FaceMesh, MeshFormat, Photo, RegenError};
use kfm_io::Transaction;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// The fit report (`face.json`): the method-neutral fit plus what ties it to
/// the written mesh.
#[derive(Debug, Serialize)]
pub struct FitReport<'a> {
    /// The fit: method, weights, camera, pose, errors, timings, method details.
    #[serde(flatten)]
    pub fit: &'a Fit,
    /// The landmark file that was fitted.
    pub input: &'a Path,
    /// The mesh written.
    pub mesh: &'a Path,
    /// sha256 (lower-case hex) of the mesh file's bytes (the `.obj` for OBJ):
    /// a report and a mesh from different runs (a run killed between the
    /// two renames) disagree here.
    pub mesh_sha256: &'a str,
    /// 68 indices into the POSITION accessor of the glb's one primitive (the
    /// vertices as written: seam copies of a textured glb come after them;
    /// OBJ: 0-based `v` lines).
    pub landmark_vertices: &'a [u32],
    /// Maps an output-mesh vertex `(x, y, z, 1)` to image pixels: the scaled
    /// orthographic projection `[[s, 0, 0, t_x], [0, −s, 0, t_y]]` (orthogonal
    /// rows of equal norm), see [`regen::image_from_model`]. A glb's vertices
    /// are in the head frame with the pose on the node: apply the node's
    /// rotation first (its scene coordinates are the output mesh).
    pub image_from_model: regen::ImageFromModel,
    /// ARKit's 52 blendshape coefficients of the fitted expression, by ARKit
    /// name (`c_u = Σ_e β_e · w_eu`, exact for the default template, whose
    /// expressions are made of these units; absent for other templates, whose
    /// expressions have no such decomposition). See [`crate::arkit`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub arkit: Option<std::collections::BTreeMap<&'static str, f64>>,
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

/// Where the outputs of one fit go, and how.
#[derive(Debug, Clone, Copy)]
pub struct FitOutputs<'a> {
    /// The landmark file fitted (recorded in the report).
    pub input: &'a Path,
    /// The mesh file.
    pub mesh: &'a Path,
    /// Its format.
    pub format: MeshFormat,
    /// The report file (JSON).
    pub report: &'a Path,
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
}

/// Why the outputs of a fit could not be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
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

/// Regenerates the mesh of `fit` and writes it, the report and the preview
/// as one [`Transaction`]: everything is computed and staged in temporary
/// files first, then renamed; when anything fails, every output path is left
/// as it was (an earlier file of the same name survives). The report records
/// the mesh file's sha256. Returns the mesh.
///
/// # Errors
/// See [`OutputError`]; every message names the file.
pub fn write_fit(
    template: &dyn FaceModel,
    fit: &Fit,
    outputs: &FitOutputs<'_>,
) -> Result<FaceMesh, OutputError> {
    let mesh = regen::regenerate(template, fit)?;
    // One flipped bit in an unhashed cache section gives NaN meshes: cheap to
    // catch here (one pass over the vertices), before anything is written.
    if !mesh.positions().iter().flatten().all(|c| c.is_finite()) {
        return Err(OutputError::NonFinite {
            path: outputs.mesh.to_path_buf(),
        });
    }
    let files: Vec<(PathBuf, Vec<u8>)> = match outputs.format {
        MeshFormat::Glb => {
            let options = regen::GlbOptions {
                bake_pose: outputs.bake_pose,
            };
            let bytes = match outputs.morph_targets {
                MorphTargetSet::Expressions => {
                    regen::glb_bytes_with(&mesh, outputs.photo, &options)?
                }
                MorphTargetSet::Arkit(units) => {
                    let targets = units.morph_targets(template, fit, &mesh)?;
                    let arkit = mesh.clone().with_morph_targets(targets)?;
                    regen::glb_bytes_with(&arkit, outputs.photo, &options)?
                }
            };
            vec![(outputs.mesh.to_path_buf(), bytes)]
        }
        MeshFormat::Obj => regen::obj_files(outputs.mesh, &mesh, outputs.photo)?,
    };
    let mesh_sha256 = files
        .iter()
        .find(|(p, _)| p == outputs.mesh)
        .map(|(_, bytes)| crate::template::anny::wheel::sha256_hex(bytes))
        .unwrap_or_default();
    let report = FitReport {
        fit,
        input: outputs.input,
        mesh: outputs.mesh,
        mesh_sha256: &mesh_sha256,
        landmark_vertices: mesh.landmark_vertices(),
        image_from_model: regen::image_from_model(fit),
        arkit: crate::arkit::fit_arkit(template, fit)
            .map(|c| crate::arkit::ARKIT_NAMES.iter().copied().zip(c).collect()),
    };
    let mut report = serde_json::to_vec_pretty(&report).map_err(|source| OutputError::Report {
        path: outputs.report.to_path_buf(),
        source,
    })?;
    report.push(b'\n');
    let preview = match outputs.preview {
        Some((path, landmarks)) => {
            let caption = caption(fit);
            let input = regen::PreviewInput {
                mesh: &mesh,
                input_landmarks: landmarks,
                photo: outputs.photo,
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
        None => None,
    };
    let mut tx = Transaction::new(outputs.durability);
    let stage = |tx: &mut Transaction, path: &Path, bytes: &[u8]| -> Result<(), OutputError> {
        tx.stage_bytes(path, bytes)
            .map_err(|e| OutputError::Regen(e.into()))
    };
    for (path, bytes) in &files {
        stage(&mut tx, path, bytes)?;
    }
    stage(&mut tx, outputs.report, &report)?;
    if let Some((path, png)) = &preview {
        stage(&mut tx, path, png)?;
    }
    tx.commit().map_err(|e| OutputError::Regen(e.into()))?;
    Ok(mesh)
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
