"""An eos morphable model built from kfm's default template, and eos's fit on it.

Shape model: PCA over the neutral meshes of the chosen identities (millimetres,
kfm's head frame: +x the subject's left, +y up, +z out of the face — the
same axes as the Surrey model eos ships for), all components with non-zero
variance. Expression model: the 19 non-neutral meshes of identity 0 as
blendshapes (deltas from its neutral). In this template the expression deltas
are the same for every identity (to 1e-6 relative), so the blendshapes are exact.
"""

import json
from pathlib import Path

import numpy as np
import eos

MM = 1000.0  # template metres -> eos millimetres


def build_model(V, triangles, identities):
    """(MorphableModel, number of shape components) from V[identity, expression, vertex, xyz] (metres)."""
    X = V[identities, 0].reshape(len(identities), -1).astype(np.float64) * MM
    mean = X.mean(axis=0)
    _, s, vt = np.linalg.svd(X - mean, full_matrices=False)
    keep = s > 1e-6 * s[0]
    basis = vt[keep].T  # orthonormal columns
    eigenvalues = s[keep] ** 2 / (len(identities) - 1)
    tri = [[int(a), int(b), int(c)] for a, b, c in triangles]
    shape = eos.morphablemodel.PcaModel(
        mean.astype(np.float32), basis.astype(np.float32), eigenvalues.astype(np.float32), tri)
    neutral0 = V[0, 0].astype(np.float64) * MM
    blendshapes = [
        eos.morphablemodel.Blendshape(f"e{e:02d}", ((V[0, e] * MM - neutral0).reshape(-1)).astype(np.float32))
        for e in range(1, V.shape[1])
    ]
    model = eos.morphablemodel.MorphableModel(shape, blendshapes, eos.morphablemodel.PcaModel())
    return model, int(keep.sum())


def write_mapper(path, landmark_vertices):
    """An eos landmark-mapping file: 1-based iBUG ids -> model vertex ids."""
    lines = ["[landmark_mappings] # iBUG (1-based) = kfm default template vertex"]
    lines += [f"{k + 1} = {int(v)}" for k, v in enumerate(landmark_vertices)]
    Path(path).write_text("\n".join(lines) + "\n")
    return eos.core.LandmarkMapper(str(path))


def write_contour_files(directory, triangles, landmark_vertices):
    """Edge topology (1-based, 0 = no face), iBUG contour landmarks, model contour.

    The model contour is the template's own jaw landmark vertices (iBUG 1-8 on
    the subject's right, 10-17 on the left): the smallest contour that exists
    for this mesh. eos picks, per contour landmark, the nearest projected
    contour vertex on the side turned away from the camera.
    """
    d = Path(directory)
    edges = {}
    for f, tri in enumerate(triangles):
        for a, b in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
            edges.setdefault((min(a, b), max(a, b)), []).append(f + 1)
    faces, verts = [], []
    for (a, b), fs in edges.items():
        fs = fs[:2] if len(fs) >= 2 else [0, fs[0]]
        faces.append([int(fs[0]), int(fs[1])])
        verts.append([int(a) + 1, int(b) + 1])
    topology = eos.morphablemodel.EdgeTopology(faces, verts)
    (d / "contour_landmarks.txt").write_text(
        "[contour_landmarks]\n"
        f"right = [ {', '.join(str(k) for k in range(1, 9))} ]\n"
        f"left = [ {', '.join(str(k) for k in range(10, 18))} ]\n")
    (d / "model_contours.json").write_text(json.dumps({"model_contour": {
        "right_contour": [int(landmark_vertices[k]) for k in range(0, 8)],
        "left_contour": [int(landmark_vertices[k]) for k in range(9, 17)],
    }}))
    contour_landmarks = eos.fitting.ContourLandmarks.load(str(d / "contour_landmarks.txt"))
    model_contour = eos.fitting.ModelContour.load(str(d / "model_contours.json"))
    return topology, contour_landmarks, model_contour


def quaternion_to_matrix(q):
    """Rotation matrix of a unit quaternion [x, y, z, w] (eos's order)."""
    x, y, z, w = (float(c) for c in q)
    n = np.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


class EosFitter:
    """eos's fit_shape_and_pose on the model, with or without contour fitting."""

    def __init__(self, model, mapper, landmark_vertices, contour=None, num_iterations=5,
                 lambda_identity=30.0, lambda_expressions=30.0):
        self.model, self.mapper, self.contour = model, mapper, contour
        self.landmark_vertices = np.asarray(landmark_vertices)
        self.kw = dict(num_iterations=num_iterations, lambda_identity=lambda_identity,
                       lambda_expressions=lambda_expressions)

    def fit(self, points, width, height):
        """dict: rotation (3x3, eos's model->camera, y up), fitted 68 pixels, yaw/pitch/roll."""
        lms = [eos.core.Landmark(str(k + 1), np.asarray(p, dtype=np.float32)) for k, p in enumerate(points)]
        if self.contour is None:
            mesh, rp, _, _ = eos.fitting.fit_shape_and_pose(
                self.model, lms, self.mapper, int(width), int(height), **self.kw)
        else:
            topology, cl, mc = self.contour
            mesh, rp, _, _ = eos.fitting.fit_shape_and_pose(
                self.model, lms, self.mapper, int(width), int(height), topology, cl, mc, **self.kw)
        camera = np.asarray(eos.fitting.get_3x4_affine_camera_matrix(rp, int(width), int(height)), dtype=np.float64)
        verts = np.asarray(mesh.vertices, dtype=np.float64)[self.landmark_vertices]
        fitted = (camera @ np.c_[verts, np.ones(len(verts))].T).T[:, :2]
        return {"rotation": quaternion_to_matrix(rp.get_rotation()), "fitted": fitted,
                "yaw_pitch_roll": [float(a) for a in rp.get_yaw_pitch_roll()]}
