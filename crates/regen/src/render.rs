//! Triangle coverage: which triangle of a mesh is nearest the camera at each
//! pixel of a window, and where in it — what a renderer that shades or
//! textures a mesh itself needs (`kfm-edit` re-renders an edited face into
//! its photo with it).
//!
//! The same rasterizer as the preview and the texture bake (orthographic
//! screen space, pixel centres at `(x + ½, y + ½)`, larger z nearer the
//! camera, both windings drawn): a pixel records the triangle whose
//! interpolated depth is largest there, with the barycentrics of the pixel
//! centre in it.

use crate::raster::rasterize;

/// The nearest triangle at one pixel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Index into the triangle list that was rendered.
    pub triangle: u32,
    /// Barycentric coordinates of the pixel centre in it (they sum to 1).
    pub barycentrics: [f64; 3],
    /// Interpolated depth (larger is nearer the camera).
    pub depth: f64,
}

/// Per pixel of a `width × height` window, the nearest triangle ([`Coverage::render`]).
#[derive(Debug, Clone)]
pub struct Coverage {
    width: usize,
    height: usize,
    hits: Vec<Option<Hit>>,
}

impl Coverage {
    /// Rasterizes `triangles` (indices into `screen`: `(x, y, z)` in window
    /// pixels, the centre of window pixel `(i, j)` at `(i + ½, j + ½)`) with a
    /// z-buffer.
    ///
    /// # Panics
    /// When a triangle indexes past `screen`.
    #[must_use]
    pub fn render(
        width: usize,
        height: usize,
        screen: &[[f64; 3]],
        triangles: &[[u32; 3]],
    ) -> Self {
        let mut hits: Vec<Option<Hit>> = vec![None; width * height];
        for (k, t) in triangles.iter().enumerate() {
            let tri = t.map(|i| screen[i as usize]);
            rasterize(width, height, tri, |x, y, z, w| {
                let slot = &mut hits[y * width + x];
                if slot.is_none_or(|h| z > h.depth) {
                    *slot = Some(Hit {
                        triangle: k as u32,
                        barycentrics: w,
                        depth: z,
                    });
                }
            });
        }
        Self {
            width,
            height,
            hits,
        }
    }

    /// Window width, pixels.
    #[must_use]
    pub fn width(&self) -> usize {
        self.width
    }

    /// Window height, pixels.
    #[must_use]
    pub fn height(&self) -> usize {
        self.height
    }

    /// The nearest triangle at window pixel `(x, y)`; `None` when no triangle
    /// covers it or it lies outside the window.
    #[must_use]
    pub fn hit(&self, x: usize, y: usize) -> Option<Hit> {
        if x < self.width && y < self.height {
            self.hits[y * self.width + x]
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nearer_of_two_overlapping_triangles_wins_with_its_barycentrics() {
        // Two squares' worth of triangles over the same 8 × 8 window: the
        // second is nearer (z = 1) and covers only the upper-left half.
        let screen = [
            [0.0, 0.0, 0.0],
            [8.0, 0.0, 0.0],
            [0.0, 8.0, 0.0],
            [8.0, 8.0, 0.0],
            [0.0, 0.0, 1.0],
            [8.0, 0.0, 1.0],
            [0.0, 8.0, 1.0],
        ];
        let triangles = [[0, 1, 2], [1, 3, 2], [4, 5, 6]];
        let c = Coverage::render(8, 8, &screen, &triangles);
        let near = c.hit(1, 1).unwrap();
        assert_eq!(near.triangle, 2);
        assert!((near.depth - 1.0).abs() < 1e-12);
        // Pixel centre (1.5, 1.5) = a + 1.5/8 (b − a) + 1.5/8 (c − a).
        let w = near.barycentrics;
        assert!((w[1] - 1.5 / 8.0).abs() < 1e-12 && (w[2] - 1.5 / 8.0).abs() < 1e-12);
        assert_eq!(c.hit(7, 7).unwrap().triangle, 1);
        assert!(c.hit(8, 0).is_none());
        let empty = Coverage::render(4, 4, &screen, &[]);
        assert!(empty.hit(0, 0).is_none());
    }
}
