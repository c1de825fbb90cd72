//! Runs the ground-truth benchmark:
//! `cargo run --release -p psks --example eval_synthetic -- [faces] [noise] [step_halvings] [identities] [json]`.
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mut o = psks::eval::SyntheticEvalOptions::default();
    if let Some(f) = args.get(1).and_then(|s| s.parse().ok()) {
        o.faces = f;
    }
    if let Some(n) = args.get(2).and_then(|s| s.parse().ok()) {
        o.noise_iod = n;
    }
    if let Some(h) = args.get(3).and_then(|s| s.parse().ok()) {
        o.fit.step_halvings = h;
    }
    if let Some(i) = args.get(4).and_then(|s| s.parse().ok()) {
        o.identities = i;
    }
    let r = psks::eval::run_synthetic(&o);
    if args.iter().any(|a| a == "json") {
        println!("{}", serde_json::to_string_pretty(&r).unwrap_or_default());
    } else {
        print!("{}", r.to_table());
    }
}
