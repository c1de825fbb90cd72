//! What a hold-out set is drawn from.

use crate::HoldoutError;
use dlm::ImageSize;
use serde::{Deserialize, Serialize};

/// The distributions of a hold-out set. `HoldoutConfig::default()` is the
/// benchmark of issue 9.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct HoldoutConfig {
    /// Seed of the set: the same seed gives the same faces bit for bit.
    pub seed: u64,
    /// The image every face is rendered into.
    pub image: ImageSize,
    /// Yaw uniform in `[−yaw_max_deg, yaw_max_deg]`.
    pub yaw_max_deg: f64,
    /// Pitch uniform in `[−pitch_max_deg, pitch_max_deg]`.
    pub pitch_max_deg: f64,
    /// Roll uniform in `[−roll_max_deg, roll_max_deg]`.
    pub roll_max_deg: f64,
    /// Distance of the head's centre from the camera, metres, uniform in
    /// `[min, max]`.
    pub depth_m: [f64; 2],
    /// Focal length in millimetres equivalent on a 36 mm wide sensor,
    /// uniform in `[min, max]`; `f_px = f_mm / 36 · image width`.
    pub focal_mm: [f64; 2],
    /// The head's centre lands this share of the image size (uniformly, per
    /// axis) away from the image centre at most.
    pub centre_jitter: f64,
    /// Number of face units per expression, uniform in `[min, max]`.
    pub units: [usize; 2],
    /// Weight of each face unit, uniform in `[min, max]`.
    pub unit_weight: [f64; 2],
    /// Standard deviation of the landmark noise per image axis, as a share of
    /// the outer inter-ocular distance (36–45) of the noise-free landmarks.
    pub noise_iod: f64,
}

impl Default for HoldoutConfig {
    fn default() -> Self {
        Self {
            seed: 2019,
            image: ImageSize {
                width: 1280,
                height: 960,
            },
            yaw_max_deg: 60.0,
            pitch_max_deg: 30.0,
            roll_max_deg: 30.0,
            depth_m: [0.4, 1.0],
            focal_mm: [24.0, 28.0],
            centre_jitter: 0.08,
            units: [2, 6],
            unit_weight: [0.2, 1.0],
            noise_iod: 0.015,
        }
    }
}

impl HoldoutConfig {
    /// Checks the ranges.
    ///
    /// # Errors
    /// [`HoldoutError::InvalidConfig`] naming the field.
    pub fn validate(&self) -> Result<(), HoldoutError> {
        let bad = |m: &str| Err(HoldoutError::InvalidConfig(m.to_string()));
        let range = |r: [f64; 2]| r[0].is_finite() && r[1].is_finite() && r[0] <= r[1];
        if self.image.width == 0 || self.image.height == 0 {
            return bad("image size must be non-zero");
        }
        for (name, v) in [
            ("yaw_max_deg", self.yaw_max_deg),
            ("pitch_max_deg", self.pitch_max_deg),
            ("roll_max_deg", self.roll_max_deg),
        ] {
            if !(0.0..=89.0).contains(&v) {
                return bad(&format!("{name} must be in [0, 89]"));
            }
        }
        if !range(self.depth_m) || self.depth_m[0] < 0.2 {
            return bad("depth_m must be a range with min ≥ 0.2 m (the head is ~0.25 m deep)");
        }
        if !range(self.focal_mm) || self.focal_mm[0] <= 0.0 {
            return bad("focal_mm must be a positive range");
        }
        if !(0.0..=0.4).contains(&self.centre_jitter) {
            return bad("centre_jitter must be in [0, 0.4]");
        }
        if self.units[0] > self.units[1]
            || self.units[1] > crate::generator::expression_units().len()
        {
            return bad("units must be a range within the usable face units");
        }
        if !range(self.unit_weight) || self.unit_weight[0] < 0.0 {
            return bad("unit_weight must be a non-negative range");
        }
        if !(0.0..=0.2).contains(&self.noise_iod) {
            return bad("noise_iod must be in [0, 0.2]");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_is_valid_and_bad_values_are_named() {
        assert!(HoldoutConfig::default().validate().is_ok());
        let c = HoldoutConfig {
            depth_m: [1.0, 0.5],
            ..HoldoutConfig::default()
        };
        assert!(
            matches!(c.validate(), Err(HoldoutError::InvalidConfig(m)) if m.contains("depth_m"))
        );
        let c = HoldoutConfig {
            yaw_max_deg: f64::NAN,
            ..HoldoutConfig::default()
        };
        assert!(matches!(c.validate(), Err(HoldoutError::InvalidConfig(m)) if m.contains("yaw")));
    }
}
