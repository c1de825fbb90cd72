//! Command-line arguments.

use clap::{Args, Parser, Subcommand};
use kfm::MeshFormat;
use std::path::PathBuf;

/// Fit a 3D face (identity, expression, head pose) to the 68 facial landmarks of
/// one photo and write it as glTF.
///
/// kfm implements the path search in Kendall shape space of Lv, Wu, Wang and Zhou
/// (Neurocomputing 2019): landmarks become a discrete landmark model (DLM), a
/// template face database is searched along geodesics, and the full mesh is
/// regenerated from the recorded path.
#[derive(Debug, Parser)]
#[command(name = "kfm", version, about, long_about, propagate_version = true)]
#[command(
    after_help = "Exit status: 0 success, 1 the work failed, 2 bad usage or bad input, 130/143 interrupted by SIGINT/SIGTERM.\n\
    Environment: KFM_CACHE_DIR (prepared templates; default: the platform cache dir), \
    KFM_ANNY_WHEEL (a hand-fetched anny-0.6.2 wheel for the default template)."
)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Fit a face to landmark files and write glTF (or OBJ) meshes and fit reports.
    Fit(Box<FitArgs>),
    /// Kendall distance between two point configurations (any k ≥ 3, 2D or 3D).
    Distance(DistanceArgs),
    /// Inspect, prepare or export a template face database.
    #[command(subcommand)]
    Template(TemplateCommand),
    /// Measure accuracy on ground truth.
    #[command(subcommand)]
    Eval(EvalCommand),
    /// Classify each face's expression (neutral, happy, negative, exaggerated,
    /// or the labels of --reference) by Kendall distance of identity-free
    /// 3D expression models (the paper's section 6.4).
    Classify(ClassifyArgs),
    /// Track one face through video landmarks (one set per frame) into an
    /// animated glb: one identity, smoothed pose and expression curves.
    Track(Box<TrackArgs>),
    /// Give a fitted face a new expression (weights by name or index, another
    /// face's, or neutral): the regenerated glb, its report, and the photo
    /// re-rendered with the new expression (the paper's section 6.5).
    Edit(Box<crate::cmd::edit::EditArgs>),
}

/// `kfm track`.
#[derive(Debug, Args)]
#[command(after_help = "Examples:\n  \
    kfm track --landmarks frames.jsonl --out take.glb --report take.jsonl\n  \
    kfm track --landmarks openface.csv --out take.glb --smoothing 2\n  \
    kfm track --landmarks frames/ --fps 25 --out take.glb")]
pub struct TrackArgs {
    /// The frames: a JSONL file (one landmark set per line in any JSON form
    /// kfm reads, optional "t" in seconds or "frame"; a line without
    /// landmarks is a frame without a face), a directory of landmark files
    /// (one frame each, in name order) or an OpenFace 2.0 CSV (its timestamp
    /// or frame; rows with success 0 are frames without a face).
    #[arg(long, short = 'l', value_name = "FILE|DIR")]
    pub landmarks: PathBuf,
    /// The animated glb: the take's identity with the expressions as morph
    /// targets, keyframes of the morph weights, head rotation and translation.
    #[arg(long, short = 'o', value_name = "FILE.glb")]
    pub out: PathBuf,
    /// Per-frame report, JSON Lines: a "take" line (identity, counts,
    /// timings), then one "frame" line per frame (time, status, pose, camera,
    /// expression weights, NME, the per-frame fit before smoothing).
    #[arg(long, value_name = "FILE")]
    pub report: Option<PathBuf>,
    /// Frames per second, for frames without a time.
    #[arg(long, value_name = "FPS", default_value_t = 30.0)]
    pub fps: f64,
    /// Smoothing strength: 1 the default (keeps fast head motion), larger
    /// smoother, smaller closer to the per-frame fits.
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    pub smoothing: f64,
    /// The smoother: `kalman` (constant-velocity Kalman + RTS, the default),
    /// `one-euro` (causal) or `off`.
    #[arg(long, value_name = "KIND", default_value = "kalman")]
    pub smoother: String,
    /// Where the input's jaw points 0–16 lie: `outline` (detectors) or `fixed`.
    #[arg(long, value_name = "MODE")]
    pub jaw: Option<String>,
    /// Frames the take's identity is fitted on jointly (well-spread poses);
    /// 12 with `--identity-candidates 16` is more accurate (README) at about
    /// half the speed.
    #[arg(long, value_name = "N", default_value_t = kfm::TrackOptions::default().identity_frames)]
    pub identity_frames: usize,
    /// Single-image fits, evenly spaced over the take, to choose those frames from.
    #[arg(long, value_name = "N", default_value_t = kfm::TrackOptions::default().identity_candidates)]
    pub identity_candidates: usize,
    /// The glb's morph targets: `expressions` (the template's, keyed at the
    /// tracked weights) or `arkit` (ARKit's 52 blendshapes named as ARKit
    /// names them, keyed at each frame's coefficients, for ARKit rigs;
    /// default template only).
    #[arg(long, value_name = "SET", default_value = "expressions", value_parser = ["expressions", "arkit"])]
    pub morph_targets: String,
    /// How the glb stores its vertices: `quantized` (KHR_mesh_quantization:
    /// a third of the size, the same picture to micrometres; three.js, Blender
    /// 2.9+ and the Khronos validator read it) or `plain` (f32, for readers
    /// without the extension).
    #[arg(long, value_name = "LAYOUT", default_value = "quantized", value_parser = parse_glb_layout)]
    pub glb_layout: kfm::regen::GlbLayout,
    /// The image size WxH, for normalised coordinates.
    #[arg(long, value_name = "WxH", value_parser = parse_image_size)]
    pub image_size: Option<kfm::dlm::ImageSize>,
    /// The coordinates are pixels even if they all lie within [0, 1].
    #[arg(long)]
    pub pixels: bool,
    /// No progress and no summary line (errors are still printed).
    #[arg(long, short = 'q')]
    pub quiet: bool,
    #[command(flatten)]
    pub template: TemplateArg,
}

/// `kfm classify`.
#[derive(Debug, Args)]
pub struct ClassifyArgs {
    /// Landmark files (any format `kfm fit` reads) or directories of them.
    #[arg(long, short = 'l', value_name = "FILE", num_args = 1.., required = true)]
    pub landmarks: Vec<PathBuf>,
    /// A reference group: DIR/<label>/ folders of landmark files; their fits
    /// become the labels' reference models [default: the built-in group from
    /// the template's own expressions].
    #[arg(long, value_name = "DIR")]
    pub reference: Option<PathBuf>,
    /// One line of JSON per face (label, distance to every label, pose).
    #[arg(long)]
    pub json: bool,
    /// How a face's distance to a label is measured: `pooled` (against the
    /// reference group's own spread; docs/classify.md) or `kendall` (the
    /// paper's Kendall distance to the label's Fréchet mean).
    #[arg(long, value_name = "METRIC", default_value = "pooled")]
    pub metric: String,
    /// Fitting method [default: `kfm fit`'s, psks-prior].
    #[arg(long, value_name = "METHOD")]
    pub method: Option<String>,
    /// The coordinates are pixels even if they all lie within [0, 1].
    #[arg(long)]
    pub pixels: bool,
    /// Faces classified in parallel [default: the number of CPUs; more than 4
    /// per CPU are clamped to that, with a warning].
    #[arg(long, short = 'j', value_name = "N")]
    pub jobs: Option<usize>,
    #[command(flatten)]
    pub template: TemplateArg,
}

/// Where the template comes from.
#[derive(Debug, Clone, Args)]
pub struct TemplateArg {
    /// Template database: `default` (built from the CC0 MakeHuman model on first
    /// use), `synthetic:IDSxEXPRS[:SEED]`, a FaceWarehouse root, a folder of
    /// `identity/expression.obj` files, or a prepared cache file.
    #[arg(long, short = 't', value_name = "SPEC", default_value = "default")]
    pub template: String,
    /// Landmark vertex index file for a FaceWarehouse root or an OBJ folder
    /// (a JSON array of 68 vertex indices).
    #[arg(long, value_name = "FILE")]
    pub template_landmarks: Option<PathBuf>,
    /// The `anny-0.6.2` wheel, fetched by hand, for the default template
    /// (default: downloaded with pip into the cache; env KFM_ANNY_WHEEL).
    #[arg(long, value_name = "WHEEL", env = "KFM_ANNY_WHEEL")]
    pub anny_wheel: Option<PathBuf>,
}

/// `kfm fit`.
#[derive(Debug, Args)]
#[command(after_help = fit_after_help())]
pub struct FitArgs {
    /// Landmark files: JSON, iBUG .pts, OpenFace CSV, np.savetxt text or a
    /// MediaPipe mesh; directories of them; `-` for standard input (one file,
    /// or JSON documents one after another, e.g. one per line). A file with
    /// several faces fits them all.
    #[arg(long, short = 'l', value_name = "FILE", num_args = 1.., required = true)]
    pub landmarks: Vec<PathBuf>,
    /// Output mesh: `.glb` (glTF binary) or `.obj`; with several faces in the
    /// file, `<stem>_<n>.glb` for face n. Without --out and --out-dir no mesh
    /// is written: pose and weights only, the fastest mode (the report goes
    /// to standard output as JSON Lines unless --report FILE).
    #[arg(long, short = 'o', value_name = "FILE", conflicts_with = "out_dir")]
    pub out: Option<PathBuf>,
    /// Batch output directory: writes DIR/<stem>.glb and DIR/<stem>.json per
    /// face (<stem>_<n> for face n of a file of several).
    #[arg(long, value_name = "DIR")]
    pub out_dir: Option<PathBuf>,
    /// The fit report (JSON); default: the output's path with `.json`; `-`:
    /// standard output, one line of JSON per face.
    #[arg(long, value_name = "FILE", conflicts_with = "out_dir")]
    pub report: Option<PathBuf>,
    /// Write the reports as JSON Lines, one per face in input order, to
    /// standard output or FILE (instead of one .json per face); a face that
    /// fails gives a line with "error".
    #[arg(long, value_name = "FILE", num_args = 0..=1, default_missing_value = "-")]
    pub jsonl: Option<PathBuf>,
    /// Only face N (0-based, as listed in the file) of each file.
    #[arg(long, value_name = "N")]
    pub face: Option<usize>,
    /// The photo the landmarks came from: texture the mesh with it. Its size
    /// also scales normalised coordinates and puts the perspective camera's
    /// principal point at the image centre (without a size it is the
    /// landmarks' centroid), which turns the fitted pose of an off-centre
    /// face by a few degrees: see --principal-point.
    #[arg(long, value_name = "PHOTO", conflicts_with = "images")]
    pub image: Option<PathBuf>,
    /// A folder of photos matched to the landmark files by stem
    /// (DIR/<stem>.png, .jpg or .jpeg): texture, preview background and size.
    #[arg(long, value_name = "DIR")]
    pub images: Option<PathBuf>,
    /// The image size WxH (e.g. 1280x720), for normalised coordinates
    /// (MediaPipe's [0, 1]) without a photo.
    #[arg(long, value_name = "WxH", value_parser = parse_image_size)]
    pub image_size: Option<kfm::dlm::ImageSize>,
    /// The coordinates are pixels even if they all lie within [0, 1] (tiny
    /// synthetic point sets); without it such files count as normalised.
    #[arg(long)]
    pub pixels: bool,
    /// Write a preview PNG: landmarks over the photo and a render of the mesh.
    #[arg(long, value_name = "PNG", conflicts_with = "out_dir")]
    pub preview: Option<PathBuf>,
    /// Write a preview PNG per face into DIR (<stem>.png).
    #[arg(long, value_name = "DIR", conflicts_with = "preview")]
    pub preview_dir: Option<PathBuf>,
    /// Faces fitted in parallel [default: the number of CPUs; more than 4 per
    /// CPU are clamped to that, with a warning].
    #[arg(long, short = 'j', value_name = "N")]
    pub jobs: Option<usize>,
    /// No progress bar, no summary, no per-face line (errors are still printed).
    #[arg(long, short = 'q')]
    pub quiet: bool,
    /// A face whose verdict is not "face" (the points do not look like a
    /// face, or the photo does not agree with them) is an error, not a
    /// warning: nothing is written for it, the batch goes on and exits 1, and
    /// the summary names it (docs/verdict.md).
    #[arg(long)]
    pub reject_non_faces: bool,
    #[command(flatten)]
    pub template: TemplateArg,
    /// Fitting method (see METHODS below).
    #[arg(long, value_name = "METHOD", default_value = "psks-prior")]
    pub method: String,
    /// psks-prior, 3dmm, bilinear: where the input's jaw points 0–16 lie, `outline` (the
    /// face's visible outline, as detectors report them) or `fixed` (fixed
    /// skin points, as in synthetic data) [default: outline].
    #[arg(long, value_name = "MODE")]
    pub jaw: Option<String>,
    /// psks-prior's camera: `inverse-depth` (one fit: weak perspective plus
    /// the inverse depth as a parameter, perspective only as far as the
    /// landmarks ask), `select` (fit weak perspective and perspective with an
    /// estimated focal length, keep the lower residual; up to twice the time,
    /// lower pose error at large yaw), `weak`, a perspective focal length in
    /// pixels, `auto` (perspective, focal length estimated) or `auto-search`
    /// (a golden-section search, ~10× slower); principal point: the image
    /// centre when the landmark file gives the image size, else the
    /// landmarks' centroid [default: inverse-depth].
    #[arg(long, value_name = "CAMERA")]
    pub focal_length: Option<String>,
    /// Where the perspective camera's principal point is: `auto` (the image
    /// centre when the image size is known — a landmark file that gives it,
    /// --image, --image-size — else the landmarks' centroid), `center`,
    /// `landmarks` (for a crop whose centre is not the camera's), or `X,Y`
    /// pixels. The report records it (`camera.perspective.principal_point`)
    /// and where it came from (`details.principal_point_source`)
    /// [default: auto].
    #[arg(long, value_name = "WHERE")]
    pub principal_point: Option<String>,
    /// PSKS initial search: `factored` (exact view from the closed form) or `paper`
    /// (the explicit 125-rotation tensor).
    #[arg(long, value_name = "KIND")]
    pub search: Option<String>,
    /// DLM construction: `kendall` (centroid, Frobenius, Procrustes) or `paper` (Eqs. 11–14).
    #[arg(long, value_name = "VARIANT")]
    pub dlm: Option<String>,
    /// Same as `--method psks-refine` (affine identity and expression weights
    /// with a ridge prior toward the path search's: closer landmarks, ~2 ms more per fit).
    #[arg(long)]
    pub refine: bool,
    /// The glb's morph targets: `expressions` (the fitted identity's template
    /// expressions at the fitted weights) or `arkit` (ARKit's 52 blendshapes,
    /// named as ARKit names them, on the fitted identity's neutral face at the
    /// fitted coefficients; default template only, reads the anny wheel).
    #[arg(long, value_name = "SET", default_value = "expressions", value_parser = ["expressions", "arkit"])]
    pub morph_targets: String,
    /// Write the glb's vertices posed (head pose baked in) instead of in the
    /// head frame with the pose as the node's rotation.
    #[arg(long)]
    pub bake_pose: bool,
    /// How the glb stores its vertices: `quantized` (KHR_mesh_quantization:
    /// a third of the size, the same picture to micrometres; three.js, Blender
    /// 2.9+ and the Khronos validator read it) or `plain` (f32, for readers
    /// without the extension).
    #[arg(long, value_name = "LAYOUT", default_value = "quantized", value_parser = parse_glb_layout)]
    pub glb_layout: kfm::regen::GlbLayout,
    /// Mesh format for a batch, `glb` or `obj` [default: glb] (with --out, the
    /// extension says it).
    #[arg(long, value_name = "FORMAT", value_parser = parse_format)]
    pub format: Option<MeshFormat>,
}

fn parse_image_size(s: &str) -> Result<kfm::dlm::ImageSize, String> {
    let bad = || format!("{s:?}: give the image size as WxH, e.g. 1280x720");
    let (w, h) = s.split_once(['x', 'X', '×']).ok_or_else(bad)?;
    let width: u32 = w.trim().parse().map_err(|_| bad())?;
    let height: u32 = h.trim().parse().map_err(|_| bad())?;
    if width == 0 || height == 0 {
        return Err(format!("{s:?}: the width and height must be at least 1"));
    }
    Ok(kfm::dlm::ImageSize { width, height })
}

/// A `--glb-layout` (`quantized`, `plain`).
pub fn parse_glb_layout(s: &str) -> Result<kfm::regen::GlbLayout, String> {
    s.parse()
        .map_err(|e: kfm::regen::ParseGlbLayoutError| e.to_string())
}

fn parse_format(s: &str) -> Result<MeshFormat, String> {
    s.parse()
        .map_err(|e: kfm::regen::ParseMeshFormatError| e.to_string())
}

/// The text after `kfm fit --help`'s options: the methods (from
/// `kfm::Method::ALL`) and examples.
fn fit_after_help() -> String {
    let mut s = String::from("Methods (--method):\n");
    for (name, about) in kfm::Method::ALL {
        s.push_str(&format!("  {name:<12} {about}\n"));
    }
    s.push_str(
        "\nExamples:\n  \
         kfm fit --landmarks examples/astronaut.json --out face.glb\n  \
         kfm fit --landmarks pts.json --image photo.png --out face.glb --preview preview.png\n  \
         kfm fit --landmarks pts.json --out face.glb --method psks-refine\n  \
         kfm fit --landmarks faces/ --out-dir fitted/ --images photos/ --jobs 4\n  \
         kfm fit --landmarks openface.csv --jsonl poses.jsonl       # pose and weights only, one line per row\n  \
         kfm fit --landmarks mediapipe.json --image-size 1280x720 --out face.glb\n  \
         cat pts.json | kfm fit --landmarks - --jsonl | jq .pose",
    );
    s
}

/// `kfm distance`.
#[derive(Debug, Args)]
pub struct DistanceArgs {
    /// First configuration (JSON or .pts, any k ≥ 3 points, 2D or 3D).
    pub a: PathBuf,
    /// Second configuration, with the same number of points and dimension.
    pub b: PathBuf,
}

/// `kfm template ...`.
#[derive(Debug, Subcommand)]
pub enum TemplateCommand {
    /// Print what a template database holds.
    Info {
        #[command(flatten)]
        template: TemplateArg,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Build the prepared cache of a template database now (otherwise done on
    /// first use); a cache that is current and verifies is reused (says so on
    /// stderr). Prints the cache file.
    Prepare {
        #[command(flatten)]
        template: TemplateArg,
        /// Rebuild the cache even when the one there is current and valid.
        #[arg(long)]
        force: bool,
    },
    /// Remove kfm's prepared templates (`*.kfmt`, `*.kfmb`, `*.kfmm`), downloaded anny
    /// wheels and unused lock files from the cache directory ($KFM_CACHE_DIR);
    /// they are rebuilt or fetched again on next use. Nothing else is touched.
    Clean {
        /// List what would be removed, remove nothing.
        #[arg(long)]
        dry_run: bool,
    },
    /// Write one template mesh as glTF binary (or OBJ).
    Export {
        #[command(flatten)]
        template: TemplateArg,
        /// Identity index.
        #[arg(long, default_value_t = 0)]
        identity: usize,
        /// Expression index (0 is neutral).
        #[arg(long, default_value_t = 0)]
        expression: usize,
        /// Output mesh: `.glb` (glTF binary) or `.obj`.
        #[arg(long, short = 'o', value_name = "FILE")]
        out: PathBuf,
        /// A JSON report with `landmark_vertices` (68 indices into POSITION).
        #[arg(long, value_name = "FILE")]
        report: Option<PathBuf>,
    },
}

/// `kfm eval ...`.
#[derive(Debug, Subcommand)]
pub enum EvalCommand {
    /// Ground truth on synthetic faces: pose error, expression recovery, NME and
    /// Kendall error per search and DLM variant.
    Synthetic {
        /// Number of faces per configuration.
        #[arg(long, default_value_t = 200)]
        faces: usize,
        /// Landmark noise, as a fraction of the inter-ocular distance.
        #[arg(long, default_value_t = 0.005)]
        noise: f64,
        /// Random seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Identities in the synthetic template.
        #[arg(long, default_value_t = 150)]
        identities: usize,
        /// Held-out identities the faces are drawn from.
        #[arg(long, default_value_t = 20)]
        held_out: usize,
        /// Vertices per synthetic mesh (only the landmarks matter for accuracy).
        #[arg(long, default_value_t = 11_500)]
        vertices: usize,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// The hold-out benchmark: faces made from the default model's sources
    /// outside its template (new identities and expressions, yaw ±60°, half
    /// in perspective, jaw fixed and on the outline); pose error, 3D landmark
    /// error and 2D NME per method, jaw variant and yaw range.
    Holdout(HoldoutArgs),
    /// The paper's comparison (Tables 2 and 3): every method on the same
    /// synthetic ground-truth faces (identities held out of the models) and,
    /// with --real, a folder of landmark files; Kendall error and NME per
    /// expression group (Annoy, Happy, Surprise, Normal) and pose group
    /// (|yaw| ≤ 20° / > 20°), time per fit beside the paper's seconds.
    Compare(CompareArgs),
    /// The paper's Fig. 7: 8 and 16 landmarks of different facial regions
    /// displaced by up to 5 mm on hold-out faces; each method's energy over
    /// its iterations, and pose, 3D and 2D errors against the number displaced
    /// and the displacement size, as PNG and SVG figures.
    Distortion(DistortionArgs),
    /// Faces of another face model than the template's, with exact 3D truth
    /// (a folder in the layout of the Surrey Face Model set: calib.json,
    /// test_fixed.json, test_silhouette.json, expr_labelled.json): the
    /// reported pose, the fitted face's own rotation (Kabsch), 3D error and
    /// NME per jaw variant and yaw band, the calibration spread, and
    /// expression classification with the built-in references and with
    /// references from the set's own labelled faces.
    Crossmodel(CrossmodelArgs),
}

/// `kfm eval crossmodel`.
#[derive(Debug, Args)]
#[command(after_help = "Examples:\n  \
    kfm eval crossmodel --data ../shared/crossmodel-sfm\n  \
    kfm eval crossmodel --data DIR --method psks --json")]
pub struct CrossmodelArgs {
    /// The set's folder.
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,
    /// Fitting method [default: the default method of `kfm fit`].
    #[arg(long, value_name = "METHOD")]
    pub method: Option<String>,
    /// Labelled faces per label (the first in file order) that make the
    /// set's own reference group; the others are classified with it.
    #[arg(long, value_name = "N", default_value_t = 10)]
    pub reference_faces: usize,
    #[command(flatten)]
    pub template: TemplateArg,
    /// Print JSON (every face's scores included) instead of markdown tables.
    #[arg(long)]
    pub json: bool,
}

/// `kfm eval distortion`.
#[derive(Debug, Args)]
#[command(after_help = "Examples:\n  \
    kfm eval distortion --out-dir fig7\n  \
    kfm eval distortion --faces 20 --methods psks,3dmm --counts 4,8 --sizes 2,5 --json")]
pub struct DistortionArgs {
    /// Hold-out test faces (fixed jaw), each fitted once per setting.
    #[arg(long, default_value_t = 60)]
    pub faces: usize,
    /// Frontal calibration faces (each method's frame offset).
    #[arg(long, default_value_t = 20)]
    pub calibration: usize,
    /// Seed of the hold-out faces and of the displacements.
    #[arg(long, default_value_t = 2019)]
    pub seed: u64,
    /// Methods, comma-separated.
    #[arg(
        long,
        value_name = "A,B",
        default_value = "psks,psks-prior,3dmm,bilinear"
    )]
    pub methods: String,
    /// Numbers of displaced landmarks, comma-separated (0 is always measured).
    #[arg(long, value_name = "N,M", default_value = "8,16")]
    pub counts: String,
    /// Displacement sizes in millimetres on the face, comma-separated (0 is
    /// always measured).
    #[arg(long, value_name = "MM,MM", default_value = "1,2,3,4,5")]
    pub sizes: String,
    /// The size of the sweep over the counts and of the energy curves, mm.
    #[arg(long, value_name = "MM", default_value_t = 5.0)]
    pub size: f64,
    /// Write the figures (PNG and SVG, one per panel), distortion.json and
    /// distortion.md into DIR (created; files of the same names are replaced).
    /// The labels use the TrueType font KFM_PLOT_FONT, else DejaVu Sans.
    #[arg(long, value_name = "DIR")]
    pub out_dir: Option<PathBuf>,
    #[command(flatten)]
    pub template: TemplateArg,
    /// Print JSON instead of a markdown table.
    #[arg(long)]
    pub json: bool,
}

/// `kfm eval compare`.
#[derive(Debug, Args)]
pub struct CompareArgs {
    /// Synthetic faces.
    #[arg(long, default_value_t = 200)]
    pub faces: usize,
    /// Identities 0..N of the template are held out of the models and make the faces.
    #[arg(long, default_value_t = 20)]
    pub held_out: usize,
    /// Seed of the synthetic faces.
    #[arg(long, default_value_t = 2019)]
    pub seed: u64,
    /// Methods, comma-separated.
    #[arg(
        long,
        value_name = "A,B",
        default_value = "psks,psks-prior,3dmm,bilinear"
    )]
    pub methods: String,
    /// A folder of real landmark files (.json, .pts): Kendall error and NME only.
    #[arg(long, value_name = "DIR")]
    pub real: Option<PathBuf>,
    /// Hold-out benchmark faces (`kfm eval holdout`'s, seed --seed, fixed
    /// jaw; new identities and expressions outside the template) fitted by
    /// the models of the whole template; 0 for none.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub holdout: usize,
    #[command(flatten)]
    pub template: TemplateArg,
    /// Print JSON instead of markdown tables.
    #[arg(long)]
    pub json: bool,
}

/// `kfm eval holdout`.
#[derive(Debug, Args)]
pub struct HoldoutArgs {
    /// Test faces (each fitted twice: jaw fixed and on the outline).
    #[arg(long, default_value_t = 300)]
    pub faces: usize,
    /// Frontal calibration faces (each method's frame offset).
    #[arg(long, default_value_t = 40)]
    pub calibration: usize,
    /// Seed of the hold-out set.
    #[arg(long, default_value_t = 2019)]
    pub seed: u64,
    /// Methods to score, comma-separated.
    #[arg(
        long,
        value_name = "A,B",
        default_value = "psks,psks-refine,psks-prior"
    )]
    pub methods: String,
    /// psks-prior's jaw mode (`outline` or `fixed`) for the psks-prior rows.
    #[arg(long, value_name = "MODE")]
    pub jaw: Option<String>,
    /// psks-prior's camera (`inverse-depth`, `select`, `weak`, `PX`, `auto`) for the psks-prior rows [default: inverse-depth].
    #[arg(long, value_name = "CAMERA")]
    pub focal_length: Option<String>,
    #[command(flatten)]
    pub template: TemplateArg,
    /// Print JSON instead of a markdown table.
    #[arg(long)]
    pub json: bool,
}
