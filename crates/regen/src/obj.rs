//! Wavefront OBJ output.
//!
//! `face.obj` holds `v` (positions), `vn` (normals), `vt` (texture
//! coordinates, when there are any) and 1-based `f v/vt/vn` triangles. OBJ's
//! texture origin is the bottom-left corner, so `vt = (u, 1 − v)` of glTF's.
//!
//! With a photo, two more files go next to it: `face_texture.png`, the photo
//! baked into the head's cylindrical layout ([`crate::bake`], the texture the
//! glb embeds), and `face.mtl` with the one material `face` (`map_Kd
//! face_texture.png`). The `v` lines stay one per mesh vertex (landmark
//! indices hold); the `vt` lines are the layout's coordinates, seam copies
//! included, and each `f v/vt/vn` corner names its own `vt` (u past 1 at the
//! seam: the texture repeats in u). The model's extra parts (eyeballs,
//! teeth, …) follow the face as groups of their own (`g left_eye_iris`),
//! their `v` lines after the face's, with flat `part_<material>` materials
//! in the `.mtl` when there is one. All files are committed together ([`kfm_io::Transaction`]):
//! each is staged as a temporary file, then all are renamed, and when any step
//! fails every path is left as it was.

use crate::bake::{UvLayout, bake_mesh};
use crate::photo::{Photo, PhotoFormat};
use crate::{FaceMesh, RegenError};
use kfm_io::{Durability, Transaction};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// The stem the side files of `path` are named after.
fn stem_of(path: &Path) -> String {
    path.file_stem()
        .map_or_else(|| "face".into(), |s| s.to_string_lossy().into_owned())
}

/// The files an OBJ at `path` writes besides itself: with a photo,
/// `{stem}.mtl` and `{stem}_texture.png` (the baked texture, PNG whatever the
/// photo's `format`) next to it; none without. For guards that must check
/// every output before anything is written.
#[must_use]
pub fn obj_side_files(path: &Path, photo: Option<PhotoFormat>) -> Vec<PathBuf> {
    photo.map_or_else(Vec::new, |_| {
        let (texture, mtl) = side_paths(path);
        vec![texture, mtl]
    })
}

/// The texture and the material file of an OBJ at `path`.
fn side_paths(path: &Path) -> (PathBuf, PathBuf) {
    let stem = stem_of(path);
    (
        path.with_file_name(format!("{stem}_texture.png")),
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
    let baked = photo.map(|p| bake_mesh(mesh, p)).transpose()?;
    obj_files_with_texture(path, mesh, baked.as_ref())
}

/// [`obj_files`] with the photo already baked onto `mesh` ([`bake_mesh`]),
/// for a caller that shows the same texture elsewhere (the preview) and
/// bakes it once.
///
/// # Errors
/// [`RegenError::TextureMismatch`] when `texture` was baked onto another
/// mesh ([`crate::bake::BakedTexture::check`]).
pub fn obj_files_with_texture(
    path: &Path,
    mesh: &FaceMesh,
    texture: Option<&crate::bake::BakedTexture>,
) -> Result<Vec<(PathBuf, Vec<u8>)>, RegenError> {
    let stem = stem_of(path);
    let mut files = Vec::new();
    let mut layout = None;
    let mut mtl_name = None;
    if let Some(baked) = texture {
        baked.check(mesh)?;
        let (texture_path, mtl_path) = side_paths(path);
        let texture_name = texture_path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        files.push((texture_path, baked.png.clone()));
        let mut mtl = Vec::new();
        writeln!(
            mtl,
            "# kfm-regen: the photo baked into the head's cylindrical layout\n\
             newmtl face\nKa 0 0 0\nKd 1 1 1\nKs 0 0 0\nillum 1\nmap_Kd {texture_name}"
        )
        .and_then(|()| part_materials(&mut mtl, mesh, baked.skin))
        .map_err(|source| RegenError::Write {
            path: mtl_path.clone(),
            source,
        })?;
        files.push((mtl_path, mtl));
        layout = Some(&baked.layout);
        mtl_name = Some(format!("{stem}.mtl"));
    }
    let mut body = Vec::new();
    write_body(&mut body, mesh, layout, mtl_name.as_deref()).map_err(|source| {
        RegenError::Write {
            path: path.to_path_buf(),
            source,
        }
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

/// The material of each part material the mesh uses (`part_<name>`, flat colour).
fn part_materials(w: &mut dyn Write, mesh: &FaceMesh, skin: [u8; 3]) -> io::Result<()> {
    let mut done = Vec::new();
    for p in mesh.parts() {
        let m = p.material();
        if done.contains(&m) {
            continue;
        }
        done.push(m);
        let c = if m == model::PartMaterial::Skin {
            skin
        } else {
            m.colour()
        }
        .map(|v| f32::from(v) / 255.0);
        writeln!(
            w,
            "newmtl part_{}\nKa 0 0 0\nKd {} {} {}\nKs 0 0 0\nillum 1",
            m.name(),
            c[0],
            c[1],
            c[2]
        )?;
    }
    Ok(())
}

/// The parts after the face: a group each (`g left_eye_iris`, …) with its
/// own `v`/`vn` lines, numbered after the face's, and its material when
/// there is a material file.
fn write_parts(w: &mut dyn Write, mesh: &FaceMesh, mtl: bool) -> io::Result<()> {
    let mut offset = mesh.positions().len() as u32;
    for p in mesh.parts() {
        writeln!(w, "g {}", p.name().replace(' ', "_"))?;
        if mtl {
            writeln!(w, "usemtl part_{}", p.material().name())?;
        }
        for q in p.positions() {
            writeln!(w, "v {} {} {}", q[0], q[1], q[2])?;
        }
        for n in p.normals() {
            writeln!(w, "vn {} {} {}", n[0], n[1], n[2])?;
        }
        for t in p.triangles() {
            let [a, b, c] = t.map(|i| i + offset + 1);
            writeln!(w, "f {a}//{a} {b}//{b} {c}//{c}")?;
        }
        offset += p.positions().len() as u32;
    }
    Ok(())
}

fn write_body(
    w: &mut dyn Write,
    mesh: &FaceMesh,
    layout: Option<&UvLayout>,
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
    match layout {
        Some(layout) => {
            for t in layout.uvs() {
                writeln!(w, "vt {} {}", t[0], 1.0 - t[1])?;
            }
            writeln!(w, "usemtl face")?;
            // Layout index k ≥ n is a seam copy of vertex duplicates[k − n].
            let n = mesh.positions().len();
            let vertex = |k: u32| -> u32 {
                if (k as usize) < n {
                    k
                } else {
                    layout.duplicates()[k as usize - n]
                }
            };
            for t in layout.triangles() {
                let [a, b, c] = t.map(|k| (vertex(k) + 1, k + 1));
                writeln!(
                    w,
                    "f {}/{}/{} {}/{}/{} {}/{}/{}",
                    a.0, a.1, a.0, b.0, b.1, b.0, c.0, c.1, c.0
                )?;
            }
        }
        None => {
            let uvs = mesh.uvs();
            if let Some(uvs) = uvs {
                for t in uvs {
                    writeln!(w, "vt {} {}", t[0], 1.0 - t[1])?;
                }
            }
            for t in mesh.triangles() {
                let [a, b, c] = t.map(|i| i + 1);
                if uvs.is_some() {
                    writeln!(w, "f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}")?;
                } else {
                    writeln!(w, "f {a}//{a} {b}//{b} {c}//{c}")?;
                }
            }
        }
    }
    write_parts(w, mesh, mtl.is_some())
}
