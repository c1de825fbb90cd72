//! Where a perspective camera's principal point is: the image centre, the
//! landmarks' centroid, or given.
//!
//! The choice moves the fitted pose when the face is off the image centre:
//! under perspective, a face seen left of the principal point is seen from
//! its right, so the same landmarks fit a turned head. The image centre is
//! right for a whole photo; for a crop (the face cut out of a bigger frame)
//! it is wherever the original centre lies in the crop's pixels, or, when
//! that is unknown, the landmarks' centroid (no turn from the position).

use dlm::ImageSize;

/// Where the principal point of a perspective camera is.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PrincipalPoint {
    /// The image centre when the image size is known (a landmark file that
    /// gives it, `--image`, `--image-size`), else the landmarks' centroid.
    #[default]
    Auto,
    /// The image centre; the landmarks' centroid when the size is unknown
    /// (the report's source says so).
    ImageCentre,
    /// The landmarks' centroid, wherever the face is in the image.
    Landmarks,
    /// This pixel (x right, y down).
    Pixels([f64; 2]),
}

impl std::str::FromStr for PrincipalPoint {
    type Err = String;
    /// `auto`, `center` (or `centre`), `landmarks`, or `X,Y` pixels.
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "auto" => Ok(Self::Auto),
            "center" | "centre" | "image-center" | "image-centre" => Ok(Self::ImageCentre),
            "landmarks" | "centroid" => Ok(Self::Landmarks),
            v => {
                let xy: Vec<Option<f64>> = v
                    .split(',')
                    .map(|c| c.trim().parse::<f64>().ok().filter(|c| c.is_finite()))
                    .collect();
                match xy[..] {
                    [Some(x), Some(y)] => Ok(Self::Pixels([x, y])),
                    _ => Err(format!(
                        "principal point {s:?}: give \"center\", \"landmarks\", \"auto\" or X,Y in pixels"
                    )),
                }
            }
        }
    }
}

impl PrincipalPoint {
    /// The point for landmarks `points` of an image of size `image` (when
    /// known), and where it came from: `image_centre`, `landmark_centroid`,
    /// `landmark_centroid (no image size)` or `given`.
    #[must_use]
    pub fn resolve(
        self,
        image: Option<ImageSize>,
        points: &[[f64; 2]],
    ) -> ([f64; 2], &'static str) {
        let centroid = || {
            let n = points.len().max(1) as f64;
            points
                .iter()
                .fold([0.0, 0.0], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n])
        };
        let centre = |s: ImageSize| [f64::from(s.width) / 2.0, f64::from(s.height) / 2.0];
        match (self, image) {
            (Self::Pixels(p), _) => (p, "given"),
            (Self::Auto | Self::ImageCentre, Some(s)) => (centre(s), "image_centre"),
            (Self::Auto, None) | (Self::Landmarks, _) => (centroid(), "landmark_centroid"),
            (Self::ImageCentre, None) => (centroid(), "landmark_centroid (no image size)"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_form_parses_and_resolves() {
        let size = Some(ImageSize {
            width: 400,
            height: 300,
        });
        let points = [[10.0, 20.0], [30.0, 40.0]];
        for (text, want, with, without) in [
            (
                "auto",
                PrincipalPoint::Auto,
                "image_centre",
                "landmark_centroid",
            ),
            (
                "center",
                PrincipalPoint::ImageCentre,
                "image_centre",
                "landmark_centroid (no image size)",
            ),
            (
                "landmarks",
                PrincipalPoint::Landmarks,
                "landmark_centroid",
                "landmark_centroid",
            ),
        ] {
            let p: PrincipalPoint = text.parse().unwrap();
            assert_eq!(p, want);
            assert_eq!(p.resolve(size, &points).1, with);
            assert_eq!(p.resolve(None, &points).1, without);
        }
        assert_eq!(
            PrincipalPoint::Auto.resolve(size, &points).0,
            [200.0, 150.0]
        );
        assert_eq!(
            PrincipalPoint::Landmarks.resolve(size, &points).0,
            [20.0, 30.0]
        );
        let given: PrincipalPoint = " 320.5, 240 ".parse().unwrap();
        assert_eq!(given.resolve(None, &points), ([320.5, 240.0], "given"));
        for bad in ["", "1", "1,2,3", "x,2", "nan,1", "middle"] {
            assert!(bad.parse::<PrincipalPoint>().is_err(), "{bad}");
        }
    }
}
