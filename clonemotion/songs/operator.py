"""What the operator does with songs: check them, add them from removable media, turn any BVH
into a playable song. Each step validates before it changes anything, and a song folder appears
in the library whole or not at all."""

from __future__ import annotations

import os
import re
import shutil
import tempfile
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tomlkit
from scipy.signal import find_peaks

from clonemotion.atomicfile import write_atomic
from clonemotion.errors import CloneMotionError, SongError, SongWarning
from clonemotion.kinematics import GAME_JOINTS
from clonemotion.motion import Motion, map_to_game, read_bvh, write_bvh
from clonemotion.songs.library import SongList
from clonemotion.songs.package import SONG_FILE, SONG_ID, Song, load_song, unhuman_stature_m

Progress = Callable[[str], None]
_MAX_FILES = 64


def _quiet(_: str) -> None:
    pass


@dataclass(frozen=True)
class CheckResult:
    song_id: str
    song: Song | None
    error: str | None


def check_songs(folder: Path, progress: Progress = _quiet) -> list[CheckResult]:
    """Every song in the list and every song folder, fully checked (motion and music too)."""
    listed = SongList.load(folder)
    ids = list(listed.ids())
    ids += sorted(p.name for p in folder.iterdir()
                  if (p / SONG_FILE).is_file() and p.name not in ids)
    results = []
    for number, song_id in enumerate(ids, start=1):
        progress(f"checking {song_id} ({number}/{len(ids)})")
        try:
            results.append(CheckResult(song_id, load_song(folder / song_id), None))
        except CloneMotionError as error:
            results.append(CheckResult(song_id, None, str(error)))
    return results


def _free_id(folder: Path, song_id: str, hint: str, where: Path | None = None) -> SongList:
    """The song list, once ``song_id`` is known to be a free, valid id in the library."""
    if not SONG_ID.match(song_id):
        raise SongError(where, f"{song_id!r} is not a song id", hint=hint)
    target = folder / song_id
    if target.exists():
        raise SongError(target, "a song with this id is already in the library",
                        hint="remove it first with `clonemotion songs remove`, or choose "
                        "another id")
    return SongList.load(folder)


def _install(folder: Path, song_id: str, songs: SongList, fill: Callable[[Path], None],
             progress: Progress, origin: Path | str) -> Song:
    """Make the song in a staging folder inside the library, check it, move it into place in
    one rename and list it: the library gets the whole song or nothing. Errors name what the
    operator gave rather than the staging folder: ``origin``, a song folder (its files in the
    staged ones' place) or what the song is made from."""
    staging = Path(tempfile.mkdtemp(prefix=".incoming-", dir=folder))
    try:
        staged = staging / song_id
        staged.mkdir()
        try:
            fill(staged)
            progress("checking the song")
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", SongWarning)  # shown once, from the library
                load_song(staged)
        except SongError as error:
            if isinstance(origin, Path):
                raise SongError(None, str(error).replace(str(staged), str(origin))) from None
            said = str(error).replace(f"{staged}{os.sep}", "")  # "ORIGIN: song.toml: ..."
            raise SongError(None, f"{origin}: {said}") from None
        os.replace(staged, folder / song_id)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    songs.add(song_id)
    songs.save()
    return load_song(folder / song_id)


def add_song(source: Path, folder: Path, *, max_file_mb: int,
             progress: Progress = _quiet) -> Song:
    """Copy a song folder (from a USB stick, say) into the library and list it.

    Refused, each with its own message: a folder that is not a song id, one already in the
    library, links that point outside the song's folder, files over ``max_file_mb``, more than
    64 files, and anything :func:`load_song` refuses (music that does not decode included).
    """
    source = Path(source)
    if not source.is_dir():
        raise SongError(source, "does not exist or is not a folder", hint="check the path")
    if not (source / SONG_FILE).is_file():
        raise SongError(source, f"is not a song folder (it has no {SONG_FILE})")
    song_id = source.resolve().name
    songs = _free_id(folder, song_id, "rename the folder with lower-case letters, digits and '-'",
                     where=source)
    files = _files_to_copy(source, max_file_mb * 1024 * 1024)

    def copy(staged: Path) -> None:
        for number, (relative, real) in enumerate(files, start=1):
            progress(f"copying {relative} ({number}/{len(files)})")
            destination = staged / relative
            destination.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(real, destination)

    return _install(folder, song_id, songs, copy, progress, source)


def _files_to_copy(source: Path, max_bytes: int) -> list[tuple[Path, Path]]:
    root = source.resolve()
    files = []
    for directory, subfolders, names in os.walk(source):
        for name in names + [s for s in subfolders if (Path(directory) / s).is_symlink()]:
            path = Path(directory) / name
            relative = path.relative_to(source)
            real = path.resolve()
            if real != root and root not in real.parents:
                raise SongError(path, "is a link that points outside the song folder "
                                f"(to {real}); it is not copied",
                                hint="copy the file itself into the folder")
            if real.is_dir():
                raise SongError(path, "links to folders are not copied")
            if not real.is_file():
                raise SongError(path, "is not a regular file (a device or a pipe?); it is "
                                "not copied")
            size = real.stat().st_size
            if size > max_bytes:
                raise SongError(path, f"is {size / 1e6:.1f} MB, more than the "
                                f"{max_bytes / 1e6:.0f} MB a song file may have",
                                hint="raise the songs.max_file_mb setting if the file is right")
            files.append((relative, real))
            if len(files) > _MAX_FILES:
                raise SongError(source, f"holds more than {_MAX_FILES} files; a song needs "
                                "song.toml, its motion and its music")
    return files


def remove_song(folder: Path, song_id: str) -> None:
    """Take a song off the list and delete its folder."""
    songs = SongList.load(folder)
    songs.remove(song_id)
    songs.save()
    target = folder / song_id
    if target.is_dir():
        shutil.rmtree(target)


def detect_tempo_bpm(motion: Motion, low_bpm: float = 70.0, high_bpm: float = 180.0) -> float:
    """An estimate of the dance's tempo from how its hands, feet and head speed up and slow down.

    Dancers move with the music: the summed speed of those points repeats every beat, every
    bar or every phrase of 2^n beats. The strongest repetition between one beat at
    ``high_bpm`` and 20 s is taken and halved or doubled into ``low_bpm``..``high_bpm``.
    """
    mapped = map_to_game(motion).motion
    points = [GAME_JOINTS.index(j) for j in ("left_hand", "right_hand", "left_foot",
                                              "right_foot", "head")]
    speed = np.linalg.norm(np.diff(mapped.positions_m[:, points], axis=0), axis=-1).sum(axis=1)
    speed = speed - speed.mean()
    if len(speed) < 4 or not np.any(np.abs(speed) > 1e-12):
        raise SongError(None, "the motion is too short or too still to find its tempo",
                        hint="give the tempo with --bpm")
    correlation = np.correlate(speed, speed, mode="full")[len(speed) - 1:]
    correlation /= correlation[0]
    shortest = max(1, int(motion.fps * 60.0 / high_bpm))
    longest = min(len(correlation) // 2, int(20.0 * motion.fps))
    peaks, _ = find_peaks(correlation[: longest + 1], prominence=0.02)
    peaks = peaks[peaks >= shortest]
    if len(peaks) == 0:
        raise SongError(None, "no steady beat found in the motion", hint="give it with --bpm")
    best = peaks[np.argmax(correlation[peaks])]
    left, middle, right = correlation[best - 1: best + 2]
    curvature = left - 2 * middle + right
    period = best + (0.5 * (left - right) / curvature if curvature else 0.0)
    bpm = 60.0 * motion.fps / period
    while bpm < low_bpm:
        bpm *= 2.0
    while bpm > high_bpm:
        bpm /= 2.0
    return float(bpm)


def _music_length_s(path: Path) -> float:
    import soundfile

    try:
        return soundfile.info(str(path)).duration
    except (RuntimeError, soundfile.LibsndfileError) as error:
        raise SongError(path, f"does not decode as music ({error})",
                        hint="convert it to Ogg Vorbis or WAV") from None


def slug(title: str) -> str:
    """A song id from a title: "Chicken Dance!" → "chicken-dance" ("" when nothing is left)."""
    return re.sub(r"[^a-z0-9]+", "-", title.lower()).strip("-")[:63].strip("-")


def import_bvh(bvh_path: Path, folder: Path, *, title: str, music: Path | None = None,
               bpm: float | None = None, song_id: str | None = None, artist: str = "unknown",
               unit: str | float = "auto", drop_first_frame: bool = False, fps: float = 60.0,
               progress: Progress = _quiet, rig: str | dict[str, str] = "auto") -> Song:
    """Turn a BVH into a song package in the library and list it.

    The rig is mapped onto the game skeleton and resampled to ``fps``; without music a click
    track at the given (or detected) tempo makes the song playable.
    """
    from clonemotion.songs.synth import click_track, write_ogg

    if not title.strip():
        raise SongError(None, "the title is empty", hint="give the song a title with --title")
    if song_id is None:
        song_id = slug(title)
        if not song_id:
            raise SongError(None, f"the title {title!r} has no letters or digits to make a "
                            "song id from", hint="give one with --id")
    songs = _free_id(folder, song_id, "use lower-case letters, digits and '-' with --id")
    if music is not None and Path(music).suffix.lower() not in (".ogg", ".wav", ".flac"):
        raise SongError(music, "music must be an Ogg Vorbis, WAV or FLAC file")
    if bpm is not None and not 20 <= bpm <= 400:
        raise SongError(None, f"--bpm {bpm:g} is not a dance tempo",
                        hint="give one from 20 to 400 beats per minute")
    progress(f"reading {bvh_path}")
    bvh = read_bvh(bvh_path, unit=unit, drop_first_frame=drop_first_frame)
    source = bvh.motion
    progress("mapping onto the game skeleton")
    mapped = map_to_game(source, rig)
    stature_m = unhuman_stature_m(mapped.motion.skeleton)
    if stature_m is not None:
        raise SongError(bvh_path, f"in {bvh.unit} its dancer is {stature_m:.2f} m tall",
                        hint="give the file's length unit with --unit: m, cm, mm, inch or cmu")
    if mapped.rig == "cmu" and not drop_first_frame:
        progress("note: CMU conversions add a T-pose as frame 0; --drop-first-frame drops it")
    motion = mapped.motion.resampled(fps)
    if bpm is None:
        bpm = round(detect_tempo_bpm(source), 2)
        progress(f"tempo found: {bpm:g} beats per minute")
    if music is not None:
        music_s = _music_length_s(Path(music))
        if music_s + 0.5 < motion.duration_s:
            raise SongError(music, f"lasts {music_s:.1f} s, but the dance lasts "
                            f"{motion.duration_s:.1f} s", hint="give music at least as long "
                            "as the dance, or leave out --music for a click track")

    def write(staged: Path) -> None:
        write_bvh(staged / "motion.bvh", motion)
        if music is None:
            progress("writing a click track")
            rate = 44100
            write_ogg(staged / "music.ogg", click_track(bpm, motion.duration_s + 2.0, rate), rate)
            music_name, music_credit = "music.ogg", "click track made by CloneMotion"
        else:
            music_name = "music" + Path(music).suffix.lower()
            try:
                shutil.copyfile(music, staged / music_name)
            except OSError as error:
                raise SongError(music, f"cannot be copied: {error.strerror}") from None
            music_credit = f"from {Path(music).name}"
        length_s = motion.duration_s
        document = tomlkit.document()
        document.add(tomlkit.comment(f"Made by `clonemotion songs import-bvh` from "
                                     f"{Path(bvh_path).name}."))
        for key, value in (("title", title), ("artist", artist), ("bpm", float(bpm)),
                           ("offset_s", 0.0), ("difficulty", 3), ("music", music_name),
                           ("motion", "motion.bvh"),
                           ("preview_start_s", round(min(10.0, length_s / 4), 2)),
                           ("preview_length_s", round(max(1.0, min(12.0, length_s / 2)), 2))):
            document[key] = value
        document["credits"] = {"music": music_credit,
                               "choreography": f"from {Path(bvh_path).name}"}
        document["licence"] = {"music": "check before public use",
                               "choreography": "check before public use"}
        document["motion_options"] = {"unit": "cm"}
        write_atomic(staged / SONG_FILE, tomlkit.dumps(document))

    return _install(folder, song_id, songs, write, progress, f"the song made from {bvh_path}")


CHOREOGRAPHY_FILE = "choreo.toml"
MUSIC_RECIPE_FILE = "music.toml"


def build_song(folder: Path, progress: Progress = _quiet) -> Song:
    """Make a bundled song's motion and music from the recipes committed beside them.

    ``choreo.toml`` compiles to the motion file and ``music.toml`` renders to the music file
    that ``song.toml`` names; the song's tempo must be the tempo of both recipes.
    """
    import tomllib

    from clonemotion.songs.choreo import compile_choreography
    from clonemotion.songs.synth import render, write_ogg

    song = load_song(folder, check_media=False)
    recipes = {name: folder / name for name in (CHOREOGRAPHY_FILE, MUSIC_RECIPE_FILE)
               if (folder / name).is_file()}
    if not recipes:
        raise SongError(folder, f"has neither {CHOREOGRAPHY_FILE} nor {MUSIC_RECIPE_FILE} to "
                        "build from")
    documents = {}
    for name, path in recipes.items():  # every tempo is checked before anything is written
        try:
            documents[name] = tomllib.loads(path.read_text(encoding="utf-8"))
        except tomllib.TOMLDecodeError as error:
            raise SongError(path, f"not valid TOML: {error}") from None
        except (OSError, UnicodeDecodeError) as error:
            raise SongError(path, f"cannot be read ({error})") from None
        bpm = documents[name].get("bpm")
        if isinstance(bpm, (int, float)) and abs(float(bpm) - song.bpm) > 1e-9:
            raise SongError(path, f"bpm: {bpm:g} differs from the song's {song.bpm:g} in "
                            f"{SONG_FILE}", hint="one tempo for the song, its dance and its "
                            "music")
    if MUSIC_RECIPE_FILE in recipes and song.music_file.suffix.lower() != ".ogg":
        raise SongError(folder / SONG_FILE, "music: a rendered song's music must be .ogg")
    if CHOREOGRAPHY_FILE in recipes:
        progress(f"{song.id}: compiling {CHOREOGRAPHY_FILE}")
        motion = compile_choreography(documents[CHOREOGRAPHY_FILE],
                                      str(recipes[CHOREOGRAPHY_FILE]))
        write_bvh(song.motion_file, motion)
    if MUSIC_RECIPE_FILE in recipes:
        progress(f"{song.id}: rendering {MUSIC_RECIPE_FILE}")
        samples, rate = render(documents[MUSIC_RECIPE_FILE], str(recipes[MUSIC_RECIPE_FILE]))
        write_ogg(song.music_file, samples, rate)
    progress(f"{song.id}: checking")
    return load_song(folder)
