//! The method contract: names, determinism, equivalence with psks, sharing.
#![allow(clippy::unwrap_used)]

use fit::method::psks_prior::PsksPriorDetails;
use fit::{FitOptions, Fitter, Method};
use psks::PsksDetails;
use psks::eval::{SyntheticEvalOptions, ground_truth_faces, identity_subset};
use std::sync::{Arc, OnceLock};
use template::TemplateDb;
use template::synthetic::{SyntheticSpec, generate};

/// 8 identities: the first 6 are the template, faces are of the other 2.
fn full() -> &'static TemplateDb {
    static DB: OnceLock<TemplateDb> = OnceLock::new();
    DB.get_or_init(|| generate(&SyntheticSpec::new(8, 20, 11).with_vertices(400)))
}

fn db() -> Arc<TemplateDb> {
    static DB: OnceLock<Arc<TemplateDb>> = OnceLock::new();
    Arc::clone(DB.get_or_init(|| Arc::new(identity_subset(full(), 0..6).unwrap())))
}

fn faces(n: usize) -> Vec<dlm::Landmarks> {
    let o = SyntheticEvalOptions {
        faces: n,
        noise_iod: 0.01,
        ..SyntheticEvalOptions::default()
    };
    ground_truth_faces(full(), 6..8, &o)
        .iter()
        .map(|f| dlm::Landmarks::try_from_points(&f.landmarks).unwrap())
        .collect()
}

fn untimed(mut f: model::Fit) -> model::Fit {
    f.timings_ms = model::Timings::default();
    f
}

#[test]
fn every_method_fits_and_records_its_name() {
    for (name, _) in Method::ALL {
        let options = FitOptions::from(name.parse::<Method>().unwrap());
        let fitter = Fitter::new(db(), &options).unwrap();
        assert_eq!(fitter.method().name(), *name);
        for face in faces(3) {
            let fit = fitter.fit(&face).unwrap();
            assert_eq!(fit.method, *name);
            assert_eq!(fit.version, model::FIT_FORMAT_VERSION);
            assert!(fit.nme > 0.0 && fit.nme < 0.1, "{name}: {}", fit.nme);
            // Each method's own record in `details`.
            match *name {
                "3dmm" => {
                    let d = fit::method::threedmm::ThreeDmmDetails::of(&fit).unwrap();
                    assert_eq!(d.jaw_vertices.len(), 17);
                }
                "psks-prior" => {
                    let d = PsksPriorDetails::of(&fit).unwrap();
                    assert_eq!(d.jaw_vertices.len(), 17);
                    assert!(!d.residual_history.is_empty());
                }
                "bilinear" => {
                    let d = fit::method::bilinear_als::BilinearDetails::of(&fit).unwrap();
                    assert_eq!(d.jaw_vertices.len(), 17);
                }
                _ => {
                    let details = PsksDetails::of(&fit).unwrap();
                    assert!(!details.path.is_empty());
                    assert_eq!(details.refined, *name == "psks-refine");
                }
            }
            // Deterministic, and what the convenience function gives.
            assert_eq!(untimed(fitter.fit(&face).unwrap()), untimed(fit.clone()));
            assert_eq!(
                untimed(fit::fit(&db(), &face, &options).unwrap()),
                untimed(fit)
            );
        }
    }
}

#[test]
fn psks_methods_are_the_psks_fitter() {
    let psks_options = psks::PsksOptions::default();
    let mut on = psks_options.clone();
    on.refine.enabled = true;
    for (method, options) in [
        (Method::Psks(psks_options.clone()), psks_options.clone()),
        (Method::PsksRefine(psks_options), on),
    ] {
        let a = Fitter::new(db(), &FitOptions::from(method)).unwrap();
        let b = psks::Fitter::new(db(), &options);
        for face in faces(2) {
            // `fit::Fitter` adds its verdict to psks's details; the rest is psks's.
            let mut fit = untimed(a.fit(&face).unwrap());
            if let Some(details) = fit.details.as_object_mut() {
                assert!(details.remove("face_likeness").is_some());
            }
            assert_eq!(fit, untimed(b.fit(&face).unwrap()));
        }
    }
}

#[test]
fn a_fitter_is_cheap_to_share_across_threads() {
    let fitter = Fitter::new(db(), &FitOptions::default()).unwrap();
    let fs = faces(4);
    let serial: Vec<_> = fs.iter().map(|f| untimed(fitter.fit(f).unwrap())).collect();
    let handles: Vec<_> = fs
        .into_iter()
        .map(|f| {
            let fitter = fitter.clone();
            std::thread::spawn(move || untimed(fitter.fit(&f).unwrap()))
        })
        .collect();
    let parallel: Vec<_> = handles.into_iter().map(|h| h.join().unwrap()).collect();
    assert_eq!(serial, parallel);
}

#[test]
fn options_round_trip_through_json_and_bad_ones_are_errors() {
    let mut o = FitOptions::from(Method::PsksRefine(psks::PsksOptions::default()));
    o.method.psks_options_mut().unwrap().step = 0.05;
    let json = serde_json::to_string(&o).unwrap();
    assert!(json.contains("\"method\":\"psks-refine\""), "{json}");
    assert_eq!(serde_json::from_str::<FitOptions>(&json).unwrap(), o);
    o.method.psks_options_mut().unwrap().step = 0.0;
    assert!(matches!(
        Fitter::new(db(), &o),
        Err(model::FitError::InvalidOptions(_))
    ));
    let fitter = Fitter::new(db(), &FitOptions::default()).unwrap();
    let mut flat = faces(1)[0].to_arrays();
    flat[45] = flat[36];
    let err = fitter
        .fit(&dlm::Landmarks::try_from_points(&flat).unwrap())
        .unwrap_err();
    assert!(
        matches!(err, model::FitError::DegenerateLandmarks(_)),
        "{err}"
    );
}

#[test]
fn select_keeps_the_lower_residual_of_weak_and_perspective() {
    use fit::method::psks_prior::{CameraChoice, FocalLength};
    let fitter = |focal: FocalLength| {
        let mut method: Method = "psks-prior".parse().unwrap();
        method.psks_prior_options_mut().unwrap().focal_length = focal;
        Fitter::new(db(), &FitOptions::from(method)).unwrap()
    };
    let (select, weak, auto) = (
        fitter(FocalLength::Select),
        fitter(FocalLength::WeakPerspective),
        fitter(FocalLength::Auto),
    );
    let rms = |f: &model::Fit| {
        *PsksPriorDetails::of(f)
            .unwrap()
            .residual_history
            .last()
            .unwrap()
    };
    // Faces 0–3 are stationary at the weak fit, 4 and 5 try perspective.
    let mut choices = Vec::new();
    for face in faces(6) {
        let s = select.fit(&face).unwrap();
        let (w, a) = (weak.fit(&face).unwrap(), auto.fit(&face).unwrap());
        let choice = PsksPriorDetails::of(&s).unwrap().camera_choice;
        // Without a perspective descent at the weak fit, the weak fit stands.
        let best = match choice {
            Some(CameraChoice::WeakStationary) => &w,
            Some(_) if rms(&a) < rms(&w) => &a,
            Some(_) => &w,
            None => panic!("select records its choice"),
        };
        assert_eq!(rms(&s), rms(best));
        assert_eq!(s.fitted_landmarks, best.fitted_landmarks);
        assert_eq!(s.camera, best.camera);
        assert_eq!(s.camera.perspective.is_some(), std::ptr::eq(best, &a));
        assert_eq!(
            choice == Some(CameraChoice::PerspectiveLowerResidual),
            std::ptr::eq(best, &a)
        );
        choices.push(choice);
    }
    assert!(choices.contains(&Some(CameraChoice::WeakStationary)));
    assert!(choices.contains(&Some(CameraChoice::WeakLowerResidual)));
}

#[test]
fn inverse_depth_is_one_fit_that_reports_its_principal_point_only_in_perspective() {
    use fit::method::psks_prior::FocalLength;
    assert_eq!(
        "inverse-depth".parse::<FocalLength>(),
        Ok(FocalLength::InverseDepth)
    );
    // The default camera is this one fit.
    let mut method: Method = "psks-prior".parse().unwrap();
    assert_eq!(
        method.psks_prior_options_mut().map(|o| o.focal_length),
        Some(FocalLength::InverseDepth)
    );
    let fitter = Fitter::new(db(), &FitOptions::from(method)).unwrap();
    for face in faces(6) {
        let fit = fitter.fit(&face).unwrap();
        let details = PsksPriorDetails::of(&fit).unwrap();
        assert_eq!(details.focal_length, FocalLength::InverseDepth);
        assert_eq!(
            details.principal_point_source.is_some(),
            fit.camera.perspective.is_some(),
            "{:?}",
            fit.camera
        );
    }
}

#[test]
fn the_default_fit_refines_eight_initial_views_and_lands_where_sixteen_do() {
    use fit::method::psks_prior::{INITIAL_REFINE_TOP, PsksPriorOptions};
    assert_eq!(INITIAL_REFINE_TOP, 8);
    let mut method: Method = "psks-prior".parse().unwrap();
    assert_eq!(
        method.psks_options().map(|o| o.refine_top),
        Some(INITIAL_REFINE_TOP)
    );
    // PSKS alone keeps its own 16.
    let psks: Method = "psks".parse().unwrap();
    assert_eq!(psks.psks_options().map(|o| o.refine_top), Some(16));
    assert_eq!(
        PsksPriorOptions::default().psks.refine_top,
        INITIAL_REFINE_TOP
    );

    let eight = Fitter::new(db(), &FitOptions::from(method.clone())).unwrap();
    method.psks_options_mut().unwrap().refine_top = 16;
    let sixteen = Fitter::new(db(), &FitOptions::from(method)).unwrap();
    for face in faces(6) {
        let (a, b) = (eight.fit(&face).unwrap(), sixteen.fit(&face).unwrap());
        // The angle of AᵀB, from its trace (clamped: equal poses round past 1).
        let trace = (a.camera.rotation.inverse() * b.camera.rotation)
            .matrix()
            .trace();
        let angle = ((trace - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees();
        assert!(angle < 0.25, "poses {angle}° apart");
        assert!((a.nme - b.nme).abs() < 1e-3, "NME {} vs {}", a.nme, b.nme);
    }
}

/// With both starts the fit keeps the lower energy, says how close the
/// other came, and is deterministic; a single start records no ratio.
#[test]
fn both_starts_keep_the_lower_energy_and_report_the_runner_up() {
    use fit::method::psks_prior::{PsksPriorOptions, StartFace};
    let fitter = |start: StartFace| {
        Fitter::new(
            db(),
            &FitOptions::from(Method::PsksPrior(PsksPriorOptions {
                start,
                ..PsksPriorOptions::default()
            })),
        )
        .unwrap()
    };
    let (initial, mean, both) = (
        fitter(StartFace::Initial),
        fitter(StartFace::Mean),
        fitter(StartFace::Both),
    );
    // The landmark term at the result: the starts' fits differ in it when
    // they end in different minima.
    let landmark_term = |f: &model::Fit| {
        PsksPriorDetails::of(f)
            .unwrap()
            .residual_history
            .last()
            .copied()
            .unwrap()
    };
    for face in faces(6) {
        let b = both.fit(&face).unwrap();
        let d = PsksPriorDetails::of(&b).unwrap();
        assert_eq!(d.start, StartFace::Both);
        let ratio = d
            .runner_up_energy_ratio
            .expect("a runner-up with two starts");
        assert!(ratio >= 1.0 && ratio.is_finite(), "ratio {ratio}");
        let (i, m) = (initial.fit(&face).unwrap(), mean.fit(&face).unwrap());
        assert_eq!(
            PsksPriorDetails::of(&i).unwrap().runner_up_energy_ratio,
            None
        );
        // The kept fit is one of the two single-start fits, to the bit.
        let kept = [&i, &m]
            .into_iter()
            .find(|f| f.camera.rotation == b.camera.rotation)
            .expect("the kept fit is one of the starts' fits");
        assert_eq!(kept.expression_weights, b.expression_weights);
        assert_eq!(landmark_term(kept), landmark_term(&b));
        let energy = |f: &model::Fit| PsksPriorDetails::of(f).unwrap().energy;
        assert!(energy(&b) > 0.0);
        assert_eq!(energy(&b), energy(&i).min(energy(&m)));
        let other = energy(&i).max(energy(&m));
        assert!((ratio - other / energy(&b)).abs() < 1e-12, "{ratio}");
        assert_eq!(untimed(both.fit(&face).unwrap()), untimed(b));
    }
}

#[test]
fn the_baselines_read_back_the_models_they_stored_and_fit_the_same() {
    use fit::method::bilinear_als::BilinearAlsOptions;
    use fit::method::threedmm::ThreeDmmOptions;
    use fit::model_cache::ModelCache;
    let dir = tempfile::tempdir().unwrap();
    let cache = ModelCache::Dir(dir.path().to_owned());
    let stored = |ext: &str| {
        std::fs::read_dir(dir.path().join("templates"))
            .map(|d| {
                d.filter_map(Result::ok)
                    .filter(|e| e.path().extension().is_some_and(|x| x == ext))
                    .count()
            })
            .unwrap_or(0)
    };
    let methods = [
        (
            Method::ThreeDmm(ThreeDmmOptions {
                cache: cache.clone(),
                ..ThreeDmmOptions::default()
            }),
            Method::ThreeDmm(ThreeDmmOptions {
                cache: ModelCache::Off,
                ..ThreeDmmOptions::default()
            }),
        ),
        (
            Method::Bilinear(BilinearAlsOptions {
                cache: cache.clone(),
                ..BilinearAlsOptions::default()
            }),
            Method::Bilinear(BilinearAlsOptions {
                cache: ModelCache::Off,
                ..BilinearAlsOptions::default()
            }),
        ),
    ];
    for (n, (cached, built)) in methods.into_iter().enumerate() {
        let first = Fitter::new(db(), &FitOptions::from(cached.clone())).unwrap();
        assert_eq!(
            stored(fit::model_cache::EXTENSION),
            n + 1,
            "{}",
            cached.name()
        );
        // A second process reads the file; a third builds without a cache.
        let second = Fitter::new(db(), &FitOptions::from(cached)).unwrap();
        let third = Fitter::new(db(), &FitOptions::from(built)).unwrap();
        assert_eq!(stored(fit::model_cache::EXTENSION), n + 1);
        for face in faces(3) {
            let a = untimed(first.fit(&face).unwrap());
            assert_eq!(untimed(second.fit(&face).unwrap()), a);
            assert_eq!(untimed(third.fit(&face).unwrap()), a);
        }
    }
}
