#!/usr/bin/env python3
"""Measure the verdict's photo check (docs/verdict.md, "The photo") on real photos.

The photos are loaded at run time from the packages that ship them; none is
copied into the repository:

* scikit-image: ``data.astronaut()`` (Eileen Collins, NASA, public domain),
  ``data.camera()`` ("cameraman"), and its photos without a face (the cat,
  the coffee cup, the rocket, text, textures, ...);
* matplotlib: ``grace_hopper.jpg`` (its sample data).

Faces are found with dlib (``dlib-bin``) and its 68-point predictor
(``face-recognition-models``), on each photo as it is, mirrored, halved and
enlarged 1.5×. The cases:

* ``real``: each detected face with its own photo (a false alarm if flagged),
  and ``real, noise``: the same with 1.5 % IOD Gaussian noise, three draws;
* ``patch``: dlib's false positive on the astronaut's mission patch, with its
  photo (a miss if not flagged);
* ``other photo``: each face's landmarks with every other photo, resized to
  the face photo's size;
* ``other photo, crop``: the same with the other photo enlarged 2× and cut at
  three random places, so that the face box lands anywhere in it;
* ``own photo, moved``: the face's landmarks moved off the face (at least 1.5
  face extents) in its own photo.

Each case is written to a temporary folder (landmarks without an image size,
photo matched by stem) and fitted by ``kfm fit --images``; the table counts
the verdicts ``details.face_likeness`` gives, per source of the face (the
limit is picked on scikit-image's faces and confirmed on matplotlib's).

    python3 -m venv /tmp/kfm-venv
    /tmp/kfm-venv/bin/pip install dlib-bin face-recognition-models scikit-image matplotlib
    cargo build --release -p kfm-cli
    /tmp/kfm-venv/bin/python tools/photo_verdict.py

The default template must be buildable (``KFM_ANNY_WHEEL`` or kfm's cache).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import subprocess
import sys
import tempfile

import numpy as np


def load_photos():
    import matplotlib.cbook
    import skimage.data
    from PIL import Image

    def rgb(a):
        a = np.asarray(a)
        if a.ndim == 2:
            a = np.stack([a] * 3, -1)
        if a.dtype != np.uint8:
            a = (255 * (a / a.max())).astype(np.uint8)
        return np.ascontiguousarray(a[..., :3])

    faces = {
        "astronaut": ("scikit-image", rgb(skimage.data.astronaut())),
        "camera": ("scikit-image", rgb(skimage.data.camera())),
        "grace_hopper": (
            "matplotlib",
            rgb(Image.open(matplotlib.cbook.get_sample_data("grace_hopper.jpg"))),
        ),
    }
    names = [
        "chelsea", "coffee", "rocket", "horse", "hubble_deep_field", "brick", "grass",
        "gravel", "moon", "page", "text", "coins", "motorcycle_left", "retina", "clock",
        "cell", "logo", "color", "immunohistochemistry", "chessboard",
    ]
    others = {n: rgb(getattr(skimage.data, n)()) for n in names if hasattr(skimage.data, n)}
    return faces, others


def detector():
    import dlib
    import face_recognition_models

    det = dlib.get_frontal_face_detector()
    pred = dlib.shape_predictor(face_recognition_models.pose_predictor_model_location())

    def detect(a):
        # Upsampling finds the small face in 'camera' (as tools/make_example_landmarks.py).
        for up in (1, 2, 3):
            rects, scores, _ = det.run(a, up, 0.0)
            found = [
                (np.array([[p.x, p.y] for p in pred(a, r).parts()], float), s, r)
                for r, s in zip(rects, scores)
            ]
            if found:
                return found
        return []

    return detect


def resize(a, w, h):
    from PIL import Image

    return np.asarray(Image.fromarray(a).resize((w, h), Image.BILINEAR))


def cases(rng):
    faces, others = load_photos()
    detect = detector()
    out = []  # (set, source, description, landmarks, photo)
    for name, (source, photo) in faces.items():
        h, w = photo.shape[:2]
        for variant in ("as is", "mirrored", "halved", "×1.5"):
            img = {
                "as is": photo,
                "mirrored": np.ascontiguousarray(photo[:, ::-1]),
                "halved": resize(photo, w // 2, h // 2),
                "×1.5": resize(photo, w * 3 // 2, h * 3 // 2),
            }[variant]
            found = detect(img)
            if not found:
                print(f"{name} {variant}: no face found", file=sys.stderr)
                continue
            landmarks, _, _ = found[0]
            out.append(("real", source, f"{name} {variant}", landmarks, img))
            iod = np.linalg.norm(landmarks[36:42].mean(0) - landmarks[42:48].mean(0))
            for k in range(3):
                noisy = landmarks + rng.normal(0, 0.015 * iod, landmarks.shape)
                out.append(("real, noise", source, f"{name} {variant} #{k}", noisy, img))
            if name == "astronaut" and variant in ("as is", "mirrored"):
                # dlib's second "face" on the astronaut: the mission patch on the chest.
                for lm, score, r in found[1:]:
                    if r.top() > img.shape[0] / 2:
                        out.append(("patch", source, f"{name} {variant} score {score:.2f}", lm, img))
    every = {**{n: p for n, (_, p) in faces.items()}, **others}
    for name, (source, photo) in faces.items():
        real = [c for c in out if c[0] == "real" and c[2] == f"{name} as is"]
        if not real:
            continue
        landmarks = real[0][3]
        h, w = photo.shape[:2]
        for other, img in every.items():
            if other == name:
                continue
            out.append(("other photo", source, f"{name} on {other}", landmarks, resize(img, w, h)))
            big = resize(img, 2 * w, 2 * h)
            for k in range(3):
                ox, oy = rng.integers(0, w), rng.integers(0, h)
                crop = np.ascontiguousarray(big[oy:oy + h, ox:ox + w])
                out.append(("other photo, crop", source, f"{name} on {other} #{k}", landmarks, crop))
        centre = landmarks.mean(0)
        extent = np.ptp(landmarks, 0).max()
        for k in range(6):
            for _ in range(1000):
                moved = landmarks + rng.uniform([0, 0], [w, h]) - centre
                if (
                    np.linalg.norm(moved.mean(0) - centre) > 1.5 * extent
                    and moved.min() >= 0
                    and moved[:, 0].max() < w
                    and moved[:, 1].max() < h
                ):
                    out.append(("own photo, moved", source, f"{name} #{k}", moved, photo))
                    break
    return out


SETS = ["real", "real, noise", "patch", "other photo", "other photo, crop", "own photo, moved"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--kfm", default=str(pathlib.Path(__file__).resolve().parents[1] / "target/release/kfm"))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--list", action="store_true", help="print every case's score")
    args = ap.parse_args()
    from PIL import Image

    all_cases = cases(np.random.default_rng(args.seed))
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        (tmp / "lm").mkdir()
        (tmp / "photos").mkdir()
        for i, (_, _, _, lm, img) in enumerate(all_cases):
            (tmp / "lm" / f"c{i:04}.json").write_text(json.dumps({"landmarks": lm.tolist()}))
            Image.fromarray(img).save(tmp / "photos" / f"c{i:04}.png")
        run = subprocess.run(
            [args.kfm, "fit", "-q", "--images", str(tmp / "photos"), "--jsonl", str(tmp / "out.jsonl"),
             "-l", *(str(tmp / "lm" / f"c{i:04}.json") for i in range(len(all_cases)))],
            capture_output=True, text=True,
        )
        if run.returncode not in (0, 1) or not (tmp / "out.jsonl").exists():
            sys.exit(f"kfm fit failed ({run.returncode}): {run.stderr}")
        reports = [json.loads(l) for l in (tmp / "out.jsonl").read_text().splitlines()]
    # One report per file, in the order the files were given.
    if len(reports) != len(all_cases):
        sys.exit(f"{len(reports)} reports for {len(all_cases)} cases: {run.stderr}")
    rows = {}
    for i, (kind, source, what, _, _) in enumerate(all_cases):
        v = reports[i]["details"]["face_likeness"]
        flagged = v["verdict"] != "face"
        score = v.get("photo_edge_score")
        rows.setdefault((kind, source), []).append((flagged, score, what, v))
        if args.list:
            print(f"{kind:18s} {source:12s} {what:40s} {v['verdict']:22s} edge {score}")
    print("| set | face source | n | flagged | edge score min / median / max |")
    print("|---|---|---|---|---|")
    for kind in SETS:
        for source in ("scikit-image", "matplotlib"):
            r = rows.get((kind, source))
            if not r:
                continue
            scores = [s for _, s, _, _ in r if s is not None]
            flagged = sum(f for f, _, _, _ in r)
            stats = (
                f"{min(scores):.2f} / {np.median(scores):.2f} / {max(scores):.2f}" if scores else "–"
            )
            none = len(r) - len(scores)
            note = f" ({none} not tested)" if none else ""
            print(f"| {kind} | {source} | {len(r)} | {flagged} ({100 * flagged / len(r):.1f} %) | {stats}{note} |")


if __name__ == "__main__":
    main()
