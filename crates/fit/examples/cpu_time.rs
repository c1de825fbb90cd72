//! CPU time per fit of a method on the faces of `cargo bench --bench fit`'s
//! `default_fit/default` (default template, identities 140–149, yaw ±60°,
//! pitch and roll ±30°, 1.5 % IOD noise): the calling thread's CPU time,
//! which a loaded machine disturbs far less than criterion's wall-clock
//! medians. Work on rayon's workers (PSKS's initial search, in part) is not
//! counted. Run the old and the new binary in turn.
//!
//! `cargo run --release -p kfm-fit --example cpu_time -- [METHOD] [FITS]`
//! (`FOCAL=weak|auto|select` sets `psks-prior`'s camera).
use std::sync::Arc;
use std::time::Instant;

/// The calling thread's CPU time (user + system), seconds (Linux; 0 elsewhere).
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/thread-self/stat").unwrap_or_default();
    let fields: Vec<&str> = stat
        .rsplit(')')
        .next()
        .unwrap_or("")
        .split_whitespace()
        .collect();
    let tick = |i: usize| {
        fields
            .get(i)
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(0.0)
    };
    // utime and stime, in clock ticks (100 per second on Linux).
    (tick(11) + tick(12)) / 100.0
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let method = args.get(1).map_or("psks-prior", String::as_str);
    let fits: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(400);
    let db = template::load(
        &template::TemplateSpec::Default,
        &template::LoadOptions::from_env(),
        &template::NoProgress,
    )?;
    let o = psks::eval::SyntheticEvalOptions {
        faces: 16,
        noise_iod: 0.015,
        max_yaw_deg: 60.0,
        max_pitch_deg: 30.0,
        max_roll_deg: 30.0,
        ..Default::default()
    };
    let faces = psks::eval::ground_truth_faces(&db, 140..150, &o);
    let mut m: fit::Method = method.parse()?;
    if let (Some(p), Ok(f)) = (m.psks_prior_options_mut(), std::env::var("FOCAL")) {
        p.focal_length = f.parse()?;
    }
    let fitter = fit::Fitter::new(Arc::new(db), &m.into())?;
    let landmarks = faces
        .iter()
        .map(|f| dlm::Landmarks::try_from_points(&f.landmarks))
        .collect::<Result<Vec<_>, _>>()?;
    for l in &landmarks {
        std::hint::black_box(fitter.fit(l)?);
    }
    let (c0, t0) = (cpu_seconds(), Instant::now());
    let mut nme = 0.0;
    for k in 0..fits {
        nme += fitter.fit(&landmarks[k % landmarks.len()])?.nme;
    }
    let per = |s: f64| s * 1e3 / fits as f64;
    println!(
        "{method}: {:.3} ms CPU per fit ({:.3} ms wall), mean NME {:.6}",
        per(cpu_seconds() - c0),
        per(t0.elapsed().as_secs_f64()),
        nme / fits as f64
    );
    Ok(())
}
