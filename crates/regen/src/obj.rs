//! Wavefront OBJ output.
//!
//! `face.obj` holds `v` (positions), `vn` (normals), `vt` (texture
//! coordinates, when there are any) and 1-based `f v/vt/vn` triangles. OBJ's
//! texture origin is the bottom-left corner, so `vt = (u, 1 − v)` of glTF's.
//!
//! With a photo, two more files go next to it: `face.mtl` (material `photo`
//! with `map_Kd face_texture.png|jpg`, material `skin` with the neutral skin
//! colour, see [`crate::photo`]) and the photo itself, `face_texture.png` or
//! `.jpg`, copied byte for byte. The triangles the photo saw use `photo`, the
//! others `skin`. All files are committed together ([`kfm_io::Transaction`]):
//! each is staged as a temporary file, then all are renamed, and when any step
//! fails every path is left as it was.

use crate::photo::{Photo, PhotoFormat, project_photo};
use crate::{FaceMesh, RegenError};
use kfm_io::{Durability, Transaction};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// The stem the side files of `path` are named after.
fn stem_of(path: &Path) -> String {
    path.file_stem()
        .map_or_else(|| "face".into(), |s| s.to_string_lossy().into_owned())
}

/// The files an OBJ at `path` writes besides itself: with a photo of
/// `format`, `{stem}.mtl` and `{stem}_texture.{png|jpg}` next to it; none
/// without. For guards that must check every output before anything is written.
#[must_use]
pub fn obj_side_files(path: &Path, photo: Option<PhotoFormat>) -> Vec<PathBuf> {
    photo.map_or_else(Vec::new, |format| {
        let (texture, mtl) = side_paths(path, format);
        vec![texture, mtl]
    })
}

/// The texture and the material file of an OBJ at `path`.
fn side_paths(path: &Path, format: PhotoFormat) -> (PathBuf, PathBuf) {
    let stem = stem_of(path);
    (
        path.with_file_name(format!("{stem}_texture.{}", format.extension())),
        path.with_file_name(format!("{stem}.mtl")),
    )
}

/// The files of a mesh as OBJ at `path` (see the module docs) and their
/// bytes, the side files of [`obj_side_files`] first and the OBJ last;
/// nothing is written.
///
/// # Errors
/// [`RegenError::NoCamera`] when a photo is given for a mesh without a camera.
pub fn obj_files(
    path: &Path,
    mesh: &FaceMesh,
    photo: Option<&Photo>,
) -> Result<Vec<(PathBuf, Vec<u8>)>, RegenError> {
    let stem = stem_of(path);
    let mut files = Vec::new();
    let mut uvs = mesh.uvs().map(<[_]>::to_vec);
    let mut textured = None;
    let mut mtl_name = None;
    if let Some(photo) = photo {
        let projection = project_photo(mesh, photo)?;
        let (texture_path, mtl_path) = side_paths(path, photo.format());
        let texture_name = texture_path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        files.push((texture_path, photo.encoded().to_vec()));
        let skin = projection.skin().map(|c| f64::from(c) / 255.0);
        let mut mtl = Vec::new();
        writeln!(
            mtl,
            "# kfm-regen: the photo for the triangles it saw, skin colour elsewhere"
        )
        .and_then(|()| {
            writeln!(
                mtl,
                "newmtl photo\nKa 0 0 0\nKd 1 1 1\nKs 0 0 0\nillum 1\nmap_Kd {texture_name}\n"
            )
        })
        .and_then(|()| {
            writeln!(
                mtl,
                "newmtl skin\nKa 0 0 0\nKd {:.4} {:.4} {:.4}\nKs 0 0 0\nillum 1",
                skin[0], skin[1], skin[2]
            )
        })
        .map_err(|source| RegenError::Write {
            path: mtl_path.clone(),
            source,
        })?;
        files.push((mtl_path, mtl));
        uvs = Some(projection.uvs().to_vec());
        textured = Some(projection.textured().to_vec());
        mtl_name = Some(format!("{stem}.mtl"));
    }
    let mut body = Vec::new();
    write_body(
        &mut body,
        mesh,
        uvs.as_deref(),
        textured.as_deref(),
        mtl_name.as_deref(),
    )
    .map_err(|source| RegenError::Write {
        path: path.to_path_buf(),
        source,
    })?;
    files.push((path.to_path_buf(), body));
    Ok(files)
}

/// Writes a mesh as OBJ at `path`, textured with `photo` when given (see the
/// module docs), durably, and returns the files written (the OBJ last).
///
/// # Errors
/// [`RegenError::NoCamera`] when a photo is given for a mesh without a camera;
/// [`RegenError::Write`] naming the file that could not be written (after
/// which every path is as it was).
pub fn write_obj(
    path: &Path,
    mesh: &FaceMesh,
    photo: Option<&Photo>,
) -> Result<Vec<PathBuf>, RegenError> {
    write_obj_with(path, mesh, photo, Durability::Sync)
}

/// [`write_obj`] with a choice of [`Durability`] (batch runs skip the fsync).
///
/// # Errors
/// As [`write_obj`].
pub fn write_obj_with(
    path: &Path,
    mesh: &FaceMesh,
    photo: Option<&Photo>,
    durability: Durability,
) -> Result<Vec<PathBuf>, RegenError> {
    let mut tx = Transaction::new(durability);
    for (file, bytes) in obj_files(path, mesh, photo)? {
        tx.stage_bytes(&file, &bytes)?;
    }
    Ok(tx.commit()?)
}

fn write_body(
    w: &mut dyn Write,
    mesh: &FaceMesh,
    uvs: Option<&[[f32; 2]]>,
    textured: Option<&[bool]>,
    mtl: Option<&str>,
) -> io::Result<()> {
    writeln!(
        w,
        "# kfm-regen {}: {} vertices, {} triangles",
        env!("CARGO_PKG_VERSION"),
        mesh.positions().len(),
        mesh.triangles().len()
    )?;
    if let Some(mtl) = mtl {
        writeln!(w, "mtllib {mtl}")?;
    }
    writeln!(w, "o face")?;
    for p in mesh.positions() {
        writeln!(w, "v {} {} {}", p[0], p[1], p[2])?;
    }
    for n in mesh.normals() {
        writeln!(w, "vn {} {} {}", n[0], n[1], n[2])?;
    }
    if let Some(uvs) = uvs {
        for t in uvs {
            writeln!(w, "vt {} {}", t[0], 1.0 - t[1])?;
        }
    }
    let face = |w: &mut dyn Write, t: &[u32; 3]| -> io::Result<()> {
        let [a, b, c] = t.map(|i| i + 1);
        if uvs.is_some() {
            writeln!(w, "f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}")
        } else {
            writeln!(w, "f {a}//{a} {b}//{b} {c}//{c}")
        }
    };
    match textured {
        Some(lit) => {
            for (name, want) in [("photo", true), ("skin", false)] {
                writeln!(w, "usemtl {name}")?;
                for (t, _) in mesh
                    .triangles()
                    .iter()
                    .zip(lit)
                    .filter(|(_, l)| **l == want)
                {
                    face(w, t)?;
                }
            }
        }
        None => {
            for t in mesh.triangles() {
                face(w, t)?;
            }
        }
    }
    Ok(())
}
