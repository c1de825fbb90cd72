//! The hold-out generator on the real sources. Needs the anny wheel (env
//! `KFM_ANNY_WHEEL`, or the cache at `KFM_CACHE_DIR`); without one the tests
//! print a skip message and pass, unless env `CI` is set.
#![allow(clippy::unwrap_used)]

use holdout::generator::Projection;
use holdout::{Generator, HoldoutConfig, Pose, Scene};
use nalgebra::Vector3;
use std::sync::OnceLock;
use template::anny::sources::template_expression_units;
use template::anny::{AnnyError, AnnyOptions, Sources, expression};
use template::rng::SplitMix64;

fn sources() -> Option<&'static Sources> {
    static S: OnceLock<Option<Sources>> = OnceLock::new();
    S.get_or_init(|| {
        let cache_dir = std::env::var_os("KFM_CACHE_DIR")
            .map(Into::into)
            .unwrap_or_else(|| std::env::temp_dir().join("kfm-cache"));
        let wheel = std::env::var_os("KFM_ANNY_WHEEL")
            .filter(|w| !w.is_empty())
            .map(Into::into);
        match Sources::load(&AnnyOptions { cache_dir, wheel }, &template::NoProgress) {
            Ok(s) => Some(s),
            Err(e @ (AnnyError::PipUnavailable { .. } | AnnyError::DownloadFailed { .. }))
                if std::env::var_os("CI").is_none() =>
            {
                eprintln!("SKIPPED hold-out test: no anny wheel available ({e})");
                None
            }
            Err(e) => panic!("reading the sources failed: {e}"),
        }
    })
    .as_ref()
}

fn generator(config: HoldoutConfig) -> Option<Generator> {
    Some(Generator::new(sources()?.clone(), config).unwrap())
}

fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

#[test]
fn the_same_seed_gives_the_same_faces_bit_for_bit() {
    let Some(g) = generator(HoldoutConfig::default()) else {
        return;
    };
    let h = generator(HoldoutConfig::default()).unwrap();
    let other = generator(HoldoutConfig {
        seed: 7,
        ..HoldoutConfig::default()
    })
    .unwrap();
    for k in [0, 1, 17, 250] {
        let (a, b) = (g.face(k).unwrap(), h.face(k).unwrap());
        assert_eq!(a.scene, b.scene);
        assert_eq!(a.landmarks_3d, b.landmarks_3d);
        assert_eq!(a.fixed, b.fixed);
        assert_eq!(a.outline, b.outline);
        assert_eq!(a.jaw, b.jaw);
        assert_ne!(other.face(k).unwrap().scene, a.scene, "seed 7 face {k}");
    }
    // faces in parallel are the faces one by one
    let all = g.faces(6).unwrap();
    assert_eq!(all[5].outline, g.face(5).unwrap().outline);
}

#[test]
fn noise_free_faces_reproject_exactly_from_the_ground_truth() {
    let Some(g) = generator(HoldoutConfig {
        noise_iod: 0.0,
        ..HoldoutConfig::default()
    }) else {
        return;
    };
    let (mut weak, mut persp) = (0, 0);
    for k in 0..12 {
        let f = g.face(k).unwrap();
        let cam = &f.scene.camera;
        let t = Vector3::from(cam.head_centre);
        for (i, (x3, head)) in f.landmarks_3d.iter().zip(&f.head_landmarks).enumerate() {
            // the 3D truth is the head-frame landmark under the true pose
            let x = f.rotation * Vector3::from(*head) + t;
            assert!((x - Vector3::from(*x3)).norm() < 1e-12);
            let [cx, cy] = cam.principal_point;
            let p = match cam.projection {
                Projection::WeakPerspective { scale } => {
                    weak += 1;
                    [cx + scale * x3[0], cy - scale * x3[1]]
                }
                Projection::Perspective { focal } => {
                    persp += 1;
                    [cx - focal * x3[0] / x3[2], cy + focal * x3[1] / x3[2]]
                }
            };
            let input = f.fixed.points()[i];
            assert!(dist2(p, [input.x, input.y]) < 1e-9, "face {k} landmark {i}");
        }
        // the face is in the picture and of a realistic size
        let iod = f.fixed.inter_ocular();
        assert!((40.0..400.0).contains(&iod), "face {k}: IOD {iod} px");
        for p in f.fixed.points() {
            assert!(
                p.x > 0.0 && p.x < 1280.0 && p.y > 0.0 && p.y < 960.0,
                "face {k}: {p:?}"
            );
        }
    }
    assert!(weak > 0 && persp > 0, "both cameras");
}

#[test]
fn the_noise_has_the_configured_size() {
    let Some(g) = generator(HoldoutConfig::default()) else {
        return;
    };
    let (mut sum, mut count) = (0.0, 0);
    for k in 0..40 {
        let f = g.face(k).unwrap();
        let iod = dist2(f.clean_fixed[36], f.clean_fixed[45]);
        for (p, c) in f.fixed.points().iter().zip(&f.clean_fixed) {
            sum += ((p.x - c[0]) / iod).powi(2) + ((p.y - c[1]) / iod).powi(2);
            count += 2;
        }
        // the outline variant carries the same noise
        for (i, (p, c)) in f.outline.points().iter().zip(&f.clean_outline).enumerate() {
            let q = f.fixed.points()[i];
            let c0 = f.clean_fixed[i];
            assert!(((p.x - c[0]) - (q.x - c0[0])).abs() < 1e-9);
        }
    }
    let sigma = (sum / f64::from(count)).sqrt();
    assert!((sigma - 0.015).abs() < 0.0015, "noise σ {sigma} IOD");
}

fn posed(g: &Generator, k: usize, yaw: f64) -> Scene {
    let mut s = g.scene(k);
    s.pose = Pose {
        yaw_deg: yaw,
        pitch_deg: 0.0,
        roll_deg: 0.0,
    };
    s.camera.projection = Projection::WeakPerspective { scale: 2000.0 };
    s.camera.head_centre = [0.0, 0.0, -0.7];
    s
}

#[test]
fn the_outline_jaw_is_the_fixed_jaw_at_yaw_0_and_moves_out_when_turned() {
    let Some(g) = generator(HoldoutConfig {
        noise_iod: 0.0,
        ..HoldoutConfig::default()
    }) else {
        return;
    };
    for k in 0..6 {
        // yaw 0: no side turned away, the variants agree exactly ...
        let s = posed(&g, k, 0.0);
        let f = g.realise(k, s.clone(), &mut SplitMix64::new(3)).unwrap();
        assert_eq!(f.clean_outline, f.clean_fixed, "face {k}");
        // ... and a few degrees off frontal they stay close (the outline leaves
        // the jaw vertices continuously)
        let iod = dist2(f.clean_fixed[36], f.clean_fixed[45]);
        for yaw in [-5.0, 5.0] {
            let f = g
                .realise(k, posed(&g, k, yaw), &mut SplitMix64::new(3))
                .unwrap();
            let gaps: Vec<f64> = (0..17)
                .map(|j| dist2(f.clean_outline[j], f.clean_fixed[j]) / iod)
                .collect();
            let (mean, worst) = (
                gaps.iter().sum::<f64>() / 17.0,
                gaps.iter().copied().fold(0.0, f64::max),
            );
            eprintln!(
                "face {k}, yaw {yaw}: outline − fixed mean {:.2} %, max {:.2} % IOD",
                100.0 * mean,
                100.0 * worst
            );
            assert!(
                mean < 0.01 && worst < 0.05,
                "face {k}, yaw {yaw}: mean {mean}, max {worst}"
            );
        }

        // turned: the side turned away moves out along the image x axis, the other stays
        for yaw in [30.0, 45.0, -30.0, -60.0] {
            let f = g
                .realise(k, posed(&g, k, yaw), &mut SplitMix64::new(3))
                .unwrap();
            let iod = dist2(f.clean_fixed[36], f.clean_fixed[45]);
            // positive yaw turns the subject's left (points 9–16, image right) away
            let (away, near): (Vec<usize>, Vec<usize>) = if yaw > 0.0 {
                ((10..17).collect(), (0..7).collect())
            } else {
                ((0..7).collect(), (10..17).collect())
            };
            let out = if yaw > 0.0 { 1.0 } else { -1.0 };
            let shift: f64 = away
                .iter()
                .map(|&j| out * (f.clean_outline[j][0] - f.clean_fixed[j][0]) / iod)
                .sum::<f64>()
                / away.len() as f64;
            let moved = away.iter().filter(|&&j| f.jaw.moved[j]).count();
            eprintln!(
                "face {k}, yaw {yaw}: {moved} of 7 turned-away points moved, out by {:.1} % IOD on average",
                100.0 * shift
            );
            assert!(
                shift > 0.02,
                "face {k}, yaw {yaw}: turned-away jaw moved out by {shift} IOD"
            );
            assert!(away.iter().all(|&j| f.jaw.turned_away[j]));
            assert!(moved >= 4, "face {k}, yaw {yaw}: {moved} moved");
            // and never inwards at the upper jaw (towards the chin "out" turns downwards)
            for &j in away.iter().filter(|&&j| j <= 4 || j >= 12) {
                assert!(
                    out * (f.clean_outline[j][0] - f.clean_fixed[j][0]) > -0.01 * iod,
                    "face {k}, yaw {yaw}, point {j}"
                );
            }
            for &j in &near {
                assert_eq!(
                    f.clean_outline[j], f.clean_fixed[j],
                    "face {k}, yaw {yaw}, point {j}"
                );
            }
        }
    }
}

#[test]
fn held_out_identities_are_not_template_identities() {
    let Some(g) = generator(HoldoutConfig::default()) else {
        return;
    };
    let s = g.sources();
    let lv = s.landmark_vertices();
    let neutral = |mesh: Vec<[f64; 3]>| -> Vec<[f64; 3]> {
        let c = template::anny::sources::bbox_centre(&mesh);
        lv.iter()
            .map(|&v| [0, 1, 2].map(|a| mesh[v as usize][a] - c[a]))
            .collect()
    };
    let rms = |a: &[[f64; 3]], b: &[[f64; 3]]| {
        (a.iter()
            .zip(b)
            .map(|(p, q)| (0..3).map(|i| (p[i] - q[i]).powi(2)).sum::<f64>())
            .sum::<f64>()
            / a.len() as f64)
            .sqrt()
    };
    let template: Vec<Vec<[f64; 3]>> = (0..150).map(|i| neutral(s.template_identity(i))).collect();
    let mut inter: Vec<f64> = (0..150)
        .map(|i| {
            (0..150)
                .filter(|&j| j != i)
                .map(|j| rms(&template[i], &template[j]))
                .fold(f64::MAX, f64::min)
        })
        .collect();
    inter.sort_by(f64::total_cmp);
    let inter_median = inter[75];
    let mut held: Vec<f64> = (0..40)
        .map(|k| {
            let r = g.scene(k).recipe;
            assert!(r.identity_stream >= 150);
            let mut neutral_recipe = r.clone();
            neutral_recipe.expression.clear();
            let h = neutral(s.identity(&neutral_recipe.macro_model(), &neutral_recipe.local));
            template.iter().map(|t| rms(&h, t)).fold(f64::MAX, f64::min)
        })
        .collect();
    held.sort_by(f64::total_cmp);
    eprintln!(
        "nearest template identity (rms over the 68 neutral landmarks): held-out min {:.2} mm, median {:.2} mm; template to template median {:.2} mm",
        1e3 * held[0],
        1e3 * held[20],
        1e3 * inter_median
    );
    assert!(
        held[0] > 1e-4,
        "a held-out identity is (nearly) a template identity"
    );
    assert!(
        held[20] > 0.5 * inter_median,
        "held-out identities are much closer to the template than its identities to each other"
    );
}

#[test]
fn held_out_expressions_are_not_template_expressions() {
    let Some(g) = generator(HoldoutConfig::default()) else {
        return;
    };
    let s = g.sources();
    let lv = s.landmark_vertices();
    let offsets = |units: &[(usize, f64)]| -> Vec<[f64; 3]> {
        let d = s.expression(units);
        lv.iter().map(|&v| d[v as usize]).collect()
    };
    let template: Vec<Vec<[f64; 3]>> = expression::EXPRESSIONS
        .iter()
        .map(|e| offsets(&template_expression_units(e)))
        .collect();
    let rms = |a: &[[f64; 3]], b: &[[f64; 3]]| {
        (a.iter()
            .zip(b)
            .map(|(p, q)| (0..3).map(|i| (p[i] - q[i]).powi(2)).sum::<f64>())
            .sum::<f64>()
            / a.len() as f64)
            .sqrt()
    };
    let config = g.config().clone();
    for k in 0..100 {
        let r = g.scene(k).recipe;
        let n = r.expression.len();
        assert!(
            (config.units[0]..=config.units[1]).contains(&n),
            "face {k}: {n} units"
        );
        assert!(r.expression.iter().all(|&(_, w)| (0.2..=1.0).contains(&w)));
        let names: Vec<&str> = r.expression_names().iter().map(|u| u.0).collect();
        assert!(!names.contains(&"mouthClose") && !names.contains(&"tongueOut"));
        for (e, te) in expression::EXPRESSIONS.iter().enumerate() {
            assert_ne!(
                r.expression,
                template_expression_units(te),
                "face {k} wears template expression {e}"
            );
        }
        let nearest = template
            .iter()
            .map(|t| rms(&offsets(&r.expression), t))
            .fold(f64::MAX, f64::min);
        assert!(
            nearest > 1e-5,
            "face {k}: expression within {nearest} m of a template expression"
        );
    }
}
