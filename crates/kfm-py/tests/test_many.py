"""fit_many, threads, and write_glb."""

import json
import struct
import threading

import numpy as np
import pytest

import kfm
from conftest import ASTRONAUT, mesh_blake3, perturbed, validate_glb
from test_fit import same_fit


def test_fit_many_equals_a_loop_of_fit(fitter, astronaut):
    faces = perturbed(astronaut, 40)
    many = fitter.fit_many(faces)
    assert len(many) == 40
    for face, r in zip(faces, many):
        same_fit(r, fitter.fit(face))
    # An (N, 68, 2) array, a generator and one thread give the same fits.
    for other in (
        fitter.fit_many(np.stack(faces)),
        fitter.fit_many(f for f in faces),
        fitter.fit_many(faces, threads=1),
    ):
        for a, b in zip(many, other):
            same_fit(a, b)
    assert fitter.fit_many([]) == []


def test_fit_many_face_alignment_list(fitter, astronaut):
    """face_alignment's get_landmarks returns a list with one (68, 2) array per face."""
    preds = [astronaut, astronaut + [40.0, 3.0]]
    a, b = fitter.fit_many(preds, image_size=(415, 415))
    # The image size sets a perspective camera's principal point, so the
    # single fit gets it too.
    same_fit(a, fitter.fit(preds[0], image_size=(415, 415)))
    assert b.translation[0] == pytest.approx(a.translation[0] + 40.0, abs=1.0)


def test_fit_many_image_sizes(fitter, mediapipe_mesh):
    many = fitter.fit_many([mediapipe_mesh, mediapipe_mesh], image_size=[(415, 415), (830, 830)])
    # Twice the image, twice the scale (psks-prior's iterations stop at a
    # tolerance: equal to a few 1e-3, not bit for bit; 1.1e-3 measured with
    # the inverse-depth camera).
    assert many[1].scale == pytest.approx(2 * many[0].scale, rel=3e-3)
    with pytest.raises(ValueError, match="2 sizes for 1 faces"):
        fitter.fit_many([mediapipe_mesh], image_size=[(415, 415), (1, 1)])


def test_fit_many_errors(fitter, astronaut):
    bad = astronaut.copy()
    bad[3, 0] = np.inf
    with pytest.raises(ValueError, match="^face 1: "):
        fitter.fit_many([astronaut, bad, np.ones((5, 2))])
    good, none, wrong = fitter.fit_many([astronaut, bad, np.ones((5, 2))], errors="skip")
    same_fit(good, fitter.fit(astronaut))
    assert none is None and wrong is None
    with pytest.raises(ValueError, match="errors"):
        fitter.fit_many([astronaut], errors="ignore")
    with pytest.raises(ValueError, match="threads"):
        fitter.fit_many([astronaut], threads=0)


def test_one_fitter_from_many_threads(fitter, astronaut):
    """A Fitter and its results are shared by threads: every thread gets
    the fits a single thread gets, meshes included."""
    faces = perturbed(astronaut, 24, seed=11)
    expected = [fitter.fit(f) for f in faces]
    shared = fitter.fit(faces[0])
    results = [None] * 8
    failures = []

    def work(k: int) -> None:
        try:
            mine = [fitter.fit(f) for f in faces[k::8]]
            mine += fitter.fit_many(faces[k::8], threads=2)
            results[k] = (mine, shared.vertices)
        except Exception as e:  # noqa: BLE001 - reported below
            failures.append(e)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not failures, failures
    for k, (mine, vertices) in enumerate(results):
        n = len(faces[k::8])
        for r, e in zip(mine, expected[k::8] * 2):
            same_fit(r, e)
        assert len(mine) == 2 * n
        np.testing.assert_array_equal(vertices, expected[0].vertices)


def read_glb(path):
    data = path.read_bytes()
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    assert (magic, version, length) == (b"glTF", 2, len(data))
    chunk_len, chunk_type = struct.unpack_from("<I4s", data, 12)
    assert chunk_type == b"JSON"
    return json.loads(data[20 : 20 + chunk_len]), data


def test_write_glb(fitter, astronaut, tmp_path):
    r = fitter.fit(astronaut, image_size=(415, 415))
    out = tmp_path / "face.glb"
    r.write_glb(out)
    doc, _ = read_glb(out)
    prim = doc["meshes"][0]["primitives"][0]
    assert doc["accessors"][prim["attributes"]["POSITION"]]["count"] == len(r.vertices)
    validate_glb(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["face.glb"]  # no temp files left


def test_write_glb_with_report(fitter, astronaut, tmp_path):
    r = fitter.fit(astronaut, image_size=(415, 415))
    mesh, report = tmp_path / "a.glb", tmp_path / "a.json"
    r.write_glb(str(mesh), str(report), input="astronaut.json", sync=False)
    rep = json.loads(report.read_text())
    assert rep["mesh_blake3"] == mesh_blake3(mesh)
    assert rep["input"] == "astronaut.json"
    assert rep["identity_weights"] == r.identity_weights.tolist()
    assert "source" not in rep  # not read from a file
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.glb", "a.json"]
    validate_glb(mesh)


def test_write_glb_of_a_file_face_records_its_source(fitter, tmp_path):
    (r,) = fitter.fit_file(ASTRONAUT)
    r.write_glb(tmp_path / "a.glb", tmp_path / "a.json", sync=False)
    rep = json.loads((tmp_path / "a.json").read_text())
    assert rep["input"] == str(ASTRONAUT)
    assert rep["source"] == {"format": "json", "normalised": False, "index": 0, "points_in_file": 68}
    # Another input named: the face's place in ASTRONAUT would not describe it.
    r.write_glb(tmp_path / "b.glb", tmp_path / "b.json", input="elsewhere.json", sync=False)
    assert "source" not in json.loads((tmp_path / "b.json").read_text())


def test_write_glb_failure_writes_nothing(fitter, astronaut, tmp_path):
    r = fitter.fit(astronaut)
    with pytest.raises(OSError, match="no-such-dir"):
        r.write_glb(tmp_path / "no-such-dir" / "face.glb")
    # The report's folder is missing: the mesh is not left behind either.
    with pytest.raises(OSError):
        r.write_glb(tmp_path / "face.glb", tmp_path / "no-such-dir" / "face.json")
    assert list(tmp_path.iterdir()) == []


def test_fit_many_releases_the_gil(fitter, astronaut):
    """Python code runs while fit_many works: a call that held the GIL would
    let the loop below run at most once or twice before it returned."""
    faces = perturbed(astronaut, 600, seed=5)
    done = threading.Event()
    t = threading.Thread(target=lambda: (fitter.fit_many(faces, threads=1), done.set()))
    spins = 0
    t.start()
    while not done.is_set():
        spins += 1
        done.wait(0.001)
    t.join()
    assert spins > 20, spins
