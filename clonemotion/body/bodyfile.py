"""Body files: a player's measured body as TOML, read by ``clonemotion retarget --body``.

Two kinds are read. A **plain body file** gives exactly the fields of
:class:`~clonemotion.kinematics.Body` in metres at the top level (what an operator types in).
A **calibration file**, written by ``clonemotion calibrate body``, holds the same lengths under
``[body]``, the marker offsets under ``[markers]`` (metres; see
:class:`~clonemotion.body.calibrate.MarkerOffsets`) and ``[calibration]`` with ``facing_deg``
(yaw about +Y from the game's -Z), ``confidence`` (0 to 1), ``origin_m`` and the ``notes``,
and ``[posture]`` (see :class:`~clonemotion.body.calibrate.Posture`; a file without it has the
game skeleton's posture).
Either way the result is a :class:`~clonemotion.body.calibrate.BodyCalibration`; a plain file
gives markers on the joints, facing -Z and full confidence.

Files are written with :func:`clonemotion.atomicfile.write_atomic`, so a power cut leaves the
old file or the new one. Every problem raises :class:`~clonemotion.errors.ConfigError` naming
the file and what a body file holds.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import fields
from pathlib import Path

import tomlkit

from clonemotion.atomicfile import write_atomic
from clonemotion.body.calibrate import (
    BodyCalibration,
    MarkerOffsets,
    Posture,
    calibration_of_body,
)
from clonemotion.errors import BodyError, CalibrationError, ConfigError
from clonemotion.kinematics.body import Body

BODY_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(Body))
OFFSET_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(MarkerOffsets))
CALIBRATION_FIELDS: tuple[str, ...] = ("facing_deg", "confidence", "origin_m", "notes")
POSTURE_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(Posture))


def _exact(path: Path, table: dict, names: tuple[str, ...], where: str,
           required: bool = True) -> dict:
    if not isinstance(table, dict):
        raise ConfigError(f"{path}: {where} must be a table of {', '.join(names)}")
    missing = [n for n in names if n not in table] if required else []
    unknown = sorted(set(table) - set(names))
    if missing or unknown:
        raise ConfigError(f"{path}: {where} gives exactly {', '.join(names)}"
                          + (f"; missing {', '.join(missing)}" if missing else "")
                          + (f"; unknown {', '.join(unknown)}" if unknown else ""))
    return table


def _number(path: Path, where: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value):
        raise ConfigError(f"{path}: {where} must be a number, not {value!r}")
    return float(value)


def read_body_file(path: str | Path) -> BodyCalibration:
    """The calibration a body file holds (a plain body file gives markers on the joints)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such body file") from None
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError(f"{path}: cannot be read ({error})") from None
    return parse_body_text(text, path)


def as_recorded(calibration: BodyCalibration) -> BodyCalibration:
    """The calibration as a body file keeps it (its numbers rounded as written): what a play
    must use, so that its recording replays to the same result."""
    return parse_body_text(body_file_text(calibration), Path("<calibration>"))


def parse_body_text(text: str, path: Path) -> BodyCalibration:
    """The calibration of a body file's text; ``path`` names it in errors."""
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{path}: cannot be read as TOML ({error})") from None
    try:
        if "body" not in document:
            lengths = _exact(path, document, BODY_FIELDS, "a body file")
            return calibration_of_body(_body(path, lengths, "a body file"))
        _exact(path, document, ("body", "markers", "calibration", "posture"),
               "a calibration file", required=False)
        body = _body(path, _exact(path, document["body"], BODY_FIELDS, "[body]"), "[body]")
        offsets_table = _exact(path, document.get("markers", {}), OFFSET_FIELDS, "[markers]",
                               required=False)
        offsets = MarkerOffsets(**{name: _number(path, f"[markers] {name}", value)
                                   for name, value in offsets_table.items()})
        about = _exact(path, document.get("calibration", {}), CALIBRATION_FIELDS,
                       "[calibration]", required=False)
        facing_deg = _number(path, "[calibration] facing_deg", about.get("facing_deg", 0.0))
        confidence = _number(path, "[calibration] confidence", about.get("confidence", 1.0))
        origin = about.get("origin_m", [0.0, 0.0, 0.0])
        if not isinstance(origin, list) or len(origin) != 3:
            raise ConfigError(f"{path}: [calibration] origin_m must be [x, y, z] in metres")
        notes = about.get("notes", [])
        if not isinstance(notes, list) or not all(isinstance(n, str) for n in notes):
            raise ConfigError(f"{path}: [calibration] notes must be a list of strings")
        posture_table = _exact(path, document.get("posture", {}), POSTURE_FIELDS, "[posture]",
                               required=False)
        joint_centres = posture_table.get("joint_centres", False)
        if not isinstance(joint_centres, bool):
            raise ConfigError(f"{path}: [posture] joint_centres must be true or false")
        posture = Posture(
            pelvis_forward_m=_number(path, "[posture] pelvis_forward_m",
                                     posture_table.get("pelvis_forward_m", 0.0)),
            shoulder_protraction_rad=_number(path, "[posture] shoulder_protraction_rad",
                                             posture_table.get("shoulder_protraction_rad", 0.0)),
            joint_centres=joint_centres)
        return BodyCalibration(
            body=body, offsets=offsets, posture=posture, facing_rad=math.radians(facing_deg),
            confidence=confidence, notes=tuple(notes),
            origin_m=tuple(_number(path, "[calibration] origin_m", v) for v in origin))
    except CalibrationError as error:
        raise ConfigError(f"{path}: {error}") from None


def _body(path: Path, lengths: dict, where: str) -> Body:
    values = {name: _number(path, f"{where} {name}", lengths[name]) for name in BODY_FIELDS}
    try:
        return Body(**values)
    except BodyError as error:
        raise ConfigError(f"{path}: {error}") from None


def read_body(path: str | Path) -> Body:
    """Just the body of a body file (either kind)."""
    return read_body_file(path).body


def body_file_text(calibration: BodyCalibration) -> str:
    """The TOML of a calibration file."""
    document = tomlkit.document()
    document.add(tomlkit.comment("A player's body, written by `clonemotion calibrate body`; "
                                 "lengths in metres."))
    body = tomlkit.table()
    for name in BODY_FIELDS:
        body.add(name, round(float(getattr(calibration.body, name)), 6))
    document.add("body", body)
    markers = tomlkit.table()
    markers.add(tomlkit.comment("where each marker sits from its joint: head and feet in the "
                                "body frame (up, forward, outward), the hand along the "
                                "forearm"))
    for name in OFFSET_FIELDS:
        markers.add(name, round(float(getattr(calibration.offsets, name)), 6))
    document.add("markers", markers)
    about = tomlkit.table()
    about.add("facing_deg", round(math.degrees(calibration.facing_rad), 4))
    about.add("confidence", round(float(calibration.confidence), 4))
    about.add("origin_m", [round(float(v), 6) for v in calibration.origin_m])
    about.add("notes", list(calibration.notes))
    about.add(tomlkit.comment(f"stature {calibration.stature_m:.3f} m, arm span "
                              f"{calibration.arm_span_m:.3f} m, leg length "
                              f"{calibration.leg_length_m:.3f} m"))
    document.add("calibration", about)
    posture = tomlkit.table()
    posture.add(tomlkit.comment("how the joints stand on the line from the pelvis to the head"))
    posture.add("pelvis_forward_m", round(float(calibration.posture.pelvis_forward_m), 6))
    posture.add("shoulder_protraction_rad",
                round(float(calibration.posture.shoulder_protraction_rad), 6))
    posture.add("joint_centres", bool(calibration.posture.joint_centres))
    document.add("posture", posture)
    return tomlkit.dumps(document)


def write_body_file(path: str | Path, calibration: BodyCalibration) -> None:
    """Write a calibration file atomically (raises FileWriteError naming the file)."""
    write_atomic(path, body_file_text(calibration))
