//! Tracking a 10 s take at 30 fps (300 frames, `holdout::take` motion
//! `mixed`: yaw ±50°, pitch and roll ±15°, expression transitions, 1.5 % IOD
//! noise, dropped and outlier frames) on the default template:
//!
//! * `track/mixed_10s_30fps`: `Tracker::track` on the whole take (the
//!   identity's single-image fits and joint fit, every frame's fit, the
//!   smoothing), no meshes; criterion's throughput line gives frames per second;
//! * `track_glb/mixed_10s_30fps`: the take as one animated glb (the base mesh
//!   with its morph targets, 300 keyframes of weights, rotation and
//!   translation), written to a file without fsync.
//!
//! Needs the default template and the anny wheel (`KFM_CACHE_DIR`,
//! `KFM_ANNY_WHEEL`); skipped otherwise.
//! `cargo bench --bench track -- --warm-up-time 2 --measurement-time 10`

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use holdout::take::TakeConfig;
use holdout::{Generator, HoldoutConfig, Jaw, Motion};
use kfm::template::{LoadOptions, NoProgress, TemplateSpec};
use kfm::{TrackOptions, Tracker};
use std::sync::Arc;

fn benches(c: &mut Criterion) {
    let opts = LoadOptions::from_env();
    let db = match kfm::template::load(&TemplateSpec::Default, &opts, &NoProgress) {
        Ok(db) => Arc::new(db),
        Err(e) => {
            eprintln!("skipping track: no default template ({e})");
            return;
        }
    };
    let anny = kfm::template::anny::AnnyOptions {
        cache_dir: opts.cache_dir.clone(),
        wheel: std::env::var_os("KFM_ANNY_WHEEL").map(Into::into),
    };
    let generator = match Generator::load(&anny, HoldoutConfig::default(), &NoProgress) {
        Ok(g) => g,
        Err(e) => {
            eprintln!("skipping track: no anny sources ({e})");
            return;
        }
    };
    let config = TakeConfig {
        motion: Motion::Mixed,
        seconds: 10.0,
        fps: 30.0,
        ..TakeConfig::default()
    };
    let take = generator.take(0, &config, Jaw::Outline).expect("a take");
    let frames = kfm::track::eval::frames(&take);
    let fitter = kfm::Fitter::new(
        Arc::clone(&db),
        &kfm::FitOptions::from(kfm::track::fit_method()),
    )
    .expect("fitter");
    let tracker = Tracker::new(fitter, &TrackOptions::default()).expect("tracker");
    let mut g = c.benchmark_group("track");
    g.sample_size(20)
        .throughput(Throughput::Elements(frames.len() as u64));
    g.bench_function("mixed_10s_30fps", |b| {
        b.iter(|| tracker.track(&frames).expect("tracked"));
    });
    // Frame by frame (`Tracker::stream`), the same take.
    g.bench_function("stream_mixed_10s_30fps", |b| {
        b.iter(|| tracker.track_stream(&frames).expect("streamed"));
    });
    g.finish();

    let tracked = tracker.track(&frames).expect("tracked");
    let model = tracker.fitter().face_model();
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("take.glb");
    let mut g = c.benchmark_group("track_glb");
    g.sample_size(20);
    g.bench_function("mixed_10s_30fps", |b| {
        b.iter(|| {
            let (mesh, animation) =
                kfm::track::animation::to_gltf(&tracked, &*model, true).expect("mesh");
            kfm::regen::write_animated_glb(
                &path,
                &mesh,
                &animation,
                kfm::regen::Durability::NoSync,
            )
            .expect("written");
        });
    });
    g.finish();
}

criterion_group!(track_benches, benches);
criterion_main!(track_benches);
