//! Kendall shape-space kernels on 68 landmarks (kendall-core).
//!
//! Inputs are the real dlib landmarks of examples/astronaut.json and
//! examples/camera.json; the 3D sets lift them with a fixed pseudo-random depth.
//! Pre-shapes are built once, outside the timed loops.

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use kfm::kendall_core::{self as kc, Point, PreShape, planar};

fn landmarks(json: &str) -> Vec<Point<2>> {
    let doc: serde_json::Value = serde_json::from_str(json).expect("example file is JSON");
    doc["landmarks"]
        .as_array()
        .expect("landmarks")
        .iter()
        .map(|p| Point::<2>::new(p[0].as_f64().expect("x"), p[1].as_f64().expect("y")))
        .collect()
}

/// Deterministic uniform numbers in [−1, 1) (splitmix64).
fn noise(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed;
    move || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// A depth in [−20, 20) per point, so the 3D sets are not planar.
fn lift(points: &[Point<2>], seed: u64) -> Vec<Point<3>> {
    let mut depth = noise(seed);
    points
        .iter()
        .map(|p| Point::<3>::new(p.x, p.y, 20.0 * depth()))
        .collect()
}

fn kendall(c: &mut Criterion) {
    let astronaut = landmarks(include_str!("../examples/astronaut.json"));
    let camera = landmarks(include_str!("../examples/camera.json"));
    assert_eq!((astronaut.len(), camera.len()), (68, 68));
    let (a2, b2) = (PreShape::new(&astronaut), PreShape::new(&camera));
    let (a3, b3) = (
        PreShape::new(&lift(&astronaut, 1)),
        PreShape::new(&lift(&camera, 2)),
    );
    // A near pair (ρ ≈ 0.01): the closed form takes its second, chord pass below ρ = 0.1.
    let mut jitter = noise(3);
    let near: Vec<Point<2>> = astronaut
        .iter()
        .map(|p| p + Point::<2>::new(jitter(), jitter()))
        .collect();
    let near2 = PreShape::new(&near);
    assert!(kc::distance(&a2, &near2) < 0.1);

    let mut g = c.benchmark_group("kendall");
    g.bench_function("distance_2d_68", |bench| {
        bench.iter(|| kc::distance(black_box(&a2), black_box(&b2)))
    });
    g.bench_function("distance_2d_68_near", |bench| {
        bench.iter(|| kc::distance(black_box(&a2), black_box(&near2)))
    });
    g.bench_function("planar_distance_points_2d_68", |bench| {
        bench.iter(|| planar::distance_points(black_box(a2.points()), black_box(b2.points())))
    });
    g.bench_function("rotation_angle_2d_68", |bench| {
        bench.iter(|| planar::rotation_angle(black_box(&a2), black_box(&b2)))
    });
    g.bench_function("align_3d_68", |bench| {
        bench.iter(|| kc::align(black_box(&a3), black_box(&b3)))
    });
    g.bench_function("distance_3d_68", |bench| {
        bench.iter(|| kc::distance(black_box(&a3), black_box(&b3)))
    });
    g.bench_function("geodesic_point_2d_68", |bench| {
        bench.iter(|| kc::geodesic(black_box(&a2), black_box(&b2), black_box(0.3)))
    });
    let mut out = vec![Point::<2>::zeros(); 68];
    g.bench_function("planar_geodesic_into_2d_68", |bench| {
        bench.iter(|| {
            planar::geodesic_into(
                black_box(a2.points()),
                black_box(b2.points()),
                black_box(0.3),
                &mut out,
            )
        })
    });
    g.bench_function("geodesic_point_3d_68", |bench| {
        bench.iter(|| kc::geodesic(black_box(&a3), black_box(&b3), black_box(0.3)))
    });
    g.bench_function("preshape_2d_68", |bench| {
        bench.iter(|| PreShape::new(black_box(&astronaut)))
    });
    g.bench_function("log_exp_2d_68", |bench| {
        bench.iter(|| kc::exp(black_box(&a2), &kc::log(black_box(&a2), black_box(&b2))))
    });
    g.finish();
}

criterion_group!(benches, kendall);
criterion_main!(benches);
