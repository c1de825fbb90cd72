//! Preview pictures: judge a fit at a glance.
//!
//! Two square panels over a legend strip:
//! - left, the photo (or, without one, a blank canvas) cropped to the face,
//!   with the input landmarks (green dots), the fitted landmarks (red rings)
//!   and a yellow line from each input landmark to its fitted partner;
//! - right, the fitted mesh rendered in the photo's camera (same crop, so the
//!   panels line up): a software z-buffer rasterizer, Lambert shading of the
//!   interpolated vertex normals with a light from the upper left of the
//!   camera plus a little ambient light, 2×2 supersampled; the fitted
//!   landmarks that the mesh does not hide are marked.
//!
//! The crop is the bounding box of the landmarks and the projected mesh with a
//! margin, squared, so a face that fills a corner of a large photo still fills
//! the panel.

use crate::font::glyph;
use crate::raster::{DepthBuffer, rasterize};
use crate::{FaceMesh, Photo, RegenError};
use image::{ImageFormat, Rgb, RgbImage};
use kfm_io::{Durability, write_bytes_atomically};
use nalgebra::Vector3;
use std::path::Path;

/// Side of each panel, pixels.
pub const PANEL: u32 = 512;

const INPUT: Rgb<u8> = Rgb([60, 220, 90]);
const FITTED: Rgb<u8> = Rgb([240, 60, 80]);
const OFFSET: Rgb<u8> = Rgb([255, 215, 40]);
const STRIP: Rgb<u8> = Rgb([28, 30, 36]);
const TEXT: Rgb<u8> = Rgb([235, 235, 235]);
const CANVAS: Rgb<u8> = Rgb([236, 236, 232]);
const SKIN: [f64; 3] = [232.0, 196.0, 178.0];

/// Polylines of the iBUG 68 scheme: (first, one past the last, closed).
const CONTOURS: [(usize, usize, bool); 9] = [
    (0, 17, false),  // jaw
    (17, 22, false), // right brow
    (22, 27, false), // left brow
    (27, 31, false), // nose bridge
    (31, 36, false), // lower nose
    (36, 42, true),  // right eye
    (42, 48, true),  // left eye
    (48, 60, true),  // outer lips
    (60, 68, true),  // inner lips
];

/// What a preview shows.
#[derive(Debug, Clone, Copy)]
pub struct PreviewInput<'a> {
    /// The fitted mesh (regenerated from a fit: it must have a camera).
    pub mesh: &'a FaceMesh,
    /// The input landmarks, image pixels (usually 68, in the order of the fitted ones).
    pub input_landmarks: &'a [[f64; 2]],
    /// The photo, when there is one.
    pub photo: Option<&'a Photo>,
    /// A line of text under the legend (e.g. the errors and the pose).
    pub caption: Option<&'a str>,
}

/// Renders the preview (see the module docs): `2·PANEL` wide, `PANEL` plus the legend tall.
///
/// # Errors
/// [`RegenError::NoCamera`] when the mesh was not regenerated from a fit.
pub fn preview(input: &PreviewInput<'_>) -> Result<RgbImage, RegenError> {
    let mesh = input.mesh;
    let m = *mesh
        .image_from_model()
        .ok_or(RegenError::NoCamera("the preview"))?;
    let fitted: Vec<[f64; 2]> = mesh
        .projected_landmarks()
        .ok_or(RegenError::NoCamera("the preview"))?
        .to_vec();
    let pixels = mesh
        .projected_vertices()
        .ok_or(RegenError::NoCamera("the preview"))?;

    let view = View::around(
        pixels
            .iter()
            .map(|p| [p[0], p[1]])
            .chain(fitted.iter().copied())
            .chain(input.input_landmarks.iter().copied()),
    );
    let legend_h = if input.caption.is_some() { 56 } else { 32 };
    let mut out = RgbImage::from_pixel(2 * PANEL, PANEL + legend_h, STRIP);

    // Left: the photo or a canvas, landmarks on top.
    for y in 0..PANEL {
        for x in 0..PANEL {
            let c = match input.photo {
                Some(photo) => {
                    let [u, v] = view.to_image([f64::from(x) + 0.5, f64::from(y) + 0.5]);
                    sample(photo.image(), u, v)
                }
                None => CANVAS,
            };
            out.put_pixel(x, y, c);
        }
    }
    // The fitted face's contours (iBUG 68 scheme), faint, to read its shape.
    if fitted.len() == dlm::LANDMARK_COUNT {
        for (start, end, closed) in CONTOURS {
            for k in start..end {
                let next = if k + 1 < end {
                    k + 1
                } else if closed {
                    start
                } else {
                    break;
                };
                line(
                    &mut out,
                    view.to_panel(fitted[k]),
                    view.to_panel(fitted[next]),
                    FITTED,
                    PANEL,
                    0.35,
                );
            }
        }
    }
    for (a, b) in input.input_landmarks.iter().zip(&fitted) {
        line(
            &mut out,
            view.to_panel(*a),
            view.to_panel(*b),
            OFFSET,
            PANEL,
            0.9,
        );
    }
    for p in input.input_landmarks {
        disc(&mut out, view.to_panel(*p), 3.2, INPUT, 0);
    }
    for p in &fitted {
        ring(&mut out, view.to_panel(*p), 3.6, FITTED, 0);
    }

    // Right: the shaded mesh, 2×2 supersampled.
    const SS: u32 = 2;
    let side = (PANEL * SS) as usize;
    let screen: Vec<[f64; 3]> = pixels
        .iter()
        .map(|p| {
            let q = view.to_panel([p[0], p[1]]);
            [q[0] * f64::from(SS), q[1] * f64::from(SS), p[2]]
        })
        .collect();
    let depth = DepthBuffer::render(side, side, &screen, mesh.triangles());
    let mut colour = vec![[0.0f64; 3]; side * side];
    let mut drawn = vec![false; side * side];
    let light = Vector3::new(-0.35, 0.45, 1.0).normalize();
    let normals = mesh.normals();
    for t in mesh.triangles() {
        let tri = t.map(|i| screen[i as usize]);
        rasterize(side, side, tri, |x, y, z, w| {
            let k = y * side + x;
            if z < depth.depth[k] {
                return;
            }
            let n: Vector3<f64> = t
                .iter()
                .zip(w)
                .map(|(&i, w)| Vector3::from(normals[i as usize]).cast::<f64>() * w)
                .sum();
            let mut n = n.try_normalize(0.0).unwrap_or_else(Vector3::z);
            // Seen from behind (open meshes): light the side we see.
            if n.z < 0.0 {
                n = -n;
            }
            let lambert = n.dot(&light).max(0.0);
            let shade = 0.18 + 0.82 * lambert;
            colour[k] = SKIN.map(|c| c * shade);
            drawn[k] = true;
        });
    }
    for y in 0..PANEL {
        for x in 0..PANEL {
            // Background: a dark vertical gradient.
            let bg = 52.0 - 22.0 * f64::from(y) / f64::from(PANEL);
            let mut acc = [0.0; 3];
            for sy in 0..SS {
                for sx in 0..SS {
                    let k = ((y * SS + sy) as usize) * side + (x * SS + sx) as usize;
                    let c = if drawn[k] {
                        colour[k]
                    } else {
                        [bg, bg + 2.0, bg + 8.0]
                    };
                    for d in 0..3 {
                        acc[d] += c[d];
                    }
                }
            }
            let n = f64::from(SS * SS);
            out.put_pixel(
                PANEL + x,
                y,
                Rgb(acc.map(|c| (c / n).round().clamp(0.0, 255.0) as u8)),
            );
        }
    }
    for (k, p) in fitted.iter().enumerate() {
        let v = mesh.landmarks()[k];
        let q = view.to_panel(*p);
        let s = [q[0] * f64::from(SS), q[1] * f64::from(SS), v[2]];
        // 4 mm, plus the depth change over two supersampled pixels on steep slopes.
        let tolerance = 0.004 + 2.0 * view.metres_per_panel_pixel(m[0][0].abs()) / f64::from(SS);
        if depth.visible(s, tolerance) {
            disc(&mut out, q, 2.2, FITTED, PANEL);
        }
    }
    // A thin separator between the panels.
    for y in 0..PANEL {
        out.put_pixel(PANEL, y, STRIP);
    }

    // Labels and legend.
    label(
        &mut out,
        8,
        8,
        if input.photo.is_some() {
            "photo"
        } else {
            "no photo"
        },
        2,
    );
    label(&mut out, PANEL + 8, 8, "fitted mesh", 2);
    let y = PANEL + 9;
    let mut x = 12;
    disc(
        &mut out,
        [f64::from(x) + 5.0, f64::from(y) + 7.0],
        4.5,
        INPUT,
        0,
    );
    x = text(&mut out, x + 16, y, "input landmarks", 2, TEXT) + 24;
    ring(
        &mut out,
        [f64::from(x) + 5.0, f64::from(y) + 7.0],
        5.0,
        FITTED,
        0,
    );
    x = text(&mut out, x + 16, y, "fitted landmarks", 2, TEXT) + 24;
    for d in 0..16 {
        for w in 0..2 {
            out.put_pixel(x + d, y + 6 + w, OFFSET);
        }
    }
    text(&mut out, x + 22, y, "offset", 2, TEXT);
    if let Some(caption) = input.caption {
        text(&mut out, 12, y + 24, caption, 2, TEXT);
    }
    Ok(out)
}

/// Renders [`preview`] and writes it as PNG at `path`, atomically.
///
/// # Errors
/// As [`preview`], and [`RegenError::Write`] naming `path`.
pub fn write_preview(path: &Path, input: &PreviewInput<'_>) -> Result<(), RegenError> {
    let image = preview(input)?;
    let mut png = Vec::new();
    image
        .write_to(&mut std::io::Cursor::new(&mut png), ImageFormat::Png)
        .map_err(|e| RegenError::Write {
            path: path.to_path_buf(),
            source: std::io::Error::other(e),
        })?;
    Ok(write_bytes_atomically(path, Durability::Sync, &png)?)
}

/// The square image window shown in a panel.
#[derive(Debug, Clone, Copy)]
struct View {
    x0: f64,
    y0: f64,
    /// Panel pixels per image pixel.
    k: f64,
}

impl View {
    fn around(points: impl Iterator<Item = [f64; 2]>) -> Self {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in points.filter(|p| p[0].is_finite() && p[1].is_finite()) {
            for c in 0..2 {
                lo[c] = lo[c].min(p[c]);
                hi[c] = hi[c].max(p[c]);
            }
        }
        if lo[0] > hi[0] {
            (lo, hi) = ([0.0; 2], [1.0; 2]);
        }
        let side = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1.0) * 1.12;
        let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
        // Image pixel c covers [c − ½, c + ½).
        Self {
            x0: centre[0] - side / 2.0 + 0.5,
            y0: centre[1] - side / 2.0 + 0.5,
            k: f64::from(PANEL) / side,
        }
    }
    fn to_panel(self, p: [f64; 2]) -> [f64; 2] {
        [
            (p[0] + 0.5 - self.x0) * self.k,
            (p[1] + 0.5 - self.y0) * self.k,
        ]
    }
    fn to_image(self, q: [f64; 2]) -> [f64; 2] {
        [q[0] / self.k + self.x0 - 0.5, q[1] / self.k + self.y0 - 0.5]
    }
    fn metres_per_panel_pixel(self, pixels_per_metre: f64) -> f64 {
        1.0 / (pixels_per_metre * self.k)
    }
}

/// Bilinear sample at image coordinates (pixel centres at integers); dark outside.
fn sample(img: &RgbImage, u: f64, v: f64) -> Rgb<u8> {
    let (w, h) = (f64::from(img.width()), f64::from(img.height()));
    if u < -0.5 || v < -0.5 || u > w - 0.5 || v > h - 0.5 {
        return Rgb([18, 18, 20]);
    }
    let (u, v) = (u.clamp(0.0, w - 1.0), v.clamp(0.0, h - 1.0));
    let (x0, y0) = (u.floor(), v.floor());
    let (fx, fy) = (u - x0, v - y0);
    let (x0, y0) = (x0 as u32, y0 as u32);
    let (x1, y1) = (
        (x0 + 1).min(img.width() - 1),
        (y0 + 1).min(img.height() - 1),
    );
    let p = |x, y| img.get_pixel(x, y).0.map(f64::from);
    let (a, b, c, d) = (p(x0, y0), p(x1, y0), p(x0, y1), p(x1, y1));
    Rgb(std::array::from_fn(|k| {
        let top = a[k] + (b[k] - a[k]) * fx;
        let bottom = c[k] + (d[k] - c[k]) * fx;
        (top + (bottom - top) * fy).round() as u8
    }))
}

fn blend(img: &mut RgbImage, x: i64, y: i64, c: Rgb<u8>, alpha: f64) {
    if x < 0 || y < 0 || x >= i64::from(img.width()) || y >= i64::from(img.height()) {
        return;
    }
    let p = img.get_pixel_mut(x as u32, y as u32);
    for k in 0..3 {
        p.0[k] = (f64::from(p.0[k]) * (1.0 - alpha) + f64::from(c.0[k]) * alpha).round() as u8;
    }
}

/// Anti-aliased filled disc, offset by `dx` panel columns.
fn disc(img: &mut RgbImage, c: [f64; 2], r: f64, colour: Rgb<u8>, dx: u32) {
    shape(
        img,
        c,
        r + 1.0,
        dx,
        |d| (r + 0.5 - d).clamp(0.0, 1.0),
        colour,
    );
}

/// Anti-aliased ring of width ~1.6 px.
fn ring(img: &mut RgbImage, c: [f64; 2], r: f64, colour: Rgb<u8>, dx: u32) {
    shape(
        img,
        c,
        r + 1.5,
        dx,
        |d| (1.3 - (d - r).abs()).clamp(0.0, 1.0),
        colour,
    );
}

fn shape(
    img: &mut RgbImage,
    c: [f64; 2],
    reach: f64,
    dx: u32,
    coverage: impl Fn(f64) -> f64,
    colour: Rgb<u8>,
) {
    let (cx, cy) = (c[0] + f64::from(dx), c[1]);
    if !(cx.is_finite() && cy.is_finite()) {
        return;
    }
    for y in (cy - reach).floor() as i64..=(cy + reach).ceil() as i64 {
        for x in (cx - reach).floor() as i64..=(cx + reach).ceil() as i64 {
            let d = ((x as f64 + 0.5 - cx).powi(2) + (y as f64 + 0.5 - cy).powi(2)).sqrt();
            let a = coverage(d);
            if a > 0.0 {
                blend(img, x, y, colour, a);
            }
        }
    }
}

/// Anti-aliased ~1 px line of opacity `opacity`, clipped to the left `width` columns.
fn line(img: &mut RgbImage, a: [f64; 2], b: [f64; 2], colour: Rgb<u8>, width: u32, opacity: f64) {
    // A non-finite end (a degenerate mesh) has no segment to draw; the bounds
    // below would also overflow.
    if !a.iter().chain(&b).all(|c| c.is_finite()) {
        return;
    }
    let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
    let (lo_x, hi_x) = (
        (a[0].min(b[0]).floor() as i64).saturating_sub(1),
        (a[0].max(b[0]).ceil() as i64).saturating_add(1),
    );
    let (lo_y, hi_y) = (
        (a[1].min(b[1]).floor() as i64).saturating_sub(1),
        (a[1].max(b[1]).ceil() as i64).saturating_add(1),
    );
    for y in lo_y.max(0)..=hi_y.min(i64::from(img.height()) - 1) {
        for x in lo_x.max(0)..=hi_x.min(i64::from(width) - 1) {
            let p = [x as f64 + 0.5, y as f64 + 0.5];
            // Distance from the segment.
            let t = if len > 0.0 {
                (((p[0] - a[0]) * (b[0] - a[0]) + (p[1] - a[1]) * (b[1] - a[1])) / (len * len))
                    .clamp(0.0, 1.0)
            } else {
                0.0
            };
            let q = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
            let d = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
            let alpha = (1.1 - d).clamp(0.0, 1.0) * opacity;
            if alpha > 0.0 {
                blend(img, x, y, colour, alpha);
            }
        }
    }
}

/// Draws `s` at (x, y) with the bitmap font scaled by `scale`; returns the x after it.
fn text(img: &mut RgbImage, x: u32, y: u32, s: &str, scale: u32, colour: Rgb<u8>) -> u32 {
    let mut cx = x;
    for ch in s.chars() {
        let g = glyph(ch);
        for (row, bits) in g.iter().enumerate() {
            for col in 0..5 {
                if bits & (1 << (4 - col)) != 0 {
                    for sy in 0..scale {
                        for sx in 0..scale {
                            let (px, py) = (cx + col * scale + sx, y + row as u32 * scale + sy);
                            if px < img.width() && py < img.height() {
                                img.put_pixel(px, py, colour);
                            }
                        }
                    }
                }
            }
        }
        cx += 6 * scale;
    }
    cx
}

/// Text with a dark shadow, readable on a photo.
fn label(img: &mut RgbImage, x: u32, y: u32, s: &str, scale: u32) {
    text(img, x + 1, y + 1, s, scale, Rgb([0, 0, 0]));
    text(img, x, y, s, scale, Rgb([255, 255, 255]));
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drawn(img: &RgbImage) -> usize {
        img.pixels().filter(|p| p.0 != [0, 0, 0]).count()
    }

    #[test]
    fn line_draws_inside_and_clips_to_the_image() {
        let mut img = RgbImage::new(20, 10);
        line(&mut img, [2.0, 5.0], [18.0, 5.0], Rgb([255; 3]), 20, 1.0);
        let n = drawn(&img);
        assert!(n >= 16, "{n} pixels");
        // Far outside on every side: clipped, nothing else changes.
        let before = img.clone();
        line(
            &mut img,
            [-1e12, -1e12],
            [-1e12, 1e12],
            Rgb([9; 3]),
            20,
            1.0,
        );
        line(&mut img, [5.0, -1e18], [5.0, -1e17], Rgb([9; 3]), 20, 1.0);
        assert_eq!(img, before);
    }

    #[test]
    fn non_finite_points_draw_nothing() {
        let mut img = RgbImage::new(8, 8);
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            line(&mut img, [bad, 1.0], [4.0, 4.0], Rgb([255; 3]), 8, 1.0);
            line(&mut img, [1.0, 1.0], [4.0, bad], Rgb([255; 3]), 8, 1.0);
            disc(&mut img, [bad, 3.0], 2.0, Rgb([255; 3]), 0);
            ring(&mut img, [3.0, bad], 2.0, Rgb([255; 3]), 0);
        }
        assert_eq!(drawn(&img), 0);
    }
}
