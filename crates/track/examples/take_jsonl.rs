//! Writes a synthetic take (`holdout::take`) as `kfm track` input: one JSON
//! line per frame, `{"t": seconds, "landmarks": [[x, y], …], "image": {…}}`,
//! `"landmarks": null` for a dropped frame.
//!
//! `cargo run --release -p kfm-track --example take_jsonl -- OUT.jsonl [motion] [seconds] [seed]`
//! (motions: still, yaw-sweep, nod, roll, mixed, shake; needs the anny wheel).
use holdout::take::TakeConfig;
use holdout::{Generator, HoldoutConfig, Jaw, Motion};
use std::io::Write;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = args.first().ok_or("give the output path")?;
    let motion: Motion = args.get(1).map_or(Ok(Motion::Mixed), |m| m.parse())?;
    let seconds: f64 = args.get(2).map_or(Ok(10.0), |s| s.parse())?;
    let seed: u64 = args.get(3).map_or(Ok(2019), |s| s.parse())?;
    let opts = template::LoadOptions::from_env();
    let anny = template::anny::AnnyOptions {
        cache_dir: opts.cache_dir.clone(),
        wheel: std::env::var_os("KFM_ANNY_WHEEL").map(Into::into),
    };
    let config = HoldoutConfig {
        seed,
        ..HoldoutConfig::default()
    };
    let image = config.image;
    let g = Generator::load(&anny, config, &template::NoProgress)?;
    let take = g.take(
        0,
        &TakeConfig {
            motion,
            seconds,
            ..TakeConfig::default()
        },
        Jaw::Outline,
    )?;
    let mut w = std::io::BufWriter::new(std::fs::File::create(out)?);
    for f in &take.frames {
        let landmarks = f.input.as_ref().map(|l| l.to_arrays().to_vec());
        let line = serde_json::json!({
            "t": f.time,
            "landmarks": landmarks,
            "image": {"width": image.width, "height": image.height},
        });
        writeln!(w, "{line}")?;
    }
    w.flush()?;
    eprintln!("{} frames ({}) → {out}", take.frames.len(), motion.name());
    Ok(())
}
