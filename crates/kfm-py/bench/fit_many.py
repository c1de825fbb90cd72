"""Python ``fit_many`` against the CLI, per face, on the same faces.

    python crates/kfm-py/bench/fit_many.py [--faces 1000] [--repeats 3] [--kfm target/release/kfm]

Writes ``--faces`` perturbed copies of examples/astronaut.json (Gaussian
pixel noise, σ = 2 px, seed 7) into a temporary folder, then times, best of
``--repeats`` (interleaved):

- ``kfm fit --landmarks DIR --out-dir OUT`` (the CLI batch: reads, fits and
  writes a glb and a report per face on all cores), per face;
- ``Fitter.fit_many`` on the same faces as numpy arrays (fits only), per face;
- ``fit_many`` then ``write_glb(mesh, report, sync=False)`` per face (what
  the CLI batch writes) from a pool of one thread per core (``write_glb``
  releases the GIL), per face;

repeats interleaved, and prints the ratios Python / CLI. The template is loaded before timing in
Python; the CLI's time includes its start and template load (~50 ms once).
"""

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

import kfm

ROOT = pathlib.Path(__file__).resolve().parents[3]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--faces", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--kfm", default=str(ROOT / "target" / "release" / "kfm"))
    ap.add_argument("--method", default=None)
    a = ap.parse_args()

    base = json.loads((ROOT / "examples" / "astronaut.json").read_text())
    points = np.array(base["landmarks"], dtype=np.float64)
    rng = np.random.default_rng(7)
    faces = [points + rng.normal(0.0, 2.0, points.shape) for _ in range(a.faces)]
    fitter = kfm.Fitter(method=a.method)
    method = fitter.method
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        src = tmp / "faces"
        src.mkdir()
        for i, f in enumerate(faces):
            doc = {"landmarks": f.tolist(), "image": base["image"]}
            (src / f"face{i:05d}.json").write_text(json.dumps(doc))

        def cli() -> None:
            out = tmp / "cli"
            subprocess.run(
                [a.kfm, "fit", "--landmarks", str(src), "--out-dir", str(out), "--method", method],
                check=True,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )

        def py_fit() -> None:
            fitter.fit_many(faces)

        def py_write() -> None:
            out = tmp / "py"
            out.mkdir(exist_ok=True)

            def write(item) -> None:
                i, r = item
                r.write_glb(out / f"face{i:05d}.glb", out / f"face{i:05d}.json", sync=False)

            with ThreadPoolExecutor(os.cpu_count()) as pool:
                list(pool.map(write, enumerate(fitter.fit_many(faces))))

        # Interleaved repeats, so that all three see the same machine load.
        times: dict = {cli: [], py_fit: [], py_write: []}
        for _ in range(a.repeats):
            for fn, ts in times.items():
                t = time.perf_counter()
                fn()
                ts.append(time.perf_counter() - t)
        t_cli, t_fit, t_write = (min(ts) for ts in times.values())
    n = a.faces
    print(f"faces {n}, method {method}, cores {os.cpu_count()}, best of {a.repeats}")
    print(f"CLI batch (fit + glb + report):    {1e3 * t_cli / n:7.3f} ms/face")
    print(f"Python fit_many (fit only):        {1e3 * t_fit / n:7.3f} ms/face  ({t_fit / t_cli:.2f}x the CLI)")
    print(f"Python fit_many + write_glb:       {1e3 * t_write / n:7.3f} ms/face  ({t_write / t_cli:.2f}x the CLI)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
