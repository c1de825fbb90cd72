//! Baking the photo into a texture of the face's own layout.
//!
//! Texture coordinates that are photo pixels (what [`crate::project_photo`]
//! gives) can only colour what the photo saw: the side turned away, the
//! skull and the neck have no photo pixels of their own. A baked texture lives
//! in a layout of the head itself, so every triangle has texels, and those the
//! photo did not see are filled from what it did see.
//!
//! # The layout
//! [`UvLayout::cylindrical`] unrolls the head around its vertical axis: for a
//! head-frame vertex `(x, y, z)` (+y up, +z out of the face)
//!
//! ```text
//! u = ½ + atan2(x, z) / 2π,      v = (y_max − y) / (y_max − y_min)
//! ```
//!
//! so the face is the middle of the texture, the seam is at the back of the
//! head, and the head's left/right mirror `x → −x` is `u → 1 − u`. Triangles
//! that straddle the seam get copies of their vertices with `u + 1`, appended
//! after the original vertices (which keep their indices, so landmark vertex
//! indices and morph targets stay valid); the sampler repeats in u.
//!
//! # Baking
//! Every texel of every triangle is mapped through its barycentrics to the
//! posed surface and on into the photo. It takes the photo's colour with a
//! confidence `c ∈ [0, 1]`, the product of
//! - visibility: inside the photo, not behind the face (z-buffer), facing the
//!   camera (the posed normal's z, ramped from [`crate::photo::MIN_FACING`]);
//! - the face mask: inside the outline of the fitted landmarks (jaw, then the
//!   brows raised to the forehead), feathered at its edge, so that background
//!   and hair are not painted on the head;
//! - the skin test ([`SkinModel`]): away from the eyes, brows, nose and mouth
//!   (where the colours are not skin's but belong to the face), a texel whose
//!   photo colour is far from the skin colour of the cheeks, nose and chin
//!   (hair over the forehead, an occluder, background inside the outline)
//!   loses its confidence, so the fill replaces it. Features are darker than
//!   skin but for the eyes' whites: a colour brighter than the skin is exempt
//!   only inside the eye contours (near a brow or the lips it is the sky, a
//!   camera held to the face, or teeth, which are a part of their own).
//!
//! Where the photo shows the surface but the mask or the skin test refuse
//! it, the confidence of the texels around fades in over [`EDGE_RAMP`]
//! texels (a chamfer distance in the texture), so the photo runs into the
//! fill without a step.
//!
//! The rest of each texel's colour comes from its mirror texel (`1 − u`) as
//! far as that one was seen, then from a smooth fill of the seen skin
//! (pull–push over a pyramid: every hole takes the average of the nearest
//! seen colours, with no hard edge; the features' texels are left out, so
//! dark eyes, brows and lips do not darken the skull). A texel seen much more
//! obliquely than its mirror also gives way to it ([`MIRROR_FACING`]): on a
//! turned face the far cheek, which the photo shows edge-on or not at all
//! (an occluder, background between the nose and the outline), takes the
//! near cheek (or, where the near side was not taken either, the fill: a
//! glove or a camera in front of the far brow, hair over the near one, do
//! not reach the texture). One seen only a little more obliquely gives way when its
//! colour disagrees with the mirror's ([`MIRROR_DISAGREE`]): an occluder in
//! front of the far brow that passed the skin test, dark as a brow (a
//! glove) or grey as skin (a camera), does not reach the texture.

use crate::mask::FeatheredPolygon;
use crate::mesh::{ImageFromModel, project_with};
use crate::raster::{DepthBuffer, rasterize};
use crate::{FaceMesh, Photo, RegenError};
use dlm::LANDMARK_COUNT;
use image::{ImageFormat, Rgb, RgbImage};
use nalgebra::{Matrix3, Vector2, Vector3};
use std::f64::consts::PI;

/// Width of baked textures, texels (u covers the full turn).
pub const BAKE_WIDTH: u32 = 1024;
/// Height of baked textures, texels.
pub const BAKE_HEIGHT: u32 = 512;

/// A texture layout of a mesh: per-vertex texture coordinates, with seam
/// vertices duplicated (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct UvLayout {
    uvs: Vec<[f32; 2]>,
    duplicates: Vec<u32>,
    triangles: Vec<[u32; 3]>,
}

impl UvLayout {
    /// The cylindrical layout of a head-frame mesh (module docs).
    ///
    /// # Panics
    /// When a triangle indexes past `positions`.
    #[must_use]
    pub fn cylindrical(positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> Self {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for p in positions {
            lo = lo.min(f64::from(p[1]));
            hi = hi.max(f64::from(p[1]));
        }
        let height = (hi - lo).max(f64::MIN_POSITIVE);
        let mut uvs: Vec<[f32; 2]> = positions
            .iter()
            .map(|p| {
                let (x, y, z) = (f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
                let u = 0.5 + x.atan2(z) / (2.0 * PI);
                [u as f32, ((hi - y) / height) as f32]
            })
            .collect();
        let n = positions.len();
        let mut duplicates = Vec::new();
        // Original vertex → its u + 1 copy, made on first need.
        let mut copy_of = vec![u32::MAX; n];
        let triangles = triangles
            .iter()
            .map(|t| {
                let u = t.map(|i| uvs[i as usize][0]);
                let (umin, umax) = (u[0].min(u[1]).min(u[2]), u[0].max(u[1]).max(u[2]));
                if umax - umin <= 0.5 {
                    return *t;
                }
                t.map(|i| {
                    if uvs[i as usize][0] >= 0.5 {
                        return i;
                    }
                    if copy_of[i as usize] == u32::MAX {
                        copy_of[i as usize] = (n + duplicates.len()) as u32;
                        duplicates.push(i);
                        let [u, v] = uvs[i as usize];
                        uvs.push([u + 1.0, v]);
                    }
                    copy_of[i as usize]
                })
            })
            .collect();
        Self {
            uvs,
            duplicates,
            triangles,
        }
    }

    /// Texture coordinates, one per vertex of the laid-out mesh (the original
    /// vertices, then the seam copies).
    #[must_use]
    pub fn uvs(&self) -> &[[f32; 2]] {
        &self.uvs
    }

    /// For each appended seam copy, the original vertex it copies.
    #[must_use]
    pub fn duplicates(&self) -> &[u32] {
        &self.duplicates
    }

    /// The triangles, indexing the laid-out vertices.
    #[must_use]
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// A per-vertex attribute of the original mesh extended to the laid-out
    /// vertices (the seam copies repeat their originals).
    ///
    /// # Panics
    /// When `values` is shorter than the original vertex count.
    #[must_use]
    pub fn extend<T: Copy>(&self, values: &[T]) -> Vec<T> {
        let n = self.uvs.len() - self.duplicates.len();
        values[..n]
            .iter()
            .copied()
            .chain(self.duplicates.iter().map(|&i| values[i as usize]))
            .collect()
    }
}

/// What [`bake`] reads: the posed mesh of a fit and its photo.
#[derive(Debug, Clone, Copy)]
pub struct BakeInput<'a> {
    /// Posed vertex positions (camera frame, glTF axes), the original vertices.
    pub positions: &'a [[f32; 3]],
    /// Their unit normals.
    pub normals: &'a [[f32; 3]],
    /// The layout of the same mesh.
    pub layout: &'a UvLayout,
    /// The camera: posed vertex → photo pixel (its orthographic part) …
    pub image_from_model: &'a ImageFromModel,
    /// … and its perspective part, when the fit has one ([`crate::project_with`]).
    pub perspective: Option<&'a model::Perspective>,
    /// The fitted landmarks in the photo, pixels (they outline the face mask).
    pub landmarks: &'a [[f64; 2]; LANDMARK_COUNT],
    /// The photo.
    pub photo: &'a RgbImage,
}

/// The baked texture ([`BAKE_WIDTH`] × [`BAKE_HEIGHT`]), see the module docs.
#[must_use]
pub fn bake(input: &BakeInput<'_>) -> RgbImage {
    let (tw, th) = (BAKE_WIDTH as usize, BAKE_HEIGHT as usize);
    let (pw, ph) = (input.photo.width() as f64, input.photo.height() as f64);
    let pixels: Vec<[f64; 3]> = input
        .positions
        .iter()
        .map(|p| {
            let q = p.map(f64::from);
            let [x, y] = project_with(input.image_from_model, input.perspective, q);
            [x, y, q[2]]
        })
        .collect();
    let pixels = input.layout.extend(&pixels);
    let normals = input.layout.extend(input.normals);

    // The z-buffer at most 512 pixels on a side over the photo.
    let g = (512.0 / pw.max(ph)).min(1.0);
    let (gw, gh) = ((pw * g).ceil() as usize, (ph * g).ceil() as usize);
    let screen: Vec<[f64; 3]> = pixels
        .iter()
        .map(|p| [(p[0] + 0.5) * g, (p[1] + 0.5) * g, p[2]])
        .collect();
    let depth = DepthBuffer::render(gw, gh, &screen, input.layout.triangles());
    let scale = input.image_from_model[0][0].abs().max(f64::MIN_POSITIVE);
    let tolerance = (face_depth(input.positions) * 0.01).max(3.0 / (g * scale));
    let mask = face_mask(input.landmarks);
    let skin = SkinModel::new(input.photo, input.landmarks);
    let features = Features::new(input.landmarks);

    // Photo colour, confidence, facing (the largest posed normal z there,
    // taken or not, at least 0) and skin weight per texel.
    let mut colour = vec![[0.0f64; 3]; tw * th];
    let mut weight = vec![0.0f64; tw * th];
    let mut facing_of = vec![0.0f64; tw * th];
    let mut skin_weight = vec![0.0f64; tw * th];
    let mut shown = vec![false; tw * th];
    for t in input.layout.triangles() {
        let uv = t.map(|i| input.layout.uvs()[i as usize]);
        // Texture space, texel centres at (i + ½, j + ½); copies past u = 1 wrap.
        for shift in [0.0, -1.0] {
            let tri = uv.map(|[u, v]| {
                [
                    (f64::from(u) + shift) * tw as f64,
                    f64::from(v) * th as f64,
                    0.0,
                ]
            });
            rasterize(tw, th, tri, |x, y, _, w| {
                let p: [f64; 3] = [0, 1, 2].map(|k| {
                    w[0] * pixels[t[0] as usize][k]
                        + w[1] * pixels[t[1] as usize][k]
                        + w[2] * pixels[t[2] as usize][k]
                });
                let facing = w[0] * f64::from(normals[t[0] as usize][2])
                    + w[1] * f64::from(normals[t[1] as usize][2])
                    + w[2] * f64::from(normals[t[2] as usize][2]);
                let [visible, inside] = confidence(p, facing, pw, ph, &depth, g, tolerance, &mask);
                let mut c = visible * inside;
                let k = y * tw + x;
                shown[k] |= visible > 0.5;
                facing_of[k] = facing_of[k].max(facing);
                if c > weight[k] {
                    let rgb = sample(input.photo, p[0], p[1]);
                    let test = 1.0 - features.weight(p[0], p[1], skin.brighter(rgb));
                    c *= 1.0 - test * (1.0 - skin.likelihood(rgb));
                    if c > weight[k] {
                        weight[k] = c;
                        colour[k] = rgb;
                        skin_weight[k] = c * test;
                    }
                }
            });
        }
    }

    // Texels near the edge of what was taken fade out over EDGE_RAMP texels,
    // so that photo and fill meet without a step. The edges are where the
    // photo shows the surface but the mask or the skin test refuse it; what
    // the photo does not show (turned away, hidden: the eye sockets, the
    // inside of the lips) already fades with its facing.
    let unseen: Vec<bool> = shown
        .iter()
        .zip(&weight)
        .map(|(&s, &w)| s && w < 0.5)
        .collect();
    let near = edge_distance(&unseen, tw, th);
    for (k, w) in weight.iter_mut().enumerate() {
        let ramp = smooth((near[k] / EDGE_RAMP).min(1.0));
        *w *= ramp;
        skin_weight[k] *= ramp;
    }
    // How much each texel is turned away compared with its mirror
    // (MIRROR_FACING): it gives way to the mirror as far as that was taken,
    // to the fill for the rest.
    let turned: Vec<f64> = (0..tw * th)
        .map(|k| {
            let m = (k / tw) * tw + (tw - 1 - k % tw);
            ramp(facing_of[m] - facing_of[k], MIRROR_FACING)
        })
        .collect();
    // The fill is made of skin only: the colours of eyes, brows and lips
    // (which the skin test passes as features) would darken the skull, and
    // a turned texel's would bring what it gives way to back.
    for (s, t) in skin_weight.iter_mut().zip(&turned) {
        *s *= 1.0 - t;
    }
    let fill = pull_push(&colour, &skin_weight, tw, th);
    let mut out = RgbImage::new(BAKE_WIDTH, BAKE_HEIGHT);
    for y in 0..th {
        for x in 0..tw {
            let k = y * tw + x;
            let m = y * tw + (tw - 1 - x);
            // A texel seen more obliquely than its mirror gives way to it
            // (to the fill where the mirror was not taken), and already
            // when a little more obliquely if their colours disagree (an
            // occluder that passed the skin test, dark as a brow or grey
            // as skin, in front of the far side).
            let lead = facing_of[m] - facing_of[k];
            let disagree = skin.disagreement(colour[k], colour[m]);
            let give = weight[m] * ramp(lead, MIRROR_DISAGREE) * disagree;
            let own = weight[k] * (1.0 - give.max(turned[k]));
            let (w, wm) = (own, weight[m] * (1.0 - own));
            let rest = 1.0 - w - wm;
            let c: [f64; 3] =
                [0, 1, 2].map(|a| w * colour[k][a] + wm * colour[m][a] + rest * fill[k][a]);
            out.put_pixel(
                x as u32,
                y as u32,
                Rgb(c.map(|v| v.round().clamp(0.0, 255.0) as u8)),
            );
        }
    }
    out
}

/// Taken texels fade in over this many texels from the edge of what the
/// mask and the skin test refused (about 7 % of the face's width in the
/// texture).
pub const EDGE_RAMP: f64 = 24.0;

/// A texel gives way to its mirror (where that was not taken, to the fill)
/// when the mirror faces the camera more: from when the mirror's posed normal z is larger by the first value, fully
/// from the second (small differences keep the texel's own colour: a face is
/// not so symmetric that its mirror image could stand in for it).
pub const MIRROR_FACING: [f64; 2] = [0.05, 0.25];

/// A texel whose colour disagrees with its mirror's (their distance in the
/// skin's spreads beyond [`SkinModel::NEAR`], fully at [`SkinModel::FAR`])
/// gives way to it sooner: from when the mirror's posed normal z is larger
/// by the first value, fully from the second. A frontal face (facings
/// symmetric) keeps its own texels, asymmetric as they may be.
pub const MIRROR_DISAGREE: [f64; 2] = [0.05, 0.10];

/// Per texel of a `w × h` grid, its distance in texels to the nearest
/// `unseen` texel (two-pass chamfer, steps 1 and √2; beyond the border
/// nothing is unseen).
fn edge_distance(unseen: &[bool], w: usize, h: usize) -> Vec<f64> {
    const DIAGONAL: f64 = std::f64::consts::SQRT_2;
    let mut d: Vec<f64> = unseen
        .iter()
        .map(|&u| if u { 0.0 } else { f64::INFINITY })
        .collect();
    let at = |d: &[f64], x: isize, y: isize| {
        if x < 0 || y < 0 || x >= w as isize || y >= h as isize {
            f64::INFINITY
        } else {
            d[y as usize * w + x as usize]
        }
    };
    for y in 0..h as isize {
        for x in 0..w as isize {
            let k = y as usize * w + x as usize;
            let v = d[k]
                .min(at(&d, x - 1, y) + 1.0)
                .min(at(&d, x, y - 1) + 1.0)
                .min(at(&d, x - 1, y - 1) + DIAGONAL)
                .min(at(&d, x + 1, y - 1) + DIAGONAL);
            d[k] = v;
        }
    }
    for y in (0..h as isize).rev() {
        for x in (0..w as isize).rev() {
            let k = y as usize * w + x as usize;
            let v = d[k]
                .min(at(&d, x + 1, y) + 1.0)
                .min(at(&d, x, y + 1) + 1.0)
                .min(at(&d, x + 1, y + 1) + DIAGONAL)
                .min(at(&d, x - 1, y + 1) + DIAGONAL);
            d[k] = v;
        }
    }
    d
}

/// A mesh's photo baked into its cylindrical layout: what the glb and OBJ
/// writers embed ([`bake_mesh`]).
#[derive(Debug, Clone)]
pub struct BakedTexture {
    /// The layout of the head-frame mesh (original vertices, then seam copies).
    pub layout: UvLayout,
    /// The texture ([`BAKE_WIDTH`] × [`BAKE_HEIGHT`], sRGB).
    pub image: RgbImage,
    /// The texture as PNG.
    pub png: Vec<u8>,
    /// What skin parts such as the neck cap are painted with (sRGB): the
    /// texture's mean colour where they meet the face (their vertices that
    /// repeat face vertices: the neck cap's rim), so that no edge shows
    /// there; the photo's skin colour (the centre of its [`SkinModel`]) for
    /// a mesh without such parts.
    pub skin: [u8; 3],
}

impl BakedTexture {
    /// Checks that the texture's layout is of `mesh` (its vertex and triangle
    /// counts), as [`bake_mesh`] of it (or of a mesh with the same vertices
    /// and triangles) makes it: a writer given a texture baked beforehand
    /// lays the mesh out with it.
    ///
    /// # Errors
    /// [`RegenError::TextureMismatch`] naming the counts that differ.
    pub fn check(&self, mesh: &FaceMesh) -> Result<(), RegenError> {
        let original = self.layout.uvs().len() - self.layout.duplicates().len();
        let (n, t) = (mesh.positions().len(), mesh.triangles().len());
        if original != n || self.layout.triangles().len() != t {
            return Err(RegenError::TextureMismatch(format!(
                "laid out for {original} vertices and {} triangles, the mesh has {n} and {t}",
                self.layout.triangles().len()
            )));
        }
        Ok(())
    }
}

/// The head-frame vertices of a mesh: `R_headᵀ · p` for a posed mesh, the
/// positions themselves for one without a pose.
#[must_use]
pub fn head_frame(mesh: &FaceMesh) -> Vec<[f32; 3]> {
    match mesh.pose() {
        Some(r) => {
            let rt: Matrix3<f64> = r.matrix().transpose();
            mesh.positions()
                .iter()
                .map(|p| (rt * Vector3::from(*p).cast::<f64>()).cast::<f32>().into())
                .collect()
        }
        None => mesh.positions().to_vec(),
    }
}

/// Bakes `photo` onto a regenerated mesh: the cylindrical layout of its
/// head-frame vertices ([`UvLayout::cylindrical`]) and [`bake`] of the posed
/// mesh, the fitted landmarks outlining the face mask.
///
/// # Errors
/// [`RegenError::NoCamera`] when the mesh was not regenerated from a fit;
/// [`RegenError::Photo`] when the texture cannot be encoded as PNG.
pub fn bake_mesh(mesh: &FaceMesh, photo: &Photo) -> Result<BakedTexture, RegenError> {
    const WHAT: &str = "baking a photo";
    let m = mesh.image_from_model().ok_or(RegenError::NoCamera(WHAT))?;
    let landmarks = mesh
        .projected_landmarks()
        .ok_or(RegenError::NoCamera(WHAT))?;
    let layout = UvLayout::cylindrical(&head_frame(mesh), mesh.triangles());
    let image = bake(&BakeInput {
        positions: mesh.positions(),
        normals: mesh.normals(),
        layout: &layout,
        image_from_model: m,
        perspective: mesh.perspective(),
        landmarks: &landmarks,
        photo: photo.image(),
    });
    let skin = seam_colour(mesh, &layout, &image)
        .unwrap_or_else(|| SkinModel::new(photo.image(), &landmarks).rgb());
    let mut png = Vec::new();
    image
        .write_to(&mut std::io::Cursor::new(&mut png), ImageFormat::Png)
        .map_err(|e| RegenError::Photo {
            path: "<baked texture>".into(),
            reason: e.to_string(),
        })?;
    Ok(BakedTexture {
        layout,
        image,
        png,
        skin,
    })
}

/// The mean texture colour at the face vertices that skin parts repeat
/// (within 1 µm); `None` when no skin part touches the face.
fn seam_colour(mesh: &FaceMesh, layout: &UvLayout, texture: &RgbImage) -> Option<[u8; 3]> {
    let face = mesh.positions();
    let (tw, th) = (texture.width(), texture.height());
    let mut sum = [0.0f64; 3];
    let mut n = 0usize;
    for part in mesh.parts() {
        if part.material() != model::PartMaterial::Skin {
            continue;
        }
        for q in part.positions() {
            let q = Vector3::from(*q);
            let Some(i) = face
                .iter()
                .position(|p| (Vector3::from(*p) - q).norm_squared() < 1e-12)
            else {
                continue;
            };
            let [u, v] = layout.uvs()[i];
            let x = ((f64::from(u).rem_euclid(1.0) * f64::from(tw)) as u32).min(tw - 1);
            let y = ((f64::from(v) * f64::from(th)) as u32).min(th - 1);
            for (s, c) in sum.iter_mut().zip(texture.get_pixel(x, y).0) {
                *s += f64::from(c);
            }
            n += 1;
        }
    }
    (n > 0).then(|| sum.map(|s| (s / n as f64).round().clamp(0.0, 255.0) as u8))
}

/// Depth of the mesh along the camera axis (z extent), for the z-buffer tolerance.
fn face_depth(positions: &[[f32; 3]]) -> f64 {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in positions {
        lo = lo.min(f64::from(p[2]));
        hi = hi.max(f64::from(p[2]));
    }
    (hi - lo).max(0.0)
}

/// How well photo point `p` (pixel x, y and depth) shows the surface point
/// facing the camera by `facing` (posed normal z): its visibility (inside
/// the photo, not hidden, facing the camera) and how far inside the face
/// mask it is. The confidence is their product.
#[allow(clippy::too_many_arguments)]
fn confidence(
    p: [f64; 3],
    facing: f64,
    pw: f64,
    ph: f64,
    depth: &DepthBuffer,
    g: f64,
    tolerance: f64,
    mask: &FeatheredPolygon,
) -> [f64; 2] {
    if !(p[0] >= -0.5 && p[1] >= -0.5 && p[0] <= pw - 0.5 && p[1] <= ph - 0.5) {
        return [0.0; 2];
    }
    let min = crate::photo::MIN_FACING;
    let face = ((facing - min) / (2.0 * min)).clamp(0.0, 1.0);
    if face == 0.0 || !depth.visible([(p[0] + 0.5) * g, (p[1] + 0.5) * g, p[2]], tolerance) {
        return [0.0; 2];
    }
    [smooth(face), mask.weight(Vector2::new(p[0], p[1]))]
}

/// 0 up to `a`, smoothly up to 1 at `b`.
fn ramp(t: f64, [a, b]: [f64; 2]) -> f64 {
    smooth(((t - a) / (b - a)).clamp(0.0, 1.0))
}

/// Smoothstep on [0, 1].
fn smooth(t: f64) -> f64 {
    t * t * (3.0 - 2.0 * t)
}

/// Bilinear sample of the photo at pixel coordinates (pixel centres at integers).
fn sample(photo: &RgbImage, x: f64, y: f64) -> [f64; 3] {
    let (w, h) = (photo.width() as i64, photo.height() as i64);
    let (fx, fy) = (x.floor(), y.floor());
    let (ax, ay) = (x - fx, y - fy);
    let at = |i: i64, j: i64| {
        let p = photo.get_pixel(i.clamp(0, w - 1) as u32, j.clamp(0, h - 1) as u32);
        p.0.map(f64::from)
    };
    let (i, j) = (fx as i64, fy as i64);
    let (c00, c10, c01, c11) = (at(i, j), at(i + 1, j), at(i, j + 1), at(i + 1, j + 1));
    [0, 1, 2].map(|k| {
        (1.0 - ay) * ((1.0 - ax) * c00[k] + ax * c10[k]) + ay * ((1.0 - ax) * c01[k] + ax * c11[k])
    })
}

/// The face region of the photo ([`FeatheredPolygon::face`]), feathered
/// over [`FACE_FEATHER`] of the outer inter-ocular distance.
fn face_mask(landmarks: &[[f64; 2]; LANDMARK_COUNT]) -> FeatheredPolygon {
    let iod = (Vector2::from(landmarks[45]) - Vector2::from(landmarks[36])).norm();
    FeatheredPolygon::face(landmarks, iod * FACE_FEATHER)
}

/// The face mask's feather, a fraction of the outer inter-ocular distance.
const FACE_FEATHER: f64 = 0.08;

/// The skin colour of a photo: a robust (median, MAD) model in Y′CbCr of
/// the pixels in small discs on the cheeks (those not turned away), the
/// nose and the chin of the fitted landmarks, so that a minority of them on
/// hair or an occluder does not move it.
///
/// A colour `x` is at distance `d² = Σ_c ((x_c − m_c) / σ_c)²` (per channel
/// median `m_c`, `σ_c = 1.4826 · MAD_c` clamped to [`SkinModel::MIN_SIGMA`],
/// [`SkinModel::MAX_SIGMA`]),
/// and skin with likelihood 1 up to [`SkinModel::NEAR`], falling smoothly to
/// 0 at [`SkinModel::FAR`]. A grey photo has no chroma spread: only its
/// luminance tells skin from hair and background.
#[derive(Debug, Clone, PartialEq)]
pub struct SkinModel {
    centre: [f64; 3],
    sigma: [f64; 3],
}

impl SkinModel {
    /// Below this distance a colour is skin.
    pub const NEAR: f64 = 2.0;
    /// From this distance a colour is not skin.
    pub const FAR: f64 = 3.0;
    /// Floors of the spreads (Y′, Cb, Cr), 8-bit units: lighting moves Y′ more.
    pub const MIN_SIGMA: [f64; 3] = [10.0, 4.0, 4.0];
    /// Caps of the spreads: samples that mix skin with an occluder or
    /// background must not widen the model to accept both.
    pub const MAX_SIGMA: [f64; 3] = [18.0, 10.0, 10.0];
    /// Radius of the sampling discs, in outer inter-ocular distances.
    const DISC: f64 = 0.12;
    /// A cheek narrower than this fraction of the other is not sampled.
    const TURNED: f64 = 0.75;

    /// The model of `photo`'s skin around the fitted `landmarks` (pixels);
    /// [`crate::photo::DEFAULT_SKIN`] with the floors when no disc is in the photo.
    #[must_use]
    pub fn new(photo: &RgbImage, landmarks: &[[f64; 2]; LANDMARK_COUNT]) -> Self {
        let p = |i: usize| Vector2::new(landmarks[i][0], landmarks[i][1]);
        let mid = |a: usize, b: usize| (p(a) + p(b)) * 0.5;
        // A cheek much narrower than the other in the photo is turned away
        // (and what is there may be background or an occluder): skip it.
        let (wr, wl) = ((p(31) - p(2)).norm(), (p(35) - p(14)).norm());
        let mut centres = vec![mid(28, 29), mid(8, 57)];
        if wr >= Self::TURNED * wl {
            centres.extend([mid(2, 31), mid(3, 48)]);
        }
        if wl >= Self::TURNED * wr {
            centres.extend([mid(14, 35), mid(13, 54)]);
        }
        let r = ((p(45) - p(36)).norm() * Self::DISC).max(1.5);
        let (w, h) = (i64::from(photo.width()), i64::from(photo.height()));
        let mut samples: [Vec<f64>; 3] = Default::default();
        for c in centres {
            let (x0, x1) = ((c.x - r).floor() as i64, (c.x + r).ceil() as i64);
            let (y0, y1) = ((c.y - r).floor() as i64, (c.y + r).ceil() as i64);
            for y in y0.max(0)..=y1.min(h - 1) {
                for x in x0.max(0)..=x1.min(w - 1) {
                    if (Vector2::new(x as f64, y as f64) - c).norm() <= r {
                        let q = photo.get_pixel(x as u32, y as u32).0.map(f64::from);
                        for (s, v) in samples.iter_mut().zip(ycbcr(q)) {
                            s.push(v);
                        }
                    }
                }
            }
        }
        if samples[0].is_empty() {
            return Self {
                centre: ycbcr(crate::photo::DEFAULT_SKIN.map(f64::from)),
                sigma: Self::MIN_SIGMA,
            };
        }
        let mut centre = [0.0; 3];
        let mut sigma = [0.0; 3];
        for (k, s) in samples.iter_mut().enumerate() {
            let m = median(s);
            let mut dev: Vec<f64> = s.iter().map(|v| (v - m).abs()).collect();
            centre[k] = m;
            sigma[k] = (1.4826 * median(&mut dev)).clamp(Self::MIN_SIGMA[k], Self::MAX_SIGMA[k]);
        }
        Self { centre, sigma }
    }

    /// How much an sRGB colour (0–255 per channel) looks like this skin, in [0, 1].
    #[must_use]
    pub fn likelihood(&self, rgb: [f64; 3]) -> f64 {
        1.0 - self.far(ycbcr(rgb), self.centre)
    }

    /// 0 while Y′CbCr colours `x` and `y` are within [`SkinModel::NEAR`] of
    /// each other in the skin's spreads, rising smoothly to 1 at [`SkinModel::FAR`].
    fn far(&self, x: [f64; 3], y: [f64; 3]) -> f64 {
        let d = (0..3)
            .map(|k| ((x[k] - y[k]) / self.sigma[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        smooth(((d - Self::NEAR) / (Self::FAR - Self::NEAR)).clamp(0.0, 1.0))
    }

    /// How much two sRGB colours disagree, in [0, 1]: 0 up to a distance
    /// [`SkinModel::NEAR`] in the skin's spreads, rising smoothly to 1 at
    /// [`SkinModel::FAR`].
    #[must_use]
    pub fn disagreement(&self, a: [f64; 3], b: [f64; 3]) -> f64 {
        self.far(ycbcr(a), ycbcr(b))
    }

    /// Whether an sRGB colour is brighter (Y′) than the skin's centre.
    #[must_use]
    pub fn brighter(&self, rgb: [f64; 3]) -> bool {
        ycbcr(rgb)[0] > self.centre[0]
    }

    /// The model's centre as an sRGB colour.
    #[must_use]
    pub fn rgb(&self) -> [u8; 3] {
        let [y, cb, cr] = self.centre;
        let (cb, cr) = (cb - 128.0, cr - 128.0);
        [
            y + 1.402 * cr,
            y - 0.344_136 * cb - 0.714_136 * cr,
            y + 1.772 * cb,
        ]
        .map(|v| v.round().clamp(0.0, 255.0) as u8)
    }
}

/// Full-range Y′CbCr (BT.601) of an sRGB colour, 8-bit units.
fn ycbcr([r, g, b]: [f64; 3]) -> [f64; 3] {
    [
        0.299 * r + 0.587 * g + 0.114 * b,
        128.0 - 0.168_736 * r - 0.331_264 * g + 0.5 * b,
        128.0 + 0.5 * r - 0.418_688 * g - 0.081_312 * b,
    ]
}

/// The median of some values (reorders them; 0 for none).
fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let k = v.len() / 2;
    *v.select_nth_unstable_by(k, f64::total_cmp).1
}

/// The face's features in the photo — each eye with its brow, the nose, the
/// mouth — where colours that are not skin's belong to the face: 1 inside
/// (and within a margin around them), falling to 0 over the margin.
///
/// Brows, lids, nostrils and lips are darker than skin; only the eyes'
/// whites are brighter, and they lie inside the eye contours. A colour
/// brighter than the skin is a feature only there: near a brow or the mouth
/// it is background or an occluder (a camera, the sky) — or teeth, which
/// are a part of their own and no colour for the lips.
#[derive(Debug, Clone)]
struct Features {
    polygons: Vec<Vec<Vector2<f64>>>,
    bright: Vec<Vec<Vector2<f64>>>,
    margin: f64,
}

impl Features {
    /// The margin around the features, in outer inter-ocular distances.
    const MARGIN: f64 = 0.08;

    fn new(landmarks: &[[f64; 2]; LANDMARK_COUNT]) -> Self {
        let p = |i: usize| Vector2::new(landmarks[i][0], landmarks[i][1]);
        let ring = |idx: &[usize]| idx.iter().map(|&i| p(i)).collect::<Vec<_>>();
        // Below the eyes by a third of the eye-to-nose-tip distance (the lids and bags).
        let low = |i: usize| p(i) + (p(30) - p(i)) * 0.25;
        let mut right: Vec<Vector2<f64>> = ring(&[17, 18, 19, 20, 21]);
        right.extend([39, 40, 41, 36].map(low));
        let mut left: Vec<Vector2<f64>> = ring(&[22, 23, 24, 25, 26]);
        left.extend([45, 46, 47, 42].map(low));
        Self {
            polygons: vec![
                right,
                left,
                ring(&[27, 35, 34, 33, 32, 31]),
                ring(&[48, 49, 50, 51, 52, 53, 54, 55, 56, 57, 58, 59]),
            ],
            bright: vec![
                ring(&[36, 37, 38, 39, 40, 41]),
                ring(&[42, 43, 44, 45, 46, 47]),
            ],
            margin: ((p(45) - p(36)).norm() * Self::MARGIN).max(1.0),
        }
    }

    /// How much photo point `(x, y)` belongs to a feature, for a colour
    /// darker than skin or, with `bright`, brighter.
    fn weight(&self, x: f64, y: f64, bright: bool) -> f64 {
        let q = Vector2::new(x, y);
        let mut best: f64 = 0.0;
        for poly in if bright { &self.bright } else { &self.polygons } {
            let (inside, nearest) = crate::mask::polygon_distance(poly, q);
            let w = if inside {
                1.0
            } else {
                1.0 - smooth((nearest / self.margin).min(1.0))
            };
            best = best.max(w);
        }
        best
    }
}

/// Fills every texel from the weighted colours around it (pull–push): a
/// pyramid of weighted averages is built by halving (pull), then each level's
/// holes are filled from the coarser level (push), so a texel far from any
/// seen colour takes the average of the nearest ones, without hard edges.
fn pull_push(colour: &[[f64; 3]], weight: &[f64], w: usize, h: usize) -> Vec<[f64; 3]> {
    // Level 0: premultiplied colour and weight.
    let mut levels: Vec<(usize, usize, Vec<[f64; 4]>)> = vec![(
        w,
        h,
        colour
            .iter()
            .zip(weight)
            .map(|(c, &a)| [c[0] * a, c[1] * a, c[2] * a, a])
            .collect(),
    )];
    while let Some((lw, lh, data)) = levels.last() {
        if *lw == 1 && *lh == 1 {
            break;
        }
        let (nw, nh) = (lw.div_ceil(2), lh.div_ceil(2));
        let mut next = vec![[0.0; 4]; nw * nh];
        for y in 0..*lh {
            for x in 0..*lw {
                let s = data[y * lw + x];
                let d = &mut next[(y / 2) * nw + x / 2];
                for k in 0..4 {
                    d[k] += s[k];
                }
            }
        }
        // Each coarse texel's weight saturates at 1: a fully seen block is as
        // sure as one seen texel.
        for d in &mut next {
            if d[3] > 1.0 {
                let s = 1.0 / d[3];
                for v in d.iter_mut() {
                    *v *= s;
                }
            }
        }
        levels.push((nw, nh, next));
    }
    // Push: from the coarsest level down, each texel is topped up from the
    // bilinear interpolation of its level's parent (nearest-parent pushing
    // would leave blocks).
    for l in (0..levels.len() - 1).rev() {
        let (upper, lower) = levels.split_at_mut(l + 1);
        let (lw, lh, data) = &mut upper[l];
        let (pw, ph, parent) = &lower[0];
        let (pw, ph) = (*pw as isize, *ph as isize);
        for y in 0..*lh {
            for x in 0..*lw {
                let d = &mut data[y * *lw + x];
                let rest = (1.0 - d[3]).max(0.0);
                if rest == 0.0 {
                    continue;
                }
                // Parent coordinates of this texel's centre.
                let (fx, fy) = ((x as f64 + 0.5) / 2.0 - 0.5, (y as f64 + 0.5) / 2.0 - 0.5);
                let (ix, iy) = (fx.floor(), fy.floor());
                let (ax, ay) = (fx - ix, fy - iy);
                let mut acc = [0.0; 4];
                for (dy, by) in [(0, 1.0 - ay), (1, ay)] {
                    for (dx, bx) in [(0, 1.0 - ax), (1, ax)] {
                        let px = (ix as isize + dx).clamp(0, pw - 1);
                        let py = (iy as isize + dy).clamp(0, ph - 1);
                        let p = parent[(py * pw + px) as usize];
                        if p[3] > 0.0 {
                            let b = bx * by;
                            for k in 0..3 {
                                acc[k] += b * p[k] / p[3];
                            }
                            acc[3] += b;
                        }
                    }
                }
                if acc[3] > 0.0 {
                    for k in 0..3 {
                        d[k] += rest * acc[k] / acc[3];
                    }
                    d[3] += rest;
                }
            }
        }
    }
    levels[0]
        .2
        .iter()
        .map(|d| {
            if d[3] > 0.0 {
                [d[0] / d[3], d[1] / d[3], d[2] / d[3]]
            } else {
                crate::photo::DEFAULT_SKIN.map(f64::from)
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`bake`] of a mesh on the unit sphere (its normals are its positions).
    fn bake_unit_sphere(
        points: &[[f32; 3]],
        layout: &UvLayout,
        image_from_model: &ImageFromModel,
        landmarks: &[[f64; 2]; LANDMARK_COUNT],
        photo: &RgbImage,
    ) -> RgbImage {
        bake(&BakeInput {
            positions: points,
            normals: points,
            layout,
            image_from_model,
            perspective: None,
            landmarks,
            photo,
        })
    }

    /// A unit UV sphere of `rings × segments` quads (poles as fans), +y up.
    fn sphere(rings: usize, segments: usize) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
        let mut p = vec![[0.0, 1.0, 0.0]];
        for r in 1..rings {
            let phi = PI * r as f64 / rings as f64;
            for s in 0..segments {
                let th = 2.0 * PI * s as f64 / segments as f64;
                p.push([
                    (phi.sin() * th.sin()) as f32,
                    phi.cos() as f32,
                    (phi.sin() * th.cos()) as f32,
                ]);
            }
        }
        p.push([0.0, -1.0, 0.0]);
        let idx = |r: usize, s: usize| (1 + (r - 1) * segments + s % segments) as u32;
        let mut t = Vec::new();
        for s in 0..segments {
            t.push([0, idx(1, s), idx(1, s + 1)]);
        }
        for r in 1..rings - 1 {
            for s in 0..segments {
                t.push([idx(r, s), idx(r + 1, s), idx(r + 1, s + 1)]);
                t.push([idx(r, s), idx(r + 1, s + 1), idx(r, s + 1)]);
            }
        }
        let last = (p.len() - 1) as u32;
        for s in 0..segments {
            t.push([idx(rings - 1, s), last, idx(rings - 1, s + 1)]);
        }
        (p, t)
    }

    #[test]
    fn layout_keeps_original_vertices_and_mirrors_u() {
        let (p, t) = sphere(12, 24);
        let layout = UvLayout::cylindrical(&p, &t);
        assert_eq!(layout.uvs().len(), p.len() + layout.duplicates().len());
        assert!(!layout.duplicates().is_empty(), "a sphere has a seam");
        // Every laid-out triangle spans a small part of the turn (a pole's
        // fan triangles span a quarter more: the pole has no direction).
        for tri in layout.triangles() {
            let u = tri.map(|i| layout.uvs()[i as usize][0]);
            let span = u.iter().fold(f32::MIN, |a, &b| a.max(b))
                - u.iter().fold(f32::MAX, |a, &b| a.min(b));
            assert!(span < 0.6, "{tri:?} spans {span}");
        }
        // x → −x is u → 1 − u (away from the seam and the poles).
        for (i, q) in p.iter().enumerate() {
            if q[2] > 0.1 {
                let m = p
                    .iter()
                    .position(|r| {
                        (r[0] + q[0]).abs() < 1e-5
                            && (r[1] - q[1]).abs() < 1e-5
                            && (r[2] - q[2]).abs() < 1e-5
                    })
                    .expect("the sphere is mirror symmetric");
                let (a, b) = (layout.uvs()[i], layout.uvs()[m]);
                assert!((a[0] + b[0] - 1.0).abs() < 1e-5 && (a[1] - b[1]).abs() < 1e-6);
            }
        }
        // Copies repeat their originals.
        let ext = layout.extend(&p);
        for (k, &orig) in layout.duplicates().iter().enumerate() {
            assert_eq!(ext[p.len() + k], p[orig as usize]);
        }
    }

    /// A sphere facing the camera, a photo of a red face disc on a blue
    /// background: the face takes the photo, the background does not reach the
    /// texture, and the back of the head is filled without blue.
    #[test]
    fn bake_takes_the_face_and_never_the_background() {
        let (p, t) = sphere(32, 64);
        let layout = UvLayout::cylindrical(&p, &t);
        let normals = p.clone();
        // 200 px per unit, sphere centre at pixel (200, 200).
        let m: ImageFromModel = [[200.0, 0.0, 0.0, 200.0], [0.0, -200.0, 0.0, 200.0]];
        let mut photo = RgbImage::from_pixel(400, 400, Rgb([0, 0, 255]));
        for y in 0..400 {
            for x in 0..400 {
                let (dx, dy) = (x as f64 - 200.0, y as f64 - 200.0);
                if dx * dx + dy * dy < 190.0 * 190.0 {
                    photo.put_pixel(x, y, Rgb([220, 40, 40]));
                }
            }
        }
        // Landmarks: a jaw arc and brows around the middle of the sphere.
        let mut lm = [[200.0, 200.0]; LANDMARK_COUNT];
        for (k, l) in lm.iter_mut().enumerate().take(17) {
            let a = PI * (k as f64 / 16.0);
            *l = [200.0 - 120.0 * a.cos(), 200.0 + 120.0 * a.sin()];
        }
        for (k, l) in lm.iter_mut().enumerate().skip(17).take(10) {
            *l = [200.0 - 110.0 + 220.0 * (k - 17) as f64 / 9.0, 150.0];
        }
        lm[33] = [200.0, 230.0];
        lm[36] = [150.0, 180.0];
        lm[45] = [250.0, 180.0];
        let tex = bake(&BakeInput {
            positions: &p,
            normals: &normals,
            layout: &layout,
            image_from_model: &m,
            perspective: None,
            landmarks: &lm,
            photo: &photo,
        });
        // The front (u = ½, v = ½) is red.
        let front = tex.get_pixel(BAKE_WIDTH / 2, BAKE_HEIGHT / 2).0;
        assert!(front[0] > 200 && front[2] < 60, "front {front:?}");
        // No blue anywhere: the background never enters, the fill is red.
        for px in tex.pixels() {
            assert!(px.0[2] < 80, "blue texel {:?}", px.0);
        }
        // The back of the head (u = 0) is filled, not black.
        let back = tex.get_pixel(4, BAKE_HEIGHT / 2).0;
        assert!(back[0] > 150, "back {back:?}");
    }

    /// 68 landmarks of a face on the unit sphere seen frontally at 200 px per
    /// unit, centred at pixel (200, 200): jaw arc, brows, eyes, nose, mouth.
    fn face_landmarks() -> [[f64; 2]; LANDMARK_COUNT] {
        let mut lm = [[200.0, 200.0]; LANDMARK_COUNT];
        for (k, l) in lm.iter_mut().enumerate().take(17) {
            let a = PI * (k as f64 / 16.0);
            *l = [200.0 - 120.0 * a.cos(), 200.0 + 120.0 * a.sin()];
        }
        for (k, l) in lm.iter_mut().enumerate().skip(17).take(10) {
            *l = [200.0 - 110.0 + 220.0 * (k - 17) as f64 / 9.0, 150.0];
        }
        // Eyes, nose and mouth where a face has them.
        // Each eye's six points: corner, upper lid (two), corner, lower lid (two).
        for (first, left) in [(36, 145.0), (42, 225.0)] {
            for (j, dx) in [0.0, 7.0, 23.0, 30.0, 23.0, 7.0].into_iter().enumerate() {
                let y = match j {
                    1 | 2 => 175.0,
                    4 | 5 => 185.0,
                    _ => 180.0,
                };
                lm[first + j] = [left + dx, y];
            }
        }
        for (k, y) in (27..31).zip([180.0, 195.0, 210.0, 225.0]) {
            lm[k] = [200.0, y];
        }
        for (k, x) in (31..36).zip([185.0, 192.0, 200.0, 208.0, 215.0]) {
            lm[k] = [x, 235.0];
        }
        for (k, l) in lm.iter_mut().enumerate().skip(48).take(12) {
            let a = 2.0 * PI * (k - 48) as f64 / 12.0;
            *l = [200.0 - 30.0 * a.cos(), 270.0 - 10.0 * a.sin()];
        }
        lm
    }

    /// A skin-coloured face with a dark "fringe" blob on the forehead and a
    /// blue "occluder" blob on a cheek, both inside the face outline: neither
    /// reaches the texture; the eyes' dark pixels (features) do.
    #[test]
    fn non_skin_blobs_inside_the_outline_do_not_reach_the_texture() {
        let (p, t) = sphere(32, 64);
        let layout = UvLayout::cylindrical(&p, &t);
        let m: ImageFromModel = [[200.0, 0.0, 0.0, 200.0], [0.0, -200.0, 0.0, 200.0]];
        let skin = Rgb([210, 160, 130]);
        let mut photo = RgbImage::from_pixel(400, 400, skin);
        let blob = |photo: &mut RgbImage, cx: f64, cy: f64, r: f64, c: Rgb<u8>| {
            for y in 0..400 {
                for x in 0..400 {
                    if (x as f64 - cx).hypot(y as f64 - cy) < r {
                        photo.put_pixel(x, y, c);
                    }
                }
            }
        };
        blob(&mut photo, 200.0, 128.0, 14.0, Rgb([70, 45, 20])); // fringe on the forehead
        blob(&mut photo, 125.0, 235.0, 14.0, Rgb([40, 60, 200])); // occluder on a cheek
        blob(&mut photo, 160.0, 180.0, 6.0, Rgb([8, 8, 8])); // an eye (a feature)
        let lm = face_landmarks();
        let tex = bake_unit_sphere(&p, &layout, &m, &lm, &photo);
        // Blue over red is 0.29 in the fringe, 0.62 in the skin, 1 in the eye:
        // a texel below 0.45 is more than half fringe.
        for px in tex.pixels() {
            let [r, _, b] = px.0.map(f64::from);
            assert!(b < 150.0, "blue occluder texel {:?}", px.0);
            assert!(b > 0.45 * r, "fringe texel {:?}", px.0);
        }
        // The eye is a feature: its dark pixels are in the texture.
        assert!(
            tex.pixels().any(|px| px.0.iter().all(|&c| c < 25)),
            "the eye's dark pixels are missing"
        );
        let model = SkinModel::new(&photo, &lm);
        assert!(model.likelihood([210.0, 160.0, 130.0]) > 0.99);
        assert!(model.likelihood([70.0, 45.0, 20.0]) < 0.01);
        assert_eq!(model.rgb().map(i32::from).map(|c| c / 4), [52, 40, 32]);
    }

    /// The unit sphere of 48 × 96 turned `yaw` about +y (head frame → posed),
    /// its layout, and landmarks whose outline reaches wide (as a
    /// detector's jaw does on a turned face).
    fn turned_sphere(yaw: f64) -> (Vec<[f32; 3]>, UvLayout, [[f64; 2]; LANDMARK_COUNT]) {
        let (p, t) = sphere(48, 96);
        let layout = UvLayout::cylindrical(&p, &t);
        let (c, s) = (yaw.cos(), yaw.sin());
        let posed = p
            .iter()
            .map(|q| {
                let (x, y, z) = (f64::from(q[0]), f64::from(q[1]), f64::from(q[2]));
                [(x * c + z * s) as f32, y as f32, (-x * s + z * c) as f32]
            })
            .collect();
        let mut lm = face_landmarks();
        for (k, l) in lm.iter_mut().enumerate().take(17) {
            let a = PI * (k as f64 / 16.0);
            *l = [200.0 - 195.0 * a.cos(), 200.0 + 150.0 * a.sin()];
        }
        (posed, layout, lm)
    }

    /// A sphere turned 40° to the side, its photo a skin-coloured face whose
    /// far half (head-frame x > 0) shows an occluder that passes the skin
    /// test (a lighter grey, as a camera held to the face): the far side's
    /// texels that face the camera much less than their mirror take the
    /// near side's colour.
    #[test]
    fn a_turned_face_takes_its_far_side_from_the_mirror() {
        let yaw = 40f64.to_radians();
        let (c, s) = (yaw.cos(), yaw.sin());
        // The outline reaches over the occluder.
        let (posed, layout, lm) = turned_sphere(yaw);
        let m: ImageFromModel = [[200.0, 0.0, 0.0, 200.0], [0.0, -200.0, 0.0, 200.0]];
        let (near, far) = ([200.0, 150.0, 125.0], [214.0, 164.0, 139.0]);
        let photo = RgbImage::from_fn(400, 400, |x, y| {
            let (px, py) = (
                (f64::from(x) - 200.0) / 200.0,
                (200.0 - f64::from(y)) / 200.0,
            );
            let zz = 1.0 - px * px - py * py;
            if zz <= 0.0 {
                return Rgb([0, 0, 255]);
            }
            // The head-frame x of the visible surface point.
            let x_head = px * c - zz.sqrt() * s;
            Rgb(if x_head > 0.0 { far } else { near }.map(|v: f64| v as u8))
        });
        let tex = bake_unit_sphere(&posed, &layout, &m, &lm, &photo);
        // Far-side texels u ∈ [0.545, 0.6] (the mirror faces the camera by
        // more than MIRROR_FACING[1] more; beyond 0.6 they are not seen).
        let mut checked = 0;
        for y in (BAKE_HEIGHT * 42 / 100)..(BAKE_HEIGHT * 58 / 100) {
            for x in (BAKE_WIDTH * 545 / 1000)..(BAKE_WIDTH * 600 / 1000) {
                let px = tex.get_pixel(x, y).0;
                for (a, b) in px.iter().zip(near) {
                    assert!(
                        (f64::from(*a) - b).abs() <= 4.0,
                        "texel ({x}, {y}) {px:?} is not the near side's {near:?}"
                    );
                }
                checked += 1;
            }
        }
        assert!(checked > 500);
    }

    /// The sphere of [`a_turned_face_takes_its_far_side_from_the_mirror`]
    /// turned 40°, its far brow hidden by a dark occluder (a glove) inside
    /// the brow's feature region, so the skin test passes it: the far
    /// side's texels that face the camera only a little less than their
    /// mirror (by 0.1 … 0.25, where [`MIRROR_FACING`] alone keeps most of
    /// their own colour) take the near side's skin; and where the near
    /// side is hidden too (by something the skin test refuses), those that
    /// face much less than their mirror take the fill (made of skin), not
    /// the glove.
    #[test]
    fn a_dark_occluder_on_the_far_brow_gives_way_to_the_mirror() {
        // The far brow and eye over the glove.
        let (posed, layout, mut lm) = turned_sphere(40f64.to_radians());
        let m: ImageFromModel = [[200.0, 0.0, 0.0, 200.0], [0.0, -200.0, 0.0, 200.0]];
        let skin = [200u8, 150, 125];
        let glove = [50u8, 45, 40];
        for (j, l) in lm[22..27].iter_mut().enumerate() {
            *l = [320.0 + 17.0 * j as f64, 150.0];
        }
        for l in &mut lm[42..48] {
            l[0] += 110.0;
        }
        // The glove covers photo x ≥ 320 in the brow band y ∈ [140, 190]
        // (the far texels below show x ≈ 342 … 363, their mirrors
        // ≈ 279 … 308); with `hidden`, a blue occluder the near side's
        // x ∈ [270, 318).
        let baked = |hidden: bool| {
            let photo = RgbImage::from_fn(400, 400, |x, y| {
                let band = (140..190).contains(&y);
                Rgb(if band && x >= 320 {
                    glove
                } else if band && hidden && (270..318).contains(&x) {
                    [40, 60, 200]
                } else {
                    skin
                })
            });
            let tex = bake_unit_sphere(&posed, &layout, &m, &lm, &photo);
            (tex, photo)
        };
        // The brow band's texels (photo y ≈ 160 … 180) at u ∈ [lo, hi] ‰ are
        // at least `share` of the way from the glove to the skin.
        let skin_at = |tex: &RgbImage, lo: u32, hi: u32, share: f64| {
            let mut checked = 0;
            for y in (BAKE_HEIGHT * 40 / 100)..(BAKE_HEIGHT * 45 / 100) {
                for x in (BAKE_WIDTH * lo / 1000)..(BAKE_WIDTH * hi / 1000) {
                    let px = tex.get_pixel(x, y).0;
                    for ((a, s), g) in px.iter().zip(skin).zip(glove) {
                        let got = (f64::from(*a) - f64::from(g)) / f64::from(s - g);
                        assert!(
                            got >= share,
                            "texel ({x}, {y}) {px:?} is {got:.2} of the way from the glove to the skin"
                        );
                    }
                    checked += 1;
                }
            }
            assert!(checked > 200, "{checked}");
        };
        // u ∈ [0.522, 0.533]: a facing lead 2 cos(lat) sin 40° sin φ of
        // 0.18 … 0.24, where MIRROR_FACING alone would keep a quarter to a
        // tenth of the glove: the mirror's skin to within 10 levels.
        let (tex, photo) = baked(false);
        skin_at(&tex, 522, 533, 0.93);
        // u ∈ [0.533, 0.545]: a lead of 0.24 … 0.3, the mirror not taken:
        // the fill, mostly skin (the glove's texels in the brow's feathered
        // margin count a little as skin), where the texel's own glove stood.
        skin_at(&baked(true).0, 533, 545, 0.5);
        // The glove is a feature to the skin test, and far from skin.
        let model = SkinModel::new(&photo, &lm);
        assert!(model.disagreement(glove.map(f64::from), skin.map(f64::from)) > 0.99);
        assert!(model.disagreement(skin.map(f64::from), skin.map(f64::from)) < 1e-9);
    }

    /// A face whose forehead is lit brighter towards the hairline, with dark
    /// eyes and hair above the hairline (inside the face outline): the
    /// texture runs from the photo into the fill above the forehead without
    /// a step, and the fill is not darkened by the eyes and the hair.
    #[test]
    fn photo_and_fill_meet_without_a_step_above_the_forehead() {
        let (p, t) = sphere(48, 96);
        let layout = UvLayout::cylindrical(&p, &t);
        let m: ImageFromModel = [[200.0, 0.0, 0.0, 200.0], [0.0, -200.0, 0.0, 200.0]];
        let lm = face_landmarks();
        let photo = RgbImage::from_fn(400, 400, |x, y| {
            let (fx, fy) = (f64::from(x), f64::from(y));
            let eye = [160.0, 240.0]
                .iter()
                .any(|&ex| (fx - ex).hypot(fy - 180.0) < 14.0);
            if eye {
                Rgb([15, 12, 10])
            } else if fy < 132.0 {
                Rgb([60, 40, 25]) // hair
            } else {
                // Skin, brighter upwards by 0.25 levels a pixel.
                let lift = (250.0 - fy).max(0.0) * 0.25;
                Rgb([195.0 + lift, 150.0 + lift, 125.0 + lift].map(|v| v.min(255.0) as u8))
            }
        });
        let tex = bake_unit_sphere(&p, &layout, &m, &lm, &photo);
        // Up the middle column, from the nose to the top of the head.
        let x = BAKE_WIDTH / 2;
        let mut worst = 0;
        for y in 1..BAKE_HEIGHT / 2 {
            let (a, b) = (tex.get_pixel(x, y - 1).0, tex.get_pixel(x, y).0);
            for (u, v) in a.iter().zip(b) {
                worst = worst.max(u.abs_diff(v));
            }
            // Nothing of the hair's or the eyes' darkness.
            assert!(b[0] > 180, "texel ({x}, {y}) {b:?}");
        }
        assert!(
            worst <= 3,
            "a step of {worst} levels between neighbouring texels"
        );
    }

    #[test]
    fn pull_push_fills_holes_with_the_nearest_colour_and_keeps_known_texels() {
        let (w, h) = (16, 8);
        let mut c = vec![[0.0; 3]; w * h];
        let mut a = vec![0.0; w * h];
        c[0] = [10.0, 20.0, 30.0];
        a[0] = 1.0;
        c[w * h - 1] = [200.0, 100.0, 0.0];
        a[w * h - 1] = 1.0;
        let f = pull_push(&c, &a, w, h);
        assert_eq!(f[0], [10.0, 20.0, 30.0]);
        assert_eq!(f[w * h - 1], [200.0, 100.0, 0.0]);
        // Near a known texel, its colour dominates.
        assert!(f[1][0] < 100.0 && f[w * h - 2][0] > 100.0);
        // Everything is filled with a mix of the two.
        for v in &f {
            assert!((10.0..=200.0).contains(&v[0]));
        }
    }
}
