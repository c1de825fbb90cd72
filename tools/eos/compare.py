"""kfm vs eos: two fitting methods on ONE model (kfm's default template), same landmarks.

Run end to end (from the repository root; eos-py 1.5.0 and numpy in the venv):

    python3 -m venv /tmp/eos-venv && /tmp/eos-venv/bin/pip install eos-py==1.5.0 numpy
    cargo build --release -p kfm-cli
    /tmp/eos-venv/bin/python tools/eos/compare.py --faces 100 --grid --json /tmp/eos-comparison.json

What it does (docs/eos-comparison.md has the results and the reading):
1. exports every mesh of the default template through `kfm template export`
   (cached as .npy in /tmp/kfm-eos-cache; kfm_template.py);
2. builds eos morphable models from them (eos_model.py): shape PCA over the
   neutral identities, the 19 expressions as blendshapes;
3. real faces: examples/astronaut.json and examples/camera.json, NME;
4. ground truth: synthetic faces of the template (the protocol of `kfm eval
   synthetic`: random expression, |yaw| <= 45, |pitch| <= 25, |roll| <= 30 deg,
   inter-ocular 120-360 px, 0.5 % IOD Gaussian noise per coordinate), in two
   settings: `in-template` (both models hold all 150 identities, faces of any
   identity) and `held-out` (both models built from identities 0..129 only,
   kfm through an OBJ-folder template, faces of identities 130..149).
   Metrics: NME and the geodesic angle between true and fitted head rotation;
5. time per fit (medians): kfm's in-process `timings_ms.total` (one rayon thread)
   and the wall time of one eos `fit_shape_and_pose` call.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import kfm_template  # noqa: E402
import eos_model  # noqa: E402
import eos  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
KFM = REPO / "target" / "release" / "kfm"
CACHE = Path("/tmp/kfm-eos-cache")
HELD_OUT_FROM = 130
IMAGE = 1000


def head_rotation(yaw, pitch, roll):
    """kfm's R_head = Rz(roll) Rx(pitch) Ry(yaw) (crates/psks/src/fit.rs), radians."""
    cy, sy, cp, sp, cr, sr = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rx = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    rz = np.array([[cr, -sr, 0], [sr, cr, 0], [0, 0, 1]])
    return rz @ rx @ ry


def angle_deg(a, b):
    """Geodesic angle between two rotations, degrees."""
    c = (np.trace(a.T @ b) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def nme(points, fitted):
    """Mean landmark error over the input's outer inter-ocular distance (36-45, 0-based)."""
    points, fitted = np.asarray(points), np.asarray(fitted)
    return float(np.linalg.norm(points - fitted, axis=1).mean() / np.linalg.norm(points[36] - points[45]))


def synthetic_faces(V, landmarks, identities, n, rng, noise_iod=0.005):
    """Ground-truth faces: pixel = s diag(1,-1) (R X)[:2] + t, plus noise (kfm's convention)."""
    faces = []
    for _ in range(n):
        i = int(rng.choice(identities))
        e = int(rng.integers(V.shape[1]))
        yaw, pitch, roll = np.radians([rng.uniform(-45, 45), rng.uniform(-25, 25), rng.uniform(-30, 30)])
        R = head_rotation(yaw, pitch, roll)
        X = V[i, e][landmarks].astype(np.float64)
        s = rng.uniform(120, 360) / np.linalg.norm(X[36] - X[45])
        t = rng.uniform(200, 800, size=2)
        Y = X @ R.T
        p = np.c_[s * Y[:, 0], -s * Y[:, 1]] + t
        iod = np.linalg.norm(p[36] - p[45])
        p += noise_iod * iod * rng.standard_normal(p.shape)
        faces.append({"identity": i, "expression": e, "rotation": R, "points": p,
                      "width": IMAGE, "height": IMAGE})
    return faces


def run_kfm(faces, template=None, cache_dir=None):
    """kfm batch fit of `faces` (one rayon thread); per-face report dicts (None when it failed)."""
    with tempfile.TemporaryDirectory() as work:
        src, out = Path(work) / "in", Path(work) / "out"
        src.mkdir()
        for k, f in enumerate(faces):
            (src / f"f{k:04d}.json").write_text(json.dumps({
                "landmarks": np.asarray(f["points"]).tolist(),
                "image": {"width": f["width"], "height": f["height"]}}))
        cmd = [str(KFM), "fit", "--landmarks", str(src), "--out-dir", str(out)]
        if template is not None:
            cmd += ["--template", str(template)]
        env = dict(os.environ, RAYON_NUM_THREADS="1")
        if cache_dir is not None:
            env["KFM_CACHE_DIR"] = str(cache_dir)
        start = time.perf_counter()
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - start
        if proc.returncode not in (0, 1):
            raise RuntimeError(f"kfm fit failed: {proc.stderr}")
        reports = []
        for k in range(len(faces)):
            r = out / f"f{k:04d}.json"
            reports.append(json.loads(r.read_text()) if r.exists() else None)
    return reports, wall


def run_eos(fitter, faces):
    """eos fits of `faces`: dicts with rotation, fitted, seconds."""
    results = []
    for f in faces:
        start = time.perf_counter()
        r = fitter.fit(f["points"], f["width"], f["height"])
        r["seconds"] = time.perf_counter() - start
        results.append(r)
    return results


def summarise(faces, fits, method):
    """Row of the table: NME and pose-error statistics, median time."""
    nmes, poses, times, failed = [], [], [], 0
    for f, r in zip(faces, fits):
        if r is None:
            failed += 1
            continue
        if method == "kfm":
            rot, fitted, ms = np.array(r["camera"]["rotation"]), r["fitted_landmarks"], r["timings_ms"]["total"]
        else:
            rot, fitted, ms = r["rotation"], r["fitted"], 1000 * r["seconds"]
        nmes.append(nme(f["points"], fitted))
        poses.append(angle_deg(f["rotation"], rot))
        times.append(ms)
    poses = np.array(poses)
    return {"n": len(nmes), "failed": failed, "nme_median": float(np.median(nmes)), "nme_mean": float(np.mean(nmes)),
            "pose_median": float(np.median(poses)), "pose_p90": float(np.percentile(poses, 90)),
            "pose_max": float(poses.max()), "ms_median": float(np.median(times)),
            "pose_errors": poses.tolist(), "nmes": nmes}


def paired(kfm_row, other, seed=0):
    """Per-face comparison with kfm: share of faces where kfm's pose error is lower,
    and the median of (other - kfm) pose errors with a 95 % bootstrap interval."""
    a, b = np.array(kfm_row["pose_errors"]), np.array(other["pose_errors"])
    d = b - a
    rng = np.random.default_rng(seed)
    boot = np.median(d[rng.integers(len(d), size=(2000, len(d)))], axis=1)
    return {"kfm_pose_better_share": float(np.mean(a < b)), "pose_diff_median": float(np.median(d)),
            "pose_diff_ci95": [float(np.percentile(boot, 2.5)), float(np.percentile(boot, 97.5))],
            "kfm_nme_better_share": float(np.mean(np.array(kfm_row["nmes"]) < np.array(other["nmes"])))}


def eos_fitters(model, mapper, landmarks, contour):
    """The eos configurations compared: as shipped (with and without contours) and
    the two best of the `--grid` search (run on a separate draw of held-out faces)."""
    def fitter(**kw):
        n = kw.pop("num_shape_coefficients_to_fit", None)
        f = eos_model.EosFitter(model, mapper, landmarks, **kw)
        f.kw["num_shape_coefficients_to_fit"] = n
        return f
    return {
        "eos defaults: all PCs, lambda 30/30, 5 it, no contour": fitter(),
        "eos defaults + contour fitting": fitter(contour=contour),
        "eos 20 PCs, lambda 3/3 (grid: best pose)": fitter(
            num_shape_coefficients_to_fit=20, lambda_identity=3.0, lambda_expressions=3.0),
        "eos all PCs, lambda 0.3/0.3 (grid: best NME)": fitter(lambda_identity=0.3, lambda_expressions=0.3),
    }


def grid(V, triangles, landmarks, mapper, seed=7, n=40):
    """eos's prior settings on a separate draw of held-out faces (not the reported ones)."""
    model, _ = eos_model.build_model(V, triangles, list(range(HELD_OUT_FROM)))
    faces = synthetic_faces(V, landmarks, list(range(HELD_OUT_FROM, V.shape[0])), n, np.random.default_rng(seed))
    rows = {}
    for pcs in (5, 10, 20, 40, 63, None):
        for lam in (30.0, 3.0, 0.3):
            f = eos_model.EosFitter(model, mapper, landmarks, lambda_identity=lam, lambda_expressions=lam)
            f.kw["num_shape_coefficients_to_fit"] = pcs
            rows[f"pcs={pcs or 'all'} lambda={lam}"] = summarise(faces, run_eos(f, faces), "eos")
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--faces", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--grid", action="store_true", help="also search eos's prior settings (separate faces)")
    args = ap.parse_args()
    if not KFM.exists():
        sys.exit(f"{KFM} missing: run `cargo build --release -p kfm-cli` first")

    data = kfm_template.load_default_template(KFM, CACHE)
    V, triangles, landmarks = data["V"], data["triangles"], data["landmarks"]
    n_id = V.shape[0]
    work = Path(tempfile.mkdtemp(prefix="kfm-eos-"))
    mapper = eos_model.write_mapper(work / "ibug_to_kfm_default.txt", landmarks)
    contour = eos_model.write_contour_files(work, triangles, landmarks)
    out = {"versions": {"kfm": subprocess.run([str(KFM), "--version"], capture_output=True, text=True).stdout.strip(),
                        "eos-py": "1.5.0", "numpy": np.__version__},
           "template": {"identities": n_id, "expressions": V.shape[1], "vertices": V.shape[2],
                        "export_seconds": data["export_seconds"]}}

    full_model, full_k = eos_model.build_model(V, triangles, list(range(n_id)))
    train = list(range(HELD_OUT_FROM))
    held_model, held_k = eos_model.build_model(V, triangles, train)
    out["eos_shape_components"] = {"in-template": full_k, "held-out": held_k}

    # Held-out kfm template: an OBJ folder of identities 0..129 (all 20 expressions).
    held_dir = CACHE / f"heldout{HELD_OUT_FROM}"
    if not (held_dir / "landmarks.json").exists():
        start = time.perf_counter()
        kfm_template.write_obj_folder(held_dir, V, triangles, landmarks, train)
        out["template"]["obj_folder_seconds"] = time.perf_counter() - start

    # Real faces.
    real = []
    for name in ("astronaut", "camera"):
        doc = json.loads((REPO / "examples" / f"{name}.json").read_text())
        real.append({"name": name, "points": np.array(doc["landmarks"], dtype=np.float64),
                     "width": doc["image"]["width"], "height": doc["image"]["height"]})
    kfm_real, _ = run_kfm(real)
    fitters = eos_fitters(full_model, mapper, landmarks, contour)
    out["real"] = {}
    for f, r in zip(real, kfm_real):
        row = {"kfm": {"nme": nme(f["points"], r["fitted_landmarks"]), "kfm_reported_nme": r["nme"]}}
        for label, fitter in fitters.items():
            e = fitter.fit(f["points"], f["width"], f["height"])
            row[label] = {"nme": nme(f["points"], e["fitted"]),
                          "angle_to_kfm_deg": angle_deg(np.array(r["camera"]["rotation"]), e["rotation"])}
        out["real"][f["name"]] = row

    # Ground truth.
    rng = np.random.default_rng(args.seed)
    settings = {
        "in-template": (list(range(n_id)), None, None, full_model),
        "held-out": (list(range(HELD_OUT_FROM, n_id)), held_dir, CACHE / "kfm-cache", held_model),
    }
    out["synthetic"] = {}
    for name, (ids, template, cache_dir, model) in settings.items():
        faces = synthetic_faces(V, landmarks, ids, args.faces, rng)
        if template is not None:  # prepare the folder template once, outside the timed batch
            subprocess.run([str(KFM), "template", "prepare", "--template", str(template)], check=True,
                           capture_output=True, env=dict(os.environ, KFM_CACHE_DIR=str(cache_dir)))
        reports, wall = run_kfm(faces, template, cache_dir)
        rows = {"kfm": summarise(faces, reports, "kfm")}
        rows["kfm"]["batch_wall_ms_per_face"] = 1000 * wall / len(faces)
        for label, fitter in eos_fitters(model, mapper, landmarks, contour).items():
            rows[label] = summarise(faces, run_eos(fitter, faces), "eos")
            rows[label]["vs_kfm"] = paired(rows["kfm"], rows[label])
        out["synthetic"][name] = rows

    if args.grid:
        out["eos_grid"] = grid(V, triangles, landmarks, mapper)

    # Convention check: noise-free frontal and posed faces of identity 0, neutral.
    checks = []
    for yaw, pitch, roll in ((0, 0, 0), (30, 0, 0), (0, 20, 0), (0, 0, 25)):
        R = head_rotation(*np.radians([yaw, pitch, roll]))
        X = V[0, 0][landmarks].astype(np.float64) @ R.T
        p = np.c_[1500 * X[:, 0], -1500 * X[:, 1]] + 500
        f = {"rotation": R, "points": p, "width": IMAGE, "height": IMAGE}
        k = run_kfm([f])[0][0]
        e = eos_model.EosFitter(full_model, mapper, landmarks).fit(p, IMAGE, IMAGE)
        e0 = eos_model.EosFitter(full_model, mapper, landmarks, lambda_identity=0.01, lambda_expressions=0.01,
                                 num_iterations=50).fit(p, IMAGE, IMAGE)
        checks.append({"pose_deg": [yaw, pitch, roll], "kfm_error_deg": angle_deg(R, np.array(k["camera"]["rotation"])),
                       "eos_error_deg": angle_deg(R, e["rotation"]),
                       "eos_lambda0.01_50it_error_deg": angle_deg(R, e0["rotation"]),
                       "eos_yaw_pitch_roll": e["yaw_pitch_roll"]})
    out["convention_check"] = checks

    text = json.dumps(out, indent=1)
    if args.json:
        args.json.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
