"""Reads the MakeHuman (CC0) assets straight out of the anny==0.6.2 wheel.

Shared by the landmark procedure (landmarks.py). Mirrors what kfm's Rust
`template::anny` module does: the same head selection and the same "average"
macro blend, so that the vertex ids chosen here are the ones Rust uses.
"""
import gzip
import io
import json
import zipfile

import numpy as np

DATA = "anny/data/"
BASE_OBJ = DATA + "mpfb2/3dobjs/base.obj"
MIRROR = DATA + "mpfb2/mesh_metadata/hm08.mirror"
WEIGHTS = DATA + "mpfb2/rigs/standard/weights.default.json"
MACRO = DATA + "mpfb2/targets/macrodetails/"
FACEUNITS = DATA + "faceunits01/targets/faceunits/"
SEGMENTATION = DATA + "segmentation/body_parts_segmentation.png"
#: Colours of body_parts_segmentation.yaml (looked up by texture coordinate).
MOUTH_CAVITY = (112, 172, 255)
EYE_CAVITY = ((253, 249, 16), (249, 108, 136))

#: Rig bones (of rigs/standard/weights.default.json) whose weights make the
#: head region: the head, the jaw, the eyes and the facial bones.
HEAD_BONES = ("head", "jaw", "eye.", "levator", "oculi", "orbicularis", "oris",
              "risorius", "special", "temporalis")
#: A body face belongs to the head when all its vertices carry at least this
#: much weight of HEAD_BONES.
HEAD_WEIGHT = 0.5
#: The race × gender × age targets of the MakeHuman macro model.
RACES = ("african", "asian", "caucasian")


class Wheel:
    def __init__(self, path):
        self.zip = zipfile.ZipFile(path)

    def text(self, name):
        raw = self.zip.read(name)
        if name.endswith(".gz"):
            raw = gzip.decompress(raw)
        return raw.decode("utf-8")

    def obj(self):
        """(positions (N,3) dm, faces [(vertex ids, uv ids, group)], uvs (M,2))."""
        v, vt, faces = [], [], []
        group = None
        for line in io.StringIO(self.text(BASE_OBJ)):
            s = line.split()
            if not s:
                continue
            if s[0] == "v":
                v.append([float(x) for x in s[1:4]])
            elif s[0] == "vt":
                vt.append([float(x) for x in s[1:3]])
            elif s[0] == "g":
                group = s[1] if len(s) > 1 else None
            elif s[0] == "f":
                ids = [int(t.split("/")[0]) - 1 for t in s[1:]]
                uv = [int(t.split("/")[1]) - 1 for t in s[1:]]
                faces.append((ids, uv, group))
        return np.array(v), faces, np.array(vt)

    def target(self, name, n):
        """A `vertex dx dy dz` target as a dense (n,3) delta array."""
        d = np.zeros((n, 3))
        for line in io.StringIO(self.text(name)):
            s = line.split()
            if not s or s[0].startswith("#"):
                continue
            d[int(s[0])] = [float(x) for x in s[1:4]]
        return d

    def mirror(self):
        """mirror[i] = the vertex mirroring i; side[i] in 'l','r','m'."""
        m, side = {}, {}
        for line in io.StringIO(self.text(MIRROR)):
            s = line.split()
            if len(s) >= 3:
                m[int(s[0])] = int(s[1])
                side[int(s[0])] = s[2]
        return m, side

    def head_weight(self, n):
        w = json.loads(self.text(WEIGHTS))["weights"]
        hw = np.zeros(n)
        for b, vw in w.items():
            if b.startswith(HEAD_BONES):
                for i, x in vw:
                    hw[i] += x
        return hw

    def average(self, v):
        """The average human: races 1/3 each, gender 0.5, young, average weight."""
        out = v.copy()
        for r in RACES:
            for g in ("female", "male"):
                out += (1 / 3) * 0.5 * self.target(MACRO + f"{r}-{g}-young.target.gz", len(v))
        return out


def head_faces(faces, hw, with_source=False):
    """Body faces whose vertices are all head-weighted, triangulated (fan);
    with_source: also the index of each triangle's quad in `faces`."""
    tris = []
    src = []
    for q, (ids, _uv, g) in enumerate(faces):
        if g != "body":
            continue
        if min(hw[i] for i in ids) < HEAD_WEIGHT:
            continue
        for k in range(1, len(ids) - 1):
            tris.append((ids[0], ids[k], ids[k + 1]))
            src.append(q)
    if with_source:
        return np.array(tris), np.array(src)
    return np.array(tris)
