//! The photo a face was fitted to, and the projection of the photo onto the mesh.
//!
//! # Texture coordinates
//! Image pixel coordinates put the centre of pixel (0, 0) at (0, 0), x right,
//! y down (the 0-based convention of `dlm`). A vertex at pixel `(p_x, p_y)`
//! gets the glTF texture coordinate `((p_x + ½) / W, (p_y + ½) / H)` (glTF's uv
//! origin is the image's top-left corner, v down).
//!
//! # Hidden parts
//! A triangle takes its colour from the photo only when the photo saw it: it
//! faces the camera (its posed unit normal has z > [`MIN_FACING`]), its three vertices pass a
//! z-buffer test against the mesh itself (nothing of the face is in front of
//! them) and they project inside the photo. Every other triangle would smear
//! the pixels of whatever covers it, so it gets a neutral skin colour instead —
//! the median photo colour on the cheeks (between the jaw line and the lower
//! nose), or [`DEFAULT_SKIN`] when those are not in the photo. The preview
//! draws with this projection; the glb and OBJ writers instead embed the photo
//! baked into the head's own layout ([`crate::bake::bake_mesh`]), one
//! material on one primitive.

use crate::raster::DepthBuffer;
use crate::{FaceMesh, RegenError};
use image::{ImageFormat, RgbImage};
use std::path::Path;

/// A triangle takes the photo only when its posed unit normal has z above
/// this (it faces the camera by less than ~78°): beyond that, one photo pixel
/// would be stretched across a large part of the triangle.
pub const MIN_FACING: f64 = 0.2;

/// Neutral skin colour (sRGB) for hidden parts when the photo offers none.
pub const DEFAULT_SKIN: [u8; 3] = [205, 160, 135];

/// Encoding of a [`Photo`]'s bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PhotoFormat {
    /// PNG.
    Png,
    /// JPEG.
    Jpeg,
}

impl PhotoFormat {
    /// The MIME type glTF records for the image.
    #[must_use]
    pub fn mime_type(self) -> &'static str {
        match self {
            Self::Png => "image/png",
            Self::Jpeg => "image/jpeg",
        }
    }
    /// The usual file extension, without the dot.
    #[must_use]
    pub fn extension(self) -> &'static str {
        match self {
            Self::Png => "png",
            Self::Jpeg => "jpg",
        }
    }
}

/// A photo: its decoded pixels and its original encoded bytes (embedded into
/// outputs unchanged, so a JPEG is not re-encoded).
#[derive(Debug, Clone)]
pub struct Photo {
    image: RgbImage,
    encoded: Vec<u8>,
    format: PhotoFormat,
}

/// Largest photo file read, in bytes (256 MiB).
pub const MAX_PHOTO_BYTES: u64 = 256 << 20;

impl Photo {
    /// Reads and decodes a PNG or JPEG file.
    ///
    /// # Errors
    /// [`RegenError::Photo`] naming `path` when it cannot be read, is neither
    /// PNG nor JPEG, or does not decode.
    pub fn open(path: &Path) -> Result<Self, RegenError> {
        // A regular file of at most MAX_PHOTO_BYTES: `/dev/zero` or a FIFO is
        // refused before any read.
        let bytes = kfm_io::read_bounded(path, MAX_PHOTO_BYTES, "a photo").map_err(|e| {
            RegenError::Photo {
                path: path.to_path_buf(),
                reason: e.into_io().to_string(),
            }
        })?;
        Self::from_encoded(bytes, path)
    }

    /// Decodes PNG or JPEG bytes; `origin` names them in errors.
    ///
    /// # Errors
    /// [`RegenError::Photo`] when the bytes are neither PNG nor JPEG, or do not decode.
    pub fn from_encoded(bytes: Vec<u8>, origin: &Path) -> Result<Self, RegenError> {
        let fail = |reason: String| RegenError::Photo {
            path: origin.to_path_buf(),
            reason,
        };
        let format = match image::guess_format(&bytes) {
            Ok(ImageFormat::Png) => PhotoFormat::Png,
            Ok(ImageFormat::Jpeg) => PhotoFormat::Jpeg,
            Ok(other) => {
                return Err(fail(format!(
                    "{other:?} images are not supported (use PNG or JPEG)"
                )));
            }
            Err(_) => return Err(fail("not a PNG or JPEG image".to_owned())),
        };
        let image = image::load_from_memory(&bytes)
            .map_err(|e| fail(e.to_string()))?
            .to_rgb8();
        if image.width() == 0 || image.height() == 0 {
            return Err(fail("the image is empty".to_owned()));
        }
        Ok(Self {
            image,
            encoded: bytes,
            format,
        })
    }

    /// Wraps decoded pixels, encoding them as PNG for embedding.
    ///
    /// # Errors
    /// [`RegenError::Photo`] when the image is empty or PNG encoding fails.
    pub fn from_rgb(image: RgbImage) -> Result<Self, RegenError> {
        let origin = Path::new("<in-memory image>");
        if image.width() == 0 || image.height() == 0 {
            return Err(RegenError::Photo {
                path: origin.to_path_buf(),
                reason: "the image is empty".to_owned(),
            });
        }
        let mut encoded = Vec::new();
        image
            .write_to(&mut std::io::Cursor::new(&mut encoded), ImageFormat::Png)
            .map_err(|e| RegenError::Photo {
                path: origin.to_path_buf(),
                reason: e.to_string(),
            })?;
        Ok(Self {
            image,
            encoded,
            format: PhotoFormat::Png,
        })
    }

    /// The decoded pixels.
    #[must_use]
    pub fn image(&self) -> &RgbImage {
        &self.image
    }
    /// The encoded bytes.
    #[must_use]
    pub fn encoded(&self) -> &[u8] {
        &self.encoded
    }
    /// The encoding of [`Photo::encoded`].
    #[must_use]
    pub fn format(&self) -> PhotoFormat {
        self.format
    }
    /// Width in pixels.
    #[must_use]
    pub fn width(&self) -> u32 {
        self.image.width()
    }
    /// Height in pixels.
    #[must_use]
    pub fn height(&self) -> u32 {
        self.image.height()
    }
}

/// The photo mapped onto a mesh: texture coordinates, which triangles the
/// photo saw, and the skin colour for the others. See the module docs.
#[derive(Debug, Clone, PartialEq)]
pub struct PhotoProjection {
    uvs: Vec<[f32; 2]>,
    textured: Vec<bool>,
    skin: [u8; 3],
}

impl PhotoProjection {
    /// Per vertex, its texture coordinate in the photo (glTF convention).
    #[must_use]
    pub fn uvs(&self) -> &[[f32; 2]] {
        &self.uvs
    }
    /// Per triangle, whether it takes its colour from the photo.
    #[must_use]
    pub fn textured(&self) -> &[bool] {
        &self.textured
    }
    /// The sRGB colour of the triangles the photo did not see.
    #[must_use]
    pub fn skin(&self) -> [u8; 3] {
        self.skin
    }
}

/// Projects a photo onto a regenerated mesh (see the module docs).
///
/// # Errors
/// [`RegenError::NoCamera`] when the mesh was not regenerated from a fit.
pub fn project_photo(mesh: &FaceMesh, photo: &Photo) -> Result<PhotoProjection, RegenError> {
    let m = *mesh
        .image_from_model()
        .ok_or(RegenError::NoCamera("texturing from a photo"))?;
    let (w, h) = (f64::from(photo.width()), f64::from(photo.height()));
    let pixels = mesh
        .projected_vertices()
        .ok_or(RegenError::NoCamera("texturing from a photo"))?;
    let uvs = pixels
        .iter()
        .map(|p| [((p[0] + 0.5) / w) as f32, ((p[1] + 0.5) / h) as f32])
        .collect();

    // The z-buffer at most 512 pixels on a side over the photo.
    let g = (512.0 / w.max(h)).min(1.0);
    let (gw, gh) = ((w * g).ceil() as usize, (h * g).ceil() as usize);
    let screen: Vec<[f64; 3]> = pixels
        .iter()
        .map(|p| [(p[0] + 0.5) * g, (p[1] + 0.5) * g, p[2]])
        .collect();
    let depth = DepthBuffer::render(gw, gh, &screen, mesh.triangles());
    let s = m[0][0].abs();
    let tolerance = (extent(mesh.positions()) * 0.01).max(3.0 / (g * s));
    let inside = |p: &[f64; 3]| p[0] >= -0.5 && p[1] >= -0.5 && p[0] <= w - 0.5 && p[1] <= h - 0.5;
    let seen: Vec<bool> = pixels
        .iter()
        .zip(&screen)
        .map(|(p, q)| inside(p) && depth.visible(*q, tolerance))
        .collect();
    let textured = mesh
        .triangles()
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| mesh.positions()[i as usize].map(f64::from));
            let (u, w) = (
                [b[0] - a[0], b[1] - a[1], b[2] - a[2]],
                [c[0] - a[0], c[1] - a[1], c[2] - a[2]],
            );
            let n = [
                u[1] * w[2] - u[2] * w[1],
                u[2] * w[0] - u[0] * w[2],
                u[0] * w[1] - u[1] * w[0],
            ];
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            // Toward the camera, and not so grazing that a pixel smears over the triangle.
            n[2] > MIN_FACING * len && t.iter().all(|&i| seen[i as usize])
        })
        .collect();
    let skin = cheek_colour(mesh, photo).unwrap_or(DEFAULT_SKIN);
    Ok(PhotoProjection {
        uvs,
        textured,
        skin,
    })
}

/// Diagonal of the bounding box.
fn extent(positions: &[[f32; 3]]) -> f64 {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in positions {
        for k in 0..3 {
            lo[k] = lo[k].min(f64::from(p[k]));
            hi[k] = hi[k].max(f64::from(p[k]));
        }
    }
    (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt()
}

/// Median colour of 3×3 patches halfway between the jaw line (landmarks 1–4,
/// 12–15) and the lower nose (31, 35): the cheeks.
fn cheek_colour(mesh: &FaceMesh, photo: &Photo) -> Option<[u8; 3]> {
    let l = mesh.projected_landmarks()?;
    let mut samples: Vec<[u8; 3]> = Vec::new();
    let img = photo.image();
    for (jaw, nose) in [
        (1, 31),
        (2, 31),
        (3, 31),
        (4, 31),
        (12, 35),
        (13, 35),
        (14, 35),
        (15, 35),
    ] {
        let c = [
            (l[jaw][0] + l[nose][0]) / 2.0,
            (l[jaw][1] + l[nose][1]) / 2.0,
        ];
        for dy in -1..=1 {
            for dx in -1..=1 {
                let (x, y) = (c[0].round() + f64::from(dx), c[1].round() + f64::from(dy));
                if x >= 0.0 && y >= 0.0 && x < f64::from(img.width()) && y < f64::from(img.height())
                {
                    samples.push(img.get_pixel(x as u32, y as u32).0);
                }
            }
        }
    }
    if samples.is_empty() {
        return None;
    }
    let mid = samples.len() / 2;
    Some(std::array::from_fn(|k| {
        let mut v: Vec<u8> = samples.iter().map(|s| s[k]).collect();
        v.sort_unstable();
        v[mid]
    }))
}
