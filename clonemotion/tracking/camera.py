"""The camera source: ordinary cameras (IR-filtered) looking at bright markers, as point clouds.

Each camera is a :class:`FrameReader`: a device (``cv2.VideoCapture`` by index or device
path), a video file, or a folder of image files (tests and replays). A reader thread per
camera reads frames, stamps each on arrival with the injected ``clock`` (seconds), and finds
its blobs (:mod:`clonemotion.tracking.blobs`) there, so the cameras' work runs side by side.
:meth:`CameraSource.poll` groups the frames of the cameras by time (:class:`FrameGrouper`),
triangulates each group (:mod:`clonemotion.tracking.triangulate`) and delivers
:class:`~clonemotion.tracking.source.PointCloud` samples; the registry puts the labeling
behind it, which makes the same :class:`~clonemotion.tracking.frame.MarkerFrame` objects every
tracker gives.

With one camera the source runs in the **reduced 2D mode**: each blob at the calibrated
standing distance along its ray (:func:`~clonemotion.tracking.triangulate.back_project`). Its
:attr:`CameraSource.reduced` is True, its name and its first status event say so.

Failures: :meth:`CameraSource.open` raises :class:`~clonemotion.errors.TrackerError` for a
camera that does not open (with what to check). Once open, a camera that stops delivering —
a failed read, or no frame for ``stall_s`` — is a ``LOST`` status event, then ``RECONNECTING``
while the reader tries to reopen it every ``reconnect_s``, then ``CONNECTED``; ``poll`` never
raises. A video file or a folder that ends marks the camera finished; when all are,
:attr:`CameraSource.finished` is True.

Times: ``t_s`` host clock at arrival; ``source_t_s`` the frame's own time where the reader
knows it (a file's frame index / its rate), NaN for live cameras. Frames are grouped by the
source times when every camera has them (files played at any speed), otherwise by arrival.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from clonemotion.errors import TrackerError
from clonemotion.tracking.blobs import BlobSettings, detect_blobs
from clonemotion.tracking.camera_model import CameraModel
from clonemotion.tracking.source import Mailbox, PointCloud, SourceStatus, StatusEvent
from clonemotion.tracking.triangulate import Rig, back_project, reconstruct

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".pgm", ".tif", ".tiff")
REDUCED_NOTE = "reduced 2D mode (one camera): depth is the calibrated standing distance"


class FrameReader(Protocol):
    """One camera's frames. ``live``: a device (a failed read means it was lost) rather than a
    recording (a failed read means it ended)."""

    description: str
    live: bool
    fps: float

    def open(self) -> tuple[int, int]:
        """Open (raises TrackerError with what to check); returns the frame size (w, h)."""
        ...

    def read(self) -> tuple[np.ndarray | None, float]:
        """The next frame and its own time (NaN when unknown); ``None`` when none came."""
        ...

    def close(self) -> None: ...


def _device(spec: int | str) -> int | str:
    if isinstance(spec, str) and spec.strip().isdigit():
        return int(spec)
    return spec


class CaptureReader:
    """A camera by index or device path, or a video file, through ``cv2.VideoCapture``."""

    def __init__(self, spec: int | str, *, fps: float = 60.0,
                 size: tuple[int, int] | None = None) -> None:
        self.spec = _device(spec)
        self.live = isinstance(self.spec, int) or str(self.spec).startswith("/dev/")
        kind = "camera" if self.live else "video file"
        self.description = f"{kind} {self.spec}"
        self.fps = float(fps)
        self._size = size
        self._capture = None
        self._index = 0

    def open(self) -> tuple[int, int]:
        import cv2

        if not self.live and not Path(self.spec).is_file():
            raise TrackerError(f"{self.description} does not exist: check camera.devices")
        capture = cv2.VideoCapture(self.spec)
        if not capture.isOpened():
            capture.release()
            if self.live:
                raise TrackerError(f"{self.description} does not open: check it is plugged in, "
                                   "not in use by another program, and readable (on Linux the "
                                   "video group); `clonemotion doctor` lists the cameras "
                                   "OpenCV sees")
            raise TrackerError(f"{self.description} does not open: check it is a video OpenCV "
                               "can decode (an MJPG .avi always is)")
        if self.live and self._size is not None:
            capture.set(cv2.CAP_PROP_FRAME_WIDTH, self._size[0])
            capture.set(cv2.CAP_PROP_FRAME_HEIGHT, self._size[1])
        if not self.live:
            rate = capture.get(cv2.CAP_PROP_FPS)
            if math.isfinite(rate) and rate > 0:
                self.fps = float(rate)
        self._capture = capture
        self._index = 0
        return (int(capture.get(cv2.CAP_PROP_FRAME_WIDTH)),
                int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT)))

    def read(self) -> tuple[np.ndarray | None, float]:
        if self._capture is None:
            return None, math.nan
        try:
            ok, image = self._capture.read()
        except Exception:  # a driver error is a lost camera, not a crash
            ok, image = False, None
        if not ok or image is None:
            return None, math.nan
        own = math.nan if self.live else self._index / self.fps
        self._index += 1
        return image, own

    def close(self) -> None:
        if self._capture is not None:
            self._capture.release()
            self._capture = None


class FolderReader:
    """A folder of image files (``IMAGE_SUFFIXES``), in name order, at ``fps`` frames a
    second."""

    live = False

    def __init__(self, folder: str | Path, *, fps: float = 60.0) -> None:
        self.folder = Path(folder)
        self.description = f"frame folder {self.folder}"
        self.fps = float(fps)
        self._files: list[Path] = []
        self._index = 0

    def open(self) -> tuple[int, int]:
        import cv2

        if not self.folder.is_dir():
            raise TrackerError(f"{self.description} is not a folder: check camera.devices")
        self._files = sorted(p for p in self.folder.iterdir()
                             if p.suffix.lower() in IMAGE_SUFFIXES)
        if not self._files:
            raise TrackerError(f"{self.description} holds no image files ("
                               f"{', '.join(IMAGE_SUFFIXES)})")
        first = cv2.imread(str(self._files[0]), cv2.IMREAD_GRAYSCALE)
        if first is None:
            raise TrackerError(f"{self._files[0]} is not an image OpenCV can read")
        self._index = 0
        return first.shape[1], first.shape[0]

    def read(self) -> tuple[np.ndarray | None, float]:
        import cv2

        while self._index < len(self._files):
            path = self._files[self._index]
            own = self._index / self.fps
            self._index += 1
            image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
            if image is not None:
                return image, own
        return None, math.nan

    def close(self) -> None:
        self._files = []


def make_reader(spec: int | str, *, fps: float = 60.0, size: tuple[int, int] | None = None
                ) -> FrameReader:
    """The reader of one ``camera.devices`` entry: an index (``0``, ``"1"``), a device path
    (``/dev/video0``), a folder of frames, or a video file."""
    spec = _device(spec)
    if isinstance(spec, str) and Path(spec).is_dir():
        return FolderReader(spec, fps=fps)
    return CaptureReader(spec, fps=fps, size=size)


@dataclass(frozen=True)
class Shot:
    """One camera's frame, reduced to its blobs: ``centroids_px`` ``(n, 2)``."""

    camera: int
    t_s: float
    source_t_s: float
    centroids_px: np.ndarray


class FrameGrouper:
    """Frames of several cameras grouped by time.

    A group is the earliest waiting frame with, from each other camera, its earliest frame
    within ``window_s`` of it. A group is complete when every camera gave a frame; an
    incomplete one waits for ``window_s`` of arrival time (or until the missing cameras are
    known to be silent: ``silent``), then goes with the cameras it has. Frames are keyed by
    their own times when every frame has one, else by arrival."""

    def __init__(self, cameras: int, window_s: float) -> None:
        self.cameras = cameras
        self.window_s = float(window_s)
        self._waiting: list[deque[Shot]] = [deque() for _ in range(cameras)]

    def add(self, shot: Shot) -> None:
        self._waiting[shot.camera].append(shot)

    def __len__(self) -> int:
        return sum(len(queue) for queue in self._waiting)

    def groups(self, now_s: float, silent: Sequence[bool] | None = None) -> list[list[Shot]]:
        """The groups ready at ``now_s`` (host clock), in time order."""
        silent = silent or [False] * self.cameras
        ready = []
        while True:
            heads = [queue[0] if queue else None for queue in self._waiting]
            present = [h for h in heads if h is not None]
            if not present:
                return ready
            own = all(math.isfinite(h.source_t_s) for h in present)
            key = (lambda shot: shot.source_t_s) if own else (lambda shot: shot.t_s)
            anchor = min(present, key=key)
            members = [h for h in present if key(h) - key(anchor) <= self.window_s]
            missing = [c for c in range(self.cameras)
                       if heads[c] is None or key(heads[c]) - key(anchor) > self.window_s]
            complete = not missing
            waited = now_s - anchor.t_s >= self.window_s
            later = all(heads[c] is not None or silent[c] for c in missing)
            if not (complete or waited or later):
                return ready
            for shot in members:
                self._waiting[shot.camera].popleft()
            ready.append(members)

    def clear(self) -> None:
        for queue in self._waiting:
            queue.clear()


class _Camera:
    """One camera's reading: frames to shots, and its losses and reconnection as events."""

    def __init__(self, index: int, reader: FrameReader, model: CameraModel,
                 blob_settings: BlobSettings, clock: Callable[[], float], paced: bool,
                 reconnect_s: float) -> None:
        self.index, self.reader, self.model = index, reader, model
        self.blob_settings = blob_settings
        self.clock = clock
        self.paced = paced and not reader.live
        self.reconnect_s = reconnect_s
        self.open = False
        self.finished = False
        self.retry_at = 0.0
        self.started_at = 0.0
        self.frames = 0
        self.announced_retry = False

    def start(self) -> None:
        size = self.reader.open()
        if tuple(size) != tuple(self.model.image_size):
            self.reader.close()
            raise TrackerError(f"{self.reader.description} gives {size[0]}x{size[1]} frames but "
                               f"its calibration ({self.model.name}) is for "
                               f"{self.model.image_size[0]}x{self.model.image_size[1]}: set the "
                               "camera's resolution or calibrate it again")
        self.open = True
        self.started_at = self.clock()

    def due_in_s(self) -> float:
        """How long until this camera has something to do (0: now)."""
        if self.finished:
            return math.inf
        now = self.clock()
        if not self.open:
            return max(self.retry_at - now, 0.0)
        if self.paced:
            return max(self.started_at + self.frames / self.reader.fps - now, 0.0)
        return 0.0

    def step(self) -> list[Shot | StatusEvent]:
        """Read one frame (or try to reconnect); what came of it."""
        if self.finished or self.due_in_s() > 0:
            return []
        name = self.reader.description
        if not self.open:
            return self._reconnect(name)
        image, own = self.reader.read()
        now = self.clock()
        if image is None:
            if not self.reader.live:
                self.finished = True
                self.reader.close()
                return []
            self.open = False
            self.reader.close()
            self.retry_at = now + self.reconnect_s
            self.announced_retry = False
            return [StatusEvent(now, SourceStatus.LOST, f"{name} stopped delivering frames: "
                                "check its cable and power; reconnecting")]
        self.frames += 1
        try:
            blobs = detect_blobs(image, self.blob_settings).centroids_px
        except Exception as error:  # a frame the detector cannot take is a frame without blobs
            return [StatusEvent(now, SourceStatus.CONNECTED, f"{name}: frame skipped ({error})")]
        return [Shot(self.index, now, own, blobs)]

    def _reconnect(self, name: str) -> list[StatusEvent]:
        try:
            self.start()
        except TrackerError as error:
            self.retry_at = self.clock() + self.reconnect_s
            if self.announced_retry:
                return []
            self.announced_retry = True
            return [StatusEvent(self.clock(), SourceStatus.RECONNECTING,
                                f"{error}; trying again every {self.reconnect_s:g} s")]
        except Exception as error:
            self.retry_at = self.clock() + self.reconnect_s
            return [] if self.announced_retry else [StatusEvent(
                self.clock(), SourceStatus.RECONNECTING, f"{name}: {error}")]
        return [StatusEvent(self.clock(), SourceStatus.CONNECTED, f"{name} is back")]


class CameraSource:
    """Point clouds from one or more calibrated cameras (see the module docstring).

    ``devices``: one ``camera.devices`` entry per camera, or ready :class:`FrameReader`
    objects; ``cameras``: their calibrations, in the same order. ``threaded`` runs a reader
    thread per camera (live use); without, :meth:`poll` reads up to ``frames_per_poll`` frames
    of each camera itself (tests, with an injected clock). ``paced`` plays files and folders at
    their frame rate on ``clock`` (as a camera would deliver them).
    """

    def __init__(self, devices: Sequence[int | str | FrameReader], cameras: Sequence[CameraModel],
                 *, blob_settings: BlobSettings | None = None, epipolar_px: float = 2.0,
                 reprojection_px: float = 2.0, standing_distance_m: float = 2.5,
                 fps: float = 60.0, clock: Callable[[], float] = time.monotonic,
                 threaded: bool = True, paced: bool = True, reconnect_s: float = 1.0,
                 stall_s: float = 1.0, group_window_s: float | None = None,
                 frames_per_poll: int = 4, name: str = "camera") -> None:
        if not cameras:
            raise TrackerError("the camera source needs at least one calibrated camera")
        if len(devices) != len(cameras):
            raise TrackerError(f"camera.devices names {len(devices)} camera(s) but the "
                               f"calibration holds {len(cameras)}: one device per calibrated "
                               "camera, in the calibration's order")
        self.cameras = tuple(cameras)
        self.reduced = len(cameras) == 1
        self.name = f"{name} ({REDUCED_NOTE})" if self.reduced else f"{name} ({len(cameras)} views)"
        self.standing_distance_m = float(standing_distance_m)
        self._rig = (None if self.reduced else
                     Rig(cameras, epipolar_px=epipolar_px, reprojection_px=reprojection_px))
        blob_settings = blob_settings or BlobSettings()
        readers = [d if hasattr(d, "read") else make_reader(d, fps=fps, size=c.image_size)
                   for d, c in zip(devices, cameras)]
        self._clock = clock
        self._cameras = [_Camera(k, reader, model, blob_settings, clock, paced, reconnect_s)
                         for k, (reader, model) in enumerate(zip(readers, cameras))]
        window = group_window_s if group_window_s is not None else 0.5 / max(fps, 1.0)
        self._grouper = FrameGrouper(len(cameras), window)
        self._threaded = threaded
        self._frames_per_poll = frames_per_poll
        self._stall_s = stall_s
        self._mailbox = Mailbox()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._sequence = 0
        self._last_arrival = [0.0] * len(cameras)
        self._stalled = [False] * len(cameras)

    # -- the MarkerSource protocol ---------------------------------------------------------

    def open(self) -> None:
        started = []
        try:
            for camera in self._cameras:
                camera.start()
                started.append(camera)
        except TrackerError:
            for camera in started:
                camera.reader.close()
            raise
        now = self._clock()
        self._last_arrival = [now] * len(self._cameras)
        detail = ", ".join(c.reader.description for c in self._cameras)
        if self.reduced:
            detail += f"; {REDUCED_NOTE} ({self.standing_distance_m:g} m)"
        self._mailbox.put(StatusEvent(now, SourceStatus.CONNECTED, detail))
        if self._threaded:
            self._stop.clear()
            self._threads = [threading.Thread(target=self._read_forever, args=(camera,),
                                              name=f"camera-{camera.index}", daemon=True)
                             for camera in self._cameras]
            for thread in self._threads:
                thread.start()

    def poll(self) -> list[PointCloud | StatusEvent]:
        if not self._threaded:
            for camera in self._cameras:
                for _ in range(self._frames_per_poll):
                    items = camera.step()
                    for item in items:
                        self._mailbox.put(item)
                    if not any(isinstance(item, Shot) for item in items):
                        break
        out: list[PointCloud | StatusEvent] = []
        now = self._clock()
        for item in self._mailbox.drain():
            if isinstance(item, Shot):
                self._last_arrival[item.camera] = item.t_s
                if self._stalled[item.camera]:
                    self._stalled[item.camera] = False
                    out.append(StatusEvent(item.t_s, SourceStatus.CONNECTED,
                                           f"{self._cameras[item.camera].reader.description} "
                                           "delivers frames again"))
                self._grouper.add(item)
            else:
                out.append(item)
        out += self._stall_events(now)
        silent = [c.finished or not c.open or self._stalled[c.index] for c in self._cameras]
        for group in self._grouper.groups(now, silent):
            out.append(self._cloud(group))
        return out

    def close(self) -> None:
        self._stop.set()
        stuck = set()
        for thread, camera in zip(self._threads, self._cameras):
            thread.join(timeout=2.0)
            if thread.is_alive():  # a driver blocked in a read: releasing under it may crash
                stuck.add(camera.index)
        self._threads = []
        for camera in self._cameras:
            if camera.index not in stuck:
                camera.reader.close()
            camera.open = False
        self._grouper.clear()

    def wait(self, timeout_s: float) -> bool:
        """Block until a reader delivered something (or ``timeout_s`` passed)."""
        return self._mailbox.wait(timeout_s)

    @property
    def finished(self) -> bool:
        """True once every camera is a recording that has ended and everything is out."""
        return (all(camera.finished for camera in self._cameras) and not len(self._grouper)
                and not self._threads_busy())

    # -- inside ----------------------------------------------------------------------------

    def _threads_busy(self) -> bool:
        return self._threaded and self._mailbox.wait(0.0)

    def _read_forever(self, camera: _Camera) -> None:
        while not self._stop.is_set() and not camera.finished:
            try:
                items = camera.step()
            except Exception as error:  # never let a reader thread die silently
                items = [StatusEvent(self._clock(), SourceStatus.LOST,
                                     f"{camera.reader.description}: {error}")]
                camera.open = False
                camera.retry_at = self._clock() + camera.reconnect_s
            for item in items:
                self._mailbox.put(item)
            if not items:
                self._stop.wait(min(camera.due_in_s(), 0.05) or 0.001)

    def _stall_events(self, now: float) -> list[StatusEvent]:
        events = []
        for camera in self._cameras:
            k = camera.index
            if (camera.reader.live and camera.open and not self._stalled[k]
                    and now - self._last_arrival[k] > self._stall_s):
                self._stalled[k] = True
                events.append(StatusEvent(now, SourceStatus.LOST,
                                          f"{camera.reader.description} sent no frame for "
                                          f"{now - self._last_arrival[k]:.1f} s: check its "
                                          "cable, and that no other program holds it"))
        return events

    def _cloud(self, group: list[Shot]) -> PointCloud:
        views = [np.empty((0, 2))] * len(self._cameras)
        for shot in group:
            views[shot.camera] = shot.centroids_px
        if self.reduced:
            points = back_project(self.cameras[0], views[0], self.standing_distance_m)
        else:
            points = reconstruct(self._rig, views).points_m
        own = [shot.source_t_s for shot in group]
        source_t = float(np.mean(own)) if all(math.isfinite(t) for t in own) else math.nan
        self._sequence += 1
        return PointCloud(max(shot.t_s for shot in group), points,
                          np.full(len(points), -1, dtype=int), source_t_s=source_t,
                          sequence=self._sequence)
