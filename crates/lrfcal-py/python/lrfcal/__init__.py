"""lrfcal: camera + laser range finder calibration from checkerboard views.

Python bindings of the Rust library (Zhang, Zhao, Liu, Yan & Ma, "A Convenient Calibration
Method for LRF-Camera Combination Systems Based on a Checkerboard", Sensors 19(6):1315, 2019).
The calls mirror the ``lrfcal`` command line: :func:`calibrate`, :func:`detect`,
:func:`simulate`, :func:`study`, plus :func:`detect_image` on a numpy image. Results are numpy
arrays and dicts in the CLI's file formats; errors are :class:`Error` subclasses mirroring the
CLI's exit classes (:class:`BadInputError` 1, :class:`UsageError` 2, :class:`CalibrationError` 3).

Example::

    import lrfcal
    sim = lrfcal.simulate(views=20, seed=3)
    cal = lrfcal.calibrate(observations=sim["observations"])
    cal.camera.matrix            # (3, 3) float64
    pixel, point = cal.project_range(500.0)
"""

from __future__ import annotations

import functools
import json
import os
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from . import _lrfcal
from ._lrfcal import (
    BadInputError,
    CalibrationError,
    Error,
    UndeterminedError,
    UsageError,
)

__version__: str = _lrfcal.__version__

__all__ = [
    "BadInputError",
    "Calibration",
    "CalibrationError",
    "Camera",
    "Error",
    "Laser",
    "UndeterminedError",
    "UsageError",
    "calibrate",
    "detect",
    "detect_image",
    "read_image",
    "simulate",
    "study",
]

# The CLI's exit status of each class (its fsutil::exit_code).
Error.exit_code = None  # type: ignore[attr-defined]
BadInputError.exit_code = 1  # type: ignore[attr-defined]
UsageError.exit_code = 2  # type: ignore[attr-defined]
CalibrationError.exit_code = 3  # type: ignore[attr-defined]

PathLike = Union[str, "os.PathLike[str]"]


def _points(a: Any, name: str) -> Tuple[np.ndarray, Tuple[int, ...]]:
    """An (..., 2) float64 C-contiguous array and the leading shape."""
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] != 2:
        raise UsageError(f"{name}: expected an array of shape (N, 2) or (2,), got shape {arr.shape}")
    return np.ascontiguousarray(arr), arr.shape[:-1]


def _array(buf: bytes, shape: Tuple[int, ...]) -> np.ndarray:
    return np.frombuffer(buf, dtype=np.float64).reshape(shape).copy()


class Camera:
    """The camera part of a result (pixels; the division model's ``lambda_`` in px^-2, px^-4).

    Attributes:
        model: ``"division"`` or ``"brown"``.
        image_size: ``(width, height)``.
        matrix: (3, 3) intrinsic matrix K.
        distortion_center: (2,) distortion centre (division model; NaN for Brown).
        lambda_: (2,) division coefficients ``[l1, l2]`` (NaN for Brown).
        brown: (5,) OpenCV ``[k1, k2, p1, p2, k3]`` (NaN for the division model).
    """

    def __init__(self, d: Dict[str, Any]) -> None:
        self.model: str = d["model"]
        self.image_size: Tuple[int, int] = (int(d["image_size"][0]), int(d["image_size"][1]))
        self.matrix: np.ndarray = np.array(
            [[d["fx"], d["skew"], d["cx"]], [0.0, d["fy"], d["cy"]], [0.0, 0.0, 1.0]],
            dtype=np.float64,
        )
        nan2 = [np.nan, np.nan]
        self.distortion_center: np.ndarray = np.array(d.get("distortion_center") or nan2, dtype=np.float64)
        self.lambda_: np.ndarray = np.array(d.get("lambda") or nan2, dtype=np.float64)
        self.brown: np.ndarray = np.array(d.get("brown") or [np.nan] * 5, dtype=np.float64)

    def __repr__(self) -> str:
        k = self.matrix
        return f"Camera({self.model}, fx={k[0, 0]:.3f}, fy={k[1, 1]:.3f}, cx={k[0, 2]:.3f}, cy={k[1, 2]:.3f})"


class Laser:
    """The laser part of a result: the beam in the camera frame (mm) and the range model.

    Attributes:
        origin: (3,) beam origin (mm, camera frame).
        direction: (3,) unit beam direction.
        rotation: (3, 3) laser-to-camera rotation R (``X_c = R X_l + t``).
        translation: (3,) laser-to-camera translation t (mm).
        visible: whether the spot was seen by the camera.
        range_model, range_scale, range_offset_mm: measured = scale * true + offset.
        range_span_mm: (2,) span of the ranges used.
        kind: ``"1d"``, ``"2d"`` or ``"3d"``. For a scanner, ``rotation`` / ``translation`` are
            the extrinsic (``origin`` = ``translation``), with ``rotation_std_deg`` (about the
            camera axes) and ``translation_std_mm``.
    """

    def __init__(self, d: Dict[str, Any]) -> None:
        self.kind: str = d["kind"]
        self.visible: bool = bool(d["visible"])
        self.origin: np.ndarray = np.array(d["origin"], dtype=np.float64)
        self.direction: np.ndarray = np.array(d["direction"], dtype=np.float64)
        self.rotation: np.ndarray = np.array(d["rotation"], dtype=np.float64)
        self.translation: np.ndarray = np.array(d["translation"], dtype=np.float64)
        self.range_model: str = d["range_model"]
        self.range_scale: float = float(d["range_scale"])
        self.range_offset_mm: float = float(d["range_offset_mm"])
        self.range_span_mm: np.ndarray = np.array(d["range_span_mm"], dtype=np.float64)
        # a 2-D / 3-D scanner's extrinsic std (about the camera axes; NaN for a 1-D beam)
        self.rotation_std_deg: np.ndarray = np.array(d.get("rotation_std_deg") or [np.nan] * 3, dtype=np.float64)
        self.translation_std_mm: np.ndarray = np.array(d.get("translation_std_mm") or [np.nan] * 3, dtype=np.float64)

    def __repr__(self) -> str:
        o, v = self.origin, self.direction
        return f"Laser(origin=[{o[0]:.2f}, {o[1]:.2f}, {o[2]:.2f}] mm, direction=[{v[0]:.4f}, {v[1]:.4f}, {v[2]:.4f}])"


class Calibration:
    """A calibration result: the CLI's result file, with numpy attributes and the projections.

    Attributes:
        camera: :class:`Camera`.
        laser: :class:`Laser`, or None for a camera-only calibration.
        kind: ``"1d"``, ``"2d"``, ``"3d"`` (the laser's kind) or ``"camera"`` (camera only).
        covariance: covariance of the global parameters in the order of ``param_names``: (17, 17)
            for a 1-D beam; (18, 18) for a scanner (camera 10, extrinsic rotation increment 3 in
            radians, translation 3 in mm, range scale - 1, range offset in mm).
        param_names: the labels of ``covariance``'s rows.
        uncertainty: dict of 1-sigma standard deviations.
        metrics: dict (``reprojection_rms_px``, ``E_rp``, ``E_dr``, ...).
        status: ``"ok"`` or ``"degenerate"`` (only with ``allow_degenerate=True``).
        warnings: list of warning strings.
        notes: what the front-end reported while detecting (the CLI prints these on stderr),
            and the range-model and bootstrap tables the CLI prints.
        bootstrap: with ``calibrate(..., bootstrap=N)``, the CLI's ``*.bootstrap.json`` as a
            dict (per parameter: formal and bootstrap std); None otherwise.
    """

    PARAM_NAMES = (
        "fu", "fv", "skew", "u0", "v0", "c0", "c1", "c2", "c3", "c4",
        "Ox", "Oy", "Oz", "dir_a", "dir_b", "range_scale", "range_offset",
    )
    SCANNER_PARAM_NAMES = PARAM_NAMES[:10] + (
        "rot_x", "rot_y", "rot_z", "tx", "ty", "tz", "range_scale", "range_offset",
    )

    def __init__(self, native: Any, notes: Optional[List[str]] = None, d: Optional[Dict[str, Any]] = None) -> None:
        self._native = native
        self._fresh = d is None
        # a loaded result keeps the file's numbers exactly (serde_json's float parsing, which the
        # native side shares with the CLI, may differ from them in the last bit); a fresh one is
        # parsed when first needed (the attributes below are computed once, on first access)
        self._dict: Optional[Dict[str, Any]] = d
        self.notes: List[str] = list(notes or [])
        scanner = native.family() == "scanner"
        self.param_names: Tuple[str, ...] = self.SCANNER_PARAM_NAMES if scanner else self.PARAM_NAMES
        b = native.bootstrap_json()
        self.bootstrap: Optional[Dict[str, Any]] = None if b is None else json.loads(b)

    @property
    def kind(self) -> str:
        laser = self._d.get("laser")
        return str(laser["kind"]) if laser else "camera"

    @property
    def _d(self) -> Dict[str, Any]:
        if self._dict is None:
            self._dict = json.loads(self._native.to_json())
        return self._dict

    @functools.cached_property
    def camera(self) -> Camera:
        return Camera(self._d["camera"])

    @functools.cached_property
    def laser(self) -> Optional[Laser]:
        return Laser(self._d["laser"]) if self._d.get("laser") else None

    @functools.cached_property
    def covariance(self) -> np.ndarray:
        return np.array(self._d["covariance"], dtype=np.float64)

    @property
    def uncertainty(self) -> Dict[str, Any]:
        return self._d["uncertainty"]

    @property
    def metrics(self) -> Dict[str, Any]:
        return self._d["metrics"]

    @property
    def status(self) -> str:
        return str(self._d["status"])

    @property
    def warnings(self) -> List[str]:
        return [(f"view '{w['view']}': " if w.get("view") else "") + w["message"] for w in self._d["warnings"]]

    # --- files -------------------------------------------------------------------------------
    def to_dict(self) -> Dict[str, Any]:
        """The result as a dict, equal to ``json.load`` of the CLI's result file (``-o``)."""
        return json.loads(self._native.to_json() if self._fresh else json.dumps(self._d))

    def to_json(self) -> str:
        """The result file's text (as ``lrfcal calibrate -o`` writes it)."""
        return str(self._native.to_json()) if self._fresh else json.dumps(self._d, indent=2)

    @classmethod
    def from_dict(cls, d: Dict[str, Any]) -> "Calibration":
        """A result of a dict in the result-file format (checked as the CLI checks a file)."""
        text = json.dumps(d)
        return cls(_lrfcal.NativeCalibration.from_json(text), d=json.loads(text))

    def save(self, path: PathLike) -> None:
        """Write the result file (atomically), as ``lrfcal calibrate -o PATH``."""
        if self._fresh:
            self._native.save(os.fspath(path))
        else:
            p = os.fspath(path)
            tmp = p + ".tmp"
            with open(tmp, "w", encoding="utf-8") as f:
                json.dump(self._dict, f, indent=2)
            os.replace(tmp, p)

    @classmethod
    def load(cls, path: PathLike) -> "Calibration":
        """Read a result file of ``lrfcal calibrate -o`` (or of :meth:`save`)."""
        native = _lrfcal.NativeCalibration.load(os.fspath(path))
        with open(os.fspath(path), encoding="utf-8-sig") as f:
            return cls(native, d=json.load(f))

    def report(self, path: PathLike) -> None:
        """Write the self-contained HTML report (``lrfcal calibrate --report PATH``)."""
        self._native.report(os.fspath(path))

    def summary(self) -> str:
        """The text summary ``lrfcal calibrate`` prints."""
        return str(self._native.summary())

    def observations(self) -> Optional[Dict[str, Any]]:
        """The observations the calibration used (None for a loaded result)."""
        t = self._native.observations_json()
        return None if t is None else json.loads(t)

    # --- geometry ----------------------------------------------------------------------------
    def project_range(self, range_mm: Union[float, Sequence[float], np.ndarray]) -> Tuple[np.ndarray, np.ndarray]:
        """Spot pixel and 3-D point (camera frame, mm) of range readings (``lrfcal project --range``).

        ``range_mm`` scalar -> ``(pixel (2,), point (3,))``; shape (N,) -> ``((N, 2), (N, 3))``.
        NaN where the result has no laser or the point does not project. A 2-D / 3-D scanner
        result raises :class:`UsageError` (it has no single beam).
        """
        r = np.asarray(range_mm, dtype=np.float64)
        shape = r.shape
        px, pt = self._native.project_range(np.ascontiguousarray(r).tobytes())
        return _array(px, shape + (2,)), _array(pt, shape + (3,))

    def pixel_ray(self, u: Union[float, np.ndarray], v: Optional[Union[float, np.ndarray]] = None) -> np.ndarray:
        """Unit viewing ray (camera frame) of distorted pixels (``lrfcal project --pixel U,V``).

        ``pixel_ray(u, v)`` -> (3,); ``pixel_ray(points (N, 2))`` -> (N, 3).
        """
        pts = np.stack([np.asarray(u, dtype=np.float64), np.asarray(v, dtype=np.float64)], axis=-1) if v is not None else u
        arr, lead = _points(pts, "pixel_ray")
        return _array(self._native.pixel_ray(arr.tobytes()), lead + (3,))

    def undistort_points(self, points: Any) -> np.ndarray:
        """Ideal (undistorted) pixels of distorted pixels: (N, 2) -> (N, 2) float64 (NaN if none)."""
        arr, lead = _points(points, "undistort_points")
        return _array(self._native.undistort_points(arr.tobytes()), lead + (2,))

    def distort_points(self, points: Any) -> np.ndarray:
        """Distorted pixels of ideal pixels (inverse of :meth:`undistort_points`): (N, 2) -> (N, 2)."""
        arr, lead = _points(points, "distort_points")
        return _array(self._native.distort_points(arr.tobytes()), lead + (2,))

    def __repr__(self) -> str:
        return f"<lrfcal.Calibration {self.status}: {self.camera!r}, {self.laser!r}>"


def _opt_json(**kw: Any) -> str:
    return json.dumps(kw)


# ``range_model``: (the library's range model, chosen from the data); ``auto`` also selects a
# scanner's by BIC, ``default`` is ``auto`` for a 1-D LRF and ``none`` for a scanner.
_RANGE_MODELS = {
    "auto": ("none", True),
    "none": ("none", False),
    "offset": ("offset", False),
    "scale": ("scale", False),
    "offset+scale": ("offset-scale", False),
    "default": ("none", True),
}


def _choice(name: str, value: Any, choices: Dict[str, Any]) -> Any:
    """The library's value of one of ``choices`` (spelling -> value), else UsageError worded as
    the CLI's clap words it."""
    if value not in choices:
        raise UsageError(f"invalid value '{value}' for '{name}' [possible values: {', '.join(choices)}]")
    return choices[value]


def _finite(name: str, x: Any) -> Any:
    """``x`` (a float, a list of floats or None) with every number finite, else BadInputError
    naming the keyword (JSON, the options' carrier to the native side, has no NaN)."""
    if x is None:
        return None
    vals = [float(v) for v in (x if isinstance(x, (list, tuple, np.ndarray)) else [x])]
    if not all(np.isfinite(vals)):
        raise BadInputError(f"{name}={x!r}: every number must be finite")
    return vals if isinstance(x, (list, tuple, np.ndarray)) else vals[0]


def calibrate(
    dataset: Optional[PathLike] = None,
    *,
    observations: Optional[Union[PathLike, Dict[str, Any]]] = None,
    laser: str = "auto",
    lrf: str = "auto",
    range_model: str = "default",
    range_sigma: Optional[float] = None,
    model: str = "division",
    cost: str = "ml",
    gamma: float = 5.0,
    center: str = "free",
    skew: bool = False,
    one_coeff: bool = False,
    outlier_alpha: float = 0.001,
    camera_only: bool = False,
    allow_degenerate: bool = False,
    huber: Optional[float] = None,
    keep_outliers: bool = False,
    spot_color: str = "auto",
    linear_only: bool = False,
    scans: Optional[PathLike] = None,
    scan_unit: Optional[str] = None,
    scan_sigma: Optional[float] = None,
    board_size: Optional[Tuple[float, float]] = None,
    fixed_camera: bool = False,
    board_region: Optional[Sequence[float]] = None,
    initial_extrinsic: Optional[str] = None,
    bootstrap: int = 0,
    bootstrap_seed: int = 1,
    bootstrap_oversample: int = 2,
) -> Calibration:
    """Calibrate camera and LRF: ``lrfcal calibrate [DATASET] [--observations OBS] [options]``.

    Args:
        dataset: a dataset folder (board.toml, ranges.csv, images/); the images are detected first.
        observations: an observation file path, or a dict in the observation-file format
            (as :func:`detect` and :func:`simulate` return).
        laser: ``"auto"``, ``"visible"`` or ``"invisible"`` (is the spot seen in the images?).
        lrf: ``"auto"`` (default: a 2-D / 3-D scanner when there are scans, i.e. ``scans`` is
            given, the dataset or the observation file's folder has ``scans/``, or the dict's
            views carry ``scan_points``; else a 1-D beam), ``"1d"``, ``"2d"``, ``"3d"``.
        range_model: ``"default"`` (``auto`` for a 1-D beam, ``none`` for a scanner), ``"auto"``
            (chosen by the data; for a scanner a selection that re-runs the fit), ``"none"``,
            ``"offset"``, ``"scale"``, ``"offset+scale"`` (measured = scale * true + offset).
        range_sigma: impose the range noise (mm) instead of estimating it.
        model: distortion model, ``"division"`` or ``"brown"``.
        cost: ``"ml"`` (maximum likelihood) or ``"paper"`` (eq. 33, gamma-weighted spot).
        gamma: spot weight of the paper's cost.
        center: distortion centre ``"free"`` or ``"tied"`` to the principal point.
        skew: estimate the skew. one_coeff: one division coefficient instead of two.
        outlier_alpha: false-alarm rate per datum of the outlier tests.
        camera_only: calibrate the camera alone. allow_degenerate: return a result even when a
            parameter is not determined (``status == "degenerate"``).
        huber: Huber threshold on normalised residuals. keep_outliers: no outlier rejection.
        spot_color: ``"red"``, ``"green"``, ``"ir"`` or ``"auto"`` (dataset detection).
        linear_only: the closed-form estimate without refinement.
        scans, scan_unit, scan_sigma, board_size, fixed_camera, board_region,
            initial_extrinsic: the CLI's scanner flags (``--scans DIR``, ``--scan-unit mm|m``,
            ``--scan-sigma MM``, ``--board-size W,H``, ``--fixed-camera``, ``--board-region``
            (6 numbers: a box, 4: a sphere; scanner frame, mm), ``--initial-extrinsic``).
        bootstrap: resample the views N times (0: off) and put the formal and bootstrap std of
            every parameter in ``Calibration.bootstrap`` (``--bootstrap N``, with
            ``bootstrap_seed`` and ``bootstrap_oversample`` as ``--bootstrap-seed`` /
            ``--bootstrap-oversample``; a scanner's is the classical bootstrap of its extrinsic).
            It is not interruptible by Ctrl-C (run fewer resamples first).

    Raises:
        UsageError: neither or both of dataset / observations, or an unknown choice.
        BadInputError: unreadable input or invalid values (CLI exit 1).
        CalibrationError: the calibration failed; UndeterminedError: a parameter is not
            determined (CLI exit 3).
    """
    if (dataset is None) == (observations is None):
        raise UsageError("give a DATASET folder or observations (a path or a dict), not both" if dataset is not None else "give a DATASET folder or observations (a path or a dict)")
    rm, rm_auto = _choice("range_model", range_model, _RANGE_MODELS)
    settings = dict(
        model=_choice("model", model, {"division": "division", "brown": "brown"}),
        cost=_choice("cost", cost, {"ml": "ml", "paper": "paper"}),
        gamma=_finite("gamma", gamma),
        center=_choice("center", center, {"free": "free", "tied": "tied"}),
        skew=bool(skew), one_coeff=bool(one_coeff), range_sigma=_finite("range_sigma", range_sigma),
        outlier_alpha=_finite("outlier_alpha", outlier_alpha), camera_only=bool(camera_only),
        allow_degenerate=bool(allow_degenerate), huber=_finite("huber", huber),
        keep_outliers=bool(keep_outliers),
        laser=_choice("laser", laser, {v: v for v in ("auto", "visible", "invisible")}),
        range_model=rm, range_model_auto=rm_auto, linear_only=bool(linear_only),
    )
    flags = _opt_json(
        settings=settings, spot_color=spot_color, range_model=range_model, lrf=lrf,
        scan=dict(
            scans=None if scans is None else os.fspath(scans), scan_unit=scan_unit,
            scan_sigma=_finite("scan_sigma", scan_sigma),
            board_size=_finite("board_size", board_size),
            fixed_camera=bool(fixed_camera),
            board_region=_finite("board_region", board_region),
            initial_extrinsic=initial_extrinsic,
        ),
        bootstrap=dict(samples=int(bootstrap), seed=int(bootstrap_seed), oversample=int(bootstrap_oversample)),
    )
    if dataset is not None:
        native, notes = _lrfcal.calibrate("dataset", os.fspath(dataset), flags)
    elif isinstance(observations, dict):
        obs = {k: v for k, v in observations.items() if k != "warnings"}  # detect()'s extra key
        native, notes = _lrfcal.calibrate_dict(obs, flags)
    else:
        native, notes = _lrfcal.calibrate("file", os.fspath(observations), flags)  # type: ignore[arg-type]
    return Calibration(native, notes)


def detect(
    dataset: PathLike,
    *,
    laser: str = "auto",
    spot_color: str = "auto",
    false_alarm: float = 1e-4,
    retry: bool = True,
    output: Optional[PathLike] = None,
) -> Dict[str, Any]:
    """Detect board corners and laser spots in a dataset folder: ``lrfcal detect DATASET``.

    Returns the observations dict (the observation-file format; views without a board have all
    corners None) with an extra key ``"warnings"`` (list of str) unless ``output`` is given,
    in which case the observations are also written there as the CLI's ``-o``.
    """
    flags = _opt_json(laser=laser, spot_color=spot_color, false_alarm=float(false_alarm), retry=bool(retry))
    text, warnings = _lrfcal.detect(os.fspath(dataset), flags)
    obs: Dict[str, Any] = json.loads(text)
    if output is not None:
        with open(os.fspath(output), "w", encoding="utf-8") as f:
            f.write(text)
    obs["warnings"] = list(warnings)
    return obs


def read_image(path: PathLike) -> np.ndarray:
    """Decode a PNG/JPEG as the CLI does: an (H, W, 3) uint8 array (gray copied to 3 channels)."""
    data, h, w = _lrfcal.read_image(os.fspath(path))
    return np.frombuffer(data, dtype=np.uint8).reshape(h, w, 3).copy()


def detect_image(
    image: np.ndarray,
    board: Tuple[int, int, float],
    laser: str = "auto",
    *,
    spot_color: str = "auto",
    false_alarm: float = 1e-4,
    retry: bool = True,
) -> Dict[str, Any]:
    """Detect the board (and the laser spot) in one image, no file round trip.

    Args:
        image: (H, W) or (H, W, 3) uint8 or uint16 array (RGB order); 16-bit values are reduced
            to 8 bits as a 16-bit PNG is by the CLI.
        board: ``(cols, rows, square_mm)``, cols/rows counting INNER corners.
        laser: ``"auto"``, ``"visible"`` or ``"invisible"`` (no spot searched).

    Returns:
        ``{"corners": (cols*rows, 2) float64 or None, "spot": (2,) float64 or None,
        "spot_cov": (2, 2) or None, "error": why no board was found or None, "attempt",
        "refined_by", "unrefined", "edge_width_px", "oriented_by_colour", "notes", ...}``;
        the numbers are those ``lrfcal detect`` writes for the same pixels.
    """
    a = np.asarray(image)
    if a.dtype not in (np.uint8, np.uint16):
        raise BadInputError(f"image dtype {a.dtype}: give uint8 or uint16")
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[:, :, 0]
    if not (a.ndim == 2 or (a.ndim == 3 and a.shape[2] == 3)):
        raise BadInputError(f"image of shape {a.shape}: give (H, W) or (H, W, 3)")
    try:
        cols, rows, square = board
    except (TypeError, ValueError):
        raise UsageError(f"board={board!r}: give (cols, rows, square_mm)") from None
    a = np.ascontiguousarray(a, dtype=a.dtype.newbyteorder("="))
    channels = 1 if a.ndim == 2 else 3
    bits = 8 if a.dtype == np.uint8 else 16
    flags = _opt_json(laser=laser, spot_color=spot_color, false_alarm=float(false_alarm), retry=bool(retry))
    d: Dict[str, Any] = _lrfcal.detect_image(
        a.tobytes(), int(a.shape[0]), int(a.shape[1]), channels, bits,
        (float(cols), float(rows), float(square)), flags,
    )
    if d["corners"] is not None:
        d["corners"] = _array(d["corners"], (-1, 2))
    if d["spot"] is not None:
        d["spot"] = _array(d["spot"], (2,))
    if d["spot_cov"] is not None:
        d["spot_cov"] = _array(d["spot_cov"], (2, 2))
    return d


def simulate(
    scenario: str = "table2",
    views: int = 12,
    *,
    corner_noise: Optional[float] = None,
    spot_noise: float = 0.5,
    range_noise: float = 1.0,
    seed: int = 1,
    invisible: bool = False,
    output: Optional[PathLike] = None,
    render: bool = False,
    blur: float = 0.6,
    image_noise: float = 2.0,
    vignetting: float = 0.3,
    spot_sigma: float = 1.5,
    spot_peak: float = 0.8,
    lrf: str = "1d",
    scan_noise: float = 10.0,
    step_deg: Optional[float] = None,
    scanner: Optional[str] = None,
    clutter: bool = False,
    vertical_boards: bool = False,
) -> Dict[str, Any]:
    """Simulated observations and ground truth: ``lrfcal simulate``.

    ``corner_noise`` (px) defaults to 0.5, or 0.3 for a scanner (the CLI's defaults).
    ``lrf="2d"|"3d"`` simulates a scanner (``lrfcal simulate --lrf 2d|3d``): the views of the
    returned observations carry their ``scan_points`` (laser frame, mm), so that
    ``calibrate(observations=...)`` takes them as a scanner; with ``output`` the CLI's files
    are written (observations.json, scans/NAME.csv|xyz, truth.json). ``scan_noise`` (mm),
    ``step_deg``, ``scanner`` (``"vlp16"``, ``"os1-64"``, ``"line360"``; default a 270-degree
    2-D scanner or a 16-beam LiDAR), ``clutter`` and ``vertical_boards`` are the CLI's flags.

    ``scenario``: ``"table2"``, ``"wide-angle"`` or ``"tilted-beam"``. Returns
    ``{"observations": dict, "truth": dict}`` (the files the CLI writes into ``output``, which
    is written too when given). With ``render=True`` a complete dataset folder (images/,
    ranges.csv, board.toml, truth.json) is rendered into ``output`` and the result is
    ``{"dataset": output, "truth": dict}``.
    """
    flags = _opt_json(
        scenario=scenario, views=int(views), corner_noise=_finite("corner_noise", corner_noise),
        spot_noise=float(spot_noise), range_noise=float(range_noise), seed=int(seed),
        invisible=bool(invisible), output=None if output is None else os.fspath(output),
        render=bool(render), blur=float(blur), image_noise=float(image_noise),
        vignetting=float(vignetting), spot_sigma=float(spot_sigma), spot_peak=float(spot_peak),
        lrf=lrf, scanner=dict(
            scan_noise=_finite("scan_noise", scan_noise), step_deg=_finite("step_deg", step_deg),
            model=scanner, clutter=bool(clutter), vertical_boards=bool(vertical_boards),
        ),
    )
    obs, truth = _lrfcal.simulate(flags)
    if obs is None:
        return {"dataset": os.fspath(output), "truth": json.loads(truth)}  # type: ignore[arg-type]
    return {"observations": json.loads(obs), "truth": json.loads(truth)}


def study(
    kind: Optional[str] = None,
    *,
    trials: int = 100,
    seed: int = 1,
    scenario: str = "table2",
    poses: str = "default",
    center: str = "free",
    model: str = "division",
    levels: Optional[Sequence[float]] = None,
    views: int = 12,
    output: Optional[PathLike] = None,
    lrf: str = "1d",
    rig: str = "table2",
    plant: bool = False,
    corner_noise: float = 0.3,
    scan_noise: float = 10.0,
    step_deg: Optional[float] = None,
    noise: str = "range",
) -> Dict[str, Any]:
    """Monte Carlo study of the paper's section 5.1 against the Cramer-Rao bound: ``lrfcal study``.

    ``study("robust", rig=..., plant=...)`` is ``lrfcal study robust`` (rigs ``table2``,
    ``table4``, ``wide``, ``altimeter``; ``plant`` plants range and spot outliers): the result is
    the CLI's ``robust.json`` (``summary``, ``trials``) plus ``"markdown"`` (its table).
    ``study(lrf="2d"|"3d", corner_noise=0.3, scan_noise=10, step_deg=None, noise="range")`` is
    ``lrfcal study --lrf 2d|3d`` (no KIND): the CLI's ``scan-study.json`` (trials, RMS errors,
    bounds, ratio intervals, ``failed``) plus ``"markdown"``. These two honour Ctrl-C only when
    their trials end.

    ``kind``: ``"noise"`` (Figure 4), ``"views"`` (Figure 5) or ``"range-noise"`` (Figure 6).
    Ctrl-C stops it (KeyboardInterrupt) within about one trial. Returns the study result dict
    (``config``, ``trials``, ``points``) plus ``"markdown"`` (the CLI's table), ``"levels"``
    ((L,) float64), ``"estimators"`` (names) and ``"errors"`` ((L, trials, E, 6) float64
    absolute errors ``e_fu, e_fv, e_u0, e_v0 (%), e_t (mm), e_r (deg)``, NaN where a trial
    failed). With ``output``, the CLI's files (summary.csv, trials.csv, KIND.md, KIND.svg).
    """
    if lrf != "1d" or kind == "robust":
        if lrf != "1d" and kind is not None:
            raise UsageError(f"lrf={lrf!r}: the scanner study has no kind (noise, views, ... are the single beam's)")
        other = _opt_json(
            kind="robust" if kind == "robust" else "scanner", lrf=lrf, trials=int(trials), seed=int(seed),
            views=int(views), rig=rig, plant=bool(plant), corner_noise=_finite("corner_noise", corner_noise),
            scan_noise=_finite("scan_noise", scan_noise), step_deg=_finite("step_deg", step_deg), noise=noise,
            output=None if output is None else os.fspath(output),
        )
        text, table = _lrfcal.study_other(other)
        out: Dict[str, Any] = json.loads(text)
        out["markdown"] = table
        return out
    if kind is None:
        raise UsageError("give the study kind (noise, views, range-noise, robust) or lrf='2d'|'3d'")
    flags = _opt_json(
        kind=kind, trials=int(trials), seed=int(seed), scenario=scenario, poses=poses,
        center=center, model=model, levels=None if levels is None else [float(x) for x in levels],
        views=int(views), output=None if output is None else os.fspath(output),
    )
    text, md = _lrfcal.study(flags)
    res: Dict[str, Any] = json.loads(text)
    cfg = res["config"]
    lv = np.array(cfg["levels"], dtype=np.float64)
    est = list(cfg["estimators"])
    errors = np.full((len(lv), int(cfg["trials"]), len(est), 6), np.nan)
    for t in res["trials"]:
        for k, e in enumerate(t["errors"]):
            if e is not None:
                errors[t["point"], t["trial"], k] = e["abs"]
    res["markdown"] = md
    res["levels"] = lv
    res["estimators"] = est
    res["errors"] = errors
    return res
