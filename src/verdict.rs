//! Whether a photo agrees with the landmarks fitted on it.
//!
//! A landmark file without an image size can be paired with any photo (a
//! batch's `--images` folder, a mistyped `--image`), and the mesh then takes
//! its texture from the wrong picture. Two checks, size then content:
//!
//! - geometry ([`geometry_disagreement`]): the points must lie in the photo
//!   and span a plausible part of it;
//! - content ([`edges::edge_agreement`]): the points must sit on the photo's
//!   edges better than the same shape elsewhere in the photo does.
//!
//! Skin colour is not used: a face's colours vary too much with light,
//! make-up and painted or printed faces, and grayscale photos have none
//! (`docs/verdict.md`).

pub mod edges;

use crate::regen::Photo;
use image::RgbImage;

/// The share of the 68 points that may lie outside the photo (beyond
/// [`EDGE_MARGIN`]) before the photo disagrees: a face at the edge of a
/// picture has its jaw points guessed beyond it, but not a quarter of them.
pub const OUTSIDE_SHARE: f64 = 0.25;

/// How far outside the photo, as a share of the face's extent (the larger
/// side of the points' bounding box), a point still counts as inside.
pub const EDGE_MARGIN: f64 = 0.1;

/// The smallest face extent, as a share of the photo's shorter side, that a
/// photo agrees with: a detector finds no face this small, so points that
/// small are pixels of a smaller picture.
pub const MIN_EXTENT_SHARE: f64 = 0.01;

/// What the photo check found ([`photo_check`]).
#[derive(Debug, Clone, PartialEq)]
pub struct PhotoCheck {
    /// Why the photo disagrees with the points (`None`: it agrees).
    pub disagreement: Option<String>,
    /// The edge test's result, when it ran and could say (the geometry
    /// agreed, 68 points, room in the photo for copies of the face).
    pub edges: Option<edges::EdgeAgreement>,
}

/// Whether `image` agrees with `landmarks` (pixels): its size first
/// ([`geometry_disagreement`]), then its content ([`edges::edge_agreement`]).
#[must_use]
pub fn photo_check(landmarks: &[[f64; 2]], image: &RgbImage) -> PhotoCheck {
    if let Some(why) = geometry_disagreement(landmarks, image.width(), image.height()) {
        return PhotoCheck {
            disagreement: Some(why),
            edges: None,
        };
    }
    let edges = edges::edge_agreement(landmarks, image);
    let disagreement = edges.as_ref().filter(|e| !e.agrees()).map(|e| {
        format!(
            "the points do not sit on the photo's edges (edge score {:.2}, faces score at least {}; weakest: {}): the landmarks are of another picture, or of no face",
            e.score,
            edges::EDGE_LIMIT,
            e.weakest()
        )
    });
    PhotoCheck {
        disagreement,
        edges,
    }
}

/// Why a `width` × `height` photo's size disagrees with `landmarks`
/// (pixels), or `None` when it agrees.
#[must_use]
pub fn geometry_disagreement(landmarks: &[[f64; 2]], width: u32, height: u32) -> Option<String> {
    if landmarks.is_empty() {
        return None;
    }
    let (w, h) = (f64::from(width), f64::from(height));
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in landmarks {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let extent = (hi[0] - lo[0]).max(hi[1] - lo[1]);
    let m = EDGE_MARGIN * extent;
    let outside = landmarks
        .iter()
        .filter(|p| p[0] < -m || p[1] < -m || p[0] > w + m || p[1] > h + m)
        .count();
    if outside as f64 > OUTSIDE_SHARE * landmarks.len() as f64 {
        return Some(format!(
            "{outside} of the {} points lie outside the {width}×{height} photo (the points span x {:.0} to {:.0}, y {:.0} to {:.0}): the landmarks are of another picture",
            landmarks.len(),
            lo[0],
            hi[0],
            lo[1],
            hi[1]
        ));
    }
    if extent < MIN_EXTENT_SHARE * w.min(h) {
        return Some(format!(
            "the face spans {extent:.1} px of the {width}×{height} photo, smaller than any detector finds: the landmarks are of a smaller picture"
        ));
    }
    None
}

/// Records in `fit` whether `photo` agrees with the `landmarks` that were
/// fitted ([`photo_check`], [`fit::verdict::record_photo`]): a
/// disagreement makes the verdict "not this photo's face" and adds a warning.
pub fn check_photo(fit: &mut crate::Fit, landmarks: &crate::dlm::Landmarks, photo: &Photo) {
    let check = photo_check(&landmarks.to_arrays(), photo.image());
    fit::verdict::record_photo(
        fit,
        landmarks,
        check.disagreement,
        check.edges.map(|e| e.score),
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    fn face(x: f64, y: f64, size: f64) -> Vec<[f64; 2]> {
        (0..68)
            .map(|i| {
                let a = f64::from(i) / 68.0 * std::f64::consts::TAU;
                [x + 0.5 * size * a.cos(), y + 0.5 * size * a.sin()]
            })
            .collect()
    }

    #[test]
    fn points_inside_a_photo_agree_with_it() {
        assert_eq!(
            geometry_disagreement(&face(200.0, 110.0, 80.0), 415, 415),
            None
        );
        // A face cut by the edge: its jaw guessed a little beyond it.
        assert_eq!(
            geometry_disagreement(&face(30.0, 200.0, 80.0), 415, 415),
            None
        );
    }

    #[test]
    fn points_of_a_larger_picture_disagree() {
        let why = geometry_disagreement(&face(600.0, 500.0, 200.0), 415, 415).expect("outside");
        assert!(why.contains("outside the 415×415 photo"), "{why}");
    }

    #[test]
    fn points_of_a_much_smaller_picture_disagree() {
        let why = geometry_disagreement(&face(20.0, 20.0, 10.0), 4000, 3000).expect("tiny");
        assert!(why.contains("smaller picture"), "{why}");
    }
}
