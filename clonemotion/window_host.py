"""The window host: the cabinet in a window, in real time, with sound and the tracker.

It owns what the headless host does not — the window and its GL context, the mixer, the
buttons and joysticks, the tracker — and each display frame does, in order:

1. host time (``time.perf_counter`` since start) and **game time** (:class:`GameTime`: host
   time, pulled onto the music's position while a song plays, so the judge and the dance on
   the screen keep to what the player hears);
2. the buttons' actions (:class:`~clonemotion.game.input.InputMapper`), a script's presses;
3. the tracker's frames, restamped from host to game time (status events go to the operator
   menu's tracker test and to the status lines), or a script's dancers;
4. ``machine.tick``;
5. the :class:`~clonemotion.render.view.FrameView`, which the sound and the picture read.

The state machine, the views, the renderer and the sound are those of every other host; this
module only wires them to the devices. A tracker that does not answer is tried again every
:data:`TRACKER_RETRY_S` (and at once when the operator changes its settings), with a status
line until it does; the game goes on meanwhile.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from clonemotion.atomicfile import write_atomic
from clonemotion.errors import CloneMotionError
from clonemotion.game.clock import GameTime, MusicClock
from clonemotion.game.headless import due
from clonemotion.game.machine import Machine
from clonemotion.render.offscreen import write_png
from clonemotion.tracking.camera import REDUCED_NOTE
from clonemotion.tracking.frame import MarkerFrame
from clonemotion.tracking.source import SourceStatus, StatusEvent

TRACKER_RETRY_S = 3.0
# The settings whose change means the tracker must be opened again.
TRACKER_SETTINGS = ("tracker.source", "tracker.usb_vendor_id", "tracker.usb_product_id",
                    "tracker.usb_serial", "tracker.natnet_server", "tracker.replay_file",
                    "tracker.registration", "tracker.marker_map", "camera.devices",
                    "camera.calibration_file")


class TrackerLink:
    """The tracker as the host keeps it: opened (again) when needed, polled, its state in
    words for the status line. ``opener(config)`` opens a source or raises a
    :class:`CloneMotionError` saying why not; it runs on a worker thread (probing a NatNet
    server or a USB bus takes time the frames cannot wait); ``submit`` (tests: one that runs
    it at once) hands it to that thread."""

    def __init__(self, opener: Callable[[Any], Any],
                 submit: Callable[..., Future] | None = None) -> None:
        self.opener = opener
        self.source: Any = None
        self.problem: str | None = "tracker: opening"
        self.mode: str | None = None  # a line that stays while the source is open
        self._settings: tuple | None = None
        self._next_try_s = 0.0
        self._opening: Future | None = None
        self._worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="tracker-open")
        self._submit = submit or self._worker.submit

    def _wanted(self, config: Any) -> tuple:
        return tuple(repr(config[name]) for name in TRACKER_SETTINGS)

    def poll(self, config: Any, host_s: float) -> list:
        """What arrived since the last poll (frames and status events); opens the source when
        it is not open (its settings changed, or the last try is :data:`TRACKER_RETRY_S`
        ago)."""
        wanted = self._wanted(config)
        if wanted != self._settings:
            self.close()
            self._settings, self._next_try_s = wanted, host_s
        if self.source is None:
            if self._opening is None and host_s >= self._next_try_s:
                self._opening = self._submit(self.opener, config)
            if self._opening is None or not self._opening.done():
                return []
            opening, self._opening = self._opening, None
            try:
                self.source = opening.result()
            except CloneMotionError as error:
                self.problem = f"tracker: {error}"
                self._next_try_s = host_s + TRACKER_RETRY_S
                return []
            if wanted != self._wanted(config):  # changed while it opened
                self.close()
                return []
            self.problem = None
            inner = getattr(self.source, "source", self.source)  # behind the labeling
            self.mode = f"tracker: {REDUCED_NOTE}" if getattr(inner, "reduced", False) else None
        items = self.source.poll()
        for item in items:
            if isinstance(item, StatusEvent):
                self.problem = None if item.status is SourceStatus.CONNECTED else \
                    f"tracker {item.status.value}: {item.detail}".rstrip(": ")
        return items

    def close(self) -> None:
        if self._opening is not None:
            opening, self._opening = self._opening, None
            opening.add_done_callback(_close_opened)
        if self.source is not None:
            self.source.close()
            self.source = None
        self.mode = None

    def shutdown(self) -> None:
        self.close()
        self._worker.shutdown(wait=False, cancel_futures=True)


def _close_opened(opening: Future) -> None:
    """A source that finished opening after it was no longer wanted."""
    if not opening.cancelled() and opening.exception() is None:
        opening.result().close()


@dataclass
class FrameTimes:
    """How long something took, frame by frame (host seconds, the last ``keep``)."""

    keep: int = 600
    seconds: list[float] = field(default_factory=list)

    def add(self, seconds: float) -> None:
        self.seconds.append(seconds)
        del self.seconds[:-self.keep]

    def median_ms(self) -> float | None:
        if not self.seconds:
            return None
        return 1000.0 * sorted(self.seconds)[len(self.seconds) // 2]


class WindowHost:
    """Steps a cabinet in real time in a window (see the module docstring).

    ``renderer.draw(view)`` draws a picture, ``window.flip()`` shows it; ``audio`` (an
    :class:`~clonemotion.audio.AudioDirector`) has ``update(view, host_s)``,
    ``music_position_s(host_s)`` (seconds into the music playing, or None), ``status()`` and
    ``device_lost(host_s)``; ``inputs.actions(events, now_s)`` turns pygame events into
    actions; ``tracker`` is a :class:`TrackerLink` or None (a script's dancers play instead).
    """

    def __init__(self, machine: Machine, window: Any, renderer: Any, viewer: Any, audio: Any,
                 inputs: Any, *, tracker: TrackerLink | None = None, scripted: Any = None,
                 events: Callable[[], list] | None = None,
                 clock: Callable[[], float] = time.perf_counter,
                 started_s: float | None = None) -> None:
        self.machine, self.window, self.renderer = machine, window, renderer
        self.viewer, self.audio, self.inputs = viewer, audio, inputs
        self.tracker, self.scripted = tracker, scripted
        self.clock = clock
        self.events = events if events is not None else _pygame_events
        self.time = GameTime()
        self.music = MusicClock()
        self._music_key: tuple | None = None
        self.started_s = clock() if started_s is None else started_s
        self.frames = FrameTimes()
        self.latency = FrameTimes()  # from a tracker sample's arrival to the picture showing it
        self.quit = False
        self.shots = list(scripted.script.shots) if scripted is not None else []
        self.last_view: Any = None

    def host_s(self) -> float:
        return self.clock() - self.started_s

    def begin(self) -> None:
        self.machine.begin(self.time.update(self.host_s()))

    def _music_now_s(self, host_s: float) -> float | None:
        """Game time as the music says, while a song's music plays (see GameTime)."""
        state = self.machine.state
        zero = getattr(state, "zero_host_s", None)
        position = self.audio.music_position_s(host_s)
        if zero is None or position is None:
            self._music_key = None
            return None
        key = (id(state), zero)
        if key != self._music_key:  # a new song or practice step: the clock starts afresh
            self._music_key = key
            self.music.seek(position, host_s)
        return zero + self.music.update(position, host_s)

    def step(self) -> None:
        """One display frame."""
        began = self.clock()
        host_s = began - self.started_s
        now = self.time.update(host_s, self._music_now_s(host_s))
        machine = self.machine
        events = self.events()
        quit_type, device_removed = _event_types()
        for event in events:
            kind = getattr(event, "type", None)
            if kind == quit_type:
                self.quit = True
            elif kind == device_removed and not getattr(event, "iscapture", False):
                self.audio.device_lost(host_s)
        for action in self.inputs.actions(events, now):
            machine.action(action, now)
        if self.scripted is not None:
            self.scripted.press(machine, now)
        status: list[str] = []
        newest_s = None  # the arrival of the newest tracker sample shown in this picture
        if self.tracker is not None:
            for item in self.tracker.poll(machine.cabinet.config, host_s):
                self._feed(item)
                if isinstance(item, MarkerFrame):
                    newest_s = item.t_s if newest_s is None else max(newest_s, item.t_s)
            status.extend(line for line in (self.tracker.problem, self.tracker.mode) if line)
        machine.tick(now)
        if self.scripted is not None:
            self.scripted.dance(machine, now)
            self.scripted.follow(machine)
        status.extend(self.audio.status())
        view = self.viewer.view(machine, now, status)
        self.last_view = view
        self.audio.update(view, host_s)
        self.renderer.draw(view)
        self._take_shots(now)
        self.window.flip()
        shown = self.clock()
        self.frames.add(shown - began)
        if newest_s is not None:
            self.latency.add(shown - self.started_s - newest_s)

    def _feed(self, item: Any) -> None:
        machine = self.machine
        if isinstance(item, MarkerFrame):
            stamped = MarkerFrame(self.time.game_s(item.t_s), item.positions_m, item.visible,
                                  item.source_t_s, item.sequence, item.estimated)
            machine.frame(stamped, stamped.t_s)
        elif isinstance(item, StatusEvent) and machine.state.name == machine.service_state:
            machine.frame(item, self.time.game_s(item.t_s))

    def _take_shots(self, now_s: float) -> None:
        if not self.shots:
            return
        if due(self.shots[0], self.machine, now_s):
            shot = self.shots.pop(0)
            picture = self.window.screenshot()
            write_png(shot.path, picture)
            facts = shown_facts(self.last_view, picture.shape[1], picture.shape[0])
            write_atomic(Path(shot.path).with_suffix(".json"), json.dumps(facts, indent=1))

    def run(self, until_s: float | None = None, *, stop_when_done: bool = False) -> None:
        """Frames until the window is closed, ``until_s`` of game time, or (``stop_when_done``)
        the script's presses and screenshots are done and the cabinet is back in its attract
        loop."""
        self.begin()
        try:
            while not self.quit:
                self.step()
                if until_s is not None and self.time.update(self.host_s()) >= until_s:
                    break
                if stop_when_done and self.scripted.finished and not self.shots \
                        and self.machine.state.name == "attract":
                    break
        except KeyboardInterrupt:  # Ctrl-C at the cabinet's keyboard: as closing the window
            self.quit = True

def shown_facts(view: Any, width: int, height: int) -> dict:
    """What a screenshot shows, as data beside it (``NAME.json``): the screen, the music time,
    and the figures in display space — for a test (or a person) to check the picture against."""
    facts: dict = {"state": view.state, "now_s": view.now_s, "width": width, "height": height,
                   "status": list(view.status)}
    dance = view.dance
    if dance is not None:
        facts.update(music_t_s=dance.music_t_s, mirrored=dance.mirrored,
                     character_m=dance.character_m.tolist(),
                     ghosts=[{"t_s": ghost.t_s, "offset_m": ghost.offset_m,
                              "is_next": ghost.is_next, "alpha": ghost.alpha,
                              "joints_m": ghost.joints_m.tolist()} for ghost in dance.ghosts],
                     flashes=[{"marker": flash.marker, "text": flash.text}
                              for flash in dance.flashes])
    return facts


def _pygame_events() -> list:
    import pygame

    return pygame.event.get()


def _event_types() -> tuple[int, int]:
    """pygame's event types for closing the window and a sound device going."""
    import pygame

    return pygame.QUIT, pygame.AUDIODEVICEREMOVED
