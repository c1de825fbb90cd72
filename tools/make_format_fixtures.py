#!/usr/bin/env python3
"""Write the landmark-format fixtures of crates/dlm/tests/data/ as the tools write them.

Every fixture holds the face of ``examples/astronaut.png`` (415×415), so that the
tests can compare what each format gives with ``examples/astronaut.json``
(dlib's 68 landmarks, see ``tools/make_example_landmarks.py``):

* ``face_alignment_one.json``: face_alignment's ``fa.get_landmarks(image)`` — a
  list with one ``float32`` array of shape (68, 2) per face — saved as people
  save it, ``json.dump([p.tolist() for p in preds], f)``; the points are dlib's
  moved by a deterministic sub-pixel jitter (another detector, same face).
* ``face_alignment_two_3d.json``: the same for ``LandmarksType.THREE_D``
  (68×3 arrays, z in pixels) and two faces: the astronaut, then a second face
  (the first scaled by 0.5 about (100, 300)).
* ``savetxt.txt``: ``np.savetxt(f, points, header=...)`` (default ``%.18e``,
  space-separated, ``# `` header line); ``savetxt_3d.txt`` the 68×3 array;
  ``savetxt_comma.csv``: ``np.savetxt(f, points, delimiter=",", fmt="%.3f")``.
* ``openface.csv``: OpenFace 2.0 ``FeatureExtraction``/``FaceLandmarkVidMulti``
  output: its full header (``frame, face_id, timestamp, confidence, success,
  gaze_…, eye_lmk_…, pose_…, x_0…x_67, y_0…y_67, X_…, Y_…, Z_…, p_…, AU…``,
  written ", "-separated as OpenFace 2.0 writes it), two frames with two faces
  each; frame 2's face 0 was lost (success 0, landmarks 0) as OpenFace writes it.
* ``mediapipe_478.json`` and ``mediapipe_tasks.json``: MediaPipe's face mesh
  (478 points with the refined irises, normalised x, y in [0, 1], relative z)
  of ``examples/astronaut.png``, computed by MediaPipe itself when it is
  installed (``mp.solutions.face_mesh``, ``refine_landmarks=True``, static image
  mode; the model ships inside the ``mediapipe==0.10.14`` wheel), written as
  ``[{"x": …, "y": …, "z": …}, …]`` (the legacy solution's landmarks dumped
  point by point) and as the Tasks API's JavaScript result
  ``JSON.stringify(result)``: ``{"faceLandmarks": [[{x, y, z, visibility}, …]],
  "faceBlendshapes": [], "facialTransformationMatrixes": []}``.
  Without MediaPipe these two files are left as they are.

Run from the repository root, in an environment with numpy (and optionally
mediapipe==0.10.14 and opencv-python), for example

    python3 -m venv /tmp/fixtures-venv
    /tmp/fixtures-venv/bin/pip install numpy mediapipe==0.10.14
    /tmp/fixtures-venv/bin/python tools/make_format_fixtures.py

The output is deterministic (MediaPipe's for a given version).
"""

from __future__ import annotations

import json
import pathlib

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
OUT = ROOT / "crates" / "dlm" / "tests" / "data"


def jitter(n: int, seed: int) -> np.ndarray:
    """Deterministic sub-pixel offsets (no RNG state shared with anything)."""
    i = np.arange(n * 2, dtype=np.float64).reshape(n, 2)
    return 0.4 * np.sin(1.7 * i + seed) * np.cos(0.3 * i * i + seed)


def openface_header(n_eye: int = 56, n_face: int = 68, n_modes: int = 34) -> list[str]:
    h = ["frame", "face_id", "timestamp", "confidence", "success"]
    h += ["gaze_0_x", "gaze_0_y", "gaze_0_z", "gaze_1_x", "gaze_1_y", "gaze_1_z"]
    h += ["gaze_angle_x", "gaze_angle_y"]
    for axis in ["x", "y"]:
        h += [f"eye_lmk_{axis}_{i}" for i in range(n_eye)]
    for axis in ["X", "Y", "Z"]:
        h += [f"eye_lmk_{axis}_{i}" for i in range(n_eye)]
    h += ["pose_Tx", "pose_Ty", "pose_Tz", "pose_Rx", "pose_Ry", "pose_Rz"]
    for axis in ["x", "y"]:
        h += [f"{axis}_{i}" for i in range(n_face)]
    for axis in ["X", "Y", "Z"]:
        h += [f"{axis}_{i}" for i in range(n_face)]
    h += ["p_scale", "p_rx", "p_ry", "p_rz", "p_tx", "p_ty"]
    h += [f"p_{i}" for i in range(n_modes)]
    aus_r = ["01", "02", "04", "05", "06", "07", "09", "10", "12", "14", "15", "17", "20", "23", "25", "26", "45"]
    aus_c = ["01", "02", "04", "05", "06", "07", "09", "10", "12", "14", "15", "17", "20", "23", "25", "26", "28", "45"]
    h += [f"AU{a}_r" for a in aus_r]
    h += [f"AU{a}_c" for a in aus_c]
    return h


def openface_row(header: list[str], meta: dict, points: np.ndarray | None) -> str:
    """One data row; unknown columns get plausible deterministic values."""
    values = []
    for k, name in enumerate(header):
        if name in meta:
            v = meta[name]
        elif name.startswith(("x_", "y_")) and name[2:].isdigit():
            i = int(name[2:])
            v = 0.0 if points is None else points[i, 0 if name[0] == "x" else 1]
        else:
            v = 0.0 if points is None else round(float(np.sin(k * 0.37)), 3)
        if isinstance(v, float):
            # OpenFace streams doubles with a fixed precision per column kind.
            v = f"{v:.1f}" if name.startswith(("x_", "y_")) else f"{v:g}"
        values.append(str(v))
    return ", ".join(values)


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    ref = json.loads((ROOT / "examples" / "astronaut.json").read_text())
    dlib = np.array(ref["landmarks"], dtype=np.float64)
    w, h = ref["image"]["width"], ref["image"]["height"]

    # face_alignment: float32 arrays, one per face.
    fa = (dlib + jitter(68, 1)).astype(np.float32)
    (OUT / "face_alignment_one.json").write_text(json.dumps([fa.tolist()]) + "\n")
    depth = (40.0 - 0.01 * ((dlib - dlib.mean(0)) ** 2).sum(1)).astype(np.float32)
    first = np.column_stack([fa, depth]).astype(np.float32)
    second = first.copy()
    second[:, :2] = 0.5 * (second[:, :2] - [100.0, 300.0]) + [100.0, 300.0]
    second[:, 2] *= 0.5
    (OUT / "face_alignment_two_3d.json").write_text(
        json.dumps([first.tolist(), second.tolist()]) + "\n"
    )

    # np.savetxt, as written.
    np.savetxt(OUT / "savetxt.txt", fa, header="68 landmarks (x y), face_alignment, astronaut.png")
    np.savetxt(OUT / "savetxt_3d.txt", first)
    np.savetxt(OUT / "savetxt_comma.csv", fa, delimiter=",", fmt="%.3f")

    # OpenFace 2.0 CSV: two frames, two faces each, one lost face.
    header = openface_header()
    other = 0.5 * (dlib - [100.0, 300.0]) + [100.0, 300.0]
    rows = [
        ({"frame": 1, "face_id": 0, "timestamp": 0.0, "confidence": 0.98, "success": 1}, dlib + jitter(68, 2)),
        ({"frame": 1, "face_id": 1, "timestamp": 0.0, "confidence": 0.93, "success": 1}, other + jitter(68, 3)),
        ({"frame": 2, "face_id": 0, "timestamp": 0.033, "confidence": 0.03, "success": 0}, None),
        ({"frame": 2, "face_id": 1, "timestamp": 0.033, "confidence": 0.95, "success": 1}, other + jitter(68, 4)),
    ]
    lines = [", ".join(header)] + [openface_row(header, m, p) for m, p in rows]
    (OUT / "openface.csv").write_text("\n".join(lines) + "\n")

    try:
        import cv2
        import mediapipe as mp
    except ImportError:
        print("mediapipe not installed: mediapipe_*.json left as they are")
        return
    image = cv2.imread(str(ROOT / "examples" / "astronaut.png"))
    with mp.solutions.face_mesh.FaceMesh(
        static_image_mode=True, max_num_faces=1, refine_landmarks=True
    ) as mesh:
        result = mesh.process(cv2.cvtColor(image, cv2.COLOR_BGR2RGB))
    face = result.multi_face_landmarks[0].landmark
    assert len(face) == 478, len(face)
    points = [{"x": p.x, "y": p.y, "z": p.z} for p in face]
    (OUT / "mediapipe_478.json").write_text(json.dumps(points) + "\n")
    tasks = {
        "faceLandmarks": [[dict(p, visibility=0) for p in points]],
        "faceBlendshapes": [],
        "facialTransformationMatrixes": [],
    }
    (OUT / "mediapipe_tasks.json").write_text(json.dumps(tasks) + "\n")


if __name__ == "__main__":
    main()
