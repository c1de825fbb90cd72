//! A batch of 200 faces end to end, as `kfm fit --out-dir` runs it: read each
//! landmark file, fit (the default method), regenerate the mesh (through the
//! fitter's face model) (with the fitted identity's 20
//! expressions as morph targets), write the glb and the report — in parallel
//! on all cores, files renamed into place without fsync (the batch's
//! durability). One iteration is the whole batch; criterion's throughput line
//! gives faces per second, the time per face is the iteration time / 200.
//!
//! `regen_glb` is the in-memory part of writing one face: regeneration and
//! the glb encoder, without files.
//!
//! * `default`: the default CC0 template (150 × 20, 4069 vertices), when it can
//!   be built here (a wheel in `KFM_ANNY_WHEEL` or the cache; skipped otherwise);
//! * `synthetic_150x20`: the paper's scale, 11 530 vertices per mesh.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use kfm::psks::eval::{SyntheticEvalOptions, ground_truth_faces};
use kfm::regen::Durability;
use kfm::template::synthetic::{SyntheticSpec, generate};
use kfm::template::{LoadOptions, NoProgress, TemplateDb, TemplateSpec};
use kfm::{FitOptions, FitOutputs, Fitter, MeshFormat};
use rayon::prelude::*;
use std::path::PathBuf;
use std::sync::Arc;

const FACES: usize = 200;

/// Writes `FACES` landmark files of random poses and expressions of `db`'s faces.
fn landmark_files(db: &TemplateDb, dir: &std::path::Path) -> Vec<PathBuf> {
    let options = SyntheticEvalOptions {
        faces: FACES,
        noise_iod: 0.005,
        seed: 3,
        ..Default::default()
    };
    ground_truth_faces(db, 0..db.identity_count(), &options)
        .iter()
        .enumerate()
        .map(|(i, face)| {
            let path = dir.join(format!("face{i:03}.json"));
            std::fs::write(
                &path,
                serde_json::to_string(&face.landmarks.to_vec()).expect("json"),
            )
            .expect("write a landmark file");
            path
        })
        .collect()
}

fn batch(c: &mut Criterion, name: &str, db: &Arc<TemplateDb>) {
    let dir = tempfile::tempdir().expect("temp dir");
    let inputs = landmark_files(db, dir.path());
    let out = dir.path().join("out");
    std::fs::create_dir_all(&out).expect("out dir");
    let fitter = Fitter::new(Arc::clone(db), &FitOptions::default()).expect("a fitter");
    // The default method's own face model: its reduced-basis blend keeps the
    // dense identity weights' morph targets cheap.
    let face_model = fitter.face_model();
    let mut g = c.benchmark_group("batch_200");
    g.sample_size(10)
        .throughput(Throughput::Elements(FACES as u64));
    g.bench_function(name, |b| {
        b.iter(|| {
            inputs.par_iter().for_each(|input| {
                let stem = input.file_stem().and_then(|s| s.to_str()).expect("stem");
                let mesh = out.join(format!("{stem}.glb"));
                let report = out.join(format!("{stem}.json"));
                let landmarks = kfm::dlm::read_landmarks(input).expect("landmarks");
                let fit = fitter.fit(&landmarks).expect("fit");
                let outputs = FitOutputs {
                    input,
                    source: None,
                    mesh: Some(&mesh),
                    format: MeshFormat::Glb,
                    report: Some(&report),
                    preview: None,
                    photo: None,
                    durability: Durability::NoSync,
                    morph_targets: kfm::MorphTargetSet::Expressions,
                    bake_pose: false,
                    glb_layout: kfm::regen::GlbLayout::default(),
                    guard: None,
                };
                kfm::write_fit(&*face_model, &fit, &outputs).expect("write");
            });
        });
    });
    g.finish();

    // What writing one face costs in memory, without the files: regenerate
    // (base, parts, 20 morph targets) and encode the glb.
    let landmarks = kfm::dlm::read_landmarks(&inputs[0]).expect("landmarks");
    let fit = fitter.fit(&landmarks).expect("fit");
    let mut g = c.benchmark_group("regen_glb");
    g.bench_function(name, |b| {
        b.iter(|| {
            let mesh = kfm::regen::regenerate(&*face_model, &fit).expect("regenerate");
            kfm::regen::glb_bytes(&mesh, None).expect("glb").len()
        });
    });
    g.finish();
}

fn benches(c: &mut Criterion) {
    match kfm::template::load(
        &TemplateSpec::Default,
        &LoadOptions::from_env(),
        &NoProgress,
    ) {
        Ok(db) => batch(c, "default", &Arc::new(db)),
        Err(e) => eprintln!("skipping batch_200/default: {e}"),
    }
    batch(
        c,
        "synthetic_150x20",
        &Arc::new(generate(&SyntheticSpec::new(150, 20, 7))),
    );
}

criterion_group!(batch_benches, benches);
criterion_main!(batch_benches);
