"""kfm: a 3D face (identity, expression, head pose) from 68 facial landmarks.

>>> import kfm, numpy as np
>>> fitter = kfm.Fitter()                    # the default template, built once
>>> result = fitter.fit(points)              # (68, 2) pixels, or a MediaPipe mesh
>>> result.pose, result.model_to_camera      # degrees; 4×4
>>> result.vertices, result.faces            # numpy arrays
>>> result.write_glb("face.glb", "face.json")

``kfm.fit_photo("photo.jpg")`` detects the faces of a photo and fits them
(the ``detect`` extra: ``pip install 'kfm[detect]'``); each result's
``write_glb(path, report, preview=png)`` textures the glb from the photo.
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
from .detection import DetectedFace, detect, fit_photo

__all__ = [
    "DetectedFace",
    "LANDMARK_COUNT",
    "MEDIAPIPE_TO_IBUG",
    "FitResult",
    "Fitter",
    "Stream",
    "Take",
    "Tracker",
    "__version__",
    "default_method",
    "detect",
    "fit_photo",
    "methods",
]
