"""Fit many landmark files on a Dask cluster and write a glb and a report per face.

>>> from dask.distributed import Client
>>> import kfm.distributed
>>> client = Client("tcp://scheduler:8786")          # or Client(LocalCluster(...))
>>> records = kfm.distributed.fit_files(["faces/"], "out/", client=client)

Every worker needs the ``kfm`` package installed (``pip install kfm``, the
same version) and, for the default template, the template cache or the
anny wheel (``KFM_CACHE_DIR`` / ``KFM_ANNY_WHEEL``); the inputs and
``out_dir`` must be paths every worker sees (a shared file system), as
with any Dask file job. The files are cut into chunks of ``chunk_size``;
a worker process builds its :class:`kfm.Fitter` once and fits its chunks
one face at a time on its own thread (run workers with one thread each and
as many processes as cores: ``dask worker --nthreads 1 --nworkers N``); kfm's
internal thread pool in a worker gets the worker's thread count
(``RAYON_NUM_THREADS``, unless already set). :data:`CLUSTER_CONFIG` turns
off what a Dask worker does on the side that costs a busy machine CPU (the
statistical profiler, fast ticks and monitors):

>>> import dask
>>> with dask.config.set(kfm.distributed.CLUSTER_CONFIG):
...     cluster = LocalCluster(n_workers=2, threads_per_worker=1)

Outputs are ``out_dir/<stem>.glb`` and ``out_dir/<stem>.json`` per face
(``<stem>_<n>`` for the faces of a file of several), each pair written as
one atomic transaction (never a partial file). A run never overwrites an
input: ``out_dir`` may not be a folder an input is in, and two inputs may
not share a stem. A file that cannot be fitted is a record with an
``error``, not a failed job.
"""

from __future__ import annotations

import ctypes
import os
import pathlib
import platform
from collections.abc import Iterable, Sequence
from typing import Any, Optional, Union

import kfm

StrPath = Union[str, "os.PathLike[str]"]

#: The extensions a folder is scanned for (the formats ``kfm fit`` reads).
EXTENSIONS = (".json", ".pts", ".csv", ".txt")

_FITTERS: dict[tuple[str, Optional[str]], kfm.Fitter] = {}

#: Dask settings for a cluster of kfm workers: a worker samples its task
#: thread's stack every 10 ms for the dashboard's profile, and every Dask
#: server (scheduler, nanny, worker) ticks its event loop every 20 ms and
#: polls memory every 100 ms and the system every 500 ms. Idle, that is
#: ~5% of a core per worker and as much again for its nanny and the
#: scheduler (measured on 2 cores, ``crates/kfm-py/bench/engines.py``),
#: taken from the workers when they use every core; these settings bring it
#: to ~1%. Use with ``dask.config.set`` around ``LocalCluster``, or as
#: environment variables of ``dask worker``/``dask scheduler``
#: (``DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False`` and so on). What is
#: lost: the dashboard's profile page, event-loop-blocked warnings under a
#: second, and the nanny notices a worker over its memory limit within 1 s
#: instead of 0.1 s (a kfm worker's memory is flat: a template and one face).
CLUSTER_CONFIG: dict[str, Any] = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
}

#: glibc's ``mallopt`` parameter: the size from which ``malloc`` maps memory.
_M_MMAP_THRESHOLD = -3
#: glibc's own upper bound of its dynamic mmap threshold on 64-bit (32 MiB).
_MMAP_THRESHOLD = 32 << 20
#: The glibc variables that freeze the mmap threshold at 128 KiB when set.
_FREEZING_VARIABLES = ("MALLOC_TRIM_THRESHOLD_", "MALLOC_TOP_PAD_", "MALLOC_MMAP_MAX_")


def _unfreeze_mmap_threshold() -> bool:
    """Gives ``malloc`` back the mmap threshold glibc would have chosen
    (32 MiB, its dynamic maximum) in a worker started with
    ``MALLOC_TRIM_THRESHOLD_`` set; returns whether it did.

    Dask's nanny starts every worker with ``MALLOC_TRIM_THRESHOLD_=65536``
    (``distributed.nanny.pre-spawn-environ``); setting any of
    :data:`_FREEZING_VARIABLES` also turns off glibc's dynamic mmap
    threshold, so every buffer over 128 KiB a fit makes (the mesh, the glb)
    is then a fresh ``mmap``, page-faulted in zeroed and unmapped again:
    ~800 page faults and +4.7 ms CPU a face (16.5–17.2 instead of
    11.7–12.0 ms, one process fitting 300 faces, most of the difference in
    the kernel), memory traffic both workers share. The trim threshold
    itself is kept (memory at the top of the heap still goes back to the
    system). Nothing is changed without glibc, without one of those
    variables, or when ``MALLOC_MMAP_THRESHOLD_`` is set."""
    if "MALLOC_MMAP_THRESHOLD_" in os.environ or not any(v in os.environ for v in _FREEZING_VARIABLES):
        return False
    if platform.libc_ver()[0] != "glibc":
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    return mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD) == 1


def _worker_threads() -> int:
    """The Dask worker's thread count (1 outside a worker)."""
    try:
        from distributed import get_worker

        return max(1, int(getattr(get_worker(), "nthreads", 1)))
    except (ImportError, ValueError):
        return 1


def _fitter(template: str, method: Optional[str]) -> kfm.Fitter:
    """One Fitter per (template, method) per worker process, built on first use.

    Before the first one, ``RAYON_NUM_THREADS`` is set to the worker's thread
    count unless it is set already: kfm's own parallel loops (the initial
    search, the mesh blends) would otherwise start a thread per core in every
    worker process and spin against the other workers (measured on 2 cores,
    ``crates/kfm-py/bench/engines.py``: 2000 faces on 2 single-threaded
    workers in 23.7–27.0 s instead of 31.0 s). The worker's ``malloc`` gets
    its mmap threshold back (:func:`_unfreeze_mmap_threshold`)."""
    if not _FITTERS:
        os.environ.setdefault("RAYON_NUM_THREADS", str(_worker_threads()))
        _unfreeze_mmap_threshold()
    key = (template, method)
    f = _FITTERS.get(key)
    if f is None:
        f = _FITTERS[key] = kfm.Fitter(template, method)
    return f


def plan(inputs: Iterable[StrPath], out_dir: StrPath) -> list[str]:
    """The landmark files of ``inputs`` (files, and folders scanned for
    :data:`EXTENSIONS`, not recursively), sorted, checked against ``out_dir``.

    Raises ``ValueError`` when ``out_dir`` is a folder holding an input (it
    could overwrite it), when two inputs share a stem (one would overwrite
    the other's outputs) or when an input does not exist.
    """
    files: list[pathlib.Path] = []
    for item in inputs:
        p = pathlib.Path(item)
        if p.is_dir():
            files.extend(sorted(q for q in p.iterdir() if q.is_file() and q.suffix.lower() in EXTENSIONS))
        elif p.is_file():
            files.append(p)
        else:
            raise ValueError(f"{p}: no such landmark file or folder")
    out = pathlib.Path(out_dir).resolve()
    stems: dict[str, pathlib.Path] = {}
    for f in files:
        if f.resolve().parent == out:
            raise ValueError(f"{out_dir}: the output folder holds the input {f}; choose another --out-dir")
        other = stems.setdefault(f.stem, f)
        if other != f:
            raise ValueError(f"{other} and {f} share the stem {f.stem!r}: their outputs would collide")
    return [str(f) for f in sorted(files)]


def fit_chunk(
    paths: Sequence[str],
    out_dir: str,
    template: str = "default",
    method: Optional[str] = None,
    sync: bool = False,
) -> list[dict[str, Any]]:
    """Fits every face of ``paths`` and writes its glb and report into
    ``out_dir``; the task each worker runs. Returns one record per face
    (``input``, ``face``, ``mesh``, ``report``, ``yaw``, ``pitch``,
    ``roll``, ``nme``, ``kendall_error``, ``worker_pid``) or per failed
    file (``input``, ``error``)."""
    fitter = _fitter(template, method)
    out = pathlib.Path(out_dir)
    records: list[dict[str, Any]] = []
    for path in paths:
        try:
            results = fitter.fit_file(path)
            for r in results:
                mesh, report = out / f"{r.output_stem}.glb", out / f"{r.output_stem}.json"
                r.write_glb(mesh, report, sync=sync)
                records.append(
                    {
                        "input": path,
                        "face": r.face_index,
                        "mesh": str(mesh),
                        "report": str(report),
                        "yaw": r.yaw,
                        "pitch": r.pitch,
                        "roll": r.roll,
                        "nme": r.nme,
                        "kendall_error": r.kendall_error,
                        "worker_pid": os.getpid(),
                    }
                )
        except (ValueError, OSError) as e:
            records.append({"input": path, "error": str(e)})
    return records


def chunks(items: Sequence[str], size: int) -> list[list[str]]:
    """``items`` cut into lists of at most ``size``."""
    if size < 1:
        raise ValueError("chunk_size must be at least 1")
    return [list(items[i : i + size]) for i in range(0, len(items), size)]


def fit_files(
    inputs: Iterable[StrPath],
    out_dir: StrPath,
    *,
    client: Any,
    template: str = "default",
    method: Optional[str] = None,
    chunk_size: int = 50,
    sync: bool = False,
) -> list[dict[str, Any]]:
    """Fits every landmark file of ``inputs`` on the Dask ``client``'s
    workers and writes the outputs into ``out_dir`` (created if missing);
    returns the records of :func:`fit_chunk` in input order.

    ``sync=True`` fsyncs every file before its rename (durable against power
    loss, ~10 ms a file); the default only guarantees that no file is ever
    partial.
    """
    files = plan(inputs, out_dir)
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    # The same check once the folder exists (a symlinked out_dir resolves now).
    plan(files, out)
    futures = client.map(
        fit_chunk,
        chunks(files, chunk_size),
        out_dir=str(out),
        template=template,
        method=method,
        sync=sync,
        pure=False,
    )
    records: list[dict[str, Any]] = []
    for part in client.gather(futures):
        records.extend(part)
    return records
