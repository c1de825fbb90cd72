//! The prepared cache: a template database in one file that loads in
//! milliseconds by memory-mapping it.
//!
//! # Format (version [`FORMAT_VERSION`])
//!
//! A 128-byte header of sixteen native-endian u64 words, then sections, each
//! starting at a multiple of 64 bytes (so the map can be cast in place):
//!
//! | word | holds |
//! |---|---|
//! | 0 | magic `KFMTPLDB` |
//! | 1 | format version |
//! | 2 | byte-order mark `0x0102030405060708` |
//! | 3, 4, 5, 6 | identities `I`, expressions `E`, vertices `V`, triangles `T` |
//! | 7 | 1 when the file has texture coordinates |
//! | 8 | length of the metadata section |
//! | 9 | length of the file |
//! | 10 | checksum of the positions section |
//! | 11 | length of the parts section (bytes; 0 without parts) |
//! | 12–14 | zero |
//! | 15 | checksum of the header (with this word zero), metadata, triangles, uvs, landmarks and parts |
//!
//! Sections: metadata (JSON: name, source, identity and expression names, the
//! 68 landmark vertices, the key of the spec it was prepared from, and per
//! extra part its name, material and counts), triangles
//! (`T × 3` u32), uvs (`V × 2` f32, when present), landmarks (`I·E × 68 × 3`
//! f64), positions (`I·E × V × 3` f32, identity-major), parts (per part in
//! the metadata's order: its triangles `× 3` u32, welded pairs `× 2` u32,
//! identities `I × m × 3` f32, expression offsets `E × m × 3` f32; see
//! [`model::FacePart`]). Version 2 added the parts.
//!
//! # What opening checks, and what it does not
//!
//! Opening checks the magic, the version, the byte order, that the file is
//! exactly as long as its header implies (so truncation is always caught),
//! the checksum over everything except the positions, every count and index,
//! and that the landmarks of the first and the last mesh are the positions at
//! the landmark vertices. It does **not** hash the positions: at the paper's
//! scale they are 414 MB, and hashing them would cost more than the 50 ms
//! load budget and page the whole file into memory (the mapped database
//! otherwise stays far below 300 MB resident). [`verify_cache`] checks the
//! positions checksum too; kfm runs it right after writing a cache.

use crate::checksum::{Checksum, checksum};
use crate::{Progress, TemplateDb, TemplateError};
use dlm::LANDMARK_COUNT;
use memmap2::Mmap;
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::Write;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Version of the prepared-cache format this build reads and writes.
pub const FORMAT_VERSION: u64 = 2;
const MAGIC: [u8; 8] = *b"KFMTPLDB";
const BYTE_ORDER: u64 = 0x0102_0304_0506_0708;
const HEADER: usize = 128;
const ALIGN: usize = 64;
const SEED_META: u64 = 0x6b66_6d2d_6d65_7461;
const SEED_POSITIONS: u64 = 0x6b66_6d2d_706f_7373;

#[derive(Serialize, Deserialize)]
struct Metadata {
    name: String,
    source: String,
    identity_names: Vec<String>,
    expression_names: Vec<String>,
    landmark_vertices: Vec<u32>,
    #[serde(default)]
    key: String,
    #[serde(default)]
    parts: Vec<PartMeta>,
}

/// What the metadata records of an extra part (its data are in the parts section).
#[derive(Serialize, Deserialize)]
struct PartMeta {
    name: String,
    material: model::PartMaterial,
    vertices: usize,
    triangles: usize,
    welded: usize,
}

impl PartMeta {
    /// Bytes of the part in the parts section, for `meshes` = I + E.
    fn bytes(&self, meshes: usize) -> Option<usize> {
        let words = self
            .triangles
            .checked_mul(3)?
            .checked_add(self.welded.checked_mul(2)?)?
            .checked_add(meshes.checked_mul(self.vertices)?.checked_mul(3)?)?;
        words.checked_mul(4)
    }
}

/// The parts section of `parts` (module docs).
fn parts_bytes(parts: &[model::FacePart]) -> Vec<u8> {
    let mut out = Vec::new();
    for p in parts {
        out.extend_from_slice(bytemuck::cast_slice(p.triangles()));
        for &(a, b) in p.welded() {
            out.extend_from_slice(&a.to_ne_bytes());
            out.extend_from_slice(&b.to_ne_bytes());
        }
        out.extend_from_slice(bytemuck::cast_slice(p.identities()));
        out.extend_from_slice(bytemuck::cast_slice(p.expressions()));
    }
    out
}

/// Reads the parts section back (`None` when it does not match the metadata).
fn read_parts(
    metas: Vec<PartMeta>,
    bytes: &[u8],
    ni: usize,
    ne: usize,
) -> Result<Vec<model::FacePart>, String> {
    let mut at = 0usize;
    let mut take = |n: usize| -> Result<&[u8], String> {
        let end = at
            .checked_add(n)
            .filter(|&e| e <= bytes.len())
            .ok_or("the parts section is shorter than its metadata says")?;
        let s = &bytes[at..end];
        at = end;
        Ok(s)
    };
    let words = |b: &[u8]| -> Vec<u32> {
        b.chunks_exact(4)
            .map(|c| u32::from_ne_bytes([c[0], c[1], c[2], c[3]]))
            .collect()
    };
    let vec3 = |w: Vec<u32>| -> Vec<[f32; 3]> {
        w.chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]].map(f32::from_bits))
            .collect()
    };
    let mut parts = Vec::with_capacity(metas.len());
    for m in metas {
        let too_big = || format!("part {}: sizes overflow", m.name);
        let t = words(take(m.triangles.checked_mul(12).ok_or_else(too_big)?)?);
        let w = words(take(m.welded.checked_mul(8).ok_or_else(too_big)?)?);
        let ids = vec3(words(take(
            (ni * m.vertices).checked_mul(12).ok_or_else(too_big)?,
        )?));
        let exs = vec3(words(take(
            (ne * m.vertices).checked_mul(12).ok_or_else(too_big)?,
        )?));
        let triangles = t.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        let welded = w.chunks_exact(2).map(|c| (c[0], c[1])).collect();
        parts.push(model::FacePart::try_new(
            m.name, m.material, m.vertices, triangles, ids, exs, welded,
        )?);
    }
    if at != bytes.len() {
        return Err("the parts section is longer than its metadata says".into());
    }
    Ok(parts)
}

/// Byte ranges of the sections of a cache with the given counts.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Layout {
    metadata: Range<usize>,
    triangles: Range<usize>,
    uvs: Range<usize>,
    landmarks: Range<usize>,
    positions: Range<usize>,
    parts: Range<usize>,
    total: usize,
}

impl Layout {
    /// `None` when the sizes overflow.
    fn new(
        meshes: u64,
        vertices: u64,
        triangles: u64,
        uvs: bool,
        metadata: u64,
        parts: u64,
    ) -> Option<Self> {
        let mut at = HEADER;
        let mut section = |bytes: u64| -> Option<Range<usize>> {
            let start = at.checked_next_multiple_of(ALIGN)?;
            let end = start.checked_add(usize::try_from(bytes).ok()?)?;
            at = end;
            Some(start..end)
        };
        let metadata = section(metadata)?;
        let triangles = section(triangles.checked_mul(12)?)?;
        let uvs = section(if uvs { vertices.checked_mul(8)? } else { 0 })?;
        let landmarks = section(meshes.checked_mul(LANDMARK_COUNT as u64 * 24)?)?;
        let positions = section(meshes.checked_mul(vertices)?.checked_mul(12)?)?;
        let parts = section(parts)?;
        Some(Self {
            metadata,
            triangles,
            uvs,
            landmarks,
            positions,
            parts,
            total: at,
        })
    }
}

fn header_bytes(words: &[u64; 16]) -> [u8; HEADER] {
    let mut out = [0u8; HEADER];
    for (chunk, w) in out.chunks_exact_mut(8).zip(words) {
        chunk.copy_from_slice(&w.to_ne_bytes());
    }
    out
}

fn meta_checksum(header: &[u8; HEADER], sections: [&[u8]; 5]) -> u64 {
    let mut c = Checksum::new(SEED_META);
    let mut h = *header;
    h[120..].fill(0);
    c.update(&h);
    for s in sections {
        c.update(s);
    }
    c.finish()
}

/// Writes `db` as a prepared cache at `path`, atomically: into a temporary
/// file in the same directory, flushed to disk, then renamed over `path`, so
/// readers see the old file or the complete new one and two processes
/// preparing the same cache at once both leave a valid file. `key` is stored
/// in the metadata (kfm's own caches record the spec they were prepared from).
///
/// # Errors
/// [`TemplateError::Io`] naming the file or the directory.
pub fn write_cache(
    db: &TemplateDb,
    path: &Path,
    key: &str,
    progress: &dyn Progress,
) -> Result<(), TemplateError> {
    let io = |p: &Path| {
        let p = p.to_path_buf();
        move |source| TemplateError::Io { path: p, source }
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    let meta = Metadata {
        name: db.name().to_owned(),
        source: db.source().to_owned(),
        identity_names: db.identity_names().to_vec(),
        expression_names: db.expression_names().to_vec(),
        landmark_vertices: db.landmark_vertices().to_vec(),
        key: key.to_owned(),
        parts: db
            .parts()
            .iter()
            .map(|p| PartMeta {
                name: p.name().to_owned(),
                material: p.material(),
                vertices: p.vertex_count(),
                triangles: p.triangles().len(),
                welded: p.welded().len(),
            })
            .collect(),
    };
    let parts = parts_bytes(db.parts());
    let meta = serde_json::to_vec(&meta).map_err(|e| TemplateError::Io {
        path: path.to_path_buf(),
        source: e.into(),
    })?;
    let meshes = (db.identity_count() * db.expression_count()) as u64;
    let (v, t) = (db.vertex_count() as u64, db.triangles().len() as u64);
    let uvs: &[u8] = db.uvs().map_or(&[], bytemuck::cast_slice);
    let layout = Layout::new(
        meshes,
        v,
        t,
        db.uvs().is_some(),
        meta.len() as u64,
        parts.len() as u64,
    )
    .ok_or_else(|| TemplateError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other("database too large for a cache file"),
    })?;
    let triangles: &[u8] = bytemuck::cast_slice(db.triangles());
    let landmarks: &[u8] = bytemuck::cast_slice(db.landmark_points());
    let positions: &[u8] = bytemuck::cast_slice(db.positions());

    progress.stage("writing the prepared cache", layout.total as u64);
    let mut words = [0u64; 16];
    words[0] = u64::from_ne_bytes(MAGIC);
    words[1] = FORMAT_VERSION;
    words[2] = BYTE_ORDER;
    words[3] = db.identity_count() as u64;
    words[4] = db.expression_count() as u64;
    words[5] = v;
    words[6] = t;
    words[7] = u64::from(db.uvs().is_some());
    words[8] = meta.len() as u64;
    words[9] = layout.total as u64;
    words[10] = checksum(SEED_POSITIONS, positions);
    words[11] = parts.len() as u64;
    words[15] = meta_checksum(
        &header_bytes(&words),
        [&meta, triangles, uvs, landmarks, &parts],
    );

    let mut at = 0usize;
    let mut put = |bytes: &[u8], start: usize, out: &mut dyn Write| -> std::io::Result<()> {
        out.write_all(&vec![0u8; start - at])?;
        for chunk in bytes.chunks(1 << 24) {
            out.write_all(chunk)?;
            progress.advance(chunk.len() as u64);
        }
        at = start + bytes.len();
        Ok(())
    };
    // kfm's one atomic writer: a temporary file next to `path`, fsynced, renamed.
    kfm_io::write_atomically(path, kfm_io::Durability::Sync, |out| {
        put(&header_bytes(&words), 0, out)?;
        put(&meta, layout.metadata.start, out)?;
        put(triangles, layout.triangles.start, out)?;
        put(uvs, layout.uvs.start, out)?;
        put(landmarks, layout.landmarks.start, out)?;
        put(positions, layout.positions.start, out)?;
        put(&parts, layout.parts.start, out)
    })?;
    Ok(())
}

/// The header and layout of a mapped cache, after the cheap checks.
struct Opened {
    map: Arc<Mmap>,
    words: [u64; 16],
    layout: Layout,
}

/// How a cache's bytes are brought into memory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Access {
    /// Memory-mapped: for kfm's own caches, which are only ever replaced by
    /// a rename (a reader's mapping keeps the file it opened).
    Map,
    /// Read into private anonymous memory: for caches the user names, which
    /// someone may truncate or rewrite in place while kfm runs — with a
    /// mapping, reading a page past a truncation raises SIGBUS.
    Copy,
}

fn open(path: &Path, access: Access) -> Result<Opened, TemplateError> {
    let corrupt = |reason: String| TemplateError::CacheCorrupt {
        path: path.to_path_buf(),
        reason,
    };
    let file = File::open(path).map_err(|source| TemplateError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let len = file
        .metadata()
        .map_err(|source| TemplateError::Io {
            path: path.to_path_buf(),
            source,
        })?
        .len();
    if len < HEADER as u64 {
        if len >= 8 {
            // Too short for a header, but say "not a cache" for foreign files.
            let mut magic = [0u8; 8];
            std::io::Read::read_exact(&mut &file, &mut magic).map_err(|source| {
                TemplateError::Io {
                    path: path.to_path_buf(),
                    source,
                }
            })?;
            if magic != MAGIC {
                return Err(TemplateError::NotACache {
                    path: path.to_path_buf(),
                });
            }
        }
        return Err(corrupt(format!(
            "truncated: {len} bytes, the header alone is {HEADER}"
        )));
    }
    let io = |source| TemplateError::Io {
        path: path.to_path_buf(),
        source,
    };
    let map = match access {
        Access::Copy => {
            let size = usize::try_from(len).map_err(|_| corrupt(format!("{len} bytes")))?;
            let mut copy = memmap2::MmapMut::map_anon(size).map_err(io)?;
            std::io::Read::read_exact(&mut &file, &mut copy[..]).map_err(|e| {
                if e.kind() == std::io::ErrorKind::UnexpectedEof {
                    corrupt(format!("shrank below {len} bytes while it was read"))
                } else {
                    io(e)
                }
            })?;
            copy.make_read_only().map_err(io)?
        }
        // SAFETY: the map is only ever read, through bounds-checked slices.
        // Mapped caches are kfm's own, in its cache directory, and never
        // modified in place: they are written to a temporary file and renamed
        // over the old one, so a reader's mapping keeps the complete file it
        // opened. Caches named by the user are copied instead (`Access::Copy`).
        #[allow(unsafe_code)]
        Access::Map => unsafe { Mmap::map(&file) }.map_err(io)?,
    };
    // Every check below is against the map, so a file truncated between the
    // length check above and the mapping is caught here, not by a slice panic.
    if map.len() as u64 != len {
        return Err(corrupt(format!(
            "changed while it was opened ({len} bytes, then {})",
            map.len()
        )));
    }
    let mut words = [0u64; 16];
    for (w, chunk) in words.iter_mut().zip(map[..HEADER].chunks_exact(8)) {
        let mut b = [0u8; 8];
        b.copy_from_slice(chunk);
        *w = u64::from_ne_bytes(b);
    }
    if map[..8] != MAGIC {
        return Err(TemplateError::NotACache {
            path: path.to_path_buf(),
        });
    }
    if words[2] != BYTE_ORDER {
        return Err(TemplateError::CacheByteOrder {
            path: path.to_path_buf(),
        });
    }
    if words[1] != FORMAT_VERSION {
        return Err(TemplateError::CacheStale {
            path: path.to_path_buf(),
            found: words[1],
            expected: FORMAT_VERSION,
        });
    }
    let [_, _, _, ni, ne, v, t, uvs, meta, total, _, parts, ..] = words;
    if ni == 0 || ne == 0 || v == 0 || v > u64::from(u32::MAX) || uvs > 1 {
        return Err(corrupt(format!(
            "header counts {ni} × {ne} × {v} (uvs {uvs})"
        )));
    }
    let layout = ni
        .checked_mul(ne)
        .and_then(|m| Layout::new(m, v, t, uvs == 1, meta, parts))
        .ok_or_else(|| corrupt(format!("header sizes {ni} × {ne} × {v} overflow")))?;
    if layout.total as u64 != len {
        return Err(corrupt(format!(
            "{len} bytes, its header's counts need {} (truncated or overwritten)",
            layout.total
        )));
    }
    if total != len {
        return Err(corrupt(format!(
            "{len} bytes as its counts need, but its length word says {total} (overwritten)"
        )));
    }
    Ok(Opened {
        map: Arc::new(map),
        words,
        layout,
    })
}

/// Opens a prepared cache by memory-mapping it; the positions are read from
/// the file only as they are used.
///
/// # Errors
/// [`TemplateError::Io`] when the file cannot be read,
/// [`TemplateError::NotACache`], [`TemplateError::CacheStale`] for another
/// format version, [`TemplateError::CacheCorrupt`] when it is truncated, a
/// checksum fails or its contents contradict the header (see the module docs
/// for what is checked).
pub fn open_cache(path: &Path) -> Result<TemplateDb, TemplateError> {
    open_cache_as(path, Access::Map).map(|(db, ..)| db)
}

/// [`open_cache`] that reads the file into private memory instead of mapping
/// it (memory: the file's size; time: one sequential read). For cache files
/// someone else may truncate or rewrite in place while the database is in use:
/// a mapped file truncated under a reader kills it with SIGBUS, a copy is
/// unaffected.
///
/// # Errors
/// As [`open_cache`], and [`TemplateError::CacheCorrupt`] when the file
/// shrinks while it is read.
pub fn open_cache_copied(path: &Path) -> Result<TemplateDb, TemplateError> {
    open_cache_as(path, Access::Copy).map(|(db, ..)| db)
}

/// [`open_cache`], also returning the key the cache was prepared under.
pub(crate) fn open_cache_with_key(path: &Path) -> Result<(TemplateDb, String), TemplateError> {
    open_cache_as(path, Access::Map).map(|(db, key, _)| (db, key))
}

/// The database, its key and the stored checksum of its positions.
fn open_cache_as(path: &Path, access: Access) -> Result<(TemplateDb, String, u64), TemplateError> {
    let corrupt = |reason: String| TemplateError::CacheCorrupt {
        path: path.to_path_buf(),
        reason,
    };
    let Opened { map, words, layout } = open(path, access)?;
    let header: [u8; HEADER] = header_bytes(&words);
    let sections = [
        &layout.metadata,
        &layout.triangles,
        &layout.uvs,
        &layout.landmarks,
        &layout.parts,
    ]
    .map(|r| &map[r.clone()]);
    if meta_checksum(&header, sections) != words[15] {
        return Err(corrupt(
            "checksum mismatch in the header, names, topology, landmarks or parts".into(),
        ));
    }
    let meta: Metadata = serde_json::from_slice(sections[0])
        .map_err(|e| corrupt(format!("unreadable metadata: {e}")))?;
    let (ni, ne, nv) = (words[3] as usize, words[4] as usize, words[5] as usize);
    if meta.identity_names.len() != ni || meta.expression_names.len() != ne {
        return Err(corrupt("name counts disagree with the header".into()));
    }
    let landmark_vertices: [u32; LANDMARK_COUNT] =
        meta.landmark_vertices.as_slice().try_into().map_err(|_| {
            corrupt(format!(
                "{} landmark vertices, not {LANDMARK_COUNT}",
                meta.landmark_vertices.len()
            ))
        })?;
    if landmark_vertices.iter().any(|&l| l as usize >= nv) {
        return Err(corrupt("a landmark vertex is out of range".into()));
    }
    let triangles: Vec<[u32; 3]> = bytemuck::cast_slice(sections[1]).to_vec();
    if triangles.iter().flatten().any(|&i| i as usize >= nv) {
        return Err(corrupt("a triangle vertex is out of range".into()));
    }
    let uvs = (words[7] == 1).then(|| bytemuck::cast_slice::<u8, [f32; 2]>(sections[2]).to_vec());
    if meta.parts.iter().any(|p| p.bytes(ni + ne).is_none()) {
        return Err(corrupt("part sizes overflow".into()));
    }
    let parts = read_parts(meta.parts, sections[4], ni, ne).map_err(corrupt)?;
    let db = TemplateDb::from_mapped(
        meta.name,
        meta.source,
        meta.identity_names,
        meta.expression_names,
        triangles,
        uvs,
        nv,
        landmark_vertices,
        Arc::clone(&map),
        layout.positions.clone(),
        layout.landmarks.clone(),
    )
    .with_parts(parts)
    .map_err(|e| corrupt(e.to_string()))?;
    // Spot check of the unhashed positions (first and last mesh only, so the
    // check touches a few pages).
    for (i, e) in [(0, 0), (ni - 1, ne - 1)] {
        let mesh = db.vertices(i, e);
        let agree = db
            .landmarks(i, e)
            .iter()
            .zip(&landmark_vertices)
            .all(|(l, &v)| *l == mesh[v as usize].map(f64::from));
        if !agree {
            return Err(corrupt(format!(
                "positions of mesh ({i}, {e}) disagree with its landmarks"
            )));
        }
    }
    Ok((db, meta.key, words[10]))
}

/// Fully checks a prepared cache, including the checksum of the positions
/// (reads the whole file).
///
/// # Errors
/// As [`open_cache`], and [`TemplateError::CacheCorrupt`] when the positions
/// checksum fails or a position is not finite.
pub fn verify_cache(path: &Path) -> Result<(), TemplateError> {
    verify(path, Access::Map).map(drop)
}

/// [`verify_cache`] of a copy read into memory ([`open_cache_copied`]); returns
/// the verified database.
///
/// # Errors
/// As [`verify_cache`].
pub fn verify_cache_copied(path: &Path) -> Result<TemplateDb, TemplateError> {
    verify(path, Access::Copy)
}

fn verify(path: &Path, access: Access) -> Result<TemplateDb, TemplateError> {
    let (db, _, stored) = open_cache_as(path, access)?;
    let corrupt = |reason: &str| TemplateError::CacheCorrupt {
        path: path.to_path_buf(),
        reason: reason.to_owned(),
    };
    if checksum(SEED_POSITIONS, bytemuck::cast_slice(db.positions())) != stored {
        return Err(corrupt("checksum mismatch in the positions"));
    }
    if !db.positions().iter().flatten().all(|c| c.is_finite()) {
        return Err(corrupt("a position is not finite"));
    }
    Ok(db)
}
