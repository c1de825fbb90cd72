//! A built model as bytes, so that a process need not rebuild it: building
//! reads every vertex of every template mesh (≈ 0.2 s on the default
//! template, most of it the first touch of the memory-mapped cache), loading
//! reads a few megabytes.
//!
//! Format (little-endian): the magic `KFMBIL01`, the template fingerprint
//! (name, counts and an f64 checksum of every landmark configuration), then
//! every field as `u64` lengths followed by raw values. [`BilinearModel::read_from`]
//! rejects a file of another format version or another template.

use crate::BilinearError;
use crate::basis::BilinearModel;
use crate::regen::MeshBasis;
use nalgebra::DMatrix;
use std::io::{Read, Write};
use template::TemplateDb;

const MAGIC: &[u8; 8] = b"KFMBIL01";
/// The largest length a stored array may claim (guards allocations on a corrupt file).
const MAX_LEN: u64 = 1 << 31;

fn io(e: std::io::Error) -> BilinearError {
    BilinearError::Io(e.to_string())
}

/// `Σ_k (k mod 997 + 1)·x_k` over every landmark coordinate of every mesh.
fn fingerprint(db: &TemplateDb) -> f64 {
    let mut s = 0.0;
    let mut k = 0usize;
    for i in 0..db.identity_count() {
        for e in 0..db.expression_count() {
            for p in db.landmarks(i, e) {
                for c in p {
                    s += (k % 997 + 1) as f64 * c;
                    k += 1;
                }
            }
        }
    }
    s
}

struct W<'a, T: Write>(&'a mut T);

impl<T: Write> W<'_, T> {
    fn u64(&mut self, v: u64) -> Result<(), BilinearError> {
        self.0.write_all(&v.to_le_bytes()).map_err(io)
    }
    fn f64s(&mut self, v: &[f64]) -> Result<(), BilinearError> {
        self.u64(v.len() as u64)?;
        let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
        self.0.write_all(&bytes).map_err(io)
    }
    fn f32s(&mut self, v: &[f32]) -> Result<(), BilinearError> {
        self.u64(v.len() as u64)?;
        let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
        self.0.write_all(&bytes).map_err(io)
    }
    fn u32s(&mut self, v: &[u32]) -> Result<(), BilinearError> {
        self.u64(v.len() as u64)?;
        let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
        self.0.write_all(&bytes).map_err(io)
    }
    fn str(&mut self, s: &str) -> Result<(), BilinearError> {
        self.u64(s.len() as u64)?;
        self.0.write_all(s.as_bytes()).map_err(io)
    }
}

struct R<'a, T: Read>(&'a mut T);

impl<T: Read> R<'_, T> {
    fn bytes(&mut self, n: usize) -> Result<Vec<u8>, BilinearError> {
        let mut b = vec![0u8; n];
        self.0.read_exact(&mut b).map_err(io)?;
        Ok(b)
    }
    fn u64(&mut self) -> Result<u64, BilinearError> {
        let b = self.bytes(8)?;
        Ok(u64::from_le_bytes(b.try_into().unwrap_or([0; 8])))
    }
    fn len(&mut self, width: u64) -> Result<usize, BilinearError> {
        let n = self.u64()?;
        if n.saturating_mul(width) > MAX_LEN {
            return Err(BilinearError::InvalidModelFile(format!(
                "an array claims {n} entries"
            )));
        }
        usize::try_from(n).map_err(|_| BilinearError::InvalidModelFile("length overflow".into()))
    }
    fn usize(&mut self) -> Result<usize, BilinearError> {
        let n = self.u64()?;
        usize::try_from(n).map_err(|_| BilinearError::InvalidModelFile(format!("count {n}")))
    }
    fn f64s(&mut self) -> Result<Vec<f64>, BilinearError> {
        let n = self.len(8)?;
        Ok(self
            .bytes(8 * n)?
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
            .collect())
    }
    fn f32s(&mut self) -> Result<Vec<f32>, BilinearError> {
        let n = self.len(4)?;
        Ok(self
            .bytes(4 * n)?
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }
    fn u32s(&mut self) -> Result<Vec<u32>, BilinearError> {
        let n = self.len(4)?;
        Ok(self
            .bytes(4 * n)?
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }
    fn str(&mut self) -> Result<String, BilinearError> {
        let n = self.len(1)?;
        String::from_utf8(self.bytes(n)?)
            .map_err(|_| BilinearError::InvalidModelFile("a name is not UTF-8".into()))
    }
}

impl BilinearModel {
    /// Writes the model (see [`crate::store`]); `db` is its template.
    ///
    /// # Errors
    /// [`BilinearError::TemplateMismatch`] when `db` is not the model's
    /// template; [`BilinearError::Io`] when writing fails.
    pub fn write_to(&self, db: &TemplateDb, out: &mut impl Write) -> Result<(), BilinearError> {
        self.check_template(db)?;
        let mut w = W(out);
        w.0.write_all(MAGIC).map_err(io)?;
        w.str(&self.template)?;
        for n in [
            self.identities,
            self.expressions,
            self.vertex_count,
            self.rank,
            self.rho,
        ] {
            w.u64(n as u64)?;
        }
        w.f64s(&[fingerprint(db), self.iod])?;
        w.f64s(&self.spectrum)?;
        w.f64s(self.u.as_slice())?;
        w.u32s(&self.rows)?;
        w.u64(self.strips.len() as u64)?;
        for s in &self.strips {
            let s: Vec<u32> = s.iter().map(|&r| r as u32).collect();
            w.u32s(&s)?;
        }
        w.f64s(&self.mean)?;
        w.f64s(&self.h0)?;
        w.f64s(&self.c)?;
        w.f64s(&self.q)?;
        match &self.mesh {
            None => w.u64(0)?,
            Some(m) => {
                w.u64(1)?;
                w.f32s(&m.nbar)?;
                w.f32s(&m.g)?;
                w.u64(m.rho as u64)?;
                w.f64s(&m.w)?;
                w.f64s(&[m.residual])?;
                for e in 0..self.expressions {
                    w.u32s(&m.active[e])?;
                    w.f32s(&m.dbar[e])?;
                    w.f32s(&m.dq[e])?;
                }
            }
        }
        Ok(())
    }

    /// Reads a model written by [`BilinearModel::write_to`] for template `db`.
    ///
    /// # Errors
    /// [`BilinearError::Io`] when reading fails (including a truncated file);
    /// [`BilinearError::InvalidModelFile`] for another format or inconsistent
    /// sizes; [`BilinearError::TemplateMismatch`] when the file was written for
    /// another template (name, counts or landmark checksum).
    pub fn read_from(db: &TemplateDb, input: &mut impl Read) -> Result<Self, BilinearError> {
        let mut r = R(input);
        if r.bytes(8)? != MAGIC {
            return Err(BilinearError::InvalidModelFile(
                "not a kfm bilinear model (or another format version)".into(),
            ));
        }
        let template = r.str()?;
        let (identities, expressions, vertex_count) = (r.usize()?, r.usize()?, r.usize()?);
        let (rank, rho) = (r.usize()?, r.usize()?);
        let head = r.f64s()?;
        let mismatch = |what: &str| BilinearError::TemplateMismatch {
            model: format!(
                "{template} ({identities}×{expressions}, {vertex_count} vertices; {what})"
            ),
            given: format!(
                "{} ({}×{}, {} vertices)",
                db.name(),
                db.identity_count(),
                db.expression_count(),
                db.vertex_count()
            ),
        };
        if template != db.name()
            || identities != db.identity_count()
            || expressions != db.expression_count()
            || vertex_count != db.vertex_count()
        {
            return Err(mismatch("names or counts differ"));
        }
        let [print, iod] = head[..] else {
            return Err(BilinearError::InvalidModelFile("bad header".into()));
        };
        if print != fingerprint(db) {
            return Err(mismatch("the landmark checksum differs"));
        }
        let bad = |m: &str| BilinearError::InvalidModelFile(m.to_owned());
        let spectrum = r.f64s()?;
        let u = r.f64s()?;
        if u.len() != identities * rank || rank == 0 || rank >= identities {
            return Err(bad("identity basis size"));
        }
        let rows = r.u32s()?;
        let s3 = 3 * rows.len();
        if rows.len() < dlm::LANDMARK_COUNT || rows.iter().any(|&v| v as usize >= vertex_count) {
            return Err(bad("model rows"));
        }
        let nstrips = r.usize()?;
        if nstrips != crate::contour::JAW_POINTS {
            return Err(bad("jaw strips"));
        }
        let mut strips = Vec::with_capacity(nstrips);
        for _ in 0..nstrips {
            let s: Vec<usize> = r.u32s()?.into_iter().map(|x| x as usize).collect();
            if s.iter().any(|&x| x >= rows.len()) {
                return Err(bad("a strip row is out of range"));
            }
            strips.push(s);
        }
        let (mean, h0, c, q) = (r.f64s()?, r.f64s()?, r.f64s()?, r.f64s()?);
        if mean.len() != expressions * s3
            || h0.len() != rank * s3
            || c.len() != rank * rho
            || q.len() != rho * expressions * s3
        {
            return Err(bad("landmark model sizes"));
        }
        let mesh = match r.u64()? {
            0 => None,
            1 => {
                let (nbar, g) = (r.f32s()?, r.f32s()?);
                let mrho = r.usize()?;
                let w = r.f64s()?;
                let residual = r.f64s()?.first().copied().unwrap_or(f64::NAN);
                if nbar.len() != 3 * vertex_count
                    || g.len() != rank * 3 * vertex_count
                    || w.len() != mrho * identities
                {
                    return Err(bad("mesh basis sizes"));
                }
                let (mut active, mut dbar, mut dq) = (vec![], vec![], vec![]);
                for _ in 0..expressions {
                    let (a, d, q) = (r.u32s()?, r.f32s()?, r.f32s()?);
                    if a.iter().any(|&v| v as usize >= vertex_count)
                        || d.len() != 3 * a.len()
                        || q.len() != mrho * 3 * a.len()
                    {
                        return Err(bad("expression delta sizes"));
                    }
                    active.push(a);
                    dbar.push(d);
                    dq.push(q);
                }
                Some(MeshBasis {
                    nbar,
                    g,
                    active,
                    dbar,
                    rho: mrho,
                    w,
                    dq,
                    residual,
                })
            }
            _ => return Err(bad("mesh flag")),
        };
        Ok(Self::with_depth_mode(Self {
            template,
            identities,
            expressions,
            vertex_count,
            identity_names: db.identity_names().to_vec(),
            expression_names: db.expression_names().to_vec(),
            rank,
            spectrum,
            u: DMatrix::from_vec(identities, rank, u),
            rows,
            strips,
            mean,
            h0,
            rho,
            c,
            q,
            iod,
            mesh,
            depth: None,
        }))
    }
}
