//! The tracker on perfect data: noise-free takes (a still head, a pan of one
//! pixel per frame, the same rounded to whole pixels) of faces the model can
//! fit exactly (its own landmarks, projected) and of a real face
//! (`examples/camera.json`), at any yaw, mirrored too. A tracker must handle
//! them: every frame tracked, nothing non-finite, never an error. Needs the
//! default template (`KFM_CACHE_DIR`, `KFM_ANNY_WHEEL`); without it the tests
//! print a skip notice and pass, unless `CI` or `KFM_REQUIRE_ALL_CHECKS` is set.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{Rotation3, Vector3};
use proptest::prelude::*;
use std::sync::{Arc, OnceLock};
use track::{Frame, FrameStatus, Take, TrackOptions, Tracker};

fn tracker() -> Option<&'static Tracker> {
    static T: OnceLock<Option<Tracker>> = OnceLock::new();
    T.get_or_init(|| {
        let opts = template::LoadOptions::from_env();
        let made = template::load(
            &template::TemplateSpec::Default,
            &opts,
            &template::NoProgress,
        )
        .map_err(|e| e.to_string())
        .and_then(|db| {
            let fitter =
                fit::Fitter::new(Arc::new(db), &fit::FitOptions::from(track::fit_method()))
                    .map_err(|e| e.to_string())?;
            Tracker::new(fitter, &TrackOptions::default()).map_err(|e| e.to_string())
        });
        match made {
            Ok(t) => Some(t),
            Err(e) => {
                assert!(
                    std::env::var_os("CI").is_none()
                        && std::env::var_os("KFM_REQUIRE_ALL_CHECKS").is_none(),
                    "the default template is missing: {e}"
                );
                use std::io::Write;
                let _ = writeln!(
                    std::io::stderr(),
                    "kfm tests: SKIPPED: kfm-track perfect data: no default template ({e})"
                );
                None
            }
        }
    })
    .as_ref()
}

/// The landmarks of `examples/camera.json`, pixels.
fn camera_face() -> [[f64; 2]; 68] {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/camera.json");
    let faces = dlm::read_faces(std::path::Path::new(path), &dlm::ReadOptions::default()).unwrap();
    faces.faces[0].landmarks.to_arrays()
}

/// The model's own landmarks (mean identity, neutral expression) seen at
/// (yaw, pitch, roll) degrees, scaled to an inter-ocular distance of about
/// 80 px and centred at (320, 240): data the model fits exactly.
fn model_face(tracker: &Tracker, yaw: f64, pitch: f64, roll: f64) -> [[f64; 2]; 68] {
    let model = tracker.fitter().face_model();
    let ni = model.identity_count();
    let ne = model.expression_count();
    let alpha = vec![1.0 / ni as f64; ni];
    let beta: Vec<f64> = (0..ne).map(|e| f64::from(u8::from(e == 0))).collect();
    let x = model.try_landmarks(&alpha, &beta).unwrap();
    let r = Rotation3::from_axis_angle(&Vector3::z_axis(), roll.to_radians())
        * Rotation3::from_axis_angle(&Vector3::x_axis(), pitch.to_radians())
        * Rotation3::from_axis_angle(&Vector3::y_axis(), yaw.to_radians());
    let p = |v: &[f64; 3]| Vector3::from(*v);
    let iod = (p(&x[36]) - p(&x[45])).norm();
    let s = 80.0 / iod;
    std::array::from_fn(|j| {
        let q = r * p(&x[j]);
        [320.0 + s * q.x, 240.0 - s * q.y]
    })
}

/// `n` frames at 30 fps of `points` moved `dx` px per frame, rounded to
/// whole pixels when asked.
fn take(points: &[[f64; 2]; 68], n: usize, dx: f64, round: bool) -> Vec<Frame> {
    (0..n)
        .map(|k| {
            let moved: Vec<[f64; 2]> = points
                .iter()
                .map(|p| {
                    let q = [p[0] + dx * k as f64, p[1]];
                    if round { q.map(f64::round) } else { q }
                })
                .collect();
            Frame {
                time: k as f64 / 30.0,
                landmarks: Some(dlm::Landmarks::try_from_points(&moved).unwrap()),
            }
        })
        .collect()
}

fn mirrored(points: &[[f64; 2]; 68]) -> [[f64; 2]; 68] {
    points.map(|p| [640.0 - p[0], p[1]])
}

/// Every frame tracked and finite, whole take and stream alike.
fn check(tracker: &Tracker, frames: &[Frame], what: &str) -> Result<(), TestCaseError> {
    let whole = tracker.track(frames);
    let streamed = tracker.track_stream(frames);
    for (how, take) in [("track", whole), ("stream", streamed)] {
        let take: Take = match take {
            Ok(t) => t,
            Err(e) => return Err(TestCaseError::fail(format!("{what}: {how}: {e}"))),
        };
        let [tracked, ..] = take.counts();
        prop_assert_eq!(
            tracked,
            frames.len(),
            "{}: {}: {:?}",
            what,
            how,
            take.frames.iter().map(|f| f.status).collect::<Vec<_>>()
        );
        for f in &take.frames {
            prop_assert!(f.status == FrameStatus::Tracked);
            prop_assert!(
                f.nme.is_some_and(f64::is_finite),
                "{}: {}: nme {:?}",
                what,
                how,
                f.nme
            );
            prop_assert!(
                f.camera
                    .rotation_rows()
                    .iter()
                    .flatten()
                    .all(|v| v.is_finite())
                    && f.pose.yaw_deg.is_finite(),
                "{}: {}: frame {} camera not finite",
                what,
                how,
                f.index
            );
        }
    }
    Ok(())
}

fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config(12))]

    #[test]
    fn a_noise_free_take_of_the_model_is_tracked_at_any_pose(
        yaw in -150.0..150.0f64,
        pitch in -25.0..25.0f64,
        roll in -30.0..30.0f64,
        motion in 0..3usize,
        mirror in any::<bool>(),
    ) {
        let Some(t) = tracker() else { return Ok(()) };
        let mut face = model_face(t, yaw, pitch, roll);
        if mirror {
            face = mirrored(&face);
        }
        let (dx, round) = [(0.0, false), (1.0, false), (1.0, true)][motion];
        let what = format!("yaw {yaw:.0} pitch {pitch:.0} roll {roll:.0} mirror {mirror} dx {dx} round {round}");
        check(t, &take(&face, 30, dx, round), &what)?;
    }
}

#[test]
fn a_still_pan_and_rounded_take_of_a_real_face_is_tracked() {
    let Some(t) = tracker() else { return };
    let face = camera_face();
    for (dx, round) in [(0.0, false), (1.0, false), (1.0, true)] {
        check(
            t,
            &take(&face, 30, dx, round),
            &format!("camera.json dx {dx} round {round}"),
        )
        .unwrap();
        check(
            t,
            &take(&mirrored(&face), 30, dx, round),
            &format!("camera.json mirrored dx {dx} round {round}"),
        )
        .unwrap();
    }
}

#[test]
fn still_takes_at_large_yaw_are_tracked() {
    let Some(t) = tracker() else { return };
    for yaw in [95.0, 110.0, 130.0, 150.0, -120.0] {
        check(
            t,
            &take(&model_face(t, yaw, 0.0, 0.0), 30, 0.0, false),
            &format!("yaw {yaw}"),
        )
        .unwrap();
    }
}

#[test]
fn a_finished_stream_refuses_further_frames() {
    let Some(t) = tracker() else { return };
    let frames = take(&camera_face(), 3, 1.0, false);
    let mut stream = t.stream();
    for f in &frames[..2] {
        assert!(
            stream.push(f.clone()).unwrap().is_empty(),
            "the warm-up holds"
        );
    }
    assert_eq!(stream.finish().unwrap().len(), 2);
    let e = stream.push(frames[2].clone());
    assert!(
        matches!(e, Err(track::TrackError::Finished)),
        "a push after finish returned {:?}",
        e.map(|v| v.len())
    );
    assert!(
        stream.finish().unwrap().is_empty(),
        "finishing again gives nothing"
    );
}
