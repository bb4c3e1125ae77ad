"""Fuzzing the game's readers: random, truncated and mutated input into every parser a person
can feed (USB tracker reports, BVH, C3D, ``song.toml``, ``config.toml``, the song list, body
and camera calibration files, recorded plays).

The rule it checks (clonemotion/errors.py, DESIGN "Conventions"): whatever the bytes, a reader
raises nothing but the project's own errors — for the USB decoder its ``ReportError`` — and a
file reader's error names the file. Anything else (a ``KeyError``, ``ValueError``, ``TypeError``
escaping, an error that does not say which file, a crash of the interpreter) is a fault; the
input that caused it is kept in ``--keep`` to replay.

Mutations: bit flips, interesting bytes and numbers (NaN, infinities, huge, negative, zero),
spans deleted, duplicated or truncated, lines shuffled, and for TOML files values swapped for
values of other types, keys deleted and odd keys added (through a real TOML writer, so the
mutants get past the TOML parser to the checks behind it). USB reports are also re-sealed with
a correct CRC after mutation, so the decoder's later checks are reached too.

C3D files are read by ezc3d, a C++ library: each batch of cases runs in a forked child, so a
crash (a segmentation fault) is found and counted as a fault instead of ending the run.

    .venv/bin/python scripts/fuzz.py --count 1000000 --files 10000   # the full run
    .venv/bin/python scripts/fuzz.py --only usb --count 100000

prints ``name: value unit`` lines (cases and faults per target) and exits 1 on any fault.
"""

from __future__ import annotations

import argparse
import math
import os
import random
import re
import shutil
import signal
import struct
import sys
import tempfile
import time
import tomllib
import traceback
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
import tomlkit  # noqa: E402

from clonemotion.errors import CloneMotionError  # noqa: E402
from clonemotion.tracking import usbproto  # noqa: E402

INTERESTING_NUMBERS = ("nan", "inf", "-inf", "1e309", "-1e309", "0", "-0.0", "-1", "1e-320",
                       "99999999999999999999999", "-9223372036854775809", "3.4e38", "65536",
                       "2147483648", "1e6", "0.000001")
INTERESTING_TOKENS = ("\x00", "\"", "'", "[", "]", "[[", "]]", "{", "}", "=", "\n", "#", "\\",
                      ",", ".", "é", "\ufeff", "\r\n", "\t", "true", "false", "[]", "{}",
                      "\"\"", "1979-05-27T07:32:00Z", "inf", "nan", "-", "../", "/etc/passwd",
                      "ROOT", "JOINT", "End Site", "{", "}", "CHANNELS 6", "OFFSET",
                      "MOTION", "Frames:", "Frame Time:")
INTERESTING_BYTES = (0x00, 0x01, 0x7F, 0x80, 0xFF, 0xFE, 0x20, 0x0A, 0x22, 0x5B, 0x5D)


# --- mutations -------------------------------------------------------------------------------

def mutate_bytes(data: bytes, rng: random.Random) -> bytes:
    """One to four byte-level mutations of ``data``."""
    out = bytearray(data)
    for _ in range(rng.randint(1, 4)):
        choice = rng.randrange(8)
        size = len(out)
        if choice == 0 and size:  # flip bits
            for _ in range(rng.randint(1, 8)):
                out[rng.randrange(size)] ^= 1 << rng.randrange(8)
        elif choice == 1 and size:  # an interesting byte
            out[rng.randrange(size)] = rng.choice(INTERESTING_BYTES)
        elif choice == 2 and size:  # delete a span
            start = rng.randrange(size)
            del out[start:start + rng.randint(1, 64)]
        elif choice == 3 and size:  # duplicate a span
            start = rng.randrange(size)
            span = out[start:start + rng.randint(1, 256)]
            where = rng.randrange(size + 1)
            out[where:where] = span
        elif choice == 4 and size:  # truncate
            del out[rng.randrange(size):]
        elif choice == 5:  # insert a token
            where = rng.randrange(len(out) + 1)
            out[where:where] = rng.choice(INTERESTING_TOKENS).encode()
        elif choice == 6 and size:  # random bytes over a span
            start = rng.randrange(size)
            length = rng.randint(1, 16)
            out[start:start + length] = bytes(rng.randrange(256) for _ in range(length))
        elif choice == 7 and size:  # a 16- or 32-bit little-endian field set to an extreme
            start = rng.randrange(max(1, size - 4))
            width = rng.choice((2, 4))
            value = rng.choice((0, 1, 0x7F, 0x80, 0xFF, 0x7FFF, 0x8000, 0xFFFF, 0x7FFFFFFF,
                                0x80000000, 0xFFFFFFFF))
            out[start:start + width] = (value & ((1 << (8 * width)) - 1)).to_bytes(width,
                                                                                   "little")
    return bytes(out)


_NUMBER = re.compile(rb"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


def mutate_text(data: bytes, rng: random.Random) -> bytes:
    """Text-aware mutations: numbers, lines and tokens (falls back on byte mutations)."""
    choice = rng.randrange(5)
    if choice == 0:
        numbers = list(_NUMBER.finditer(data))
        if numbers:
            out = data
            for found in sorted(rng.sample(numbers, min(len(numbers), rng.randint(1, 3))),
                                key=lambda m: -m.start()):
                out = (out[:found.start()] + rng.choice(INTERESTING_NUMBERS).encode()
                       + out[found.end():])
            return out
    if choice == 1:
        lines = data.split(b"\n")
        if len(lines) > 1:
            action = rng.randrange(3)
            k = rng.randrange(len(lines))
            if action == 0:
                del lines[k]
            elif action == 1:
                lines.insert(rng.randrange(len(lines)), lines[k])
            else:
                j = rng.randrange(len(lines))
                lines[k], lines[j] = lines[j], lines[k]
            return b"\n".join(lines)
    if choice == 2:
        return data[:rng.randrange(len(data) + 1)]
    return mutate_bytes(data, rng)


def _odd_value(rng: random.Random, depth: int = 0):
    kinds = ["str", "int", "float", "bool", "date", "list", "table", "special"]
    if depth > 1:
        kinds = kinds[:5]
    kind = rng.choice(kinds)
    if kind == "str":
        return rng.choice(("", "x", "../../etc/passwd", "/", "é" * 3, "a" * 300, "nan",
                           "music.ogg", "motion.bvh", "\x01", "first-steps", "cm", "auto"))
    if kind == "int":
        return rng.choice((0, -1, 1, 2, 10, 11, 2**31, -(2**63), 2**63 - 1, 400, 100000))
    if kind == "float":
        return rng.choice((0.0, -0.0, -1.0, 1e-300, 1e300, 0.5, 1.7, 3600.5, 1e20))
    if kind == "bool":
        return rng.random() < 0.5
    if kind == "date":
        return rng.choice(("1979-05-27", "1979-05-27T07:32:00Z", "07:32:00"))
    if kind == "list":
        return [_odd_value(rng, depth + 1) for _ in range(rng.randrange(4))]
    if kind == "table":
        return {rng.choice(("a", "id", "x", "music", "unit")): _odd_value(rng, depth + 1)
                for _ in range(rng.randrange(3))}
    return rng.choice((math.nan, math.inf, -math.inf))


def _dump_toml(document) -> bytes:
    text = tomlkit.dumps(document)
    # tomlkit writes dates given as text as strings; make some real TOML dates
    return re.sub(r'"(1979-05-27(?:T07:32:00Z)?|07:32:00)"', r"\1", text).encode()


def mutate_toml(data: bytes, rng: random.Random) -> bytes:
    """Structured mutation: parse, change a value's type or size, drop or add keys, dump."""
    try:
        document = tomllib.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError):
        return mutate_text(data, rng)
    for _ in range(rng.randint(1, 3)):
        tables = [document]
        stack = [document]
        while stack:
            table = stack.pop()
            for value in table.values():
                if isinstance(value, dict):
                    tables.append(value)
                    stack.append(value)
                elif isinstance(value, list):
                    for item in value:
                        if isinstance(item, dict):
                            tables.append(item)
                            stack.append(item)
        table = rng.choice(tables)
        action = rng.randrange(5)
        keys = list(table)
        if action in (0, 1) and keys:  # a value of another type
            table[rng.choice(keys)] = _odd_value(rng)
        elif action == 2 and keys:  # a missing key
            del table[rng.choice(keys)]
        elif action == 3:  # an odd key
            table[rng.choice(("__import__", "exec", "x", "", " ", "ü", "a.b", "0"))] = \
                _odd_value(rng)
        elif keys:  # a number nudged or a list resized
            key = rng.choice(keys)
            value = table[key]
            if isinstance(value, bool):
                table[key] = not value
            elif isinstance(value, int | float):
                table[key] = type(value)(rng.choice((-1, 0, 2, 1000, 10**9))) * (
                    value if value and rng.random() < 0.5 else 1)
            elif isinstance(value, list):
                if value and rng.random() < 0.5:
                    del value[rng.randrange(len(value))]
                else:
                    value.append(value[0] if value else _odd_value(rng))
            else:
                table[key] = _odd_value(rng)
    try:
        return _dump_toml(document)
    except Exception:  # tomlkit refuses some mutants (a NaN in an odd place): mutate as text
        return mutate_text(data, rng)


# --- the USB decoder -------------------------------------------------------------------------

def usb_seeds(rng: random.Random, count: int = 64) -> list[bytes]:
    """Valid reports of every type, with and without ids, 0 to 32 points."""
    seeds = []
    for k in range(count):
        kind = rng.choice(list(usbproto.ReportType))
        n = rng.choice((0, 1, 5, 7, usbproto.MAX_POINTS))
        ids = [rng.choice((0, 1, 2, 3, 4, 0xFF, 9)) for _ in range(n)] \
            if rng.random() < 0.6 else None
        if kind is usbproto.ReportType.BLOBS_2D:
            report = usbproto.encode_report(
                kind, k, k * 8333, blobs_px=[[rng.uniform(0, 4000), rng.uniform(0, 4000)]
                                             for _ in range(n)],
                sensors=[rng.randrange(4) for _ in range(n)],
                sizes_px=[rng.randrange(1, 50) for _ in range(n)],
                brightness=[rng.randrange(256) for _ in range(n)], marker_ids=ids)
        else:
            report = usbproto.encode_report(
                kind, k, k * 8333, points_mm=[[rng.uniform(-3000, 3000) for _ in range(3)]
                                              for _ in range(n)], marker_ids=ids)
        seeds.append(report)
    return seeds


def _resealed(data: bytes) -> bytes:
    """``data`` with its last two bytes made the CRC of the rest (past the CRC check)."""
    if len(data) < 2:
        return data
    return data[:-2] + struct.pack("<H", usbproto.crc16(data[:-2]))


def usb_case(seeds: list[bytes], rng: random.Random) -> bytes:
    choice = rng.randrange(6)
    if choice == 0:  # random bytes
        return bytes(rng.randrange(256) for _ in range(rng.randrange(600)))
    seed = rng.choice(seeds)
    if choice == 1:  # truncated
        return seed[:rng.randrange(len(seed))]
    if choice == 2:  # a header that claims anything, re-sealed
        header = usbproto.HEADER.pack(b"CM", rng.choice((1, 1, 1, 0, 2, 255)),
                                      rng.choice((0, 1, 2, 3, 4, 255)), rng.randrange(256),
                                      rng.randrange(256), rng.randrange(65536),
                                      rng.randrange(2**32))
        body = bytes(rng.randrange(256) for _ in range(rng.randrange(450)))
        return _resealed(header + body + b"\0\0")
    mutant = mutate_bytes(seed, rng)
    return _resealed(mutant) if choice >= 4 else mutant


@dataclass
class Outcome:
    """What a target did over its cases."""

    name: str
    cases: int = 0
    refused: int = 0  # inputs the reader refused with the project's own error
    accepted: int = 0
    faults: list[str] = field(default_factory=list)
    seconds: float = 0.0


def fuzz_usb(count: int, seed: int, keep: Path | None) -> Outcome:
    """``count`` random, truncated and mutated reports into ``usbproto.decode_report``; a
    decoded report must also be consistent (shapes, finite points, ids)."""
    outcome = Outcome("usb")
    rng = random.Random(seed)
    seeds = usb_seeds(rng)
    started = time.perf_counter()
    for case in range(count):
        data = usb_case(seeds, rng)
        try:
            report = usbproto.decode_report(data)
        except usbproto.ReportError as error:
            outcome.refused += 1
            if not str(error):
                _fault(outcome, keep, case, data, "a ReportError without a message")
            continue
        except Exception as error:  # the fault this script looks for
            _fault(outcome, keep, case, data, _describe(error))
            continue
        outcome.accepted += 1
        problem = _report_problem(report)
        if problem:
            _fault(outcome, keep, case, data, problem)
    outcome.cases = count
    outcome.seconds = time.perf_counter() - started
    return outcome


def _report_problem(report: usbproto.Report) -> str | None:
    n = report.count
    if report.kind is usbproto.ReportType.BLOBS_2D:
        if report.blobs_px.shape != (n, 2) or len(report.sensors) != n:
            return f"a blob report of {n} blobs has arrays {report.blobs_px.shape}"
    elif report.points_mm.shape != (n, 3) or not np.isfinite(report.points_mm).all():
        return f"a point report of {n} points has points {report.points_mm.shape}, or NaN"
    if n > usbproto.MAX_POINTS:
        return f"{n} points decoded, more than {usbproto.MAX_POINTS}"
    return None


# --- files -----------------------------------------------------------------------------------

@dataclass
class FileTarget:
    """A reader of one kind of file: ``read(path)`` raises only CloneMotionError naming it."""

    name: str
    filename: str
    seeds: list[bytes]
    read: Callable[[Path], object]
    mutators: tuple[Callable[[bytes, random.Random], bytes], ...]
    setup: Callable[[Path], Path] | None = None  # makes the folder the file goes in
    isolate: bool = False  # run in forked children (a C library reads it)


def _describe(error: BaseException) -> str:
    where = traceback.extract_tb(error.__traceback__)[-1]
    return (f"{type(error).__name__}: {str(error)[:200]} (at {Path(where.filename).name}:"
            f"{where.lineno})")


def _fault(outcome: Outcome, keep: Path | None, case: int, data: bytes, problem: str) -> None:
    outcome.faults.append(f"case {case}: {problem}")
    if keep is not None:
        keep.mkdir(parents=True, exist_ok=True)
        (keep / f"{outcome.name}-{case}.bin").write_bytes(data)


def run_file_case(target: FileTarget, path: Path, data: bytes) -> str | None:
    """Write ``data`` to ``path`` and read it: None when the reader behaved, else the fault."""
    path.write_bytes(data)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            target.read(path)
    except CloneMotionError as error:
        message = str(error)
        if path.name not in message and path.parent.name not in message:
            return f"{type(error).__name__} does not name the file: {message[:200]}"
        if len(message.replace(str(path), "").strip(" :()")) < 8:
            return f"{type(error).__name__} does not say what is wrong: {message[:200]}"
        return "refused"
    except RecursionError:
        return "RecursionError (nesting too deep)"
    except Exception as error:  # the fault this script looks for
        return _describe(error)
    return None


def fuzz_file(target: FileTarget, count: int, seed: int, keep: Path | None,
              folder: Path) -> Outcome:
    outcome = Outcome(target.name)
    rng = random.Random(seed)
    home = folder / target.name
    home.mkdir(parents=True, exist_ok=True)
    where = target.setup(home) if target.setup else home
    path = where / target.filename
    cases = []
    for _ in range(count):
        data = rng.choice(target.seeds)
        data = rng.choice(target.mutators)(data, rng)
        if rng.random() < 0.3:  # a second round now and then
            data = rng.choice(target.mutators)(data, rng)
        cases.append(data)
    started = time.perf_counter()
    if target.isolate:
        results = _isolated(target, path, cases)
    else:
        results = [run_file_case(target, path, data) for data in cases]
    for case, (data, result) in enumerate(zip(cases, results)):
        if result is None:
            outcome.accepted += 1
        elif result == "refused":
            outcome.refused += 1
        else:
            _fault(outcome, keep, case, data, result)
    outcome.cases = count
    outcome.seconds = time.perf_counter() - started
    return outcome


def _isolated(target: FileTarget, path: Path, cases: list[bytes], batch: int = 200
              ) -> list[str | None]:
    """Run the cases in forked children, ``batch`` at a time; a child that dies of a signal
    has its batch run again one case a child, so the crashing input is named."""
    results: list[str | None] = []
    for start in range(0, len(cases), batch):
        chunk = cases[start:start + batch]
        answers = _in_child(target, path, chunk)
        if answers is None:
            answers = []
            for data in chunk:
                single = _in_child(target, path, [data])
                answers.append(single[0] if single is not None else _crash)
        results += answers
    return results


_crash = "the process crashed (killed by a signal) reading it"


def _in_child(target: FileTarget, path: Path, cases: list[bytes]) -> list[str | None] | None:
    """The cases' results from a forked child, or None if the child died of a signal."""
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: run, write one line per case, leave without cleanup
        os.close(read_end)
        try:
            with os.fdopen(write_end, "w") as out:
                for data in cases:
                    result = run_file_case(target, path, data)
                    out.write(("-" if result is None else result.replace("\n", " ")) + "\n")
            os._exit(0)
        except BaseException:
            os._exit(3)
    os.close(write_end)
    with os.fdopen(read_end) as answers:
        lines = answers.read().splitlines()
    _, status = os.waitpid(pid, 0)
    if os.WIFSIGNALED(status) or len(lines) != len(cases):
        return None
    return [None if line == "-" else line for line in lines]


# --- the seeds of each file target -----------------------------------------------------------

def _small_bvh() -> bytes:
    return (ROOT / "assets" / "motions" / "wave.bvh").read_bytes()


def _song_folder(home: Path) -> Path:
    """A song folder with a small motion and a short silent WAV, for song.toml mutants."""
    import soundfile

    folder = home / "fuzz-song"
    folder.mkdir(exist_ok=True)
    shutil.copy(ROOT / "assets" / "motions" / "wave.bvh", folder / "motion.bvh")
    if not (folder / "music.wav").exists():
        soundfile.write(folder / "music.wav", np.zeros(8000 * 40, dtype=np.int16), 8000)
    return folder


SONG_TOML = b"""title = "Fuzz"
artist = "CloneMotion"
bpm = 96.0
offset_s = 0.0
difficulty = 2
music = "music.wav"
motion = "motion.bvh"
preview_start_s = 1.0
preview_length_s = 12.0

[credits]
music = "m"
choreography = "c"

[licence]
music = "CC-BY-4.0"
choreography = "CC-BY-4.0"

[motion_options]
unit = "auto"
drop_first_frame = false
rig = "auto"

[[labels]]
name = "wave"
start_s = 1.0
end_s = 3.0
"""


def _read_song(path: Path) -> object:
    from clonemotion.songs.package import load_song

    return load_song(path.parent, check_media=True)


def _read_song_list(path: Path) -> object:
    from clonemotion.songs.library import SongList

    return SongList.load(path.parent).entries


def _song_list_folder(home: Path) -> Path:
    folder = home / "songs"
    for song_id in ("first-steps", "neon-shuffle", "thunder-stomp"):
        (folder / song_id).mkdir(parents=True, exist_ok=True)
        (folder / song_id / "song.toml").write_text("")
    return folder


def _read_config(path: Path) -> object:
    from clonemotion.config import load_config

    return load_config(path)


def _read_body(path: Path) -> object:
    from clonemotion.body.bodyfile import read_body_file

    return read_body_file(path)


def _plain_body() -> bytes:
    from dataclasses import asdict

    from clonemotion.kinematics.body import Body

    lines = [f"{name} = {value!r}" for name, value in asdict(Body.from_stature(1.7)).items()]
    return ("\n".join(lines) + "\n").encode()


def _cameras_seed() -> bytes:
    from clonemotion.tracking.camera_calibration import camera_calibration_text
    from tests.camera_scenes import BOARD, DATE, calibrated_cameras

    return camera_calibration_text(calibrated_cameras(), BOARD, DATE).encode()


def _read_cameras(path: Path) -> object:
    from clonemotion.tracking.camera_calibration import read_camera_calibration_file

    return read_camera_calibration_file(path)


def _read_c3d(path: Path) -> object:
    from clonemotion.tracking.c3d import read_marker_c3d

    return read_marker_c3d(path)


def _play_folder(home: Path) -> Path:
    folder = home / "play"
    if not folder.exists():
        shutil.copytree(ROOT / "tests" / "golden" / "first-steps-close", folder)
    return folder


def _read_play(path: Path) -> object:
    from clonemotion.game.playlog import read_play

    return read_play(path.parent)


def file_targets() -> list[FileTarget]:
    golden = ROOT / "tests" / "golden" / "first-steps-close"
    text = (mutate_text, mutate_bytes)
    toml = (mutate_toml, mutate_toml, mutate_text, mutate_bytes)
    return [
        FileTarget("bvh", "motion.bvh", [_small_bvh()],
                   lambda p: __import__("clonemotion.motion.bvh").motion.bvh.read_bvh(p), text),
        FileTarget("c3d", "markers.c3d", [(golden / "markers.c3d").read_bytes()], _read_c3d,
                   (mutate_bytes,), isolate=True),
        FileTarget("song.toml", "song.toml", [SONG_TOML], _read_song, toml,
                   setup=_song_folder),
        FileTarget("config.toml", "config.toml",
                   [(ROOT / "config.toml").read_bytes(),
                    b"[cabinet]\ncoin_mode = \"pay\"\ncoins_per_credit = 2\n"
                    b"[tracker]\nsource = \"natnet\"\nmarker_map = { head = \"rigidbody:Head\" }"
                    b"\nregistration = [1,0,0,0, 0,0,1,0, 0,-1,0,0]\n"], _read_config, toml),
        FileTarget("songlist.toml", "songlist.toml",
                   [(ROOT / "songs" / "songlist.toml").read_bytes()], _read_song_list, toml,
                   setup=_song_list_folder),
        FileTarget("body.toml", "body.toml", [(golden / "body.toml").read_bytes(),
                                              _plain_body()], _read_body, toml),
        FileTarget("cameras.toml", "cameras.toml", [_cameras_seed()], _read_cameras, toml),
        FileTarget("play.toml", "play.toml", [(golden / "play.toml").read_bytes()], _read_play,
                   toml, setup=_play_folder),
    ]


# --- the run ---------------------------------------------------------------------------------

def run(count: int, files: int, seed: int, only: set[str] | None = None,
        keep: Path | None = None) -> list[Outcome]:
    outcomes = []
    if only is None or "usb" in only:
        outcomes.append(fuzz_usb(count, seed, keep))
    with tempfile.TemporaryDirectory() as temporary:
        for number, target in enumerate(file_targets()):
            if only is None or target.name in only:
                outcomes.append(fuzz_file(target, files, seed * 1009 + number, keep,
                                          Path(temporary)))
    return outcomes


def _metric(name: str) -> str:
    return name.replace(".toml", "_toml")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--count", type=int, default=1_000_000, help="USB reports")
    parser.add_argument("--files", type=int, default=10_000, help="mutants of each file kind")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--only", action="append", help="a target (usb, bvh, c3d, song.toml, "
                        "config.toml, songlist.toml, body.toml, cameras.toml, play.toml)")
    parser.add_argument("--keep", type=Path, help="write the inputs that found faults here")
    parser.add_argument("--show", type=int, default=5, help="faults shown per target")
    args = parser.parse_args()
    signal.signal(signal.SIGINT, signal.default_int_handler)
    outcomes = run(args.count, args.files, args.seed, set(args.only) if args.only else None,
                   args.keep)
    total = 0
    for outcome in outcomes:
        name = _metric(outcome.name)
        print(f"fuzz.{name}.cases: {outcome.cases} x")
        print(f"fuzz.{name}.refused: {100 * outcome.refused / max(1, outcome.cases):.1f} %")
        print(f"fuzz.{name}.faults: {len(outcome.faults)} x")
        print(f"fuzz.{name}.time: {outcome.seconds:.1f} s")
        for fault in outcome.faults[:args.show]:
            print(f"  {outcome.name} {fault}", file=sys.stderr)
        total += len(outcome.faults)
    print(f"fuzz.faults: {total} x")
    return 1 if total else 0


if __name__ == "__main__":
    sys.exit(main())
