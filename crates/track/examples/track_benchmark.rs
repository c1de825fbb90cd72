//! The tracking benchmark (`track::eval`): per-frame fitting against tracking
//! on seeded synthetic takes, one take per motion and seed.
//!
//! `cargo run --release -p kfm-track --example track_benchmark -- [--seeds 2019,2020] [--seconds 10]
//!  [--configs kalman:1,one-euro:1,off:1] [--stream] [--identity-frames 6]
//!  [--identity-candidates 8] [--json OUT.json]`
//!
//! `--stream` tracks frame by frame (`track::Stream`, causal) instead of
//! whole takes.
//!
//! The first config is the table's "tracked" column; every config is
//! summarised below it (median over takes of each metric). Needs the default
//! template and the anny wheel (`KFM_CACHE_DIR`, `KFM_ANNY_WHEEL`).
use holdout::take::TakeConfig;
use holdout::{Generator, HoldoutConfig, Jaw, Motion};
use std::sync::Arc;
use template::{LoadOptions, NoProgress, TemplateSpec};
use track::eval::{self, TakeScore};
use track::{Smoother, TrackOptions, Tracker};

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .cloned()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn main() -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let seeds: Vec<u64> = arg(&args, "--seeds")
        .unwrap_or_else(|| "2019".into())
        .split(',')
        .map(str::parse)
        .collect::<Result<_, _>>()?;
    let seconds: f64 = arg(&args, "--seconds").map_or(Ok(10.0), |s| s.parse())?;
    let configs: Vec<(Smoother, f64)> = arg(&args, "--configs")
        .unwrap_or_else(|| "kalman:1,one-euro:1,off:1".into())
        .split(',')
        .map(|c| {
            let (s, k) = c.split_once(':').unwrap_or((c, "1"));
            Ok::<_, Box<dyn std::error::Error + Send + Sync>>((s.parse()?, k.parse()?))
        })
        .collect::<Result<_, _>>()?;
    let motions: Vec<Motion> = arg(&args, "--motions").map_or_else(
        || Ok(Motion::MOVING.to_vec()),
        |m| m.split(',').map(str::parse).collect::<Result<Vec<_>, _>>(),
    )?;

    let frame_iterations: usize = arg(&args, "--frame-iterations")
        .map_or(Ok(TrackOptions::default().frame_iterations), |s| s.parse())?;
    let identity_frames: usize = arg(&args, "--identity-frames")
        .map_or(Ok(TrackOptions::default().identity_frames), |s| s.parse())?;
    let identity_candidates: usize = arg(&args, "--identity-candidates")
        .map_or(Ok(TrackOptions::default().identity_candidates), |s| {
            s.parse()
        })?;
    let opts = LoadOptions::from_env();
    let db = Arc::new(template::load(&TemplateSpec::Default, &opts, &NoProgress)?);
    let anny = template::anny::AnnyOptions {
        cache_dir: opts.cache_dir.clone(),
        wheel: std::env::var_os("KFM_ANNY_WHEEL").map(Into::into),
    };
    let fitter = fit::Fitter::new(Arc::clone(&db), &fit::FitOptions::from(track::fit_method()))?;
    let trackers: Vec<Tracker> = configs
        .iter()
        .map(|&(smoother, smoothing)| {
            Tracker::new(
                fitter.clone(),
                &TrackOptions {
                    smoother,
                    smoothing,
                    frame_iterations,
                    identity_frames,
                    identity_candidates,
                    ..TrackOptions::default()
                },
            )
        })
        .collect::<Result<_, _>>()?;
    let mut all: Vec<Vec<TakeScore>> = vec![Vec::new(); configs.len()];
    for &seed in &seeds {
        let g = Generator::load(
            &anny,
            HoldoutConfig {
                seed,
                ..HoldoutConfig::default()
            },
            &NoProgress,
        )?;
        let calibration = g.calibration_faces(40)?;
        let cal: Vec<_> = calibration
            .iter()
            .map(|f| holdout::run::estimate(&fitter, f, Jaw::Fixed))
            .collect::<Result<_, _>>()?;
        let offset = holdout::FrameOffset::calibrate(calibration.iter().zip(&cal))?;
        for (m, &motion) in motions.iter().enumerate() {
            let config = TakeConfig {
                motion,
                seconds,
                ..TakeConfig::default()
            };
            let t = std::time::Instant::now();
            let take = g.take(m, &config, Jaw::Outline)?;
            let gen_s = t.elapsed().as_secs_f64();
            let t = std::time::Instant::now();
            let per_frame = eval::per_frame_fits(&fitter, &take);
            let pf_s = t.elapsed().as_secs_f64();
            eprintln!(
                "seed {seed} take {m} {}: {} frames generated in {gen_s:.1} s, per-frame fits {pf_s:.1} s",
                motion.name(),
                take.frames.len()
            );
            for (c, tracker) in trackers.iter().enumerate() {
                let (tracked, score) = eval::track_and_score(
                    tracker,
                    &take,
                    &per_frame,
                    &offset,
                    args.iter().any(|a| a == "--stream"),
                )?;
                let [ok, missing, outlier, failed] = tracked.counts();
                eprintln!(
                    "  {:?}:{}: pose {:.2}° vs {:.2}°, 3D {:.4} vs {:.4}, jitter {:.3}° vs {:.3}° (truth {:.3}°), identity {:.4} vs {:.4} (spread {:.4}), frames {ok}/{missing}/{outlier}/{failed}, {:.3} ms/frame {:?}",
                    configs[c].0,
                    configs[c].1,
                    score.tracked.pose_deg,
                    score.per_frame.pose_deg,
                    score.tracked.landmark_3d,
                    score.per_frame.landmark_3d,
                    score.tracked.jitter_deg,
                    score.per_frame.jitter_deg,
                    score.truth_jitter_deg,
                    score.tracked.identity_error,
                    score.per_frame.identity_error,
                    score.per_frame.identity_spread,
                    score.track_ms_per_frame,
                    tracked.timings_ms.stages,
                );
                all[c].push(score);
            }
        }
    }
    println!(
        "| take | pose ° per-frame / tracked | 3D err / IOD per-frame / tracked | jitter ° per-frame / tracked (ratio) | bridged-frame pose ° | identity err / IOD per-frame / tracked | identity spread per-frame |"
    );
    println!("|---|---|---|---|---|---|---|");
    for s in &all[0] {
        println!(
            "| {} ({}) | {:.2} / {:.2} | {:.4} / {:.4} | {:.3} / {:.3} ({:.0} %) | {:.2} | {:.4} / {:.4} | {:.4} |",
            s.motion,
            s.take,
            s.per_frame.pose_deg,
            s.tracked.pose_deg,
            s.per_frame.landmark_3d,
            s.tracked.landmark_3d,
            s.per_frame.jitter_deg,
            s.tracked.jitter_deg,
            100.0 * s.tracked.jitter_deg / s.per_frame.jitter_deg,
            s.tracked.bridged_pose_deg,
            s.per_frame.identity_error,
            s.tracked.identity_error,
            s.per_frame.identity_spread,
        );
    }
    println!();
    println!(
        "| smoother:strength | median pose ° | median 3D / IOD | median jitter ° | jitter / per-frame | identity err / IOD | ms/frame |"
    );
    println!("|---|---|---|---|---|---|---|");
    let col = |s: &[TakeScore], f: &dyn Fn(&TakeScore) -> f64| median(s.iter().map(f).collect());
    let pf = &all[0];
    println!(
        "| per-frame fitting | {:.2} | {:.4} | {:.3} | 100 % | {:.4} | |",
        col(pf, &|s| s.per_frame.pose_deg),
        col(pf, &|s| s.per_frame.landmark_3d),
        col(pf, &|s| s.per_frame.jitter_deg),
        col(pf, &|s| s.per_frame.identity_error),
    );
    for (c, scores) in all.iter().enumerate() {
        println!(
            "| {:?}:{} | {:.2} | {:.4} | {:.3} | {:.0} % | {:.4} | {:.3} |",
            configs[c].0,
            configs[c].1,
            col(scores, &|s| s.tracked.pose_deg),
            col(scores, &|s| s.tracked.landmark_3d),
            col(scores, &|s| s.tracked.jitter_deg),
            100.0 * col(scores, &|s| s.tracked.jitter_deg / s.per_frame.jitter_deg),
            col(scores, &|s| s.tracked.identity_error),
            col(scores, &|s| s.track_ms_per_frame),
        );
    }
    if let Some(path) = arg(&args, "--json") {
        std::fs::write(&path, serde_json::to_string_pretty(&all)?)?;
        eprintln!("wrote {path}");
    }
    Ok(())
}
