//! `kfm distance A B`: the Kendall distance between two configurations.

use crate::args::DistanceArgs;
use crate::error::{CliError, CliResult};
use anyhow::anyhow;
use kfm::dlm::{Configuration, read_configuration};
use kfm::kendall_core::{self as kc, PreShape};
use serde::Serialize;
use std::path::Path;

/// What `kfm distance` prints.
#[derive(Debug, Serialize)]
struct DistanceReport {
    /// ρ ∈ [0, π/2].
    kendall_distance: f64,
    /// θ with B ≈ R(θ)·A (2D; `null` in 3D): rotating B by −θ aligns it to A.
    rotation_deg: Option<f64>,
    /// Points per configuration.
    points: usize,
    /// 2 or 3.
    dimension: usize,
}

pub fn run(args: &DistanceArgs) -> CliResult<()> {
    let a = read_configuration(&args.a).map_err(CliError::input)?;
    let b = read_configuration(&args.b).map_err(CliError::input)?;
    let report = match (&a, &b) {
        (Configuration::Planar(pa), Configuration::Planar(pb)) => {
            let (za, zb) = pre_shapes(pa, pb, &args.a, &args.b)?;
            DistanceReport {
                kendall_distance: kc::planar::distance(&za, &zb),
                rotation_deg: Some(kc::planar::rotation_angle(&za, &zb).to_degrees()),
                points: pa.len(),
                dimension: 2,
            }
        }
        (Configuration::Spatial(pa), Configuration::Spatial(pb)) => {
            let (za, zb) = pre_shapes(pa, pb, &args.a, &args.b)?;
            DistanceReport {
                kendall_distance: kc::distance(&za, &zb),
                rotation_deg: None,
                points: pa.len(),
                dimension: 3,
            }
        }
        _ => {
            return Err(CliError::input(anyhow!(
                "{} is {}D but {} is {}D: both configurations need the same dimension",
                args.a.display(),
                dimension(&a),
                args.b.display(),
                dimension(&b)
            )));
        }
    };
    crate::out::print(&super::to_json_line(&report)?)
}

/// Pre-shapes of both configurations, with errors that name the file at fault.
fn pre_shapes<const M: usize>(
    a: &[kc::Point<M>],
    b: &[kc::Point<M>],
    path_a: &Path,
    path_b: &Path,
) -> CliResult<(PreShape<M>, PreShape<M>)> {
    if a.len() != b.len() {
        return Err(CliError::input(anyhow!(
            "{} has {} points but {} has {}: both configurations need the same number",
            path_a.display(),
            a.len(),
            path_b.display(),
            b.len()
        )));
    }
    let pre_shape = |points: &[kc::Point<M>], path: &Path| {
        PreShape::try_new(points).map_err(|e| CliError::input(anyhow!("{}: {e}", path.display())))
    };
    Ok((pre_shape(a, path_a)?, pre_shape(b, path_b)?))
}

fn dimension(c: &Configuration) -> usize {
    match c {
        Configuration::Planar(_) => 2,
        Configuration::Spatial(_) => 3,
    }
}
