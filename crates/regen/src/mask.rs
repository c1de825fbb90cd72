//! Feathered polygon masks in photo pixels: the face outline of fitted
//! landmarks, which the bake ([`crate::bake`]) and the photo edit
//! (`kfm-edit`) both weight pixels by.

use dlm::LANDMARK_COUNT;
use nalgebra::Vector2;

/// [`FeatheredPolygon::face`] raises the brows by this fraction of the
/// distance from the brows to the nose's base: the forehead, up to where
/// hair usually starts.
pub const FOREHEAD: f64 = 0.4;

/// A closed polygon whose inside weighs 1, falling smoothly (`3t² − 2t³`) to
/// 0 over `feather` pixels inward from its edge; 0 outside (even–odd rule).
#[derive(Debug, Clone, PartialEq)]
pub struct FeatheredPolygon {
    polygon: Vec<Vector2<f64>>,
    feather: f64,
}

fn point(l: &[[f64; 2]], i: usize) -> Vector2<f64> {
    Vector2::new(l[i][0], l[i][1])
}

impl FeatheredPolygon {
    /// The closed polygon `polygon` with a feather of `feather` pixels (at least 1).
    #[must_use]
    pub fn new(polygon: Vec<Vector2<f64>>, feather: f64) -> Self {
        Self {
            polygon,
            feather: feather.max(1.0),
        }
    }

    /// The face of 68 landmarks: the jaw 0–16, then the brows 26 … 17 raised
    /// towards the forehead by [`FOREHEAD`].
    #[must_use]
    pub fn face(l: &[[f64; 2]; LANDMARK_COUNT], feather: f64) -> Self {
        let brows = (17..27).map(|i| point(l, i)).sum::<Vector2<f64>>() / 10.0;
        let up = (brows - point(l, 33)) * FOREHEAD;
        let mut polygon: Vec<Vector2<f64>> = (0..17).map(|i| point(l, i)).collect();
        polygon.extend((17..27).rev().map(|i| point(l, i) + up));
        Self::new(polygon, feather)
    }

    /// Whether `q` is inside, and its distance to the nearest edge.
    #[must_use]
    pub fn inside_distance(&self, q: Vector2<f64>) -> (bool, f64) {
        polygon_distance(&self.polygon, q)
    }

    /// 1 well inside, 0 outside, the smooth ramp over the feather between.
    #[must_use]
    pub fn weight(&self, q: Vector2<f64>) -> f64 {
        match self.inside_distance(q) {
            (true, d) => {
                let t = (d / self.feather).clamp(0.0, 1.0);
                t * t * (3.0 - 2.0 * t)
            }
            (false, _) => 0.0,
        }
    }

    /// The bounding box `[x_min, y_min, x_max, y_max]`.
    #[must_use]
    pub fn bounds(&self) -> [f64; 4] {
        self.polygon.iter().fold(
            [
                f64::INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NEG_INFINITY,
            ],
            |b, p| [b[0].min(p.x), b[1].min(p.y), b[2].max(p.x), b[3].max(p.y)],
        )
    }
}

/// Whether `q` is inside the closed `polygon` (even–odd rule), and its
/// distance to the nearest edge.
#[must_use]
pub fn polygon_distance(polygon: &[Vector2<f64>], q: Vector2<f64>) -> (bool, f64) {
    let n = polygon.len();
    let mut inside = false;
    let mut nearest = f64::INFINITY;
    for k in 0..n {
        let (a, b) = (polygon[k], polygon[(k + 1) % n]);
        if (a.y > q.y) != (b.y > q.y) && q.x < a.x + (q.y - a.y) / (b.y - a.y) * (b.x - a.x) {
            inside = !inside;
        }
        let ab = b - a;
        let t = ((q - a).dot(&ab) / ab.norm_squared().max(f64::MIN_POSITIVE)).clamp(0.0, 1.0);
        nearest = nearest.min((a + ab * t - q).norm());
    }
    (inside, nearest)
}
