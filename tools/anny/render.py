"""A small numpy z-buffer rasterizer with Lambert shading (orthographic).

Enough to show a face to a 68-point detector and to read back, per pixel,
which triangle is visible.
"""
import numpy as np

SKIN = np.array([0.87, 0.66, 0.55])
BACKFACE = np.array([0.08, 0.05, 0.05])


def rot_y(deg):
    t = np.radians(deg)
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rasterize(p, tris, size):
    """p: (N,3) pixel coords (x right, y down, z towards the viewer).

    Returns (depth (H,W), triangle id (H,W), -1 where empty)."""
    h = w = size
    depth = np.full((h, w), -np.inf)
    tid = np.full((h, w), -1, dtype=np.int64)
    for k, (a, b, c) in enumerate(tris):
        pa, pb, pc = p[a], p[b], p[c]
        x0 = int(max(np.floor(min(pa[0], pb[0], pc[0])), 0))
        x1 = int(min(np.ceil(max(pa[0], pb[0], pc[0])), w - 1))
        y0 = int(max(np.floor(min(pa[1], pb[1], pc[1])), 0))
        y1 = int(min(np.ceil(max(pa[1], pb[1], pc[1])), h - 1))
        if x1 < x0 or y1 < y0:
            continue
        xs, ys = np.meshgrid(np.arange(x0, x1 + 1) + 0.5, np.arange(y0, y1 + 1) + 0.5)
        d = (pb[0] - pa[0]) * (pc[1] - pa[1]) - (pc[0] - pa[0]) * (pb[1] - pa[1])
        if abs(d) < 1e-12:
            continue
        l1 = ((xs - pa[0]) * (pc[1] - pa[1]) - (pc[0] - pa[0]) * (ys - pa[1])) / d
        l2 = ((pb[0] - pa[0]) * (ys - pa[1]) - (xs - pa[0]) * (pb[1] - pa[1])) / d
        l0 = 1 - l1 - l2
        inside = (l0 >= -1e-9) & (l1 >= -1e-9) & (l2 >= -1e-9)
        z = l0 * pa[2] + l1 * pb[2] + l2 * pc[2]
        sub = depth[y0:y1 + 1, x0:x1 + 1]
        upd = inside & (z > sub)
        sub[upd] = z[upd]
        tid[y0:y1 + 1, x0:x1 + 1][upd] = k
    return depth, tid


def shade(p_world, tris, tid, colors, light, ambient=0.25, background=0.5):
    """Lambert shading of the visible triangles; per-triangle colours (T,3)."""
    a, b, c = p_world[tris[:, 0]], p_world[tris[:, 1]], p_world[tris[:, 2]]
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-12
    light = np.asarray(light, float)
    light /= np.linalg.norm(light)
    lam = np.clip(n @ light, 0, 1)
    facing = n[:, 2] > 0
    col = colors * (ambient + (1 - ambient) * lam)[:, None]
    col[~facing] = BACKFACE
    img = np.full(tid.shape + (3,), background)
    m = tid >= 0
    img[m] = col[tid[m]]
    return (np.clip(img, 0, 1) * 255).astype(np.uint8)
