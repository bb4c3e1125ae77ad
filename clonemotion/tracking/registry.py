"""Marker sources chosen by name (``tracker.source`` in config.toml, or ``--source``).

``usb``, ``natnet``, ``replay`` and ``synthetic`` are built from the ``[tracker]`` settings,
``camera`` from the ``[camera]`` settings and the camera calibration file. A source that may
deliver unlabelled points (the USB tracker without marker ids, the cameras) is wrapped in the
labeling (:class:`~clonemotion.tracking.labeling.LabeledSource`), which passes labelled frames
and status events through, so every source the registry gives delivers only
:class:`~clonemotion.tracking.frame.MarkerFrame` and
:class:`~clonemotion.tracking.source.StatusEvent` items. Modules are imported when their source
is asked for: a cabinet with a NatNet server never loads pyusb.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from clonemotion.errors import TrackerError

SOURCE_NAMES = ("auto", "usb", "natnet", "replay", "synthetic", "camera")
# What ``auto`` tries, in turn, and how long a NatNet server has to send a frame.
AUTO_SOURCES = ("usb", "natnet")
NATNET_PROBE_S = 0.5
DEFAULT_LABELING_RATE_HZ = 120.0


def registration_matrix(values) -> np.ndarray:
    """The ``(3, 4)`` registration ``[R | t]`` of the 12 numbers of ``tracker.registration``."""
    matrix = np.asarray(values, dtype=float)
    if matrix.size != 12:
        raise TrackerError(f"tracker.registration must be 12 numbers, not {matrix.size}")
    return matrix.reshape(3, 4)


def make_source(config, name: str | None = None, *, motion=None, backend=None,
                clock: Callable[[], float] = time.monotonic, seed_pose_m: np.ndarray | None = None,
                cameras=None) -> Any:
    """The source called ``name`` (default: ``tracker.source``), not yet opened.

    ``motion`` is the dance the synthetic source performs (a
    :class:`~clonemotion.motion.Motion`); ``backend`` a pyusb backend (tests); ``clock`` the
    host clock the source stamps samples with; ``seed_pose_m`` the calibration pose ``(5, 3)``
    that seeds the labeling; ``cameras`` the calibrated
    :class:`~clonemotion.tracking.camera_model.CameraModel` list of the camera source (default:
    read from ``camera.calibration_file``). Raises :class:`TrackerError` when the source
    cannot be built.
    """
    name = name or config["tracker.source"]
    if name == "auto":
        raise TrackerError("tracker.source = \"auto\" is a choice made when the tracker is "
                           "opened (open_source), not a source of its own")
    if name not in SOURCE_NAMES:
        raise TrackerError(f"unknown tracker source {name!r}; the sources are "
                           f"{', '.join(SOURCE_NAMES)}")
    registration = registration_matrix(config["tracker.registration"])
    if name == "usb":
        from clonemotion.tracking.usb import UsbTrackerSource

        source = UsbTrackerSource(vendor_id=config["tracker.usb_vendor_id"],
                                  product_id=config["tracker.usb_product_id"],
                                  serial=config["tracker.usb_serial"],
                                  rate_hz=config["tracker.rate_hz"], registration=registration,
                                  backend=backend, clock=clock)
        return labeled(source, config["tracker.rate_hz"] or DEFAULT_LABELING_RATE_HZ,
                       seed_pose_m, config)
    if name == "natnet":
        from clonemotion.tracking.natnet import NatNetSource

        return NatNetSource(config["tracker.marker_map"], server=config["tracker.natnet_server"],
                            multicast=config["tracker.natnet_multicast"],
                            interface=config["tracker.natnet_interface"],
                            data_port=config["tracker.natnet_data_port"],
                            command_port=config["tracker.natnet_command_port"],
                            registration=registration, clock=clock)
    if name == "replay":
        return _replay(config, clock)
    if name == "synthetic":
        if motion is None:
            raise TrackerError("the synthetic source dances a song: name one (for `clonemotion "
                               "record`, --song ID)")
        from clonemotion.tracking.synthetic import SyntheticSource

        return SyntheticSource(motion, rate_hz=float(config["tracker.rate_hz"] or 60),
                               clock=clock)
    return labeled(_camera(config, clock, cameras), config["tracker.rate_hz"] or
                   DEFAULT_LABELING_RATE_HZ, seed_pose_m, config)


def camera_calibration(config) -> tuple[list, list]:
    """The calibrated cameras of ``camera.calibration_file`` and the source (device, video,
    folder) each was calibrated as. A missing file is a :class:`TrackerError`; a faulty one
    the :class:`~clonemotion.errors.CalibrationError` of
    :mod:`clonemotion.tracking.camera_calibration`, naming the file and the fault."""
    path = config.path("camera.calibration_file")
    if not config["camera.calibration_file"] or not path.is_file():
        raise TrackerError(f"the camera source needs a calibration: {path} does not exist "
                           "(run `clonemotion calibrate cameras`, or set "
                           "camera.calibration_file)")
    from clonemotion.tracking.camera_calibration import read_camera_calibration_file

    calibration = read_camera_calibration_file(path)
    return calibration.models, [camera.source for camera in calibration.cameras]


def _camera(config, clock: Callable[[], float], cameras=None):
    """The camera source of the ``[camera]`` settings (a point-cloud source): the cameras of
    the calibration file, read from ``camera.devices`` or, when that is empty, from the
    sources the calibration names."""
    from clonemotion.tracking.blobs import BlobSettings
    from clonemotion.tracking.camera import CameraSource

    devices = list(config["camera.devices"])
    if cameras is None:
        cameras, sources = camera_calibration(config)
        devices = devices or sources
    if not devices:
        raise TrackerError("the camera source needs cameras: list them in camera.devices "
                           "(an index such as 0, a device path, a video file or a folder of "
                           "frames); `clonemotion doctor` lists the cameras OpenCV sees")
    # a relative file or folder is taken from the settings file's folder, as other paths are
    base = Path(config.source).parent if getattr(config, "source", None) else Path.cwd()
    devices = [str(base / Path(d).expanduser()) if isinstance(d, str) and not d.strip().isdigit()
               and not Path(d).expanduser().is_absolute() else d for d in devices]
    blobs = BlobSettings(threshold=config["camera.blob_threshold"],
                         diameter_px=config["camera.blob_diameter_px"],
                         min_roundness=config["camera.blob_min_roundness"])
    return CameraSource(devices, cameras, blob_settings=blobs,
                        epipolar_px=config["camera.epipolar_px"],
                        reprojection_px=config["camera.reprojection_px"],
                        standing_distance_m=config["camera.standing_distance_m"],
                        fps=config["camera.folder_fps"], clock=clock)


def open_source(config, name: str | None = None, *, probe_s: float = NATNET_PROBE_S,
                **options) -> Any:
    """:func:`make_source`, opened (its :class:`TrackerError` says what to check). ``auto``
    opens the first of :data:`AUTO_SOURCES` that answers: a USB tracker that is found, a NatNet
    server that sends a frame within ``probe_s``; when none does, the error says what each
    said and offers the demo (``tracker.source = "synthetic"``)."""
    name = name or config["tracker.source"]
    if name != "auto":
        source = make_source(config, name, **options)
        source.open()
        return source
    tried = []
    for candidate in AUTO_SOURCES:
        try:
            source = make_source(config, candidate, **options)
            source.open()
        except TrackerError as error:
            tried.append(f"{candidate}: {error}")
            continue
        if candidate != "natnet" or _answers(source, probe_s):
            return source
        source.close()
        tried.append(f"natnet: no frame from Motive within {probe_s:g} s")
    raise TrackerError("no tracker answered (" + "; ".join(tried) + "). Connect one and check "
                       "`clonemotion doctor`, or play the demo with tracker.source = "
                       "\"synthetic\" (the operator menu's Tracker page sets it)")


def _answers(source, probe_s: float) -> bool:
    from clonemotion.tracking.frame import MarkerFrame

    deadline = time.monotonic() + probe_s
    while time.monotonic() < deadline:
        if any(isinstance(item, MarkerFrame) for item in source.poll()):
            return True
        time.sleep(0.02)
    return False


def labeled(source, rate_hz: float, seed_pose_m: np.ndarray | None = None, config=None):
    """``source`` behind the labeling, which turns its point clouds into marker frames; the
    ``[labeling]`` settings of ``config`` tune it."""
    from clonemotion.tracking.labeling import LabeledSource, Labeler, LabelingOptions

    options = LabelingOptions.from_config(config) if config is not None else None
    return LabeledSource(source, Labeler(float(rate_hz), seed=seed_pose_m, options=options))


def replay_recording(config) -> tuple[Path, Any]:
    """The replay source's C3D file and marker map, from the settings."""
    if not config["tracker.replay_file"]:
        raise TrackerError("the replay source plays a C3D file: set tracker.replay_file")
    return config.path("tracker.replay_file"), config["tracker.marker_map"] or None


def _replay(config, clock: Callable[[], float]):
    path, marker_map = replay_recording(config)
    try:
        from clonemotion.tracking.replay import ReplaySource
    except ImportError:
        raise TrackerError("the replay source is not available in this installation") from None
    return ReplaySource(path, paced=True, marker_map=marker_map, clock=clock)


def collect(source, duration_s: float | None, *, clock: Callable[[], float] = time.monotonic,
            on_status: Callable[[Any], None] | None = None) -> list:
    """Poll an opened source until ``duration_s`` seconds of ``clock`` passed (None: until
    Ctrl-C), returning its marker frames; status events go to ``on_status``. Ctrl-C ends the
    collection early and keeps what arrived."""
    from clonemotion.tracking.frame import MarkerFrame

    frames: list = []
    start = clock()
    try:
        while duration_s is None or clock() - start < duration_s:
            wait = getattr(source, "wait", None) or getattr(getattr(source, "source", None),
                                                            "wait", None)
            if wait is not None:
                wait(0.05)
            else:
                time.sleep(0.005)
            for item in source.poll():
                if isinstance(item, MarkerFrame):
                    frames.append(item)
                elif on_status is not None:
                    on_status(item)
            if getattr(source, "finished", False):
                break
    except KeyboardInterrupt:
        pass
    return frames


def sample_rate_hz(frames) -> float:
    """The rate the frames were sampled at: the median interval of the source's own stamps
    (the host's when the source has none), rounded to a whole rate within 1 %."""
    times = _times(frames)
    steps = np.diff(times)
    steps = steps[steps > 0]
    if len(steps) == 0:
        raise TrackerError("too few frames arrived to tell the tracker's rate")
    rate = 1.0 / float(np.median(steps))
    whole = round(rate)
    return float(whole) if whole > 0 and abs(rate - whole) <= 0.01 * whole else rate


def _times(frames) -> np.ndarray:
    own = np.array([f.source_t_s for f in frames], dtype=float)
    if np.isfinite(own).all() and (np.diff(own) > 0).all():
        return own
    return np.array([f.t_s for f in frames], dtype=float)


def on_grid(frames, rate_hz: float) -> list:
    """The frames on a regular grid of ``rate_hz`` from the first: each frame at the slot of its
    time (a later frame wins a shared slot), slots no frame reached invisible. A C3D file has
    no timestamps, so a lost sample must stay a gap rather than shift the rest."""
    from clonemotion.kinematics.markers import MARKERS
    from clonemotion.tracking.frame import MarkerFrame

    if not frames:
        return []
    times = _times(frames)
    slots = np.round((times - times[0]) * rate_hz).astype(int)
    count = int(slots.max()) + 1
    positions = np.full((count, len(MARKERS), 3), np.nan)
    visible = np.zeros((count, len(MARKERS)), dtype=bool)
    for slot, frame in zip(slots, frames):
        positions[slot], visible[slot] = frame.positions_m, frame.visible
    t0 = frames[0].t_s
    return [MarkerFrame(t0 + k / rate_hz, positions[k], visible[k]) for k in range(count)]
