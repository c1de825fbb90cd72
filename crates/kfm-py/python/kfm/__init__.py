"""kfm: a 3D face (identity, expression, head pose) from 68 facial landmarks.

>>> import kfm, numpy as np
>>> fitter = kfm.Fitter()                    # the default template, built once
>>> result = fitter.fit(points)              # (68, 2) pixels, or a MediaPipe mesh
>>> result.pose, result.model_to_camera      # degrees; 4×4
>>> result.vertices, result.faces            # numpy arrays
>>> result.write_glb("face.glb", "face.json")

``kfm.Tracker().track(frames)`` tracks video landmarks (one identity,
smooth curves, ``take.write_glb("take.glb")``); ``tracker.stream()`` does it
frame by frame. ``fitter.fit_many(faces)`` fits many faces on all cores with the GIL
released; ``kfm.distributed`` maps fits over landmark files on a Dask cluster.
"""

from ._kfm import (
    LANDMARK_COUNT,
    MEDIAPIPE_TO_IBUG,
    FitResult,
    Fitter,
    Stream,
    Take,
    Tracker,
    __version__,
    default_method,
    methods,
)

__all__ = [
    "LANDMARK_COUNT",
    "MEDIAPIPE_TO_IBUG",
    "FitResult",
    "Fitter",
    "Stream",
    "Take",
    "Tracker",
    "__version__",
    "default_method",
    "methods",
]
