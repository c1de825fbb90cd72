//! The ground-truth benchmark at a size that runs in debug builds, with sane bounds.
#![allow(clippy::unwrap_used)]

use psks::FitError;
use psks::eval::{SyntheticEvalOptions, run_synthetic, try_run_synthetic};

#[test]
fn synthetic_faces_are_fitted_within_bounds() {
    let o = SyntheticEvalOptions {
        identities: 20,
        held_out: 6,
        expressions: 20,
        vertices: 400,
        faces: 30,
        noise_iod: 0.005,
        seed: 3,
        ..SyntheticEvalOptions::default()
    };
    let report = run_synthetic(&o);
    assert_eq!(report.rows.len(), 4);
    let table = report.to_table();
    for r in &report.rows {
        assert_eq!(r.failures, 0, "{table}");
        assert!(r.pose_error_median_deg < 3.0, "{table}");
        assert!(r.pose_error_p90_deg < 8.0, "{table}");
        // A 20-identity template explains part of an unseen identity with expression
        // weights; the 50-identity default benchmark reaches ~92 %.
        assert!(r.expression_top1 >= 0.5, "{table}");
        assert!(r.nme_median < 0.03, "{table}");
        assert!(r.kendall_error_median < 0.05, "{table}");
    }
    let json = serde_json::to_string(&report).unwrap();
    assert!(json.contains("\"pose_error_median_deg\""));
}

#[test]
fn more_noise_fits_worse() {
    let base = SyntheticEvalOptions {
        identities: 10,
        held_out: 4,
        vertices: 400,
        faces: 20,
        seed: 4,
        searches: vec![psks::SearchKind::Factored],
        variants: vec![dlm::DlmVariant::Kendall],
        ..SyntheticEvalOptions::default()
    };
    let clean = run_synthetic(&SyntheticEvalOptions {
        noise_iod: 0.0,
        ..base.clone()
    });
    let noisy = run_synthetic(&SyntheticEvalOptions {
        noise_iod: 0.02,
        ..base
    });
    assert!(noisy.rows[0].kendall_error_median > clean.rows[0].kendall_error_median);
    assert!(noisy.rows[0].nme_median > clean.rows[0].nme_median);
}

#[test]
fn bad_benchmark_options_are_errors_naming_the_option() {
    let cases: Vec<(SyntheticEvalOptions, &str)> = vec![
        (
            SyntheticEvalOptions {
                faces: 0,
                ..Default::default()
            },
            "faces",
        ),
        (
            SyntheticEvalOptions {
                identities: usize::MAX,
                held_out: 2,
                ..Default::default()
            },
            "overflow",
        ),
        (
            SyntheticEvalOptions {
                noise_iod: f64::NAN,
                ..Default::default()
            },
            "noise_iod",
        ),
        (
            SyntheticEvalOptions {
                max_yaw_deg: f64::INFINITY,
                ..Default::default()
            },
            "max_yaw_deg",
        ),
        (
            SyntheticEvalOptions {
                max_roll_deg: -1.0,
                ..Default::default()
            },
            "max_roll_deg",
        ),
    ];
    for (o, needle) in cases {
        match try_run_synthetic(&o) {
            Err(FitError::InvalidOptions(m)) => assert!(m.contains(needle), "{m}"),
            other => panic!("{needle}: {other:?}"),
        }
    }
}
