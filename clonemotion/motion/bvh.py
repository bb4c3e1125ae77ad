"""BVH (Biovision Hierarchy) motion files: reading and writing.

What the reader accepts, beyond the common case:

- any rotation order per joint (``Zrotation Xrotation Yrotation`` = intrinsic ``"ZXY"``, i.e.
  scipy's upper-case order), one to three rotation channels in any position of the list;
- translation channels on any joint: on a non-root joint they replace its OFFSET, frame by
  frame (Bandai Namco's files have six channels everywhere);
- End Sites, kept as end-point joints named ``<parent>_end`` (they are hand and foot tips);
- CRLF or LF line endings, tabs, names with spaces;
- file units: metres, centimetres, millimetres, inches, CMU's units (0.0254 / 0.45 m) or a
  number of metres per unit; ``"auto"`` guesses from the body's size (see :func:`guess_unit`);
- ``Frame Time`` as written (never assumed), and an option to drop frame 0, which the CMU
  (Hahne) conversions add as a T-pose that is not part of the take.

Every problem raises :class:`~clonemotion.errors.BVHError` naming the file, the line and what
was expected.
"""

from __future__ import annotations

import io
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from clonemotion.atomicfile import write_atomic
from clonemotion.errors import BVHError, MotionError
from clonemotion.kinematics import Skeleton, quats_to_euler
from clonemotion.kinematics.rotations import euler_components_to_quats
from clonemotion.motion.motion import Motion
from clonemotion.motion.numbers import InvalidNumber, parse_numbers

#: Metres per file unit for the units a BVH file may be written in.
UNITS_M: dict[str, float] = {
    "m": 1.0,
    "cm": 0.01,
    "mm": 0.001,
    "inch": 0.0254,
    "cmu": 0.0254 / 0.45,
}

_POSITION_CHANNELS = {"xposition": 0, "yposition": 1, "zposition": 2}
_ROTATION_CHANNELS = {"xrotation": "X", "yrotation": "Y", "zrotation": "Z"}
_CHANNEL_NAMES = {**{k: k[0].upper() + "position" for k in _POSITION_CHANNELS},
                  **{k: k[0].upper() + "rotation" for k in _ROTATION_CHANNELS}}
_TYPICAL_SPAN_M = 1.7  # finger-tip to finger-tip or toe to head of an adult
_MOTION_LINE = re.compile(rb"^[ \t]*MOTION[ \t]*\r?$", re.MULTILINE | re.IGNORECASE)


@dataclass(frozen=True, eq=False)
class BVHFile:
    """A BVH file as read: the motion in metres and what the file itself said."""

    motion: Motion
    channels: tuple[tuple[str, ...], ...]
    unit: str
    unit_m: float
    unit_guessed: bool
    dropped_first_frame: bool
    source: str


def guess_unit(skeleton_in_file_units: Skeleton) -> str:
    """The unit that makes the skeleton's span (longest path between two joints through the
    hierarchy, about a person's arm span or height) closest to an adult's 1.7 m.

    The candidate units are at least 2.2 times apart, so a child or a very tall dancer still
    lands on the right one.
    """
    span = _tree_span(skeleton_in_file_units)
    if span <= 0:
        return "m"
    return min(UNITS_M, key=lambda name: abs(math.log(span * UNITS_M[name] / _TYPICAL_SPAN_M)))


def _tree_span(skeleton: Skeleton) -> float:
    lengths = skeleton.bone_lengths_m
    reach = np.zeros(skeleton.joint_count)  # longest path from each joint down to a leaf
    span = 0.0
    for joint in range(skeleton.joint_count - 1, -1, -1):
        downward = sorted((reach[c] + lengths[c] for c in skeleton.children[joint]), reverse=True)
        reach[joint] = downward[0] if downward else 0.0
        span = max(span, sum(downward[:2]))
    return float(span)


def _shown(token: str, limit: int = 40) -> str:
    """A token as an error message quotes it: repr, cut short (binary files make long ones)."""
    text = repr(token)
    return text if len(text) <= limit else text[:limit] + "…'"


class _Tokens:
    """Whitespace tokens of the header with their line numbers, for error messages."""

    def __init__(self, text: str, source: str) -> None:
        self.source = source
        self.items = [(token, number) for number, line in enumerate(text.split("\n"), start=1)
                      for token in line.split()]
        self.position = 0
        self.last_line = text.count("\n") + 1

    def error(self, problem: str, line: int | None = None) -> BVHError:
        if line is None:
            line = (self.items[self.position][1] if self.position < len(self.items)
                    else self.last_line)
        return BVHError(self.source, problem, line=line)

    def peek(self) -> str | None:
        return self.items[self.position][0] if self.position < len(self.items) else None

    def take(self, expected: str) -> tuple[str, int]:
        if self.position >= len(self.items):
            raise self.error(f"the file ends where {expected} was expected; it is truncated")
        item = self.items[self.position]
        self.position += 1
        return item

    def keyword(self, word: str) -> int:
        token, line = self.take(repr(word))
        if token.upper() != word.upper():
            raise self.error(f"expected {word!r}, found {_shown(token)}", line)
        return line

    def number(self, what: str) -> float:
        token, line = self.take(what)
        try:
            value = float(token)
        except ValueError:
            raise self.error(f"expected {what}, found {_shown(token)}", line) from None
        if not math.isfinite(value):
            raise self.error(f"expected {what}, found {_shown(token)}", line)
        return value

    def count(self, what: str) -> int:
        token, line = self.take(what)
        if not (token.isascii() and token.isdigit()):  # "²" is a digit to str.isdigit
            raise self.error(f"expected {what} (a whole number), found {_shown(token)}", line)
        return int(token)

    def name(self, what: str) -> str:
        """The rest of the line (names may contain spaces), without a trailing '{'."""
        token, line = self.take(what)
        if token == "{":
            raise self.error(f"expected {what} before '{{'", line)
        parts = [token]
        while (self.position < len(self.items) and self.items[self.position][1] == line
               and self.items[self.position][0] != "{"):
            parts.append(self.items[self.position][0])
            self.position += 1
        return " ".join(parts)


@dataclass
class _Hierarchy:
    names: list[str]
    parents: list[int]
    offsets: list[tuple[float, float, float]]
    is_end: list[bool]
    channels: list[tuple[str, ...]]


def _parse_hierarchy(tokens: _Tokens) -> _Hierarchy:
    tree = _Hierarchy([], [], [], [], [])
    tokens.keyword("HIERARCHY")
    tokens.keyword("ROOT")
    _parse_joint(tokens, tree, parent=-1)
    if tokens.peek() is not None:
        token = tokens.peek()
        if token.upper() == "ROOT":
            raise tokens.error("a second ROOT: CloneMotion reads one skeleton per file; "
                               "export each character to its own file")
        raise tokens.error(f"expected 'MOTION' after the hierarchy, found {_shown(token)}")
    return tree


def _parse_offset(tokens: _Tokens) -> tuple[float, float, float]:
    tokens.keyword("OFFSET")
    return (tokens.number("the OFFSET's x"), tokens.number("the OFFSET's y"),
            tokens.number("the OFFSET's z"))


def _parse_joint(tokens: _Tokens, tree: _Hierarchy, parent: int) -> None:
    name = tokens.name("a joint name")
    name_line = tokens.items[tokens.position - 1][1]
    if name in tree.names:
        raise tokens.error(f"joint name {name!r} is used twice; joint names must be unique",
                           name_line)
    index = len(tree.names)
    tree.names.append(name)
    tree.parents.append(parent)
    tree.is_end.append(False)
    tokens.keyword("{")
    tree.offsets.append(_parse_offset(tokens))
    channels: tuple[str, ...] = ()
    if tokens.peek() is not None and tokens.peek().upper() == "CHANNELS":
        tokens.keyword("CHANNELS")
        channel_line = tokens.items[tokens.position - 1][1]
        count = tokens.count("the number of channels")
        if count > 6:
            raise tokens.error(f"joint {name!r} has {count} channels; at most 6 exist",
                               channel_line)
        found = []
        for _ in range(count):
            token, line = tokens.take("a channel name")
            key = token.lower()
            if key not in _CHANNEL_NAMES:
                raise tokens.error(
                    f"expected a channel name (Xposition … Zrotation), found {_shown(token)}; "
                    f"the CHANNELS line says {count} channels follow", line)
            if _CHANNEL_NAMES[key] in found:
                raise tokens.error(f"channel {token!r} appears twice for joint {name!r}", line)
            found.append(_CHANNEL_NAMES[key])
        channels = tuple(found)
    tree.channels.append(channels)
    while True:
        token = tokens.peek()
        if token is None:
            raise tokens.error(f"the file ends inside joint {name!r}; it is truncated")
        upper = token.upper()
        if upper == "JOINT":
            tokens.take("JOINT")
            _parse_joint(tokens, tree, parent=index)
        elif upper == "END":
            tokens.take("End Site")
            tokens.keyword("Site")
            tokens.keyword("{")
            offset = _parse_offset(tokens)
            tokens.keyword("}")
            end_name = f"{name}_end"
            suffix = 2
            while end_name in tree.names:
                end_name = f"{name}_end{suffix}"
                suffix += 1
            tree.names.append(end_name)
            tree.parents.append(index)
            tree.offsets.append(offset)
            tree.is_end.append(True)
            tree.channels.append(())
        elif token == "}":
            tokens.take("}")
            return
        else:
            raise tokens.error(f"expected 'JOINT', 'End Site' or '}}' in joint {name!r}, "
                               f"found {_shown(token)}")


def _decode(data: bytes) -> str:
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def _motion_header(data: bytes, start: int, first_line: int, source: str
                   ) -> tuple[int, float, int, int]:
    """Frames, frames per second, and where (byte, line) the frame numbers begin."""
    lines = []
    position, line_number = start, first_line
    while len(lines) < 2:
        end = data.find(b"\n", position)
        end = len(data) if end < 0 else end
        text = _decode(data[position:end]).strip()
        if text:
            lines.append((text, line_number))
        elif end >= len(data):
            what = "'Frames:'" if not lines else "'Frame Time:'"
            raise BVHError(source, f"the file ends where {what} was expected; it is truncated",
                           line=line_number)
        position, line_number = end + 1, line_number + 1
    (frames_text, frames_line), (time_text, time_line) = lines
    match = re.fullmatch(r"Frames\s*:\s*(\S+)", frames_text, re.IGNORECASE)
    if not match or not match.group(1).isdigit():
        raise BVHError(source, f"expected 'Frames: <count>', found {_shown(frames_text)}",
                       line=frames_line)
    frames = int(match.group(1))
    match = re.fullmatch(r"Frame\s+Time\s*:\s*(\S+)", time_text, re.IGNORECASE)
    frame_time = _finite_float(match.group(1)) if match else None
    if frame_time is None or frame_time <= 0:
        raise BVHError(source, f"expected 'Frame Time: <seconds>' with a positive time, found "
                       f"{_shown(time_text)}", line=time_line)
    if frames == 0:
        raise BVHError(source, "the file has no frames ('Frames: 0'); export the take again",
                       line=frames_line)
    return frames, _frame_rate(match.group(1), frame_time), position, line_number


def _frame_rate(written: str, frame_time: float) -> float:
    """Frames per second from a printed frame time: ``.0083333`` is 1/120 rounded to seven
    decimals, so the rate is 120, not 120.0005 (which would drift 0.15 s over a song)."""
    rate = 1.0 / frame_time
    whole = round(rate)
    decimals = len(written.split(".")[1]) if "." in written and "e" not in written.lower() else 0
    # Only a time printed to five or more decimals is taken as rounded; "0.03" means 33.3 fps.
    if whole > 0 and decimals >= 5 and abs(1.0 / whole - frame_time) <= 0.5 * 10.0 ** -decimals:
        return float(whole)
    return rate


def _finite_float(text: str) -> float | None:
    try:
        value = float(text)
    except ValueError:
        return None
    return value if math.isfinite(value) else None


def _frame_values(body: bytes, frames: int, channel_count: int, first_line: int,
                  source: str) -> np.ndarray:
    try:
        values = parse_numbers(body)
    except InvalidNumber as bad:
        line = first_line + body.count(b"\n", 0, bad.offset)
        raise BVHError(source, f"expected a number in the frame data, found "
                       f"{_shown(bad.token.decode('latin-1'))}", line=line) from None
    if values.size != frames * channel_count:
        raise _count_error(body, frames, channel_count, first_line, source)
    return values.reshape(frames, channel_count)


def _count_error(body: bytes, frames: int, channel_count: int, first_line: int,
                 source: str) -> BVHError:
    """The precise complaint for frame data that does not hold frames × channels numbers."""
    seen, last_line = 0, first_line
    for number, line in enumerate(body.split(b"\n"), start=first_line):
        width = len(line.split())
        if width == 0:
            continue
        seen, last_line = seen + 1, number
        if seen > frames:
            return BVHError(source, f"frame data goes on past the {frames} frames that "
                            "'Frames:' promises", line=number,
                            hint="fix the 'Frames:' count or remove the extra lines")
        if width != channel_count:
            return BVHError(source, f"frame {seen} has {width} numbers, but the hierarchy "
                            f"declares {channel_count} channels", line=number,
                            hint="the file is damaged or was cut off; export it again")
    return BVHError(source, f"the file ends after {seen} of the {frames} frames that "
                    "'Frames:' promises; it is truncated", line=last_line,
                    hint="copy or export the file again")


def parse_bvh(data: bytes, *, source: str = "<data>", unit: str | float = "auto",
              drop_first_frame: bool = False) -> BVHFile:
    """Read a BVH file's bytes; see the module docstring for what is accepted."""
    found = _MOTION_LINE.search(data)
    header_end = found.start() if found else len(data)
    tokens = _Tokens(_decode(data[:header_end]), source)
    if not tokens.items:
        raise BVHError(source, "the file is empty or not a BVH file (no HIERARCHY)", line=1)
    tree = _parse_hierarchy(tokens)
    if found is None:
        raise BVHError(source, "no 'MOTION' section after the hierarchy; the file is "
                       "truncated", line=tokens.last_line)
    motion_line = data.count(b"\n", 0, found.start()) + 1
    frames, fps, body_start, body_line = _motion_header(
        data, found.end() + 1, motion_line + 1, source)
    channel_count = sum(len(c) for c in tree.channels)
    values = _frame_values(data[body_start:], frames, channel_count, body_line, source)
    if drop_first_frame:
        if frames < 2:
            raise BVHError(source, "cannot drop frame 0 of a one-frame file", line=motion_line)
        values = values[1:]

    skeleton = Skeleton(tuple(tree.names), np.array(tree.parents), np.array(tree.offsets),
                        np.array(tree.is_end))
    unit_name, unit_m, guessed = _resolve_unit(unit, skeleton, source)
    return BVHFile(
        motion=_build_motion(skeleton.scaled(unit_m), tree.channels, values, unit_m,
                             fps),
        channels=tuple(tree.channels), unit=unit_name, unit_m=unit_m, unit_guessed=guessed,
        dropped_first_frame=drop_first_frame, source=source)


def _resolve_unit(unit: str | float, skeleton: Skeleton, source: str
                  ) -> tuple[str, float, bool]:
    if isinstance(unit, str):
        if unit == "auto":
            name = guess_unit(skeleton)
            return name, UNITS_M[name], True
        if unit in UNITS_M:
            return unit, UNITS_M[unit], False
        raise BVHError(source, f"unknown unit {unit!r}",
                       hint=f"use one of {', '.join(UNITS_M)}, 'auto' or metres per unit")
    scale = float(unit)
    if not (math.isfinite(scale) and scale > 0):
        raise BVHError(source, f"the unit must be a positive number of metres, not {unit!r}")
    return "custom", scale, False


def _build_motion(skeleton: Skeleton, channels: Sequence[tuple[str, ...]], values: np.ndarray,
                  unit_m: float, fps: float) -> Motion:
    frames, joints = len(values), skeleton.joint_count
    by_channel = np.ascontiguousarray(values.T)  # (channels, frames): each channel contiguous
    quats = np.zeros((4, joints, frames))  # components first; Motion gets a frames-first view
    quats[3] = 1.0
    root_positions = np.repeat(skeleton.offsets_m[:1], frames, axis=0)
    joint_offsets = None
    by_order: dict[str, tuple[list[int], list[list[int]]]] = {}
    column = 0
    for joint, joint_channels in enumerate(channels):
        order, rotation_columns = "", []
        for name in joint_channels:
            key = name.lower()
            if key in _ROTATION_CHANNELS:
                order += _ROTATION_CHANNELS[key]
                rotation_columns.append(column)
            else:
                axis = _POSITION_CHANNELS[key]
                if joint == 0:
                    root_positions[:, axis] = by_channel[column] * unit_m
                else:
                    if joint_offsets is None:
                        joint_offsets = np.repeat(skeleton.offsets_m[None], frames, axis=0)
                    joint_offsets[:, joint, axis] = by_channel[column] * unit_m
            column += 1
        if order:
            members = by_order.setdefault(order, ([], []))
            members[0].append(joint)
            members[1].append(rotation_columns)
    for order, (members, columns) in by_order.items():
        angles = np.radians(by_channel[np.array(columns).T])  # (len(order), joints, frames)
        quats[:, members] = euler_components_to_quats(angles, order)
    return Motion(skeleton, fps, root_positions, quats.transpose(2, 1, 0), joint_offsets)


def read_bvh(path: str | Path, *, unit: str | float = "auto",
             drop_first_frame: bool = False) -> BVHFile:
    """Read a BVH file from disk; see :func:`parse_bvh`."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise BVHError(path, "no such file", hint="check the path") from None
    except IsADirectoryError:
        raise BVHError(path, "is a folder, not a BVH file") from None
    except OSError as error:
        raise BVHError(path, f"cannot be read: {error.strerror}") from None
    return parse_bvh(data, source=str(path), unit=unit, drop_first_frame=drop_first_frame)


def load_bvh(path: str | Path, *, unit: str | float = "auto",
             drop_first_frame: bool = False) -> Motion:
    """The motion of a BVH file, in metres and seconds."""
    return read_bvh(path, unit=unit, drop_first_frame=drop_first_frame).motion


def _layout(motion: Motion, channels: Sequence[tuple[str, ...]] | None,
            rotation_order: str) -> list[tuple[str, ...]]:
    """The channels to write per joint: the given layout where it can hold the motion."""
    skeleton = motion.skeleton
    default_rotation = tuple(f"{axis}rotation" for axis in rotation_order.upper())
    moving = (np.zeros(skeleton.joint_count, dtype=bool) if motion.joint_offsets_m is None
              else np.any(np.abs(motion.joint_offsets_m - skeleton.offsets_m) > 1e-12,
                          axis=(0, 2)))
    layout = []
    for joint in range(skeleton.joint_count):
        if skeleton.is_end[joint]:
            layout.append(())
            continue
        given = channels[joint] if channels is not None else ()
        rotation = tuple(c for c in given if c.lower() in _ROTATION_CHANNELS)
        position = tuple(c for c in given if c.lower() in _POSITION_CHANNELS)
        if len(rotation) != 3:
            rotation = default_rotation
        if (joint == 0 or moving[joint]) and len(position) != 3:
            position = ("Xposition", "Yposition", "Zposition")
        layout.append(position + rotation)
    return layout


def format_bvh(motion: Motion, *, unit: str | float = "cm",
               channels: Sequence[tuple[str, ...]] | None = None,
               rotation_order: str = "ZXY") -> str:
    """BVH text for ``motion``: positions in ``unit``, rotations as intrinsic Euler angles in
    degrees, in ``channels`` (a layout as read) where given, else root translation plus
    ``rotation_order`` everywhere and translations where joints slide."""
    skeleton = motion.skeleton
    if any(skeleton.is_end[p] for p in skeleton.parents[1:]):
        raise MotionError("an end point cannot have children in a BVH file")
    if channels is not None and len(channels) != skeleton.joint_count:
        raise MotionError(f"the channel layout names {len(channels)} joints, the motion has "
                          f"{skeleton.joint_count}")
    if isinstance(unit, str) and unit not in UNITS_M:
        raise MotionError(f"cannot write in unit {unit!r}; use one of {', '.join(UNITS_M)} or "
                          "metres per unit")
    unit_m = UNITS_M[unit] if isinstance(unit, str) else float(unit)
    if not (math.isfinite(unit_m) and unit_m > 0):
        raise MotionError(f"the unit must be a positive number of metres, not {unit!r}")
    layout = _layout(motion, channels, rotation_order)
    offsets_m = motion.joint_offsets_m
    columns = []
    for joint in skeleton.depth_first:  # the order the hierarchy below lists the channels
        joint_channels = layout[joint]
        order = "".join(c[0].upper() for c in joint_channels if c.lower() in _ROTATION_CHANNELS)
        angles = (np.degrees(quats_to_euler(motion.local_quats[:, joint], order))
                  if order else None)
        rotation_index = 0
        for name in joint_channels:
            key = name.lower()
            if key in _ROTATION_CHANNELS:
                columns.append(angles[:, rotation_index])
                rotation_index += 1
            else:
                axis = _POSITION_CHANNELS[key]
                source = (motion.root_positions_m if joint == 0
                          else offsets_m[:, joint] if offsets_m is not None
                          else np.broadcast_to(skeleton.offsets_m[joint], (motion.frame_count, 3)))
                columns.append(source[:, axis] / unit_m)
    lines = ["HIERARCHY"]
    _format_joint(skeleton, layout, 0, 0, unit_m, lines)
    lines += ["MOTION", f"Frames: {motion.frame_count}", f"Frame Time: {1.0 / motion.fps:.10g}"]
    table = io.StringIO()
    if columns:
        # Adding 0.0 turns -0.0 into 0.0, so still channels print as "0", not "-0".
        np.savetxt(table, np.stack(columns, axis=1) + 0.0, fmt="%.10g", delimiter=" ")
    else:
        table.write("\n" * motion.frame_count)
    return "\n".join(lines) + "\n" + table.getvalue()


def _format_joint(skeleton: Skeleton, layout: list[tuple[str, ...]], joint: int, depth: int,
                  unit_m: float, lines: list[str]) -> None:
    indent = "\t" * depth
    offset = " ".join(f"{v / unit_m:.10g}" for v in skeleton.offsets_m[joint])
    if skeleton.is_end[joint]:
        lines += [f"{indent}End Site", f"{indent}{{", f"{indent}\tOFFSET {offset}", f"{indent}}}"]
        return
    keyword = "ROOT" if joint == 0 else "JOINT"
    lines += [f"{indent}{keyword} {skeleton.names[joint]}", f"{indent}{{",
              f"{indent}\tOFFSET {offset}"]
    if layout[joint]:
        lines.append(f"{indent}\tCHANNELS {len(layout[joint])} {' '.join(layout[joint])}")
    for child in skeleton.children[joint]:
        _format_joint(skeleton, layout, child, depth + 1, unit_m, lines)
    lines.append(f"{indent}}}")


def write_bvh(path: str | Path, motion: Motion, *, unit: str | float = "cm",
              channels: Sequence[tuple[str, ...]] | None = None,
              rotation_order: str = "ZXY") -> None:
    """Write ``motion`` as a BVH file, atomically (see :func:`format_bvh`)."""
    write_atomic(path, format_bvh(motion, unit=unit, channels=channels,
                                  rotation_order=rotation_order))
