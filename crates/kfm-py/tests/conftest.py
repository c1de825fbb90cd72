"""Shared fixtures: the repository's example faces and one default-template fitter.

The default template is built from the anny wheel on first use (set
``KFM_CACHE_DIR`` and ``KFM_ANNY_WHEEL`` as ``.ci/run`` does).
"""

import json
import os
import pathlib
import shutil

import numpy as np
import pytest

import kfm

ROOT = pathlib.Path(__file__).resolve().parents[3]
ASTRONAUT = ROOT / "examples" / "astronaut.json"
MEDIAPIPE = ROOT / "crates" / "dlm" / "tests" / "data" / "mediapipe_478.json"
VALIDATOR = ROOT / "tools" / "gltf-validate"


def in_ci() -> bool:
    return bool(os.environ.get("CI"))


@pytest.fixture(scope="session")
def fitter() -> kfm.Fitter:
    return kfm.Fitter()


@pytest.fixture(scope="session")
def astronaut() -> np.ndarray:
    """dlib's 68 points of examples/astronaut.png (415×415), pixels."""
    return np.array(json.loads(ASTRONAUT.read_text())["landmarks"], dtype=np.float64)


@pytest.fixture(scope="session")
def mediapipe_mesh() -> np.ndarray:
    """MediaPipe 0.10.14's 478-point mesh of the same photo, normalised (478, 3)."""
    points = json.loads(MEDIAPIPE.read_text())
    return np.array([[p["x"], p["y"], p["z"]] for p in points], dtype=np.float64)


def perturbed(points: np.ndarray, n: int, seed: int = 7, sigma: float = 2.0) -> list:
    """``n`` copies of ``points`` with Gaussian pixel noise: distinct faces."""
    rng = np.random.default_rng(seed)
    return [points + rng.normal(0.0, sigma, points.shape) for _ in range(n)]


def mesh_blake3(path) -> str:
    """The BLAKE3 hex digest of a file, as a fit report's `mesh_blake3` has it."""
    try:
        import blake3
    except ImportError:
        pytest.fail("the blake3 package is needed to check mesh_blake3 (pip install blake3)")
    with open(path, "rb") as f:
        return blake3.blake3(f.read()).hexdigest()


def validate_glb(path: pathlib.Path) -> None:
    """Runs the Khronos glTF validator when installed (required in CI)."""
    import subprocess

    if not (VALIDATOR / "node_modules" / "gltf-validator").exists() or shutil.which("node") is None:
        assert not in_ci(), "CI is set but tools/gltf-validate is not installed (npm ci --prefix tools/gltf-validate)"
        pytest.skip("the glTF validator is not installed: npm ci --prefix tools/gltf-validate")
    out = subprocess.run(
        ["node", str(VALIDATOR / "validate.mjs"), str(path)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    report = json.loads(out.stdout.strip())
    assert report["errors"] == 0, out.stdout
    assert report["warnings"] == 0, out.stdout
