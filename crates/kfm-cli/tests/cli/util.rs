//! Helpers: a temporary working directory and a way to run `kfm` in it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A temporary directory, removed on drop, in which `kfm` runs.
pub struct Dir {
    dir: tempfile::TempDir,
}

impl Dir {
    pub fn new() -> Self {
        Self {
            dir: tempfile::tempdir().expect("create a temp dir"),
        }
    }

    pub fn path(&self) -> &Path {
        self.dir.path()
    }

    pub fn join(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    /// Writes `contents` to `name` in the directory and returns its path.
    pub fn write(&self, name: &str, contents: impl AsRef<[u8]>) -> PathBuf {
        let path = self.join(name);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).expect("create parent dirs");
        }
        std::fs::write(&path, contents).expect("write a test file");
        path
    }

    /// `kfm ARGS` with this directory as the working directory and a private
    /// cache for templates (the default template's wheel is passed through).
    pub fn kfm(&self, args: &[&str]) -> Run {
        self.kfm_with_cache(args, &self.join(".cache"))
    }

    /// `kfm ARGS` with the template cache in `cache`.
    pub fn kfm_with_cache(&self, args: &[&str], cache: &Path) -> Run {
        let mut cmd = self.command(args);
        cmd.env("KFM_CACHE_DIR", cache);
        let output = cmd.output().expect("run kfm");
        Run { output }
    }

    /// The `kfm ARGS` command, not yet run (private cache, this directory).
    pub fn command(&self, args: &[&str]) -> Command {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_kfm"));
        cmd.args(args)
            .current_dir(self.path())
            .env("KFM_CACHE_DIR", self.join(".cache"));
        cmd
    }

    /// `kfm ARGS` with `input` on its standard input.
    pub fn kfm_stdin(&self, args: &[&str], input: &[u8]) -> Run {
        use std::io::Write;
        let mut child = self
            .command(args)
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("run kfm");
        let mut stdin = child.stdin.take().expect("stdin");
        // kfm may refuse before reading everything: a broken pipe here is fine.
        let _ = stdin.write_all(input);
        drop(stdin);
        Run {
            output: child.wait_with_output().expect("wait for kfm"),
        }
    }

    /// `kfm ARGS` with standard output closed by its reader (`| head -0`).
    pub fn kfm_closed_stdout(&self, args: &[&str]) -> Run {
        // A connected socket whose peer is gone: every write fails with
        // EPIPE, exactly as on a pipe whose reader has exited.
        let (writer, reader) = std::os::unix::net::UnixStream::pair().expect("a socket pair");
        drop(reader);
        let output = self
            .command(args)
            .stdout(std::os::fd::OwnedFd::from(writer))
            .output()
            .expect("run kfm");
        Run { output }
    }

    /// `kfm ARGS` with standard output on `/dev/full` (every write fails: no space).
    pub fn kfm_full_stdout(&self, args: &[&str]) -> Run {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .expect("open /dev/full");
        let output = self.command(args).stdout(full).output().expect("run kfm");
        Run { output }
    }

    /// Names of the files in the directory, sorted (hidden ones left out).
    pub fn files(&self) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(self.path())
            .expect("list the temp dir")
            .filter_map(Result::ok)
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| !n.starts_with('.'))
            .collect();
        names.sort();
        names
    }
}

/// The outcome of one `kfm` run.
pub struct Run {
    pub output: Output,
}

impl Run {
    pub fn code(&self) -> i32 {
        self.output.status.code().expect("kfm exited by a signal")
    }
    pub fn stdout(&self) -> String {
        String::from_utf8_lossy(&self.output.stdout).into_owned()
    }
    pub fn stderr(&self) -> String {
        String::from_utf8_lossy(&self.output.stderr).into_owned()
    }
    /// Asserts success and returns stdout.
    #[track_caller]
    pub fn ok(&self) -> String {
        assert_eq!(
            self.code(),
            0,
            "kfm failed:\nstdout: {}\nstderr: {}",
            self.stdout(),
            self.stderr()
        );
        self.stdout()
    }
    /// Asserts exit 2 with one stderr line that contains every needle, and nothing on stdout.
    #[track_caller]
    pub fn bad_input(&self, needles: &[&str]) {
        assert_eq!(
            self.code(),
            2,
            "expected exit 2:\nstdout: {}\nstderr: {}",
            self.stdout(),
            self.stderr()
        );
        let err = self.stderr();
        assert_eq!(
            err.trim_end().lines().count(),
            1,
            "expected one line on stderr, got: {err}"
        );
        for n in needles {
            assert!(err.contains(n), "stderr {err:?} does not mention {n:?}");
        }
        assert!(
            self.stdout().is_empty(),
            "unexpected stdout: {}",
            self.stdout()
        );
    }
}

/// A face-like 68-point configuration (pixels), deterministic: a rough frontal
/// face, jittered by `seed`.
pub fn face_points(seed: u64) -> Vec<[f64; 2]> {
    let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut next = move || {
        // xorshift64*: small, deterministic, good enough for jitter.
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut points = Vec::with_capacity(68);
    for i in 0..17 {
        let t = std::f64::consts::PI * (i as f64 / 16.0);
        points.push([200.0 - 90.0 * t.cos(), 200.0 + 100.0 * t.sin()]);
    }
    for i in 0..5 {
        points.push([
            130.0 + 12.0 * i as f64,
            150.0 - 4.0 * (i as f64 - 2.0).abs(),
        ]);
    }
    for i in 0..5 {
        points.push([
            222.0 + 12.0 * i as f64,
            150.0 - 4.0 * (i as f64 - 2.0).abs(),
        ]);
    }
    for i in 0..4 {
        points.push([200.0, 165.0 + 12.0 * i as f64]);
    }
    for i in 0..5 {
        points.push([
            184.0 + 8.0 * i as f64,
            218.0 - 3.0 * (2.0 - (i as f64 - 2.0).abs()),
        ]);
    }
    for (cx, _) in [(155.0, 0), (245.0, 1)] {
        for i in 0..6 {
            let a = std::f64::consts::TAU * i as f64 / 6.0;
            points.push([cx - 14.0 * a.cos(), 170.0 - 6.0 * a.sin()]);
        }
    }
    for i in 0..12 {
        let a = std::f64::consts::TAU * i as f64 / 12.0;
        points.push([200.0 - 32.0 * a.cos(), 250.0 - 12.0 * a.sin()]);
    }
    for i in 0..8 {
        let a = std::f64::consts::TAU * i as f64 / 8.0;
        points.push([200.0 - 22.0 * a.cos(), 250.0 - 5.0 * a.sin()]);
    }
    for p in &mut points {
        p[0] += 2.0 * next();
        p[1] += 2.0 * next();
    }
    points
}

/// `points` as the JSON array form of a landmark file.
pub fn json_points(points: &[[f64; 2]]) -> String {
    serde_json::to_string(points).expect("serialise points")
}

/// The workspace root (examples/, tools/).
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Says loudly, on the real stderr (not captured by the test harness), that
/// a check was skipped and why; with `KFM_REQUIRE_ALL_CHECKS` set (as
/// `.ci/run` does) or under CI, a skip fails the test instead.
#[track_caller]
pub fn skipped(check: &str, how_to_run: &str) {
    let message = format!("SKIPPED: {check}: {how_to_run}");
    assert!(
        std::env::var_os("KFM_REQUIRE_ALL_CHECKS").is_none() && std::env::var_os("CI").is_none(),
        "{message} (KFM_REQUIRE_ALL_CHECKS or CI is set: every check must run)"
    );
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "kfm tests: {message}");
}

/// Runs Khronos' glTF validator on `glb` and asserts 0 errors. Without the
/// validator installed the check is skipped loudly — except under `.ci/run`
/// (`KFM_REQUIRE_ALL_CHECKS`) or CI, where that fails the test.
#[track_caller]
pub fn validate_glb(glb: &Path) {
    let tool = repo_root().join("tools/gltf-validate");
    if !tool.join("node_modules/gltf-validator").exists() {
        skipped(
            "the glTF validator",
            "it is not installed; run `npm ci --prefix tools/gltf-validate` (or .ci/run)",
        );
        return;
    }
    let out = Command::new("node")
        .arg(tool.join("validate.mjs"))
        .arg(glb)
        .output()
        .expect("run node (the glTF validator needs it)");
    assert!(
        out.status.success(),
        "{} does not validate:\n{}{}",
        glb.display(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A template cache shared by the tests that use the default template, so the
/// default model is built once per test run, not once per test.
pub fn shared_cache() -> PathBuf {
    let dir = repo_root().join("target/kfm-test-cache");
    std::fs::create_dir_all(&dir).expect("create the shared test cache");
    dir
}

/// Whether the default template can be built here: a wheel was given
/// (KFM_ANNY_WHEEL, as .ci/run does) or CI demands it. Elsewhere the tests of the
/// default template are skipped loudly rather than downloading a wheel (and
/// fail under `KFM_REQUIRE_ALL_CHECKS`).
#[track_caller]
pub fn default_template_available() -> bool {
    if std::env::var_os("KFM_ANNY_WHEEL").is_some() || std::env::var_os("CI").is_some() {
        return true;
    }
    skipped(
        "a default-template test",
        "KFM_ANNY_WHEEL is not set; run .ci/run, or set it to an anny-0.6.2 wheel \
         (python3 -m pip download --no-deps anny==0.6.2)",
    );
    false
}

/// A parsed glb: the document and its binary chunk.
pub struct Glb {
    pub doc: gltf::Document,
    pub blob: Vec<u8>,
}

/// Reads and parses a `.glb`. The `gltf` crate refuses a required
/// `KHR_mesh_quantization` (the default layout) though it parses the rest:
/// such a file is read without that check, and [`Glb`]'s readers decode
/// the quantised accessors themselves ([`Glb::vec3`]).
pub fn read_glb(path: &Path) -> Glb {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let gltf = gltf::Gltf::from_slice(&bytes)
        .or_else(|e| {
            let g = gltf::Gltf::from_slice_without_validation(&bytes)?;
            let required: Vec<&str> = g.extensions_required().collect();
            if required == ["KHR_mesh_quantization"] {
                Ok(g)
            } else {
                Err(e)
            }
        })
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let blob = gltf.blob.clone().expect("a glb binary chunk");
    Glb {
        doc: gltf.document,
        blob,
    }
}

impl Glb {
    /// What a viewer shows of the first primitive of the first mesh: its
    /// POSITION plus its morph targets at the mesh's default weights, through
    /// the first node's transform (scene coordinates: the posed mesh).
    pub fn positions(&self) -> Vec<[f32; 3]> {
        let m = self.node_matrix();
        self.shown_positions()
            .into_iter()
            .map(|p| std::array::from_fn(|r| (0..3).map(|c| m[c][r] * p[c]).sum::<f32>() + m[3][r]))
            .collect()
    }

    /// POSITION of the first primitive of the first mesh plus its morph
    /// targets at the mesh's default weights (`mesh.weights`), before the node's transform.
    pub fn shown_positions(&self) -> Vec<[f32; 3]> {
        let mesh = self.doc.meshes().next().expect("a mesh");
        let weights = mesh.weights().unwrap_or(&[]).to_vec();
        let targets = self.morph_targets();
        assert_eq!(
            targets.len(),
            weights.len(),
            "one default weight per target"
        );
        let mut out = self.raw_positions();
        for (d, w) in targets.iter().zip(&weights) {
            for (p, q) in out.iter_mut().zip(d) {
                for c in 0..3 {
                    p[c] += w * q[c];
                }
            }
        }
        out
    }

    /// POSITION of the first primitive of the first mesh, as stored
    /// (dequantised to the node's units, [`Glb::vec3`]).
    pub fn raw_positions(&self) -> Vec<[f32; 3]> {
        let mesh = self.doc.meshes().next().expect("a mesh");
        let prim = mesh.primitives().next().expect("a primitive");
        self.vec3(&prim.get(&gltf::Semantic::Positions).expect("positions"))
    }

    /// Whether the file uses `KHR_mesh_quantization`.
    pub fn quantized(&self) -> bool {
        self.doc
            .extensions_used()
            .any(|e| e == "KHR_mesh_quantization")
    }

    /// The values of VEC2/VEC3 accessor `a` as f32: `f32` as stored,
    /// normalised integers (KHR_mesh_quantization) as `max(q / q_max, −1)`,
    /// sparse entries applied over the base (zeros without a view).
    pub fn values<const N: usize>(&self, a: &gltf::Accessor<'_>) -> Vec<[f32; N]> {
        use gltf::accessor::DataType as D;
        assert_eq!(a.dimensions().multiplicity(), N, "components");
        let (dt, normalized) = (a.data_type(), a.normalized());
        let size = match dt {
            D::I8 | D::U8 => 1,
            D::I16 | D::U16 => 2,
            D::U32 | D::F32 => 4,
        };
        let component = |b: &[u8]| -> f32 {
            let (raw, max) = match dt {
                D::F32 => return f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
                D::I8 => (f32::from(b[0] as i8), 127.0),
                D::U8 => (f32::from(b[0]), 255.0),
                D::I16 => (f32::from(i16::from_le_bytes([b[0], b[1]])), 32767.0),
                D::U16 => (f32::from(u16::from_le_bytes([b[0], b[1]])), 65535.0),
                D::U32 => panic!("u32 vertex data"),
            };
            assert!(normalized, "integer vertex data must be normalised here");
            (raw / max).max(-1.0)
        };
        let read = |view: &gltf::buffer::View<'_>, offset: usize, count: usize, stride: usize| {
            let base = view.offset() + offset;
            (0..count)
                .map(|i| {
                    let at = base + i * stride;
                    std::array::from_fn(|c| component(&self.blob[at + c * size..]))
                })
                .collect::<Vec<[f32; N]>>()
        };
        let mut out = match a.view() {
            Some(v) => read(&v, a.offset(), a.count(), v.stride().unwrap_or(N * size)),
            None => vec![[0.0; N]; a.count()],
        };
        if let Some(sp) = a.sparse() {
            let (iv, vv) = (sp.indices().view(), sp.values().view());
            let at = iv.offset() + sp.indices().offset();
            let indices: Vec<usize> = (0..sp.count())
                .map(|i| match sp.indices().index_type() {
                    gltf::accessor::sparse::IndexType::U8 => usize::from(self.blob[at + i]),
                    gltf::accessor::sparse::IndexType::U16 => usize::from(u16::from_le_bytes([
                        self.blob[at + 2 * i],
                        self.blob[at + 2 * i + 1],
                    ])),
                    gltf::accessor::sparse::IndexType::U32 => {
                        u32::from_le_bytes(std::array::from_fn(|k| self.blob[at + 4 * i + k]))
                            as usize
                    }
                })
                .collect();
            let values = read(&vv, sp.values().offset(), sp.count(), N * size);
            for (i, v) in indices.into_iter().zip(values) {
                out[i] = v;
            }
        }
        out
    }

    /// [`Glb::values`] of a VEC3 accessor.
    pub fn vec3(&self, a: &gltf::Accessor<'_>) -> Vec<[f32; 3]> {
        self.values::<3>(a)
    }

    /// The first node's uniform scale (the quantised layout's dequantisation; 1 without).
    pub fn node_scale(&self) -> f32 {
        let m = self.node_matrix();
        (0..3).map(|r| m[0][r] * m[0][r]).sum::<f32>().sqrt()
    }

    /// The first node's rotation, column-major (its matrix without the scale).
    pub fn node_rotation(&self) -> [[f32; 3]; 3] {
        let (m, s) = (self.node_matrix(), self.node_scale());
        std::array::from_fn(|c| std::array::from_fn(|r| m[c][r] / s))
    }

    /// The first node's transform, column-major (glTF's order).
    pub fn node_matrix(&self) -> [[f32; 4]; 4] {
        self.doc
            .nodes()
            .next()
            .expect("a node")
            .transform()
            .matrix()
    }

    /// The POSITION deltas of every morph target of the first primitive, as
    /// stored (dequantised to the node's units, [`Glb::vec3`]).
    pub fn morph_targets(&self) -> Vec<Vec<[f32; 3]>> {
        let mesh = self.doc.meshes().next().expect("a mesh");
        let prim = mesh.primitives().next().expect("a primitive");
        prim.morph_targets()
            .map(|t| self.vec3(&t.positions().expect("position deltas")))
            .collect()
    }

    /// The first mesh's `extras`.
    pub fn extras(&self) -> serde_json::Value {
        let mesh = self.doc.meshes().next().expect("a mesh");
        serde_json::from_str(mesh.extras().as_ref().expect("extras").get()).expect("JSON extras")
    }

    /// The morph-weight keyframes of the first animation, one row of weights
    /// per keyframe (`targets` per row).
    pub fn morph_weight_keys(&self, targets: usize) -> Vec<Vec<f32>> {
        let anim = self.doc.animations().next().expect("an animation");
        let channel = anim
            .channels()
            .find(|c| c.target().property() == gltf::animation::Property::MorphTargetWeights)
            .expect("a morph weight channel");
        let reader = channel.reader(|_| Some(&self.blob[..]));
        let Some(gltf::animation::util::ReadOutputs::MorphTargetWeights(
            gltf::animation::util::MorphTargetWeights::F32(w),
        )) = reader.read_outputs()
        else {
            panic!("float morph weights");
        };
        let flat: Vec<f32> = w.collect();
        flat.chunks(targets).map(<[f32]>::to_vec).collect()
    }
}
