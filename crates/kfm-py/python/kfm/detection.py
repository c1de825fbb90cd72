"""The 68 iBUG landmarks of the faces in a photo, and fits of them.

Needs the ``detect`` extra (``pip install 'kfm[detect]'``): dlib's frontal
face detector (HOG) and its 68-point shape predictor, the model file that the
``face-recognition-models`` package ships. dlib is imported on first use, so
``import kfm`` works without it.

>>> import kfm
>>> for i, fit in enumerate(kfm.fit_photo("photo.jpg")):   # one FitResult per face
...     fit.write_glb(f"face_{i}.glb", f"face_{i}.json", preview=f"face_{i}.png")
"""

from __future__ import annotations

import os
import threading
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, List, Optional, Tuple, Union

import numpy as np

if TYPE_CHECKING:
    from ._kfm import FitResult, Fitter

__all__ = ["DEFAULT_THRESHOLD", "DetectedFace", "detect", "fit_photo"]

_INSTALL_HINT = (
    "kfm.detect and kfm.fit_photo need dlib and its 68-point model: "
    "pip install 'kfm[detect]' (dlib-bin and face-recognition-models)"
)


@dataclass(frozen=True, eq=False)
class DetectedFace:
    """One face found in a photo.

    ``points`` is the (68, 2) float64 array of the iBUG landmarks in pixels of
    the photo (0-based, (0, 0) the centre of the top-left pixel, x right,
    y down: what ``Fitter.fit`` takes). ``box`` is the detector's rectangle
    ``(left, top, right, bottom)`` in pixels, ``score`` its confidence (dlib's
    HOG detector score: higher is surer, about 0 at its threshold).
    """

    points: np.ndarray
    box: Tuple[int, int, int, int]
    score: float


_lock = threading.Lock()
_models: Optional[Tuple[Any, Any, Any]] = None


def _dlib() -> Tuple[Any, Any, Any]:
    """``(dlib, detector, predictor)``, loaded once (the predictor file is ~100 MB)."""
    global _models
    with _lock:
        if _models is None:
            try:
                import dlib
            except ImportError as e:
                raise ImportError(f"{_INSTALL_HINT} ({e})") from e
            detector = dlib.get_frontal_face_detector()
            predictor = dlib.shape_predictor(_predictor_path())
            _models = (dlib, detector, predictor)
        return _models


def _predictor_path() -> str:
    """The 68-point model file of ``face-recognition-models``."""
    import importlib.util

    try:
        import face_recognition_models

        return face_recognition_models.pose_predictor_model_location()
    except ImportError as e:
        # The package finds its files with pkg_resources, which a Python
        # without setuptools (a 3.12+ venv) lacks: the file is found beside
        # the package instead.
        spec = importlib.util.find_spec("face_recognition_models")
        if spec is None or not spec.submodule_search_locations:
            raise ImportError(f"{_INSTALL_HINT} ({e})") from e
        for folder in spec.submodule_search_locations:
            path = os.path.join(folder, "models", "shape_predictor_68_face_landmarks.dat")
            if os.path.isfile(path):
                return path
        raise ImportError(
            f"{_INSTALL_HINT} (face_recognition_models has no models/shape_predictor_68_face_landmarks.dat)"
        ) from e


def _image(image: Union[str, "os.PathLike[str]", np.ndarray]) -> np.ndarray:
    """An H×W×3 uint8 C-contiguous array of ``image`` (a path or an array)."""
    if isinstance(image, (str, os.PathLike)):
        dlib = _dlib()[0]
        path = os.fspath(image)
        if not os.path.exists(path):
            raise FileNotFoundError(f"{path}: no such photo")
        try:
            return dlib.load_rgb_image(path)
        except RuntimeError as e:
            raise ValueError(f"{path}: cannot read the photo: {e}") from e
    array = np.asarray(image)
    if array.ndim != 3 or array.shape[2] != 3 or array.dtype != np.uint8:
        raise ValueError(
            "image must be a path or an H×W×3 uint8 RGB array, "
            f"not an array of shape {array.shape} and dtype {array.dtype}"
        )
    if array.shape[0] == 0 or array.shape[1] == 0:
        raise ValueError(f"image is empty (shape {array.shape})")
    return np.ascontiguousarray(array)


DEFAULT_THRESHOLD = 0.5
"""The detector score a face must exceed by default. dlib's own default, 0,
also keeps faint non-faces: on examples/astronaut.png two patches of the
suit score 0.01 and 0.006 beside the face's 1.46."""


def detect(
    image: Union[str, "os.PathLike[str]", np.ndarray],
    *,
    upsample: int = 1,
    threshold: float = DEFAULT_THRESHOLD,
) -> List[DetectedFace]:
    """The faces in ``image``, most confident first, each a :class:`DetectedFace`.

    ``image`` is a path to a photo (PNG or JPEG) or an H×W×3 uint8 RGB array.
    ``upsample`` doubles the image that many times before detecting, to find
    smaller faces (at 1, dlib's default, faces of about 40 pixels and more;
    each step costs about four times the time). ``threshold`` is the score a
    detection must exceed (:data:`DEFAULT_THRESHOLD`; lower finds more
    faces, and more that are none). No face: an empty list.
    """
    return _detect(_image(image), upsample, threshold)


def _detect(pixels: np.ndarray, upsample: int, threshold: float) -> List[DetectedFace]:
    if isinstance(upsample, bool) or not isinstance(upsample, int) or upsample < 0:
        raise ValueError(f"upsample must be a whole number of at least 0, not {upsample!r}")
    if isinstance(threshold, bool) or not isinstance(threshold, (int, float)) or not np.isfinite(threshold):
        raise ValueError(f"threshold must be a finite number, not {threshold!r}")
    _, detector, predictor = _dlib()
    rects, scores, _ = detector.run(pixels, upsample, float(threshold))
    faces = []
    for rect, score in sorted(zip(rects, scores), key=lambda rs: -rs[1]):
        shape = predictor(pixels, rect)
        points = np.array([[p.x, p.y] for p in shape.parts()], dtype=np.float64)
        box = (int(rect.left()), int(rect.top()), int(rect.right()), int(rect.bottom()))
        faces.append(DetectedFace(points=points, box=box, score=float(score)))
    return faces


def fit_photo(
    photo: Union[str, "os.PathLike[str]"],
    fitter: Optional["Fitter"] = None,
    *,
    upsample: int = 1,
    threshold: float = DEFAULT_THRESHOLD,
) -> List["FitResult"]:
    """Detects the faces in the photo at ``photo`` (PNG or JPEG) as
    :func:`detect` does and fits each with the photo's size, most confident
    first.

    Each :class:`~kfm.FitResult` remembers the photo (``result.photo``), so
    ``result.write_glb(path, report, preview=png)`` textures the glb from it
    and draws the preview over it, as ``kfm fit --image``. ``fitter`` is a
    :class:`~kfm.Fitter` (default: ``kfm.Fitter()``, the default template
    and method, built on first use). No face: an empty list. A face that
    cannot be fitted raises ``ValueError`` naming the photo and the face.
    """
    from ._kfm import Fitter

    pixels = _image(photo)
    faces = _detect(pixels, upsample, threshold)
    if not faces:
        return []
    height, width = pixels.shape[:2]
    fitter = Fitter() if fitter is None else fitter
    results = []
    for index, face in enumerate(faces):
        try:
            fit = fitter.fit(face.points, (width, height), coordinates="pixels")
        except ValueError as e:
            raise ValueError(f"{os.fspath(photo)}: face {index}: {e}") from e
        # The photo's size went with the points, so a photo that kfm decodes
        # to another size than dlib did is refused here rather than misplaced.
        results.append(fit.with_photo(photo))
    return results
