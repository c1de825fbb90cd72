//! Time to build the model (without and with the mesh part) of a prepared
//! template, and to read it back from its stored bytes:
//! `cargo run --release -p kfm-bilinear --example build_time -- CACHE.kfmt`.
use bilinear::{BasisOptions, BilinearModel};
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .ok_or("usage: build_time CACHE.kfmt")?;
    let db = template::cache::open_cache(std::path::Path::new(&path))?;
    for mesh in [false, true] {
        let t = Instant::now();
        let m = BilinearModel::try_from_template(
            &db,
            &BasisOptions {
                mesh,
                ..BasisOptions::default()
            },
        )?;
        println!(
            "mesh {mesh}: {:.0} ms (rank {}, ρ {}, mesh ρ {:?})",
            t.elapsed().as_secs_f64() * 1e3,
            m.identity_rank(),
            m.expression_coupling_rank(),
            m.mesh_delta_rank()
        );
    }
    let model = BilinearModel::try_from_template(&db, &BasisOptions::default())?;
    let mut bytes = Vec::new();
    model.write_to(&db, &mut bytes)?;
    let t = Instant::now();
    let back = BilinearModel::read_from(&db, &mut bytes.as_slice())?;
    println!(
        "stored: {:.1} MB, read back in {:.1} ms (rank {})",
        bytes.len() as f64 / 1e6,
        t.elapsed().as_secs_f64() * 1e3,
        back.identity_rank()
    );
    Ok(())
}
