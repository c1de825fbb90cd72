//! A small software rasterizer: triangles in screen space with a z-buffer.
//!
//! Orthographic cameras only, so depth interpolates linearly in screen space.
//! Larger z is closer to the camera (glTF camera axes: +z toward the viewer).

/// Calls `f(x, y, z, barycentrics)` for every pixel whose centre `(x + ½, y + ½)`
/// lies inside the screen-space triangle `tri` (points `(x, y, z)`), clipped to
/// `width × height`. Both windings are drawn; degenerate triangles draw nothing.
pub(crate) fn rasterize(
    width: usize,
    height: usize,
    tri: [[f64; 3]; 3],
    mut f: impl FnMut(usize, usize, f64, [f64; 3]),
) {
    let [a, b, c] = tri;
    let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
    if area.abs() < 1e-12 || !area.is_finite() {
        return;
    }
    let lo = |k: usize| a[k].min(b[k]).min(c[k]);
    let hi = |k: usize| a[k].max(b[k]).max(c[k]);
    // Pixel x covers [x, x + 1); its centre is inside when x + ½ ∈ [lo, hi].
    let x0 = (lo(0) - 0.5).ceil().max(0.0);
    let y0 = (lo(1) - 0.5).ceil().max(0.0);
    let x1 = (hi(0) - 0.5).floor().min(width as f64 - 1.0);
    let y1 = (hi(1) - 0.5).floor().min(height as f64 - 1.0);
    if x0 > x1 || y0 > y1 {
        return;
    }
    let inv = 1.0 / area;
    for y in y0 as usize..=y1 as usize {
        let py = y as f64 + 0.5;
        for x in x0 as usize..=x1 as usize {
            let px = x as f64 + 0.5;
            let wa = ((b[0] - px) * (c[1] - py) - (b[1] - py) * (c[0] - px)) * inv;
            let wb = ((c[0] - px) * (a[1] - py) - (c[1] - py) * (a[0] - px)) * inv;
            let wc = 1.0 - wa - wb;
            if wa >= 0.0 && wb >= 0.0 && wc >= 0.0 {
                let z = wa * a[2] + wb * b[2] + wc * c[2];
                f(x, y, z, [wa, wb, wc]);
            }
        }
    }
}

/// A depth buffer: per pixel the largest z drawn (the surface nearest the camera).
#[derive(Debug, Clone)]
pub(crate) struct DepthBuffer {
    pub(crate) width: usize,
    pub(crate) height: usize,
    pub(crate) depth: Vec<f64>,
}

impl DepthBuffer {
    /// Draws all triangles (vertices already in screen space).
    pub(crate) fn render(
        width: usize,
        height: usize,
        screen: &[[f64; 3]],
        triangles: &[[u32; 3]],
    ) -> Self {
        let mut depth = vec![f64::NEG_INFINITY; width * height];
        for t in triangles {
            let tri = t.map(|i| screen[i as usize]);
            rasterize(width, height, tri, |x, y, z, _| {
                let d = &mut depth[y * width + x];
                if z > *d {
                    *d = z;
                }
            });
        }
        Self {
            width,
            height,
            depth,
        }
    }

    /// True when a point at screen `(x, y)` with depth `z` is not behind the
    /// drawn surface by more than `tolerance`. The point's own triangles cover
    /// a neighbourhood of it, so the test compares with the farthest surface of
    /// the 2×2 pixels around it (lenient at silhouettes and pixel borders).
    pub(crate) fn visible(&self, p: [f64; 3], tolerance: f64) -> bool {
        let fx = (p[0] - 0.5).floor();
        let fy = (p[1] - 0.5).floor();
        let mut lowest = f64::INFINITY;
        for dy in 0..2 {
            for dx in 0..2 {
                let (x, y) = (fx + f64::from(dx), fy + f64::from(dy));
                if x >= 0.0 && y >= 0.0 && (x as usize) < self.width && (y as usize) < self.height {
                    let d = self.depth[y as usize * self.width + x as usize];
                    // Nothing drawn: the point sees the background.
                    if d == f64::NEG_INFINITY {
                        return true;
                    }
                    lowest = lowest.min(d);
                }
            }
        }
        lowest == f64::INFINITY || p[2] >= lowest - tolerance
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn covers_half_the_square_and_interpolates_depth() {
        let mut n = 0;
        rasterize(
            10,
            10,
            [[0.0, 0.0, 0.0], [10.0, 0.0, 1.0], [0.0, 10.0, 1.0]],
            |x, y, z, w| {
                n += 1;
                // z is linear: (x + y) / 10 at the pixel centre.
                assert!((z - (x + y + 1) as f64 / 10.0).abs() < 1e-12);
                assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            },
        );
        // Centres with x + y + 1 ≤ 10: 10 + 9 + … + 1 = 55.
        assert_eq!(n, 55);
    }

    #[test]
    fn occluded_point_is_not_visible() {
        let screen = [[0.0, 0.0, 1.0], [20.0, 0.0, 1.0], [0.0, 20.0, 1.0]];
        let d = DepthBuffer::render(20, 20, &screen, &[[0, 1, 2]]);
        assert!(!d.visible([5.0, 5.0, 0.5], 0.1));
        assert!(d.visible([5.0, 5.0, 0.95], 0.1));
        assert!(d.visible([19.0, 19.0, -5.0], 0.1));
    }
}
