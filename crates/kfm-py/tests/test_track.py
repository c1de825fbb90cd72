"""kfm.Tracker, kfm.Take and kfm.Stream on a take made from the astronaut example."""

import json
import os
import pathlib

import numpy as np
import pytest

import kfm
from conftest import validate_glb


def take(points: np.ndarray, n: int = 40, missing=(10, 11, 25), seed: int = 3) -> list:
    """``n`` frames of ``points`` turned in the image by a slow roll (±8°),
    with 1 px noise; the frames in ``missing`` have no face."""
    rng = np.random.default_rng(seed)
    centre = points.mean(axis=0)
    frames = []
    for k in range(n):
        if k in missing:
            frames.append(None)
            continue
        a = np.radians(8.0) * np.sin(2 * np.pi * k / 30.0)
        r = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        frames.append((points - centre) @ r.T + centre + rng.normal(0.0, 1.0, points.shape))
    return frames


@pytest.fixture(scope="module")
def tracker() -> kfm.Tracker:
    return kfm.Tracker()


def test_a_take_has_one_row_per_frame_and_follows_the_roll(tracker, astronaut, tmp_path):
    frames = take(astronaut)
    t = tracker.track(frames, image_size=(415, 415))
    assert len(t) == 40
    assert t.poses.shape == (40, 3) and t.rotations.shape == (40, 3, 3)
    assert [t.status[k] for k in (10, 11, 25)] == ["missing"] * 3
    assert np.allclose(t.times, np.arange(40) / 30.0)
    ne = len(tracker.expression_names)
    assert t.expression_weights.shape == (40, ne)
    assert np.allclose(t.expression_weights.sum(axis=1), 1.0)
    assert t.arkit.shape == (40, 52)
    assert t.identity_weights.shape == (150,)
    roll = t.poses[:, 2]
    span = roll.max() - roll.min()
    assert 12.0 < span < 22.0, span
    # Smooth: the second difference of the roll is small next to the motion's.
    assert np.abs(np.diff(roll, 2)).max() < 1.0
    for r in t.rotations:
        assert np.allclose(r @ r.T, np.eye(3), atol=1e-9)
    for name, targets in [("expr.glb", "expressions"), ("arkit.glb", "arkit")]:
        t.write_glb(tmp_path / name, morph_targets=targets, sync=False)
        validate_glb(tmp_path / name)
    glb = (tmp_path / "arkit.glb").read_bytes()
    length = int.from_bytes(glb[12:16], "little")
    doc = json.loads(glb[20 : 20 + length])
    assert "jawOpen" in doc["meshes"][0]["extras"]["targetNames"]
    assert len(doc["animations"]) == 1


def test_a_stream_returns_every_frame_once_in_order(tracker, astronaut):
    frames = take(astronaut)
    stream = tracker.stream()
    out = []
    for k, f in enumerate(frames):
        ready = stream.push(f, k / 30.0, image_size=(415, 415))
        out.extend(ready)
    out.extend(stream.finish())
    assert [f["index"] for f in out] == list(range(40))
    assert stream.identity_weights.shape == (150,)
    assert [out[k]["status"] for k in (10, 11, 25)] == ["missing"] * 3
    whole = tracker.track(frames, image_size=(415, 415))
    roll = np.array([f["pose"][2] for f in out])
    assert np.median(np.abs(roll - whole.poses[:, 2])) < 1.5


def test_bad_input_names_the_frame_and_bad_options_are_refused(tracker, astronaut):
    frames = take(astronaut, n=12, missing=())
    frames[3] = np.zeros((5, 2))
    with pytest.raises(ValueError, match="frame 3"):
        tracker.track(frames)
    with pytest.raises(ValueError, match="2 times for 12 frames"):
        tracker.track(take(astronaut, n=12, missing=()), times=[0.0, 1.0])
    with pytest.raises(ValueError, match="not after|not finite"):
        tracker.track(take(astronaut, n=12, missing=()), times=[0.0] * 12)
    with pytest.raises(ValueError, match="no frame"):
        tracker.track([None] * 5)
    with pytest.raises(ValueError, match="smoother"):
        kfm.Tracker(smoother="median")
    t = tracker.track(take(astronaut, n=12, missing=()), image_size=(415, 415))
    with pytest.raises(ValueError, match="morph_targets"):
        t.write_glb("x.glb", morph_targets="blendshapes")
    stream = tracker.stream()
    stream.push(frames[0], 0.0)
    with pytest.raises(ValueError, match="frame 1"):
        stream.push(frames[1], 0.0)


def test_noise_free_takes_at_epoch_times_are_tracked_and_written(tracker, astronaut, tmp_path):
    # A still head and a pan of 1 px per frame, no noise, at epoch-second
    # times as capture tools write them: every frame tracked, the glb's
    # keyframes relative to the first frame, the take's times as given.
    times = 1766571000.0 + np.arange(30) / 30.0
    for dx in (0.0, 1.0):
        frames = [astronaut + np.array([dx * k, 0.0]) for k in range(30)]
        t = tracker.track(frames, times=list(times), image_size=(415, 415))
        assert list(t.status) == ["tracked"] * 30, list(t.status)
        assert np.array_equal(t.times, times)
        t.write_glb(tmp_path / "epoch.glb", sync=False)
        validate_glb(tmp_path / "epoch.glb")


def test_a_finished_stream_refuses_frames(tracker, astronaut):
    stream = tracker.stream()
    assert stream.push(astronaut, 0.0, image_size=(415, 415)) == []
    assert len(stream.finish()) == 1
    with pytest.raises(RuntimeError, match="finished"):
        stream.push(astronaut, 1.0, image_size=(415, 415))
    assert stream.finish() == []


def test_times_the_glb_cannot_hold_and_outputs_onto_inputs_are_refused(tracker, astronaut, tmp_path):
    frames = [astronaut] * 3
    # 10 µs apart at 1000 s: one f32 keyframe time. Refused before fitting.
    with pytest.raises(ValueError, match="keyframe"):
        tracker.track(frames, times=[0.0, 1000.0, 1000.00001], image_size=(415, 415))
    t = tracker.track(frames, image_size=(415, 415))
    cache = pathlib.Path(os.environ.get("KFM_CACHE_DIR") or pathlib.Path.home() / ".cache" / "kfm")
    (prepared,) = list((cache / "templates").glob("default-*.kfmt"))[:1]
    size = prepared.stat().st_size
    with pytest.raises(ValueError, match="cache"):
        t.write_glb(prepared)
    assert prepared.stat().st_size == size
