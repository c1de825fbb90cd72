//! Measures loading a prepared template cache: wall time and resident memory
//! (VmRSS, RssAnon, RssFile, VmHWM from /proc/self/status, Linux), after the load and after
//! reading every landmark configuration and one mesh per identity.
//!
//! `cargo run --release -p kfm-template --example cache_rss -- [SPEC]`
//! (default `synthetic:150x20`). The first run prepares the cache; run it a
//! second time to measure a load from the prepared cache.

use std::time::Instant;
use template::{LoadOptions, NoProgress, TemplateSpec, load};

fn status(field: &str) -> String {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with(field))
                .map(|l| l[field.len()..].trim().to_owned())
        })
        .unwrap_or_else(|| "?".into())
}

/// Resident memory: total, of which anonymous (the process's own) and
/// file-backed (mapped page cache, shared and reclaimable), and the peak.
fn memory() -> String {
    format!(
        "VmRSS {} (RssAnon {}, RssFile {}), VmHWM {}",
        status("VmRSS:"),
        status("RssAnon:"),
        status("RssFile:"),
        status("VmHWM:")
    )
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let text = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "synthetic:150x20".into());
    let spec = TemplateSpec::parse(&text)?;
    let opts = LoadOptions::from_env();
    let t = Instant::now();
    let db = load(&spec, &opts, &NoProgress)?;
    let load_ms = t.elapsed().as_secs_f64() * 1e3;
    println!(
        "{}: {} × {} × {} vertices, memory-mapped: {}",
        db.name(),
        db.identity_count(),
        db.expression_count(),
        db.vertex_count(),
        db.is_memory_mapped()
    );
    println!("load: {load_ms:.1} ms; {}", memory());
    let t = Instant::now();
    let mut sum = 0.0;
    for i in 0..db.identity_count() {
        for e in 0..db.expression_count() {
            sum += db.landmarks(i, e).iter().map(|p| p[0]).sum::<f64>();
        }
    }
    println!(
        "read every landmark configuration: {:.1} ms (checksum {sum:.3}); {}",
        t.elapsed().as_secs_f64() * 1e3,
        memory()
    );
    let t = Instant::now();
    for i in 0..db.identity_count() {
        sum += db
            .vertices(i, 0)
            .iter()
            .map(|p| f64::from(p[1]))
            .sum::<f64>();
    }
    println!(
        "then read one mesh per identity: {:.1} ms (checksum {sum:.3}); {}",
        t.elapsed().as_secs_f64() * 1e3,
        memory()
    );
    Ok(())
}
