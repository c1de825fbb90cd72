//! The paper's competitors as classical, honestly tuned methods: a linear 3D
//! morphable model ([`threedmm`], fitted as eos and Bas et al. fit theirs)
//! and the FaceWarehouse bilinear model ([`tucker`], Tucker core, alternating
//! least squares), both built from a loaded template and fitted to 68
//! landmarks with a scaled orthographic camera and the jaw outline of
//! `bilinear::contour`.
//!
//! # Choices, by measurement (not on the hold-out benchmark)
//! `cargo run --release -p kfm-baselines --example tune -- CACHE.kfmt 3dmm|bilinear 200`
//! builds the model from the default template's first 130 identities and
//! fits 200 faces of the other 20 (random template expressions, |yaw| ≤ 60°,
//! |pitch|, |roll| ≤ 30°, 1.5 % IOD noise, fixed jaw, seed 3); medians
//! (2D NME; 3D landmark error / IOD of the regenerated template blend, head
//! frame; pose error), measured under load (2 shared cores); the bold rows
//! are the defaults (`… tune -- CACHE 3dmm 200`; `JAW=1 … bilinear 200`):
//!
//! | method, options | NME | 3D / IOD | pose | ms/fit |
//! |---|---|---|---|---|
//! | 3dmm, 10 components, `w_c` 1 | 0.0203 | 0.121 | 2.26° | 2.5 |
//! | 3dmm, 20, 1 | 0.0186 | 0.086 | 2.62° | 4.0 |
//! | 3dmm, 40, 1 | 0.0165 | 0.087 | 2.09° | 4.6 |
//! | 3dmm, 60, 1 | 0.0158 | 0.081 | 2.17° | 12.7 |
//! | 3dmm, 129, 1 | 0.0153 | 0.078 | 2.02° | 29 |
//! | 3dmm, 40, `w_c` 0.1 / 0.3 / 10 | 0.0155 / 0.0159 / 0.0190 | 0.145 / 0.104 / 0.071 | 3.25° / 2.50° / 1.97° | |
//! | **3dmm, 40, `w_c` 3 (default)** | 0.0175 | 0.080 | 1.92° | 5.4 |
//! | bilinear, `r_id` 20 / 40 / 60, `w_id` 1 | 0.0180 / 0.0161 / 0.0154 | 0.104 / 0.083 / 0.079 | 2.50° / 2.31° / 2.10° | 5.3 / 9.9 / 16 |
//! | bilinear, 40, `w_id` 0.3 / 10 | 0.0156 / 0.0183 | 0.103 / 0.072 | 2.72° / 2.06° | |
//! | bilinear, 40, `r_exp` 10 | 0.0167 | 0.085 | 2.54° | 6.3 |
//! | bilinear, 40, 10 sweeps | 0.0159 | 0.085 | 2.27° | 16.5 |
//! | bilinear, 40 × 20, `w_id` 3, 6 sweeps | 0.0169 | 0.074 | 2.09° | 9.6 |
//! | same, jaw outline on | 0.0168 | 0.072 | 2.15° | 12.6 |
//! | **bilinear, 40 × 10, `w_id` 3, 6 sweeps, jaw outline on (default)** | 0.0176 | 0.077 | 2.25° | 5.1 |
//!
//! Components / ranks: 40 (more gain little in 3D and cost time; fewer lose
//! 3D accuracy); the expression rank 10 of the template's 20 (as
//! FaceWarehouse kept 25 of its 47): 7 % more 3D error than full rank at 40 %
//! of the time. Prior weights: 3 (1 fits the noise, 10 under-fits the 2D
//! landmarks for little 3D gain). The expression prior weight 1 (0.3 and 3
//! measured within ±4 %). Six iterations.
//!
//! ```no_run
//! # fn demo(db: &template::TemplateDb, points: &[[f64; 2]; 68]) -> Result<(), baselines::BaselineError> {
//! use baselines::threedmm::{FitOptions, ModelOptions, MorphableModel};
//! let model = MorphableModel::try_from_template(db, &ModelOptions::default())?;
//! let fit = model.fit(points, &FitOptions::default())?;
//! println!("{:?}", fit.camera.rotation);
//! # Ok(()) }
//! ```
#![deny(missing_docs)]
// `!(x > t)` is deliberate throughout: it rejects NaN along with small values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Index loops over coordinates and landmarks read like the math.
#![allow(clippy::needless_range_loop)]
#![cfg_attr(test, allow(clippy::unwrap_used))]

mod error;
mod rows;
pub mod solve;
pub mod threedmm;
pub mod tucker;

pub use error::BaselineError;
pub use rows::Rows;
