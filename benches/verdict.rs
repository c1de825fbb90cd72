//! The verdict's photo check (`kfm::verdict::photo_check`): the example
//! astronaut's landmarks with its 512 × 512 photo (`astronaut`), and with the
//! photo enlarged 4× (`astronaut_x4`, 2048 × 2048, the landmarks scaled with
//! it), where the box downsampling before the gradient dominates.

use criterion::{Criterion, criterion_group, criterion_main};
use kfm::verdict::photo_check;
use std::path::Path;

fn benches(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
    let points = kfm::dlm::read_landmarks(&root.join("astronaut.json"))
        .expect("landmarks")
        .to_arrays();
    let photo = image::open(root.join("astronaut.png"))
        .expect("photo")
        .to_rgb8();
    let big = image::imageops::resize(
        &photo,
        4 * photo.width(),
        4 * photo.height(),
        image::imageops::FilterType::Triangle,
    );
    let big_points: Vec<[f64; 2]> = points.iter().map(|p| [4.0 * p[0], 4.0 * p[1]]).collect();
    let mut g = c.benchmark_group("photo_check");
    g.bench_function("astronaut", |b| b.iter(|| photo_check(&points, &photo)));
    g.bench_function("astronaut_x4", |b| {
        b.iter(|| photo_check(&big_points, &big))
    });
    g.finish();
}

criterion_group!(group, benches);
criterion_main!(group);
