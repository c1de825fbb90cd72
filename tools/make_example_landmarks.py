#!/usr/bin/env python3
"""Write the example landmark files in examples/ from public-domain images.

The images are the ones scikit-image ships with its test data:

* ``skimage.data.astronaut()``: Eileen Collins, NASA photograph (public domain);
* ``skimage.data.camera()``: "cameraman", listed by scikit-image as public domain.

The 68 landmarks come from dlib's 68-point shape predictor (iBUG 300-W scheme),
whose model file the ``face-recognition-models`` package ships.  This script
installs nothing; set up its environment first, for example

    python3 -m venv /tmp/kfm-venv
    /tmp/kfm-venv/bin/pip install dlib-bin face-recognition-models scikit-image
    /tmp/kfm-venv/bin/python tools/make_example_landmarks.py

For every image in which a face is found it writes, into ``examples/``:

* ``NAME.json``: ``{"landmarks": [[x, y], ... 68], "image": {"width": W, "height": H},
  "source": "..."}`` in pixel coordinates of ``NAME.png`` (x right, y down);
* ``NAME.pts``: the same points as an iBUG ``.pts`` file (1-based coordinates);
* ``NAME.png``: the image itself, downscaled when needed so that the file stays
  under 300 KB (the landmarks are scaled to match).

The output is deterministic for a given dlib model and scikit-image version.
"""

from __future__ import annotations

import argparse
import io
import json
import pathlib
import sys

MAX_PNG_BYTES = 300 * 1024

SOURCES = {
    "astronaut": (
        "astronaut",
        "scikit-image skimage.data.astronaut(): Eileen Collins, NASA photograph, public domain",
    ),
    "camera": (
        "camera",
        "scikit-image skimage.data.camera(): 'cameraman', public domain per scikit-image",
    ),
}


def detect(image, upsample: int):
    """The 68 landmarks of the largest face in ``image`` (H×W×3 uint8), or None."""
    import dlib
    import face_recognition_models

    detector = dlib.get_frontal_face_detector()
    predictor = dlib.shape_predictor(face_recognition_models.pose_predictor_model_location())
    faces = detector(image, upsample)
    if len(faces) == 0:
        return None
    face = max(faces, key=lambda r: r.width() * r.height())
    shape = predictor(image, face)
    return [[float(shape.part(i).x), float(shape.part(i).y)] for i in range(shape.num_parts)]


def png_bytes(pil_image) -> bytes:
    buffer = io.BytesIO()
    pil_image.save(buffer, format="PNG", optimize=True)
    return buffer.getvalue()


def write_example(out_dir: pathlib.Path, name: str, image, landmarks, source: str) -> None:
    from PIL import Image

    pil = Image.fromarray(image)
    width, height = pil.size
    scale = 1.0
    data = png_bytes(pil)
    # Shrink in 10 % steps until the PNG fits; the landmarks follow the same factor.
    while len(data) > MAX_PNG_BYTES:
        scale *= 0.9
        size = (max(1, round(width * scale)), max(1, round(height * scale)))
        data = png_bytes(pil.resize(size, Image.LANCZOS))
    out_w = max(1, round(width * scale))
    out_h = max(1, round(height * scale))
    sx, sy = out_w / width, out_h / height
    # dlib reports integer pixel indices; scale pixel centres, not corners.
    points = [[round((x + 0.5) * sx - 0.5, 3), round((y + 0.5) * sy - 0.5, 3)] for x, y in landmarks]

    (out_dir / f"{name}.png").write_bytes(data)
    doc = {
        "landmarks": points,
        "image": {"width": out_w, "height": out_h},
        "source": source + "; 68 landmarks by dlib's shape predictor "
        "(face-recognition-models), written by tools/make_example_landmarks.py",
    }
    # One point per line keeps the file readable and its diffs small.
    body = ",\n".join(f"  [{x}, {y}]" for x, y in points)
    text = (
        "{\n" f' "landmarks": [\n{body}\n ],\n'
        f' "image": {json.dumps(doc["image"])},\n'
        f' "source": {json.dumps(doc["source"])}\n' "}\n"
    )
    assert json.loads(text) == doc
    (out_dir / f"{name}.json").write_text(text)
    lines = ["version: 1", f"n_points: {len(points)}", "{"]
    lines += [f"{x + 1:.3f} {y + 1:.3f}" for x, y in points]
    lines.append("}")
    (out_dir / f"{name}.pts").write_text("\n".join(lines) + "\n")
    print(f"{name}: {len(points)} landmarks, image {out_w}x{out_h}, png {len(data)} bytes")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    root = pathlib.Path(__file__).resolve().parent.parent
    parser.add_argument("--out", type=pathlib.Path, default=root / "examples")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    import numpy as np
    from skimage import data

    found = 0
    for name, (loader, source) in SOURCES.items():
        image = getattr(data, loader)()
        if image.ndim == 2:
            image = np.stack([image] * 3, axis=-1)
        image = np.ascontiguousarray(image[..., :3], dtype=np.uint8)
        landmarks = None
        # Upsampling lets the detector find the small face in 'camera'.
        for upsample in (1, 2, 3):
            landmarks = detect(image, upsample)
            if landmarks is not None:
                break
        if landmarks is None:
            print(f"{name}: no face found, skipped", file=sys.stderr)
            continue
        write_example(args.out, name, image, landmarks, source)
        found += 1
    return 0 if found else 1


if __name__ == "__main__":
    sys.exit(main())
