"""What the Python API promises when things go wrong (docs/reliability.md):
outputs never replace an input or kfm's cache, bad arguments are
ValueErrors, missing files are FileNotFoundErrors, and Ctrl-C stops a batch."""

import os
import shutil
import signal
import threading
import time

import numpy as np
import pytest

import kfm
from conftest import ASTRONAUT, perturbed


def snapshot(folder):
    """Every file under ``folder`` with its bytes."""
    return {
        p: p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }


@pytest.fixture()
def own_cache(tmp_path):
    """A synthetic template prepared in a cache of this test's own."""
    cache = tmp_path / "cache"
    fitter = kfm.Fitter("synthetic:6x4:3", cache_dir=cache)
    return fitter, cache


def test_write_glb_never_replaces_its_input(fitter, tmp_path):
    face = tmp_path / "in.json"
    shutil.copy(ASTRONAUT, face)
    (r,) = fitter.fit_file(face)
    before = snapshot(tmp_path)
    for args in [(face,), (tmp_path / "in.glb", face), (face, tmp_path / "in2.json")]:
        with pytest.raises(ValueError, match="overwrite the input"):
            r.write_glb(*args)
    # Another name of the same file (a hard link; a bind mount is the same
    # device and inode too).
    os.link(face, tmp_path / "link.json")
    with pytest.raises(ValueError, match="overwrite the input"):
        r.write_glb(tmp_path / "a.glb", tmp_path / "link.json")
    # An `input` named by the caller is protected as well.
    other = tmp_path / "other.json"
    shutil.copy(ASTRONAUT, other)
    with pytest.raises(ValueError, match="overwrite the input"):
        r.write_glb(tmp_path / "b.glb", other, input=str(other))
    assert snapshot(tmp_path) == {**before, tmp_path / "link.json": before[face], other: other.read_bytes()}


def test_write_glb_never_writes_into_the_cache(own_cache, astronaut):
    fitter, cache = own_cache
    r = fitter.fit(astronaut)
    (prepared,) = (cache / "templates").glob("*.kfmt")
    before = snapshot(cache)
    for target in [prepared, cache / "templates" / "new.glb", cache / "wheels" / "x.glb"]:
        with pytest.raises(ValueError, match="cache"):
            r.write_glb(cache / "ok.glb", target)
        with pytest.raises(ValueError, match="cache"):
            r.write_glb(target)
    assert snapshot(cache) == before


def test_bad_numbers_are_value_errors(fitter, astronaut):
    for size in [(-1, 415), (415, -1), (2**40, 415), (415.5, 415), "415x415"]:
        with pytest.raises(ValueError, match="image_size"):
            fitter.fit(astronaut, image_size=size)
        with pytest.raises(ValueError, match="image_size"):
            fitter.fit_many([astronaut], image_size=size)
    for threads in [0, -1, -(2**70)]:
        with pytest.raises(ValueError, match="threads"):
            fitter.fit_many([astronaut], threads=threads)


def test_too_many_threads_are_clamped_with_a_warning(fitter, astronaut):
    with pytest.warns(RuntimeWarning, match="at most"):
        (r,) = fitter.fit_many([astronaut], threads=10**6)
    assert r is not None


def test_a_missing_file_is_file_not_found(fitter, tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.json"):
        fitter.fit_file(tmp_path / "nope.json")


def test_ctrl_c_stops_fit_many_before_the_batch_ends(fitter, astronaut):
    """SIGINT during a long batch raises KeyboardInterrupt while it runs
    (the batch is fitted in chunks, with Python's signal handlers run between
    them), not once every face is done."""
    faces = perturbed(astronaut, 2000, seed=11)
    start = time.monotonic()
    fitter.fit_many(faces)
    whole = time.monotonic() - start
    timer = threading.Timer(whole / 10, os.kill, (os.getpid(), signal.SIGINT))
    start = time.monotonic()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        fitter.fit_many(faces)
    stopped = time.monotonic() - start
    timer.join()
    assert stopped < whole / 2, f"stopped after {stopped:.2f} s of a {whole:.2f} s batch"
