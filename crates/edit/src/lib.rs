//! Expression editing (the paper's Section 6.5, Figs. 14–15): a fitted face
//! with new expression weights, its regenerated mesh, and the photo it was
//! fitted to re-rendered with the new expression.
//!
//! ```text
//! face.json (model::Fit) ──read_fit──► Fit ──edit_fit(ExpressionEdit)──► Edit (old → new β)
//!    face_model_for(template, fit) ─► the FaceModel the fit's method regenerates through
//!    write_edit ─► edited.glb (regen::regenerate of the edited Fit, Algorithm 2)
//!               ├► edited.json (the edited Fit + what changed: EditReport)
//!               └► edited.png (photo::render_edit: the photo with the new expression)
//! ```
//!
//! The identity weights and the camera stay the fit's; only the expression
//! weights change ([`weights`] has the rule). A textured glb keeps the photo
//! where the fit put it: the texture is baked from the *fitted* mesh and laid
//! on the edited one (same vertices), so an opened mouth does not smear the
//! lips' pixels.
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use std::sync::Arc;
//! use template::{LoadOptions, NoProgress, TemplateSpec};
//! let template = Arc::new(template::load(&TemplateSpec::Default, &LoadOptions::from_env(), &NoProgress)?);
//! let fit = edit::read_fit("face.json".as_ref())?;
//! let model = edit::face_model_for(&template, &fit)?;
//! let change = edit::ExpressionEdit {
//!     settings: vec!["smile=0.8".parse()?],
//!     ..Default::default()
//! };
//! let edited = edit::edit_fit(&*model, &fit, "face.json".as_ref(), &change)?;
//! let outputs = edit::EditOutputs { mesh: Some("smiling.glb".as_ref()), ..Default::default() };
//! edit::write_edit(&*model, &edited, &outputs)?;
//! # Ok(()) }
//! ```
#![deny(missing_docs)]
#![cfg_attr(test, allow(clippy::unwrap_used))]

mod error;
pub mod photo;
pub mod weights;

pub use error::EditError;
pub use photo::{PhotoEdit, PhotoStats, render_edit};
pub use weights::{
    Base, ExpressionEdit, ExpressionRef, MAX_WEIGHT, Setting, WeightChange, edited_weights,
    neutral_index,
};

use model::{FaceModel, Fit};
use regen::{Durability, FaceMesh, MorphTargets, Photo};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use template::TemplateDb;

/// Largest fit report read, bytes.
pub const MAX_REPORT_BYTES: u64 = 64 << 20;

/// Reads a fit report (`kfm fit --report`, or an earlier edit's report): a
/// JSON object holding a version-2 `model::Fit` (other fields are ignored).
///
/// # Errors
/// [`EditError::Read`] when the file cannot be read; [`EditError::Report`]
/// naming the file when it is not UTF-8 JSON, has an object with a key twice,
/// is a failed fit's line, has another format version or lacks a fit's fields.
pub fn read_fit(path: &Path) -> Result<Fit, EditError> {
    let bytes =
        kfm_io::read_bounded(path, MAX_REPORT_BYTES, "a fit report").map_err(EditError::Read)?;
    let bad = |reason: String| EditError::Report {
        path: path.to_path_buf(),
        reason,
    };
    let text = std::str::from_utf8(&bytes).map_err(|e| bad(format!("not UTF-8 text ({e})")))?;
    // serde_json keeps the last of a key given twice: refused, as for
    // landmark files, rather than editing whichever fit came last.
    kfm_io::json::check_unique_keys(text)
        .map_err(|e| bad(format!("not one JSON document ({e})")))?;
    let value: serde_json::Value =
        serde_json::from_str(text).map_err(|e| bad(format!("not one JSON document ({e})")))?;
    let object = value
        .as_object()
        .ok_or_else(|| bad("not a JSON object".to_owned()))?;
    if let Some(error) = object.get("error") {
        return Err(bad(format!("it records a failed fit ({error})")));
    }
    match object.get("version").and_then(serde_json::Value::as_u64) {
        Some(v) if v == u64::from(model::FIT_FORMAT_VERSION) => {}
        Some(v) => {
            return Err(bad(format!(
                "format version {v}, this kfm reads version {} (fit the face again)",
                model::FIT_FORMAT_VERSION
            )));
        }
        None => return Err(bad("no format `version`".to_owned())),
    }
    let fit: Fit = serde_json::from_value(value).map_err(|e| bad(e.to_string()))?;
    if fit
        .expression_weights
        .iter()
        .chain(&fit.identity_weights)
        .any(|w| !w.is_finite())
    {
        return Err(bad("a weight is not a finite number".to_owned()));
    }
    Ok(fit)
}

/// The face model `fit`'s method regenerates through: the fitter's
/// (`fit::Fitter::face_model`, e.g. `psks-prior`'s reduced model), so that
/// an unchanged edit gives the fitted mesh exactly; the template itself for
/// a method this kfm does not know (its blends are the same up to f32 rounding).
///
/// # Errors
/// [`EditError::FaceModel`] when the method's model cannot be built.
pub fn face_model_for(
    template: &Arc<TemplateDb>,
    fit: &Fit,
) -> Result<Arc<dyn FaceModel>, EditError> {
    let Ok(method) = fit.method.parse::<fit::Method>() else {
        return Ok(Arc::clone(template) as Arc<dyn FaceModel>);
    };
    let fitter = fit::Fitter::new(Arc::clone(template), &fit::FitOptions::from(method)).map_err(
        |source| EditError::FaceModel {
            method: fit.method.clone(),
            source,
        },
    )?;
    Ok(fitter.face_model())
}

/// The expression weights of another face's report, for [`Base::Other`].
///
/// # Errors
/// As [`read_fit`]; [`EditError::ExpressionMismatch`] when its expressions
/// are not those of `fit` (read from `path`).
pub fn expression_of(other_path: &Path, fit: &Fit, path: &Path) -> Result<Base, EditError> {
    let other = read_fit(other_path)?;
    let mismatch = other.expression_weights.len() != fit.expression_weights.len()
        || (!other.expression_names.is_empty()
            && !fit.expression_names.is_empty()
            && !weights::same_expressions(&other.expression_names, &fit.expression_names));
    if mismatch {
        let describe = |f: &Fit| {
            format!(
                "{} expressions, template `{}`",
                f.expression_weights.len(),
                f.template
            )
        };
        return Err(EditError::ExpressionMismatch {
            path: path.to_path_buf(),
            other_path: other_path.to_path_buf(),
            other: describe(&other),
            ours: describe(fit),
        });
    }
    Ok(Base::Other {
        source: other_path.to_path_buf(),
        weights: other.expression_weights,
    })
}

/// A fit and its edited copy.
#[derive(Debug, Clone)]
pub struct Edit {
    /// The report the edit started from.
    pub source: PathBuf,
    /// The fit as read.
    pub original: Fit,
    /// The fit with the new expression weights and the landmarks they give
    /// (`fitted_landmarks`); identity, camera, pose, errors and details are
    /// the fit's.
    pub edited: Fit,
    /// What the new weights started from.
    pub base: String,
    /// Every weight that changed, old → new.
    pub changes: Vec<WeightChange>,
}

/// Applies `edit` to `fit` (read from `path`) for `model`, the fit's face
/// model (see [`face_model_for`]).
///
/// # Errors
/// [`EditError::TemplateMismatch`] when the fit was made with another
/// template; the errors of [`edited_weights`]; [`EditError::Regen`] when the
/// fit's weights do not match the model.
pub fn edit_fit(
    model: &dyn FaceModel,
    fit: &Fit,
    path: &Path,
    edit: &ExpressionEdit,
) -> Result<Edit, EditError> {
    if fit.template != model.name() {
        return Err(EditError::TemplateMismatch {
            path: path.to_path_buf(),
            fit: fit.template.clone(),
            given: model.name().to_owned(),
        });
    }
    let regen_error = |source| EditError::Regen {
        path: path.to_path_buf(),
        source,
    };
    if fit.expression_weights.len() != model.expression_count()
        || fit.identity_weights.len() != model.identity_count()
    {
        return Err(regen_error(regen::RegenError::WeightCount {
            template: model.name().to_owned(),
            alpha: fit.identity_weights.len(),
            beta: fit.expression_weights.len(),
            identities: model.identity_count(),
            expressions: model.expression_count(),
        }));
    }
    let (beta, changes) = edited_weights(
        &fit.expression_weights,
        model.expression_names(),
        model.name(),
        edit,
    )?;
    let mut edited = fit.clone();
    edited.expression_weights = beta;
    let landmarks = model
        .try_landmarks(&edited.identity_weights, &edited.expression_weights)
        .map_err(|e| regen_error(regen::RegenError::InvalidFit(e.to_string())))?;
    edited.fitted_landmarks = landmarks.iter().map(|&x| edited.project(x)).collect();
    Ok(Edit {
        source: path.to_path_buf(),
        original: fit.clone(),
        edited,
        base: edit.base.to_string(),
        changes,
    })
}

/// Where the outputs of an edit go.
#[derive(Debug, Clone, Copy, Default)]
pub struct EditOutputs<'a> {
    /// The edited mesh, a `.glb`.
    pub mesh: Option<&'a Path>,
    /// The edit's report (JSON).
    pub report: Option<&'a Path>,
    /// The photo the face was fitted to, with its path: textures the glb and
    /// is re-rendered into `image`.
    pub photo: Option<(&'a Path, &'a Photo)>,
    /// The photo with the new expression (`.png` or `.jpg`; needs `photo`).
    pub image: Option<&'a Path>,
    /// The compositing mask of `image` as an 8-bit PNG (0: the photo's pixel).
    pub mask: Option<&'a Path>,
    /// Whether each file is fsynced before its rename.
    pub durability: Durability,
    /// Write posed vertices instead of the pose on the glb's node.
    pub bake_pose: bool,
    /// How the glb stores its vertices.
    pub glb_layout: regen::GlbLayout,
}

/// What the edit's report says about the photo.
#[derive(Debug, Clone, Serialize)]
pub struct PhotoRecord<'a> {
    /// The photo.
    pub photo: &'a Path,
    /// The re-rendered photo.
    pub image: Option<&'a Path>,
    /// What the re-render composited and filled.
    #[serde(flatten)]
    pub stats: PhotoStats,
}

/// The `edit` part of an edit's report.
#[derive(Debug, Clone, Serialize)]
pub struct EditRecord<'a> {
    /// The report the edit started from.
    pub from: &'a Path,
    /// What the new weights started from (`neutral`, `fitted`, `expression of FILE`).
    pub base: &'a str,
    /// Every expression weight that changed.
    pub changes: &'a [WeightChange],
    /// How far the 68 fitted landmarks moved in the image, pixels: mean and largest.
    pub landmark_shift_px: [f64; 2],
    /// The re-rendered photo, when one was made.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub photo: Option<PhotoRecord<'a>>,
}

/// An edit's report: the edited fit (a fit report again, so edits chain),
/// what changed, and what ties it to the written mesh.
#[derive(Debug, Serialize)]
pub struct EditReport<'a> {
    /// The edited fit. `kendall_error` and `nme` are the original fit's (how
    /// well the fit matched the photo's landmarks); `fitted_landmarks` are
    /// the edited face's.
    #[serde(flatten)]
    pub fit: &'a Fit,
    /// What the edit did.
    pub edit: EditRecord<'a>,
    /// The mesh written.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mesh: Option<&'a Path>,
    /// [`kfm_io::content_hash`] of the mesh file's bytes (as a fit report's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mesh_blake3: Option<String>,
    /// 68 indices into the POSITION accessor of the glb's primitive.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub landmark_vertices: Option<&'a [u32]>,
    /// Output-mesh vertex → image pixels (as in a fit report).
    pub image_from_model: regen::ImageFromModel,
}

/// What [`write_edit`] made.
#[derive(Debug)]
pub struct WrittenEdit {
    /// The edited mesh (regenerated from the edited fit).
    pub mesh: FaceMesh,
    /// The re-rendered photo, when asked for.
    pub photo: Option<PhotoEdit>,
    /// The report as pretty JSON (also written to [`EditOutputs::report`] when given).
    pub report: String,
}

/// The edited mesh with the texture of the fitted one: the fitted mesh's
/// positions are what `regen`'s glb writer bakes the photo from, the edited
/// positions are written (as the morph targets' rest positions, with the
/// edited identity's expressions as targets at the edited weights).
fn textured_edit(original: &FaceMesh, edited: &FaceMesh) -> Result<FaceMesh, regen::RegenError> {
    let n = edited.positions().len();
    let targets = match edited.morph_targets() {
        // The rest at which the edited weights show the edited positions.
        Some(t) => t
            .clone()
            .try_with_rest(t.rest_positions(edited.positions()))?,
        None => MorphTargets::try_new(
            Vec::new(),
            Vec::new(),
            Vec::new(),
            Some(edited.positions().to_vec()),
            n,
        )?,
    };
    original.clone().with_morph_targets(targets)
}

/// Regenerates the edited mesh (Algorithm 2 with the edited weights, through
/// `model`), re-renders the photo when asked, and writes the mesh, the image,
/// the mask and the report as one `kfm_io::Transaction`: all or nothing, an
/// earlier file of the same name survives any failure.
///
/// # Errors
/// [`EditError::Output`] for a mesh that is not `.glb`, an image that is not
/// `.png`/`.jpg` or an image without a photo; [`EditError::Regen`],
/// [`EditError::Image`], [`EditError::Write`]. Every message names the file.
pub fn write_edit(
    model: &dyn FaceModel,
    edit: &Edit,
    outputs: &EditOutputs<'_>,
) -> Result<WrittenEdit, EditError> {
    let has_ext = |p: &Path, exts: &[&str]| {
        p.extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| exts.iter().any(|x| e.eq_ignore_ascii_case(x)))
    };
    if let Some(p) = outputs.mesh.filter(|p| !has_ext(p, &["glb"])) {
        return Err(EditError::Output {
            path: p.to_path_buf(),
            reason: "the edited mesh is written as glTF binary: give a .glb path".to_owned(),
        });
    }
    for p in [outputs.image, outputs.mask].into_iter().flatten() {
        if outputs.photo.is_none() {
            return Err(EditError::Output {
                path: p.to_path_buf(),
                reason: "re-rendering needs the photo the face was fitted to (--image)".to_owned(),
            });
        }
        if !has_ext(p, &["png", "jpg", "jpeg"]) {
            return Err(EditError::Output {
                path: p.to_path_buf(),
                reason: "give a .png or .jpg path".to_owned(),
            });
        }
    }
    let report_path = outputs.report.unwrap_or(&edit.source);
    let regen_at = |path: &Path| {
        let path = path.to_path_buf();
        move |source| EditError::Regen { path, source }
    };
    let mesh_path = outputs.mesh.unwrap_or(report_path);
    let edited = regen::regenerate(model, &edit.edited).map_err(regen_at(mesh_path))?;
    if !edited.positions().iter().flatten().all(|c| c.is_finite()) {
        return Err(EditError::Regen {
            path: mesh_path.to_path_buf(),
            source: regen::RegenError::InvalidFit(
                "the regenerated mesh has non-finite vertex positions (a damaged template cache?)"
                    .to_owned(),
            ),
        });
    }
    let original = match outputs.photo {
        Some(_) => Some(regen::regenerate(model, &edit.original).map_err(regen_at(mesh_path))?),
        None => None,
    };
    let mut files: Vec<(PathBuf, Vec<u8>)> = Vec::new();
    let mut mesh_blake3 = None;
    if let Some(path) = outputs.mesh {
        let options = regen::GlbOptions {
            bake_pose: outputs.bake_pose,
            layout: outputs.glb_layout,
        };
        let bytes = match (outputs.photo, &original) {
            (Some((_, photo)), Some(original)) => {
                let mesh = textured_edit(original, &edited).map_err(regen_at(path))?;
                regen::glb_bytes_with(&mesh, Some(photo), &options)
            }
            _ => regen::glb_bytes_with(&edited, None, &options),
        }
        .map_err(regen_at(path))?;
        mesh_blake3 = Some(kfm_io::content_hash(&bytes));
        files.push((path.to_path_buf(), bytes));
    }
    let rendered = match (outputs.photo, &original) {
        (Some((photo_path, photo)), Some(original))
            if outputs.image.is_some() || outputs.mask.is_some() =>
        {
            Some(render_edit(original, &edited, photo, photo_path)?)
        }
        _ => None,
    };
    if let Some(r) = &rendered {
        let encode = |path: &Path, img: image::DynamicImage| -> Result<Vec<u8>, EditError> {
            let format = if has_ext(path, &["png"]) {
                image::ImageFormat::Png
            } else {
                image::ImageFormat::Jpeg
            };
            let mut bytes = Vec::new();
            img.write_to(&mut std::io::Cursor::new(&mut bytes), format)
                .map_err(|source| EditError::Image {
                    path: path.to_path_buf(),
                    source,
                })?;
            Ok(bytes)
        };
        if let Some(p) = outputs.image {
            files.push((p.to_path_buf(), encode(p, r.image.clone().into())?));
        }
        if let Some(p) = outputs.mask {
            files.push((p.to_path_buf(), encode(p, r.mask_image().into())?));
        }
    }
    let shift: Vec<f64> = edit
        .original
        .fitted_landmarks
        .iter()
        .zip(&edit.edited.fitted_landmarks)
        .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
        .collect();
    let mean_shift = shift.iter().sum::<f64>() / shift.len().max(1) as f64;
    let max_shift = shift.iter().copied().fold(0.0, f64::max);
    let report = EditReport {
        fit: &edit.edited,
        edit: EditRecord {
            from: &edit.source,
            base: &edit.base,
            changes: &edit.changes,
            landmark_shift_px: [mean_shift, max_shift],
            photo: outputs.photo.map(|(photo, _)| PhotoRecord {
                photo,
                image: outputs.image,
                stats: rendered.as_ref().map(|r| r.stats).unwrap_or_default(),
            }),
        },
        mesh: outputs.mesh,
        mesh_blake3,
        landmark_vertices: outputs.mesh.map(|_| &edited.landmark_vertices()[..]),
        image_from_model: regen::image_from_model(&edit.edited),
    };
    let mut text = serde_json::to_string_pretty(&report).map_err(|e| EditError::Report {
        path: report_path.to_path_buf(),
        reason: format!("cannot serialise the report: {e}"),
    })?;
    text.push('\n');
    if let Some(p) = outputs.report {
        files.push((p.to_path_buf(), text.clone().into_bytes()));
    }
    let mut tx = kfm_io::Transaction::new(outputs.durability);
    for (path, bytes) in &files {
        tx.stage_bytes(path, bytes).map_err(EditError::Write)?;
    }
    tx.commit().map_err(EditError::Write)?;
    Ok(WrittenEdit {
        mesh: edited,
        photo: rendered,
        report: text,
    })
}
