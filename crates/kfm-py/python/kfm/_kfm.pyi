"""Type stubs of kfm's native module (re-exported by ``kfm``)."""

from collections.abc import Iterable, Sequence
import pathlib
from os import PathLike
from typing import Any, Literal, Optional, Union

import numpy as np
import numpy.typing as npt

__version__: str
LANDMARK_COUNT: int
MEDIAPIPE_TO_IBUG: list[int]
"""``MEDIAPIPE_TO_IBUG[i]`` is the MediaPipe face-mesh vertex read as iBUG
landmark ``i`` (the table ``fit`` applies to 468/478-point meshes)."""

Points = npt.ArrayLike
"""One face: an array of shape (68, 2) or (68, 3) (iBUG order, z dropped),
or a MediaPipe face mesh of shape (468, 2|3) or (478, 2|3)."""

ImageSize = tuple[int, int]
"""(width, height) in pixels."""

Coordinates = Literal["auto", "pixels", "normalised", "normalized"]
StrPath = Union[str, PathLike[str]]

def methods() -> list[tuple[str, str]]:
    """Every fitting method as (name, description), the default first."""

def default_method() -> str:
    """The name of the default fitting method."""

class Fitter:
    """A fitting method built once for one template; fit any number of faces,
    from any number of threads (the GIL is released while fitting).

    ``template``: ``"default"`` (built from the CC0 anny model on first use,
    then cached), ``"synthetic:IDSxEXPRS[:SEED]"``, a FaceWarehouse root, a
    folder of ``identity/expression.obj`` files or a prepared cache file.
    ``method``: a name from :func:`methods`; ``None`` is the default method.
    ``cache_dir`` defaults to ``$KFM_CACHE_DIR`` (else the platform cache
    folder), ``anny_wheel`` to ``$KFM_ANNY_WHEEL``.

    Raises ``ValueError`` for an unknown method or an unusable template
    spec, ``OSError`` when a template file cannot be read, ``RuntimeError``
    when the default model cannot be built.
    """

    def __init__(
        self,
        template: str = "default",
        method: Optional[str] = None,
        *,
        cache_dir: Optional[StrPath] = None,
        anny_wheel: Optional[StrPath] = None,
        template_landmarks: Optional[StrPath] = None,
    ) -> None: ...
    @property
    def method(self) -> str: ...
    @property
    def template(self) -> str: ...
    @property
    def identity_names(self) -> list[str]: ...
    @property
    def expression_names(self) -> list[str]: ...
    def fit(
        self,
        points: Points,
        image_size: Optional[ImageSize] = None,
        *,
        coordinates: Coordinates = "auto",
    ) -> FitResult:
        """Fits one face.

        Pixel coordinates are 0-based (x right, y down). Normalised
        coordinates (MediaPipe's, every x and y within [-0.5, 1.5] for
        ``"auto"``) are scaled with ``image_size`` and refused without it,
        never taken as pixels. Raises ``ValueError`` for a bad shape,
        non-finite or degenerate points, or normalised points without a size.
        """

    def fit_file(
        self,
        path: StrPath,
        image_size: Optional[ImageSize] = None,
        *,
        coordinates: Coordinates = "auto",
    ) -> list[FitResult]:
        """Fits every face of a landmark file (any format ``kfm fit`` reads:
        JSON in its shapes, iBUG .pts, OpenFace 2.0 CSV, text), in file order,
        on the calling thread. Raises ``ValueError`` for a file that cannot
        be used, ``OSError`` when it cannot be read."""

    def fit_many(
        self,
        faces: Iterable[Points],
        image_size: Union[None, ImageSize, Sequence[Optional[ImageSize]]] = None,
        *,
        coordinates: Coordinates = "auto",
        errors: Literal["raise", "skip"] = "raise",
        threads: Optional[int] = None,
    ) -> list[Optional[FitResult]]:
        """Fits many faces in parallel (rayon, the GIL released), in order.

        ``faces``: any iterable of faces, e.g. face_alignment's list of
        (68, 2) arrays or an (N, 68, 2) array. ``image_size``: one for all
        faces, or one per face. ``errors="raise"`` raises ``ValueError``
        naming the first bad face (``"face 3: ..."``); ``"skip"`` puts
        ``None`` in its place. ``threads``: the number of threads (default:
        rayon's global pool, all cores or ``$RAYON_NUM_THREADS``).
        The results equal those of ``fit`` one face at a time.
        """

class FitResult:
    """One fitted face. Frames: the head frame has +x to the subject's left,
    +y up, +z out of the face (glTF axes, metres); the camera frame has glTF
    camera axes (x right, y up, looking down -z). Pixels: x right, y down.
    """

    @property
    def input(self) -> Optional[pathlib.Path]:
        """The landmark file (``fit_file``), else ``None``."""
    @property
    def face_index(self) -> Optional[int]:
        """The face's 0-based index in its file (``fit_file``), else ``None``."""
    @property
    def output_stem(self) -> Optional[str]:
        """``<stem>`` for a file of one face, ``<stem>_<index>`` for one of
        several; ``None`` without a file."""
    @property
    def face_info(self) -> Optional[dict[str, Any]]:
        """What the file says about the face (index, line, OpenFace frame,
        face_id, timestamp, confidence, points_in_file)."""
    @property
    def photo(self) -> Optional[pathlib.Path]:
        """The photo :meth:`write_glb` textures from by default
        (:meth:`with_photo`, :func:`kfm.fit_photo`), else ``None``."""
    def with_photo(self, photo: Optional[StrPath]) -> "FitResult":
        """The same fit, remembering ``photo`` (PNG or JPEG, read now) for
        :meth:`write_glb`; ``None`` forgets it. A photo whose size is not the
        ``image_size`` the points were fitted with raises ``ValueError``; one
        that cannot be read ``OSError`` (``FileNotFoundError``, …) or
        ``ValueError`` (not a PNG or JPEG)."""
    @property
    def method(self) -> str: ...
    @property
    def template(self) -> str: ...
    @property
    def pose(self) -> tuple[float, float, float]:
        """(yaw, pitch, roll) in degrees, R = Rz(roll) Rx(pitch) Ry(yaw)."""
    @property
    def yaw(self) -> float: ...
    @property
    def pitch(self) -> float: ...
    @property
    def roll(self) -> float: ...
    @property
    def rotation(self) -> npt.NDArray[np.float64]:
        """R_head (3, 3): head frame -> camera frame."""
    @property
    def model_to_camera(self) -> npt.NDArray[np.float64]:
        """The 4x4 transform [[R_head, t], [0, 0, 0, 1]] from the head frame
        to the camera frame. With a perspective camera t = (x0, y0, -depth)
        and a camera point C lands on ``principal_point + focal * (C_x, -C_y)
        / -C_z``; orthographic (the depth unknown) t = (tx/s, -ty/s, 0) and C
        lands on ``s * (C_x, -C_y)``."""
    @property
    def image_from_model(self) -> npt.NDArray[np.float64]:
        """(2, 4): pixel = M @ (x, y, z, 1) for a row of ``vertices`` with a
        weak-perspective camera; with a perspective one (``perspective`` is
        not None) the orthographic part at the head origin only: project
        through ``model_to_camera`` instead."""
    @property
    def perspective(self) -> Optional[dict[str, Any]]:
        """``{"focal_px": f, "principal_point": (cx, cy), "depth": d}`` of a
        perspective camera, or None for weak perspective."""
    @property
    def scale(self) -> float:
        """Pixels per metre."""
    @property
    def translation(self) -> tuple[float, float]:
        """Image position (pixels) of the head origin."""
    @property
    def identity_weights(self) -> npt.NDArray[np.float64]: ...
    @property
    def expression_weights(self) -> npt.NDArray[np.float64]: ...
    @property
    def identity_names(self) -> list[str]: ...
    @property
    def expression_names(self) -> list[str]: ...
    @property
    def arkit(self) -> Optional[dict[str, float]]:
        """The 52 ARKit blendshape coefficients of the fitted expression by
        ARKit name, in ARKit's order (exact for the default template, whose
        expressions are made of ARKit's face units); ``None`` for other
        templates, whose expressions have no such decomposition."""
    @property
    def fitted_landmarks(self) -> npt.NDArray[np.float64]:
        """The 68 fitted landmarks in pixels, (68, 2)."""
    @property
    def kendall_error(self) -> float: ...
    @property
    def nme(self) -> float: ...
    @property
    def timings_ms(self) -> list[tuple[str, float]]: ...
    @property
    def vertices(self) -> npt.NDArray[np.float32]:
        """The mesh's vertices (V, 3), posed (R_head X), metres."""
    @property
    def normals(self) -> npt.NDArray[np.float32]: ...
    @property
    def faces(self) -> npt.NDArray[np.uint32]:
        """Triangles (F, 3) indexing ``vertices``, counter-clockwise outside."""
    @property
    def uvs(self) -> Optional[npt.NDArray[np.float32]]: ...
    @property
    def landmark_vertices(self) -> npt.NDArray[np.uint32]:
        """The vertex behind each of the 68 fitted landmarks (with the default
        method ``psks-prior`` the jaw points 0–16 are the outline vertices the
        fit matched them to; the template's fixed ones are in the report's
        ``landmark_vertices``)."""
    def to_json(self, indent: Optional[int] = None) -> str:
        """The fields of ``kfm fit``'s report that name no file (the fit with
        ``camera.matrix``, image_from_model, landmark_vertices, and arkit for
        the default template) as JSON."""
    def to_dict(self) -> dict[str, Any]: ...
    def write_glb(
        self,
        path: StrPath,
        report: Optional[StrPath] = None,
        *,
        input: Optional[StrPath] = None,
        photo: Optional[StrPath] = None,
        preview: Optional[StrPath] = None,
        sync: bool = True,
        layout: str = "quantized",
    ) -> None:
        """Writes the mesh as binary glTF, atomically (never a partial file).
        With ``report``, also ``kfm fit``'s JSON report, and with ``preview``
        a preview PNG, all or none; ``input`` is the landmark file recorded
        in the report (default: the file :meth:`Fitter.fit_file` read, and
        then its ``source`` too: the same report as ``kfm fit`` writes but
        for ``timings_ms``). ``photo`` (PNG or JPEG; default: :attr:`photo`)
        is baked into the glb's texture and drawn behind the preview, as
        ``kfm fit --image``; a photo whose size is not the ``image_size`` the
        points were fitted with raises ``ValueError``, and no output may
        replace it. ``sync=False`` skips the fsync (batches). ``layout`` is
        ``"quantized"`` (KHR_mesh_quantization, a third of the size) or
        ``"plain"`` (float32), as ``kfm fit --glb-layout``; another name raises
        ``ValueError``. Raises ``OSError`` when a file cannot be read or written.
        """

class Tracker:
    """Tracks video landmarks: one identity per take (fitted jointly on
    well-spread frames, then held fixed), per-frame pose and expression
    warm-started from the previous frame, smoothed curves (``kfm track``)."""

    def __init__(
        self,
        template: str = "default",
        *,
        smoother: str = "kalman",
        smoothing: float = 1.0,
        jaw: Optional[str] = None,
        cache_dir: Optional[StrPath] = None,
        anny_wheel: Optional[StrPath] = None,
        template_landmarks: Optional[StrPath] = None,
    ) -> None:
        """``smoother``: ``"kalman"`` (constant velocity + RTS, offline; the
        default), ``"one-euro"`` or ``"off"``; ``smoothing`` > 0, larger is
        smoother; ``jaw``: ``"outline"`` (detectors, the default) or ``"fixed"``."""
    def track(
        self,
        frames: Sequence[Optional[Points]],
        times: Optional[Sequence[float]] = None,
        *,
        fps: float = 30.0,
        image_size: Optional[tuple[int, int]] = None,
        coordinates: str = "auto",
    ) -> Take:
        """Tracks a whole take. ``frames``: one face per frame (as ``Fitter.fit``
        takes it) or ``None`` for a frame without a face (bridged);
        ``times`` in seconds, increasing (default ``k / fps``). Raises
        ``ValueError`` for bad points (naming the frame) or a take with no face."""
    def stream(self) -> Stream:
        """Frame-by-frame (causal) tracking for live input."""
    @property
    def expression_names(self) -> list[str]: ...

class Take:
    """A tracked take: one row per frame."""

    @property
    def times(self) -> npt.NDArray[np.float64]: ...
    @property
    def status(self) -> list[str]:
        """``"tracked"``, ``"missing"``, ``"outlier"`` or ``"failed"`` per frame
        (all but tracked are bridged by the smoother)."""
    @property
    def poses(self) -> npt.NDArray[np.float64]:
        """(n, 3): yaw, pitch, roll in degrees."""
    @property
    def rotations(self) -> npt.NDArray[np.float64]:
        """(n, 3, 3) model-to-camera rotations."""
    @property
    def expression_weights(self) -> npt.NDArray[np.float64]:
        """(n, expressions), each row summing to 1."""
    @property
    def arkit(self) -> Optional[npt.NDArray[np.float64]]:
        """(n, 52) ARKit coefficients (default template), else ``None``."""
    @property
    def nme(self) -> npt.NDArray[np.float64]: ...
    @property
    def identity_weights(self) -> npt.NDArray[np.float64]: ...
    @property
    def best_frame(self) -> int: ...
    @property
    def identity_frames(self) -> list[int]: ...
    def write_glb(self, path: StrPath, *, morph_targets: str = "expressions", sync: bool = True) -> None:
        """The animated glb (atomically): ``morph_targets`` ``"expressions"``
        or ``"arkit"`` (ARKit's 52 names; default template)."""
    def __len__(self) -> int: ...

class Stream:
    """Frame-by-frame tracking: ``push`` returns the frames that are ready
    (none during the warm-up of the first 8 faces, then one per push)."""

    def push(
        self,
        points: Optional[Points],
        time: float,
        *,
        image_size: Optional[tuple[int, int]] = None,
        coordinates: str = "auto",
    ) -> list[dict[str, Any]]:
        """Each frame as a dict: index, time, status, pose (yaw, pitch, roll),
        rotation (3×3), expression_weights, nme."""
    def finish(self) -> list[dict[str, Any]]:
        """The frames still held by the warm-up (a take shorter than it)."""
    @property
    def identity_weights(self) -> Optional[npt.NDArray[np.float64]]: ...
