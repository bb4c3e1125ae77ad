"""Choreography files: keyframe postures in TOML, compiled to a motion on the game skeleton.

A song's dance is written as a few key postures on the beat; the game fills in the frames
between them. Example (``clap.choreo.toml``)::

    bpm = 120          # beats per minute (required)
    beats = 8          # length of the dance in beats (required)
    fps = 60           # frames per second of the compiled motion (default 60)

    [poses.arms_front] # a reusable posture; joints not named come from its base
    base = "stand"     # built in: "stand" (arms down, feet on the floor) and "tpose"
    left_shoulder = [0, -60, 0]      # intrinsic XYZ Euler degrees from the T-pose
    right_shoulder = [0, 60, 0]

    [[key]]
    beat = 0                         # no pose given: "stand"
    ease = "out"                     # how to move from this key to the next one
    [[key]]
    beat = 2
    pose = "arms_front"
    touch = [["left_hand", "right_hand"]]   # a clap: both hands meet halfway
    [[key]]
    beat = 4
    right_shoulder = [0, 0, 70]      # inline joints override the pose: right arm up
    root = [0.1, 0, 0]               # metres added to the standing pelvis position
    turn = 30                        # degrees about the vertical; + turns to the left
    ease = "hold"                    # stay until the next key (here: to the end)

Top level: ``bpm``, ``beats``, ``fps``, ``[poses.NAME]`` tables, ``[[key]]`` entries and
``[phrases.NAME]`` tables with their ``[[play]]`` entries.

**Angles** are ``[x, y, z]`` degrees, applied about X, then the new Y, then the new Z, as the
joint's rotation from its T-pose direction (the T-pose faces -Z with the arms along ±X and the
right arm at +X; ``right_shoulder = [0, 0, -80]`` lowers the right arm to the side). Every joint
of the game skeleton may be posed except the end points (``head_end``, ``*_hand_end``,
``*_foot_end``), which carry no rotation. Twist about a bone is not kept by the game.
Signs at a glance: left arm joints ``z +`` down, ``y -`` forward; right arm ``z -`` down,
``y +`` forward; ``spine``/``neck`` ``x -`` bend forward; hips ``x +`` lift the leg forward;
knees ``x -`` bend back; feet ``x +`` raise the toes.

**Poses** may set ``base`` (another pose, default ``"stand"``), joint angles, ``root`` and
``turn``; the built-in names cannot be redefined. **Keys** need ``beat`` (0 ≤ beat ≤ beats,
strictly increasing) and may give ``pose`` (default ``"stand"``), joint angles, ``root``,
``turn``, ``ease`` and ``touch``. Before the first key the first posture holds; after the last
key the last one holds.

**Phrases** are sequences danced more than once: ``[phrases.NAME]`` gives ``beats`` (its
length) and ``[[phrases.NAME.key]]`` entries, written like keys with beats counted from the
phrase's start (0 up to, not including, its length); each ``[[play]]`` dances one at ``beat``,
``times`` times in a row (default 1)::

    [phrases.step_clap]
    beats = 4
    [[phrases.step_clap.key]]
    beat = 0
    root = [-0.15, 0, 0]
    [[phrases.step_clap.key]]
    beat = 2
    touch = [["left_hand", "right_hand"]]

    [[play]]
    phrase = "step_clap"
    beat = 8
    times = 4                        # beats 8 to 24

Keys from plays and ``[[key]]`` entries are merged in beat order; two on one beat are an error.

**ease** shapes the move from a key to the next: ``linear``, ``in`` (slow start), ``out`` (slow
end), ``in_out`` (default) or ``hold`` (stay, then jump at the next key). Joint rotations are
slerped, the root moves with the same eased parameter. A ``turn`` should change by less than
180° from one key to the next (the body turns the short way).

**root** ``[x, y, z]`` metres is added to the standing pelvis position, which puts the balls of
the T-pose feet on the floor; bent knees need a negative ``y`` to keep the feet down.

**touch** is a list of ``[joint, target]`` pairs: at this key ``joint`` — a wrist or ankle
(``left_hand``, ``right_foot``, ...) or a fingertip / ball of the foot (``left_hand_end``,
...) — is moved onto ``target`` (any joint not on the same limb) by bending that arm or leg,
with the elbow or knee kept on the side the posture bends it (a straight arm bends its elbow
down and forward, a straight leg its knee forward), the hand or foot keeping its direction.
Two hands meet halfway. A touch that misses by more than 5 cm is an error.
"""

from __future__ import annotations

import difflib
import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from clonemotion.errors import FileFormatError
from clonemotion.kinematics.fk import global_rotation_matrices
from clonemotion.kinematics.game import GAME_JOINTS, game_skeleton
from clonemotion.kinematics.ik import two_bone_ik
from clonemotion.kinematics.rotations import euler_to_quats, quat_multiply, swing_quats
from clonemotion.kinematics.skeleton import Skeleton
from clonemotion.motion.bvh import write_bvh
from clonemotion.motion.motion import Motion

EASES: tuple[str, ...] = ("linear", "in", "out", "in_out", "hold")
DEFAULT_FPS = 60.0
DEFAULT_POSE = "stand"
TOUCH_TOLERANCE_M = 0.05
EULER_ORDER = "XYZ"
MAX_DURATION_S = 3600.0
MAX_FPS = 1000.0

_INDEX = {name: i for i, name in enumerate(GAME_JOINTS)}
_END_POINTS = frozenset(n for n in GAME_JOINTS if n.endswith("_end"))
_POSABLE = tuple(n for n in GAME_JOINTS if n not in _END_POINTS)

# Built-in postures (joint → XYZ degrees). "stand": arms hanging beside the body, legs as in
# the T-pose (so the balls of the feet are on the floor at the standing pelvis height).
BUILTIN_POSES: Mapping[str, Mapping[str, tuple[float, float, float]]] = {
    "tpose": {},
    "stand": {"left_shoulder": (0.0, 0.0, 80.0), "right_shoulder": (0.0, 0.0, -80.0)},
}

# Limbs a touch can bend: end joint → (upper joint, middle joint, end joint, tip).
_LIMBS: Mapping[str, tuple[str, str, str, str]] = {
    f"{side}_{part}": (f"{side}_{upper}", f"{side}_{mid}", f"{side}_{part}",
                       f"{side}_{part}_end")
    for side in ("left", "right")
    for part, upper, mid in (("hand", "shoulder", "elbow"), ("foot", "hip", "knee"))
}
_TOUCH_ENDS: Mapping[str, str] = {  # joint a touch may move → the limb it belongs to
    **{end: end for end in _LIMBS}, **{f"{end}_end": end for end in _LIMBS}}
# Fallback bend directions in the body's frame (chest for arms, pelvis for legs), used when the
# posture holds the limb straight: elbows down and a little forward, knees forward.
_DEFAULT_POLES = {"hand": np.array([0.0, -1.0, -0.5]), "foot": np.array([0.0, 0.0, -1.0])}

_TOP_LEVEL = frozenset({"bpm", "beats", "fps", "poses", "key", "phrases", "play"})
_PHRASE_FIELDS = frozenset({"beats", "key"})
_PLAY_FIELDS = frozenset({"phrase", "beat", "times"})
_KEY_FIELDS = frozenset({"beat", "pose", "ease", "root", "turn", "touch"})
_POSE_FIELDS = frozenset({"base", "root", "turn"})


@dataclass(frozen=True)
class KeyPosture:
    """One compiled key: when, the posture reached (touches solved) and how to leave it."""

    beat: float
    time_s: float
    root_offset_m: np.ndarray   # (3,) added to the standing pelvis position
    local_quats: np.ndarray     # (J, 4) on the game skeleton
    ease: str


@dataclass(frozen=True)
class Choreography:
    """A checked choreography document: timing and its key postures in beat order."""

    bpm: float
    beats: float
    fps: float
    keys: tuple[KeyPosture, ...]

    @property
    def duration_s(self) -> float:
        return self.beats * 60.0 / self.bpm


def standing_pelvis_height_m(skeleton: Skeleton) -> float:
    """Pelvis height that puts the balls of the T-pose feet on the floor (0.92 m by default)."""
    drop = sum(skeleton.offsets_m[_INDEX[j], 1] for j in ("left_knee", "left_foot",
                                                           "left_foot_end"))
    return float(-drop)


def ease(name: str, u: np.ndarray) -> np.ndarray:
    """The eased parameter for ``u`` in [0, 1) (``hold`` stays at 0 until the next key)."""
    u = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
    if name == "linear":
        return u
    if name == "in":
        return u * u
    if name == "out":
        return 1.0 - (1.0 - u) ** 2
    if name == "in_out":
        return u * u * (3.0 - 2.0 * u)
    if name == "hold":
        return np.zeros_like(u)
    raise ValueError(f"unknown ease {name!r}")


# --------------------------------------------------------------------------- checking input

class _Where:
    """Raises FileFormatError for one place in the document (``key 7 (beat 16)``)."""

    def __init__(self, source: str | None, label: str) -> None:
        self.source = source
        self.label = label

    def error(self, problem: str, hint: str | None = None) -> FileFormatError:
        prefix = f"{self.label}: " if self.label else ""
        return FileFormatError(self.source, prefix + problem, hint=hint)


def _is_number(value: Any) -> bool:
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value))


def _suggest(name: str, choices: tuple[str, ...] | list[str]) -> str | None:
    close = difflib.get_close_matches(name, list(choices), n=1)
    return f"did you mean {close[0]!r}?" if close else None


def _vector3(where: _Where, field: str, value: Any, unit: str) -> np.ndarray:
    if (not isinstance(value, list) or len(value) != 3
            or not all(_is_number(v) for v in value)):
        raise where.error(f"{field} must be a list of three numbers ({unit}), got {value!r}",
                          hint=f"write it like {field} = [0, 0, 0]")
    return np.array(value, dtype=np.float64)


def _number(where: _Where, field: str, value: Any, *, positive: bool = False) -> float:
    if not _is_number(value) or (positive and value <= 0):
        kind = "a positive number" if positive else "a number"
        raise where.error(f"{field} must be {kind}, got {value!r}")
    return float(value)


def _joint_angles(where: _Where, table: Mapping[str, Any], fields: frozenset[str]
                  ) -> dict[str, np.ndarray]:
    """The joint → degrees entries of a pose or key table (other fields skipped)."""
    angles = {}
    for name, value in table.items():
        if name in fields:
            continue
        if name in _END_POINTS:
            raise where.error(f"joint {name!r} is an end point and has no rotation",
                              hint=f"pose its parent {name[:-4]!r} instead")
        if name not in _INDEX:
            allowed = sorted(fields) + list(_POSABLE)
            raise where.error(f"unknown joint {name!r}",
                              hint=_suggest(name, allowed) or
                              f"joints are {', '.join(_POSABLE)}")
        angles[name] = _vector3(where, name, value, "degrees about X, Y, Z")
    return angles


@dataclass(frozen=True)
class _Pose:
    angles: dict[str, np.ndarray]
    root: np.ndarray
    turn: float


class _Poses:
    """Named postures, resolved through their ``base`` chains on first use."""

    def __init__(self, source: str | None, tables: Any) -> None:
        self.source = source
        if tables is None:
            tables = {}
        if not isinstance(tables, dict):
            raise _Where(source, "poses").error("'poses' must be a table of [poses.NAME] "
                                                "tables")
        for name, table in tables.items():
            where = _Where(source, f"pose {name!r}")
            if name in BUILTIN_POSES:
                raise where.error("this name is built in and cannot be redefined",
                                  hint="choose another name and set base = "
                                       f"{name!r} in it")
            if not isinstance(table, dict):
                raise where.error("must be a table of joint angles",
                                  hint=f"write it as [poses.{name}]")
        self.tables: dict[str, dict[str, Any]] = tables
        self.resolved: dict[str, _Pose] = {
            name: _Pose({j: np.array(v, dtype=np.float64) for j, v in angles.items()},
                        np.zeros(3), 0.0)
            for name, angles in BUILTIN_POSES.items()}

    @property
    def names(self) -> list[str]:
        return list(BUILTIN_POSES) + list(self.tables)

    def get(self, where: _Where, name: Any, chain: tuple[str, ...] = ()) -> _Pose:
        if not isinstance(name, str):
            raise where.error(f"a pose is named by a string, got {name!r}")
        if name in self.resolved:
            return self.resolved[name]
        if name not in self.tables:
            raise where.error(f"unknown pose {name!r}",
                              hint=_suggest(name, self.names) or
                              f"poses are {', '.join(self.names)}")
        if name in chain:
            raise _Where(self.source, f"pose {name!r}").error(
                "its bases go round in a circle: " + " → ".join(chain + (name,)))
        table = self.tables[name]
        own = _Where(self.source, f"pose {name!r}")
        base = self.get(own, table.get("base", DEFAULT_POSE), chain + (name,))
        angles = dict(base.angles)
        angles.update(_joint_angles(own, table, _POSE_FIELDS))
        root = (_vector3(own, "root", table["root"], "metres") if "root" in table
                else base.root)
        turn = _number(own, "turn", table["turn"]) if "turn" in table else base.turn
        self.resolved[name] = pose = _Pose(angles, root, turn)
        return pose


# --------------------------------------------------------------------------- postures

def _posture_quats(angles: Mapping[str, np.ndarray], turn_deg: float) -> np.ndarray:
    degrees = np.zeros((len(GAME_JOINTS), 3))
    for name, value in angles.items():
        degrees[_INDEX[name]] = value
    quats = euler_to_quats(np.radians(degrees), EULER_ORDER)
    if turn_deg:
        turn = Rotation.from_euler("Y", turn_deg, degrees=True).as_quat()
        quats[0] = quat_multiply(turn, quats[0])
    return quats


def _globals(skeleton: Skeleton, root: np.ndarray, quats: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray]:
    positions, matrices = global_rotation_matrices(skeleton, root[None], quats[None])
    return positions[0], matrices[0]


def _solve_touches(where: _Where, skeleton: Skeleton, root: np.ndarray, quats: np.ndarray,
                   touches: Any) -> np.ndarray:
    """Bend the touching limbs of one key posture; returns the new local rotations."""
    if not isinstance(touches, list) or (touches and not isinstance(touches[0], list)):
        touches = [touches]  # touch = ["left_hand", "right_hand"] means one pair
    quats = quats.copy()
    for pair in touches:
        if (not isinstance(pair, list) or len(pair) != 2
                or not all(isinstance(p, str) for p in pair)):
            raise where.error(f"a touch is a pair of joint names, got {pair!r}",
                              hint='write touch = [["left_hand", "right_hand"]]')
        joint, target = pair
        if joint not in _TOUCH_ENDS:
            hint = (_suggest(joint, list(_TOUCH_ENDS)) if joint not in _INDEX else None)
            raise where.error(f"touch: {joint!r} is not the end of an arm or a leg",
                              hint=hint or f"a touch moves one of {', '.join(_TOUCH_ENDS)}")
        if target not in _INDEX:
            raise where.error(f"touch: unknown joint {target!r}",
                              hint=_suggest(target, GAME_JOINTS))
        limb = _LIMBS[_TOUCH_ENDS[joint]]
        if target in limb[1:]:
            raise where.error(f"touch: {joint!r} cannot touch {target!r} on its own limb")
        positions, matrices = _globals(skeleton, root, quats)
        goal = positions[_INDEX[target]]
        moving = [limb]
        if target in _TOUCH_ENDS and _TOUCH_ENDS[target].endswith("hand") \
                and _TOUCH_ENDS[joint].endswith("hand"):
            other = _LIMBS[_TOUCH_ENDS[target]]
            goal = 0.5 * (goal + positions[_INDEX[joint]])
            moving.append(other)
            touching = (joint, target)
        else:
            touching = (joint,)
        for chain, tip_name in zip(moving, touching):
            _bend_limb(skeleton, quats, positions, matrices, chain, tip_name, goal)
        positions, _ = _globals(skeleton, root, quats)
        missed = float(np.linalg.norm(positions[_INDEX[joint]] - positions[_INDEX[target]]))
        if missed > TOUCH_TOLERANCE_M:
            raise where.error(f"touch: {joint!r} cannot reach {target!r}: it stays "
                              f"{missed * 100:.1f} cm away (at most "
                              f"{TOUCH_TOLERANCE_M * 100:.0f} cm is allowed)",
                              hint="change the posture so the target is within reach")
    return quats


def _bend_limb(skeleton: Skeleton, quats: np.ndarray, positions: np.ndarray,
               matrices: np.ndarray, chain: tuple[str, str, str, str], tip_name: str,
               goal: np.ndarray) -> None:
    """Move ``tip_name`` (the limb's end or its tip) onto ``goal`` with two-bone IK; the
    end's bone keeps its world direction. Writes the limb's three local rotations."""
    upper, mid, end, tip = (_INDEX[j] for j in chain)
    hand_bone = positions[tip] - positions[end]
    wrist_goal = goal - hand_bone if tip_name == chain[3] else goal
    parent = skeleton.parents[upper]
    parent_rotation = Rotation.from_matrix(matrices[parent])
    kind = "hand" if chain[2].endswith("hand") else "foot"
    pole = parent_rotation.apply(_DEFAULT_POLES[kind])
    # Keep the posture's bend side; a straight limb bends toward the default pole.
    line = positions[end] - positions[upper]
    line_len = np.linalg.norm(line)
    bend = positions[mid] - positions[upper]
    if line_len > 1e-9:
        bend = bend - np.dot(bend, line) / line_len ** 2 * line
    if np.linalg.norm(bend) > 1e-3 * skeleton.bone_lengths_m[mid]:
        pole = bend
    new_mid, new_end = two_bone_ik(positions[upper], positions[mid], positions[end],
                                   wrist_goal, pole,
                                   lengths_m=(skeleton.bone_lengths_m[mid],
                                              skeleton.bone_lengths_m[end]))
    new_positions = {upper: positions[upper], mid: new_mid, end: new_end,
                     tip: new_end + hand_bone}
    for joint, child in ((upper, mid), (mid, end), (end, tip)):
        bone = parent_rotation.apply(new_positions[child] - new_positions[joint], inverse=True)
        local = swing_quats(skeleton.offsets_m[child], bone)
        quats[joint] = local
        parent_rotation = parent_rotation * Rotation.from_quat(local)


# --------------------------------------------------------------------------- compiling

def key_entries(source: str | None, document: Mapping[str, Any]
                 ) -> list[tuple[str, dict[str, Any]]]:
    """Every key of the dance with where it was written: the ``[[key]]`` entries (which must be
    in beat order) and the keys of each ``[[play]]`` of a phrase, shifted to where it plays,
    all in beat order."""
    explicit = document.get("key", [])
    if not isinstance(explicit, list):
        raise _Where(source, "key").error("must be a list of tables; write each as [[key]]")
    entries: list[tuple[str, dict[str, Any]]] = []
    for number, entry in enumerate(explicit, start=1):
        if not isinstance(entry, dict):
            raise _Where(source, f"key {number}").error("must be a table; write it as [[key]]")
        entries.append((f"key {number}", entry))
    phrases = document.get("phrases", {})
    if not isinstance(phrases, dict):
        raise _Where(source, "phrases").error("must be a table of [phrases.NAME] tables")
    plays = document.get("play", [])
    if not isinstance(plays, list):
        raise _Where(source, "play").error("must be a list of tables; write each as [[play]]")
    for number, play in enumerate(plays, start=1):
        where = _Where(source, f"play {number}")
        if not isinstance(play, dict):
            raise where.error("must be a table; write it as [[play]]")
        unknown = sorted(set(play) - _PLAY_FIELDS)
        if unknown:
            raise where.error(f"unknown field {unknown[0]!r}",
                              hint=f"a [[play]] has {', '.join(sorted(_PLAY_FIELDS))}")
        name = play.get("phrase")
        if name not in phrases:
            raise where.error(f"unknown phrase {name!r}", hint=_suggest(str(name), list(phrases))
                              or f"phrases are {', '.join(phrases) or 'none'}")
        phrase = phrases[name]
        inside = _Where(source, f"phrase {name!r}")
        if not isinstance(phrase, dict) or sorted(set(phrase) - _PHRASE_FIELDS):
            raise inside.error("must be a table with beats and [[phrases.NAME.key]] entries")
        length = _number(inside, "beats", phrase.get("beats"), positive=True)
        start = _number(where, "beat", play.get("beat"))
        times = play.get("times", 1)
        if not isinstance(times, int) or isinstance(times, bool) or times < 1:
            raise where.error(f"times must be a whole number of at least 1, got {times!r}")
        phrase_keys = phrase.get("key", [])
        if not isinstance(phrase_keys, list) or not phrase_keys:
            raise inside.error("has no keys; add [[phrases.NAME.key]] entries")
        for repeat in range(times):
            for key_number, entry in enumerate(phrase_keys, start=1):
                key_where = _Where(source, f"phrase {name!r} key {key_number}")
                if not isinstance(entry, dict):
                    raise key_where.error("must be a table")
                offset = _number(key_where, "beat", entry.get("beat"))
                if not 0 <= offset < length:
                    raise key_where.error(f"beat {offset:g} is outside the phrase's {length:g} "
                                          "beats (0 up to, not including, its length)")
                shifted = dict(entry, beat=start + repeat * length + offset)
                entries.append((f"phrase {name!r} key {key_number} (play {number}, time "
                                f"{repeat + 1})", shifted))
    beats_written = [e.get("beat") for _, e in entries[:len(explicit)]]
    if all(_is_number(b) for b in beats_written):
        for (origin, entry), previous in zip(entries[1:len(explicit)], beats_written):
            if entry["beat"] <= previous:
                raise _Where(source, f"{origin} (beat {entry['beat']:g})").error(
                    f"beat {entry['beat']:g} does not come after the previous key's beat "
                    f"{previous:g}", hint="keys must be in beat order")
    return sorted(entries, key=lambda item: item[1]["beat"] if _is_number(item[1].get("beat"))
                  else -math.inf)


def parse_choreography(document: Mapping[str, Any], source: str | None = None) -> Choreography:
    """Check a parsed TOML document and compute its key postures (touches solved)."""
    top = _Where(source, "")
    if not isinstance(document, Mapping):
        raise top.error("a choreography is a TOML table")
    unknown = sorted(set(document) - _TOP_LEVEL)
    if unknown:
        raise top.error(f"unknown setting {unknown[0]!r}",
                        hint=_suggest(unknown[0], sorted(_TOP_LEVEL)) or
                        f"the top level holds {', '.join(sorted(_TOP_LEVEL))}")
    for required in ("bpm", "beats"):
        if required not in document:
            raise top.error(f"missing {required!r}",
                            hint=f"add e.g. {required} = {120 if required == 'bpm' else 16} "
                                 "at the top of the file")
    bpm = _number(top, "bpm", document["bpm"], positive=True)
    beats = _number(top, "beats", document["beats"], positive=True)
    fps = _number(top, "fps", document.get("fps", DEFAULT_FPS), positive=True)
    if beats * 60.0 / bpm > MAX_DURATION_S or fps > MAX_FPS:
        raise top.error(f"{beats:g} beats at {bpm:g} bpm and {fps:g} fps is too long a motion",
                        hint=f"a dance lasts at most {MAX_DURATION_S / 60:g} minutes at up to "
                             f"{MAX_FPS:g} frames per second")
    poses = _Poses(source, document.get("poses"))
    entries = key_entries(source, document)
    if not entries:
        raise top.error("no keys: a choreography needs at least one [[key]] with a beat, or "
                        "a [[play]] of a phrase")
    skeleton = game_skeleton()
    stand = np.array([0.0, standing_pelvis_height_m(skeleton), 0.0])
    keys: list[KeyPosture] = []
    for origin, entry in entries:
        beat_value = entry.get("beat")
        label = f"{origin} (beat {beat_value:g})" if _is_number(beat_value) else origin
        where = _Where(source, label)
        if "beat" not in entry:
            raise where.error("missing 'beat'", hint="add e.g. beat = 4")
        beat = _number(where, "beat", beat_value)
        if beat < 0 or beat > beats:
            raise where.error(f"beat {beat:g} is outside the dance (0 to {beats:g} beats)")
        if keys and beat <= keys[-1].beat:
            raise where.error(f"beat {beat:g} does not come after the previous key's beat "
                              f"{keys[-1].beat:g}", hint="keys must be in beat order")
        pose = poses.get(where, entry.get("pose", DEFAULT_POSE))
        angles = dict(pose.angles)
        angles.update(_joint_angles(where, entry, _KEY_FIELDS))
        root = _vector3(where, "root", entry["root"], "metres") if "root" in entry \
            else pose.root
        turn = _number(where, "turn", entry["turn"]) if "turn" in entry else pose.turn
        ease_name = entry.get("ease", "in_out")
        if ease_name not in EASES:
            raise where.error(f"unknown ease {ease_name!r}",
                              hint=f"use one of {', '.join(EASES)}")
        quats = _posture_quats(angles, turn)
        if "touch" in entry:
            quats = _solve_touches(where, skeleton, stand + root, quats, entry["touch"])
        keys.append(KeyPosture(beat, beat * 60.0 / bpm, root, quats, ease_name))
    return Choreography(bpm, beats, fps, tuple(keys))


def _sample(choreo: Choreography) -> Motion:
    skeleton = game_skeleton()
    stand = np.array([0.0, standing_pelvis_height_m(skeleton), 0.0])
    count = math.floor(choreo.duration_s * choreo.fps + 1e-9) + 1
    t_s = np.arange(count) / choreo.fps
    key_t = np.array([k.time_s for k in choreo.keys])
    key_quats = np.stack([k.local_quats for k in choreo.keys])       # (K, J, 4)
    key_roots = np.stack([k.root_offset_m for k in choreo.keys])    # (K, 3)
    # Neighbouring keys in one hemisphere, so each joint turns the short way.
    for k in range(1, len(key_quats)):
        flip = np.einsum("ji,ji->j", key_quats[k], key_quats[k - 1]) < 0
        key_quats[k][flip] *= -1.0
    # Frames within a few nanoseconds of a key belong to that key.
    start = np.searchsorted(key_t, t_s + 1e-9, side="right") - 1
    start = np.clip(start, 0, len(key_t) - 1)
    stop = np.minimum(start + 1, len(key_t) - 1)
    span = key_t[stop] - key_t[start]
    u = np.where(span > 0, (t_s - key_t[start]) / np.where(span > 0, span, 1.0), 0.0)
    u = np.clip(u, 0.0, 1.0)
    s = np.zeros(count)
    for k, key in enumerate(choreo.keys):
        chosen = start == k
        s[chosen] = ease(key.ease, u[chosen])
    s[t_s < key_t[0]] = 0.0
    joints = skeleton.joint_count
    q0 = Rotation.from_quat(key_quats[start].reshape(-1, 4))
    q1 = Rotation.from_quat(key_quats[stop].reshape(-1, 4))
    step = (q0.inv() * q1).as_rotvec() * np.repeat(s, joints)[:, None]
    quats = (q0 * Rotation.from_rotvec(step)).as_quat().reshape(count, joints, 4)
    exact = s == 0.0  # on a key (or holding it): its posture exactly
    quats[exact] = key_quats[start[exact]]
    root = stand + key_roots[start] * (1.0 - s[:, None]) + key_roots[stop] * s[:, None]
    return Motion(skeleton, choreo.fps, root, quats)


def compile_choreography(document: Mapping[str, Any], source: str | None = None) -> Motion:
    """The motion of a parsed choreography document on :func:`game_skeleton`, at its ``fps``,
    spanning ``beats`` beats. ``source`` names the file in errors."""
    return _sample(parse_choreography(document, source))


_TOML_LINE = re.compile(r"at line (\d+)")


def load_choreography(path: str | Path) -> Motion:
    """Read and compile a choreography TOML file; errors name the file."""
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise FileFormatError(path, "no such file", hint="check the path") from None
    except IsADirectoryError:
        raise FileFormatError(path, "is a folder, not a choreography file") from None
    except UnicodeDecodeError:
        raise FileFormatError(path, "is not UTF-8 text", hint="save it as UTF-8") from None
    except OSError as error:
        raise FileFormatError(path, f"cannot be read: {error.strerror}") from None
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        found = _TOML_LINE.search(str(error))
        raise FileFormatError(path, f"is not valid TOML: {error}",
                              line=int(found.group(1)) if found else None) from None
    return compile_choreography(document, str(path))


def write_choreography_bvh(path_toml: str | Path, path_bvh: str | Path) -> Motion:
    """Compile a choreography file and write its motion as BVH (centimetres); returns it."""
    motion = load_choreography(path_toml)
    write_bvh(path_bvh, motion)
    return motion
