"""Dask or Ray for kfm.distributed: startup, per-task overhead, and 1 vs 2
local single-threaded workers fitting the same faces.

    python crates/kfm-py/bench/engines.py [--faces 2000] [--chunk 50] [--engines dask,ray]

Each engine starts a local cluster of W worker processes of one thread each
(W = 1, then 2) and runs, timed: the start; 1000 no-op tasks (per-task
overhead); then ``kfm.distributed.fit_chunk`` over ``--faces`` landmark files
(perturbed copies of examples/astronaut.json) in chunks of ``--chunk``, each
worker fitting one face at a time and writing a glb and a report per face.
A warm-up task per worker builds its Fitter (template load) before timing.
"""

import argparse
import json
import pathlib
import sys
import tempfile
import time

import numpy as np

import kfm.distributed as kd

ROOT = pathlib.Path(__file__).resolve().parents[3]


def make_faces(folder: pathlib.Path, n: int) -> list:
    base = json.loads((ROOT / "examples" / "astronaut.json").read_text())
    points = np.array(base["landmarks"])
    rng = np.random.default_rng(7)
    folder.mkdir()
    for i in range(n):
        doc = {"landmarks": (points + rng.normal(0, 2, points.shape)).tolist(), "image": base["image"]}
        (folder / f"face{i:05d}.json").write_text(json.dumps(doc))
    return kd.plan([folder], folder.parent / "out")


def noop(x):
    return x


def run_dask(workers, files, out, chunk):
    from dask.distributed import Client, LocalCluster

    t = time.perf_counter()
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
    client = Client(cluster)
    start = time.perf_counter() - t
    try:
        client.gather(client.map(kd.fit_chunk, [files[:1]] * workers, out_dir=out, pure=False))  # warm-up
        t = time.perf_counter()
        client.gather(client.map(noop, range(1000), pure=False))
        overhead = (time.perf_counter() - t) / 1000
        t = time.perf_counter()
        recs = client.gather(client.map(kd.fit_chunk, kd.chunks(files, chunk), out_dir=out, pure=False))
        fit = time.perf_counter() - t
    finally:
        client.close()
        cluster.close()
    return start, overhead, fit, sum(len(r) for r in recs)


def run_ray(workers, files, out, chunk):
    import ray

    t = time.perf_counter()
    ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    remote_fit = ray.remote(num_cpus=1)(kd.fit_chunk)
    remote_noop = ray.remote(num_cpus=1)(noop)
    ray.get([remote_noop.remote(0) for _ in range(workers)])
    start = time.perf_counter() - t
    try:
        ray.get([remote_fit.remote(files[:1], out) for _ in range(workers)])
        t = time.perf_counter()
        ray.get([remote_noop.remote(i) for i in range(1000)])
        overhead = (time.perf_counter() - t) / 1000
        t = time.perf_counter()
        recs = ray.get([remote_fit.remote(c, out) for c in kd.chunks(files, chunk)])
        fit = time.perf_counter() - t
    finally:
        ray.shutdown()
    return start, overhead, fit, sum(len(r) for r in recs)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--faces", type=int, default=2000)
    ap.add_argument("--chunk", type=int, default=50)
    ap.add_argument("--engines", default="dask,ray")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        files = make_faces(tmp / "faces", a.faces)
        out = tmp / "out"
        out.mkdir()
        for engine in a.engines.split(","):
            run = {"dask": run_dask, "ray": run_ray}[engine]
            times = {}
            for w in (1, 2):
                start, overhead, fit, n = run(w, files, str(out), a.chunk)
                assert n == a.faces, n
                times[w] = fit
                print(f"{engine}: {w} worker(s): start {start:.2f} s, per no-op task {1e3 * overhead:.3f} ms, "
                      f"{a.faces} faces {fit:.2f} s ({1e3 * fit / a.faces:.2f} ms/face)", flush=True)
            print(f"{engine}: speed-up with 2 workers {times[1] / times[2]:.2f}x", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
