//! The synthetic expressions: smooth localised displacement fields on the mean
//! head, named after FaceWarehouse's 20 expressions.
//!
//! Each field `E_e(p)` is a sum of region weights ([`Regions`]) times
//! displacements of real-face magnitude (mouth stretch: a 13° jaw rotation
//! about the hinge, ≈ 2.5 cm at the lower lip; jaw left/right 1.2 cm; brow
//! raiser 8 mm; eyes closed: the upper lids drop 1.1 cm onto the lower lids).

use super::shape::Regions;
use nalgebra::{Rotation3, Vector3};

/// FaceWarehouse's 20 expressions, in its order; 0 is neutral.
pub const FACEWAREHOUSE_EXPRESSIONS: [&str; 20] = [
    "neutral",
    "mouth_stretch",
    "smile",
    "brow_lower",
    "brow_raiser",
    "anger",
    "jaw_left",
    "jaw_right",
    "jaw_forward",
    "mouth_left",
    "mouth_right",
    "dimpler",
    "chin_raiser",
    "lip_puckerer",
    "lip_funneler",
    "sadness",
    "lip_roll",
    "grin",
    "cheek_blowing",
    "eyes_closed",
];

/// The jaw hinge (on the x axis, behind and level with the ears' centre).
const HINGE: [f64; 3] = [0.0, 0.004, -0.008];

/// Displacement of point `p` (regions `r`) under a jaw opening of `deg` degrees.
fn jaw_open(p: &Vector3<f64>, r: &Regions, deg: f64) -> Vector3<f64> {
    let h = Vector3::from(HINGE);
    let rot = Rotation3::from_axis_angle(&Vector3::x_axis(), deg.to_radians());
    (rot * (p - h) + h - p) * r.jaw
}

fn smile(r: &Regions, k: f64) -> Vector3<f64> {
    (Vector3::new(0.006 * r.side, 0.007, -0.004) * r.corners
        + Vector3::new(0.0, 0.003, 0.002) * r.cheeks)
        * k
}

fn brow_lower(r: &Regions, k: f64) -> Vector3<f64> {
    (Vector3::new(-0.002 * r.side, -0.004, 0.0) * r.brows
        + Vector3::new(-0.001 * r.side, -0.002, 0.0) * r.inner_brows)
        * k
}

/// Displacement of mean-head point `p` under FaceWarehouse expression `e`
/// (`e < 20`).
pub(crate) fn displacement(e: usize, p: &Vector3<f64>) -> Vector3<f64> {
    let r = Regions::at(p);
    let v = Vector3::new;
    match e {
        1 => jaw_open(p, &r, 13.0) + v(-0.1 * p.x, 0.0, 0.0) * r.mouth,
        2 => smile(&r, 1.0),
        3 => brow_lower(&r, 1.0),
        4 => v(0.0, 0.008, 0.001) * r.brows + v(0.0, 0.003, 0.0) * r.forehead,
        5 => {
            brow_lower(&r, 1.2)
                + v(0.0, -0.002, 0.0) * r.upper_lip
                + v(0.0, 0.003, 0.002) * r.lower_lip
                + v(0.002 * r.side, 0.001, 0.0) * r.nostrils
        }
        6 => v(0.012, 0.0, 0.0) * r.jaw + jaw_open(p, &r, 3.0),
        7 => v(-0.012, 0.0, 0.0) * r.jaw + jaw_open(p, &r, 3.0),
        8 => v(0.0, -0.001, 0.010) * r.jaw,
        9 => v(0.010, 0.001, -0.001) * r.mouth,
        10 => v(-0.010, 0.001, -0.001) * r.mouth,
        11 => v(0.004 * r.side, 0.001, -0.005) * r.corners,
        12 => v(0.0, 0.005, 0.003) * r.chin + v(0.0, 0.004, 0.003) * r.lower_lip,
        13 => v(-0.4 * p.x, 0.0, 0.010) * r.mouth,
        14 => {
            v(-0.25 * p.x, 0.0, 0.008) * r.mouth
                + v(0.0, 0.003, 0.0) * r.upper_lip
                + v(0.0, -0.005, 0.0) * r.lower_lip
        }
        15 => {
            v(0.0, 0.005, 0.0) * r.inner_brows
                + v(0.0, -0.006, 0.0) * r.corners
                + v(0.0, 0.001, 0.002) * r.lower_lip
        }
        16 => v(0.0, -0.002, -0.005) * r.upper_lip + v(0.0, 0.002, -0.005) * r.lower_lip,
        17 => smile(&r, 1.2) + jaw_open(p, &r, 5.0) + v(0.0, 0.003, 0.0) * r.upper_lip,
        18 => v(0.012 * r.side, 0.0, 0.006) * r.cheeks + v(0.0, 0.0, 0.004) * r.mouth,
        19 => v(0.0, -0.011, 0.001) * r.upper_lids + v(0.0, -0.001, 0.0) * r.brows,
        _ => Vector3::zeros(),
    }
}
