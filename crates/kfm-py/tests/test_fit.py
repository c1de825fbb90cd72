"""kfm.Fitter.fit and kfm.FitResult on real faces."""

import json
import os
import subprocess

import numpy as np
import pytest

import kfm
from conftest import ASTRONAUT, ROOT, in_ci


def same_fit(a: kfm.FitResult, b: kfm.FitResult) -> None:
    """Bit-for-bit the same fit (timings aside)."""
    assert a.method == b.method and a.template == b.template
    np.testing.assert_array_equal(a.identity_weights, b.identity_weights)
    np.testing.assert_array_equal(a.expression_weights, b.expression_weights)
    np.testing.assert_array_equal(a.rotation, b.rotation)
    np.testing.assert_array_equal(a.fitted_landmarks, b.fitted_landmarks)
    assert a.pose == b.pose and a.scale == b.scale and a.translation == b.translation


def test_default_method_and_names(fitter):
    names = [name for name, _ in kfm.methods()]
    assert names[0] == kfm.default_method() == fitter.method
    assert len(set(names)) == len(names) >= 2
    assert fitter.template == "default"
    assert len(fitter.expression_names) >= 2 and fitter.expression_names[0] == "neutral"
    for name in names:
        assert kfm.Fitter(method=name).method == name


def test_fit_astronaut(fitter, astronaut):
    r = fitter.fit(astronaut, image_size=(415, 415))
    assert r.method == fitter.method and r.template == "default"
    # A near-frontal face: a small pose, a close fit.
    yaw, pitch, roll = r.pose
    assert (r.yaw, r.pitch, r.roll) == (yaw, pitch, roll)
    assert max(abs(yaw), abs(pitch), abs(roll)) < 15.0
    assert r.nme < 0.08 and 0.0 <= r.kendall_error < 0.2
    rot = r.rotation
    assert rot.shape == (3, 3)
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(rot) == pytest.approx(1.0)
    # Weights and names are parallel.
    assert r.identity_weights.shape == (len(r.identity_names),)
    assert r.expression_weights.shape == (len(r.expression_names),)
    assert r.expression_names == fitter.expression_names
    assert r.fitted_landmarks.shape == (68, 2)
    assert dict(r.timings_ms)["total"] > 0.0


def test_mesh_and_cameras_agree(fitter, astronaut):
    """The 4×4, the 2×4 and the posed mesh all put the landmark vertices on
    the fitted landmarks."""
    r = fitter.fit(astronaut, image_size=(415, 415))
    v, f = r.vertices, r.faces
    assert v.dtype == np.float32 and v.ndim == 2 and v.shape[1] == 3
    assert f.dtype == np.uint32 and f.shape[1] == 3 and int(f.max()) < len(v)
    assert r.normals.shape == v.shape
    lv = r.landmark_vertices
    assert lv.shape == (68,) and int(lv.max()) < len(v)
    posed = v[lv].astype(np.float64)
    # The default camera moves into perspective for this photo.
    p = r.perspective
    assert p is not None and p["focal_px"] > 0 and p["depth"] > 0
    # Head-frame vertices through model_to_camera, then the pinhole
    # c + f · (x, −y) / −z.
    t = r.model_to_camera
    assert t.shape == (4, 4)
    np.testing.assert_array_equal(t[:3, :3], r.rotation)
    np.testing.assert_array_equal(t[3], [0, 0, 0, 1])
    head = posed @ r.rotation  # Rᵀ applied to each row
    cam = np.c_[head, np.ones(68)] @ t.T
    c = np.array(p["principal_point"])
    pixels = c + p["focal_px"] * np.c_[cam[:, 0], -cam[:, 1]] / -cam[:, 2:3]
    np.testing.assert_allclose(pixels, r.fitted_landmarks, atol=1e-2)
    # image_from_model is the orthographic part: exact at the head origin.
    m = r.image_from_model
    np.testing.assert_allclose(m[:, 3], r.translation)


def test_a_weak_perspective_fit_projects_through_image_from_model(astronaut):
    """Without a perspective part, the 2×4 and the 4×4 with s · (x, −y) put
    the landmark vertices on the fitted landmarks."""
    r = kfm.Fitter(method="psks").fit(astronaut, image_size=(415, 415))
    assert r.perspective is None
    posed = r.vertices[r.landmark_vertices].astype(np.float64)
    pixels = np.c_[posed, np.ones(68)] @ r.image_from_model.T
    np.testing.assert_allclose(pixels, r.fitted_landmarks, atol=1e-2)
    head = posed @ r.rotation
    cam = np.c_[head, np.ones(68)] @ r.model_to_camera.T
    pixels = r.scale * np.c_[cam[:, 0], -cam[:, 1]]
    np.testing.assert_allclose(pixels, r.fitted_landmarks, atol=1e-2)


def test_input_forms_give_the_same_fit(fitter, astronaut):
    """Lists, float32, 68×3 (face_alignment's 3D output) and Fortran order
    are read as the same face."""
    base = fitter.fit(astronaut)
    same_fit(base, fitter.fit(astronaut.tolist()))
    same_fit(base, fitter.fit(np.asfortranarray(astronaut)))
    with_z = np.c_[astronaut, np.linspace(-5, 5, 68)]
    same_fit(base, fitter.fit(with_z))
    # float32 points are read as the numbers they hold.
    rounded = astronaut.astype(np.float32)
    same_fit(fitter.fit(rounded), fitter.fit(rounded.astype(np.float64)))
    # Deterministic.
    same_fit(base, fitter.fit(astronaut.copy()))


def test_fit_equals_the_cli(fitter, astronaut, tmp_path):
    """The array is fitted exactly as `kfm fit` fits the file holding it."""
    exe = os.environ.get("KFM_BIN") or str(ROOT / "target" / "release" / "kfm")
    if not os.path.exists(exe):
        assert not in_ci(), f"CI is set but the kfm binary {exe} is missing (cargo build --release)"
        pytest.skip(f"no kfm binary at {exe} (cargo build --release, or set KFM_BIN)")
    out = tmp_path / "face.glb"
    run = subprocess.run(
        [exe, "fit", "--landmarks", str(ASTRONAUT), "--out", str(out), "--method", fitter.method],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    cli = json.loads(out.with_suffix(".json").read_text())
    r = fitter.fit(astronaut, image_size=(415, 415))
    assert cli["identity_weights"] == r.identity_weights.tolist()
    assert cli["expression_weights"] == r.expression_weights.tolist()
    assert cli["camera"]["rotation"] == r.rotation.tolist()
    mine = r.to_dict()
    assert cli["pose"] == mine["pose"]
    assert cli["fitted_landmarks"] == mine["fitted_landmarks"]


def test_to_dict_and_json(fitter, astronaut):
    r = fitter.fit(astronaut)
    d = r.to_dict()
    assert d == json.loads(r.to_json()) == json.loads(r.to_json(indent=2))
    assert "\n  " in r.to_json(indent=2)
    assert d["method"] == r.method
    assert d["identity_weights"] == r.identity_weights.tolist()
    assert d["camera"]["matrix"] == r.model_to_camera.tolist()
    assert d["image_from_model"] == r.image_from_model.tolist()
    # The report keeps the template's landmark vertices; the result's jaw
    # points are the outline vertices the default method matched them to.
    assert d["method"] == "psks-prior"
    assert d["landmark_vertices"][17:] == r.landmark_vertices.tolist()[17:]
    assert d["details"]["jaw_vertices"] == r.landmark_vertices.tolist()[:17]
    assert d["pose"] == {"yaw_deg": r.yaw, "pitch_deg": r.pitch, "roll_deg": r.roll}
    # The default template's expressions are made of ARKit's 52 units.
    assert len(r.arkit) == 52 and d["arkit"] == r.arkit
    assert list(r.arkit)[:3] == ["browDownLeft", "browDownRight", "browInnerUp"]
    assert all(np.isfinite(v) for v in r.arkit.values())


def test_arkit_is_none_for_other_templates(astronaut):
    r = kfm.Fitter("synthetic:6x4:3").fit(astronaut)
    assert r.arkit is None and "arkit" not in r.to_dict()


def test_mediapipe_mesh(fitter, mediapipe_mesh, astronaut):
    """A 478-point mesh (normalised) is read through the 478 → 68 table and
    scaled with the image size; 468 points (no irises) and 2D give the same."""
    size = (415, 415)
    r = fitter.fit(mediapipe_mesh, image_size=size)
    picked = mediapipe_mesh[kfm.MEDIAPIPE_TO_IBUG, :2] * 415.0 - 0.5
    # With the image size, as the mesh had it: the perspective candidate of
    # the default camera puts its principal point at the image centre.
    same_fit(r, fitter.fit(picked, image_size=size, coordinates="pixels"))
    same_fit(r, fitter.fit(mediapipe_mesh[:468], image_size=size))
    same_fit(r, fitter.fit(mediapipe_mesh[:, :2], image_size=size, coordinates="normalised"))
    # The same face as dlib's 68 points of the photo: a similar pose.
    dlib = fitter.fit(astronaut)
    assert abs(r.yaw - dlib.yaw) < 10 and abs(r.roll - dlib.roll) < 5


def test_normalised_without_size_is_refused(fitter, mediapipe_mesh):
    with pytest.raises(ValueError, match="normalised"):
        fitter.fit(mediapipe_mesh)
    # Asked as pixels, the same numbers are a 1-pixel face: refused or fitted,
    # but never silently rescaled.
    picked = mediapipe_mesh[kfm.MEDIAPIPE_TO_IBUG, :2]
    with pytest.raises(ValueError, match="normalised"):
        fitter.fit(picked, coordinates="normalised")


@pytest.mark.parametrize(
    "shape, needle",
    [((67, 2), "shape"), ((68, 4), "shape"), ((68,), "shape"), ((1, 68, 2), "fit_many"), ((2, 68), "shape")],
)
def test_bad_shapes_raise_value_error(fitter, shape, needle):
    with pytest.raises(ValueError, match=needle):
        fitter.fit(np.ones(shape) + np.arange(np.prod(shape)).reshape(shape))


def test_bad_values_raise_value_error(fitter, astronaut):
    bad = astronaut.copy()
    bad[5, 1] = np.nan
    with pytest.raises(ValueError, match="point 5"):
        fitter.fit(bad)
    with pytest.raises(ValueError):
        fitter.fit(np.zeros((68, 2)))  # all coincident
    with pytest.raises(ValueError):
        fitter.fit([["a", "b"]] * 68)
    with pytest.raises(ValueError, match="coordinates"):
        fitter.fit(astronaut, coordinates="metres")
    with pytest.raises(ValueError, match="image"):
        fitter.fit(astronaut, image_size=(0, 415))


def test_bad_fitters_raise_value_error(tmp_path):
    with pytest.raises(ValueError, match="psks"):
        kfm.Fitter(method="no-such-method")
    with pytest.raises(ValueError, match="no-such-dir"):
        kfm.Fitter(template=str(tmp_path / "no-such-dir"))


def test_a_synthetic_template(astronaut):
    f = kfm.Fitter("synthetic:6x4:3")
    r = f.fit(astronaut)
    assert r.identity_weights.shape == (6,) and r.expression_weights.shape == (4,)
    assert r.vertices.shape[1] == 3
    assert "synthetic" in repr(f)
