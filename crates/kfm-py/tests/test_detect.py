"""kfm.detect and kfm.fit_photo (the `detect` extra: dlib and its 68-point
model). `.ci/run` installs the extra, so there these tests never skip."""

import json
import os
import sys

import numpy as np
import pytest

import kfm
import kfm.detection

from conftest import ASTRONAUT, ROOT, in_ci, validate_glb
from test_photo import PHOTO, png_size, read_glb


@pytest.fixture(scope="module")
def dlib():
    try:
        import dlib
        import face_recognition_models  # noqa: F401
    except ImportError:
        assert not in_ci(), "CI is set but the detect extra is missing (pip install './crates/kfm-py[detect]')"
        pytest.skip("the detect extra is not installed: pip install './crates/kfm-py[detect]'")
    return dlib


def test_detect_finds_the_astronaut_as_the_examples_do(dlib):
    [face] = kfm.detect(PHOTO)
    assert isinstance(face, kfm.DetectedFace)
    assert face.points.shape == (68, 2) and face.points.dtype == np.float64
    # examples/astronaut.json holds dlib's points on the 512×512 original,
    # scaled to this 415×415 PNG: detecting on the PNG itself agrees to
    # within a couple of pixels.
    expected = np.array(json.loads(ASTRONAUT.read_text())["landmarks"])
    error = np.linalg.norm(face.points - expected, axis=1)
    # (1.7 px at most, 0.6 px on average with dlib-bin 20.0.1.)
    assert error.max() < 2.5, error.max()
    assert error.mean() < 1.0, error.mean()
    left, top, right, bottom = face.box
    assert left < face.points[:, 0].mean() < right and top < face.points[:, 1].mean() < bottom
    assert face.score > kfm.detection.DEFAULT_THRESHOLD
    # dlib's own threshold, 0, also keeps two faint patches of the suit.
    faint = kfm.detect(PHOTO, threshold=0.0)
    assert len(faint) == 3 and faint[0].box == face.box
    assert all(f.score < 0.1 for f in faint[1:])


def test_detect_takes_an_array(dlib):
    pixels = dlib.load_rgb_image(str(PHOTO))
    assert pixels.shape == (415, 415, 3)
    [from_path] = kfm.detect(PHOTO)
    [from_array] = kfm.detect(pixels)
    np.testing.assert_array_equal(from_path.points, from_array.points)
    assert from_path.box == from_array.box
    # A view that is not C-contiguous is the same image.
    [from_view] = kfm.detect(np.asfortranarray(pixels))
    np.testing.assert_array_equal(from_path.points, from_view.points)
    assert kfm.detect(np.zeros((64, 64, 3), np.uint8)) == []


def test_detect_refuses_bad_images(dlib, tmp_path):
    with pytest.raises(ValueError, match="H×W×3 uint8"):
        kfm.detect(np.zeros((64, 64), np.uint8))
    with pytest.raises(ValueError, match="H×W×3 uint8"):
        kfm.detect(np.zeros((64, 64, 3), np.float32))
    with pytest.raises(ValueError, match="empty"):
        kfm.detect(np.zeros((0, 64, 3), np.uint8))
    with pytest.raises(FileNotFoundError, match="missing.png"):
        kfm.detect(tmp_path / "missing.png")
    (tmp_path / "notes.png").write_text("not an image\n")
    with pytest.raises(ValueError, match="notes.png"):
        kfm.detect(tmp_path / "notes.png")
    with pytest.raises(ValueError, match="upsample"):
        kfm.detect(PHOTO, upsample=-1)
    with pytest.raises(ValueError, match="threshold"):
        kfm.detect(PHOTO, threshold=float("nan"))


def test_fit_photo_writes_a_textured_glb_and_preview(dlib, fitter, tmp_path):
    [r] = kfm.fit_photo(PHOTO, fitter)
    assert r.photo == PHOTO
    [face] = kfm.detect(PHOTO)
    same = fitter.fit(face.points, (415, 415))
    assert r.pose == same.pose and r.nme == same.nme
    glb, report, preview = tmp_path / "face.glb", tmp_path / "face.json", tmp_path / "face.png"
    r.write_glb(glb, report, preview=preview)
    assert len(read_glb(glb)["images"]) == 1, "the photo is baked into the glb's texture"
    validate_glb(glb)
    width, height = png_size(preview)
    assert width >= 415 and height >= 415
    assert abs(r.yaw) < 20 and r.nme < 0.05
    assert json.loads(report.read_text())["mesh"] == str(glb)


def test_fit_photo_with_no_face(dlib, fitter, tmp_path):
    import zlib
    import struct

    # A flat grey 32×32 PNG, written by hand (no imaging package needed).
    raw = b"".join(b"\x00" + b"\x80" * 96 for _ in range(32))
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 32, 32, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")
    (tmp_path / "grey.png").write_bytes(png)
    assert kfm.fit_photo(tmp_path / "grey.png", fitter) == []


def test_a_missing_extra_says_how_to_install_it(monkeypatch):
    monkeypatch.setattr(kfm.detection, "_models", None)
    monkeypatch.setitem(sys.modules, "dlib", None)  # import dlib raises ImportError
    with pytest.raises(ImportError, match=r"pip install 'kfm\[detect\]'"):
        kfm.detect(PHOTO)
    with pytest.raises(ImportError, match=r"pip install 'kfm\[detect\]'"):
        kfm.fit_photo(PHOTO)


def test_the_model_is_found_without_pkg_resources(dlib, monkeypatch):
    """face_recognition_models finds its file with pkg_resources, which a
    Python without setuptools (a 3.12+ venv) lacks."""
    monkeypatch.setitem(sys.modules, "pkg_resources", None)
    monkeypatch.delitem(sys.modules, "face_recognition_models", raising=False)
    path = kfm.detection._predictor_path()
    assert path.endswith("shape_predictor_68_face_landmarks.dat")
    assert os.path.isfile(path)
