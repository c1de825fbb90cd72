//! The photo with the new expression (the paper's Fig. 15).
//!
//! # Texture
//! The photo is mapped onto the *fitted* mesh: every vertex takes the photo
//! pixel it projects to with the fit's camera (`regen::project_photo`),
//! a triangle the photo saw (facing the camera, not hidden by the face) keeps
//! those coordinates, and `regen::bake` fills the rest of the head from what
//! was seen (mirror side, smooth fill). The edited mesh has the same vertices
//! and triangles, so the texture moves with the surface.
//!
//! # Rendering
//! The edited mesh is drawn at the fitted pose over a window around the face
//! ([`regen::render::Coverage`], 3 × 3 samples per pixel). A sample on
//! triangle t at barycentrics w takes the photo at `Σ_k w_k · p_k`, the
//! original pixels `p_k` of t's vertices, with confidence
//!
//! ```text
//! c_t = seen_t · ramp(a'_t / a_t; 1.8 → 3.5) · ramp(n'_z; 0.05 → 0.25)
//! ```
//!
//! (`a_t`, `a'_t`: t's area in the photo before and after the edit; `n'_z`:
//! how much it faces the camera after it; `seen_t`: the photo saw t and t
//! does not project into the photo's own mouth opening, inner lips 60–67,
//! whose pixels are teeth or the mouth's inside): a triangle the photo never showed,
//! or showed so foreshortened that its pixels would be stretched more than
//! 1.8 × in area, gives way to a fill, never to stretched photo pixels. The
//! photo colour is re-shaded by the change of the Lambert term under a light
//! from the camera, `(0.4 + 0.6 n'·l) / (0.4 + 0.6 n·l)` (clamped to
//! [0.7, 1.3]), so creases and bulges the edit makes show.
//!
//! # Fills
//! - Inside the edited inner lips (landmarks 60–67), and wherever the render
//!   looks through the mesh at its own back faces near the mouth: the mouth
//!   interior, a dark red tied to the face's skin colour (`regen`'s cheek
//!   colour), lighter at the lips and darkening toward the centre and under
//!   the upper lip. The template has no teeth yet, so none are drawn.
//! - Back faces seen through the eye openings: the photo's own eye, moved
//!   with the eye's landmarks (a translation, not a stretch).
//! - Triangles that project into the photo's own mouth opening (the lips'
//!   inner surfaces, which the photo shows as teeth or darkness): the lips'
//!   colour, the median of the photo halfway between outer and inner lip
//!   landmarks.
//! - Anything else the photo did not show: the baked texture.
//!
//! # Compositing
//! The render replaces the photo with weight `m = mask · coverage`: `mask`
//! is the union of the face outlines of the fit and the edit (the jaw, then
//! the brows raised toward the forehead: `regen::mask::FeatheredPolygon::face`,
//! which `regen::bake` uses too),
//! 1 inside and ramping to 0 over 12 % of the inter-ocular distance at the
//! edge, `coverage` the share of a pixel's samples on the mesh. Where `m = 0`
//! the output pixel is the photo's, bit for bit.

use crate::EditError;
use image::{GrayImage, Luma, Rgb, RgbImage};
use nalgebra::{Vector2, Vector3};
use regen::mask::FeatheredPolygon;
use regen::render::Coverage;
use regen::{FaceMesh, Photo};
use serde::Serialize;
use std::path::Path;

/// Samples per pixel side.
const SS: usize = 3;
/// Area stretch at which the photo starts to give way to the fill, and where it is gone.
const STRETCH: (f64, f64) = (1.8, 3.5);
/// Facing (posed unit normal z) over which an edited triangle fades in.
const FACING: (f64, f64) = (0.05, 0.25);
/// The mask's feather, a fraction of the outer inter-ocular distance.
const FEATHER_IOD: f64 = 0.12;

/// The edited photo, its compositing mask, and what was filled.
#[derive(Debug, Clone)]
pub struct PhotoEdit {
    /// The photo with the new expression.
    pub image: RgbImage,
    /// Per pixel (row-major), the weight `m ∈ [0, 1]` of the render; 0:
    /// the photo's pixel, unchanged.
    pub mask: Vec<f32>,
    /// Counts of what the render did.
    pub stats: PhotoStats,
}

impl PhotoEdit {
    /// The mask as an 8-bit image: 0 exactly where the photo is unchanged,
    /// at least 1 wherever the render contributes.
    #[must_use]
    pub fn mask_image(&self) -> GrayImage {
        let (w, h) = self.image.dimensions();
        GrayImage::from_fn(w, h, |x, y| {
            let m = self.mask[(y * w + x) as usize];
            Luma([if m > 0.0 {
                (m * 255.0).ceil().clamp(1.0, 255.0) as u8
            } else {
                0
            }])
        })
    }
}

/// What [`render_edit`] composited, in photo pixels (a pixel counts for a
/// kind when most of its samples were of that kind).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct PhotoStats {
    /// Pixels with a render weight above 0.
    pub changed_pixels: usize,
    /// Pixels filled as the mouth's interior.
    pub mouth_pixels: usize,
    /// Pixels whose surface the photo did not show (or showed too
    /// foreshortened), filled from the baked texture.
    pub unseen_pixels: usize,
    /// Pixels seen through the eye openings, from the photo's eyes.
    pub eye_pixels: usize,
}

fn point(l: &[[f64; 2]], i: usize) -> Vector2<f64> {
    Vector2::new(l[i][0], l[i][1])
}

/// `3t² − 2t³` on `[0, 1]`, clamped.
fn smooth(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// 0 below `lo`, 1 above `hi`, smooth between.
fn ramp(x: f64, lo: f64, hi: f64) -> f64 {
    smooth((x - lo) / (hi - lo))
}

/// Bilinear sample of an sRGB image at pixel coordinates (centre of pixel
/// (0, 0) at (0, 0)), clamped at the border, `wrap_x` repeating in x.
fn sample(img: &RgbImage, x: f64, y: f64, wrap_x: bool) -> [f64; 3] {
    let (w, h) = (i64::from(img.width()), i64::from(img.height()));
    let (fx, fy) = (x.floor(), y.floor());
    let (ax, ay) = (x - fx, y - fy);
    let at = |i: i64, j: i64| {
        let i = if wrap_x {
            i.rem_euclid(w)
        } else {
            i.clamp(0, w - 1)
        };
        img.get_pixel(i as u32, j.clamp(0, h - 1) as u32)
            .0
            .map(f64::from)
    };
    let (i, j) = (fx as i64, fy as i64);
    let (c00, c10, c01, c11) = (at(i, j), at(i + 1, j), at(i, j + 1), at(i + 1, j + 1));
    std::array::from_fn(|k| {
        (1.0 - ay) * ((1.0 - ax) * c00[k] + ax * c10[k]) + ay * ((1.0 - ax) * c01[k] + ax * c11[k])
    })
}

/// Twice the signed area of a screen triangle.
fn area(p: [[f64; 3]; 3]) -> f64 {
    ((p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[1][1] - p[0][1]) * (p[2][0] - p[0][0])).abs()
}

/// The posed unit normal's z of each triangle (toward the camera is positive).
fn facing(mesh: &FaceMesh) -> Vec<f64> {
    let p = mesh.positions();
    mesh.triangles()
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| Vector3::from(p[i as usize]).cast::<f64>());
            (b - a)
                .cross(&(c - a))
                .try_normalize(0.0)
                .map_or(0.0, |n| n.z)
        })
        .collect()
}

/// The mouth: the inner lips' polygon and the colours of its interior.
struct Mouth {
    lips: FeatheredPolygon,
    centre: Vector2<f64>,
    /// Half the opening between the inner lips' midpoints (62, 66), pixels.
    half_open: f64,
    /// Top of the opening (the upper inner lip's midpoint), y.
    top: f64,
    rim: [f64; 3],
    deep: [f64; 3],
}

impl Mouth {
    fn new(l: &[[f64; 2]; dlm::LANDMARK_COUNT], skin: [u8; 3]) -> Self {
        let lips: Vec<Vector2<f64>> = (60..68).map(|i| point(l, i)).collect();
        let centre = lips.iter().sum::<Vector2<f64>>() / 8.0;
        let (upper, lower) = (point(l, 62), point(l, 66));
        let skin = skin.map(f64::from);
        // The interior is redder than the skin by the skin's own tint: a
        // typical skin (g/r ≈ 0.78) gives g/r ≈ 0.47 (the cube), a grey photo stays grey.
        let tint = [0, 1, 2].map(|k| (skin[k] / skin[0].max(1.0)).clamp(0.0, 1.0).powi(3));
        let skin = [0, 1, 2].map(|k| skin[0] * tint[k]);
        Self {
            lips: FeatheredPolygon::new(lips, 1.0),
            centre,
            half_open: ((lower - upper).norm() / 2.0).max(0.5),
            top: upper.y,
            rim: skin.map(|c| c * 0.5),
            deep: skin.map(|c| c * 0.13),
        }
    }

    fn contains(&self, q: Vector2<f64>) -> bool {
        self.lips.inside_distance(q).0
    }

    /// The interior's colour at `q`: the rim colour at the lips, darker
    /// deeper in and under the upper lip.
    fn colour(&self, q: Vector2<f64>) -> [f64; 3] {
        let (inside, d) = self.lips.inside_distance(q);
        let depth = if inside {
            smooth(d / self.half_open)
        } else {
            0.0
        };
        let under_lip = smooth((q.y - self.top) / self.half_open);
        let shade = 0.65 + 0.35 * under_lip;
        std::array::from_fn(|k| (self.rim[k] + (self.deep[k] - self.rim[k]) * depth) * shade)
    }
}

/// The lips' colour in the photo: the median of the points halfway between
/// the outer (49–51, 55–57) and inner (61–63, 65–67) lip landmarks.
fn lip_colour(img: &RgbImage, l: &[[f64; 2]; dlm::LANDMARK_COUNT]) -> [f64; 3] {
    let pairs = [(50, 61), (51, 62), (52, 63), (58, 65), (57, 66), (56, 67)];
    let samples: Vec<[f64; 3]> = pairs
        .iter()
        .map(|&(a, b)| {
            let m = (point(l, a) + point(l, b)) / 2.0;
            sample(img, m.x, m.y, false)
        })
        .collect();
    std::array::from_fn(|k| {
        let mut v: Vec<f64> = samples.iter().map(|s| s[k]).collect();
        v.sort_by(f64::total_cmp);
        (v[2] + v[3]) / 2.0
    })
}

/// Re-renders `photo` (the photo `original` was fitted to) with the mesh
/// `edited` (the same face with other expression weights, regenerated from
/// the same camera): see the module docs.
///
/// # Errors
/// [`EditError::Regen`] when a mesh has no camera or the photo cannot be
/// baked; [`EditError::PhotoMismatch`] when the face lies outside the photo.
pub fn render_edit(
    original: &FaceMesh,
    edited: &FaceMesh,
    photo: &Photo,
    photo_path: &Path,
) -> Result<PhotoEdit, EditError> {
    let regen_error = |source| EditError::Regen {
        path: photo_path.to_path_buf(),
        source,
    };
    let no_camera = || regen_error(regen::RegenError::NoCamera("re-rendering a photo"));
    let orig_px = original.projected_vertices().ok_or_else(no_camera)?;
    let edit_px = edited.projected_vertices().ok_or_else(no_camera)?;
    let lo = original.projected_landmarks().ok_or_else(no_camera)?;
    let le = edited.projected_landmarks().ok_or_else(no_camera)?;
    if orig_px.len() != edit_px.len() || original.triangles() != edited.triangles() {
        return Err(regen_error(regen::RegenError::InvalidFit(
            "the edited mesh is not the fitted mesh's topology".to_owned(),
        )));
    }
    let projection = regen::project_photo(original, photo).map_err(regen_error)?;
    let baked = regen::bake::bake_mesh(original, photo).map_err(regen_error)?;
    let (pw, ph) = (photo.width() as usize, photo.height() as usize);
    let img = photo.image();

    let iod = (point(&le, 45) - point(&le, 36)).norm();
    let feather = FEATHER_IOD * iod;
    let outlines = [
        FeatheredPolygon::face(&lo, feather),
        FeatheredPolygon::face(&le, feather),
    ];
    let [a, b] = [outlines[0].bounds(), outlines[1].bounds()];
    let x0 = a[0].min(b[0]).floor().max(0.0) as usize;
    let y0 = a[1].min(b[1]).floor().max(0.0) as usize;
    let x1 = (a[2].max(b[2]).ceil() + 1.0).min(pw as f64);
    let y1 = (a[3].max(b[3]).ceil() + 1.0).min(ph as f64);
    if !(x1 > x0 as f64 && y1 > y0 as f64) {
        return Err(EditError::PhotoMismatch {
            path: photo_path.to_path_buf(),
            width: photo.width(),
            height: photo.height(),
        });
    }
    let (x1, y1) = (x1 as usize, y1 as usize);
    let (ww, wh) = (x1 - x0, y1 - y0);
    let s = SS as f64;
    let screen: Vec<[f64; 3]> = edit_px
        .iter()
        .map(|p| {
            [
                (p[0] + 0.5 - x0 as f64) * s,
                (p[1] + 0.5 - y0 as f64) * s,
                p[2],
            ]
        })
        .collect();
    let coverage = Coverage::render(ww * SS, wh * SS, &screen, edited.triangles());

    // Per triangle: the photo's confidence (module docs) and whether it faces us.
    let facing_e = facing(edited);
    let tri_px = |px: &[[f64; 3]], t: &[u32; 3]| t.map(|i| px[i as usize]);
    // The photo's own mouth opening shows teeth or the mouth's inside, never
    // the surface of a triangle that projects into it.
    // Those triangles are the lips' inner surfaces: they take the lips' colour.
    let open_mouth = Mouth::new(&lo, projection.skin());
    let inner_lip: Vec<bool> = edited
        .triangles()
        .iter()
        .map(|t| {
            let centre = tri_px(&orig_px, t)
                .iter()
                .fold(Vector2::zeros(), |c, p| c + Vector2::new(p[0], p[1]) / 3.0);
            open_mouth.contains(centre)
        })
        .collect();
    let lips = lip_colour(img, &lo);
    let confidence: Vec<f64> = edited
        .triangles()
        .iter()
        .enumerate()
        .map(|(k, t)| {
            if !projection.textured()[k] || inner_lip[k] {
                return 0.0;
            }
            let before = area(tri_px(&orig_px, t));
            let after = area(tri_px(&edit_px, t));
            let stretch = if before > 0.0 {
                after / before
            } else {
                f64::INFINITY
            };
            (1.0 - ramp(stretch, STRETCH.0, STRETCH.1)) * ramp(facing_e[k], FACING.0, FACING.1)
        })
        .collect();

    let mouth = Mouth::new(&le, projection.skin());
    let eyes = [(36..42), (42..48)].map(|r| {
        let n = r.len() as f64;
        let c_o = r.clone().map(|i| point(&lo, i)).sum::<Vector2<f64>>() / n;
        let c_e = r.map(|i| point(&le, i)).sum::<Vector2<f64>>() / n;
        (c_e, c_e - c_o)
    });
    let light = Vector3::new(0.0, 0.35, 1.0).normalize();
    let lambert =
        |n: Vector3<f64>| 0.4 + 0.6 * n.try_normalize(0.0).map_or(0.0, |n| n.dot(&light).max(0.0));
    let (no, ne) = (original.normals(), edited.normals());
    let uvs = baked.layout.uvs();
    let (bw, bh) = (
        f64::from(baked.image.width()),
        f64::from(baked.image.height()),
    );

    let mut out = img.clone();
    let mut mask = vec![0.0f32; pw * ph];
    let mut stats = PhotoStats::default();
    #[derive(Clone, Copy, PartialEq)]
    enum Kind {
        Photo,
        Mouth,
        Unseen,
        Eye,
    }
    for y in y0..y1 {
        for x in x0..x1 {
            let q = Vector2::new(x as f64, y as f64);
            let w_mask = outlines[0].weight(q).max(outlines[1].weight(q));
            if w_mask <= 0.0 {
                continue;
            }
            // The fills' and the openings' colours, summed; the photo's part
            // as its weight Σ c·shade, the weighted source point and the
            // per-sample colours (used when the sources are far apart).
            let mut acc = [0.0f64; 3];
            let mut photo_weight = 0.0;
            let mut photo_src = [0.0f64; 2];
            let mut photo_acc = [0.0f64; 3];
            let mut spread = [
                f64::INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NEG_INFINITY,
            ];
            let mut hits = 0usize;
            let mut kinds = [0usize; 4];
            for sy in 0..SS {
                for sx in 0..SS {
                    let (a, b) = ((x - x0) * SS + sx, (y - y0) * SS + sy);
                    let Some(hit) = coverage.hit(a, b) else {
                        continue;
                    };
                    let p = Vector2::new(
                        x0 as f64 + (a as f64 + 0.5) / s - 0.5,
                        y0 as f64 + (b as f64 + 0.5) / s - 0.5,
                    );
                    let t = hit.triangle as usize;
                    let tri = edited.triangles()[t];
                    let w = hit.barycentrics;
                    let (colour, kind) = if facing_e[t] > 0.0 {
                        let mix = |v: &[[f32; 3]]| -> Vector3<f64> {
                            (0..3)
                                .map(|k| Vector3::from(v[tri[k] as usize]).cast::<f64>() * w[k])
                                .sum()
                        };
                        let shade = (lambert(mix(ne)) / lambert(mix(no))).clamp(0.7, 1.3);
                        let c = confidence[t];
                        let src = (0..3).fold([0.0; 2], |acc, k| {
                            let o = orig_px[tri[k] as usize];
                            [acc[0] + w[k] * o[0], acc[1] + w[k] * o[1]]
                        });
                        let from_photo = sample(img, src[0], src[1], false);
                        let (fill, fill_kind) = if mouth.contains(p) {
                            (mouth.colour(p), Kind::Mouth)
                        } else if inner_lip[t] {
                            (lips.map(|v| v * shade), Kind::Unseen)
                        } else {
                            let lt = baked.layout.triangles()[t];
                            let uv = (0..3).fold([0.0; 2], |acc, k| {
                                let u = uvs[lt[k] as usize];
                                [
                                    acc[0] + w[k] * f64::from(u[0]),
                                    acc[1] + w[k] * f64::from(u[1]),
                                ]
                            });
                            let texel =
                                sample(&baked.image, uv[0] * bw - 0.5, uv[1] * bh - 0.5, true);
                            (texel.map(|v| v * shade), Kind::Unseen)
                        };
                        let cs = c * shade;
                        if cs > 0.0 {
                            photo_weight += cs;
                            photo_src = [photo_src[0] + cs * src[0], photo_src[1] + cs * src[1]];
                            spread = [
                                spread[0].min(src[0]),
                                spread[1].min(src[1]),
                                spread[2].max(src[0]),
                                spread[3].max(src[1]),
                            ];
                            for k in 0..3 {
                                photo_acc[k] += cs * from_photo[k];
                            }
                        }
                        let colour: [f64; 3] = std::array::from_fn(|k| (1.0 - c) * fill[k]);
                        (colour, if c >= 0.5 { Kind::Photo } else { fill_kind })
                    } else {
                        // Looking through the mesh at its own back: an opening.
                        let to_mouth = (p - mouth.centre).norm();
                        let eye = eyes
                            .iter()
                            .min_by(|a, b| (p - a.0).norm().total_cmp(&(p - b.0).norm()))
                            .filter(|e| (p - e.0).norm() < to_mouth && !mouth.contains(p));
                        match eye {
                            Some((_, shift)) => {
                                let src = p - shift;
                                (sample(img, src.x, src.y, false), Kind::Eye)
                            }
                            None => (mouth.colour(p), Kind::Mouth),
                        }
                    };
                    for k in 0..3 {
                        acc[k] += colour[k];
                    }
                    hits += 1;
                    kinds[kind as usize] += 1;
                }
            }
            if hits == 0 {
                continue;
            }
            let m = w_mask * hits as f64 / (SS * SS) as f64;
            let k = y * pw + x;
            mask[k] = m as f32;
            // One bilinear sample at the mean source point, unless the
            // samples came from places over a pixel apart (an edge between
            // parts that moved apart): no blur beyond the photo's own.
            if photo_weight > 0.0 && (spread[2] - spread[0]).max(spread[3] - spread[1]) <= 1.0 {
                let c = sample(
                    img,
                    photo_src[0] / photo_weight,
                    photo_src[1] / photo_weight,
                    false,
                );
                photo_acc = c.map(|v| v * photo_weight);
            }
            let render: [f64; 3] = std::array::from_fn(|k| (acc[k] + photo_acc[k]) / hits as f64);
            let old = img.get_pixel(x as u32, y as u32).0;
            out.put_pixel(
                x as u32,
                y as u32,
                Rgb(std::array::from_fn(|c| {
                    (f64::from(old[c]) * (1.0 - m) + render[c] * m)
                        .round()
                        .clamp(0.0, 255.0) as u8
                })),
            );
            stats.changed_pixels += 1;
            let top = (0..4).max_by_key(|&i| kinds[i]).unwrap_or(0);
            match top {
                1 => stats.mouth_pixels += 1,
                2 => stats.unseen_pixels += 1,
                3 => stats.eye_pixels += 1,
                _ => {}
            }
        }
    }
    Ok(PhotoEdit {
        image: out,
        mask,
        stats,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_outline_weight_is_zero_outside_one_inside_and_smooth_between() {
        let square = vec![
            Vector2::new(0.0, 0.0),
            Vector2::new(100.0, 0.0),
            Vector2::new(100.0, 100.0),
            Vector2::new(0.0, 100.0),
        ];
        let o = FeatheredPolygon::new(square, 10.0);
        assert_eq!(o.weight(Vector2::new(-1.0, 50.0)), 0.0);
        assert_eq!(o.weight(Vector2::new(50.0, 50.0)), 1.0);
        let edge = o.weight(Vector2::new(5.0, 50.0));
        assert!(edge > 0.0 && edge < 1.0, "{edge}");
        assert!(o.weight(Vector2::new(2.0, 50.0)) < edge);
    }

    #[test]
    fn the_mouth_is_darker_inside_than_at_the_lips() {
        let mut l = [[0.0; 2]; dlm::LANDMARK_COUNT];
        // An open mouth: inner lips 60–67 around (50, 50), 20 wide, 10 open.
        let ring = [
            [40.0, 50.0],
            [45.0, 46.0],
            [50.0, 45.0],
            [55.0, 46.0],
            [60.0, 50.0],
            [55.0, 54.0],
            [50.0, 55.0],
            [45.0, 54.0],
        ];
        l[60..68].copy_from_slice(&ring);
        let m = Mouth::new(&l, [200, 150, 130]);
        assert!(m.contains(Vector2::new(50.0, 50.0)));
        assert!(!m.contains(Vector2::new(50.0, 40.0)));
        let centre = m.colour(Vector2::new(50.0, 50.5));
        let rim = m.colour(Vector2::new(41.0, 50.0));
        assert!(centre.iter().sum::<f64>() < rim.iter().sum::<f64>());
        // Reddish, and much darker than the skin.
        assert!(rim[0] > rim[1] && rim.iter().sum::<f64>() < 0.6 * 480.0);
    }
}
