#!/usr/bin/env python3
"""Reference values of the Kendall distance from geomstats, for kendall-core's tests.

Writes crates/kendall-core/tests/data/geomstats_reference.json: deterministic
(seeded) input pairs, and for each the distance that geomstats 2.8.0 computes
with its Kendall shape metric, the distance in chord form from geomstats'
alignment, and geomstats' optimal rotation (for 2D also as an angle). The
Rust test tests/geomstats.rs reads the file; geomstats is not a dependency of
the tests. Set up an environment for this script, for example

    python3 -m venv /tmp/kfm-venv
    /tmp/kfm-venv/bin/pip install geomstats==2.8.0 'numpy<2.4'
    /tmp/kfm-venv/bin/python tools/geomstats_reference.py

Conventions (kendall-core's):

* a configuration is k×m, one landmark per row (geomstats' convention too);
* ``rotation`` is the matrix Q ∈ SO(m) with pre(a) ≈ pre(b)·Q, i.e. geomstats'
  ``align(pre(b), pre(a)) = pre(b) @ Q`` (solved for Q by least squares);
* ``rotation_deg`` (2D) is θ with b ≈ R(θ)·a, counter-clockwise positive:
  Q = [[cos θ, −sin θ], [sin θ, cos θ]];
* ``geodesic_point`` (some cases) is geomstats' quotient geodesic from pre(a)
  to pre(b) at ``geodesic_t``, ``log`` its ``quotient.metric.log(pre(b), pre(a))``:
  both horizontal, in the frame of pre(a);
* ``distance`` is ``quotient.metric.dist`` (geomstats: arccos of the aligned
  inner product, which is only good to ~1e-8 near 0); ``distance_chord`` is
  2·asin(‖pre(a) − align(pre(b), pre(a))‖_F / 2) from the same alignment.

The real-face pairs use the 68 dlib landmarks in examples/*.json (made by
tools/make_example_landmarks.py).
"""

from __future__ import annotations

import json
import logging
import math
import pathlib
import re
import sys

import numpy as np

SEED = 20261213
GEODESIC_T = 0.3
ROOT = pathlib.Path(__file__).resolve().parent.parent
OUT = ROOT / "crates" / "kendall-core" / "tests" / "data" / "geomstats_reference.json"


def rot2(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def random_rot3(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 2] = -q[:, 2]
    return q


def load_face(name: str) -> np.ndarray:
    doc = json.loads((ROOT / "examples" / f"{name}.json").read_text())
    return np.array(doc["landmarks"], dtype=float)


def cases(rng: np.random.Generator):
    """(name, a, b, note) with a, b raw k×m configurations."""
    for i in range(8):
        yield f"random-2d-{i}", rng.normal(size=(68, 2)), rng.normal(size=(68, 2)), "independent N(0,1) sets"
    for i in range(8):
        yield f"random-3d-{i}", rng.normal(size=(68, 3)), rng.normal(size=(68, 3)), "independent N(0,1) sets"
    base = rng.normal(size=(68, 2)) * 50 + 200
    moved = (base @ rot2(math.radians(30)).T) * 2.5 + np.array([40.0, -17.0])
    yield "rotated-30deg-2d", base, moved, "copy rotated +30 deg (b = 2.5 R(30deg) a + t): distance 0, rotation 30 deg"
    yield "identical-2d", base, base.copy(), "identical sets: distance 0, rotation 0 deg"
    base3 = rng.normal(size=(68, 3)) * 50
    yield (
        "rotated-3d",
        base3,
        (base3 @ random_rot3(rng).T) * 0.3 + np.array([1.0, 2.0, 3.0]),
        "copy rotated, scaled and shifted: distance 0",
    )
    for eps in (1e-3, 1e-6):
        yield f"perturbed-{eps:g}-2d", base, base + eps * rng.normal(size=base.shape) * 50, "small perturbation: chord form matters"
        yield f"perturbed-{eps:g}-3d", base3, base3 + eps * rng.normal(size=base3.shape) * 50, "small perturbation: chord form matters"
    mirror = base * np.array([-1.0, 1.0])
    yield "mirrored-2d", base, mirror, "a vs its mirror image: the rotation must stay in SO(2)"
    yield "mirrored-3d", base3, base3 * np.array([1.0, -1.0, 1.0]), "a vs its mirror image: the rotation must stay in SO(3)"

    astronaut, camera = load_face("astronaut"), load_face("camera")
    yield "face-astronaut-vs-camera", astronaut, camera, "dlib landmarks of examples/astronaut.json vs examples/camera.json"
    flipped = astronaut * np.array([-1.0, 1.0]) + np.array([415.0, 0.0])
    yield "face-astronaut-vs-mirrored", astronaut, flipped, "astronaut vs its mirror image (labels not swapped)"
    noisy = (astronaut @ rot2(math.radians(-12)).T) * 1.7 + rng.normal(scale=1.5, size=astronaut.shape)
    yield "face-astronaut-vs-rotated-noisy", astronaut, noisy, "astronaut vs itself rotated -12 deg, scaled, 1.5 px noise"
    lifted = np.column_stack([astronaut, rng.normal(scale=5.0, size=68)])
    lifted_cam = np.column_stack([camera, rng.normal(scale=5.0, size=68)])
    yield "face-astronaut-vs-camera-3d", lifted, lifted_cam, "face landmarks lifted to 3D with random depth"


def main() -> int:
    import geomstats
    from geomstats.geometry.pre_shape import PreShapeSpace

    logging.getLogger().setLevel(logging.ERROR)
    rng = np.random.default_rng(SEED)
    spaces = {}
    out = []
    for name, a, b, note in cases(rng):
        k, m = a.shape
        if (k, m) not in spaces:
            space = PreShapeSpace(k_landmarks=k, ambient_dim=m)
            space.equip_with_group_action("rotations")
            space.equip_with_quotient()
            spaces[(k, m)] = space
        space = spaces[(k, m)]
        pa, pb = space.projection(a), space.projection(b)
        dist = float(space.quotient.metric.dist(pa, pb))
        aligned = np.asarray(space.fiber_bundle.align(pb, pa))
        chord = float(np.linalg.norm(pa - aligned))
        q, *_ = np.linalg.lstsq(pb, aligned, rcond=None)
        case = {
            "name": name,
            "note": note,
            "dim": m,
            "a": a.tolist(),
            "b": b.tolist(),
            "distance": dist,
            "distance_chord": 2.0 * math.asin(min(1.0, chord / 2.0)),
            "rotation": q.tolist(),
        }
        if m == 2:
            case["rotation_deg"] = math.degrees(math.atan2(q[1, 0], q[0, 0]))
        if not name.startswith("random") or name.endswith(("-0", "-1")):
            # Geodesic and log of the quotient metric (horizontal, in pre(a)'s frame).
            metric = space.quotient.metric
            case["geodesic_t"] = GEODESIC_T
            case["geodesic_point"] = np.asarray(metric.geodesic(initial_point=pa, end_point=pb)(GEODESIC_T))[0].tolist()
            case["log"] = np.asarray(metric.log(pb, pa)).tolist()
        out.append(case)
        print(f"{name}: distance {dist:.17g}, chord {case['distance_chord']:.17g}", file=sys.stderr)

    doc = {
        "generator": "tools/geomstats_reference.py",
        "geomstats_version": geomstats.__version__,
        "numpy_version": np.__version__,
        "seed": SEED,
        "conventions": "rows are points; pre(a) ≈ pre(b)·rotation; rotation_deg: b ≈ R(θ)·a, counter-clockwise positive",
        "cases": out,
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    # One landmark (or matrix row) per line: readable, and small diffs on regeneration.
    text = re.sub(r"\[\s+([^\[\]{}]*?)\s+\]", lambda m: "[" + re.sub(r",\s+", ", ", m.group(1)) + "]", json.dumps(doc, indent=1, ensure_ascii=False))
    assert json.loads(text) == doc
    OUT.write_text(text + "\n")
    print(f"wrote {OUT.relative_to(ROOT)} ({len(out)} cases)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
