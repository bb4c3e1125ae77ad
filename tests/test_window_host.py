"""The window host's own logic, with stand-ins for the window, the picture, the sound and the
tracker: game time follows the music, tracker samples are restamped into it, a tracker that
does not answer is retried (and reopened when its settings change), a script's screenshots are
taken. The real window is tested under a virtual X server (test_window_xvfb.py)."""

from __future__ import annotations

from concurrent.futures import Future
from pathlib import Path

import cv2
import numpy as np
import pytest

from clonemotion.config import load_config
from clonemotion.errors import TrackerError
from clonemotion.game.clock import GameTime
from clonemotion.game.headless import ScriptedCabinet, load_script
from clonemotion.game.host import open_cabinet
from clonemotion.game.input import key_code
from clonemotion.render.view import FrameViewer
from clonemotion.tracking.frame import MarkerFrame
from clonemotion.tracking.source import SourceStatus, StatusEvent
from clonemotion.window_host import TRACKER_RETRY_S, TrackerLink, WindowHost
from tests.render_scenes import EPOCH, song_and_screenshot_script, venue

# -- game time --------------------------------------------------------------------------------


def test_game_time_runs_with_the_host_between_songs():
    time = GameTime()
    assert time.update(10.0) == 10.0
    assert time.update(10.5) == 10.5


def test_game_time_follows_the_music_while_it_plays():
    time = GameTime()
    time.update(1.0)
    # the mixer is 30 ms behind the host: game time follows the mixer, and keeps its offset
    assert time.update(2.0, music_now_s=1.97) == pytest.approx(1.97)
    assert time.update(2.5) == pytest.approx(2.47)
    assert time.game_s(2.4) == pytest.approx(2.37)


def test_game_time_never_goes_back_when_the_music_starts_late():
    time = GameTime()
    assert time.update(5.0) == 5.0
    assert time.update(5.01, music_now_s=4.99) == 5.0  # held, not back
    assert time.update(5.05, music_now_s=5.03) == pytest.approx(5.03)


# -- the tracker link -------------------------------------------------------------------------


def _at_once(function, *args) -> Future:
    future: Future = Future()
    try:
        future.set_result(function(*args))
    except Exception as error:  # noqa: BLE001 - a Future carries whatever the call raised
        future.set_exception(error)
    return future


class FakeSource:
    def __init__(self, items=()):
        self.items = list(items)
        self.closed = False

    def poll(self):
        items, self.items = self.items, []
        return items

    def close(self):
        self.closed = True


def test_a_tracker_that_does_not_answer_is_said_and_tried_again():
    tries = []

    def opener(config):
        tries.append(config["tracker.source"])
        if len(tries) < 2:
            raise TrackerError("no tracker answered (usb: none found)")
        return FakeSource()

    link = TrackerLink(opener, submit=_at_once)
    config = {name: "usb" if name == "tracker.source" else "" for name in _settings()}
    assert link.poll(config, 0.0) == []
    assert link.problem == "tracker: no tracker answered (usb: none found)"
    link.poll(config, TRACKER_RETRY_S - 0.1)
    assert len(tries) == 1  # not before its time
    link.poll(config, TRACKER_RETRY_S)
    assert len(tries) == 2 and link.problem is None and link.source is not None


def test_a_changed_tracker_setting_reopens_the_tracker():
    opened = []

    def opener(config):
        opened.append(FakeSource())
        return opened[-1]

    link = TrackerLink(opener, submit=_at_once)
    config = dict.fromkeys(_settings(), "")
    config["tracker.source"] = "usb"
    link.poll(config, 0.0)
    link.poll(config, 1.0)
    assert len(opened) == 1
    config["tracker.source"] = "natnet"
    link.poll(config, 2.0)
    assert len(opened) == 2 and opened[0].closed and not opened[1].closed


def test_the_sources_status_events_make_the_status_line():
    source = FakeSource([StatusEvent(1.0, SourceStatus.LOST, "unplugged")])
    link = TrackerLink(lambda config: source, submit=_at_once)
    config = dict.fromkeys(_settings(), "")
    link.poll(config, 0.0)
    assert link.problem == "tracker lost: unplugged"
    source.items = [StatusEvent(2.0, SourceStatus.CONNECTED, "")]
    link.poll(config, 2.0)
    assert link.problem is None


def _settings():
    from clonemotion.window_host import TRACKER_SETTINGS

    return TRACKER_SETTINGS


# -- the host with stand-in devices -------------------------------------------------------------

SCRIPT = song_and_screenshot_script(seed=1, end_s=60, shot_after_s=3.0)


class FakeWindow:
    notes = ["vsync is not available here"]

    def __init__(self):
        self.flips = 0

    def flip(self):
        self.flips += 1

    def screenshot(self):
        picture = np.zeros((18, 32, 3), np.uint8)
        picture[:, :16] = (200, 40, 10)
        return picture


class Recorder:
    def __init__(self):
        self.views = []

    def draw(self, view):
        self.views.append(view)


class FakeAudio:
    """Music that starts when a dance's music time reaches its start, ``late_s`` behind; its
    position moves in whole mixer buffers, as a mixer's does."""

    BUFFER_S = 1024 / 44100

    def __init__(self, late_s: float = 0.0):
        self.late_s = late_s
        self.started_host_s = None
        self.host_s = 0.0

    def update(self, view, host_s):
        self.host_s = host_s
        dance = view.dance
        if dance is None:
            self.started_host_s = None
        elif self.started_host_s is None and dance.music_t_s >= dance.start_s:
            self.started_host_s = host_s + self.late_s

    def music_position_s(self, host_s):
        heard = self.heard_s(host_s)
        return None if heard is None else self.BUFFER_S * np.floor(heard / self.BUFFER_S)

    def heard_s(self, host_s):
        """What has really played by ``host_s``."""
        if self.started_host_s is None or host_s < self.started_host_s:
            return None
        return host_s - self.started_host_s

    def status(self):
        return ("no sound: running on the system clock",)

    def device_lost(self, host_s):
        raise AssertionError("no sound device went away in these tests")


class NoButtons:
    def actions(self, events, now_s):
        return []


class SteppedClock:
    def __init__(self, step_s: float):
        self.t, self.step_s = 0.0, step_s

    def __call__(self):
        self.t += self.step_s
        return self.t


def _host(tmp_path: Path, *, audio=None, tracker=None, scripted=True, clock_step_s=1 / 60):
    config = load_config(venue(tmp_path))
    (tmp_path / "window.toml").write_text(SCRIPT)
    script = load_script(tmp_path / "window.toml")
    machine = open_cabinet(config, EPOCH, seed=1)
    host = WindowHost(machine, FakeWindow(), Recorder(), FrameViewer("mirror"),
                      audio or FakeAudio(), NoButtons(), tracker=tracker,
                      scripted=ScriptedCabinet(script, report=lambda line: None) if scripted
                      else None, events=list, clock=SteppedClock(clock_step_s))
    return host


def test_a_scripted_game_in_the_host_reaches_the_song_and_takes_its_screenshot(tmp_path):
    host = _host(tmp_path)
    host.begin()
    while host.shots and host.time.update(host.host_s()) < 30.0:
        host.step()
    assert not host.shots, "the screenshot of the play was never taken"
    picture = cv2.imread(str(tmp_path / "play.png"))
    assert picture.shape == (18, 32, 3) and tuple(picture[0, 0]) == (10, 40, 200)  # BGR
    view = host.last_view
    assert view.state == "play" and view.dance is not None
    assert "no sound: running on the system clock" in view.status
    assert "vsync is not available here" not in view.status  # the operator's: not on screen
    assert host.window.flips == len(host.renderer.views)


def test_while_the_music_plays_the_dance_keeps_to_it(tmp_path):
    """The mixer starts 80 ms late: the dance waits for it, then runs on its position."""
    audio = FakeAudio(late_s=0.08)
    host = _host(tmp_path, audio=audio)
    host.begin()
    while host.time.update(host.host_s()) < 20.0:
        host.step()
        view = host.last_view
        if view.dance is not None and (audio.heard_s(audio.host_s) or 0.0) > 3.0:
            break
    dance = host.last_view.dance
    assert dance is not None
    heard = dance.start_s + audio.heard_s(audio.host_s) * dance.speed
    # within a display frame of what was heard, although the mixer reports whole buffers
    assert dance.music_t_s == pytest.approx(heard, abs=1 / 60)


class MarkersFromTheHostClock(FakeSource):
    """A tracker stamping samples on the host clock (as live sources do)."""

    def __init__(self, host_clock):
        super().__init__()
        self.host_clock = host_clock

    def poll(self):
        from clonemotion.body.calibrate import calibration_pose
        from clonemotion.kinematics.body import Body

        _, markers = calibration_pose(Body.from_stature(1.7))
        return [MarkerFrame(self.host_clock(), markers, np.ones(5, dtype=bool))]


def test_tracker_samples_reach_the_game_restamped_to_game_time(tmp_path):
    holder = {}
    link = TrackerLink(lambda config: MarkersFromTheHostClock(holder["host"].host_s),
                       submit=_at_once)
    host = _host(tmp_path, audio=FakeAudio(late_s=0.25), tracker=link)
    holder["host"] = host
    host.begin()
    while host.time.update(host.host_s()) < 30.0:
        host.step()
        if host.machine.state.name == "play" and host.time.offset_s < -0.1:
            break
    assert host.time.offset_s < -0.1, "the late music never pulled game time back"
    for _ in range(5):
        host.step()
    latest = host.machine.cabinet.session.latest()
    state = host.machine.state
    # each sample arrives while the frame is made and is in the picture that frame shows
    assert host.latency.seconds and max(host.latency.seconds) <= 3 / 60 + 1e-9
    assert latest is not None
    # the sample's music time is the game's at its arrival, not the host clock's
    assert latest.t_s == pytest.approx(state.music_t_s(host.machine.cabinet, host.time.update(
        host.host_s())), abs=0.05)


def test_a_one_camera_tracker_is_labelled_reduced_while_it_is_open():
    class OneCamera(FakeSource):
        reduced = True

    class Labelled(FakeSource):
        def __init__(self):
            super().__init__()
            self.source = OneCamera()

    link = TrackerLink(lambda config: Labelled(), submit=_at_once)
    config = dict.fromkeys(_settings(), "")
    link.poll(config, 0.0)
    assert link.mode is not None and "reduced 2D mode" in link.mode
    config["tracker.source"] = "usb"
    link.close()
    assert link.mode is None


class Keyboard:
    """A person at the cabinet's buttons: each frame, what they press given what the screen
    shows (a key down this frame, up the next), as pygame events."""

    def __init__(self, host_of, plan):
        import pygame

        self.pygame = pygame
        self.host_of, self.plan = host_of, plan
        self.held: list = []
        self.pressed: list[tuple[str, str]] = []

    def __call__(self):
        pygame = self.pygame
        events = [pygame.event.Event(pygame.KEYUP, key=key) for key in self.held]
        self.held = []
        host = self.host_of()
        machine = host.machine
        came_up = machine.transitions[-1].t_s if machine.transitions else 0.0
        now = host.time.update(host.host_s())
        key = self.plan(machine, now - came_up, self.pressed)
        if key is not None:
            code = key_code(key)
            events.append(pygame.event.Event(pygame.KEYDOWN, key=code))
            self.held.append(code)
            self.pressed.append((machine.state.name, key))
        return events


def test_a_person_plays_a_song_from_the_coin_to_the_high_score_with_the_keys(tmp_path):
    """Pay mode, the default keys: a coin ("5"), start ("return"), the first song ("space"),
    calibration and the dance by the dancer, the results ("return"), the name "B" ("right"
    then "return"); the high score is in the database under that name."""
    from clonemotion.game.headless import Dancer, Script
    from clonemotion.game.input import InputMapper

    config_path = venue(tmp_path)
    config_path.write_text(config_path.read_text().replace('coin_mode = "free"',
                                                           'coin_mode = "pay"'))
    config = load_config(config_path)
    machine = open_cabinet(config, EPOCH, seed=4)

    def plan(machine, up_s, pressed):
        state = machine.state.name
        done = [key for screen, key in pressed if screen == state]
        if up_s < 0.3:
            return None
        if state == "attract" and machine.transitions == []:
            return "5" if not done else ("return" if done == ["5"] else None)
        if state == "select" and not done:
            return "space"
        if state == "results" and not done and up_s > 1.0:
            return "return"
        if state == "name_entry":
            return ["right", "return"][len(done)] if len(done) < 2 else None
        return None

    holder = {}
    keyboard = Keyboard(lambda: holder["host"], plan)
    dancer = ScriptedCabinet(Script((), (Dancer(delay_s=0.05),)), report=lambda line: None)
    host = WindowHost(machine, FakeWindow(), Recorder(), FrameViewer("mirror"), FakeAudio(),
                      InputMapper.from_config(config), scripted=dancer, events=keyboard,
                      clock=SteppedClock(1 / 30))
    holder["host"] = host
    host.begin()
    while host.time.update(host.host_s()) < 200.0:
        host.step()
        if machine.state.name == "name_entry":
            song = machine.cabinet.song.id
        if machine.cabinet.names:
            break
    assert machine.cabinet.names == ["B"], [t.target for t in machine.transitions]
    best = machine.cabinet.credits.store.high_scores(song)
    assert best and best[0].name == "B" and best[0].score == machine.cabinet.result.score
    assert machine.cabinet.credits.store.coins_total() == 1
    machine.cabinet.credits.credits.close()


def test_ctrl_c_ends_the_host_as_closing_the_window_does(tmp_path):
    host = _host(tmp_path)
    polls = []

    def events():
        polls.append(1)
        if len(polls) == 30:
            raise KeyboardInterrupt
        return []

    host.events = events
    try:
        host.run()
    except KeyboardInterrupt:  # not let through: it would stop the test run itself
        pytest.fail("Ctrl-C came out of the host, past the frame times it prints at exit")
    assert host.quit and len(host.frames.seconds) >= 28
