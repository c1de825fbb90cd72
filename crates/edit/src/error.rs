//! The error type of editing.

use std::path::PathBuf;

/// Why an edit could not be made or written. Every variant that concerns a
/// file or an option names it.
#[derive(Debug, thiserror::Error)]
pub enum EditError {
    /// A fit report could not be read (missing, not a regular file, too large).
    #[error(transparent)]
    Read(kfm_io::IoError),
    /// A fit report is not JSON (or has a key twice), or not a version-2 kfm
    /// fit report.
    #[error("{}: not a kfm fit report: {reason}", path.display())]
    Report {
        /// The report file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// A `NAME=WEIGHT` setting does not parse.
    #[error("--set {setting}: {reason}")]
    Setting {
        /// The setting as given.
        setting: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A setting names an expression the fit's template does not have.
    #[error(
        "--set {setting}: the template `{template}` has no expression `{name}` (it has: {known})"
    )]
    UnknownExpression {
        /// The setting as given.
        setting: String,
        /// The name asked for.
        name: String,
        /// The template.
        template: String,
        /// The template's expression names, comma-separated.
        known: String,
    },
    /// A setting's index is past the template's expressions.
    #[error(
        "--set {setting}: expression index {index} is out of range: the template `{template}` has expressions 0..{count}"
    )]
    IndexOutOfRange {
        /// The setting as given.
        setting: String,
        /// The index asked for.
        index: usize,
        /// The template.
        template: String,
        /// Its expression count.
        count: usize,
    },
    /// A weight is negative, not a number, or larger than [`crate::MAX_WEIGHT`].
    #[error("--set {setting}: the weight {weight} is not in [0, {max}]", max = crate::MAX_WEIGHT)]
    BadWeight {
        /// The setting as given.
        setting: String,
        /// The weight.
        weight: f64,
    },
    /// Two settings name the same expression.
    #[error("--set {first} and --set {second} both set expression {index} (`{name}`)")]
    DuplicateSetting {
        /// The first setting.
        first: String,
        /// The second.
        second: String,
        /// The expression.
        index: usize,
        /// Its name.
        name: String,
    },
    /// The neutral weight was set too, and the weights do not sum to the fit's sum.
    #[error(
        "the weights set sum to {sum}, the fit's expression weights to {expected}: leave `{neutral}` out of --set so that it makes up the difference, or make them sum to {expected}"
    )]
    WeightSum {
        /// The sum of the edited weights.
        sum: f64,
        /// The sum of the fit's own weights.
        expected: f64,
        /// The neutral expression's name.
        neutral: String,
    },
    /// `--expression-of` names a fit of another template's expressions.
    #[error("{}: its expressions ({other}) are not those of {} ({ours})", other_path.display(), path.display())]
    ExpressionMismatch {
        /// The report the edit starts from.
        path: PathBuf,
        /// The report whose expression is taken.
        other_path: PathBuf,
        /// Its expression names (count and first difference).
        other: String,
        /// Ours.
        ours: String,
    },
    /// The fit was made with another template than the one given.
    #[error("{}: the fit was made with the template `{fit}`, not `{given}`: pass the fit's template (--template)", path.display())]
    TemplateMismatch {
        /// The report.
        path: PathBuf,
        /// The fit's template name.
        fit: String,
        /// The template given.
        given: String,
    },
    /// The face model of the fit's method could not be built.
    #[error("cannot build the face model of method `{method}`: {source}")]
    FaceModel {
        /// The method.
        method: String,
        /// The cause.
        #[source]
        source: model::FitError,
    },
    /// Regenerating the mesh, baking the texture or encoding the glb failed.
    #[error("{}: {source}", path.display())]
    Regen {
        /// The output (or the report) concerned.
        path: PathBuf,
        /// The cause.
        #[source]
        source: regen::RegenError,
    },
    /// An output's extension is not one this writer makes.
    #[error("{}: {reason}", path.display())]
    Output {
        /// The output.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The edited photo could not be encoded.
    #[error("{}: cannot encode the image: {source}", path.display())]
    Image {
        /// The output image.
        path: PathBuf,
        /// The cause.
        #[source]
        source: image::ImageError,
    },
    /// The photo's size does not match the fit's landmarks (another photo?).
    #[error("{}: the fitted face lies outside this {width}×{height} photo: is it the photo that was fitted?", path.display())]
    PhotoMismatch {
        /// The photo.
        path: PathBuf,
        /// Its width.
        width: u32,
        /// Its height.
        height: u32,
    },
    /// Staging or committing the outputs failed; nothing was written.
    #[error(transparent)]
    Write(kfm_io::IoError),
}

impl EditError {
    /// True when the user's input is at fault (a file, an option), rather
    /// than the work (writing, building a model).
    #[must_use]
    pub fn is_bad_input(&self) -> bool {
        match self {
            Self::Read(e) => e.is_bad_input() || matches!(e, kfm_io::IoError::Read { .. }),
            Self::Report { .. }
            | Self::Setting { .. }
            | Self::UnknownExpression { .. }
            | Self::IndexOutOfRange { .. }
            | Self::BadWeight { .. }
            | Self::DuplicateSetting { .. }
            | Self::WeightSum { .. }
            | Self::ExpressionMismatch { .. }
            | Self::TemplateMismatch { .. }
            | Self::Output { .. }
            | Self::PhotoMismatch { .. } => true,
            Self::Regen { source, .. } => matches!(
                source,
                regen::RegenError::Photo { .. }
                    | regen::RegenError::InvalidFit(_)
                    | regen::RegenError::WeightCount { .. }
                    | regen::RegenError::NameMismatch { .. }
            ),
            Self::FaceModel { .. } | Self::Image { .. } | Self::Write(_) => false,
        }
    }
}
