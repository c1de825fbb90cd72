//! Databases read from OBJ files: any folder `identity/expression.obj`, and
//! the shared assembly of a grid of OBJ files into a [`TemplateDb`].
//!
//! Assembly reads the meshes in parallel, requires every mesh to have the
//! first mesh's vertex count and triangles (the correspondence the path
//! search relies on), and normalises the frame the way the database type
//! promises: positions are taken in the file's axes (+y up, +z out of the
//! face), translated by one vector so that the bounding box of mesh (0, 0) is
//! centred on the origin, and — when the outer inter-ocular distance
//! (landmarks 36, 45) of mesh (0, 0) is not between 3 and 30 cm, i.e. the
//! data are not in metres — scaled by the power of ten that brings it there
//! (millimetres, centimetres, decimetres).
//!
//! Vertices that no triangle uses are dropped and the rest renumbered in
//! order (triangles, texture coordinates, landmark indices and every mesh's
//! positions follow), before the frame is normalised: a glTF importer such as
//! Blender's drops such a vertex and renumbers those after it, so every
//! landmark index above it would name another vertex of the imported mesh.
//! A landmark on such a vertex is refused. The databases' vertex numbering is
//! therefore the files' with the unused vertices left out.

use crate::landmark_file::read_landmark_indices;
use crate::obj::{ObjMesh, read_obj};
use crate::{Progress, TemplateDb, TemplateError};
use rayon::prelude::*;
use std::cmp::Ordering;
use std::path::{Path, PathBuf};

/// A grid of mesh files, identity-major.
#[derive(Debug, Clone)]
pub(crate) struct MeshFiles {
    pub identity_names: Vec<String>,
    pub expression_names: Vec<String>,
    /// `files[i * E + e]` is mesh (i, e).
    pub files: Vec<PathBuf>,
}

/// Orders names so that embedded numbers compare by value (`pose_2` before `pose_10`).
pub(crate) fn natural_cmp(a: &str, b: &str) -> Ordering {
    fn chunks(s: &str) -> Vec<(bool, &str)> {
        let mut out = Vec::new();
        let mut start = 0;
        let b = s.as_bytes();
        for i in 1..=b.len() {
            if i == b.len() || b[i].is_ascii_digit() != b[start].is_ascii_digit() {
                out.push((b[start].is_ascii_digit(), &s[start..i]));
                start = i;
            }
        }
        out
    }
    let (ca, cb) = (chunks(a), chunks(b));
    for (x, y) in ca.iter().zip(&cb) {
        let o = match (x, y) {
            ((true, p), (true, q)) => {
                let (p, q) = (p.trim_start_matches('0'), q.trim_start_matches('0'));
                p.len().cmp(&q.len()).then_with(|| p.cmp(q))
            }
            ((_, p), (_, q)) => p.cmp(q),
        };
        if o != Ordering::Equal {
            return o;
        }
    }
    ca.len().cmp(&cb.len()).then_with(|| a.cmp(b))
}

/// Version of the assembly of OBJ files into a database: part of the
/// prepared caches' key of the OBJ and FaceWarehouse sources, bumped when the
/// same files would be assembled into a different database (2: unused
/// vertices are dropped).
pub(crate) const ASSEMBLY_VERSION: u32 = 2;

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> TemplateError + '_ {
    move |source| TemplateError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Sorted entries of `dir` that pass `keep`, as (name, path).
pub(crate) fn list(
    dir: &Path,
    keep: impl Fn(&Path) -> bool,
) -> Result<Vec<(String, PathBuf)>, TemplateError> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(io(dir))? {
        let path = entry.map_err(io(dir))?.path();
        if keep(&path) {
            if let Some(name) = path.file_name().and_then(|n| n.to_str()) {
                out.push((name.to_owned(), path.clone()));
            }
        }
    }
    out.sort_by(|a, b| natural_cmp(&a.0, &b.0));
    Ok(out)
}

fn is_obj(p: &Path) -> bool {
    p.is_file()
        && p.extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case("obj"))
}

/// The mesh files of an OBJ folder `root/identity/expression.obj`: identities
/// are the sub-folders holding OBJ files, in natural order; expressions are
/// the first identity's OBJ file stems in natural order, `neutral` first when
/// there is one; every identity must have exactly those.
///
/// # Errors
/// [`TemplateError::Missing`] naming the folder or the missing file.
pub(crate) fn obj_folder_files(root: &Path) -> Result<MeshFiles, TemplateError> {
    let identities: Vec<(String, PathBuf)> = list(root, |p| p.is_dir())?
        .into_iter()
        .filter(|(_, p)| list(p, is_obj).is_ok_and(|l| !l.is_empty()))
        .collect();
    let Some((first_name, first_dir)) = identities.first() else {
        return Err(TemplateError::Missing {
            path: root.to_path_buf(),
            reason: "no identity folders with OBJ files (expected identity/expression.obj)".into(),
        });
    };
    let stem = |p: &Path| {
        p.file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("")
            .to_owned()
    };
    let mut expression_names: Vec<String> = list(first_dir, is_obj)?
        .iter()
        .map(|(_, p)| stem(p))
        .collect();
    if let Some(k) = expression_names
        .iter()
        .position(|n| n.eq_ignore_ascii_case("neutral"))
    {
        let n = expression_names.remove(k);
        expression_names.insert(0, n);
    }
    let mut files = Vec::with_capacity(identities.len() * expression_names.len());
    for (name, dir) in &identities {
        let present: Vec<String> = list(dir, is_obj)?.iter().map(|(_, p)| stem(p)).collect();
        for e in &expression_names {
            let path = dir.join(format!("{e}.obj"));
            let found = present.iter().find(|p| p.eq_ignore_ascii_case(e));
            match found {
                Some(p) => files.push(dir.join(format!("{p}.{}", extension_of(dir, p)))),
                None => {
                    return Err(TemplateError::Missing {
                        path,
                        reason: format!("missing: identity `{first_name}` has expression `{e}`"),
                    });
                }
            }
        }
        if let Some(extra) = present
            .iter()
            .find(|p| !expression_names.iter().any(|e| e.eq_ignore_ascii_case(p)))
        {
            return Err(TemplateError::Missing {
                path: dir.join(format!("{extra}.obj")),
                reason: format!(
                    "unexpected: identity `{first_name}` has no expression `{extra}` (of `{name}`)"
                ),
            });
        }
    }
    Ok(MeshFiles {
        identity_names: identities.into_iter().map(|(n, _)| n).collect(),
        expression_names,
        files,
    })
}

/// The extension spelling of `dir/stem.*obj` as it is on disk.
fn extension_of(dir: &Path, stem: &str) -> String {
    ["obj", "OBJ", "Obj"]
        .into_iter()
        .find(|e| dir.join(format!("{stem}.{e}")).is_file())
        .unwrap_or("obj")
        .to_owned()
}

/// Reads every mesh of `grid` and assembles the database.
///
/// # Errors
/// The first error of any file (I/O, parse, topology), or of the landmark file.
pub(crate) fn assemble(
    name: String,
    source: String,
    grid: &MeshFiles,
    landmarks: &Path,
    progress: &dyn Progress,
) -> Result<TemplateDb, TemplateError> {
    progress.stage("reading OBJ meshes", grid.files.len() as u64);
    let Some(first_path) = grid.files.first() else {
        return Err(TemplateError::Inconsistent(format!("{source}: no meshes")));
    };
    let ObjMesh {
        positions: first,
        triangles,
        uvs,
    } = read_obj(first_path)?;
    progress.advance(1);
    let nv = first.len();
    let landmark_vertices = read_landmark_indices(landmarks, nv)?;
    check_spread(&first, &landmark_vertices, landmarks)?;
    let rest: Vec<Vec<[f32; 3]>> = grid.files[1..]
        .par_iter()
        .map(|path| {
            let mesh = read_obj(path)?;
            let differ = |reason: String| TemplateError::Topology {
                path: path.clone(),
                reference: first_path.clone(),
                reason,
            };
            if mesh.positions.len() != nv {
                return Err(differ(format!(
                    "{} vertices, not {nv}",
                    mesh.positions.len()
                )));
            }
            if mesh.triangles != triangles {
                let k = mesh
                    .triangles
                    .iter()
                    .zip(&triangles)
                    .position(|(a, b)| a != b)
                    .unwrap_or(triangles.len().min(mesh.triangles.len()));
                return Err(differ(if mesh.triangles.len() == triangles.len() {
                    format!(
                        "first difference at triangle {k}: {:?} here, {:?} in the first mesh (both have {} triangles)",
                        mesh.triangles[k],
                        triangles[k],
                        triangles.len()
                    )
                } else {
                    format!(
                        "{} triangles, not {}; first difference at triangle {k}",
                        mesh.triangles.len(),
                        triangles.len()
                    )
                }));
            }
            progress.advance(1);
            Ok(mesh.positions)
        })
        .collect::<Result<_, _>>()?;
    let mut positions = first;
    positions.reserve(rest.len() * nv);
    for mesh in rest {
        positions.extend_from_slice(&mesh);
    }
    let (mut triangles, mut uvs, mut landmark_vertices) = (triangles, uvs, landmark_vertices);
    let nv = drop_unreferenced(
        nv,
        &mut triangles,
        &mut uvs,
        &mut positions,
        &mut landmark_vertices,
        landmarks,
    )?;
    let note = normalise(&mut positions, nv, &landmark_vertices);
    // from_parts knows no files: name the database's source in its message.
    let named = |e: TemplateError| match e {
        TemplateError::Inconsistent(m) => TemplateError::Inconsistent(format!("{source}: {m}")),
        e => e,
    };
    TemplateDb::from_parts(
        name,
        format!("{source}{note}"),
        grid.identity_names.clone(),
        grid.expression_names.clone(),
        triangles,
        uvs,
        nv,
        positions,
        landmark_vertices,
    )
    .map_err(named)
}

/// Drops the vertices of `nv`-vertex meshes that no triangle uses and
/// renumbers the rest in order (see the module docs); returns the new vertex
/// count. `positions` holds any number of meshes of `nv` vertices.
///
/// # Errors
/// [`TemplateError::LandmarkFile`] (naming `landmark_file`) when a landmark
/// is on a vertex no triangle uses.
pub(crate) fn drop_unreferenced(
    nv: usize,
    triangles: &mut [[u32; 3]],
    uvs: &mut Option<Vec<[f32; 2]>>,
    positions: &mut Vec<[f32; 3]>,
    landmarks: &mut [u32; dlm::LANDMARK_COUNT],
    landmark_file: &Path,
) -> Result<usize, TemplateError> {
    let mut used = vec![false; nv];
    for &v in triangles.iter().flatten() {
        used[v as usize] = true;
    }
    if used.iter().all(|&u| u) {
        return Ok(nv);
    }
    if let Some(k) = landmarks.iter().position(|&v| !used[v as usize]) {
        return Err(TemplateError::LandmarkFile {
            path: landmark_file.to_path_buf(),
            reason: format!(
                "landmark {k} is vertex {}, which no triangle of the meshes uses \
                 (importers drop such vertices)",
                landmarks[k]
            ),
        });
    }
    // Old index → new index; kept vertices keep their order.
    let mut new_index = vec![u32::MAX; nv];
    let mut kept = 0u32;
    for (v, _) in used.iter().enumerate().filter(|(_, u)| **u) {
        new_index[v] = kept;
        kept += 1;
    }
    let kept = kept as usize;
    for v in triangles.iter_mut().flatten() {
        *v = new_index[*v as usize];
    }
    for v in landmarks.iter_mut() {
        *v = new_index[*v as usize];
    }
    if let Some(uv) = uvs {
        let mut out = 0;
        for v in 0..nv {
            if used[v] {
                uv[out] = uv[v];
                out += 1;
            }
        }
        uv.truncate(kept);
    }
    // In place, mesh after mesh: a vertex only ever moves to a lower index.
    let meshes = positions.len() / nv;
    let mut out = 0;
    for m in 0..meshes {
        for v in 0..nv {
            if used[v] {
                positions[out] = positions[m * nv + v];
                out += 1;
            }
        }
    }
    positions.truncate(meshes * kept);
    Ok(kept)
}

/// Centres and scales to metres (see the module docs); returns a note for the
/// database's source when it scaled.
pub(crate) fn normalise(
    positions: &mut [[f32; 3]],
    nv: usize,
    landmarks: &[u32; dlm::LANDMARK_COUNT],
) -> String {
    let mesh = &positions[..nv];
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in mesh {
        for c in 0..3 {
            lo[c] = lo[c].min(f64::from(p[c]));
            hi[c] = hi[c].max(f64::from(p[c]));
        }
    }
    let centre: [f64; 3] = std::array::from_fn(|c| 0.5 * (lo[c] + hi[c]));
    let (a, b) = (
        mesh[landmarks[dlm::scheme::OUTER_EYE_RIGHT] as usize],
        mesh[landmarks[dlm::scheme::OUTER_EYE_LEFT] as usize],
    );
    let eyes = (0..3)
        .map(|c| f64::from(a[c] - b[c]).powi(2))
        .sum::<f64>()
        .sqrt();
    let mut scale = 1.0f64;
    if eyes > 0.0 {
        while eyes * scale > 0.3 {
            scale /= 10.0;
        }
        while eyes * scale < 0.03 {
            scale *= 10.0;
        }
    }
    for p in positions.iter_mut() {
        for c in 0..3 {
            p[c] = ((f64::from(p[c]) - centre[c]) * scale) as f32;
        }
    }
    if scale == 1.0 {
        String::new()
    } else {
        format!(" (scaled ×{scale} to metres)")
    }
}

/// Refuses a landmark set that is degenerate on the first mesh: fewer than
/// three distinct points, or all of them on one line (no shape to fit to).
/// With the centred points' scatter matrix S = Σ (p − p̄)(p − p̄)ᵀ and its
/// eigenvalues λ₁ ≥ λ₂ ≥ λ₃, the set is degenerate when λ₂ ≤ 10⁻¹⁰·λ₁.
fn check_spread(
    mesh: &[[f32; 3]],
    landmarks: &[u32; dlm::LANDMARK_COUNT],
    file: &Path,
) -> Result<(), TemplateError> {
    use nalgebra::{Matrix3, Vector3};
    let points: Vec<Vector3<f64>> = landmarks
        .iter()
        .map(|&v| Vector3::from(mesh[v as usize].map(f64::from)))
        .collect();
    let mean = points.iter().sum::<Vector3<f64>>() / points.len() as f64;
    let scatter: Matrix3<f64> = points
        .iter()
        .map(|p| (p - mean) * (p - mean).transpose())
        .sum();
    let mut eig: Vec<f64> = scatter.symmetric_eigenvalues().iter().copied().collect();
    eig.sort_by(|a, b| b.total_cmp(a));
    let distinct = {
        let mut v: Vec<u32> = landmarks.to_vec();
        v.sort_unstable();
        v.dedup();
        v.len()
    };
    // The positions are finite (the OBJ reader refuses others): no NaN here.
    if distinct < 3 || eig[1] <= 1e-10 * eig[0] {
        return Err(TemplateError::LandmarkFile {
            path: file.to_path_buf(),
            reason: format!(
                "the 68 landmarks are degenerate on the first mesh ({distinct} distinct vertices{}): \
                 they must span a face",
                if distinct >= 3 {
                    ", all on one line"
                } else {
                    ""
                }
            ),
        });
    }
    Ok(())
}
