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
//! others `skin`. Each file is written atomically; the OBJ goes last, and when
//! any write fails the files already written are removed again.

use crate::atomic::{remove_quietly, write_atomically};
use crate::photo::{Photo, project_photo};
use crate::{FaceMesh, RegenError};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// Writes a mesh as OBJ at `path`, textured with `photo` when given (see the
/// module docs), and returns the files written (the OBJ last), so a caller that
/// must undo the write knows exactly what to remove.
///
/// # Errors
/// [`RegenError::NoCamera`] when a photo is given for a mesh without a camera;
/// [`RegenError::Write`] naming the file that could not be written (after
/// which none of the outputs exist).
pub fn write_obj(
    path: &Path,
    mesh: &FaceMesh,
    photo: Option<&Photo>,
) -> Result<Vec<PathBuf>, RegenError> {
    let stem = path
        .file_stem()
        .map_or_else(|| "face".into(), |s| s.to_string_lossy().into_owned());
    let sibling = |name: String| -> PathBuf { path.with_file_name(name) };
    let mut written: Vec<PathBuf> = Vec::new();
    let result = (|| {
        let mut textured = None;
        let mut uvs = mesh.uvs().map(<[_]>::to_vec);
        let mut mtl_name = None;
        if let Some(photo) = photo {
            let projection = project_photo(mesh, photo)?;
            let texture_name = format!("{stem}_texture.{}", photo.format().extension());
            let texture_path = sibling(texture_name.clone());
            write_atomically(&texture_path, |w| w.write_all(photo.encoded()))?;
            written.push(texture_path);
            let mtl = format!("{stem}.mtl");
            let mtl_path = sibling(mtl.clone());
            let skin = projection.skin().map(|c| f64::from(c) / 255.0);
            write_atomically(&mtl_path, |w| {
                writeln!(
                    w,
                    "# kfm-regen: the photo for the triangles it saw, skin colour elsewhere"
                )?;
                writeln!(
                    w,
                    "newmtl photo\nKa 0 0 0\nKd 1 1 1\nKs 0 0 0\nillum 1\nmap_Kd {texture_name}\n"
                )?;
                writeln!(
                    w,
                    "newmtl skin\nKa 0 0 0\nKd {:.4} {:.4} {:.4}\nKs 0 0 0\nillum 1",
                    skin[0], skin[1], skin[2]
                )
            })?;
            written.push(mtl_path);
            uvs = Some(projection.uvs().to_vec());
            textured = Some(projection.textured().to_vec());
            mtl_name = Some(mtl);
        }
        write_atomically(path, |w| {
            write_body(
                w,
                mesh,
                uvs.as_deref(),
                textured.as_deref(),
                mtl_name.as_deref(),
            )
        })
    })();
    match result {
        Ok(()) => {
            written.push(path.to_path_buf());
            Ok(written)
        }
        Err(e) => {
            remove_quietly(&written);
            Err(e)
        }
    }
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
