"""A song package: the folder ``songs/<id>/`` with its ``song.toml``, motion and music.

``song.toml`` (every time in seconds of music time; a key the game does not know is a warning)::

    title = "First Steps"
    artist = "CloneMotion"
    bpm = 112.0
    offset_s = 0.5             # music time of the motion's frame 0
    difficulty = 2             # 1 (easiest) to 10
    music = "music.ogg"        # files inside the song's folder
    motion = "motion.bvh"
    preview_start_s = 16.0     # the clip played on the song wheel
    preview_length_s = 12.0

    [credits]                  # who made what, as it should be shown
    music = "..."
    choreography = "..."

    [licence]                  # licence of each part (SPDX names where there is one)
    music = "CC-BY-4.0"
    choreography = "CC-BY-4.0"

    [motion_options]           # optional: how to read the motion file
    unit = "auto"              # as motion.unit in config.toml
    drop_first_frame = false
    rig = "auto"

    [[labels]]                 # optional: named moves the advice speaks of
    name = "clap"
    start_s = 4.0
    end_s = 6.0

:func:`load_song` checks every key and, unless told not to, that the motion loads and maps
onto the game skeleton and that the music decodes and lasts as long as the dance.
"""

from __future__ import annotations

import difflib
import math
import re
import tomllib
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from clonemotion.errors import CloneMotionError, SongError, SongWarning

if TYPE_CHECKING:
    from clonemotion.kinematics import Skeleton

SONG_FILE = "song.toml"
SONG_ID = re.compile(r"^[a-z0-9][a-z0-9-]{0,62}$")
_MUSIC_SUFFIXES = (".ogg", ".wav", ".flac")
_KNOWN = {"title", "artist", "bpm", "offset_s", "difficulty", "music", "motion",
          "preview_start_s", "preview_length_s", "credits", "licence", "motion_options",
          "labels"}


@dataclass(frozen=True)
class Label:
    """A named stretch of the dance ("kick", "arm wave") that advice can point at."""

    name: str
    start_s: float
    end_s: float


@dataclass(frozen=True)
class Song:
    """A validated song package. Times are music time in seconds."""

    id: str
    folder: Path
    title: str
    artist: str
    bpm: float
    offset_s: float
    difficulty: int
    music_file: Path
    motion_file: Path
    preview_start_s: float
    preview_length_s: float
    credits: dict[str, str]
    licence: dict[str, str]
    motion_unit: str | float = "auto"
    drop_first_frame: bool = False
    rig: str = "auto"
    labels: tuple[Label, ...] = ()
    warnings: tuple[str, ...] = field(default=())
    music_duration_s: float | None = None
    motion_duration_s: float | None = None


class _Checker:
    """Reads keys of one TOML table, each fault named by file and key."""

    def __init__(self, path: Path, table: dict[str, Any], prefix: str = "") -> None:
        self.path, self.table, self.prefix = path, table, prefix

    def fail(self, key: str, problem: str, hint: str | None = None) -> SongError:
        return SongError(self.path, f"{self.prefix}{key}: {problem}", hint=hint)

    def get(self, key: str, kind: type | tuple[type, ...], *, required: bool = True,
            default: Any = None) -> Any:
        if key not in self.table:
            if required:
                typo = difflib.get_close_matches(key, list(self.table), n=1)
                hint = (f"the file has {self.prefix}{typo[0]}: a typo?" if typo
                        else f"add a [{key}] table to the file" if kind is dict
                        else f"add {key} = … to the file")
                raise self.fail(key, "is missing", hint=hint)
            return default
        value = self.table[key]
        kinds = kind if isinstance(kind, tuple) else (kind,)
        if float in kinds and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):
            names = " or ".join(k.__name__ for k in kinds)
            raise self.fail(key, f"must be {names}, not {value!r}")
        if isinstance(value, float) and not math.isfinite(value):
            raise self.fail(key, f"must be a finite number, not {value!r}")
        if isinstance(value, str) and kinds == (str,) and not value.strip():
            raise self.fail(key, "must not be empty")
        return value

    def number(self, key: str, low: float, high: float, **options: Any) -> float:
        value = self.get(key, float, **options)
        if value is not None and not low <= value <= high:
            raise self.fail(key, f"must be between {low:g} and {high:g}, not {value:g}")
        return value

    def file(self, key: str, folder: Path, suffixes: tuple[str, ...], must_exist: bool) -> Path:
        name = self.get(key, str)
        candidate = Path(name)
        resolved = (folder / candidate).resolve()
        if candidate.is_absolute() or folder.resolve() not in resolved.parents:
            raise self.fail(key, f"{name!r} must name a file inside the song's folder")
        if resolved.suffix.lower() not in suffixes:
            raise self.fail(key, f"{name!r} must be a {' or '.join(suffixes)} file")
        if must_exist and not resolved.is_file():
            raise self.fail(key, f"{name!r} does not exist in {folder}")
        return resolved

    def unknown(self, known: set[str]) -> list[str]:
        return [f"{self.path}: unknown key {self.prefix}{key} (ignored)"
                for key in self.table if key not in known]


def load_song(folder: str | Path, *, check_media: bool = True) -> Song:
    """Read and check ``folder/song.toml``; raises :class:`SongError` naming file and key.

    With ``check_media`` the motion and music files must exist, the motion is loaded and mapped
    onto the game skeleton and the music is decoded, so a song that passes can be played.
    """
    folder = Path(folder)
    path = folder / SONG_FILE
    song_id = folder.name
    if not SONG_ID.match(song_id):
        raise SongError(folder, f"the folder name {song_id!r} is not a song id",
                        hint="use lower-case letters, digits and '-', e.g. first-steps")
    try:
        document = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SongError(path, "no such file; a song folder needs a song.toml") from None
    except UnicodeDecodeError:
        raise SongError(path, "is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as error:
        raise SongError(path, f"not valid TOML: {error}") from None
    except OSError as error:
        raise SongError(path, f"cannot be read: {error.strerror}") from None
    top = _Checker(path, document)
    notes = top.unknown(_KNOWN)
    bpm = top.number("bpm", 20.0, 400.0)
    difficulty = top.get("difficulty", int)
    if not 1 <= difficulty <= 10:
        raise top.fail("difficulty", f"must be from 1 to 10, not {difficulty}")
    tables = {}
    for name, keys in (("credits", {"music", "choreography"}),
                       ("licence", {"music", "choreography"})):
        table = top.get(name, dict)
        checker = _Checker(path, table, f"{name}.")
        tables[name] = {key: checker.get(key, str) for key in sorted(keys)}
        notes += checker.unknown(keys)
    options = _Checker(path, top.get("motion_options", dict, required=False, default={}),
                       "motion_options.")
    notes += options.unknown({"unit", "drop_first_frame", "rig"})
    unit = options.get("unit", (str, float), required=False, default="auto")
    song = Song(
        id=song_id, folder=folder, title=top.get("title", str), artist=top.get("artist", str),
        bpm=bpm, offset_s=top.number("offset_s", -60.0, 600.0), difficulty=difficulty,
        music_file=top.file("music", folder, _MUSIC_SUFFIXES, check_media),
        motion_file=top.file("motion", folder, (".bvh",), check_media),
        preview_start_s=top.number("preview_start_s", 0.0, 3600.0),
        preview_length_s=top.number("preview_length_s", 1.0, 60.0),
        credits=tables["credits"], licence=tables["licence"], motion_unit=unit,
        drop_first_frame=options.get("drop_first_frame", bool, required=False, default=False),
        rig=options.get("rig", str, required=False, default="auto"),
        labels=_labels(path, top.get("labels", list, required=False, default=[]), notes),
        warnings=())
    for note in notes:
        warnings.warn(note, SongWarning, stacklevel=2)
    song = replace(song, warnings=tuple(notes))
    return _check_media(song, path) if check_media else song


def _labels(path: Path, entries: list[Any], notes: list[str]) -> tuple[Label, ...]:
    labels = []
    for number, entry in enumerate(entries, start=1):
        if not isinstance(entry, dict):
            raise SongError(path, f"labels: entry {number} must be a [[labels]] table")
        checker = _Checker(path, entry, f"labels[{number}].")
        notes += checker.unknown({"name", "start_s", "end_s"})
        label = Label(checker.get("name", str), checker.number("start_s", 0.0, 3600.0),
                      checker.number("end_s", 0.0, 3600.0))
        if label.end_s <= label.start_s:
            raise checker.fail("end_s", f"must come after start_s ({label.start_s:g} s)")
        labels.append(label)
    return tuple(labels)


def unhuman_stature_m(skeleton: Skeleton) -> float | None:
    """How tall a game skeleton's dancer is when no person is that tall (the motion's length
    unit is wrong), else None."""
    from clonemotion.kinematics.body import MAX_STATURE_M, MIN_STATURE_M, skeleton_stature_m

    stature_m = skeleton_stature_m(skeleton)
    return None if MIN_STATURE_M <= stature_m <= MAX_STATURE_M else stature_m


def _check_media(song: Song, path: Path) -> Song:
    import soundfile

    from clonemotion.songs.derived import reference_motion

    try:
        motion = reference_motion(song)  # read and mapped once, then from the song's cache
    except CloneMotionError as error:
        raise SongError(path, f"motion: {error}") from None
    stature_m = unhuman_stature_m(motion.skeleton)
    if stature_m is not None:
        raise SongError(path, f"motion_options.unit: in {song.motion_unit} the dancer of "
                        f"{song.motion_file.name} is {stature_m:.2f} m tall",
                        hint="set it to the file's length unit: m, cm, mm, inch or cmu, or "
                        "\"auto\" to guess it from the body's size")
    try:
        info = soundfile.info(str(song.music_file))
    except (RuntimeError, soundfile.LibsndfileError) as error:
        raise SongError(path, f"music: {song.music_file.name} does not decode ({error})",
                        hint="convert it to Ogg Vorbis or WAV") from None
    if info.frames <= 0:
        raise SongError(path, f"music: {song.music_file.name} holds no audio (is it cut off?)",
                        hint="copy or convert the file again")
    music_s = info.frames / info.samplerate
    dance_end_s = song.offset_s + motion.duration_s
    if dance_end_s > music_s + 0.5:
        raise SongError(path, f"offset_s: the dance ends at {dance_end_s:.1f} s of music, "
                        f"but the music lasts {music_s:.1f} s")
    if song.preview_start_s + song.preview_length_s > music_s:
        raise SongError(path, f"preview_start_s: the preview runs to "
                        f"{song.preview_start_s + song.preview_length_s:.1f} s, past the "
                        f"music's end ({music_s:.1f} s)", hint=f"start it by "
                        f"{max(0.0, music_s - song.preview_length_s):.1f} s or shorten "
                        "preview_length_s")
    for number, label in enumerate(song.labels, start=1):
        if label.end_s > music_s:
            raise SongError(path, f"labels[{number}].end_s: {label.end_s:g} s is after the "
                            f"music's end ({music_s:.1f} s)")
    notes = []
    if song.offset_s < 0:
        notes.append(f"{path}: offset_s: the dance's first {-song.offset_s:.1f} s come before "
                     "the music starts and are never danced (cut them from the motion, or set "
                     "offset_s to 0 or more)")
    for note in notes:
        warnings.warn(note, SongWarning, stacklevel=3)
    return replace(song, music_duration_s=music_s, motion_duration_s=motion.duration_s,
                   warnings=song.warnings + tuple(notes))
