"""``clonemotion doctor``: what a cabinet's computer sees — USB trackers, cameras, audio outputs —
next to the tracker settings in effect, so an operator can tell a missing device from a wrong
setting. Every probe answers with lines of text; a missing library or driver is a line that
says what to install, never a traceback.

The probes are arguments (a pyusb backend, camera and audio listers) so the tests run them
against fakes.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from pathlib import Path

from clonemotion.config import value_text
from clonemotion.errors import CloneMotionError, TrackerError
from clonemotion.runtime import c_stderr_silenced

CAMERA_INDEXES = range(4)


def diagnose(config, *, usb_backend=None, cameras: Callable[[], list[str]] | None = None,
             audio_outputs: Callable[[], list[str]] | None = None) -> list[str]:
    """The doctor's report, one line each."""
    lines = [f"tracker source: {config['tracker.source']}"]
    for name, value in config.items():
        if name.startswith("tracker.") and name != "tracker.source":
            lines.append(f"  {name} = {value_text(name, value)}")
    lines += usb_lines(config, usb_backend)
    if config["tracker.source"] == "replay":
        lines += replay_lines(config)
    lines += camera_lines(config)
    lines += _listed("cameras", cameras or list_cameras)
    lines += _listed("audio outputs", audio_outputs or list_audio_outputs)
    if config["tracker.source"] == "auto":
        lines.append("auto takes the first of: a USB tracker found above, a NatNet server "
                     "sending frames; with neither, play the demo (tracker.source = "
                     "\"synthetic\") or connect one")
    return lines


def replay_lines(config) -> list[str]:
    """Whether the replay source's recording can be played: read it as the source will."""
    from clonemotion.tracking.c3d import read_marker_c3d
    from clonemotion.tracking.registry import replay_recording

    try:
        path, marker_map = replay_recording(config)
        recording = read_marker_c3d(path, marker_map)
    except CloneMotionError as error:
        return [f"replay file: cannot be played: {error}"]
    return [f"replay file: {path}: {recording.frame_count} frames at {recording.rate_hz:g} Hz, "
            f"{recording.frame_count / recording.rate_hz:.1f} s"]


def usb_lines(config, backend=None) -> list[str]:
    from clonemotion.tracking.usb import find_trackers

    vendor, product = config["tracker.usb_vendor_id"], config["tracker.usb_product_id"]
    serial = config["tracker.usb_serial"]
    try:
        found = find_trackers(vendor, backend=backend)
    except TrackerError as error:
        return [f"USB trackers: cannot look ({error})"]
    lines = [f"USB devices of vendor {vendor:04x}: " + ("none found" if not found else
                                                         f"{len(found)}")]
    chosen = False
    for device in found:
        matches = device.product_id == product and (not serial or device.serial == serial)
        mark = ""
        if matches and not chosen:
            chosen, mark = True, "  <- the configured tracker"
        where = f"bus {device.bus} address {device.address}"
        lines.append(f"  {device.vendor_id:04x}:{device.product_id:04x} {where}, serial "
                     f"{device.serial or '?'}, {device.product or 'unnamed'}{mark}")
    if config["tracker.source"] in ("usb", "auto") and not chosen:
        lines.append(f"  the configured tracker {vendor:04x}:{product:04x}"
                     + (f" serial {serial!r}" if serial else "") + " is not plugged in "
                     "(or not readable: on Linux a udev rule gives access)")
    return lines


def camera_lines(config) -> list[str]:
    """The camera source: its calibration, which cameras, and whether it runs in the reduced
    mode (one camera)."""
    from clonemotion.errors import CloneMotionError
    from clonemotion.tracking.registry import camera_calibration

    devices = list(config["camera.devices"])
    if not devices and config["tracker.source"] != "camera":
        return []
    lines = []
    try:
        models, sources = camera_calibration(config)
        lines.append(f"camera calibration: {config.path('camera.calibration_file')}, "
                     f"{len(models)} camera(s)")
        if devices and len(devices) != len(models):
            lines.append(f"  camera.devices names {len(devices)} camera(s): they must match "
                         "the calibration's, in its order")
        devices = devices or sources
    except CloneMotionError as error:
        lines.append(f"camera calibration: {error}")
    if not devices:
        return lines + ["camera source: no cameras listed (camera.devices)"]
    lines.append(f"camera source: {len(devices)} camera(s): {', '.join(map(str, devices))}")
    if len(devices) == 1:
        lines.append(f"camera: reduced 2D mode (one camera): markers are measured in the image "
                     f"plane only, depth is camera.standing_distance_m = "
                     f"{config['camera.standing_distance_m']:g} m; add a second camera for 3D")
    return lines


def _listed(what: str, probe: Callable[[], list[str]]) -> list[str]:
    try:
        names = probe()
    except Exception as error:  # a probe of the system must not stop the report
        return [f"{what}: cannot look ({error})"]
    if not names:
        return [f"{what}: none found"]
    return [f"{what}:"] + [f"  {name}" for name in names]


def list_cameras(indexes=CAMERA_INDEXES) -> list[str]:
    """Cameras OpenCV can open among the first indexes (only existing /dev/video* on Linux,
    so an absent camera costs nothing)."""
    import cv2

    try:
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    except AttributeError:
        pass
    found = []
    for index in indexes:
        if sys.platform.startswith("linux") and not Path(f"/dev/video{index}").exists():
            continue
        capture = cv2.VideoCapture(index)
        try:
            if capture.isOpened():
                width = int(capture.get(cv2.CAP_PROP_FRAME_WIDTH))
                height = int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT))
                fps = capture.get(cv2.CAP_PROP_FPS)
                found.append(f"camera {index}: {width}x{height} at {fps:g} fps")
        finally:
            capture.release()
    return found


def list_audio_outputs() -> list[str]:
    """Audio output devices SDL sees (with the SDL audio driver of the environment)."""
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import pygame
    from pygame._sdl2 import audio

    opened_here = pygame.mixer.get_init() is None  # the running game's mixer stays open
    with c_stderr_silenced():  # ALSA prints its search to the C library's stderr
        try:
            if opened_here:
                pygame.mixer.init()
        except pygame.error as error:
            raise RuntimeError(f"no audio output opens: {error}") from None
        try:
            driver = os.environ.get("SDL_AUDIODRIVER", "default driver")
            return [f"{name} ({driver})" for name in audio.get_audio_device_names(False)]
        finally:
            if opened_here:
                pygame.mixer.quit()


