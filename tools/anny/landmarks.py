#!/usr/bin/env python3
"""The 68 iBUG landmark vertices of kfm's default template (the anny==0.6.2 head).

Rerun:  python3 -m pip install numpy pillow dlib-bin face-recognition-models
        python3 -m pip download --no-deps anny==0.6.2 -d /tmp/w
        python3 tools/anny/landmarks.py /tmp/w/anny-0.6.2-py3-none-any.whl

Procedure (written to crates/template/data/anny_landmarks.json, picture in
docs/default-landmarks.png):
 1. The average head (races 1/3, gender 0.5, young, average weight; the head
    region kfm keeps) is rendered orthographically, frontally and at yaws of
    ±10° and ±20°, with Lambert shading in a skin colour (the eyeballs are drawn
    for the detector only: they are helper geometry kfm drops).
 2. dlib's 68-point shape predictor runs on each render, in the box of dlib's
    HOG face detector (or, when that finds nothing, a box derived from the
    frontal head silhouette).
 3. Each predicted point is back-projected to the nearest visible head vertex
    (z-buffer).
 4. Consensus: the jaw outline 0–16 comes from the frontal view alone (it is
    the frontal silhouette), each point snapped to the nearest vertex of the
    face's frontal contour generator; every other landmark is the medoid, in
    3D, of its vertices over all views. The inner-lip points 61–63, 65–67 come
    from extra renders with the mouth opened by the jawOpen face unit (on the
    closed mouth both lips meet in one crease).
 5. Symmetrise with the mesh's mirror map: a left/right pair becomes
    (v, mirror(v)) with v the vertex nearest to the mean of one side's point
    and the other side's reflected point; a midline landmark becomes the
    midline vertex nearest to its point.
 6. Hand corrections (HAND below), each with its reason.
"""
import json
import os
import sys

import numpy as np
from PIL import Image, ImageDraw

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import anny_data  # noqa: E402
import render  # noqa: E402

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
OUT_JSON = os.path.join(ROOT, "crates/template/data/anny_landmarks.json")
OUT_PNG = os.path.join(ROOT, "docs/default-landmarks.png")
WORK = os.environ.get("KFM_LANDMARK_WORK", "/tmp/kfm-anny-landmarks")
VERSION = 1
SIZE = 512
YAWS = (0, -10, 10, -20, 20)
#: The inner-lip points 61-63 and 65-67 come from renders with the mouth
#: opened by the jawOpen face unit at this weight, at these yaws: on the
#: closed mouth, upper and lower inner lip meet in one crease and the
#: detector's points there back-project onto the same vertices.
INNER_LIP = (61, 62, 63, 65, 66, 67)
OPEN_WEIGHT = 0.4
OPEN_YAWS = (0, -10, 10)

#: iBUG 68 left/right pairs (0-based) and midline points.
PAIRS = [(i, 16 - i) for i in range(8)] + [(17 + i, 26 - i) for i in range(5)] + [
    (31, 35), (32, 34), (36, 45), (37, 44), (38, 43), (39, 42), (40, 47), (41, 46),
    (48, 54), (49, 53), (50, 52), (59, 55), (58, 56), (60, 64), (61, 63), (67, 65)]
MIDLINE = [8, 27, 28, 29, 30, 33, 51, 57, 62, 66]

#: Jaw outline: each of 0-16 snaps to the nearest (in the frontal image)
#: vertex on the frontal contour generator of the face: visible, normal
#: nearly perpendicular to the view (|n_z| <= CONTOUR_NZ), and in front of the
#: ears (z >= CONTOUR_MIN_Z dm, relative to the head's bounding-box centre).
CONTOUR_NZ = 0.35
CONTOUR_MIN_Z = 0.3

#: Hand corrections: landmark -> (original base.obj vertex, reason). Applied
#: after symmetrisation (a pair's partner is set to the mirror vertex).
HAND = {}


def scene(wheel):
    v, faces, uv = wheel.obj()
    hw = wheel.head_weight(len(v))
    tris, src = anny_data.head_faces(faces, hw, with_source=True)
    avg = wheel.average(v)
    # per-triangle body part from the segmentation image, looked up at the
    # quad's mean texture coordinate (as anny's face_segmentation.py does)
    import io
    seg = np.asarray(Image.open(io.BytesIO(wheel.zip.read(anny_data.SEGMENTATION))).convert("RGB"))
    part = []
    for q in src:
        u, w = uv[faces[q][1]].mean(0)
        x = min(int(round(u * seg.shape[1])), seg.shape[1] - 1)
        y = min(int(round((1 - w) * seg.shape[0])), seg.shape[0] - 1)
        part.append(tuple(int(c) for c in seg[y, x]))
    eye = []
    for ids, _u, g in faces:
        if g in ("helper-l-eye", "helper-r-eye"):
            eye += [(ids[0], ids[1], ids[2]), (ids[0], ids[2], ids[3])]
    return avg, tris, np.array(eye), part


MOUTH = np.array([0.25, 0.06, 0.06])


def colours(avg, tris, eye, parts):
    """Skin, a dark mouth cavity, and eyeballs with a dark iris."""
    col = np.tile(render.SKIN, (len(tris), 1))
    for k, p in enumerate(parts):
        if p == anny_data.MOUTH_CAVITY:
            col[k] = MOUTH
    ecol = []
    for t in eye:
        # iris/pupil where the eyeball faces forward, sclera elsewhere
        side = "l" if avg[t, 0].mean() > 0 else "r"
        g = "helper-l-eye" if side == "l" else "helper-r-eye"
        ecol.append(g)
    ecol = np.array(ecol)
    out = np.ones((len(eye), 3)) * 0.92
    for g in ("helper-l-eye", "helper-r-eye"):
        m = ecol == g
        pts = avg[np.unique(eye[m])]
        centre = pts.mean(0)
        cen = avg[eye[m]].mean(1) - centre
        cen /= np.linalg.norm(cen, axis=1, keepdims=True)
        out[np.where(m)[0][cen[:, 2] > 0.93]] = [0.25, 0.15, 0.08]
        out[np.where(m)[0][cen[:, 2] > 0.98]] = [0.03, 0.03, 0.03]
    return col, out


def view(avg, tris, eye, col, ecol, yaw, light):
    """Renders at `yaw` degrees; returns image, pixel coords of all vertices,
    and the visible head vertices."""
    head = np.unique(tris)
    centre = (avg[head].min(0) + avg[head].max(0)) / 2
    p = (avg - centre) @ render.rot_y(yaw).T
    scale = 0.8 * SIZE / (avg[head, 1].max() - avg[head, 1].min())
    pix = np.stack([SIZE / 2 + scale * p[:, 0], SIZE / 2 - scale * p[:, 1], scale * p[:, 2]], 1)
    alltris = np.concatenate([tris, eye])
    depth, tid = render.rasterize(pix, alltris, SIZE)
    img = render.shade(p, alltris, tid, np.concatenate([col, ecol]), light)
    # visible head vertices: their depth matches the z-buffer at their pixel
    xi = np.clip(pix[head, 0].astype(int), 0, SIZE - 1)
    yi = np.clip(pix[head, 1].astype(int), 0, SIZE - 1)
    vis = head[pix[head, 2] >= depth[yi, xi] - 0.01 * scale]
    return img, pix, vis, scale


def detect(img, detector, predictor, fallback):
    dets = detector(img, 1)
    box = max(dets, key=lambda r: r.area()) if len(dets) else fallback
    shape = predictor(img, box)
    pts = np.array([[shape.part(i).x, shape.part(i).y] for i in range(68)], float)
    return pts, box, len(dets) > 0


def main(wheel_path):
    import dlib
    import face_recognition_models

    os.makedirs(WORK, exist_ok=True)
    wheel = anny_data.Wheel(wheel_path)
    avg, tris, eye, parts = scene(wheel)
    col, ecol = colours(avg, tris, eye, parts)
    mirror, side = wheel.mirror()
    detector = dlib.get_frontal_face_detector()
    predictor = dlib.shape_predictor(face_recognition_models.pose_predictor_model_location())
    light = (0.3, 0.4, 1.0)

    opened = avg + OPEN_WEIGHT * wheel.target(anny_data.FACEUNITS + "jawOpen.target", len(avg))
    per_view = {}
    fallback = None
    for yaw in YAWS + tuple(f"open{y:+d}" for y in OPEN_YAWS):
        mesh = opened if isinstance(yaw, str) else avg
        deg = int(yaw[4:]) if isinstance(yaw, str) else yaw
        img, pix, vis, scale = view(mesh, tris, eye, col, ecol, deg, light)
        if fallback is None:
            # the frontal face box: ear-less face width, brows to chin
            fallback = dlib.rectangle(int(SIZE * 0.3), int(SIZE * 0.3), int(SIZE * 0.7), int(SIZE * 0.75))
        pts, box, found = detect(img, detector, predictor, fallback)
        tag = yaw if isinstance(yaw, str) else f"{yaw:+d}"
        Image.fromarray(img).save(os.path.join(WORK, f"view{tag}.png"))
        # back-project: nearest visible vertex in the image
        d = np.linalg.norm(pix[vis, None, :2] - pts[None], axis=2)
        per_view[yaw] = vis[d.argmin(0)]
        print(f"yaw {tag}: detector {'found' if found else 'fallback box'} {box}, "
              f"mean back-projection distance {d.min(0).mean():.2f} px", file=sys.stderr)
        dbg = Image.fromarray(img)
        dr = ImageDraw.Draw(dbg)
        for i, (x, y) in enumerate(pts):
            dr.ellipse([x - 2, y - 2, x + 2, y + 2], fill=(0, 255, 0))
        dr.rectangle([box.left(), box.top(), box.right(), box.bottom()], outline=(255, 0, 0))
        dbg.save(os.path.join(WORK, f"dlib{tag}.png"))

    # consensus
    chosen = np.zeros(68, dtype=np.int64)
    for i in range(68):
        if i <= 16:
            chosen[i] = per_view[0][i]
            continue
        views = [f"open{y:+d}" for y in OPEN_YAWS] if i in INNER_LIP else YAWS
        cand = np.array([per_view[y][i] for y in views])
        d = np.linalg.norm(avg[cand, None] - avg[None, cand], axis=2).sum(1)
        chosen[i] = cand[d.argmin()]
    head = np.unique(tris)
    # jaw outline on the frontal contour generator
    normals = np.zeros_like(avg)
    fn = np.cross(avg[tris[:, 1]] - avg[tris[:, 0]], avg[tris[:, 2]] - avg[tris[:, 0]])
    for k in range(3):
        np.add.at(normals, tris[:, k], fn)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True) + 1e-12
    _img, pix0, vis0, _s = view(avg, tris, eye, col, ecol, 0, light)
    centre_z = (avg[head, 2].min() + avg[head, 2].max()) / 2
    contour = vis0[(np.abs(normals[vis0, 2]) <= CONTOUR_NZ) & (avg[vis0, 2] - centre_z >= CONTOUR_MIN_Z)]
    for i in range(17):
        d = np.linalg.norm(pix0[contour, :2] - pix0[chosen[i], :2], axis=1)
        chosen[i] = contour[d.argmin()]
    raw = chosen.copy()

    # symmetrise (inner-lip points on the opened mesh they were detected on)
    flip = np.array([-1.0, 1.0, 1.0])
    at = lambda i: opened if i in INNER_LIP else avg  # noqa: E731
    rights = head[[side[h] == "r" for h in head]]
    for i, j in PAIRS:
        # i is on the subject's right (x < 0)
        m = at(i)
        target = (m[chosen[i]] + m[chosen[j]] * flip) / 2
        v = rights[np.linalg.norm(m[rights] - target, axis=1).argmin()]
        chosen[i], chosen[j] = v, mirror[v]
    mids = head[[side[h] == "m" for h in head]]
    for i in MIDLINE:
        m = at(i)
        chosen[i] = mids[np.linalg.norm(m[mids] - m[chosen[i]], axis=1).argmin()]
    for i, (v, _why) in HAND.items():
        chosen[i] = v
        for a, b in PAIRS:
            if a == i:
                chosen[b] = mirror[v]
            if b == i:
                chosen[a] = mirror[v]

    # checks against the mirror map
    jaw = np.linalg.norm(avg[chosen[0]] - avg[chosen[16]])
    pair_err = max(np.linalg.norm(avg[chosen[i]] * flip - avg[chosen[j]]) for i, j in PAIRS) / jaw
    mid_err = max(abs(avg[chosen[i], 0]) for i in MIDLINE) / jaw
    moved = [i for i in range(68) if raw[i] != chosen[i]]
    print("after the jaw refinement (before symmetrisation):", list(raw), file=sys.stderr)
    print(f"jaw width {jaw:.3f} dm; max pair error {pair_err:.4f}, max midline {mid_err:.4f}; "
          f"symmetrisation moved {len(moved)} landmarks", file=sys.stderr)

    doc = {
        "version": VERSION,
        "mesh": "MakeHuman hm08 base.obj from anny==0.6.2 (0-based vertex ids of the original numbering)",
        "procedure": "tools/anny/landmarks.py: average head rendered at yaw 0, ±10°, ±20° (inner lips: "
                     "mouth opened by jawOpen 0.4, yaw 0, ±10°); dlib 68-point predictor; nearest visible vertex; "
                     "jaw 0-16 from the frontal view snapped to the frontal contour generator, others the 3D "
                     "medoid over views; symmetrised with "
                     "hm08.mirror; hand corrections listed in the script",
        "hand_corrections": {str(k): v[1] for k, v in HAND.items()},
        "vertices": [int(x) for x in chosen],
    }
    os.makedirs(os.path.dirname(OUT_JSON), exist_ok=True)
    with open(OUT_JSON, "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")
    picture(avg, tris, eye, col, ecol, chosen, light)


def picture(avg, tris, eye, col, ecol, chosen, light):
    big = 2
    img, pix, _vis, _s = view(avg, tris, eye, col, ecol, 0, light)
    im = Image.fromarray(img).resize((SIZE * big, SIZE * big), Image.LANCZOS)
    dr = ImageDraw.Draw(im)
    for i, v in enumerate(chosen):
        x, y = pix[v, 0] * big, pix[v, 1] * big
        c = (255, 40, 40) if i <= 16 else (40, 220, 40) if i >= 48 else (40, 120, 255)
        dr.ellipse([x - 4, y - 4, x + 4, y + 4], fill=c)
        dr.text((x + 5, y - 12), str(i), fill=(255, 255, 255))
    os.makedirs(os.path.dirname(OUT_PNG), exist_ok=True)
    im.save(OUT_PNG)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
