//! The default model's parametric sources, read once from the wheel.
//!
//! [`Sources`] holds everything [`super::build`] blends, restricted to the
//! head and in metres: the head mesh (base positions, triangles, texture
//! coordinates), the local identity targets and the macro-detail targets, the
//! 52 ARKit face units, the 68 landmark vertices and the left/right mirror
//! map. [`Sources::database`] makes the 150 × 20 default database from them;
//! other users (the hold-out benchmark) blend other weights:
//!
//! - identity: `X(m, ℓ) = X_base + Σ_j m_j · T^macro_j + Σ_k ℓ_k · T^local_k`
//!   ([`Sources::identity`], macros first, then locals in the given order);
//! - expression offsets: `D(u) = Σ_u w_u · U_u` ([`Sources::expression`]);
//! - a face: `X(m, ℓ) + D(u) − c(X(m, ℓ))`, `c` the bounding-box centre of the
//!   neutral identity ([`bbox_centre`]), which puts the head at the origin of
//!   the database's frame (+x the subject's left, +y up, +z out of the face).

use super::assets::{self, Target, Wheel};
use super::{
    AnnyError, METRES_PER_UNIT, NAME, expression, head, identity, landmarks, parts, wheel,
};
use super::{AnnyOptions, identity::Macro};
use crate::{Progress, TemplateDb};
use dlm::LANDMARK_COUNT;
use rayon::prelude::*;

/// A target restricted to the head: `(head vertex, delta in metres)`.
pub type HeadTarget = Vec<(u32, [f64; 3])>;

/// Marks a vertex without a mirror partner in the head (see [`Sources::mirror`]).
pub const NO_MIRROR: u32 = u32::MAX;

/// Largest distance (metres) between a vertex mirrored in x and its partner
/// for [`Sources::mirror`] to pair them: hm08 is symmetric to the printed
/// precision of `base.obj`, 0.1 mm is far below its edge lengths (≥ 1 mm).
const MIRROR_TOLERANCE: f64 = 1e-4;

/// The default model's sources: head mesh, identity targets, face units,
/// landmark vertices, mirror map. Built by [`Sources::load`].
#[derive(Debug, Clone)]
pub struct Sources {
    label: String,
    landmark_version: u32,
    base: Vec<[f64; 3]>,
    triangles: Vec<[u32; 3]>,
    uvs: Option<Vec<[f32; 2]>>,
    local_names: Vec<String>,
    local: Vec<HeadTarget>,
    plan: identity::Plan,
    macro_names: Vec<String>,
    macros: Vec<HeadTarget>,
    units: Vec<HeadTarget>,
    landmark_vertices: [u32; LANDMARK_COUNT],
    mirror: Vec<u32>,
    helpers: Helpers,
}

/// The hm08 helper geometry the extra parts are made from ([`parts`]):
/// base positions (metres) and the same targets as the head, restricted to it.
#[derive(Debug, Clone)]
struct Helpers {
    select: parts::Helpers,
    base: Vec<[f64; 3]>,
    local: Vec<HeadTarget>,
    macros: Vec<HeadTarget>,
    units: Vec<HeadTarget>,
}

impl Sources {
    /// Reads the sources from the pinned wheel (fetched as [`super::build`] does).
    ///
    /// Takes about a second in a release build (inflating and parsing some
    /// 350 targets, in parallel).
    ///
    /// # Errors
    /// See [`AnnyError`]: no wheel can be had (no pip, no network, bad
    /// checksum), or the wheel's contents are not what kfm expects.
    pub fn load(options: &AnnyOptions, progress: &dyn Progress) -> Result<Self, AnnyError> {
        progress.stage("default model: getting the anny wheel", 0);
        let (path, bytes) = wheel::obtain(&options.cache_dir, options.wheel.as_deref())?;
        let label = path.display().to_string();
        let mut zip = Wheel::open(&bytes, label.clone())?;

        progress.stage("default model: reading the base mesh", 0);
        let obj_text = zip.text(assets::BASE_OBJ)?;
        let obj = assets::parse_obj(&zip, &obj_text)?;
        drop(obj_text);
        let weights_text = zip.text(assets::WEIGHTS)?;
        let weight =
            assets::bone_weight(&zip, &weights_text, &head::HEAD_BONES, obj.positions.len())?;
        drop(weights_text);
        let head = head::select(&obj, &weight);
        let helper_select = parts::Helpers::select(&obj);
        let (landmark_version, landmark_vertices) = head_landmarks(&head)?;

        // Every target the model uses, read in parallel.
        let local_names: Vec<String> = {
            let mut v: Vec<String> = identity::FAMILIES
                .iter()
                .flat_map(|f| zip.names_under(&format!("{}{f}/", assets::TARGETS)))
                .filter(|n| n.ends_with(".target.gz"))
                .map(|n| n[assets::TARGETS.len()..].to_string())
                .filter(|n| !identity::EXCLUDED.iter().any(|x| n.starts_with(x)))
                .collect();
            v.sort();
            v
        };
        let macro_names = identity::macro_targets();
        let entries: Vec<String> = local_names
            .iter()
            .chain(&macro_names)
            .map(|n| format!("{}{n}", assets::TARGETS))
            .chain(
                expression::FACE_UNITS
                    .iter()
                    .map(|u| expression::unit_entry(u)),
            )
            .collect();
        progress.stage("default model: reading targets", entries.len() as u64);
        let (mut targets, mut helper_targets): (Vec<HeadTarget>, Vec<HeadTarget>) = entries
            .par_iter()
            .map_init(
                || zip.clone(),
                |z, entry| {
                    let text = z.text(entry)?;
                    let t = assets::parse_target(z, entry, &text)?;
                    progress.advance(1);
                    Ok((
                        restrict(&t, &head.compact),
                        parts::restrict(&t, &helper_select.compact, METRES_PER_UNIT),
                    ))
                },
            )
            .collect::<Result<Vec<_>, AnnyError>>()?
            .into_iter()
            .unzip();
        let units = targets.split_off(local_names.len() + macro_names.len());
        let macros = targets.split_off(local_names.len());
        let local = targets;
        let helper_units = helper_targets.split_off(local_names.len() + macro_names.len());
        let helper_macros = helper_targets.split_off(local_names.len());
        let helpers = Helpers {
            base: helper_select
                .vertices
                .iter()
                .map(|&v| obj.positions[v as usize].map(|c| c * METRES_PER_UNIT))
                .collect(),
            select: helper_select,
            local: helper_targets,
            macros: helper_macros,
            units: helper_units,
        };

        let base: Vec<[f64; 3]> = head
            .vertices
            .iter()
            .map(|&v| obj.positions[v as usize].map(|c| c * METRES_PER_UNIT))
            .collect();
        let mirror = mirror_map(&base);
        let plan = identity::plan(&local_names);
        Ok(Self {
            label,
            landmark_version,
            base,
            triangles: head.triangles,
            uvs: head.uvs,
            local_names,
            local,
            plan,
            macro_names,
            macros,
            units,
            landmark_vertices,
            mirror,
            helpers,
        })
    }

    /// The wheel's path as it appears in messages and the database's source.
    #[must_use]
    pub fn label(&self) -> &str {
        &self.label
    }

    /// Version of the committed landmark file.
    #[must_use]
    pub fn landmark_version(&self) -> u32 {
        self.landmark_version
    }

    /// Number of head vertices.
    #[must_use]
    pub fn vertex_count(&self) -> usize {
        self.base.len()
    }

    /// The base mesh's head vertices, metres, uncentred (MakeHuman's frame
    /// scaled to metres: +y up, +z out of the face, +x to the subject's left).
    #[must_use]
    pub fn base(&self) -> &[[f64; 3]] {
        &self.base
    }

    /// Triangles in head vertex indices, counter-clockwise seen from outside.
    #[must_use]
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// Per-vertex texture coordinates, when `base.obj` has them.
    #[must_use]
    pub fn uvs(&self) -> Option<&[[f32; 2]]> {
        self.uvs.as_deref()
    }

    /// Entry names (under `targets/`) of the local identity targets, sorted.
    #[must_use]
    pub fn local_names(&self) -> &[String] {
        &self.local_names
    }

    /// The local identity targets, parallel to [`Sources::local_names`].
    #[must_use]
    pub fn local_targets(&self) -> &[HeadTarget] {
        &self.local
    }

    /// How the template's identities sample the local targets.
    #[must_use]
    pub fn plan(&self) -> &identity::Plan {
        &self.plan
    }

    /// Entry names of the macro-detail targets ([`identity::macro_targets`]).
    #[must_use]
    pub fn macro_names(&self) -> &[String] {
        &self.macro_names
    }

    /// The macro-detail targets, parallel to [`Sources::macro_names`].
    #[must_use]
    pub fn macro_targets(&self) -> &[HeadTarget] {
        &self.macros
    }

    /// The 52 ARKit face units, in [`expression::FACE_UNITS`] order.
    #[must_use]
    pub fn face_units(&self) -> &[HeadTarget] {
        &self.units
    }

    /// Head vertex of each of the 68 iBUG landmarks.
    #[must_use]
    pub fn landmark_vertices(&self) -> &[u32; LANDMARK_COUNT] {
        &self.landmark_vertices
    }

    /// The left/right mirror map: `mirror()[v]` is the head vertex at the
    /// position of `v` mirrored in x (`v` itself on the midline), or
    /// [`NO_MIRROR`] when the head has none (the selection's cut is not
    /// exactly symmetric). Found on the base mesh's geometry (nearest vertex
    /// within 0.1 mm); it agrees with the wheel's `hm08.mirror`.
    #[must_use]
    pub fn mirror(&self) -> &[u32] {
        &self.mirror
    }

    /// The neutral head of an identity: `X_base + Σ_j m_j · T^macro_j +
    /// Σ_k ℓ_k · T^local_k`, uncentred, metres.
    ///
    /// # Panics
    /// When a local index is out of range (`≥ local_targets().len()`).
    #[must_use]
    pub fn identity(&self, macro_model: &Macro, local: &[(usize, f64)]) -> Vec<[f64; 3]> {
        let mut mesh = self.base.clone();
        for (&w, t) in macro_model.weights().iter().zip(&self.macros) {
            add(&mut mesh, t, w);
        }
        for &(k, w) in local {
            add(&mut mesh, &self.local[k], w);
        }
        mesh
    }

    /// Identity `i` of the default database (its neutral head, uncentred).
    #[must_use]
    pub fn template_identity(&self, i: usize) -> Vec<[f64; 3]> {
        let (m, local) = identity::sample(&self.plan, i);
        self.identity(&m, &local)
    }

    /// Expression offsets `Σ_u w_u · U_u` for `(face unit index, weight)` pairs.
    ///
    /// # Panics
    /// When a unit index is ≥ 52.
    #[must_use]
    pub fn expression(&self, units: &[(usize, f64)]) -> Vec<[f64; 3]> {
        let mut d = vec![[0.0; 3]; self.base.len()];
        for &(k, w) in units {
            add(&mut d, &self.units[k], w);
        }
        d
    }

    /// Builds the default template database (150 identities × 20 expressions).
    ///
    /// # Errors
    /// [`AnnyError::Template`] when the assembled database is inconsistent (a bug).
    pub fn database(&self, progress: &dyn Progress) -> Result<TemplateDb, AnnyError> {
        let n = self.base.len();
        progress.stage("default model: identities", identity::IDENTITIES as u64);
        let identities: Vec<Vec<[f64; 3]>> = (0..identity::IDENTITIES)
            .into_par_iter()
            .map(|i| {
                let mesh = self.template_identity(i);
                progress.advance(1);
                mesh
            })
            .collect();
        let expressions: Vec<Vec<[f64; 3]>> = expression::EXPRESSIONS
            .iter()
            .map(|e| self.expression(&template_expression_units(e)))
            .collect();

        // Centre each identity on the bounding box of its neutral head: the
        // macro targets change the body's height and so move the head by
        // centimetres.
        let centres: Vec<[f64; 3]> = identities.iter().map(|m| bbox_centre(m)).collect();

        let ne = expressions.len();
        progress.stage("default model: meshes", (identity::IDENTITIES * ne) as u64);
        let mut positions = vec![[0.0f32; 3]; identity::IDENTITIES * ne * n];
        positions
            .par_chunks_mut(ne * n)
            .zip(&identities)
            .zip(&centres)
            .for_each(|((out, id), centre)| {
                for (e, ex) in expressions.iter().enumerate() {
                    for ((o, p), d) in out[e * n..(e + 1) * n].iter_mut().zip(id).zip(ex) {
                        #[allow(clippy::cast_possible_truncation)]
                        let c = [0, 1, 2].map(|a| (p[a] + d[a] - centre[a]) as f32);
                        *o = c;
                    }
                    progress.advance(1);
                }
            });

        let parts = self.parts(&identities, &expressions, &centres)?;

        let identity_names = (0..identity::IDENTITIES)
            .map(|i| {
                if i == 0 {
                    "id000-average".to_string()
                } else {
                    format!("id{i:03}")
                }
            })
            .collect();
        let expression_names = expression::EXPRESSIONS
            .iter()
            .map(|e| e.name.to_string())
            .collect();
        let source = format!(
            "{} wheel {} (sha256 {}), landmarks v{}",
            wheel::REQUIREMENT,
            self.label,
            wheel::WHEEL_SHA256,
            self.landmark_version
        );
        Ok(TemplateDb::from_parts(
            NAME.to_string(),
            source,
            identity_names,
            expression_names,
            self.triangles.clone(),
            self.uvs.clone(),
            n,
            positions,
            self.landmark_vertices,
        )?
        .with_parts(parts)?)
    }

    /// The extra parts ([`parts`]) of the database's identities (uncentred
    /// heads and their centres) and expressions (head offsets).
    fn parts(
        &self,
        identities: &[Vec<[f64; 3]>],
        expressions: &[Vec<[f64; 3]>],
        centres: &[[f64; 3]],
    ) -> Result<Vec<model::FacePart>, AnnyError> {
        let h = &self.helpers;
        let centred = |m: &[[f64; 3]], c: &[f64; 3]| -> Vec<[f64; 3]> {
            m.iter()
                .map(|p| [p[0] - c[0], p[1] - c[1], p[2] - c[2]])
                .collect()
        };
        let helper_identities: Vec<Vec<[f64; 3]>> = (0..identity::IDENTITIES)
            .into_par_iter()
            .map(|i| {
                let (m, local) = identity::sample(&self.plan, i);
                let mut targets: Vec<(&HeadTarget, f64)> =
                    h.macros.iter().zip(m.weights().iter().copied()).collect();
                targets.extend(local.iter().map(|&(k, w)| (&h.local[k], w)));
                centred(&parts::blend(&h.base, &targets), &centres[i])
            })
            .collect();
        let zero = vec![[0.0; 3]; h.base.len()];
        let helper_expressions: Vec<Vec<[f64; 3]>> = expression::EXPRESSIONS
            .iter()
            .map(|e| {
                let units: Vec<(&HeadTarget, f64)> = template_expression_units(e)
                    .into_iter()
                    .map(|(k, w)| (&h.units[k], w))
                    .collect();
                parts::blend(&zero, &units)
            })
            .collect();
        let head_identities: Vec<Vec<[f64; 3]>> = identities
            .iter()
            .zip(centres)
            .map(|(m, c)| centred(m, c))
            .collect();
        parts::build(
            &h.select,
            &parts::PartInputs {
                helper_identities: &helper_identities,
                helper_expressions: &helper_expressions,
                head_identities: &head_identities,
                head_expressions: expressions,
                head_triangles: &self.triangles,
            },
        )
        .map_err(|m| AnnyError::Template(crate::TemplateError::Inconsistent(m)))
    }
}

/// The face units of a template expression as `(index into FACE_UNITS, weight)`,
/// in the table's order (units not in [`expression::FACE_UNITS`] are skipped;
/// the table test rules them out).
#[must_use]
pub fn template_expression_units(e: &expression::Expression) -> Vec<(usize, f64)> {
    e.units
        .iter()
        .filter_map(|&(u, w)| {
            expression::FACE_UNITS
                .iter()
                .position(|x| *x == u)
                .map(|k| (k, w))
        })
        .collect()
}

/// Centre of the axis-aligned bounding box of `mesh` (the origin of the
/// database's frame for that identity).
#[must_use]
pub fn bbox_centre(mesh: &[[f64; 3]]) -> [f64; 3] {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in mesh {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    [0, 1, 2].map(|a| 0.5 * (lo[a] + hi[a]))
}

/// `mesh += w · t` (nothing when `w == 0`).
///
/// # Panics
/// When a vertex of `t` is out of range of `mesh`.
pub fn add(mesh: &mut [[f64; 3]], t: &HeadTarget, w: f64) {
    if w == 0.0 {
        return;
    }
    for &(v, d) in t {
        let p = &mut mesh[v as usize];
        for a in 0..3 {
            p[a] += w * d[a];
        }
    }
}

/// The committed landmarks in head numbering.
fn head_landmarks(head: &head::Head) -> Result<(u32, [u32; LANDMARK_COUNT]), AnnyError> {
    let (version, original) = landmarks::original()?;
    let mut out = [0; LANDMARK_COUNT];
    for (k, (o, &v)) in out.iter_mut().zip(&original).enumerate() {
        *o = head
            .compact
            .get(v as usize)
            .copied()
            .filter(|&c| c != head::NOT_IN_HEAD)
            .ok_or_else(|| AnnyError::Landmarks {
                path: landmarks::LANDMARKS_PATH,
                message: format!(
                    "landmark {k} is base.obj vertex {v}, which is not in the head mesh"
                ),
            })?;
    }
    Ok((version, out))
}

/// Keeps the head vertices of `t`, renumbered, in metres.
fn restrict(t: &Target, compact: &[u32]) -> HeadTarget {
    t.iter()
        .filter_map(|&(v, d)| {
            let c = *compact.get(v as usize)?;
            (c != head::NOT_IN_HEAD).then(|| (c, d.map(|x| x * METRES_PER_UNIT)))
        })
        .collect()
}

/// For each vertex the nearest vertex to its x-mirrored position, when
/// within [`MIRROR_TOLERANCE`]; vertices sorted by x make the search a
/// window (`|x_w + x_v| ≤ tolerance`).
fn mirror_map(base: &[[f64; 3]]) -> Vec<u32> {
    let mut by_x: Vec<u32> = (0..u32::try_from(base.len()).unwrap_or(u32::MAX)).collect();
    by_x.sort_by(|&a, &b| base[a as usize][0].total_cmp(&base[b as usize][0]));
    let xs: Vec<f64> = by_x.iter().map(|&v| base[v as usize][0]).collect();
    base.par_iter()
        .map(|p| {
            let m = [-p[0], p[1], p[2]];
            let start = xs.partition_point(|&x| x < m[0] - MIRROR_TOLERANCE);
            let mut best = (MIRROR_TOLERANCE * MIRROR_TOLERANCE, NO_MIRROR);
            for &w in by_x[start..]
                .iter()
                .take_while(|&&w| base[w as usize][0] <= m[0] + MIRROR_TOLERANCE)
            {
                let q = base[w as usize];
                let d2: f64 = (0..3).map(|a| (q[a] - m[a]).powi(2)).sum();
                if d2 <= best.0 {
                    best = (d2, w);
                }
            }
            best.1
        })
        .collect()
}

#[cfg(test)]
mod tests;
