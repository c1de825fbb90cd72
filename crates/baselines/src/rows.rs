//! The model rows both baselines are evaluated at: the 68 landmark vertices,
//! then the jaw outline candidates of `bilinear::contour` (the strips that
//! `psks-prior` uses), and the per-fit choice of the jaw correspondences.

use crate::BaselineError;
use bilinear::{BasisOptions, Camera};
use dlm::LANDMARK_COUNT;
use template::TemplateDb;

/// Jaw points 0–16.
const JAW_POINTS: usize = bilinear::contour::JAW_POINTS;

/// The vertices a baseline model is evaluated at and the jaw strips over them.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Rows {
    /// The template vertex of each row: 68 landmarks, then strip candidates.
    vertices: Vec<u32>,
    /// Per jaw point, its candidate rows (its own row first); empty when the
    /// point has no strip (the chin, points near the midline, no outline).
    strips: Vec<Vec<usize>>,
    /// The 3D outer inter-ocular distance of the mean neutral face.
    iod: f64,
}

impl Rows {
    /// The rows of `db`: its 68 landmark vertices and, with `jaw_outline`, the
    /// jaw outline candidates built on its mean neutral face
    /// (`bilinear::contour::build_strips` with the default strip sizes of
    /// `bilinear::BasisOptions`).
    ///
    /// # Errors
    /// [`BaselineError::DegenerateTemplate`] when the outer eye corners (36, 45)
    /// of the mean neutral face coincide.
    pub fn build(db: &TemplateDb, jaw_outline: bool) -> Result<Self, BaselineError> {
        let mean = bilinear::basis::mean_mesh(db, 0);
        let lm = db.landmark_vertices();
        let (a, b) = (mean[lm[36] as usize], mean[lm[45] as usize]);
        let iod = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
        if !(iod > 0.0 && iod.is_finite()) {
            return Err(BaselineError::DegenerateTemplate {
                template: db.name().to_owned(),
                problem: "the outer eye corners (36, 45) of the mean face coincide".into(),
            });
        }
        let mut vertices = lm.to_vec();
        let mut strips = vec![Vec::new(); JAW_POINTS];
        if jaw_outline {
            let cands = bilinear::contour::build_strips(&mean, lm, iod, &BasisOptions::default());
            for (j, cands) in cands.into_iter().enumerate() {
                if cands.is_empty() {
                    continue;
                }
                let mut s = vec![j];
                for v in cands {
                    s.push(vertices.len());
                    vertices.push(v);
                }
                strips[j] = s;
            }
        }
        Ok(Self {
            vertices,
            strips,
            iod,
        })
    }

    /// Number of rows `S` (a model vector at the rows has `3S` values).
    #[must_use]
    pub fn len(&self) -> usize {
        self.vertices.len()
    }

    /// Whether there are no rows (never, for a built model).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.vertices.is_empty()
    }

    /// The template vertex of row `r`.
    #[must_use]
    pub fn vertex(&self, r: usize) -> u32 {
        self.vertices[r]
    }

    /// Whether the rows carry jaw outline strips.
    #[must_use]
    pub fn has_jaw_outline(&self) -> bool {
        self.strips.iter().any(|s| !s.is_empty())
    }

    /// The candidate rows of jaw point `j` (its own row first; empty when it
    /// has no strip or `j ≥ 17`).
    #[must_use]
    pub fn strip(&self, j: usize) -> &[usize] {
        self.strips.get(j).map_or(&[], Vec::as_slice)
    }

    /// The 3D outer inter-ocular distance of the template's mean neutral face.
    #[must_use]
    pub fn inter_ocular(&self) -> f64 {
        self.iod
    }

    /// The template vertex of each jaw point 0–16 under the correspondences `corr`.
    #[must_use]
    pub fn jaw_vertices(&self, corr: &[usize; LANDMARK_COUNT]) -> Vec<u32> {
        corr[..bilinear::contour::JAW_POINTS]
            .iter()
            .map(|&r| self.vertex(r))
            .collect()
    }

    /// Template mesh (i, e) at the rows into `out` (`3S` values).
    pub fn gather(&self, db: &TemplateDb, i: usize, e: usize, out: &mut [f64]) {
        bilinear::basis::row_values(db, i, e, &self.vertices, out);
    }

    /// Re-picks the jaw correspondences `corr` (a row per landmark) at
    /// `camera` for the model `x` (all rows): on the side turned away from the
    /// camera, the candidate projecting nearest to the observed point
    /// (`bilinear::JawPick::Nearest`, as `psks-prior`), with a margin of
    /// 0.3 % of the input's inter-ocular distance `iod_px`.
    pub fn pick_jaw(
        &self,
        x: &[f64],
        camera: &Camera,
        points: &[[f64; 2]; LANDMARK_COUNT],
        iod_px: f64,
        corr: &mut [usize; LANDMARK_COUNT],
    ) {
        if !self.has_jaw_outline() {
            return;
        }
        bilinear::contour::select(
            &self.strips,
            x,
            &|p| camera.project(p),
            camera.view_direction().x,
            0.003 * iod_px,
            Some(&points[..]),
            corr,
        );
    }
}
