//! The tracker on synthetic takes (`holdout::take`). Needs the default
//! template and the anny wheel (`KFM_CACHE_DIR`, `KFM_ANNY_WHEEL`); without
//! them the tests print a skip notice and pass, unless `CI` or
//! `KFM_REQUIRE_ALL_CHECKS` is set.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use holdout::take::{Corruption, TakeConfig};
use holdout::{Generator, HoldoutConfig, Jaw, Motion};
use model::Pose;
use std::sync::{Arc, OnceLock};
use track::{Frame, FrameStatus, TrackError, TrackOptions, Tracker};

struct Setup {
    fitter: fit::Fitter,
    generator: Generator,
}

fn setup() -> Option<&'static Setup> {
    static S: OnceLock<Option<Setup>> = OnceLock::new();
    S.get_or_init(|| {
        let opts = template::LoadOptions::from_env();
        let made = template::load(
            &template::TemplateSpec::Default,
            &opts,
            &template::NoProgress,
        )
        .map_err(|e| e.to_string())
        .and_then(|db| {
            let anny = template::anny::AnnyOptions {
                cache_dir: opts.cache_dir.clone(),
                wheel: std::env::var_os("KFM_ANNY_WHEEL").map(Into::into),
            };
            let generator = Generator::load(&anny, HoldoutConfig::default(), &template::NoProgress)
                .map_err(|e| e.to_string())?;
            let fitter =
                fit::Fitter::new(Arc::new(db), &fit::FitOptions::from(track::fit_method()))
                    .map_err(|e| e.to_string())?;
            Ok(Setup { fitter, generator })
        });
        match made {
            Ok(s) => Some(s),
            Err(e) => {
                assert!(
                    std::env::var_os("CI").is_none()
                        && std::env::var_os("KFM_REQUIRE_ALL_CHECKS").is_none(),
                    "the default template or the anny sources are missing: {e}"
                );
                use std::io::Write;
                let _ = writeln!(
                    std::io::stderr(),
                    "kfm tests: SKIPPED: kfm-track: no default template / anny wheel ({e})"
                );
                None
            }
        }
    })
    .as_ref()
}

fn tracker(s: &Setup) -> Tracker {
    Tracker::new(s.fitter.clone(), &TrackOptions::default()).unwrap()
}

/// A 6 s mixed-motion take with dropped frames, a burst of 8 and 6 outliers.
fn corrupted_take(s: &Setup) -> holdout::take::Take {
    let config = TakeConfig {
        motion: Motion::Mixed,
        seconds: 6.0,
        drop_rate: 0.05,
        burst: 8,
        outliers: 6,
        ..TakeConfig::default()
    };
    s.generator.take(5, &config, Jaw::Outline).unwrap()
}

fn angles(p: &Pose) -> [f64; 3] {
    [p.yaw_deg, p.pitch_deg, p.roll_deg]
}

#[test]
fn a_still_take_gives_a_constant_pose() {
    let Some(s) = setup() else { return };
    let config = TakeConfig {
        motion: Motion::Still,
        seconds: 4.0,
        ..TakeConfig::default()
    };
    let take = s.generator.take(3, &config, Jaw::Outline).unwrap();
    let tracked = tracker(s).track(&track::eval::frames(&take)).unwrap();
    let per_frame = track::eval::per_frame_fits(&s.fitter, &take);
    let clean: Vec<bool> = take
        .frames
        .iter()
        .map(|f| f.corruption == Corruption::None)
        .collect();
    for a in 0..3 {
        let mut v: Vec<f64> = tracked.frames.iter().map(|f| angles(&f.pose)[a]).collect();
        v.sort_by(f64::total_cmp);
        let median = v[v.len() / 2];
        let off = v.iter().map(|x| (x - median).abs()).fold(0.0, f64::max);
        let pf_off = per_frame
            .iter()
            .zip(&clean)
            .filter_map(|(f, c)| {
                f.as_ref()
                    .filter(|_| *c)
                    .map(|f| (angles(&f.pose)[a] - median).abs())
            })
            .fold(0.0, f64::max);
        eprintln!(
            "angle {a}: tracked strays {off:.3}°, per-frame fits {pf_off:.3}° (clean frames)"
        );
        // The largest stray is one frame's: tracked / per-frame was 0.49,
        // 0.39 and 0.59 (yaw, pitch, roll) before the outline weight of
        // 2026-12-17 and 0.48, 0.48 and 0.60 after it (RMS strays: 0.48,
        // 0.36, 0.57 and 0.45, 0.41, 0.59), which lowered the tracking
        // benchmark's jitter from 0.165° to 0.136°.
        // With the identities in the canonical frame and the priors of
        // 2026-12-24 the per-frame fits stray less in roll (0.64° against
        // 0.8°) while the tracked roll wanders slowly by up to 0.50° (not
        // one frame: a drift over a second or so, ±0.5° over the take): a
        // stray within 0.6° of the median passes whatever the per-frame
        // fits do.
        assert!(
            off < 1.5 && (off < 0.65 * pf_off || off < 0.6),
            "angle {a}: the tracked pose strays {off:.3}° from its median (per-frame {pf_off:.3}°)"
        );
        let truth = angles(&Pose::of(&take.frames[0].face.rotation))[a];
        assert!(
            (median - truth).abs() < 4.0,
            "angle {a}: {median:.2}° vs true {truth:.2}°"
        );
    }
    let tracked_poses: Vec<Option<Pose>> = tracked.frames.iter().map(|f| Some(f.pose)).collect();
    let per_frame_poses: Vec<Option<Pose>> = per_frame
        .iter()
        .map(|f| f.as_ref().map(|f| f.pose))
        .collect();
    let (jt, jp) = (
        track::eval::jitter(&tracked_poses, &clean),
        track::eval::jitter(&per_frame_poses, &clean),
    );
    assert!(jt < 0.25 * jp, "jitter {jt:.4}° vs per-frame {jp:.4}°");
}

#[test]
fn the_identity_of_a_take_is_the_single_image_fit_of_its_best_frame() {
    let Some(s) = setup() else { return };
    let config = TakeConfig {
        motion: Motion::YawSweep,
        seconds: 4.0,
        ..TakeConfig::default()
    };
    let take = s.generator.take(4, &config, Jaw::Outline).unwrap();
    let tracked = tracker(s).track(&track::eval::frames(&take)).unwrap();
    let best = take.frames[tracked.best_frame].input.as_ref().unwrap();
    let single = s.fitter.fit(best).unwrap();
    let model = s.fitter.face_model();
    let neutral: Vec<f64> = (0..model.expression_count())
        .map(|e| f64::from(u8::from(e == 0)))
        .collect();
    let a = model
        .try_landmarks(&tracked.identity_weights, &neutral)
        .unwrap();
    let b = model
        .try_landmarks(&single.identity_weights, &neutral)
        .unwrap();
    let d = holdout::metrics::landmark_error_3d(&a, &b).unwrap();
    let to_truth = |x| holdout::metrics::landmark_error_3d(x, &take.neutral_landmarks).unwrap();
    // The joint fit starts from that frame's fit and moves towards the
    // truth, not elsewhere: it stays within that fit's own error of it
    // (2026-12-17: 0.0201 IOD from it, which is 0.0231 from the truth) …
    assert!(
        d < to_truth(&b) + 0.002,
        "take identity vs best frame: {d:.4} IOD (the best frame's error {:.4})",
        to_truth(&b)
    );
    // ... and is no further from the truth than that frame's fit (0.0102
    // against 0.0231).
    assert!(
        to_truth(&a) <= to_truth(&b) + 0.002,
        "take {:.4} vs best frame {:.4}",
        to_truth(&a),
        to_truth(&b)
    );
    assert!(tracked.identity_frames.contains(&tracked.best_frame));
}

#[test]
fn dropped_and_outlier_frames_do_not_break_the_curves() {
    let Some(s) = setup() else { return };
    let take = corrupted_take(s);
    let tracked = tracker(s).track(&track::eval::frames(&take)).unwrap();
    assert_eq!(tracked.frames.len(), take.frames.len());
    let corrupted: Vec<usize> = (0..take.frames.len())
        .filter(|&k| take.frames[k].corruption != Corruption::None)
        .collect();
    assert!(corrupted.len() > 15, "{} corrupted frames", corrupted.len());
    for &k in &corrupted {
        let status = tracked.frames[k].status;
        assert!(
            matches!(status, FrameStatus::Missing | FrameStatus::Outlier),
            "frame {k} ({:?}) is {status:?}",
            take.frames[k].corruption
        );
    }
    // The curves stay smooth through the gaps: no second difference of the
    // angles is far above the truth's own.
    for k in 1..tracked.frames.len() - 1 {
        let [a, b, c] = [k - 1, k, k + 1].map(|i| angles(&tracked.frames[i].pose));
        let [ta, tb, tc] =
            [k - 1, k, k + 1].map(|i| angles(&Pose::of(&take.frames[i].face.rotation)));
        for i in 0..3 {
            let d2 = (a[i] - 2.0 * b[i] + c[i]).abs();
            let t2 = (ta[i] - 2.0 * tb[i] + tc[i]).abs();
            assert!(
                d2 < t2 + 1.0,
                "frame {k} angle {i}: |Δ²| {d2:.3}° (truth {t2:.3}°)"
            );
        }
    }
    // ... and the bridged frames are as right as their neighbours.
    let model = s.fitter.face_model();
    let offset = holdout::FrameOffset::NONE;
    let per_frame = track::eval::per_frame_fits(&s.fitter, &take);
    let score =
        track::eval::score_take(&*model, &take, &per_frame, &tracked, &offset, 0.0).unwrap();
    assert!(
        score.tracked.bridged_pose_deg < score.tracked.pose_deg + 1.5,
        "bridged {:.2}° vs tracked {:.2}°",
        score.tracked.bridged_pose_deg,
        score.tracked.pose_deg
    );
}

#[test]
fn takes_without_faces_or_with_bad_times_are_errors_and_other_methods_are_refused() {
    let Some(s) = setup() else { return };
    let t = tracker(s);
    let empty: Vec<Frame> = (0..5)
        .map(|k| Frame {
            time: f64::from(k) / 30.0,
            landmarks: None,
        })
        .collect();
    assert!(matches!(t.track(&empty), Err(TrackError::NoFace)));
    let take = s
        .generator
        .take(
            6,
            &TakeConfig {
                seconds: 0.5,
                ..TakeConfig::default()
            },
            Jaw::Outline,
        )
        .unwrap();
    let mut frames = track::eval::frames(&take);
    frames[3].time = frames[1].time;
    let e = t.track(&frames).unwrap_err();
    assert!(
        matches!(e, TrackError::InvalidOptions(ref m) if m.contains("frame 3")),
        "{e}"
    );
    let psks = fit::Fitter::new(
        Arc::clone(s.fitter.template()),
        &"psks".parse::<fit::Method>().unwrap().into(),
    )
    .unwrap();
    assert!(matches!(
        Tracker::new(psks, &TrackOptions::default()),
        Err(TrackError::NotBilinear(m)) if m == "psks"
    ));
}

#[test]
fn a_stream_returns_every_frame_once_in_order_and_tracks_nearly_as_well_as_the_take() {
    let Some(s) = setup() else { return };
    let take = corrupted_take(s);
    let frames = track::eval::frames(&take);
    let t = tracker(s);
    let mut stream = t.stream();
    let mut out = Vec::new();
    let mut faces = 0;
    for (k, f) in frames.iter().enumerate() {
        faces += usize::from(f.landmarks.is_some());
        let ready = stream.push(f.clone()).unwrap();
        let warm_up = t.options().identity_candidates;
        match faces.cmp(&warm_up) {
            std::cmp::Ordering::Less => assert!(ready.is_empty(), "frame {k} during the warm-up"),
            std::cmp::Ordering::Equal if ready.len() > 1 || k == 0 => {
                assert_eq!(
                    ready.len(),
                    k + 1,
                    "the warm-up's end returns every held frame"
                );
            }
            _ => assert_eq!(
                ready.len(),
                1,
                "frame {k}: one frame per push after the warm-up"
            ),
        }
        out.extend(ready);
    }
    assert!(stream.finish().unwrap().is_empty());
    let indices: Vec<usize> = out.iter().map(|f| f.index).collect();
    assert_eq!(indices, (0..frames.len()).collect::<Vec<_>>());
    // Outliers are caught by their residual from the start and by the
    // filter's prediction once the noise is known (after the warm-up).
    let warm_up = (0..frames.len())
        .scan(0, |faces, k| {
            *faces += usize::from(frames[k].landmarks.is_some());
            Some(*faces)
        })
        .position(|faces| faces == t.options().identity_candidates)
        .unwrap();
    for (k, f) in out
        .iter()
        .enumerate()
        .skip(warm_up + 1 + track::stream::NOISE_EVERY)
    {
        if take.frames[k].corruption != Corruption::None {
            assert!(
                matches!(f.status, FrameStatus::Missing | FrameStatus::Outlier),
                "frame {k} ({:?}) is {:?}",
                take.frames[k].corruption,
                f.status
            );
        }
    }
    // Scored like the whole take: causal, so a little worse, but far
    // smoother than per-frame fitting and about as accurate.
    let model = s.fitter.face_model();
    let offset = holdout::FrameOffset::NONE;
    let per_frame = track::eval::per_frame_fits(&s.fitter, &take);
    let streamed = t.track_stream(&frames).unwrap();
    assert_eq!(streamed.frames, out, "track_stream is the stream's frames");
    let whole = t.track(&frames).unwrap();
    let score = |take_: &track::Take| {
        track::eval::score_take(&*model, &take, &per_frame, take_, &offset, 0.0).unwrap()
    };
    let (a, b) = (score(&streamed), score(&whole));
    eprintln!(
        "stream: pose {:.2}°, 3D {:.4}, jitter {:.3}°; whole take {:.2}°, {:.4}, {:.3}°; per-frame {:.2}°, {:.4}, {:.3}°",
        a.tracked.pose_deg,
        a.tracked.landmark_3d,
        a.tracked.jitter_deg,
        b.tracked.pose_deg,
        b.tracked.landmark_3d,
        b.tracked.jitter_deg,
        a.per_frame.pose_deg,
        a.per_frame.landmark_3d,
        a.per_frame.jitter_deg,
    );
    // 0.41 of the per-frame jitter since the robust jaw and the converged
    // single-image fits (0.572° against 1.376°; the whole take 0.113°).
    assert!(
        a.tracked.jitter_deg < 0.45 * a.per_frame.jitter_deg,
        "stream jitter {:.3}° against per-frame {:.3}°",
        a.tracked.jitter_deg,
        a.per_frame.jitter_deg
    );
    assert!(a.tracked.pose_deg < a.per_frame.pose_deg + 0.5);
    assert!(a.tracked.landmark_3d < a.per_frame.landmark_3d);
}

#[test]
fn a_short_stream_is_tracked_at_its_finish_and_a_bad_time_is_refused_without_loss() {
    let Some(s) = setup() else { return };
    let config = TakeConfig {
        motion: Motion::Still,
        seconds: 0.2,
        ..TakeConfig::default()
    };
    let take = s.generator.take(6, &config, Jaw::Outline).unwrap();
    let frames = track::eval::frames(&take);
    assert!(frames.len() < TrackOptions::default().identity_candidates);
    let mut stream = tracker(s).stream();
    assert!(stream.identity_weights().is_none());
    assert!(stream.push(frames[0].clone()).unwrap().is_empty());
    let e = stream.push(frames[0].clone()).unwrap_err();
    assert!(
        matches!(e, TrackError::InvalidOptions(ref m) if m.contains("frame 1")),
        "{e}"
    );
    for f in &frames[1..] {
        assert!(stream.push(f.clone()).unwrap().is_empty());
    }
    let out = stream.finish().unwrap();
    assert_eq!(out.len(), frames.len(), "the refused frame was not taken");
    assert!(stream.identity_weights().is_some());
    // A still head: the stream's yaw spreads less than the frames fitted alone.
    let spread = |yaw: &[f64]| {
        yaw.iter().fold(f64::NEG_INFINITY, |m, y| m.max(*y))
            - yaw.iter().fold(f64::INFINITY, |m, y| m.min(*y))
    };
    let yaw: Vec<f64> = out.iter().map(|f| f.pose.yaw_deg).collect();
    let alone: Vec<f64> = frames
        .iter()
        .filter_map(|f| f.landmarks.as_ref())
        .map(|l| s.fitter.fit(l).unwrap().pose.yaw_deg)
        .collect();
    let (tracked, per_frame) = (spread(&yaw), spread(&alone));
    assert!(
        tracked < per_frame && tracked < 3.0,
        "a still take: yaw spread {tracked:.3}° tracked, {per_frame:.3}° per frame"
    );
    let mut empty = tracker(s).stream();
    empty
        .push(Frame {
            time: 0.0,
            landmarks: None,
        })
        .unwrap();
    assert!(matches!(empty.finish(), Err(TrackError::NoFace)));
}
