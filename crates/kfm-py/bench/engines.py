"""Dask or Ray for kfm.distributed: startup, per-task overhead, and 1 vs 2
local single-threaded workers fitting the same faces.

    python crates/kfm-py/bench/engines.py [--faces 2000] [--chunk 50] [--engines dask,ray] [--out DIR] [--dask-defaults]

Each engine starts a local cluster of W worker processes of one thread each
(W = 1 and 2) and runs, timed: the start; 1000 no-op tasks (per-task
overhead); then ``kfm.distributed.fit_chunk`` over ``--faces`` landmark files
(perturbed copies of examples/astronaut.json) in chunks of ``--chunk``, each
worker fitting one face at a time and writing a glb and a report per face.
Every worker builds its Fitter (template load) before timing. Dask's
clusters get ``kfm.distributed.CLUSTER_CONFIG`` (``--dask-defaults``: not);
its two sizes run interleaved ``--repeats`` times (1, 2, 1, 2, …; best
kept), each on its own cluster, started for the run and closed after it (an
idle cluster's scheduler, nannies and workers would take CPU from the
other), and report the workers' CPU time, which shows how many cores the run
really had on a shared machine; Ray (one instance per process) runs each
size once.

Every fitting run writes into a new empty folder under ``--out`` (default: a
temporary folder on the same file system as the inputs, removed at the end),
after ``sync`` has written the previous runs' files to disk: each run pays
for its own writes, not for overwriting or flushing another run's.
"""

import argparse
import json
import os
import pathlib
import shutil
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


def warm() -> None:
    """Builds this worker's Fitter (returns nothing: a Fitter is not picklable)."""
    kd._fitter("default", None)


def cpu_seconds() -> float:
    """This process's CPU time (user + system), seconds."""
    return time.process_time()


def dask_cluster(workers, defaults=False):
    """A started local cluster and client of ``workers`` single-threaded
    worker processes (with :data:`kfm.distributed.CLUSTER_CONFIG` unless
    ``defaults``), warmed up; its start time (s) and per-task overhead (s)."""
    import dask
    from dask.distributed import Client, LocalCluster

    t = time.perf_counter()
    with dask.config.set({} if defaults else kd.CLUSTER_CONFIG):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
    client = Client(cluster)
    start = time.perf_counter() - t
    # Warm-up: every worker builds its Fitter (template load).
    client.run(warm)
    t = time.perf_counter()
    client.gather(client.map(noop, range(1000), pure=False))
    overhead = (time.perf_counter() - t) / 1000
    return cluster, client, start, overhead


def fresh_folder(root: pathlib.Path) -> str:
    """A new empty output folder under ``root``, the earlier runs' files on disk."""
    os.sync()
    return tempfile.mkdtemp(dir=root, prefix="run-")


def dask_fit(client, files, out, chunk):
    """Wall time, records and the workers' CPU seconds of one run."""
    before = client.run(cpu_seconds)
    t = time.perf_counter()
    recs = client.gather(client.map(kd.fit_chunk, kd.chunks(files, chunk), out_dir=out, pure=False))
    wall = time.perf_counter() - t
    after = client.run(cpu_seconds)
    cpu = sum(after[k] - before[k] for k in after)
    return wall, sum(len(r) for r in recs), cpu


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
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--engines", default="dask,ray")
    ap.add_argument("--dask-defaults", action="store_true",
                    help="Dask's own settings instead of kfm.distributed.CLUSTER_CONFIG")
    ap.add_argument("--out", default=None,
                    help="folder to put the runs' output folders in (default: the temporary folder of the inputs)")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        files = make_faces(tmp / "faces", a.faces)
        out = pathlib.Path(tempfile.mkdtemp(dir=a.out, prefix="kfm-engines-")) if a.out else tmp / "out"
        out.mkdir(exist_ok=True)
        print(f"outputs under {out} ({a.faces} faces, chunks of {a.chunk})", flush=True)
        try:
            for engine in a.engines.split(","):
                if engine == "dask":
                    dask_runs(files, out, a)
                else:
                    ray_runs(files, out, a)
        finally:
            if a.out:
                shutil.rmtree(out)
    return 0


def dask_runs(files, out, a):
    """The interleaved 1- and 2-worker Dask runs, one cluster at a time."""
    walls = {1: [], 2: []}
    starts = {1: [], 2: []}
    overheads = {1: [], 2: []}
    for _ in range(a.repeats):
        for w in (1, 2):
            cluster, client, start, overhead = dask_cluster(w, a.dask_defaults)
            try:
                wall, n, cpu = dask_fit(client, files, fresh_folder(out), a.chunk)
            finally:
                client.close()
                cluster.close()
            assert n == a.faces, n
            walls[w].append(wall)
            starts[w].append(start)
            overheads[w].append(overhead)
            print(f"dask: {w} worker(s): {a.faces} faces {wall:.2f} s "
                  f"({1e3 * wall / n:.2f} ms/face), workers' CPU {cpu:.2f} s "
                  f"({1e3 * cpu / n:.2f} ms/face, {cpu / wall:.2f} cores busy), "
                  f"load {os.getloadavg()[0]:.2f}", flush=True)
    for w in (1, 2):
        print(f"dask: {w} worker(s): start {min(starts[w]):.2f} s, "
              f"per no-op task {1e3 * min(overheads[w]):.3f} ms", flush=True)
    best = {w: min(v) for w, v in walls.items()}
    pairs = sorted(one / two for one, two in zip(walls[1], walls[2]))
    print(f"dask: speed-up with 2 workers {best[1] / best[2]:.2f}x (best of {a.repeats}: "
          f"{best[1]:.2f} s vs {best[2]:.2f} s); interleaved pairs: "
          f"{', '.join(f'{p:.2f}x' for p in pairs)}, median {pairs[len(pairs) // 2]:.2f}x", flush=True)


def ray_runs(files, out, a):
    """One Ray run per size, each into a new empty folder."""
    times = {}
    for w in (1, 2):
        start, overhead, fit, n = run_ray(w, files, fresh_folder(out), a.chunk)
        assert n == a.faces, n
        times[w] = fit
        print(f"ray: {w} worker(s): start {start:.2f} s, per no-op task {1e3 * overhead:.3f} ms, "
              f"{a.faces} faces {fit:.2f} s ({1e3 * fit / a.faces:.2f} ms/face)", flush=True)
    print(f"ray: speed-up with 2 workers {times[1] / times[2]:.2f}x", flush=True)

if __name__ == "__main__":
    sys.exit(main())
