//! Preview pictures: judge a fit at a glance.
//!
//! Two square panels over a legend strip, both showing the glb as a viewer
//! shows it — the face with its baked texture (or the plain skin colour
//! without a photo) and the model's extra parts (eyeballs, teeth, tongue,
//! mouth interior, neck cap) in their materials' colours:
//! - left, the mesh rendered in the photo's camera over the photo (or, without
//!   one, a blank canvas), cropped to the face, with the input landmarks
//!   (green dots), the fitted landmarks (red rings) and a yellow line from
//!   each input landmark to its fitted partner;
//! - right, the same head turned 45° in yaw about its own vertical axis (the
//!   head frame, upright, as the glb's scene shows it with the pose undone),
//!   framed by its vertices, so that its depth shows.
//!
//! Both panels come from one software z-buffer over the face and the parts
//! (so the eyelids hide the eyeballs and the lips the teeth), 2×2
//! supersampled. Each sample is shaded once, after the z-buffer is complete:
//! the base colour (the baked texture, sampled bilinearly with `u`
//! repeating around the head like the glb's sampler, or a material colour)
//! times a hemisphere ambient plus a Lambert key light from the upper right of
//! the camera, with a small highlight on the eyes, in linear light, then
//! averaged and encoded as sRGB — roughly what three.js shows with
//! `tools/render`'s lights.
//!
//! The left crop is the bounding box of the landmarks and the projected mesh
//! with a margin, squared, so a face that fills a corner of a large photo
//! still fills the panel.

use crate::bake::{BakedTexture, bake_mesh};
use crate::font::glyph;
use crate::mesh::project_with;
use crate::raster::rasterize;
use crate::{FaceMesh, Photo, RegenError};
use image::{ImageFormat, Rgb, RgbImage};
use kfm_io::{Durability, write_bytes_atomically};
use model::PartMaterial;
use nalgebra::{Rotation3, Vector3};
use std::path::Path;
use std::sync::OnceLock;

/// Side of each panel, pixels.
pub const PANEL: u32 = 512;

/// The yaw of the right panel, degrees (+: the face turns to the viewer's
/// right, as `tools/render`'s 45° column).
pub const TURNED_YAW_DEG: f64 = 45.0;

const INPUT: Rgb<u8> = Rgb([60, 220, 90]);
const FITTED: Rgb<u8> = Rgb([240, 60, 80]);
const OFFSET: Rgb<u8> = Rgb([255, 215, 40]);
const STRIP: Rgb<u8> = Rgb([28, 30, 36]);
const TEXT: Rgb<u8> = Rgb([235, 235, 235]);
const CANVAS: Rgb<u8> = Rgb([236, 236, 232]);

/// Samples per panel pixel along each axis.
const SS: u32 = 2;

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
    /// The photo, when there is one: the left panel's background and, baked,
    /// the head's texture.
    pub photo: Option<&'a Photo>,
    /// The photo already baked onto `mesh` ([`bake_mesh`]), when the caller
    /// has it (the texture it writes into the glb): shown as is, so the
    /// preview shows exactly the glb's texture and the photo is baked once.
    /// `None` with a photo: the preview bakes it. Ignored without a photo.
    pub texture: Option<&'a BakedTexture>,
    /// A line of text under the legend (e.g. the errors and the pose).
    pub caption: Option<&'a str>,
}

/// Renders the preview (see the module docs): `2·PANEL` wide, `PANEL` plus the legend tall.
///
/// # Errors
/// [`RegenError::NoCamera`] when the mesh was not regenerated from a fit;
/// [`RegenError::TextureMismatch`] when [`PreviewInput::texture`] was baked
/// onto another mesh; as [`bake_mesh`] when the preview bakes the photo.
pub fn preview(input: &PreviewInput<'_>) -> Result<RgbImage, RegenError> {
    const WHAT: &str = "the preview";
    let mesh = input.mesh;
    let m = *mesh.image_from_model().ok_or(RegenError::NoCamera(WHAT))?;
    let fitted = mesh
        .projected_landmarks()
        .ok_or(RegenError::NoCamera(WHAT))?;
    let pixels = mesh
        .projected_vertices()
        .ok_or(RegenError::NoCamera(WHAT))?;
    let baked;
    let texture = match (input.photo, input.texture) {
        (None, _) => None,
        (Some(_), Some(t)) => {
            t.check(mesh)?;
            Some(t)
        }
        (Some(photo), None) => {
            baked = bake_mesh(mesh, photo)?;
            Some(&baked)
        }
    };
    let surfaces = Surfaces::new(texture);

    let view = View::of(&pixels, &fitted, input.input_landmarks);
    let legend_h = if input.caption.is_some() { 56 } else { 32 };
    let mut out = RgbImage::from_pixel(2 * PANEL, PANEL + legend_h, STRIP);
    let mut scene = Scene::new(mesh, texture);
    let mut frame = Frame::new((PANEL * SS) as usize);

    // Left: the mesh in the photo's camera, over the photo or a canvas.
    let ss = f64::from(SS);
    let persp = mesh.perspective();
    scene.place(|p| {
        let [x, y] = project_with(&m, persp, p);
        let q = view.to_panel([x, y]);
        [q[0] * ss, q[1] * ss, p[2]]
    });
    frame.render(&scene);
    frame.resolve(&scene, &surfaces, &mut out, 0, |x, y| match input.photo {
        Some(photo) => {
            let [u, v] = view.to_image([f64::from(x) + 0.5, f64::from(y) + 0.5]);
            sample(photo.image(), u, v)
        }
        None => CANVAS,
    });
    overlay_landmarks(&mut out, &view, &fitted, input.input_landmarks);

    // Right: the head frame turned about its vertical axis, framed by its vertices.
    let turn = Rotation3::from_axis_angle(&Vector3::y_axis(), TURNED_YAW_DEG.to_radians());
    let to_view = match mesh.pose() {
        Some(r) => turn * r.inverse(),
        None => turn,
    };
    scene.turn(&to_view);
    let (lo, hi) = scene.bounds();
    let side = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(f64::MIN_POSITIVE) * 1.12;
    let k = f64::from(PANEL) * ss / side;
    let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    let half = f64::from(PANEL) * ss / 2.0;
    scene.place(|p| {
        [
            half + (p[0] - centre[0]) * k,
            half - (p[1] - centre[1]) * k,
            p[2],
        ]
    });
    frame.render(&scene);
    frame.resolve(&scene, &surfaces, &mut out, PANEL, |_, y| {
        // A dark vertical gradient.
        let bg = 52.0 - 22.0 * f64::from(y) / f64::from(PANEL);
        Rgb([bg, bg + 2.0, bg + 8.0].map(|c| c.round() as u8))
    });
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
    label(&mut out, PANEL + 8, 8, "turned 45°", 2);
    legend(&mut out, input.caption);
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

/// The fitted face's contours, the offsets, the input and the fitted
/// landmarks over the left panel.
fn overlay_landmarks(out: &mut RgbImage, view: &View, fitted: &[[f64; 2]], input: &[[f64; 2]]) {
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
                    out,
                    view.to_panel(fitted[k]),
                    view.to_panel(fitted[next]),
                    FITTED,
                    PANEL,
                    0.35,
                );
            }
        }
    }
    for (a, b) in input.iter().zip(fitted) {
        line(
            out,
            view.to_panel(*a),
            view.to_panel(*b),
            OFFSET,
            PANEL,
            0.9,
        );
    }
    for p in input {
        disc(out, view.to_panel(*p), 3.2, INPUT, 0);
    }
    for p in fitted {
        ring(out, view.to_panel(*p), 3.6, FITTED, 0);
    }
}

/// The legend strip: the landmark symbols and the caption.
fn legend(out: &mut RgbImage, caption: Option<&str>) {
    let y = PANEL + 9;
    let mut x = 12;
    disc(out, [f64::from(x) + 5.0, f64::from(y) + 7.0], 4.5, INPUT, 0);
    x = text(out, x + 16, y, "input landmarks", 2, TEXT) + 24;
    ring(
        out,
        [f64::from(x) + 5.0, f64::from(y) + 7.0],
        5.0,
        FITTED,
        0,
    );
    x = text(out, x + 16, y, "fitted landmarks", 2, TEXT) + 24;
    for d in 0..16 {
        for w in 0..2 {
            out.put_pixel(x + d, y + 6 + w, OFFSET);
        }
    }
    text(out, x + 22, y, "offset", 2, TEXT);
    if let Some(caption) = caption {
        text(out, 12, y + 24, caption, 2, TEXT);
    }
}

/// What a triangle is made of: the face's texture (or plain skin) or a part's material.
#[derive(Debug, Clone, Copy)]
struct Surface {
    /// Linear base colour (white under a texture, which supplies the colour).
    colour: [f32; 3],
    /// Whether the baked texture multiplies `colour`.
    textured: bool,
    /// Strength of the highlight (the glb's eyes are glossier).
    gloss: f32,
}

/// The surfaces of a preview: index 0 the face, then one per [`PartMaterial`].
struct Surfaces<'a> {
    table: Vec<Surface>,
    texture: Option<&'a RgbImage>,
}

impl<'a> Surfaces<'a> {
    fn new(texture: Option<&'a BakedTexture>) -> Self {
        let lut = srgb_to_linear();
        let lin = |c: [u8; 3]| c.map(|c| lut[usize::from(c)]);
        // The glb's colours: white under the texture, else the default skin;
        // skin parts take the texture's skin where they meet the face.
        let skin = texture.map_or(crate::photo::DEFAULT_SKIN, |t| t.skin);
        let mut table = vec![Surface {
            colour: if texture.is_some() {
                [1.0; 3]
            } else {
                lin(crate::photo::DEFAULT_SKIN)
            },
            textured: texture.is_some(),
            gloss: 0.03,
        }];
        for kind in PartMaterial::ALL {
            let (colour, gloss) = match kind {
                PartMaterial::Skin => (skin, 0.03),
                PartMaterial::Sclera | PartMaterial::Iris | PartMaterial::Pupil => {
                    (kind.colour(), 0.35)
                }
                _ => (kind.colour(), 0.08),
            };
            table.push(Surface {
                colour: lin(colour),
                textured: false,
                gloss,
            });
        }
        Self {
            table,
            texture: texture.map(|t| &t.image),
        }
    }
}

/// The surface index of a part material in [`Surfaces::table`].
fn surface_of(kind: PartMaterial) -> u8 {
    let k = PartMaterial::ALL
        .iter()
        .position(|&m| m == kind)
        .unwrap_or(0);
    (k + 1) as u8
}

/// The face (laid out like its texture, when it has one) and the parts as one
/// triangle soup: view-frame positions and normals, window positions, texture
/// coordinates and a surface per triangle. Buffers are filled once per
/// preview and rewritten in place for the second panel.
struct Scene {
    /// Positions in the current view frame (glTF axes, +z toward the viewer).
    positions: Vec<[f64; 3]>,
    normals: Vec<[f32; 3]>,
    /// Window positions (supersampled pixels) and depth.
    screen: Vec<[f64; 3]>,
    uvs: Vec<[f32; 2]>,
    triangles: Vec<[u32; 3]>,
    surfaces: Vec<u8>,
}

impl Scene {
    fn new(mesh: &FaceMesh, texture: Option<&BakedTexture>) -> Self {
        let (mut positions, mut normals, mut uvs, mut triangles): (
            Vec<[f64; 3]>,
            Vec<_>,
            Vec<_>,
            Vec<_>,
        ) = match texture {
            Some(t) => (
                t.layout
                    .extend(mesh.positions())
                    .iter()
                    .map(|p| p.map(f64::from))
                    .collect(),
                t.layout.extend(mesh.normals()),
                t.layout.uvs().to_vec(),
                t.layout.triangles().to_vec(),
            ),
            None => (
                mesh.positions().iter().map(|p| p.map(f64::from)).collect(),
                mesh.normals().to_vec(),
                vec![[0.0; 2]; mesh.positions().len()],
                mesh.triangles().to_vec(),
            ),
        };
        let mut surfaces = vec![0u8; triangles.len()];
        for part in mesh.parts() {
            let base = positions.len() as u32;
            positions.extend(part.positions().iter().map(|p| p.map(f64::from)));
            normals.extend_from_slice(part.normals());
            uvs.resize(positions.len(), [0.0; 2]);
            triangles.extend(part.triangles().iter().map(|t| t.map(|i| i + base)));
            surfaces.resize(triangles.len(), surface_of(part.material()));
        }
        Self {
            screen: vec![[0.0; 3]; positions.len()],
            positions,
            normals,
            uvs,
            triangles,
            surfaces,
        }
    }

    /// Window positions from view-frame positions.
    fn place(&mut self, f: impl Fn([f64; 3]) -> [f64; 3]) {
        for (s, p) in self.screen.iter_mut().zip(&self.positions) {
            *s = f(*p);
        }
    }

    /// Turns the view frame by `r` (positions and normals).
    fn turn(&mut self, r: &Rotation3<f64>) {
        let rf: Rotation3<f32> = r.cast();
        for p in &mut self.positions {
            *p = (r * Vector3::from(*p)).into();
        }
        for n in &mut self.normals {
            *n = (rf * Vector3::from(*n)).into();
        }
    }

    /// The x–y bounding box of the view-frame positions (finite ones).
    fn bounds(&self) -> ([f64; 2], [f64; 2]) {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in self
            .positions
            .iter()
            .filter(|p| p[0].is_finite() && p[1].is_finite())
        {
            for c in 0..2 {
                lo[c] = lo[c].min(p[c]);
                hi[c] = hi[c].max(p[c]);
            }
        }
        if lo[0] > hi[0] {
            return ([0.0; 2], [1.0; 2]);
        }
        (lo, hi)
    }
}

/// No triangle at a sample.
const EMPTY: u32 = u32::MAX;

/// The z-buffer of one panel at the supersampled resolution: per sample the
/// nearest triangle and the barycentrics of the sample in it.
struct Frame {
    side: usize,
    depth: Vec<f64>,
    hit: Vec<u32>,
    barycentrics: Vec<[f32; 2]>,
}

impl Frame {
    fn new(side: usize) -> Self {
        Self {
            side,
            depth: vec![f64::NEG_INFINITY; side * side],
            hit: vec![EMPTY; side * side],
            barycentrics: vec![[0.0; 2]; side * side],
        }
    }

    fn render(&mut self, scene: &Scene) {
        self.depth.fill(f64::NEG_INFINITY);
        self.hit.fill(EMPTY);
        let side = self.side;
        for (k, t) in scene.triangles.iter().enumerate() {
            let tri = t.map(|i| scene.screen[i as usize]);
            rasterize(side, side, tri, |x, y, z, w| {
                let s = y * side + x;
                if z > self.depth[s] {
                    self.depth[s] = z;
                    self.hit[s] = k as u32;
                    self.barycentrics[s] = [w[1] as f32, w[2] as f32];
                }
            });
        }
    }

    /// Shades every sample, averages each pixel's samples over `background`
    /// (sRGB, per panel pixel) and writes the panel at column `dx` of `out`.
    fn resolve(
        &self,
        scene: &Scene,
        surfaces: &Surfaces<'_>,
        out: &mut RgbImage,
        dx: u32,
        background: impl Fn(u32, u32) -> Rgb<u8>,
    ) {
        let to_linear = srgb_to_linear();
        let to_srgb = linear_to_srgb();
        let light = Vector3::new(0.3f32, 0.4, 1.0).normalize();
        // Blinn's half vector for a viewer on +z.
        let half = (light + Vector3::z()).normalize();
        let n = (SS * SS) as f32;
        for y in 0..PANEL {
            for x in 0..PANEL {
                let mut acc = [0.0f32; 3];
                let mut covered = 0u32;
                for sy in 0..SS {
                    for sx in 0..SS {
                        let s = ((y * SS + sy) as usize) * self.side + (x * SS + sx) as usize;
                        let t = self.hit[s];
                        if t == EMPTY {
                            continue;
                        }
                        covered += 1;
                        let c = shade(
                            scene,
                            surfaces,
                            t,
                            self.barycentrics[s],
                            light,
                            half,
                            to_linear,
                        );
                        for d in 0..3 {
                            acc[d] += c[d];
                        }
                    }
                }
                let bg = if covered < SS * SS {
                    background(x, y).0.map(|c| to_linear[usize::from(c)])
                } else {
                    [0.0; 3]
                };
                let rest = (SS * SS - covered) as f32;
                let rgb = std::array::from_fn(|d| encode(to_srgb, (acc[d] + rest * bg[d]) / n));
                out.put_pixel(dx + x, y, Rgb(rgb));
            }
        }
    }
}

/// The linear colour of triangle `t` at barycentrics `(w₁, w₂)` (module docs).
fn shade(
    scene: &Scene,
    surfaces: &Surfaces<'_>,
    t: u32,
    [w1, w2]: [f32; 2],
    light: Vector3<f32>,
    half: Vector3<f32>,
    to_linear: &[f32; 256],
) -> [f32; 3] {
    let tri = scene.triangles[t as usize];
    let w = [1.0 - w1 - w2, w1, w2];
    let mut normal = Vector3::zeros();
    for (&i, &w) in tri.iter().zip(&w) {
        normal += Vector3::from(scene.normals[i as usize]) * w;
    }
    let mut normal = normal.try_normalize(0.0).unwrap_or_else(Vector3::z);
    // Seen from behind (inside the mouth, an open mesh): light the side we see.
    if normal.z < 0.0 {
        normal = -normal;
    }
    let surface = surfaces.table[usize::from(scene.surfaces[t as usize])];
    let mut colour = surface.colour;
    if let (true, Some(texture)) = (surface.textured, surfaces.texture) {
        let mut uv = [0.0f32; 2];
        for (&i, &w) in tri.iter().zip(&w) {
            let q = scene.uvs[i as usize];
            uv[0] += q[0] * w;
            uv[1] += q[1] * w;
        }
        let texel = sample_texture(texture, uv, to_linear);
        for d in 0..3 {
            colour[d] *= texel[d];
        }
    }
    // Sky above, ground below, then the key light.
    let ambient = 0.3 + 0.1 * normal.y;
    let diffuse = ambient + 0.62 * normal.dot(&light).max(0.0);
    let highlight = surface.gloss * normal.dot(&half).max(0.0).powi(32);
    colour.map(|c| c * diffuse + highlight)
}

/// Bilinear sample of a texture in linear light at glTF texture coordinates
/// (texel centres at `((i + ½)/w, (j + ½)/h)`), repeating in u and clamped
/// in v like the glb's sampler.
fn sample_texture(texture: &RgbImage, [u, v]: [f32; 2], to_linear: &[f32; 256]) -> [f32; 3] {
    let (w, h) = (texture.width(), texture.height());
    if w == 0 || h == 0 || !(u.is_finite() && v.is_finite()) {
        return [1.0; 3];
    }
    let x = u.rem_euclid(1.0) * w as f32 - 0.5;
    let y = (v * h as f32 - 0.5).clamp(0.0, (h - 1) as f32);
    let (fx, fy) = (x.floor(), y.floor());
    let (ax, ay) = (x - fx, y - fy);
    let x0 = (fx as i64).rem_euclid(i64::from(w)) as u32;
    let x1 = (x0 + 1) % w;
    let y0 = fy as u32;
    let y1 = (y0 + 1).min(h - 1);
    let texel = |x, y| texture.get_pixel(x, y).0.map(|c| to_linear[usize::from(c)]);
    let (a, b, c, d) = (texel(x0, y0), texel(x1, y0), texel(x0, y1), texel(x1, y1));
    std::array::from_fn(|k| {
        let top = a[k] + (b[k] - a[k]) * ax;
        let bottom = c[k] + (d[k] - c[k]) * ax;
        top + (bottom - top) * ay
    })
}

/// sRGB 8-bit → linear, as a table.
fn srgb_to_linear() -> &'static [f32; 256] {
    static LUT: OnceLock<[f32; 256]> = OnceLock::new();
    LUT.get_or_init(|| {
        std::array::from_fn(|c| {
            let c = c as f64 / 255.0;
            let l = if c <= 0.04045 {
                c / 12.92
            } else {
                ((c + 0.055) / 1.055).powf(2.4)
            };
            l as f32
        })
    })
}

/// Steps of [`linear_to_srgb`]'s table over [0, 1] (fine enough that
/// neighbouring entries differ by at most one 8-bit level but near black).
const ENCODE_STEPS: usize = 4096;

/// Linear → sRGB 8-bit, as a table over [0, 1] ([`encode`]).
fn linear_to_srgb() -> &'static [u8; ENCODE_STEPS + 1] {
    static LUT: OnceLock<[u8; ENCODE_STEPS + 1]> = OnceLock::new();
    LUT.get_or_init(|| {
        std::array::from_fn(|k| {
            let l = k as f64 / ENCODE_STEPS as f64;
            let c = if l <= 0.003_130_8 {
                l * 12.92
            } else {
                1.055 * l.powf(1.0 / 2.4) - 0.055
            };
            (c * 255.0).round().clamp(0.0, 255.0) as u8
        })
    })
}

fn encode(lut: &[u8; ENCODE_STEPS + 1], l: f32) -> u8 {
    // NaN goes to 0 (`as` saturates and maps NaN to 0).
    let k = (l.clamp(0.0, 1.0) * ENCODE_STEPS as f32).round() as usize;
    lut[k.min(ENCODE_STEPS)]
}

/// Where the left panel shows the photo: the square image window of
/// [`preview`]'s crop, for callers that annotate a preview (and tests that
/// look at what it shows at a landmark).
#[derive(Debug, Clone, Copy)]
pub struct Crop(View);

impl Crop {
    /// The crop [`preview`] uses for `input`.
    ///
    /// # Errors
    /// [`RegenError::NoCamera`] when the mesh was not regenerated from a fit.
    pub fn of(input: &PreviewInput<'_>) -> Result<Self, RegenError> {
        let mesh = input.mesh;
        let fitted = mesh
            .projected_landmarks()
            .ok_or(RegenError::NoCamera("the preview"))?;
        let pixels = mesh
            .projected_vertices()
            .ok_or(RegenError::NoCamera("the preview"))?;
        Ok(Self(View::of(&pixels, &fitted, input.input_landmarks)))
    }
    /// The left panel's point (pixels, from its top left corner) showing image point `p`.
    #[must_use]
    pub fn to_panel(&self, p: [f64; 2]) -> [f64; 2] {
        self.0.to_panel(p)
    }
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
    /// The crop of [`preview`]: the projected mesh and both landmark sets.
    fn of(pixels: &[[f64; 3]], fitted: &[[f64; 2]], input: &[[f64; 2]]) -> Self {
        Self::around(
            pixels
                .iter()
                .map(|p| [p[0], p[1]])
                .chain(fitted.iter().copied())
                .chain(input.iter().copied()),
        )
    }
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
