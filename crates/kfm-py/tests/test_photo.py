"""FitResult.write_glb(photo=, preview=) and FitResult.with_photo: the photo
textures the glb and is drawn behind the preview, as `kfm fit --image`."""

import json
import os
import shutil
import struct

import pytest

import kfm

from conftest import ASTRONAUT, ROOT, in_ci, validate_glb

PHOTO = ROOT / "examples" / "astronaut.png"
CAMERA = ROOT / "examples" / "camera.png"  # 512×512: not the astronaut's size


def read_glb(path):
    data = path.read_bytes()
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    assert (magic, version, length) == (b"glTF", 2, len(data))
    chunk_len, chunk_type = struct.unpack_from("<I4s", data, 12)
    assert chunk_type == b"JSON"
    return json.loads(data[20 : 20 + chunk_len])


def png_size(path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    return struct.unpack(">II", data[16:24])


def test_write_glb_with_photo_textures_the_glb_and_the_preview(fitter, astronaut, tmp_path):
    r = fitter.fit(astronaut, image_size=(415, 415))
    glb, report, preview = tmp_path / "face.glb", tmp_path / "face.json", tmp_path / "face.png"
    before = PHOTO.read_bytes()
    r.write_glb(glb, report, photo=PHOTO, preview=preview)
    doc = read_glb(glb)
    assert len(doc.get("images", [])) == 1, "the baked photo is embedded"
    assert len(doc.get("textures", [])) == 1
    validate_glb(glb)
    assert png_size(preview)[0] > 0
    assert json.loads(report.read_text())["mesh"] == str(glb)
    assert PHOTO.read_bytes() == before, "the photo is untouched"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["face.glb", "face.json", "face.png"]


def test_without_a_photo_the_glb_has_no_image(fitter, astronaut, tmp_path):
    r = fitter.fit(astronaut, image_size=(415, 415))
    r.write_glb(tmp_path / "face.glb", preview=tmp_path / "face.png")
    assert "images" not in read_glb(tmp_path / "face.glb")
    assert png_size(tmp_path / "face.png")[0] > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["face.glb", "face.png"]


def test_the_same_outputs_as_the_cli(fitter, astronaut, tmp_path):
    """The glb and preview of `kfm fit --image` (the report differs only in timings)."""
    import subprocess

    cli = os.environ.get("KFM_BIN") or str(ROOT / "target" / "release" / "kfm")
    if not os.path.exists(cli):
        assert not in_ci(), f"CI is set but the kfm binary {cli} is missing (cargo build --release)"
        pytest.skip(f"no kfm binary at {cli} (cargo build --release, or set KFM_BIN)")
    args = [cli, "fit", "--landmarks", str(ASTRONAUT), "--image", str(PHOTO), "--out", str(tmp_path / "cli.glb")]
    args += ["--preview", str(tmp_path / "cli.png"), "--method", fitter.method]
    run = subprocess.run(args, capture_output=True, text=True, check=False)
    assert run.returncode == 0, run.stderr
    [r] = fitter.fit_file(ASTRONAUT)
    r.write_glb(tmp_path / "py.glb", tmp_path / "py.json", photo=PHOTO, preview=tmp_path / "py.png")
    assert (tmp_path / "py.glb").read_bytes() == (tmp_path / "cli.glb").read_bytes()
    assert (tmp_path / "py.png").read_bytes() == (tmp_path / "cli.png").read_bytes()


def test_with_photo_is_remembered_by_write_glb(fitter, astronaut, tmp_path):
    r = fitter.fit(astronaut, image_size=(415, 415))
    assert r.photo is None
    textured = r.with_photo(PHOTO)
    assert textured.photo == PHOTO
    assert r.photo is None, "with_photo returns a new result"
    textured.write_glb(tmp_path / "a.glb")
    assert len(read_glb(tmp_path / "a.glb")["images"]) == 1
    textured.with_photo(None).write_glb(tmp_path / "b.glb")
    assert "images" not in read_glb(tmp_path / "b.glb")
    # An explicit photo= wins over the remembered one (same size here).
    textured.write_glb(tmp_path / "c.glb", photo=PHOTO)
    assert len(read_glb(tmp_path / "c.glb")["images"]) == 1


def test_a_photo_of_another_size_is_refused(fitter, astronaut, tmp_path):
    r = fitter.fit(astronaut, image_size=(415, 415))
    with pytest.raises(ValueError, match=r"camera\.png: the photo is 512×512 but the landmarks were fitted on a 415×415 image"):
        r.write_glb(tmp_path / "face.glb", photo=CAMERA)
    with pytest.raises(ValueError, match="the photo is 512×512"):
        r.with_photo(CAMERA)
    [from_file] = fitter.fit_file(ASTRONAUT)
    with pytest.raises(ValueError, match=r"the photo is 512×512 but .*astronaut\.json gives landmarks on a 415×415 image"):
        from_file.write_glb(tmp_path / "face.glb", tmp_path / "face.json", photo=CAMERA)
    assert list(tmp_path.iterdir()) == []
    # Without an image size there is nothing to disagree with (as the CLI).
    fitter.fit(astronaut).write_glb(tmp_path / "face.glb", photo=CAMERA)


def test_bad_photos(fitter, astronaut, tmp_path):
    r = fitter.fit(astronaut, image_size=(415, 415))
    with pytest.raises(FileNotFoundError, match="missing.png"):
        r.write_glb(tmp_path / "face.glb", photo=tmp_path / "missing.png")
    text = tmp_path / "notes.png"
    text.write_text("not an image\n")
    with pytest.raises(ValueError, match=r"notes\.png: .*not a PNG or JPEG"):
        r.write_glb(tmp_path / "face.glb", photo=text)
    with pytest.raises(ValueError, match="notes.png"):
        r.with_photo(text)
    with pytest.raises(ValueError, match="dir"):
        (tmp_path / "dir").mkdir()
        r.write_glb(tmp_path / "face.glb", photo=tmp_path / "dir")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dir", "notes.png"]


def test_no_output_may_replace_the_photo(fitter, astronaut, tmp_path):
    photo = tmp_path / "photo.png"
    shutil.copyfile(PHOTO, photo)
    before = photo.read_bytes()
    r = fitter.fit(astronaut, image_size=(415, 415))
    for kwargs in (
        {"path": photo},
        {"path": tmp_path / "face.glb", "report": photo},
        {"path": tmp_path / "face.glb", "preview": photo},
    ):
        with pytest.raises(ValueError, match="photo.png"):
            r.write_glb(photo=photo, **kwargs)
        with pytest.raises(ValueError, match="photo.png"):
            r.with_photo(photo).write_glb(**kwargs)
    with pytest.raises(ValueError, match="face.glb"):
        r.write_glb(tmp_path / "face.glb", preview=tmp_path / "face.glb")
    assert photo.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["photo.png"]
