//! Whether a photo's content agrees with 68 landmarks: do they sit on its edges?
//!
//! A face's landmarks trace edges of its photo: the jaw against the neck or
//! the background, the brows, the eyelids, the lips. The test measures the
//! photo's gradient across the landmark contours, `|∇I · n|` with `n` the
//! contour's normal, and compares it with the *same shape moved and scaled to
//! many other places in the same photo* ("copies"). Each part of the face
//! gets a z-score against its copies, and the score is the weakest part's:
//! a face's landmarks sit on its edges better than almost all copies, in
//! every part; landmarks on an unrelated photo sit there no better than the
//! copies do, and a detector's "face" on something else (dlib's on the
//! astronaut's mission patch) finds edges for some parts but not all.
//!
//! The comparison with copies in the same photo makes the score
//! self-normalising: exposure, contrast and the photo's amount of texture
//! scale the face and its copies alike. It needs no colour (the luma only),
//! so grayscale photos are tested as colour ones. The parts:
//!
//! - `jaw` (0–16), `brows` (17–26), `eyes` (36–47), `lips` (48–67):
//!   `|∇I · n|`, either sign (the jaw's background may be lighter or darker);
//! - `dark eyes`: the signed gradient across the eye contours, the luma
//!   rising outwards: iris, pupil, lashes and the lids' shadow are darker
//!   than the skin around them (the contrast face detectors since Viola and
//!   Jones rely on), which few other edges of a photo have in that shape;
//! - the nose (27–35) is left out: its bridge and base are soft shading,
//!   and on the real faces measured it scored no better than copies
//!   (z 0.3–1.1) — it would only add false alarms.
//!
//! The numbers behind these choices and [`EDGE_LIMIT`] are in
//! `docs/verdict.md`.

use image::RgbImage;

/// The weakest part's z-score (against the copies) below which the photo's
/// content disagrees with the points: just below the lowest of scikit-image's
/// faces (0.27, with 1.5 % IOD noise), confirmed on matplotlib's (lowest 0.49;
/// `docs/verdict.md`).
pub const EDGE_LIMIT: f64 = 0.25;

/// The Gaussian's σ the gradient is taken at, as a share of the face's
/// extent (the larger side of the points' bounding box): the scale of a lid
/// or a lip, not of skin texture or noise.
const SIGMA_SHARE: f64 = 0.02;

/// The face extent, in pixels, the photo is box-downsampled towards before
/// its gradient is taken: enough for [`SIGMA_SHARE`] to be a pixel, and it
/// bounds the cost on large photos.
const WORKING_EXTENT: f64 = 50.0;

/// The copies' scales, relative to the points.
const COPY_SCALES: [f64; 5] = [0.7, 0.85, 1.0, 1.2, 1.4];

/// The copies' grid step, as a share of the face's extent.
const COPY_STEP: f64 = 0.15;

/// At most this many copies (the step grows on large photos with a small face).
const MAX_COPIES: f64 = 3000.0;

/// A copy counts when this share of its samples lies inside the photo.
const INSIDE_SHARE: f64 = 0.8;

/// Fewer copies than this and the test says nothing (the face fills the photo).
pub const MIN_COPIES: usize = 50;

/// Where along each contour segment the gradient is sampled.
const SEGMENT_SAMPLES: [f64; 3] = [0.25, 0.5, 0.75];

/// The parts scored, in the order of [`EdgeAgreement::parts`].
pub const PARTS: [&str; 5] = ["jaw", "brows", "eyes", "lips", "dark eyes"];

/// The contours: iBUG index ranges, whether closed, the part (index into
/// [`PARTS`]; `None`: sampled for no part).
const CONTOURS: [(std::ops::Range<usize>, bool, Option<usize>); 9] = [
    (0..17, false, Some(0)),
    (17..22, false, Some(1)),
    (22..27, false, Some(1)),
    (27..31, false, None),
    (31..36, false, None),
    (36..42, true, Some(2)),
    (42..48, true, Some(2)),
    (48..60, true, Some(3)),
    (60..68, true, Some(3)),
];

/// How well landmarks sit on a photo's edges ([`edge_agreement`]).
#[derive(Debug, Clone, PartialEq)]
pub struct EdgeAgreement {
    /// The weakest part's z-score: ≥ [`EDGE_LIMIT`] agrees.
    pub score: f64,
    /// Each part's z-score against the copies, in the order of [`PARTS`].
    pub parts: [f64; 5],
    /// How many copies the points were compared with.
    pub copies: usize,
}

impl EdgeAgreement {
    /// Whether the photo's content agrees with the points.
    #[must_use]
    pub fn agrees(&self) -> bool {
        self.score >= EDGE_LIMIT
    }

    /// The name of the weakest part.
    #[must_use]
    pub fn weakest(&self) -> &'static str {
        let k = (0..PARTS.len())
            .min_by(|&a, &b| self.parts[a].total_cmp(&self.parts[b]))
            .unwrap_or(0);
        PARTS[k]
    }
}

/// The photo's luma gradient at the working scale.
struct Gradient {
    width: usize,
    height: usize,
    /// Photo pixels per working pixel.
    factor: f64,
    gx: Vec<f32>,
    gy: Vec<f32>,
}

impl Gradient {
    fn of(image: &RgbImage, extent: f64) -> Self {
        let (w0, h0) = (image.width() as usize, image.height() as usize);
        // Integer box downsampling keeps every photo pixel in one cell.
        let k = ((extent / WORKING_EXTENT).floor() as usize).clamp(1, w0.min(h0).max(1));
        let (width, height) = (w0 / k, h0 / k);
        let mut luma = vec![0.0_f32; width * height];
        for (x, y, p) in image.enumerate_pixels() {
            let (cx, cy) = (x as usize / k, y as usize / k);
            if cx < width && cy < height {
                let [r, g, b] = p.0;
                luma[cy * width + cx] +=
                    0.299 * f32::from(r) + 0.587 * f32::from(g) + 0.114 * f32::from(b);
            }
        }
        let norm = 1.0 / (k * k) as f32;
        luma.iter_mut().for_each(|v| *v *= norm);
        let sigma = (SIGMA_SHARE * extent / k as f64).max(0.7);
        let smooth = blur(
            &blur(&luma, width, height, sigma, true),
            width,
            height,
            sigma,
            false,
        );
        let (mut gx, mut gy) = (vec![0.0_f32; width * height], vec![0.0_f32; width * height]);
        for y in 0..height {
            for x in 0..width {
                let at = |x: usize, y: usize| smooth[y * width + x];
                let (xl, xr) = (x.saturating_sub(1), (x + 1).min(width - 1));
                let (yu, yd) = (y.saturating_sub(1), (y + 1).min(height - 1));
                gx[y * width + x] = (at(xr, y) - at(xl, y)) / (xr - xl).max(1) as f32;
                gy[y * width + x] = (at(x, yd) - at(x, yu)) / (yd - yu).max(1) as f32;
            }
        }
        Self {
            width,
            height,
            factor: k as f64,
            gx,
            gy,
        }
    }

    /// The gradient at photo pixel `p` (bilinear), `None` outside.
    fn at(&self, p: [f64; 2]) -> Option<[f64; 2]> {
        // Pixel centres: photo pixel i covers [i, i + 1).
        let x = p[0] / self.factor - 0.5;
        let y = p[1] / self.factor - 0.5;
        if !(x >= 0.0 && y >= 0.0) {
            return None;
        }
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        if x0 + 1 >= self.width || y0 + 1 >= self.height {
            return None;
        }
        let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
        let i = y0 * self.width + x0;
        let lerp = |v: &[f32]| {
            let top = v[i] * (1.0 - fx) + v[i + 1] * fx;
            let bottom = v[i + self.width] * (1.0 - fx) + v[i + self.width + 1] * fx;
            f64::from(top * (1.0 - fy) + bottom * fy)
        };
        Some([lerp(&self.gx), lerp(&self.gy)])
    }
}

/// A separable Gaussian pass (clamped at the border), along x or y.
fn blur(src: &[f32], width: usize, height: usize, sigma: f64, along_x: bool) -> Vec<f32> {
    let r = (3.0 * sigma).ceil() as isize;
    let kernel: Vec<f32> = (-r..=r)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp() as f32)
        .collect();
    let total: f32 = kernel.iter().sum();
    let mut out = vec![0.0_f32; src.len()];
    let (n, stride, lines, line_stride) = if along_x {
        (width, 1, height, width)
    } else {
        (height, width, width, 1)
    };
    for line in 0..lines {
        let base = line * line_stride;
        for i in 0..n {
            let mut acc = 0.0;
            for (j, w) in kernel.iter().enumerate() {
                let t = (i as isize + j as isize - r).clamp(0, n as isize - 1) as usize;
                acc += w * src[base + t * stride];
            }
            out[base + i * stride] = acc / total;
        }
    }
    out
}

/// One gradient sample: where, across which normal, for which part.
struct Sample {
    point: [f64; 2],
    normal: [f64; 2],
    part: usize,
    /// An eye contour's sample, its normal pointing away from the eye's centre.
    eye: bool,
}

fn samples(points: &[[f64; 2]]) -> Vec<Sample> {
    let mut out = Vec::new();
    for (range, closed, part) in CONTOURS {
        let Some(part) = part else { continue };
        let idx: Vec<usize> = range.clone().collect();
        let n = idx.len();
        let centre = idx.iter().fold([0.0, 0.0], |c, &i| {
            [
                c[0] + points[i][0] / n as f64,
                c[1] + points[i][1] / n as f64,
            ]
        });
        let eye = part == 2;
        for s in 0..(n - 1 + usize::from(closed)) {
            let (a, b) = (points[idx[s]], points[idx[(s + 1) % n]]);
            let d = [b[0] - a[0], b[1] - a[1]];
            let len = d[0].hypot(d[1]);
            if len <= 0.0 || !len.is_finite() {
                continue;
            }
            let mut normal = [-d[1] / len, d[0] / len];
            for t in SEGMENT_SAMPLES {
                let point = [a[0] + t * d[0], a[1] + t * d[1]];
                if eye
                    && (point[0] - centre[0]) * normal[0] + (point[1] - centre[1]) * normal[1] < 0.0
                {
                    normal = [-normal[0], -normal[1]];
                }
                out.push(Sample {
                    point,
                    normal,
                    part,
                    eye,
                });
            }
        }
    }
    out
}

/// Each part's mean response of the samples moved by `scale` about `centre`
/// and then by `shift`, or `None` when too few samples lie in the photo.
fn responses(
    grad: &Gradient,
    samples: &[Sample],
    centre: [f64; 2],
    scale: f64,
    shift: [f64; 2],
) -> Option<[f64; 5]> {
    let (mut sum, mut count) = ([0.0; 5], [0usize; 5]);
    let mut inside = 0usize;
    for s in samples {
        let p = [
            centre[0] + scale * (s.point[0] - centre[0]) + shift[0],
            centre[1] + scale * (s.point[1] - centre[1]) + shift[1],
        ];
        let Some(g) = grad.at(p) else { continue };
        inside += 1;
        let across = g[0] * s.normal[0] + g[1] * s.normal[1];
        sum[s.part] += across.abs();
        count[s.part] += 1;
        if s.eye {
            // Dark inside the eye: the luma rises across the contour outwards.
            sum[4] += across;
            count[4] += 1;
        }
    }
    if (inside as f64) < INSIDE_SHARE * samples.len() as f64 {
        return None;
    }
    let mut out = [0.0; 5];
    for k in 0..5 {
        out[k] = if count[k] == 0 {
            0.0
        } else {
            sum[k] / count[k] as f64
        };
    }
    Some(out)
}

/// How well the 68 `points` (pixels, iBUG order) sit on `image`'s edges, or
/// `None` when the test cannot say: not 68 finite points, a face of no
/// extent, or fewer than [`MIN_COPIES`] copies fit in the photo (the face
/// fills it).
#[must_use]
pub fn edge_agreement(points: &[[f64; 2]], image: &RgbImage) -> Option<EdgeAgreement> {
    if points.len() != 68 || points.iter().flatten().any(|v| !v.is_finite()) {
        return None;
    }
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in points {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let extent = (hi[0] - lo[0]).max(hi[1] - lo[1]);
    if extent < 1.0 || image.width() < 2 || image.height() < 2 {
        return None;
    }
    let grad = Gradient::of(image, extent);
    let samples = samples(points);
    let centre = points
        .iter()
        .fold([0.0, 0.0], |c, p| [c[0] + p[0] / 68.0, c[1] + p[1] / 68.0]);
    let own = responses(&grad, &samples, centre, 1.0, [0.0, 0.0])?;
    let (w, h) = (f64::from(image.width()), f64::from(image.height()));
    let step = (COPY_STEP * extent).max((w * h * COPY_SCALES.len() as f64 / MAX_COPIES).sqrt());
    let mut copies: Vec<[f64; 5]> = Vec::new();
    for scale in COPY_SCALES {
        let mut ty = 0.0;
        while ty < h {
            let mut tx = 0.0;
            while tx < w {
                let shift = [tx - centre[0], ty - centre[1]];
                // A copy over the face itself is no "elsewhere".
                let near = shift[0].hypot(shift[1]) < 0.3 * extent && (0.8..1.25).contains(&scale);
                if !near {
                    if let Some(r) = responses(&grad, &samples, centre, scale, shift) {
                        copies.push(r);
                    }
                }
                tx += step;
            }
            ty += step;
        }
    }
    if copies.len() < MIN_COPIES {
        return None;
    }
    let n = copies.len() as f64;
    let mut parts = [0.0; 5];
    for k in 0..5 {
        let mean = copies.iter().map(|c| c[k]).sum::<f64>() / n;
        let sd = (copies.iter().map(|c| (c[k] - mean).powi(2)).sum::<f64>() / n).sqrt();
        // A flat photo (no edge anywhere) gives no evidence for the points.
        parts[k] = if sd > 1e-9 { (own[k] - mean) / sd } else { 0.0 };
    }
    let score = parts.iter().copied().fold(f64::INFINITY, f64::min);
    Some(EdgeAgreement {
        score,
        parts,
        copies: copies.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use template::rng::SplitMix64;

    /// The example astronaut's 68 dlib landmarks (in a 512 × 512 photo).
    fn face() -> Vec<[f64; 2]> {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/astronaut.json");
        crate::dlm::read_landmarks(&path)
            .expect("the example landmarks")
            .to_arrays()
            .to_vec()
    }

    /// A 512 × 512 photo of mid-grey noise (σ `noise`) with the face's
    /// contours drawn as dark lines and its eyes filled dark, moved by `shift`.
    fn drawing(points: &[[f64; 2]], shift: [f64; 2], noise: f64) -> RgbImage {
        let mut rng = SplitMix64::new(7);
        let mut luma: Vec<f64> = (0..512 * 512)
            .map(|_| 128.0 + noise * rng.normal())
            .collect();
        let put = |x: f64, y: f64, v: f64, luma: &mut Vec<f64>| {
            let (x, y) = ((x + shift[0]).round(), (y + shift[1]).round());
            if (0.0..512.0).contains(&x) && (0.0..512.0).contains(&y) {
                luma[y as usize * 512 + x as usize] = v;
            }
        };
        for eye in [36..42, 42..48] {
            let c = eye.clone().fold([0.0, 0.0], |c, i| {
                [c[0] + points[i][0] / 6.0, c[1] + points[i][1] / 6.0]
            });
            for dy in -6..=6 {
                for dx in -12..=12 {
                    put(
                        c[0] + f64::from(dx),
                        c[1] + f64::from(dy) * 0.5,
                        60.0,
                        &mut luma,
                    );
                }
            }
        }
        for (range, closed, _) in CONTOURS {
            let idx: Vec<usize> = range.collect();
            for s in 0..(idx.len() - 1 + usize::from(closed)) {
                let (a, b) = (points[idx[s]], points[idx[(s + 1) % idx.len()]]);
                for t in 0..=40 {
                    let t = f64::from(t) / 40.0;
                    let (x, y) = (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]));
                    for (dx, dy) in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)] {
                        put(x + dx - 0.5, y + dy - 0.5, 30.0, &mut luma);
                    }
                }
            }
        }
        RgbImage::from_fn(512, 512, |x, y| {
            let v = luma[y as usize * 512 + x as usize].clamp(0.0, 255.0) as u8;
            image::Rgb([v, v, v])
        })
    }

    #[test]
    fn landmarks_on_their_drawing_agree() {
        let points = face();
        let e = edge_agreement(&points, &drawing(&points, [0.0, 0.0], 10.0)).expect("a score");
        assert!(e.agrees(), "{e:?}");
        assert!(e.copies >= MIN_COPIES, "{e:?}");
    }

    #[test]
    fn landmarks_on_noise_disagree() {
        let points = face();
        let mut rng = SplitMix64::new(3);
        let noise = RgbImage::from_fn(512, 512, |_, _| {
            let v = (128.0 + 40.0 * rng.normal()).clamp(0.0, 255.0) as u8;
            image::Rgb([v, v, v])
        });
        let e = edge_agreement(&points, &noise).expect("a score");
        assert!(!e.agrees(), "{e:?}");
    }

    #[test]
    fn landmarks_beside_their_drawing_disagree() {
        let points = face();
        let e = edge_agreement(&points, &drawing(&points, [0.0, 250.0], 10.0)).expect("a score");
        assert!(!e.agrees(), "{e:?}");
        // A flat photo has no edge to sit on anywhere.
        let flat = RgbImage::from_pixel(512, 512, image::Rgb([90, 90, 90]));
        let e = edge_agreement(&points, &flat).expect("a score");
        assert!(!e.agrees(), "{e:?}");
    }

    #[test]
    fn the_score_ignores_exposure() {
        let points = face();
        let photo = drawing(&points, [0.0, 0.0], 10.0);
        let dim = RgbImage::from_fn(512, 512, |x, y| {
            let v = photo.get_pixel(x, y).0[0] / 3 + 20;
            image::Rgb([v, v, v])
        });
        let (a, b) = (
            edge_agreement(&points, &photo).expect("a score"),
            edge_agreement(&points, &dim).expect("a score"),
        );
        // Integer rounding of the dimmed photo moves it a little.
        assert!(
            (a.score - b.score).abs() < 0.05 * a.score.abs(),
            "{a:?} {b:?}"
        );
    }

    #[test]
    fn a_face_that_fills_the_photo_is_not_tested() {
        let points: Vec<[f64; 2]> = face()
            .iter()
            .map(|p| [(p[0] - 170.0) * 2.0, (p[1] - 70.0) * 2.0])
            .collect();
        let photo = RgbImage::from_pixel(200, 200, image::Rgb([90, 90, 90]));
        assert_eq!(edge_agreement(&points, &photo), None);
        assert_eq!(edge_agreement(&points[..60], &photo), None);
    }
}
