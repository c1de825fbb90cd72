"""kfm.distributed on a local Dask cluster of 2 single-threaded worker processes."""

import hashlib
import json

import numpy as np
import pytest

import kfm.distributed as kd
from conftest import ASTRONAUT, in_ci, mesh_blake3, perturbed, validate_glb

try:
    from dask.distributed import Client, LocalCluster
except ImportError:  # pragma: no cover - CI installs dask
    assert not in_ci(), "CI is set but dask.distributed is not installed"
    pytest.skip("dask.distributed is not installed (pip install dask distributed)", allow_module_level=True)


@pytest.fixture(scope="module")
def client():
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


@pytest.fixture()
def faces(tmp_path, astronaut):
    """12 landmark files of one face, one file of two faces, one bad file."""
    src = tmp_path / "faces"
    src.mkdir()
    image = json.loads(ASTRONAUT.read_text())["image"]
    for i, f in enumerate(perturbed(astronaut, 12, seed=3)):
        (src / f"face{i:02d}.json").write_text(json.dumps({"landmarks": f.tolist(), "image": image}))
    (src / "pair.json").write_text(json.dumps([astronaut.tolist(), (astronaut + 10).tolist()]))
    (src / "broken.json").write_text("[[1, 2], [3, 4]]")
    return src


def snapshot(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.iterdir()}


def test_fit_files_on_two_workers(client, faces, tmp_path, fitter):
    before = snapshot(faces)
    out = tmp_path / "out"
    records = kd.fit_files([faces], out, client=client, chunk_size=2)
    assert snapshot(faces) == before  # inputs untouched
    errors = [r for r in records if "error" in r]
    assert [r["input"] for r in errors] == [str(faces / "broken.json")]
    assert "expected 68 points, found 2" in errors[0]["error"]
    done = [r for r in records if "error" not in r]
    assert len(done) == 12 + 2
    assert len({r["worker_pid"] for r in done}) == 2  # both workers fitted
    # In input order, one glb and one report per face, as a direct fit has them.
    assert [r["input"] for r in records] == sorted(r["input"] for r in records)
    names = sorted(p.name for p in out.iterdir())
    expected = sorted([f"face{i:02d}.{e}" for i in range(12) for e in ("glb", "json")] +
                      [f"pair_{i}.{e}" for i in range(2) for e in ("glb", "json")])
    assert names == expected
    for r in done:
        report = json.loads(open(r["report"]).read())
        direct = fitter.fit_file(r["input"])[r["face"]]
        assert report["identity_weights"] == direct.identity_weights.tolist()
        assert report["expression_weights"] == direct.expression_weights.tolist()
        assert report["input"] == r["input"]
        assert report["mesh_blake3"] == mesh_blake3(r["mesh"])
        # Where the face was, as `kfm fit` records it.
        assert report["source"] == {"format": "json", "normalised": False, "index": r["face"], "points_in_file": 68}
        assert r["yaw"] == direct.yaw
    validate_glb(out / "pair_1.glb")


def test_outputs_never_overwrite_inputs(client, faces, tmp_path):
    with pytest.raises(ValueError, match="holds the input"):
        kd.fit_files([faces], faces, client=client)
    twin = tmp_path / "twin"
    twin.mkdir()
    (twin / "face00.json").write_text((faces / "face00.json").read_text())
    with pytest.raises(ValueError, match="share the stem"):
        kd.fit_files([faces, twin / "face00.json"], tmp_path / "out", client=client)
    with pytest.raises(ValueError, match="no such"):
        kd.fit_files([tmp_path / "missing"], tmp_path / "out", client=client)
    assert not (tmp_path / "out").exists()


def test_chunks():
    assert kd.chunks(list("abcde"), 2) == [["a", "b"], ["c", "d"], ["e"]]
    assert kd.chunks([], 3) == []
    with pytest.raises(ValueError):
        kd.chunks(["a"], 0)


def test_fit_chunk_in_process_equals_fit_file(faces, tmp_path, fitter):
    out = tmp_path / "here"
    out.mkdir()
    recs = kd.fit_chunk([str(faces / "face03.json")], str(out))
    (r,) = recs
    direct = fitter.fit_file(faces / "face03.json")[0]
    assert (r["yaw"], r["pitch"], r["roll"]) == direct.pose
    assert np.isfinite(r["nme"])


#: Page faults per 1 MiB buffer made and freed 50 times, in a fresh Python
#: started with MALLOC_TRIM_THRESHOLD_ as Dask's nanny starts its workers;
#: before and after the worker's first Fitter.
FAULTS = """
import json, platform, resource, sys
import kfm.distributed as kd

def faults():
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(50):
        x = b"x" * (1 << 20)
        del x
    return (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / 50

frozen = faults()
kd._fitter("default", None)
print(json.dumps({"glibc": platform.libc_ver()[0] == "glibc", "frozen": frozen, "after": faults(),
                  "again": kd._unfreeze_mmap_threshold()}))
"""


@pytest.mark.parametrize("trim", ["65536", None])
def test_worker_malloc_keeps_freed_buffers(trim):
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}
    if trim is not None:
        env["MALLOC_TRIM_THRESHOLD_"] = trim
    out = subprocess.run([sys.executable, "-c", FAULTS], env=env, capture_output=True, text=True, check=True)
    r = json.loads(out.stdout)
    if not r["glibc"]:
        pytest.skip("not glibc")
    if trim is None:
        # glibc's dynamic threshold: the buffer is reused, nothing to change.
        assert r["frozen"] < 20 and r["after"] < 20 and not r["again"]
    else:
        # Frozen at 128 KiB every buffer is a fresh mapping (256 pages of 4 KiB);
        # with the threshold back the freed buffer is reused.
        assert r["frozen"] > 200
        assert r["after"] < 20
        assert r["again"]


def test_cluster_config_names_dask_settings():
    import dask

    # A misspelt key would be set and silently ignored.
    for key, value in kd.CLUSTER_CONFIG.items():
        default = dask.config.get(key)
        assert type(default) is type(value) or isinstance(value, str), (key, default, value)
    with dask.config.set(kd.CLUSTER_CONFIG):
        assert dask.config.get("distributed.worker.profile.enabled") is False
