#!/usr/bin/env python3
"""Contact sheet of the default model: identity 0 in its 20 expressions, and
identities 1-9 (plus one grin), with the 68 landmark vertices drawn.

Usage: KFM_ANNY_DUMP=DIR cargo test -p kfm-template dump_meshes -- --ignored
       python3 tools/anny/sheet.py DIR docs/default-expressions.png
"""
import os
import sys

import numpy as np
from PIL import Image, ImageDraw

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import render  # noqa: E402

SIZE = 240
HEAD = 0.27  # metres shown per tile height


def load(path):
    v, f = [], []
    for line in open(path):
        s = line.split()
        if s[0] == "v":
            v.append([float(x) for x in s[1:]])
        elif s[0] == "f":
            f.append([int(x) - 1 for x in s[1:]])
    return np.array(v), np.array(f)


def tile(folder, name, label, landmarks, yaw):
    v, f = load(os.path.join(folder, name + ".obj"))
    p = v @ render.rot_y(yaw).T
    sc = 0.85 * SIZE / HEAD
    pix = np.stack([SIZE / 2 + sc * p[:, 0], SIZE / 2 - sc * p[:, 1] + SIZE * 0.04, sc * p[:, 2]], 1)
    depth, tid = render.rasterize(pix, f, SIZE)
    im = Image.fromarray(render.shade(p, f, tid, np.tile(render.SKIN, (len(f), 1)), (0.3, 0.4, 1.0)))
    dr = ImageDraw.Draw(im)
    for k in landmarks:
        x, y = pix[k, :2]
        xi, yi = int(x), int(y)
        if 0 <= xi < SIZE and 0 <= yi < SIZE and pix[k, 2] >= depth[yi, xi] - 0.01 * sc:
            dr.ellipse([x - 1.5, y - 1.5, x + 1.5, y + 1.5], fill=(40, 220, 40))
    dr.text((6, 4), label, fill=(255, 255, 255))
    return np.asarray(im)


def main(folder, out):
    landmarks = [int(x) for x in open(os.path.join(folder, "lm.txt")).read().split()]
    names = open(os.path.join(folder, "names.txt")).read().split("\n")
    rows = []
    for r in range(4):
        rows.append(np.concatenate(
            [tile(folder, f"m0_{e}", f"{e}: {names[e]}", landmarks, 15) for e in range(5 * r, 5 * r + 5)], 1))
    ids = [(f"m{i}_0", f"identity {i}") for i in range(1, 10)] + [("m7_17", "identity 7: grin")]
    for r in range(2):
        rows.append(np.concatenate(
            [tile(folder, n, lab, landmarks, 0) for n, lab in ids[5 * r:5 * r + 5]], 1))
    Image.fromarray(np.concatenate(rows, 0)).save(out)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
