"""The headless cabinet: the whole state machine on a simulated clock, as fast as the CPU
allows, with input actions from a script and a synthetic dancer for the players — for tests,
soak runs and trying the game without a cabinet (``clonemotion play --headless``).

A script is TOML::

    seed = 7                 # the dancers' noise and the demo's song choice
    end_s = 1500             # stop here at the latest (simulated seconds)

    [settings.cabinet]       # settings for this run, over those of config.toml
    coin_mode = "pay"

    [[players]]              # who dances, one per game, in turn
    stature_m = 1.68
    delay_s = 0.12           # how late they follow (seconds)
    noise_m = 0.004          # tracker noise
    amplitude = { right_hand = 0.6 }   # a timid right arm

    [[press]]                # a cabinet button at a time
    t_s = 3.0
    action = "coin"          # coin, start, service, test, left, right, select, back

    [[press]]                # or some seconds after a screen comes up
    on = "results"           # attract, select, calibration, play, results, name_entry, ...
    after_s = 2.0
    action = "start"

    [[screenshot]]           # a picture of the screen (hosts that draw: the window)
    on = "play"              # or t_s, as for a press
    after_s = 5.0
    file = "play.png"        # relative to the script's folder

The presses are taken in order, and so are the screenshots: each waits for its time, or for
its screen to be up for ``after_s`` (counted from when it last came up), after the one before
it. The host stops at ``end_s``, or once every press is done and the cabinet is back in its
attract loop; presses never done (the cabinet went another way than the script expected) are
reported.
"""

from __future__ import annotations

import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from clonemotion.body.calibrate import calibration_pose
from clonemotion.errors import ConfigError
from clonemotion.game.dancer import DanceMarkers
from clonemotion.game.machine import Action, Machine, Transition
from clonemotion.game.states import SCREENS
from clonemotion.kinematics.body import MAX_STATURE_M, MIN_STATURE_M, Body
from clonemotion.tracking.frame import MarkerFrame

TICK_HZ = 60.0
TRACKER_HZ = 60.0
SCREEN_NAMES = (*SCREENS, "operator")


@dataclass(frozen=True)
class Dancer:
    """A synthetic player: their body, how late they follow, how they differ, how noisy."""

    stature_m: float = 1.70
    delay_s: float = 0.1
    noise_m: float = 0.004
    amplitude: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Press:
    """A button at ``t_s``, or ``after_s`` after the screen ``on`` comes up."""

    action: Action
    t_s: float | None = None
    on: str | None = None
    after_s: float = 0.0


@dataclass(frozen=True)
class Shot:
    """A screenshot at ``t_s``, or ``after_s`` after the screen ``on`` comes up, to ``path``."""

    path: Path
    t_s: float | None = None
    on: str | None = None
    after_s: float = 0.0


@dataclass(frozen=True)
class Script:
    presses: tuple[Press, ...]
    players: tuple[Dancer, ...]
    seed: int = 0
    end_s: float = 3600.0
    settings: dict = field(default_factory=dict)
    path: Path | None = None
    shots: tuple[Shot, ...] = ()


@dataclass(frozen=True)
class Run:
    """What a headless run did: its changes of screen, and the presses it never got to."""

    transitions: list[Transition]
    undone: tuple[Press, ...]


def load_script(path: str | Path) -> Script:
    """A headless script; every fault names the file, the entry and what is allowed."""
    path = Path(path)
    try:
        document = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such script") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as error:
        raise ConfigError(f"{path}: cannot be read as TOML ({error})") from None
    unknown = set(document) - {"seed", "end_s", "players", "press", "settings", "screenshot"}
    if unknown:
        raise ConfigError(f"{path}: unknown keys {', '.join(sorted(unknown))} (a script has "
                          "seed, end_s, [settings], [[players]], [[press]] and "
                          "[[screenshot]])")
    settings = document.get("settings", {})
    if not isinstance(settings, dict):
        raise ConfigError(f"{path}: settings must be a table of [settings.<section>] tables")
    presses = []
    names = ", ".join(action.value for action in Action)
    for number, entry in enumerate(document.get("press", []), start=1):
        try:
            action = Action(str(entry["action"]))
        except (KeyError, TypeError, ValueError):
            raise ConfigError(f"{path}: press {number} needs an action ({names}); it is "
                              f"{entry!r}") from None
        presses.append(Press(action, *_moment(path, "press", number, entry, "action")))
    shots = []
    for number, entry in enumerate(document.get("screenshot", []), start=1):
        if not isinstance(entry.get("file") if isinstance(entry, dict) else None, str):
            raise ConfigError(f"{path}: screenshot {number} needs a file (a PNG's name, from "
                              f"the script's folder); it is {entry!r}")
        shots.append(Shot(path.parent / entry["file"],
                          *_moment(path, "screenshot", number, entry, "file")))
    players = []
    for number, entry in enumerate(document.get("players", [{}]), start=1):
        try:
            dancer = Dancer(**entry)
            amplitude = {str(k): float(v) for k, v in dict(dancer.amplitude).items()}
            dancer = Dancer(float(dancer.stature_m), float(dancer.delay_s),
                            float(dancer.noise_m), amplitude)
        except (TypeError, ValueError) as error:
            raise ConfigError(f"{path}: player {number}: {error} (a player has stature_m, "
                              "delay_s, noise_m and amplitude)") from None
        if not MIN_STATURE_M <= dancer.stature_m <= MAX_STATURE_M:
            raise ConfigError(f"{path}: player {number}: a stature of {dancer.stature_m} m is "
                              f"not a person's ({MIN_STATURE_M}-{MAX_STATURE_M} m)")
        players.append(dancer)
    try:
        seed, end_s = int(document.get("seed", 0)), float(document.get("end_s", 3600.0))
    except (TypeError, ValueError):
        raise ConfigError(f"{path}: seed must be a whole number and end_s seconds") from None
    return Script(tuple(presses), tuple(players), seed, end_s, settings, path, tuple(shots))


class DancerAtTheCabinet:
    """Makes the tracker frames of the script's players: the calibration pose while asked for
    it, the song's dance (late, noisy, with their own amplitudes) while it plays."""

    def __init__(self, script: Script) -> None:
        self.script = script
        self.rng = np.random.default_rng(script.seed)
        self.games = 0
        self.dancer = script.players[0]
        self._markers: dict = {}

    def new_game(self) -> None:
        self.dancer = self.script.players[self.games % len(self.script.players)]
        self.games += 1

    def frame(self, machine: Machine, now_s: float) -> MarkerFrame | None:
        state, cabinet = machine.state, machine.cabinet
        dancer = self.dancer
        if state.name == "calibration":
            _, markers = calibration_pose(Body.from_stature(dancer.stature_m))
        elif state.name in ("play", "practice"):
            music = state.music_t_s(cabinet, now_s - dancer.delay_s * state.speed)
            markers = self._dance(cabinet, music)
        else:
            return None
        noisy = markers + self.rng.normal(0.0, dancer.noise_m, markers.shape)
        return MarkerFrame(now_s, noisy, np.ones(len(markers), dtype=bool))

    def _dance(self, cabinet, music_t_s: float) -> np.ndarray:
        song, player = cabinet.song, cabinet.setup.calibration
        key = (song.id, player, tuple(sorted(self.dancer.amplitude.items())))
        if key not in self._markers:
            motion, _ = cabinet.prepared(song, player)
            self._markers = {key: DanceMarkers(motion, self.dancer.amplitude)}
        return self._markers[key].at(music_t_s - song.offset_s)


class ScriptedCabinet:
    """What a script does at a cabinet, whichever host runs it: its presses when they are due,
    its dancers' tracker frames, and a line per change of screen. The headless host runs it on
    a simulated clock; the window host on its own (a demo, the test under a virtual screen)."""

    def __init__(self, script: Script, report: Callable[[str], None] = print) -> None:
        self.script = script
        self.report = report
        self.dancer = DancerAtTheCabinet(script)
        self.presses = list(script.presses)
        self._shown = 0

    def press(self, machine: Machine, now_s: float) -> None:
        """The presses due at ``now_s``, in order."""
        while self.presses and due(self.presses[0], machine, now_s):
            machine.action(self.presses.pop(0).action, now_s)

    def dance(self, machine: Machine, now_s: float) -> None:
        """The players' tracker frame at ``now_s``, on the screens that watch them."""
        if machine.watching:
            frame = self.dancer.frame(machine, now_s)
            if frame is not None:
                machine.frame(frame, now_s)

    def follow(self, machine: Machine) -> None:
        """Report the changes of screen since the last call (a new game: the next player)."""
        for transition in machine.transitions[self._shown:]:
            if transition.target == "calibration":
                self.dancer.new_game()
            self.report(_line(machine, transition))
        self._shown = len(machine.transitions)

    @property
    def finished(self) -> bool:
        """Every press done, and the cabinet back in its attract loop."""
        return not self.presses and self._shown > 0

    def finish(self, machine: Machine) -> Run:
        if self.presses:
            first = self.presses[0]
            waiting = f"at {first.t_s:g} s" if first.t_s is not None else \
                f"{first.after_s:g} s into {first.on}"
            self.report(f"{len(self.presses)} presses never done: the first is "
                        f"{first.action.value} ({waiting}), but the cabinet went another way; "
                        f"it ended on {machine.state.name}")
        return Run(machine.transitions, tuple(self.presses))


def run_headless(machine: Machine, script: Script,
                 report: Callable[[str], None] = print,
                 on_tick: Callable[[Machine, float], bool | None] | None = None) -> Run:
    """Run the cabinet on the script's simulated clock; ``report`` gets a line per change of
    screen and per result, and one for presses never done. ``on_tick`` (a renderer taking
    frames offscreen, a test stopping at a moment) is called after every tick; it ends the run
    early by answering True."""
    scripted = ScriptedCabinet(script, report)
    step = 1.0 / TICK_HZ
    frame_every = max(1, int(round(TICK_HZ / TRACKER_HZ)))
    machine.begin(0.0)
    tick = 0
    now = 0.0
    while now <= script.end_s:
        scripted.press(machine, now)
        machine.tick(now)
        if tick % frame_every == 0:
            scripted.dance(machine, now)
        scripted.follow(machine)
        if on_tick is not None and on_tick(machine, now):
            break
        if scripted.finished and machine.state.name == "attract":
            break
        tick += 1
        now = tick * step
    return scripted.finish(machine)


def _moment(path: Path, what: str, number: int, entry: dict,
            own: str) -> tuple[float | None, str | None, float]:
    """When a script's entry happens: ``(t_s, on, after_s)``, either a time or a screen and
    some seconds into it; every fault names the file and the entry."""
    try:
        if ("t_s" in entry) == ("on" in entry) or set(entry) - {own, "t_s", "on", "after_s"}:
            raise ValueError
        moment = (float(entry["t_s"]) if "t_s" in entry else None,
                  str(entry["on"]) if "on" in entry else None, float(entry.get("after_s", 0.0)))
    except (KeyError, TypeError, ValueError):
        raise ConfigError(f"{path}: {what} {number} needs either t_s (seconds) or on (a "
                          f"screen) with after_s; it is {entry!r}") from None
    if moment[1] is not None and moment[1] not in SCREEN_NAMES:
        raise ConfigError(f"{path}: {what} {number} waits for the screen {moment[1]!r}, which "
                          f"the cabinet does not have (screens: {', '.join(SCREEN_NAMES)})")
    return moment


def due(moment: Press | Shot, machine: Machine, now_s: float) -> bool:
    """A timed entry is due at its time; a screen's once that screen is up and has been for
    ``after_s`` (counted from when it last came up)."""
    if moment.t_s is not None:
        return now_s >= moment.t_s
    if machine.state.name != moment.on:
        return False
    came_up = machine.transitions[-1].t_s if machine.transitions else 0.0
    return now_s >= came_up + moment.after_s


def _line(machine: Machine, transition: Transition) -> str:
    text = (f"{transition.t_s:8.2f} s  {transition.origin} --{transition.outcome}--> "
            f"{transition.target}")
    cabinet = machine.cabinet
    if transition.target == "results" and cabinet.result is not None:
        result = cabinet.result
        text += (f"  [{cabinet.song.id}: score {result.score:.0f} ({result.grade}), moment "
                 f"{result.moment_score:.0f}]")
    if transition.origin == "name_entry" and cabinet.names:
        text += f"  [high score by {cabinet.names[-1]}]"
    return text
