"""Export kfm's default template to numpy arrays (and an OBJ folder) through the kfm CLI.

Every mesh V[i, e] (identity i, expression e) is written by
`kfm template export --identity i --expression e --out x.glb --report x.json`;
the glb's first primitive gives POSITION (head frame, metres, +y up, +z out of
the face) and the triangle indices, the report the 68 landmark vertex indices.
Arrays are cached as .npy under the cache directory so later runs are instant.
"""

import json
import struct
import subprocess
import tempfile
from pathlib import Path

import numpy as np

_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
_DTYPES = {5126: "<f4", 5125: "<u4", 5123: "<u2", 5121: "u1"}


def read_glb(path):
    """(positions (n, 3) float32, triangles (m, 3) int64) of the first primitive of a glb."""
    data = Path(path).read_bytes()
    magic, _version, _length = struct.unpack_from("<III", data, 0)
    if magic != 0x46546C67:
        raise ValueError(f"{path}: not a glb file")
    offset, doc, binary = 12, None, None
    while offset < len(data):
        chunk_len, chunk_type = struct.unpack_from("<II", data, offset)
        body = data[offset + 8 : offset + 8 + chunk_len]
        if chunk_type == 0x4E4F534A:
            doc = json.loads(body)
        elif chunk_type == 0x004E4942:
            binary = body
        offset += 8 + chunk_len
    if doc is None or binary is None:
        raise ValueError(f"{path}: glb lacks a JSON or BIN chunk")

    def accessor(k):
        acc = doc["accessors"][k]
        view = doc["bufferViews"][acc["bufferView"]]
        n = acc["count"] * _COMPONENTS[acc["type"]]
        start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        arr = np.frombuffer(binary, dtype=_DTYPES[acc["componentType"]], count=n, offset=start)
        return arr.reshape(acc["count"], _COMPONENTS[acc["type"]])

    prim = doc["meshes"][0]["primitives"][0]
    positions = accessor(prim["attributes"]["POSITION"]).astype(np.float32)
    triangles = accessor(prim["indices"]).reshape(-1, 3).astype(np.int64)
    return positions, triangles


def export_mesh(kfm, identity, expression, workdir):
    """One template mesh: (positions, triangles, landmark vertex indices)."""
    glb = Path(workdir) / f"m{identity}_{expression}.glb"
    report = Path(workdir) / f"m{identity}_{expression}.json"
    subprocess.run(
        [str(kfm), "template", "export", "--identity", str(identity),
         "--expression", str(expression), "--out", str(glb), "--report", str(report)],
        check=True, capture_output=True,
    )
    positions, triangles = read_glb(glb)
    landmarks = np.array(json.loads(report.read_text())["landmark_vertices"], dtype=np.int64)
    glb.unlink()
    report.unlink()
    return positions, triangles, landmarks


def load_default_template(kfm, cache_dir):
    """The whole default template from the cache, exporting it first if needed.

    Returns a dict: `V` (identities, expressions, vertices, 3) float32 metres,
    `triangles` (m, 3), `landmarks` (68,), `export_seconds` (wall time of the
    export, 0 when cached).
    """
    import time

    cache = Path(cache_dir)
    cache.mkdir(parents=True, exist_ok=True)
    files = {k: cache / f"{k}.npy" for k in ("V", "triangles", "landmarks")}
    if all(f.exists() for f in files.values()):
        out = {k: np.load(f) for k, f in files.items()}
        out["export_seconds"] = 0.0
        return out
    info = subprocess.run([str(kfm), "template", "info", "--json"], check=True,
                          capture_output=True, text=True).stdout
    meta = json.loads(info)
    n_id = int(meta["identities"])
    n_ex = int(meta["expressions"])
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as work:
        p0, triangles, landmarks = export_mesh(kfm, 0, 0, work)
        V = np.empty((n_id, n_ex, p0.shape[0], 3), dtype=np.float32)
        for i in range(n_id):
            for e in range(n_ex):
                V[i, e] = p0 if (i, e) == (0, 0) else export_mesh(kfm, i, e, work)[0]
    seconds = time.perf_counter() - start
    np.save(files["V"], V)
    np.save(files["triangles"], triangles)
    np.save(files["landmarks"], landmarks)
    return {"V": V, "triangles": triangles, "landmarks": landmarks, "export_seconds": seconds}


def write_obj_folder(root, V, triangles, landmarks, identities):
    """An OBJ-folder template `root/idNNN/{neutral,eNN}.obj` + `landmarks.json` for kfm `--template`."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    faces = "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in triangles)
    for i in identities:
        d = root / f"id{i:03d}"
        d.mkdir(exist_ok=True)
        for e in range(V.shape[1]):
            name = "neutral" if e == 0 else f"e{e:02d}"
            verts = "".join(f"v {x:.7g} {y:.7g} {z:.7g}\n" for x, y, z in V[i, e])
            (d / f"{name}.obj").write_text(verts + faces)
    (root / "landmarks.json").write_text(json.dumps([int(k) for k in landmarks]))
    return root
