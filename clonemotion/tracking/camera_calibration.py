"""The camera calibration file (``cameras.toml``): every tracking camera's lens and pose.

Written by ``clonemotion calibrate cameras`` (atomically: a power cut leaves the old file or
the new one), read by the camera source. Its format, version 1::

    version = 1
    date = "2026-12-16T22:00:00+00:00"      # when the calibration was made (ISO 8601)

    [board]                                  # the ChArUco board it was made with
    squares = [7, 5]
    square_m = 0.11
    marker_m = 0.085
    dictionary = "DICT_4X4_50"

    [[camera]]                               # one table per camera, in the cameras' order
    name = "left"                            # unique, not empty
    source = 0                               # camera index, or a device path / video / folder
    image_size = [640, 480]                  # width, height in pixels
    matrix = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]
    distortion = [k1, k2, p1, p2, k3]        # OpenCV's order; 4, 5, 8, 12 or 14 numbers
    rotation = [[...], [...], [...]]         # x_cam = rotation @ x_world + translation_m
    translation_m = [x, y, z]
    reprojection_px = 0.12                   # RMS of the lens fit
    floor_reprojection_px = 0.15             # RMS of the board on the floor (the pose)
    views = 20                               # pictures the lens fit used
    date = "2026-12-16T21:58:00+00:00"       # when this camera was calibrated

The world is the game's (Y up, floor Y = 0, the player facing -Z); conventions of the numbers
are :class:`~clonemotion.tracking.camera_model.CameraModel`'s. Any fault in a file (not TOML,
cut short, a missing or mistyped key, a number out of place, a matrix that is not a rotation)
raises :class:`~clonemotion.errors.CalibrationError` naming the file, the camera and the key,
and saying to run the calibration again; nothing else escapes.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import tomlkit

from clonemotion.atomicfile import write_atomic
from clonemotion.errors import CalibrationError
from clonemotion.tracking.camera_model import CameraModel
from clonemotion.tracking.charuco import DICTIONARY_NAME, BoardSpec

VERSION = 1
CAMERA_KEYS = ("name", "source", "image_size", "matrix", "distortion", "rotation",
               "translation_m", "reprojection_px", "floor_reprojection_px", "views", "date")
TOP_KEYS = ("version", "date", "board", "camera")
BOARD_KEYS = ("squares", "square_m", "marker_m", "dictionary")
DISTORTION_LENGTHS = (4, 5, 8, 12, 14)
ROTATION_TOLERANCE = 1e-4  # hand-edited or rounded rotations are made orthonormal again
AGAIN = "run `clonemotion calibrate cameras` again"


@dataclass(frozen=True)
class CalibratedCamera:
    """One camera as the calibration file keeps it: the model and how it was made."""

    model: CameraModel
    source: int | str
    reprojection_px: float
    floor_reprojection_px: float
    views: int
    date: datetime


@dataclass(frozen=True)
class CameraCalibration:
    """A whole calibration file."""

    cameras: tuple[CalibratedCamera, ...]
    board: BoardSpec
    date: datetime

    @property
    def models(self) -> list[CameraModel]:
        return [camera.model for camera in self.cameras]


def _now() -> datetime:
    return datetime.now(UTC).replace(microsecond=0)


def camera_calibration_text(cameras: Sequence[CalibratedCamera], board: BoardSpec,
                            date: datetime | None = None) -> str:
    """The TOML of a calibration file (numbers written in full: they read back bit for bit)."""
    if not cameras:
        raise CalibrationError("a camera calibration needs at least one camera")
    names = [camera.model.name for camera in cameras]
    if len(set(names)) != len(names) or not all(names):
        raise CalibrationError(f"camera names must be unique and not empty: {names}")
    document = tomlkit.document()
    document.add(tomlkit.comment("Tracking cameras, written by `clonemotion calibrate "
                                 "cameras`."))
    document.add(tomlkit.comment("World: Y up, floor Y = 0, the player faces -Z. x_cam = "
                                 "rotation @ x_world + translation_m"))
    document.add(tomlkit.comment("(metres); OpenCV's pinhole model and distortion order."))
    document.add("version", VERSION)
    document.add("date", (date or _now()).isoformat())
    table = tomlkit.table()
    table.add("squares", list(board.squares))
    table.add("square_m", float(board.square_m))
    table.add("marker_m", float(board.marker_m))
    table.add("dictionary", DICTIONARY_NAME)
    document.add("board", table)
    array = tomlkit.aot()
    for camera in cameras:
        model = camera.model
        entry = tomlkit.table()
        entry.add("name", model.name)
        entry.add("source", camera.source)
        entry.add("image_size", [int(v) for v in model.image_size])
        entry.add("matrix", [[float(v) for v in row] for row in model.matrix])
        entry.add("distortion", [float(v) for v in model.distortion])
        entry.add("rotation", [[float(v) for v in row] for row in model.rotation])
        entry.add("translation_m", [float(v) for v in model.translation_m])
        entry.add("reprojection_px", float(camera.reprojection_px))
        entry.add("floor_reprojection_px", float(camera.floor_reprojection_px))
        entry.add("views", int(camera.views))
        entry.add("date", camera.date.isoformat())
        centre = model.centre_m
        entry.add(tomlkit.comment(f"at x {centre[0]:.3f}, y {centre[1]:.3f}, z {centre[2]:.3f}"
                                  " m in the world"))
        array.append(entry)
    document.add("camera", array)
    return tomlkit.dumps(document)


def write_camera_calibration(path: str | Path, cameras: Sequence[CalibratedCamera],
                             board: BoardSpec, date: datetime | None = None) -> None:
    """Write the calibration file atomically (raises FileWriteError naming the file)."""
    write_atomic(path, camera_calibration_text(cameras, board, date))


def read_camera_calibration(path: str | Path) -> list[CameraModel]:
    """Every camera of a calibration file, in its order; :class:`CalibrationError` naming the
    file and the fault for anything wrong with it."""
    return read_camera_calibration_file(path).models


def read_camera_calibration_file(path: str | Path) -> CameraCalibration:
    """The whole calibration file: cameras with their sources and errors, board, date."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CalibrationError(f"{path}: no camera calibration file here ({AGAIN}, or set "
                               "camera.calibration_file)") from None
    except (OSError, UnicodeDecodeError) as error:
        raise CalibrationError(f"{path}: the camera calibration cannot be read ({error}); "
                               f"{AGAIN}") from None
    return parse_camera_calibration(text, path)


class _Fault(Exception):
    """Something wrong at one place of the file (turned into a CalibrationError)."""


def parse_camera_calibration(text: str, path: str | Path = "<cameras>") -> CameraCalibration:
    """A calibration file's text; ``path`` names it in errors."""
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise CalibrationError(f"{path}: not a camera calibration file: not valid TOML "
                               f"({error}); {AGAIN}") from None
    try:
        return _parse(document)
    except _Fault as fault:
        raise CalibrationError(f"{path}: {fault}; {AGAIN}") from None


def _parse(document: dict) -> CameraCalibration:
    _keys(document, TOP_KEYS, "the file")
    version = document["version"]
    if version != VERSION or isinstance(version, bool):
        raise _Fault(f"version {version!r} is not one this game reads ({VERSION})")
    date = _date(document["date"], "date")
    board_table = _keys(document["board"], BOARD_KEYS, "[board]")
    if board_table["dictionary"] != DICTIONARY_NAME:
        raise _Fault(f"[board] dictionary {board_table['dictionary']!r}: only "
                     f"{DICTIONARY_NAME} boards are read")
    squares = _integers(board_table["squares"], 2, "[board] squares")
    try:
        board = BoardSpec((squares[0], squares[1]),
                          _number(board_table["square_m"], "[board] square_m"),
                          _number(board_table["marker_m"], "[board] marker_m"))
    except CalibrationError as error:
        raise _Fault(f"[board]: {error}") from None
    entries = document["camera"]
    if not isinstance(entries, list) or not entries:
        raise _Fault("it holds no [[camera]]")
    cameras = []
    for index, entry in enumerate(entries, 1):
        cameras.append(_camera(entry, index))
    names = [camera.model.name for camera in cameras]
    twice = sorted({name for name in names if names.count(name) > 1})
    if twice:
        raise _Fault(f"camera name(s) {', '.join(twice)} given twice")
    return CameraCalibration(tuple(cameras), board, date)


def _camera(entry: object, index: int) -> CalibratedCamera:
    where = f"[[camera]] {index}"
    table = _keys(entry, CAMERA_KEYS, where)
    name = table["name"]
    if not isinstance(name, str) or not name.strip():
        raise _Fault(f"{where}: name must be a non-empty string")
    where = f"camera {name!r}"
    source = table["source"]
    if isinstance(source, bool) or not isinstance(source, int | str) or source == "" \
            or (isinstance(source, int) and source < 0):
        raise _Fault(f"{where}: source must be a camera index (0 or more) or a path")
    width, height = _integers(table["image_size"], 2, f"{where} image_size")
    if width <= 0 or height <= 0:
        raise _Fault(f"{where}: image_size must be positive, not {width} x {height}")
    matrix = _array(table["matrix"], (3, 3), f"{where} matrix")
    if not (matrix[0, 0] > 0 and matrix[1, 1] > 0 and np.allclose(matrix[2], [0, 0, 1])
            and matrix[1, 0] == 0 and matrix[0, 1] >= -abs(matrix[0, 0])):
        raise _Fault(f"{where}: matrix must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with "
                     "positive focal lengths")
    distortion = _vector(table["distortion"], f"{where} distortion")
    if len(distortion) not in DISTORTION_LENGTHS:
        raise _Fault(f"{where}: distortion must have "
                     f"{', '.join(map(str, DISTORTION_LENGTHS))} numbers, not "
                     f"{len(distortion)}")
    rotation = _rotation(_array(table["rotation"], (3, 3), f"{where} rotation"), where)
    translation = _array(table["translation_m"], (3,), f"{where} translation_m")
    reprojection = _number(table["reprojection_px"], f"{where} reprojection_px")
    floor_reprojection = _number(table["floor_reprojection_px"],
                                 f"{where} floor_reprojection_px")
    if reprojection < 0 or floor_reprojection < 0:
        raise _Fault(f"{where}: reprojection errors cannot be negative")
    views = table["views"]
    if isinstance(views, bool) or not isinstance(views, int) or views < 0:
        raise _Fault(f"{where}: views must be a whole number (0 or more)")
    date = _date(table["date"], f"{where} date")
    try:
        model = CameraModel(name, (width, height), matrix, distortion, rotation, translation)
    except ValueError as error:  # the model's own checks, in case they are stricter
        raise _Fault(f"{where}: {error}") from None
    return CalibratedCamera(model, source, reprojection, floor_reprojection, views, date)


def _keys(table: object, names: tuple[str, ...], where: str) -> dict:
    if not isinstance(table, dict):
        raise _Fault(f"{where} must be a table of {', '.join(names)}")
    missing = [name for name in names if name not in table]
    unknown = sorted(set(table) - set(names))
    if missing or unknown:
        raise _Fault(f"{where} must give exactly {', '.join(names)}"
                     + (f"; missing {', '.join(missing)}" if missing else "")
                     + (f"; unknown {', '.join(unknown)}" if unknown else ""))
    return table


def _number(value: object, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) \
            or not math.isfinite(value):
        raise _Fault(f"{where} must be a number, not {value!r}")
    return float(value)


def _integers(value: object, count: int, where: str) -> list[int]:
    if not isinstance(value, list) or len(value) != count \
            or not all(isinstance(v, int) and not isinstance(v, bool) for v in value):
        raise _Fault(f"{where} must be {count} whole numbers, not {value!r}")
    return value


def _vector(value: object, where: str) -> np.ndarray:
    if not isinstance(value, list):
        raise _Fault(f"{where} must be a list of numbers, not {value!r}")
    return np.array([_number(v, where) for v in value], dtype=float)


def _array(value: object, shape: tuple[int, ...], where: str) -> np.ndarray:
    text = " x ".join(map(str, shape))
    if len(shape) == 1:
        vector = _vector(value, where)
        if vector.shape != shape:
            raise _Fault(f"{where} must be {shape[0]} numbers, not {len(vector)}")
        return vector
    if not isinstance(value, list) or len(value) != shape[0]:
        raise _Fault(f"{where} must be {text} numbers (a list of {shape[0]} rows)")
    return np.vstack([_array(row, shape[1:], where) for row in value])


def _rotation(matrix: np.ndarray, where: str) -> np.ndarray:
    if not np.allclose(matrix @ matrix.T, np.eye(3), atol=ROTATION_TOLERANCE) \
            or np.linalg.det(matrix) < 0:
        raise _Fault(f"{where}: rotation is not a rotation matrix (orthonormal, determinant "
                     "+1)")
    u, _, vt = np.linalg.svd(matrix)
    return u @ vt


def _date(value: object, where: str) -> datetime:
    if isinstance(value, datetime):  # a TOML date-time written bare
        return value
    if not isinstance(value, str):
        raise _Fault(f"{where} must be an ISO 8601 date and time, not {value!r}")
    try:
        return datetime.fromisoformat(value)
    except ValueError:
        raise _Fault(f"{where} {value!r} is not an ISO 8601 date and time") from None
