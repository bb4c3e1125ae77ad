"""C3D marker recordings: the five markers read from any take (with a marker map), and written.

Reading has two levels. :func:`read_c3d_points` gives every labelled point of a file as stored:
metres (from ``POINT:UNITS``), the file's own axes, ``(F, n, 3)``, NaN where the point was not
seen. :func:`read_marker_c3d` makes a :class:`MarkerRecording` of the five game markers
(``MARKERS`` order) in the game world frame, Y up:

- A marker is one label of the file or the mean of several (``head=LFHD+RFHD+LBHD+RBHD``); a
  mean marker is visible only in the frames where all its labels are. A marker the map does
  not name is the file's label of its own name (``left_hand``).
- A label ``LFHD`` also finds ``Derrick:LFHD`` (Motive and Nexus put the subject in front) when
  only one subject has it.
- The up axis is given (``up="y"`` or ``"z"``) or detected: the axis along which the head stands
  highest above the feet. A Z-up file is mapped ``(x, y, z) -> (x, z, -y)`` (right-handed,
  Y up). The floor is taken to be the file's zero height.
- The heading is left as recorded: where the player faced in the room is measured by the body
  calibration, not guessed here.

Writing (:func:`write_marker_c3d`) stores the five labels in metres, NaN where invisible, in the
game world frame (``POINT:Y_SCREEN = +Y``), through a temporary file in the same folder that is
flushed to disk and renamed over the target, so a power cut leaves the old file or the new one.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from clonemotion.atomicfile import replace_atomic
from clonemotion.errors import FileWriteError, MarkerFileError
from clonemotion.kinematics.markers import MARKERS
from clonemotion.tracking.frame import MarkerFrame

UNITS_M: dict[str, float] = {"m": 1.0, "dm": 0.1, "cm": 0.01, "mm": 0.001, "in": 0.0254,
                             "ft": 0.3048}
MarkerMap = str | Mapping[str, str | Sequence[str]]
# The label of the point whose X is each frame's own time, in recordings that keep it.
FRAME_TIME_LABEL = "FRAME_TIME"


@dataclass(frozen=True)
class MarkerRecording:
    """Five markers over time: ``t_s`` ``(F,)`` from 0 (or the times the file kept for its
    frames, see :func:`write_marker_c3d`), ``positions_m`` ``(F, 5, 3)`` in the
    world frame (NaN where invisible), ``visible`` ``(F, 5)``; ``labels`` are the file's labels
    that made each marker, ``up`` the file's up axis."""

    t_s: np.ndarray
    positions_m: np.ndarray
    visible: np.ndarray
    rate_hz: float
    labels: dict[str, tuple[str, ...]]
    up: str
    path: Path | None = None

    @property
    def frame_count(self) -> int:
        return len(self.t_s)

    def frame(self, k: int) -> MarkerFrame:
        return MarkerFrame(float(self.t_s[k]), self.positions_m[k], self.visible[k],
                           source_t_s=float(self.t_s[k]), sequence=k)


# C3D's parameter section (the format's "Parameter Section" chapter): a 4-byte header (byte 2
# the number of 512-byte blocks, byte 3 the processor: 84 Intel, 85 DEC, 86 MIPS), then records
# of name length and group id (signed bytes), the name, a signed 16-bit offset to the next record
# counted from itself; a parameter goes on with its type (-1 char, 1 byte, 2 int16, 4 float), its
# number of dimensions (at most 7), the dimensions, the data and a description.
_PROCESSORS = {84: "<", 85: "<", 86: ">"}
_TYPE_BYTES = {-1: 1, 1: 1, 2: 2, 4: 4}
_MAX_DIMENSIONS = 7


def _check_parameters(path: Path, data: bytes, file_bytes: int) -> None:
    """Refuse a parameter section whose records do not fit in it, or whose counts and data
    start are impossible, before the C3D library reads it (the library trusts the sizes it
    finds, and a damaged one can crash it)."""
    counts = _parameter_counts(path, data)
    blocks = (file_bytes + 511) // 512
    for (group, name), value in counts.items():
        if name in ("USED", "FRAMES", "DATA_START") and value < 0:
            raise MarkerFileError(path, f"cannot be read as C3D ({group}:{name} is {value})",
                                  hint="export it again as a C3D file")
    start_block = counts.get(("POINT", "DATA_START"))
    if start_block is not None and not 2 <= start_block <= blocks + 1:
        raise MarkerFileError(path, f"cannot be read as C3D (its data should start at block "
                              f"{start_block}, and the file has {blocks})",
                              hint="export it again as a C3D file")


def _parameter_counts(path: Path, data: bytes) -> dict[tuple[str, str], int]:
    """Walk the parameter section's records (checking that each fits) and give the scalar
    16-bit integers among them, by (group, name)."""

    def broken(problem: str) -> MarkerFileError:
        return MarkerFileError(path, f"cannot be read as C3D (its parameter section is "
                               f"damaged: {problem})", hint="export it again as a C3D file")

    if len(data) < 512 or data[1] != 0x50:
        raise broken("no C3D header") if len(data) >= 2 else broken("the file is empty")
    start = (data[0] - 1) * 512
    if data[0] < 1 or start + 4 > len(data):
        raise broken(f"it should start at block {data[0]}, past the end of the file")
    order = _PROCESSORS.get(data[start + 3])
    if order is None:
        raise broken(f"processor type {data[start + 3]}, not 84, 85 or 86")
    end = min(len(data), start + max(1, data[start + 2]) * 512)
    endian = "little" if order == "<" else "big"
    groups: dict[int, str] = {}
    found: dict[tuple[int, str], int] = {}
    at = start + 4
    while at + 2 <= end:
        name_length = abs(int.from_bytes(data[at:at + 1], "little", signed=True))
        group = int.from_bytes(data[at + 1:at + 2], "little", signed=True)
        if name_length == 0:
            break
        name = data[at + 2:at + 2 + name_length].decode("latin-1").strip().upper()
        offset_at = at + 2 + name_length
        if offset_at + 2 > end:
            raise broken(f"a record at byte {at} runs past the section's end")
        offset = int.from_bytes(data[offset_at:offset_at + 2], endian, signed=True)
        if offset < 0:
            raise broken(f"the record at byte {at} points back to byte {offset_at + offset}")
        # the last record's offset may point anywhere past the section (writers differ)
        following = min(offset_at + offset, len(data)) if offset else end
        body = offset_at + 2
        if group > 0:  # a parameter: its type, dimensions and data must fit before the next
            if body + 2 > following:
                raise broken(f"the parameter at byte {at} is cut short")
            kind = int.from_bytes(data[body:body + 1], "little", signed=True)
            dimensions = data[body + 1]
            # text without dimensions is not C3D (and crashes the library)
            if kind not in _TYPE_BYTES or dimensions > _MAX_DIMENSIONS \
                    or (kind == -1 and not dimensions):
                raise broken(f"the parameter at byte {at} has type {kind} and {dimensions} "
                             "dimensions")
            sizes = data[body + 2:body + 2 + dimensions]
            count = int(np.prod(np.frombuffer(sizes, np.uint8), dtype=np.int64)) \
                if dimensions else 1
            values_at = body + 2 + dimensions
            described_at = values_at + count * _TYPE_BYTES[kind]
            if described_at > following:
                raise broken(f"the parameter at byte {at} holds more data than its record")
            if kind == 2 and count == 1:
                found[group, name] = int.from_bytes(data[values_at:values_at + 2], endian,
                                                    signed=True)
        else:
            groups[-group] = name
            described_at = body
        # the description: its length, then its text, within the record
        if offset and (described_at >= following
                       or described_at + 1 + data[described_at] > following):
            raise broken(f"the description of the record at byte {at} runs past it")
        if not offset or following >= end:
            break
        at = following
    return {(groups.get(group, "?"), name): value for (group, name), value in found.items()}


def _load(path: Path):
    import ezc3d

    if not path.is_file():
        raise MarkerFileError(path, "no such file" if not path.exists() else "is not a file",
                              hint="check the path")
    try:
        with path.open("rb") as file:
            head = file.read(512)
            start = (head[0] - 1) * 512 if head else 0
            file.seek(0)
            # the header and parameter section (at most 255 blocks) are all the check reads
            _check_parameters(path, file.read(max(512, start + 255 * 512)),
                              path.stat().st_size)
    except OSError as error:
        raise MarkerFileError(path, f"cannot be read ({error.strerror or error})",
                              hint="check the file's permissions") from None
    try:
        return ezc3d.c3d(str(path))
    except (RuntimeError, OSError, ValueError, IndexError) as error:
        detail = str(error).split(", please")[0].strip() or type(error).__name__
        raise MarkerFileError(path, f"cannot be read as C3D ({detail})",
                              hint="export it again as a PC (Intel) C3D file") from None


def _parameter(c3d, path: Path, group: str, name: str) -> list:
    try:
        return list(c3d["parameters"][group][name]["value"])
    except KeyError:
        raise MarkerFileError(path, f"has no {group}:{name} parameter",
                              hint="export it again with point data") from None


def read_c3d_points(path: str | Path) -> tuple[tuple[str, ...], np.ndarray, float]:
    """Every labelled point of a C3D file: ``(labels, positions_m (F, n, 3), rate_hz)``.

    Metres, the file's own axes, NaN where a point was not seen. Raises
    :class:`MarkerFileError` naming the file when it cannot be read or its units are unknown.
    """
    path = Path(path)
    c3d = _load(path)
    units = [str(u).strip() for u in _parameter(c3d, path, "POINT", "UNITS")]
    unit = units[0] if units else ""
    if unit.lower() not in UNITS_M:
        raise MarkerFileError(path, f"POINT:UNITS is {unit!r}, a unit this reader does not "
                              "know", hint=f"expected one of {', '.join(UNITS_M)}")
    rates = _parameter(c3d, path, "POINT", "RATE")
    rate_hz = float(rates[0]) if rates else float("nan")
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise MarkerFileError(path, f"POINT:RATE is {rates!r}, not a positive frame rate")
    labels = tuple(str(label).strip() for label in _parameter(c3d, path, "POINT", "LABELS"))
    points = np.asarray(c3d["data"]["points"], dtype=float)
    if points.ndim != 3 or points.shape[2] == 0 or points.shape[1] == 0:
        raise MarkerFileError(path, "holds no point frames", hint="record or export again")
    positions = np.moveaxis(points[:3], 0, -1).transpose(1, 0, 2) * UNITS_M[unit.lower()]
    try:
        residuals = np.asarray(c3d["data"]["meta_points"]["residuals"], dtype=float)[0].T
        positions[residuals < 0] = np.nan
    except (KeyError, IndexError, ValueError):
        pass
    count = positions.shape[1]
    if len(labels) < count:  # unnamed points keep a name a map can use
        labels += tuple(f"*{i}" for i in range(len(labels), count))
    return labels[:count], positions, rate_hz


def parse_marker_map(text: MarkerMap, source: str | Path | None = None
                     ) -> dict[str, tuple[str, ...]]:
    """``head=LFHD+RFHD+LBHD+RBHD,left_hand=LFIN,...`` (or a mapping) as marker → labels.

    ``+`` means the mean of the labels; a marker left out keeps its own name as its label
    (``head`` is the file's label ``head``).
    """
    def fail(problem: str, hint: str | None = None) -> MarkerFileError:
        return MarkerFileError(source, f"marker map: {problem}", hint=hint)

    needed = f"give all of {', '.join(MARKERS)}, e.g. head=LFHD+RFHD,left_hand=LFIN,..."
    if isinstance(text, str):
        entries: list[tuple[str, str | Sequence[str]]] = []
        for part in (p.strip() for p in text.split(",")):
            if not part:
                continue
            name, equals, labels = part.partition("=")
            if not equals:
                raise fail(f"{part!r} is not marker=LABEL", needed)
            entries.append((name.strip(), labels))
    else:
        entries = list(text.items())
    found: dict[str, tuple[str, ...]] = {}
    for name, labels in entries:
        if name not in MARKERS:
            raise fail(f"unknown marker {name!r}", f"the markers are {', '.join(MARKERS)}")
        if name in found:
            raise fail(f"{name} is given twice")
        parts = labels.split("+") if isinstance(labels, str) else list(labels)
        parts = [str(p).strip() for p in parts]
        if not parts or any(not p for p in parts):
            raise fail(f"{name} has an empty label", "write labels joined by +, e.g. LFHD+RFHD")
        found[name] = tuple(parts)
    if not found:
        raise fail("names no marker", needed)
    # a marker the map leaves out keeps its own name as its label
    return {name: found.get(name, (name,)) for name in MARKERS}


def _find_label(wanted: str, labels: Sequence[str], path: Path) -> int:
    if wanted in labels:
        return labels.index(wanted)
    suffixed = [i for i, label in enumerate(labels) if label.rsplit(":", 1)[-1] == wanted]
    if len(suffixed) == 1:
        return suffixed[0]
    if suffixed:
        raise MarkerFileError(path, f"label {wanted!r} is ambiguous: "
                              f"{', '.join(labels[i] for i in suffixed)}",
                              hint="write the full label in the marker map")
    shown = ", ".join(labels[:60]) + (" ..." if len(labels) > 60 else "")
    raise MarkerFileError(path, f"has no label {wanted!r}",
                          hint="say which labels are the five markers with a marker map "
                          "(--marker-map, or the tracker.marker_map setting), e.g. "
                          f"head=LFHD+RFHD,left_hand=LFIN,...; its labels are {shown}")


def _detect_up(positions_m: np.ndarray, path: Path) -> str:
    """The axis (y or z, file axes) along which the head stands highest above the feet."""
    rises = (positions_m[:, :1] - positions_m[:, 3:5]).reshape(-1, 3)  # head - each foot
    rises = rises[np.isfinite(rises).all(axis=1)]
    rise = np.median(rises, axis=0) if len(rises) else np.full(3, -np.inf)
    rise = np.where(np.isfinite(rise), rise, -np.inf)
    axis = int(np.argmax(rise[1:])) + 1
    if not rise[axis] > 0.3:
        raise MarkerFileError(path, "cannot tell which axis is up: the head is not clearly above "
                              "the feet along Y or Z", hint="give the up axis (up='y' or 'z')")
    return "yz"[axis - 1]


def to_world(positions_m: np.ndarray, up: Literal["y", "z"]) -> np.ndarray:
    """File axes to the game world frame: Y up stays, Z up becomes ``(x, z, -y)``."""
    if up == "y":
        return np.array(positions_m, dtype=float)
    return np.stack([positions_m[..., 0], positions_m[..., 2], -positions_m[..., 1]], axis=-1)


def read_marker_c3d(path: str | Path, marker_map: MarkerMap | None = None,
                    up: Literal["y", "z"] | None = None) -> MarkerRecording:
    """The five markers of a C3D take in the game world frame (see the module docstring).

    Without ``marker_map`` the file must have the five labels themselves (``head``, ...).
    Raises :class:`MarkerFileError` naming the file for anything it cannot use.
    """
    path = Path(path)
    if up not in (None, "y", "z"):
        raise MarkerFileError(path, f"up axis {up!r} is neither 'y' nor 'z'")
    labels, points, rate_hz = read_c3d_points(path)
    mapping = parse_marker_map(marker_map, path) if marker_map is not None else {
        name: (name,) for name in MARKERS}
    positions = np.empty((points.shape[0], len(MARKERS), 3))
    for m, name in enumerate(MARKERS):
        columns = [_find_label(label, labels, path) for label in mapping[name]]
        positions[:, m] = points[:, columns].mean(axis=1)  # NaN unless all are seen
    axis = up or _detect_up(positions, path)
    positions = to_world(positions, axis)  # type: ignore[arg-type]
    visible = np.isfinite(positions).all(axis=2)
    positions[~visible] = np.nan
    used = {name: tuple(labels[_find_label(label, labels, path)] for label in mapping[name])
            for name in MARKERS}
    t_s = np.arange(len(positions)) / rate_hz
    if FRAME_TIME_LABEL in labels:
        t_s = points[:, labels.index(FRAME_TIME_LABEL), 0].astype(np.float64)
        if not (np.isfinite(t_s).all() and (np.diff(t_s) > 0).all()):
            raise MarkerFileError(path, f"its {FRAME_TIME_LABEL} times do not rise from frame "
                                  "to frame", hint="the recording is damaged")
    return MarkerRecording(t_s, positions, visible, rate_hz, used, axis, path)


def write_marker_c3d(path: str | Path, frames: Sequence[MarkerFrame], rate_hz: float, *,
                     frame_times: bool = False) -> None:
    """Write the frames as a C3D of the five markers (metres, world frame Y up, NaN invisible).

    With ``frame_times`` each frame's own time (``MarkerFrame.t_s``) is kept too, as the X of
    a sixth point labelled ``FRAME_TIME_LABEL``: C3D frames are otherwise evenly spaced, and a
    live tracker's are not. Other readers see it as one more (odd) marker.

    Crash-safe: a temporary file beside the target is flushed and renamed over it. Raises
    :class:`FileWriteError` naming the file when it cannot be written.
    """
    import ezc3d

    _mend_mask_leak(ezc3d)
    target = Path(path)
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise FileWriteError(f"cannot write {target}: the rate {rate_hz} is not positive")
    if len(frames) == 0:
        raise FileWriteError(f"cannot write {target}: there are no frames to record")
    if not target.parent.is_dir():
        raise FileWriteError(f"cannot write {target}: the folder {target.parent} does not exist")
    positions = np.stack([frame.positions_m for frame in frames])  # (F, 5, 3), NaN invisible
    labels = list(MARKERS)
    if frame_times:
        times = np.zeros((len(frames), 1, 3))
        times[:, 0, 0] = [frame.t_s for frame in frames]
        positions = np.concatenate([positions, times], axis=1)
        labels.append(FRAME_TIME_LABEL)
    points = np.ones((4, len(labels), len(frames)))
    points[:3] = positions.transpose(2, 1, 0)
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [float(rate_hz)]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = labels
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["m"]
    c3d.add_parameter("POINT", "X_SCREEN", "+X")
    c3d.add_parameter("POINT", "Y_SCREEN", "+Y")
    c3d["data"]["points"] = points
    # ezc3d adds ".c3d" to any other name it is given
    replace_atomic(target, lambda temporary: c3d.write(str(temporary)), suffix=".tmp.c3d")


def _mend_mask_leak(ezc3d) -> None:
    """ezc3d (1.7.2 and before) hands its C++ side the points' camera masks, a bool array it
    insists on, to be converted to doubles, and never frees the converted copy
    (pyomeca/ezc3d#404): 336 bytes a frame of every file written, 3.6 MB a 3-minute play,
    for as long as the cabinet runs (found by scripts/soak.py). Given doubles already, it
    converts nothing and keeps nothing. Done once, on ezc3d's own class."""
    swig_c3d = ezc3d.ezc3d.c3d
    if getattr(swig_c3d.import_numpy_data, "_masks_as_doubles", False):
        return
    importer = swig_c3d.import_numpy_data

    def import_numpy_data(self, points, residuals, camera_masks, analogs, rotations):
        return importer(self, points, residuals, np.asarray(camera_masks, dtype=np.float64),
                        analogs, rotations)

    import_numpy_data._masks_as_doubles = True
    swig_c3d.import_numpy_data = import_numpy_data
