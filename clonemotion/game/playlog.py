"""Every play, recorded: what the tracker gave the Session and what shaped its result.

A play is a folder ``<plays>/<YYYYmmdd-HHMMSS>-<song>/`` holding

- ``markers.c3d``: the frames the Session took, the five markers in metres (world frame, Y up,
  NaN where not seen) with each frame's own time (``FRAME_TIME``); any C3D reader
  opens it;
- ``body.toml``: the player's calibration (a body file ``clonemotion calibrate body`` writes);
- ``play.toml``: the format version, the song and a fingerprint of its files, the practice range
  and speed, the latency offset, the ``[evaluation]`` settings, and the result as it was shown.

The folder is written under a hidden temporary name and renamed into place when complete, so a
power cut leaves a whole play or none (a stray ``.partial`` folder is skipped and may be
deleted). Nothing in a play is executed or unpickled: it is TOML and C3D.

``clonemotion replay --play FOLDER`` plays the frames through a new Session and must find the
same result.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import tomllib
from dataclasses import dataclass, fields
from datetime import datetime
from pathlib import Path

import numpy as np
import tomlkit

from clonemotion.atomicfile import write_atomic
from clonemotion.body.bodyfile import body_file_text, read_body_file
from clonemotion.errors import ConfigError, FileWriteError, MarkerFileError
from clonemotion.evaluate import EvaluationSettings
from clonemotion.game.session import PlaySetup, Session
from clonemotion.songs import Song
from clonemotion.tracking.c3d import read_marker_c3d, write_marker_c3d
from clonemotion.tracking.frame import MarkerFrame

FORMAT = 1
PLAY_FILE = "play.toml"
MARKERS_FILE = "markers.c3d"
BODY_FILE = "body.toml"

def song_fingerprint(song: Song) -> str:
    """A digest of the song's files that shape a result (its song.toml and motion)."""
    digest = hashlib.sha256()
    for path in (song.folder / "song.toml", song.motion_file):
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()[:16]


@dataclass(frozen=True)
class RecordedPlay:
    """A play read back: how it was set up, its frames, and the result it showed."""

    folder: Path
    setup: PlaySetup
    song_fingerprint: str
    frames: tuple[MarkerFrame, ...]
    shown: dict


def write_play(plays_folder: Path, song: Song, setup: PlaySetup, session: Session,
               when: datetime) -> Path:
    """Record a finished session as a play folder in ``plays_folder``; returns the folder."""
    result = session.finish()
    t_s, positions, visible = session.recorded()
    if not len(t_s):
        raise FileWriteError(f"cannot record the play of {song.id}: no frame reached the "
                             "session")
    plays_folder = Path(plays_folder)
    try:
        plays_folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise FileWriteError(f"cannot record plays in {plays_folder}: {error.strerror}") from None
    name = f"{when:%Y%m%d-%H%M%S}-{song.id}"
    target = plays_folder / name
    suffix = 1
    while target.exists():
        suffix += 1
        target = plays_folder / f"{name}-{suffix}"
    partial = plays_folder / f".{target.name}.partial"
    shutil.rmtree(partial, ignore_errors=True)
    try:
        partial.mkdir()
    except OSError as error:
        raise FileWriteError(f"cannot record the play in {partial}: {error.strerror}") from None
    try:
        frames = [MarkerFrame(t, p, v) for t, p, v in zip(t_s, positions, visible)]
        span_s = float(t_s[-1] - t_s[0])
        rate_hz = (len(t_s) - 1) / span_s if span_s > 0 else 1.0
        write_marker_c3d(partial / MARKERS_FILE, frames, rate_hz, frame_times=True)
        write_atomic(partial / BODY_FILE, body_file_text(setup.calibration))
        write_atomic(partial / PLAY_FILE, _play_text(song, setup, result.summary(), len(t_s)))
        os.replace(partial, target)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    _sync(plays_folder)
    return target


def _play_text(song: Song, setup: PlaySetup, summary: dict, frames: int) -> str:
    document = tomlkit.document()
    document.add(tomlkit.comment("A recorded play; `clonemotion replay --play` replays it."))
    document["format"] = FORMAT
    document["song"] = song.id
    document["song_fingerprint"] = song_fingerprint(song)
    document["frames"] = frames
    if setup.start_s is not None:
        document["start_s"] = setup.start_s
    if setup.end_s is not None:
        document["end_s"] = setup.end_s
    document["speed"] = setup.speed
    document["offset_ms"] = setup.offset_ms
    evaluation = tomlkit.table()
    for item in fields(EvaluationSettings):
        evaluation[item.name] = getattr(setup.settings, item.name)
    document["evaluation"] = evaluation
    shown = tomlkit.table()
    for key in ("score", "moment_score", "grade"):
        shown[key] = summary[key]
    shown["advice"] = [item["text"] for item in summary["advice"]]
    document["result"] = shown
    return tomlkit.dumps(document)


def _sync(folder: Path) -> None:
    try:
        handle = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(handle)
    except OSError:
        pass
    finally:
        os.close(handle)


def read_play(path: str | Path) -> RecordedPlay:
    """A play folder (or its play.toml) read back; errors name the file and what is wrong."""
    folder = Path(path)
    if folder.name == PLAY_FILE:
        folder = folder.parent
    play_file = folder / PLAY_FILE
    if not folder.exists():
        raise ConfigError(f"{folder}: no such folder (`clonemotion plays list` lists the "
                          "recorded plays)")
    try:
        document = tomllib.loads(play_file.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{folder}: not a recorded play (it has no {PLAY_FILE})") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as error:
        raise ConfigError(f"{play_file}: cannot be read ({error})") from None
    if document.get("format") != FORMAT:
        raise ConfigError(f"{play_file}: a play of format {document.get('format')!r}; this "
                          f"version reads format {FORMAT}")
    try:
        settings = EvaluationSettings(**document["evaluation"])
        setup = PlaySetup(str(document["song"]), read_body_file(folder / BODY_FILE), settings,
                          document.get("start_s"), document.get("end_s"),
                          float(document["speed"]), float(document["offset_ms"]))
        fingerprint = str(document["song_fingerprint"])
        shown = dict(document["result"])
        frames_said = document["frames"]
        if not isinstance(frames_said, int) or isinstance(frames_said, bool):
            raise TypeError(f"frames = {frames_said!r} is not a whole number")
    except (KeyError, TypeError, ValueError) as error:
        raise ConfigError(f"{play_file}: a key is missing or of the wrong kind ({error})") \
            from None
    except ConfigError as error:  # a setting out of its range: say which file holds it
        raise ConfigError(f"{play_file}: {error}") from None
    recording = read_marker_c3d(folder / MARKERS_FILE, up="y")
    if len(recording.t_s) != frames_said:
        raise MarkerFileError(folder / MARKERS_FILE, f"it holds {len(recording.t_s)} frames "
                              f"but {PLAY_FILE} says the play had {frames_said}: one of the "
                              "two was changed or cut off", hint="record the play again")
    frames = tuple(MarkerFrame(float(t), p, v) for t, p, v in
                   zip(recording.t_s, recording.positions_m, recording.visible))
    return RecordedPlay(folder, setup, fingerprint, frames, shown)


def list_plays(plays_folder: str | Path) -> list[tuple[Path, dict]]:
    """The recorded plays in a folder, oldest first, with what each play.toml says (a folder
    that is not a whole play — a crash's ``.partial`` — is not one)."""
    found = []
    folder = Path(plays_folder)
    if not folder.is_dir():
        return found
    # names are the time, the song and (a second play in that second) -2, -3, ...: by number
    for candidate in sorted(folder.iterdir(), key=lambda path: [
            int(part) if part.isdigit() else part for part in re.split(r"(\d+)", path.name)]):
        if candidate.name.startswith(".") or not (candidate / PLAY_FILE).is_file():
            continue
        try:
            found.append((candidate, tomllib.loads((candidate / PLAY_FILE).read_text("utf-8"))))
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
            found.append((candidate, {}))
    return found


def clear_plays(plays_folder: str | Path) -> int:
    """Delete every recorded play (and any half-written one) in the folder; returns how many
    plays went. Only folders that hold a play.toml, or are ``.partial``, are touched."""
    removed = 0
    folder = Path(plays_folder)
    if not folder.is_dir():
        return removed
    for candidate in folder.iterdir():
        partial = candidate.name.startswith(".") and candidate.name.endswith(".partial")
        if candidate.is_dir() and not candidate.is_symlink() and (
                partial or (candidate / PLAY_FILE).is_file()):
            shutil.rmtree(candidate)
            removed += 0 if partial else 1
    return removed


def replay_frames(session: Session, frames) -> Session:
    """Feed every frame to the session as fast as the CPU allows (the replay's only loop)."""
    for frame in frames:
        session.feed(frame)
    session.finish()
    return session


def frames_of(t_s: np.ndarray, positions_m: np.ndarray, visible: np.ndarray):
    """MarkerFrames of arrays, one at a time (no list of them all is kept)."""
    for t, p, v in zip(t_s, positions_m, visible):
        yield MarkerFrame(float(t), p, v)
