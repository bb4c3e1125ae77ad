"""Settings: each declared once here with its type, default and help; read from ``config.toml``.

Where the file comes from, first found wins: the ``--config`` option, ``$CLONEMOTION_CONFIG``,
``config.toml`` in the current folder. Without any, the defaults below hold. Unknown sections
and keys are errors (a mistyped setting must not be silently ignored), and so are values of
the wrong type or out of range; each error names the file, the key and what is allowed.
"""

from __future__ import annotations

import os
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from difflib import get_close_matches
from pathlib import Path
from typing import Any

from clonemotion.errors import ConfigError


@dataclass(frozen=True)
class Setting:
    section: str
    key: str
    kind: type
    default: Any
    help: str
    check: Callable[[Any], str | None] | None = None  # returns a complaint or None

    @property
    def name(self) -> str:
        return f"{self.section}.{self.key}"


def _one_of(*choices: str) -> Callable[[Any], str | None]:
    return lambda value: None if value in choices else f"must be one of {', '.join(choices)}"


def _between(low: float, high: float) -> Callable[[Any], str | None]:
    return lambda value: None if low <= value <= high else f"must be between {low} and {high}"


SETTINGS: tuple[Setting, ...] = (
    Setting("motion", "unit", str, "auto",
            "Length unit of BVH files: auto (guessed from the body's size), m, cm, mm, inch or "
            "cmu (CMU mocap units, 0.0254/0.45 m).",
            _one_of("auto", "m", "cm", "mm", "inch", "cmu")),
    Setting("motion", "game_fps", int, 60,
            "Frame rate, in frames per second, that motions on the game skeleton are "
            "resampled to.", _between(10, 240)),
    Setting("songs", "folder", str, "songs",
            "Folder that holds the song packages and songlist.toml; a relative path is taken "
            "from the folder of this settings file."),
    Setting("songs", "max_file_mb", int, 50,
            "Largest file, in MB, that `songs add` copies from removable media.",
            _between(1, 2000)),
    Setting("tracker", "source", str, "auto",
            "Where the markers come from: auto (the first of usb and natnet that answers), "
            "usb (a tracker of docs/usb-tracker-protocol.md), natnet (OptiTrack Motive), "
            "replay (a C3D recording), synthetic (the virtual dancer: demo mode) or camera "
            "(the cameras of [camera]).",
            _one_of("auto", "usb", "camera", "natnet", "replay", "synthetic")),
    Setting("tracker", "rate_hz", int, 120,
            "Samples per second asked of the tracker (usb) and assumed by the labeling; 0 "
            "keeps the device's own rate.", _between(0, 1000)),
    Setting("tracker", "usb_vendor_id", int, 0x1209,
            "USB vendor id of the tracker (0x1209: pid.codes, open-source hardware).",
            _between(0, 0xFFFF)),
    Setting("tracker", "usb_product_id", int, 0x0001,
            "USB product id of the tracker (0x0001 is pid.codes' test id: set your "
            "tracker's own).", _between(0, 0xFFFF)),
    Setting("tracker", "usb_serial", str, "",
            "Serial number of the USB tracker to use when several are plugged in; empty "
            "takes the first."),
    Setting("tracker", "natnet_server", str, "",
            "Address of the Motive computer, for commands (connect, model definitions); "
            "empty only listens for frames."),
    Setting("tracker", "natnet_multicast", str, "239.255.42.99",
            "Multicast group Motive streams to; empty for unicast.",
            lambda value: _ipv4_check(value, multicast=True, empty=True)),
    Setting("tracker", "natnet_interface", str, "0.0.0.0",
            "Local address to receive NatNet frames on (0.0.0.0: every interface).",
            lambda value: _ipv4_check(value, multicast=False, empty=False)),
    Setting("tracker", "natnet_data_port", int, 1511,
            "UDP port NatNet frames arrive on (Motive's default 1511).", _between(1, 65535)),
    Setting("tracker", "natnet_command_port", int, 1510,
            "Motive's command port (default 1510).", _between(1, 65535)),
    Setting("tracker", "marker_map", dict, {},
            "Where each of the five markers (head, left_hand, right_hand, left_foot, "
            "right_foot) comes from. natnet: 'Set:Marker', 'Set:N' (N-th marker of a set), "
            "'rigidbody:Name' or 'rigidbody:ID', 'label:MODEL:MARKER'. replay: C3D labels, "
            "'LFHD+RFHD' for a mean. Empty for replay: the file's own head, left_hand, ... "
            "labels.", lambda value: _marker_map_check(value)),
    Setting("tracker", "registration", list,
            [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0],
            "Device frame to game world frame, the 3 x 4 matrix [R | t] row by row (R a "
            "rotation, t metres): world = R device + t. Identity: the device already "
            "streams Y up, floor at 0, metres. Used by usb and natnet.",
            lambda value: _registration_check(value)),
    Setting("tracker", "replay_file", str, "",
            "C3D recording the replay source plays; a relative path is taken from the folder "
            "of this settings file."),
    Setting("labeling", "noise_mm", float, 3.0,
            "Measurement noise of the tracker's points, in mm (standard deviation per axis), "
            "for the labeling of unlabelled points.", _between(0.1, 50.0)),
    Setting("labeling", "max_predict_s", float, 0.1,
            "Longest occlusion, in seconds, the labeling fills by prediction (the marker is "
            "shown as estimated); longer, the marker is reported unseen.", _between(0.0, 1.0)),
    Setting("labeling", "confirm_frames", int, 3,
            "Samples a new point must persist before the labeling gives it to a lost marker "
            "(ghost points come and go).", _between(1, 30)),
    # [camera]: the camera source (clonemotion.tracking.camera): devices, blobs, triangulation
    Setting("camera", "devices", list, [],
            "The cameras, in the order of the calibration file: an index (0), a device path "
            "(/dev/video0), a video file or a folder of frames (replays and tests). One camera "
            "runs in the reduced 2D mode (depth from standing_distance_m).",
            lambda value: _camera_devices_check(value)),
    Setting("camera", "folder_fps", float, 60.0,
            "Frames per second of a folder of frames (and of a video file that does not say).",
            _between(1.0, 1000.0)),
    Setting("camera", "blob_threshold", int, 128,
            "Grey level (0-254) a marker's pixels reach and the background does not.",
            _between(0, 254)),
    Setting("camera", "blob_diameter_px", float, 6.0,
            "Expected diameter of a marker's bright spot, in pixels: much smaller or larger "
            "spots (hot pixels, lamps, merged markers) are ignored.", _between(1.0, 200.0)),
    Setting("camera", "blob_min_roundness", float, 0.6,
            "Least ratio of a spot's minor to major axis (1: a disc; two touching markers "
            "give about 0.5).", _between(0.0, 1.0)),
    Setting("camera", "epipolar_px", float, 2.0,
            "How far, in pixels, a blob may lie from the epipolar line of its match in "
            "another camera.", _between(0.1, 50.0)),
    Setting("camera", "reprojection_px", float, 2.0,
            "Largest reprojection error, in pixels, of a triangulated point in any camera "
            "that sees it; worse points are ghosts.", _between(0.1, 50.0)),
    Setting("camera", "standing_distance_m", float, 2.5,
            "One camera only (reduced 2D mode): the player's distance from the camera along "
            "its axis, in metres.", _between(0.3, 10.0)),
    Setting("plays", "folder", str, "plays",
            "Folder every play is recorded in (markers, body, settings, result) for "
            "`clonemotion replay --play`; a relative path is taken from the folder of this "
            "settings file. The operator may empty it at any time."),
    Setting("plays", "record", bool, True,
            "Record every play (false: keep no recordings)."),
    Setting("plays", "offset_ms", int, 0,
            "Audio and display latency, in ms, taken off the music clock so that the judge "
            "sees the player as the music heard them (the sync calibration sets it).",
            _between(-300, 300)),
    Setting("evaluation", "judge_window_s", float, 0.2,
            "Seconds either side of a key posture in which the closest moment counts: one "
            "visual reaction time (0.18-0.2 s).", _between(0.05, 0.5)),
    Setting("evaluation", "match_window_s", float, 0.6,
            "Seconds within which the curve fitting pairs a turning point of the player with "
            "the dance's.", _between(0.1, 2.0)),
    Setting("evaluation", "reaction_s", float, 0.2,
            "A timing error beyond this many seconds is worth timing advice.",
            _between(0.05, 1.0)),
    Setting("evaluation", "timing_scale_s", float, 1.0,
            "Mean timing error, in seconds per turning point, that halves the timing award.",
            _between(0.05, 10.0)),
    Setting("evaluation", "posture_scale", float, 0.06,
            "Posture error, in statures per second of dance, that halves the posture award.",
            _between(0.001, 1.0)),
    Setting("evaluation", "timing_weight", float, 0.3,
            "Share of the timing award in the final score; the posture award has the rest.",
            _between(0.0, 1.0)),
    Setting("evaluation", "max_advice", int, 3,
            "Most pieces of advice shown after a song.", _between(0, 10)),
    Setting("cabinet", "coin_mode", str, "home",
            "home (free play, no credit shown), free (free play, FREE PLAY shown) or pay (a "
            "credit starts a game). Coins are counted in the bookkeeping in every mode; only "
            "pay turns them into credits.", _one_of("home", "free", "pay")),
    Setting("cabinet", "coins_per_credit", int, 1,
            "Coins that make one credit (pay mode).", _between(1, 16)),
    Setting("cabinet", "songs_per_credit", int, 3,
            "Stages a game gives (a long song takes 2, a longer one 3).", _between(1, 5)),
    Setting("cabinet", "max_credits", int, 20,
            "Most credits the cabinet holds; a coin beyond them is counted in the bookkeeping "
            "but buys nothing.", _between(20, 100)),
    Setting("cabinet", "event_mode", bool, False,
            "Unlimited stages: a game lasts until the player leaves (pay mode still takes a "
            "credit to start)."),
    Setting("cabinet", "long_song_s", float, 150.0,
            "A song at least this many seconds long costs 2 stages.", _between(30.0, 3600.0)),
    Setting("cabinet", "longer_song_s", float, 300.0,
            "A song at least this many seconds long costs 3 stages (more than long_song_s).",
            _between(30.0, 3600.0)),
    Setting("cabinet", "service_pin", str, "",
            "PIN the operator menu asks for after the service key: empty for none, or 4 to 8 "
            "digits.", lambda value: _pin_check(value)),
    Setting("cabinet", "database", str, "cabinet.sqlite",
            "SQLite file of coins, credits, plays, high scores and bookkeeping; a relative "
            "path is taken from the folder of this settings file. Keep it on a local disk."),
    Setting("cabinet", "attract_sound_every", int, 1,
            "Play sound in the attract loop every this many rounds of it: 0 never, 1 always, "
            "2 to 5 every second to fifth round.", _between(0, 5)),
    # [input]: the cabinet's buttons (clonemotion.game.input) and the tracker as input.
    Setting("input", "keys", dict,
            {"coin": "5", "start": "return", "service": "9", "test": "f2", "left": "left",
             "right": "right", "select": "space", "back": "escape"},
            "Keyboard key of each cabinet action (coin, start, service, test, left, right, "
            "select, back): a pygame key name such as \"5\", \"return\", \"left shift\", "
            "\"keypad 5\", or a list of them. An action left out has no key.",
            lambda value: _input_map_check(value, str)),
    Setting("input", "joystick_buttons", dict,
            {"coin": 8, "start": 9, "service": 10, "test": 11, "select": 0, "back": 1},
            "Joystick (arcade encoder) button number of each cabinet action, or a list of "
            "them; every joystick plugged in maps alike. Left and right also come from the "
            "hat and from joystick_axis.", lambda value: _input_map_check(value, int)),
    Setting("input", "joystick_axis", int, 0,
            "Joystick axis whose two ends are left and right (-1: none, only the hat and "
            "buttons).", _between(-1, 15)),
    Setting("input", "coin_gap_ms", int, 100,
            "A coin switch closing within this many ms of the last coin is the same coin "
            "(contact bounce, a double pulse).", _between(0, 2000)),
    Setting("input", "coin_min_pulse_ms", int, 0,
            "A coin switch closure shorter than this many ms is noise, not a coin (0: every "
            "closure is a coin). Input is timed when the game reads it, once a frame, so keep "
            "it 0 unless the coin line is noisy and its pulses are long.", _between(0, 500)),
    Setting("input", "gestures", bool, True,
            "The tracker as input on the menus: a hand held above the head for 1 s selects, "
            "a sideways step of one foot and back moves left or right."),
    Setting("input", "import_folder", str, "",
            "Folder the operator menu imports song folders from (a USB stick's mount point); "
            "empty looks in /media, /run/media and /mnt."),
    # [display]: the window and what it shows (clonemotion.render).
    Setting("display", "width", int, 1280, "Width of the game's picture in pixels.",
            _between(320, 7680)),
    Setting("display", "height", int, 720, "Height of the game's picture in pixels.",
            _between(240, 4320)),
    Setting("display", "fullscreen", bool, False,
            "Fill the screen (a cabinet) instead of opening a window (a desk)."),
    Setting("display", "vsync", bool, True,
            "Wait for the screen's refresh before showing each frame (no tearing)."),
    Setting("display", "screen", int, 0,
            "Which screen the game opens on when several are plugged in (0: the first).",
            _between(0, 15)),
    Setting("display", "facing", str, "mirror",
            "How the character faces the player: mirror (it faces you and dances mirrored, as "
            "a teacher facing a class; you copy it like a mirror) or behind (seen from behind, "
            "not mirrored). The judge always compares you with the dance as you should do it.",
            _one_of("mirror", "behind")),
    # [audio]: music and sounds (clonemotion.audio).
    Setting("audio", "music_volume", float, 0.8, "Volume of the music (0 to 1).",
            _between(0.0, 1.0)),
    Setting("audio", "effects_volume", float, 0.6,
            "Volume of the judgement, coin and menu sounds (0 to 1).", _between(0.0, 1.0)),
    Setting("audio", "buffer_samples", int, 1024,
            "Mixer buffer in samples: smaller is less latency, too small crackles (256 to "
            "8192).", _between(256, 8192)),
    # [camera], calibration (clonemotion.tracking.charuco, `clonemotion calibrate cameras`).
    Setting("camera", "calibration_file", str, "cameras.toml",
            "Calibration file of the tracking cameras, written by `clonemotion calibrate "
            "cameras`; a relative path is taken from the folder of this settings file."),
    Setting("camera", "max_reprojection_px", float, 0.5,
            "Largest RMS reprojection error, in pixels, a camera calibration may have; a worse "
            "one is refused (a flat board, in focus, evenly lit gives 0.1 to 0.3).",
            _between(0.05, 5.0)),
    Setting("camera", "board_square_m", float, 0.11,
            "Side of the ChArUco board's squares as printed, in metres (measure it: printers "
            "scale). The board is 7 x 5 squares of DICT_4X4_50 markers.", _between(0.005, 1.0)),
    Setting("camera", "board_marker_m", float, 0.085,
            "Side of the ChArUco board's markers as printed, in metres (smaller than the "
            "squares).", _between(0.004, 1.0)),
)


def _camera_devices_check(value: list) -> str | None:
    for device in value:
        if isinstance(device, bool) or not isinstance(device, int | str):
            return f"must list camera indexes or paths, not {device!r}"
        if isinstance(device, int) and device < 0:
            return f"a camera index is 0 or more, not {device}"
        if isinstance(device, str) and not device.strip():
            return "must not list an empty path"
    return None


def _pin_check(value: str) -> str | None:
    if value == "" or (4 <= len(value) <= 8 and value.isascii() and value.isdigit()):
        return None
    return "must be empty (no PIN) or 4 to 8 digits"


def _input_map_check(value: dict, kind: type) -> str | None:
    from clonemotion.game.machine import Action

    names = [action.value for action in Action]
    unknown = sorted(set(value) - set(names))
    if unknown:
        return f"names unknown action(s) {', '.join(unknown)}; the actions are {', '.join(names)}"
    seen: dict = {}
    for action, given in value.items():
        for one in given if isinstance(given, list) else [given]:
            wrong = (not isinstance(one, kind) or isinstance(one, bool)
                     or (kind is str and not one.strip()) or (kind is int and one < 0))
            if wrong:
                what = "a key name" if kind is str else "a button number (0 or more)"
                return f"must give {action} {what} or a list of them, not {one!r}"
            key = one.strip().lower() if kind is str else one
            if key in seen and seen[key] != action:
                return f"gives {one!r} to both {seen[key]} and {action}"
            seen[key] = action
    return None


def _ipv4_check(value: str, *, multicast: bool, empty: bool) -> str | None:
    import ipaddress

    if not value:
        return None if empty else "must be an IPv4 address"
    try:
        address = ipaddress.IPv4Address(value)
    except ValueError:
        return "must be an IPv4 address (like 239.255.42.99)"
    if multicast and not address.is_multicast:
        return "must be a multicast address (224.0.0.0 to 239.255.255.255), or empty"
    return None


def _marker_map_check(value: dict) -> str | None:
    from clonemotion.kinematics.markers import MARKERS as markers

    unknown = sorted(set(value) - set(markers))
    if unknown:
        return f"names unknown marker(s) {', '.join(unknown)}; the markers are " \
               f"{', '.join(markers)}"
    if not all(isinstance(spec, str) and spec for spec in value.values()):
        return "must give each marker a non-empty string"
    return None


def _registration_check(value: list) -> str | None:
    import numpy as np

    if len(value) != 12 or not all(isinstance(v, int | float) and not isinstance(v, bool)
                                   for v in value):
        return "must be 12 numbers: the rows of [R | t]"
    matrix = np.array(value, dtype=float).reshape(3, 4)
    rotation = matrix[:, :3]
    if not np.isfinite(matrix).all() or not np.allclose(rotation @ rotation.T, np.eye(3),
                                                        atol=1e-3) \
            or np.linalg.det(rotation) < 0:
        return "must have a rotation (orthonormal, determinant +1) in its first three columns"
    return None


class Config:
    """Effective settings: ``config["motion.unit"]``."""

    def __init__(self, values: Mapping[str, Any], source: str | None) -> None:
        self._values = dict(values)
        self.source = source

    def __getitem__(self, name: str) -> Any:
        return self._values[name]

    def items(self) -> list[tuple[str, Any]]:
        return sorted(self._values.items())

    def path(self, name: str) -> Path:
        """A path setting, relative paths taken from the settings file's folder (or the
        current folder when only defaults apply)."""
        value = Path(self[name]).expanduser()
        if value.is_absolute():
            return value
        return (Path(self.source).parent if self.source else Path.cwd()) / value


def value_text(name: str, value: Any) -> str:
    """A setting's value as it is written in the settings file (USB ids in hex)."""
    import tomlkit

    if name.endswith(("_vendor_id", "_product_id")):
        return f"0x{value:04x}"
    if isinstance(value, dict):
        table = tomlkit.inline_table()
        table.update(value)
        return table.as_string()
    return tomlkit.item(value).as_string()


def defaults() -> Config:
    return Config({s.name: s.default for s in SETTINGS}, None)


def config_path(explicit: str | Path | None = None) -> Path | None:
    """The config file that applies, or None when only defaults apply."""
    if explicit is not None:
        return Path(explicit)
    from_env = os.environ.get("CLONEMOTION_CONFIG")
    if from_env:
        return Path(from_env)
    local = Path("config.toml")
    return local if local.is_file() else None


def load_config(explicit: str | Path | None = None) -> Config:
    """Read and check the settings file that applies (see the module docstring)."""
    path = config_path(explicit)
    if path is None:
        return defaults()
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such settings file; check --config or "
                          "$CLONEMOTION_CONFIG") from None
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError(f"{path}: cannot be read ({error})") from None
    return parse_config(text, str(path))


def usable_config(explicit: str | Path | None = None) -> tuple[Config, list[str]]:
    """The settings file that applies with each wrong setting at its default, and what is wrong
    with it (for ``clonemotion doctor``, which looks at the devices all the same)."""
    try:
        return load_config(explicit), []
    except ConfigError as error:
        problems = [str(error)]
    path = config_path(explicit)
    values = {s.name: s.default for s in SETTINGS}
    try:
        document = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return Config(values, str(path)), problems  # nothing in it can be used
    problems = []
    for section, table in document.items():
        parts = ([{section: {key: value}} for key, value in table.items()]
                 if isinstance(table, dict) else [{section: table}])
        for part in parts:
            try:
                _apply(part, values, str(path))
            except ConfigError as error:
                problems.append(str(error))
    return Config(values, str(path)), problems


def parse_config(text: str, source: str = "<config>") -> Config:
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{source}: not valid TOML: {error}") from None
    values = {s.name: s.default for s in SETTINGS}
    _apply(document, values, source)
    return Config(values, source)


def with_overrides(config: Config, document: Mapping[str, Any], source: str) -> Config:
    """``config`` with the settings of ``document`` (``{section: {key: value}}``, checked as a
    settings file's are, errors naming ``source``) put over it; the file it came from stays its
    source."""
    values = dict(config.items())
    _apply(document, values, source)
    return Config(values, config.source)


def _apply(document: Mapping[str, Any], values: dict[str, Any], source: str) -> None:
    declared = {s.name: s for s in SETTINGS}
    sections = {s.section for s in SETTINGS}
    for section, table in document.items():
        if section not in sections:
            raise ConfigError(f"{source}: unknown section [{section}]"
                              f"{_suggest(section, sections)}; sections are "
                              f"{', '.join(sorted(sections))}")
        if not isinstance(table, dict):
            raise ConfigError(f"{source}: '{section}' must be a [section] of settings")
        for key, value in table.items():
            name = f"{section}.{key}"
            setting = declared.get(name)
            if setting is None:
                known = [s.key for s in SETTINGS if s.section == section]
                raise ConfigError(f"{source}: unknown setting {name}{_suggest(key, known)}; "
                                  f"[{section}] has {', '.join(known)}")
            values[name] = _checked(setting, value, source)


def _checked(setting: Setting, value: Any, source: str) -> Any:
    wrong_type = (not isinstance(value, setting.kind)
                  or (setting.kind is int and isinstance(value, bool)))
    if setting.kind is float and isinstance(value, int) and not isinstance(value, bool):
        value, wrong_type = float(value), False
    if wrong_type:
        raise ConfigError(f"{source}: {setting.name} must be {setting.kind.__name__}, not "
                          f"{value!r} ({setting.help})")
    complaint = setting.check(value) if setting.check else None
    if complaint:
        raise ConfigError(f"{source}: {setting.name} = {value!r} {complaint}")
    return value


def _suggest(word: str, choices) -> str:
    close = get_close_matches(word, list(choices), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""
