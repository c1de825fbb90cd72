//! Loading prepared template caches (kfm-template).
//!
//! - `synthetic 150x20 (11.5k vertices)`: `template::load` of the paper-scale
//!   synthetic database from its prepared cache (memory-mapped; prepared once
//!   in setup if missing). Target ≤ 50 ms.
//! - `open_cache`: the cache file alone, without resolving the spec.
//! - `default`: the prepared default model, when it can be built here (it
//!   needs the anny wheel: cached, `KFM_ANNY_WHEEL`, or pip with network);
//!   skipped with a message otherwise.
//!
//! The cache directory is `$KFM_CACHE_DIR`, else the platform cache dir's
//! `kfm`, like the CLI. Resident memory is measured separately by
//! `cargo run --release -p kfm-template --example cache_rss`.

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use kfm::template::synthetic::SyntheticSpec;
use kfm::template::{LoadOptions, NoProgress, TemplateSpec, cache, cache_path, load};

fn options() -> LoadOptions {
    let mut o = LoadOptions::from_env();
    o.anny_wheel = std::env::var_os("KFM_ANNY_WHEEL").map(Into::into);
    o
}

fn synthetic(c: &mut Criterion) {
    let opts = options();
    let spec = TemplateSpec::Synthetic(SyntheticSpec::new(150, 20, 0));
    // Setup: prepare (or validate) the cache once, outside the timings.
    let db = load(&spec, &opts, &NoProgress).expect("the synthetic database prepares");
    assert_eq!((db.identity_count(), db.expression_count()), (150, 20));
    drop(db);
    let path = cache_path(&spec, &opts)
        .expect("cache path")
        .expect("a cache file");
    let mut g = c.benchmark_group("template load");
    g.bench_function("synthetic 150x20 (11.5k vertices)", |b| {
        b.iter(|| {
            let db = load(black_box(&spec), &opts, &NoProgress).expect("loads");
            black_box(db.landmarks(149, 19)[30])
        });
    });
    g.bench_function("open_cache synthetic 150x20", |b| {
        b.iter(|| {
            black_box(
                cache::open_cache(black_box(&path))
                    .expect("opens")
                    .vertex_count(),
            )
        });
    });
    g.finish();
}

fn default_model(c: &mut Criterion) {
    let opts = options();
    match load(&TemplateSpec::Default, &opts, &NoProgress) {
        Ok(_) => {
            c.bench_function("template load/default", |b| {
                b.iter(|| {
                    black_box(
                        load(&TemplateSpec::Default, &opts, &NoProgress)
                            .expect("loads")
                            .vertex_count(),
                    )
                });
            });
        }
        Err(e) => {
            eprintln!("skipping template load/default: the default model cannot be built here: {e}")
        }
    }
}

criterion_group!(benches, synthetic, default_model);
criterion_main!(benches);
