"""Fault injection: whole plays through the real-time host with a tracker that fails.

A play is the cabinet's (:func:`clonemotion.game.host.open_cabinet`: a coin-free cabinet over
one short song) stepped by the real :class:`clonemotion.window_host.WindowHost` — its
:class:`~clonemotion.window_host.TrackerLink`, its status lines, its views — on a simulated
clock (a stand-in window, renderer, sound and buttons). The player is the synthetic dancer
(:class:`clonemotion.game.headless.DancerAtTheCabinet`: the calibration pose, then the song's
dance), and their markers reach the game through a real marker source and a simulated device:

- ``usb``: :class:`~clonemotion.tracking.usb.UsbTrackerSource` over the real pyusb core and
  ``tests/fake_usb.py``'s device (reports with marker ids). Faults: **unplug** (and replug),
  **freeze** (the device sends nothing: USB timeouts), **stall** (halted endpoints, cleared),
  **corrupt** (garbage instead of reports).
- ``natnet``: :class:`~clonemotion.tracking.natnet.NatNetSource` on a loopback UDP socket, fed
  NatNet 3 frames of labeled markers. Faults: **loss** (a share of packets never sent),
  **reorder** (packets swapped, the late one dropped), **blackout** (nothing for a while).
- ``camera``: :class:`~clonemotion.tracking.camera.CameraSource` on its reader threads with two
  cameras that see the markers as blobs (``tests/camera_scenes.py`` draws them), behind the
  labeling. Fault: **freeze** (one camera stops delivering; a driver blocked in its read).

The device and the game go in lock step (each tick's sample is waited for), so a run is the
same whatever the machine's speed; while the tracker is blind or reconnecting, the simulated
clock keeps to the real one, so that the source's own real-time logic (its reconnect every
150 ms, its silence detection) is what is measured.

Each play is checked (:func:`check_play`): nothing raised; the song ended normally with a
result; while the tracker was blind (unplugged, frozen past the source's one second of
silence, blacked out) a tracker status line was on the screen, and it was gone once the tracker
was back; every key posture whose judging window lay wholly inside a blind stretch was
"unseen" (never a Miss), every key wholly in seen time was judged, and every key clear of the
faults (more than a second after each) was Perfect or Good, as the dancer earns without them;
after a replug the source was connected again within 1 s.

    .venv/bin/python scripts/faults.py --schedules 200 --seed 1

prints ``name: value unit`` lines and exits 1 on any problem. ``tests/test_reliability_faults.py``
runs a dozen schedules.
"""

from __future__ import annotations

import argparse
import random
import shutil
import socket
import struct
import sys
import tempfile
import threading
import time
import traceback
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from clonemotion.body.calibrate import calibration_pose  # noqa: E402
from clonemotion.config import load_config  # noqa: E402
from clonemotion.evaluate.judge import Tier  # noqa: E402
from clonemotion.game.headless import Dancer, Press, Script, ScriptedCabinet  # noqa: E402
from clonemotion.game.host import open_cabinet  # noqa: E402
from clonemotion.game.machine import Action  # noqa: E402
from clonemotion.game.states import LEAD_IN_S  # noqa: E402
from clonemotion.kinematics.body import Body  # noqa: E402
from clonemotion.kinematics.markers import MARKERS  # noqa: E402
from clonemotion.render.view import FrameViewer  # noqa: E402
from clonemotion.songs import SongList  # noqa: E402
from clonemotion.tracking import usbproto  # noqa: E402
from clonemotion.tracking.frame import MarkerFrame  # noqa: E402
from clonemotion.tracking.source import SourceStatus, StatusEvent  # noqa: E402
from clonemotion.window_host import TrackerLink, WindowHost  # noqa: E402

TICK_S = 1.0 / 60.0
SAMPLE_WAIT_S = 0.5  # how long a tick waits for its sample (real seconds) before going on
RECONNECT_LIMIT_S = 1.0
USB_SILENCE_S = 1.0  # the USB and NatNet sources' silence before they say so (their SILENCE_S)
EPOCH = datetime(2026, 12, 22, 18, 0, tzinfo=UTC)
PRODUCT_ID = 0x4242
USB_FAULTS = ("unplug", "unplug", "freeze", "stall", "corrupt")
NATNET_FAULTS = ("loss", "reorder", "blackout")
CAMERA_FAULTS = ("freeze",)  # one of the two cameras stops delivering
BLIND = ("unplug", "freeze", "blackout")


@dataclass(frozen=True)
class Fault:
    """``kind`` from ``start_s`` for ``length_s`` (seconds after the play screen came up)."""

    kind: str
    start_s: float
    length_s: float
    rate: float = 0.0  # loss, reorder: the share of packets it touches

    @property
    def end_s(self) -> float:
        return self.start_s + self.length_s


@dataclass(frozen=True)
class Schedule:
    tracker: str
    faults: tuple[Fault, ...]
    seed: int


def random_schedule(seed: int, tracker: str, play_s: float, *, max_blind_s: float = 2.0
                    ) -> Schedule:
    """One to three faults of the tracker's kinds at random moments of a play lasting
    ``play_s`` (screen time), not overlapping, each followed by a second of good tracking."""
    rng = random.Random(seed)
    kinds = {"usb": USB_FAULTS, "natnet": NATNET_FAULTS, "camera": CAMERA_FAULTS}[tracker]
    faults = []
    t_s = rng.uniform(0.2, 1.5)
    for _ in range(rng.randint(1, 3)):
        kind = rng.choice(kinds)
        if kind in ("stall", "corrupt"):
            length = rng.uniform(0.05, 0.5)
        elif kind in ("loss", "reorder"):
            length = rng.uniform(0.5, 3.0)
        else:
            length = rng.uniform(0.1, max_blind_s)
        if t_s + length > play_s - 0.5:
            break
        faults.append(Fault(kind, round(t_s, 3), round(length, 3),
                            round(rng.uniform(0.05, 0.3), 3)))
        t_s += length + RECONNECT_LIMIT_S + rng.uniform(0.2, 2.0)
    if not faults:
        faults.append(Fault(kinds[0], 0.5, 0.3))
    return Schedule(tracker, tuple(faults), seed)


# --- the devices -----------------------------------------------------------------------------

def usb_report(sequence: int, t_s: float, frame: MarkerFrame) -> bytes:
    """A 3D report with marker ids of the visible markers (millimetres, the world frame:
    the source's registration is the identity)."""
    seen = np.flatnonzero(frame.visible)
    return usbproto.encode_report(usbproto.ReportType.POINTS_F32_MM, sequence & 0xFFFF,
                                  int(t_s * 1e6) & 0xFFFFFFFF,
                                  points_mm=frame.positions_m[seen] * 1000.0,
                                  marker_ids=[int(k) for k in seen])


class UsbRig:
    """The simulated USB tracker and its source (tests/fake_usb.py)."""

    name = "usb"

    def __init__(self, clock: Callable[[], float]) -> None:
        from tests.fake_usb import FakeBackend, FakeTracker

        self.clock = clock
        self._due: list[bytes] = []
        self._lock = threading.Lock()
        self._ready = threading.Condition(self._lock)
        self.tracker = FakeTracker(product_id=PRODUCT_ID, stream=self._stream)
        self.backend = FakeBackend(self.tracker, read_wait_s=0.0005)
        self.source = None
        self.plugged = True
        self.sequence = 0

    def open(self, config):
        from clonemotion.tracking.usb import UsbTrackerSource

        source = UsbTrackerSource(product_id=PRODUCT_ID, backend=self.backend, clock=self.clock)
        source.open()
        self.source = source
        return source

    def _stream(self, sequence: int) -> bytes | None:
        with self._ready:
            if not self._due:
                self._ready.wait(0.002)
            return self._due.pop(0) if self._due else None

    def send(self, t_s: float, frame: MarkerFrame, faults: list[Fault], rng) -> bool:
        """The tick's sample under the faults now active; True when one is on its way."""
        kinds = {fault.kind for fault in faults}
        if "unplug" in kinds:
            if self.plugged:
                self.backend.unplug(self.tracker)
                self.plugged = False
                with self._ready:
                    self._due.clear()
            return False
        if not self.plugged:
            self.backend.plug(self.tracker)
            self.plugged = True
        if "freeze" in kinds or self.source is None or not self.source.connected:
            return False  # (not connected yet after a replug: the host waits in real time)
        if "stall" in kinds and rng.random() < 0.5:
            from tests.fake_usb import STALL

            self.tracker.feed(STALL)
        report = usb_report(self.sequence, t_s, frame)
        self.sequence += 1
        if "corrupt" in kinds and rng.random() < 0.5:
            report = bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 80)))
            if rng.random() < 0.5:
                self.tracker.feed(report)
                return False
        with self._ready:
            self._due.append(report)
            self._ready.notify()
        return True

    def wait(self, timeout_s: float) -> None:
        self.source.wait(timeout_s)

    def close(self) -> None:
        pass


def natnet_packet(number: int, t_s: float, frame: MarkerFrame) -> bytes:
    """A NatNet 3 frame of data holding the visible markers as labeled markers (model 1,
    marker ids 1..5), nothing else."""
    seen = np.flatnonzero(frame.visible)
    body = [struct.pack("<i", number), struct.pack("<i", 0), struct.pack("<i", 0),
            struct.pack("<i", 0), struct.pack("<i", 0), struct.pack("<i", len(seen))]
    for k in seen:
        x, y, z = frame.positions_m[k]
        body.append(struct.pack("<I3ffhf", (1 << 16) | (int(k) + 1), x, y, z, 0.014, 0, 0.0))
    body += [struct.pack("<i", 0), struct.pack("<i", 0),
             struct.pack("<IIdQQQh", 0, 0, t_s, 0, 0, 0, 0)]
    payload = b"".join(body)
    return struct.pack("<HH", 7, len(payload)) + payload


class NatNetRig:
    """Motive on the loopback: frames sent to the source's socket, lost and reordered."""

    name = "natnet"
    MARKER_MAP = {name: f"label:1:{k + 1}" for k, name in enumerate(MARKERS)}

    def __init__(self, clock: Callable[[], float]) -> None:
        self.clock = clock
        self.source = None
        self.sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.number = 0
        self._held: bytes | None = None

    def open(self, config):
        from clonemotion.tracking.natnet import NatNetSource

        source = NatNetSource(self.MARKER_MAP, multicast="", data_port=0,
                              interface="127.0.0.1", clock=self.clock)
        source.open()
        self.source = source
        return source

    def send(self, t_s: float, frame: MarkerFrame, faults: list[Fault], rng) -> bool:
        if self.source is None:
            return False
        kinds = {fault.kind: fault for fault in faults}
        packet = natnet_packet(self.number, t_s, frame)
        self.number += 1
        if "blackout" in kinds:
            return False
        if "loss" in kinds and rng.random() < kinds["loss"].rate:
            return False
        address = self.source.address
        if self._held is not None:  # the packet held back arrives after its successor
            self.sender.sendto(packet, address)
            self.sender.sendto(self._held, address)
            self._held = None
            return True
        if "reorder" in kinds and rng.random() < kinds["reorder"].rate:
            self._held = packet
            return False
        self.sender.sendto(packet, address)
        return True

    def wait(self, timeout_s: float) -> None:
        self.source.wait(timeout_s)

    def close(self) -> None:
        self.sender.close()


class _LiveCamera:
    """A camera (a :class:`~clonemotion.tracking.camera.FrameReader`) whose frames the rig
    hands it; while frozen it hands none, and the reader thread waits in ``read`` as it
    would on a driver that stopped delivering."""

    live = True
    fps = 60.0

    def __init__(self, index: int, size: tuple[int, int]) -> None:
        self.description = f"test camera {index}"
        self.size = size
        self._frames: list[tuple[np.ndarray, float]] = []
        self._ready = threading.Condition()
        self.closing = False

    def open(self) -> tuple[int, int]:
        return self.size

    def give(self, image: np.ndarray, t_s: float) -> None:
        with self._ready:
            self._frames.append((image, t_s))
            self._ready.notify()

    def read(self):
        with self._ready:
            while not self._frames and not self.closing:
                self._ready.wait(0.05)
            return self._frames.pop(0) if self._frames else (None, float("nan"))

    def close(self) -> None:
        pass


class CameraRig:
    """Two cameras in front of the player (tests/camera_scenes.py renders the markers as the
    cameras see them), the real :class:`~clonemotion.tracking.camera.CameraSource` on its
    reader threads, behind the labeling. Fault: **freeze** (one camera stops delivering)."""

    name = "camera"

    def __init__(self, clock: Callable[[], float]) -> None:
        from tests.camera_scenes import cabinet_cameras

        self.clock = clock
        self.models = cabinet_cameras(2)
        self.cameras = [_LiveCamera(k, model.image_size) for k, model in enumerate(self.models)]
        self.source = None
        self.inner = None
        self.rng = np.random.default_rng(0)

    def open(self, config):
        from clonemotion.tracking.camera import CameraSource
        from clonemotion.tracking.registry import labeled

        standing = calibration_pose(Body.from_stature(1.70))[1]
        self.inner = CameraSource(self.cameras, self.models, clock=self.clock, paced=False,
                                  fps=60.0)
        source = labeled(self.inner, 60.0, standing)
        source.open()
        self.source = source
        return source

    def send(self, t_s: float, frame: MarkerFrame, faults: list[Fault], rng) -> bool:
        from tests.camera_scenes import render

        if self.source is None:
            return False
        frozen = {int(f.rate * 1000) % len(self.cameras) for f in faults if f.kind == "freeze"}
        self._expect = 0
        for k, (camera, model) in enumerate(zip(self.cameras, self.models)):
            if k in frozen:
                continue
            image, _ = render(model, frame.positions_m, rng=self.rng, noise=0.0)
            camera.give(image, t_s)
            self._expect += 1
        return self._expect > 0

    def wait(self, timeout_s: float) -> None:
        """Until every camera given a frame has put its shot (or ``timeout_s`` passed)."""
        deadline = time.monotonic() + timeout_s
        mailbox = self.inner._mailbox
        while mailbox._queue.qsize() < getattr(self, "_expect", 0) \
                and time.monotonic() < deadline:
            mailbox.wait(0.002)
            if mailbox._queue.qsize() < self._expect:
                time.sleep(0.0005)
        self._expect = 0

    def close(self) -> None:
        for camera in self.cameras:
            camera.closing = True


RIGS = {"usb": UsbRig, "natnet": NatNetRig, "camera": CameraRig}


# --- the host --------------------------------------------------------------------------------

class SimClock:
    def __init__(self) -> None:
        self.now_s = 0.0

    def __call__(self) -> float:
        return self.now_s


def _at_once(function, *args) -> Future:
    future: Future = Future()
    try:
        future.set_result(function(*args))
    except BaseException as error:  # the link reads it as the opener's failure
        future.set_exception(error)
    return future


class _Window:
    notes = ()

    def flip(self) -> None:
        pass

    def screenshot(self):
        raise AssertionError("no screenshots in fault runs")


class _Renderer:
    def draw(self, view) -> None:
        pass


class _Silence:
    """No sound: the host's game time runs on its clock."""

    def update(self, view, host_s) -> None:
        pass

    def music_position_s(self, host_s):
        return None

    def status(self):
        return ()

    def device_lost(self, host_s) -> None:
        pass


class _NoButtons:
    def actions(self, events, now_s):
        return []


class _PressesOnly(ScriptedCabinet):
    """The script's presses; its dancers dance for the tracker, not straight into the game."""

    def dance(self, machine, now_s: float) -> None:
        pass


class _Link(TrackerLink):
    """The host's tracker link, noting each status event with the game time it reached it."""

    def __init__(self, opener, clock: SimClock) -> None:
        super().__init__(opener, submit=_at_once)
        self.clock = clock
        self.statuses: list[tuple[float, SourceStatus, str]] = []

    def poll(self, config, host_s):
        items = super().poll(config, host_s)
        self.statuses += [(self.clock.now_s, item.status, item.detail) for item in items
                          if isinstance(item, StatusEvent)]
        return items


def make_venue(folder: Path) -> Path:
    """A venue of one short song (tests/songs_fixtures.py: 3 s of dance in 5 s of music),
    coin-free, plays not recorded; its settings file."""
    from tests.songs_fixtures import make_song

    songs = folder / "songs"
    songs.mkdir(parents=True)
    make_song(songs, "short-song")
    listing = SongList.load(songs)
    listing.add("short-song")
    listing.save()
    settings = folder / "config.toml"
    settings.write_text('[songs]\nfolder = "songs"\n[cabinet]\ncoin_mode = "free"\n'
                        f'database = "{folder / "cabinet.sqlite"}"\n'
                        '[plays]\nrecord = false\n[tracker]\nsource = "usb"\n')
    return settings


@dataclass
class Play:
    """What one faulty play did."""

    schedule: Schedule
    entered_s: float | None = None  # when the play screen came up (game time)
    zero_s: float | None = None  # when its music time was 0
    finished: bool = False
    result: object = None
    flashes: tuple = ()
    window_s: float = 0.2
    statuses: list = field(default_factory=list)
    shown: list[tuple[float, bool]] = field(default_factory=list)  # (t, tracker line shown)
    replugs: list[float] = field(default_factory=list)
    error: str | None = None
    ticks: int = 0
    counters: dict = field(default_factory=dict)


def play(settings: Path, schedule: Schedule, *, until_s: float = 90.0) -> Play:
    """One play of the venue's song under ``schedule`` (see the module docstring)."""
    clock = SimClock()
    rig = RIGS[schedule.tracker](clock)
    rng = random.Random(schedule.seed)
    config = load_config(settings)
    machine = open_cabinet(config, EPOCH, seed=schedule.seed)
    script = Script((Press(Action.START, t_s=0.5), Press(Action.SELECT, on="select",
                                                          after_s=0.5)),
                    (Dancer(noise_m=0.002, delay_s=0.05),), seed=schedule.seed, end_s=until_s)
    scripted = _PressesOnly(script, report=lambda line: None)
    link = _Link(rig.open, clock)
    host = WindowHost(machine, _Window(), _Renderer(), FrameViewer(), _Silence(), _NoButtons(),
                      tracker=link, scripted=scripted, events=list, clock=clock,
                      started_s=0.0)
    standing = calibration_pose(Body.from_stature(1.70))[1]
    record = Play(schedule)
    dancer = scripted.dancer
    was_plugged = True
    try:
        host.begin()
        tick = 0
        while clock.now_s <= until_s:
            now = tick * TICK_S
            clock.now_s = now
            state = machine.state.name
            if state == "play" and record.entered_s is None:
                record.entered_s = machine.transitions[-1].t_s
                record.zero_s = machine.state.zero_host_s
                record.window_s = machine.cabinet.session.settings.judge_window_s
            active = [] if record.entered_s is None else [
                f for f in schedule.faults if f.start_s <= now - record.entered_s < f.end_s]
            frame = dancer.frame(machine, now) if machine.watching else None
            if frame is None:
                frame = MarkerFrame(now, standing, np.ones(len(MARKERS), bool))
            sent = rig.send(now, frame, active, rng)
            plugged = getattr(rig, "plugged", True)
            if plugged and not was_plugged:
                record.replugs.append(now)
            was_plugged = plugged
            if rig.source is not None:
                if sent:
                    rig.wait(SAMPLE_WAIT_S)
                elif active or link.problem is not None:
                    rig.wait(TICK_S)  # blind or reconnecting: keep to real time
            host.step()
            record.ticks += 1
            shown = any(line.startswith("tracker") for line in host.last_view.status)
            record.shown.append((now, shown))
            if machine.state.name == "results":
                record.finished = any(t.origin == "play" and t.outcome == "finished"
                                      for t in machine.transitions)
                record.result = machine.cabinet.result
                record.flashes = tuple(machine.cabinet.session.flashes)
                break
            tick += 1
    except Exception:
        record.error = traceback.format_exc()
    finally:
        source = rig.source
        if source is not None:
            record.counters = {name: getattr(source, name) for name in (
                "reports", "dropped_reports", "corrupt_reports", "stalls", "reconnects",
                "frames", "out_of_order", "lost_frames", "corrupt_packets")
                if hasattr(source, name)}
        rig.close()
        link.shutdown()
        machine.cabinet.credits.credits.close()
    record.statuses = link.statuses
    return record


# --- the checks ------------------------------------------------------------------------------

def blind_stretches(record: Play) -> list[tuple[float, float, Fault]]:
    """(start, end) game time of each fault that leaves the game without markers (behind the
    labeling, the cameras, the markers are predicted for a moment first, marked estimated:
    the game does not judge those either)."""
    return [(record.entered_s + f.start_s, record.entered_s + f.end_s, f)
            for f in record.schedule.faults if f.kind in BLIND]


def check_play(record: Play) -> list[str]:
    """What went wrong in a faulty play (empty: nothing)."""
    name = f"{record.schedule.tracker} schedule {record.schedule.seed}"
    if record.error is not None:
        return [f"{name}: raised {record.error.strip().splitlines()[-1]}\n{record.error}"]
    problems = []
    if record.entered_s is None:
        return [f"{name}: the play never started"]
    if not record.finished or record.result is None:
        problems.append(f"{name}: the song did not end with a result")
    shown = record.shown
    for start, end, fault in blind_stretches(record):
        # a frozen device is said after the source's second of silence
        said_from = start + (USB_SILENCE_S if fault.kind != "unplug" else 0.0)
        if end - said_from > 0.25:
            if not any(shown_now for t, shown_now in shown if said_from <= t <= end + 0.2):
                problems.append(f"{name}: no tracker status on the screen during the "
                                f"{fault.kind} at {fault.start_s:g} s ({fault.length_s:g} s)")
        back = [t for t, shown_now in shown if t > end + RECONNECT_LIMIT_S + 0.1]
        if back and [s for t, s in shown if t > end + RECONNECT_LIMIT_S + 0.1][0]:
            problems.append(f"{name}: the tracker status stayed after the {fault.kind} at "
                            f"{fault.start_s:g} s")
    for replug in record.replugs:
        connected = [t for t, status, _ in record.statuses
                     if status is SourceStatus.CONNECTED and t >= replug]
        if not connected or connected[0] - replug > RECONNECT_LIMIT_S:
            problems.append(f"{name}: not connected again within {RECONNECT_LIMIT_S:g} s of "
                            f"the replug at {replug:.2f} s")
    # judging: keys wholly inside a blind stretch are unseen, keys in seen time are judged,
    # and keys clear of every fault are judged as the faithful dancer earns (a fault leaves
    # no lasting harm: no labels swapped, no marker lost for good)
    window = record.window_s
    music = [(start - record.zero_s, end - record.zero_s, fault)
             for start, end, fault in blind_stretches(record)]
    grace_s = RECONNECT_LIMIT_S + 2 * TICK_S
    entered = record.entered_s - record.zero_s
    faults = [(entered + f.start_s, entered + f.end_s + grace_s) for f in record.schedule.faults]
    for flash in record.flashes:
        low, high = flash.t_s - window, flash.t_s + window
        inside = any(start <= low and high <= end for start, end, _ in music)
        touched = any(low < end + grace_s and start < high for start, end, _ in music)
        if inside and flash.tier is not Tier.UNSEEN:
            problems.append(f"{name}: the key at {flash.t_s:.2f} s, blind, was judged "
                            f"{flash.tier.title}")
        if not touched and flash.tier is Tier.UNSEEN:
            problems.append(f"{name}: the key at {flash.t_s:.2f} s, in seen time, was unseen")
        clear = not any(low < end and start < high for start, end in faults)
        if clear and flash.tier not in (Tier.PERFECT, Tier.GOOD):
            problems.append(f"{name}: the {flash.joint} at {flash.t_s:.2f} s, clear of the "
                            f"faults, was judged {flash.tier.title} ({flash.text})")
    return problems


def run(schedules: int, seed: int, *, trackers=("usb", "natnet"),
        progress: Callable[[str], None] | None = None, max_blind_s: float = 2.0) -> dict:
    """``schedules`` faulty plays (trackers in turn); figures and problems."""
    started = time.perf_counter()
    problems: list[str] = []
    reconnects: list[float] = []
    faults = 0
    unseen = judged = 0
    with tempfile.TemporaryDirectory() as temporary:
        settings = make_venue(Path(temporary) / "venue")
        for number in range(schedules):
            tracker = trackers[number % len(trackers)]
            schedule = random_schedule(seed * 100_003 + number, tracker,
                                       play_s=LEAD_IN_S + 5.0, max_blind_s=max_blind_s)
            record = play(settings, schedule)
            found = check_play(record)
            problems += found
            faults += len(schedule.faults)
            unseen += sum(f.tier is Tier.UNSEEN for f in record.flashes)
            judged += sum(f.tier is not Tier.UNSEEN for f in record.flashes)
            for replug in record.replugs:
                back = [t for t, status, _ in record.statuses
                        if status is SourceStatus.CONNECTED and t >= replug]
                if back:
                    reconnects.append(back[0] - replug)
            if progress is not None:
                progress(f"{number + 1}/{schedules} {tracker} {len(schedule.faults)} faults "
                         f"{'ok' if not found else found[0].splitlines()[0]}")
        shutil.rmtree(Path(temporary) / "venue", ignore_errors=True)
    return {"schedules": schedules, "faults": faults, "problems": problems,
            "reconnect_max_s": max(reconnects) if reconnects else float("nan"),
            "reconnect_median_s": float(np.median(reconnects)) if reconnects else float("nan"),
            "replugs": len(reconnects), "flashes_unseen": unseen, "flashes_judged": judged,
            "wall_s": time.perf_counter() - started}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--schedules", type=int, default=200)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--tracker", choices=("usb", "natnet", "camera", "all"), default="all")
    parser.add_argument("--verbose", action="store_true")
    args = parser.parse_args()
    trackers = ("usb", "natnet", "camera") if args.tracker == "all" else (args.tracker,)
    report = run(args.schedules, args.seed, trackers=trackers,
                 progress=print if args.verbose else None)
    print(f"faults_schedules.{'_'.join(trackers)}_in_turn: {report['schedules']} x")
    print(f"faults_injected: {report['faults']} x")
    print(f"faults_replugs: {report['replugs']} x")
    print(f"faults_reconnect_median: {report['reconnect_median_s'] * 1000:.0f} ms")
    print(f"faults_reconnect_max: {report['reconnect_max_s'] * 1000:.0f} ms")
    print(f"faults_flashes_unseen: {report['flashes_unseen']} x")
    print(f"faults_flashes_judged: {report['flashes_judged']} x")
    print(f"faults_problems: {len(report['problems'])} x")
    print(f"faults_wall_time: {report['wall_s']:.1f} s")
    for problem in report["problems"][:20]:
        print(f"  {problem}")
    return 1 if report["problems"] else 0


if __name__ == "__main__":
    sys.exit(main())
