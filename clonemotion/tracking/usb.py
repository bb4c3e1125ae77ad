"""The USB optical tracker: a device speaking ``docs/usb-tracker-protocol.md``, read through pyusb.

A background thread reads interrupt reports, stamps each with the host clock (injectable, so
tests control time) and queues what it decodes; :meth:`UsbTrackerSource.poll` drains the queue.
Nothing raises into the game once the source is open: corrupt reports are counted and skipped,
sequence gaps are counted as dropped reports, a halted endpoint is cleared, and a device that
disappears becomes a LOST status event while the thread looks for it again every
``reconnect_interval_s`` (150 ms) and reconnects as soon as it is back.

Output: a :class:`~clonemotion.tracking.frame.MarkerFrame` for reports with marker ids (the
device knows which point is which marker; ids 5..255 are ignored), a
:class:`~clonemotion.tracking.source.PointCloud` for reports without (the labeling decides).
Device points are millimetres in the device's frame; the source converts them to metres and
applies the registration ``[R | t]`` (a ``(3, 4)`` array, metres; identity by default):
``world = R @ device_m + t``.
"""

from __future__ import annotations

import errno
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from clonemotion.errors import TrackerError
from clonemotion.kinematics.markers import MARKERS
from clonemotion.tracking import usbproto
from clonemotion.tracking.frame import MarkerFrame
from clonemotion.tracking.source import Mailbox, PointCloud, SourceStatus, StatusEvent

READ_SIZE = 512  # bytes asked per interrupt transfer; the largest report is 430
READ_TIMEOUT_MS = 100
CONTROL_TIMEOUT_MS = 500
RECONNECT_INTERVAL_S = 0.15
SILENCE_S = 1.0  # no report for this long: the tracker is reported as stalled
QUEUE_LIMIT = 4096  # samples kept when the game stops polling; older ones are dropped
IDENTITY_REGISTRATION = np.hstack([np.eye(3), np.zeros((3, 1))])


@dataclass(frozen=True)
class FoundDevice:
    """A tracker seen on the bus, for ``clonemotion doctor`` and error messages."""

    vendor_id: int
    product_id: int
    bus: int | None
    address: int | None
    serial: str | None
    product: str | None


def find_trackers(vendor_id: int, product_id: int | None = None, *, backend=None
                  ) -> list[FoundDevice]:
    """Devices with this vendor id (and product id, when given). Raises TrackerError when pyusb
    has no backend (libusb missing), saying how to install one."""
    usb_core = _usb_core()
    try:
        match = {"idVendor": vendor_id}
        if product_id is not None:
            match["idProduct"] = product_id
        devices = list(usb_core.find(find_all=True, backend=default_backend(backend), **match))
    except usb_core.NoBackendError:
        raise TrackerError(_NO_BACKEND) from None
    found = []
    for device in devices:
        found.append(FoundDevice(device.idVendor, device.idProduct, device.bus, device.address,
                                 _string(device, "serial_number"), _string(device, "product")))
    return found


_NO_BACKEND = ("pyusb found no USB backend: install libusb-1.0 (Debian/Ubuntu: apt install "
               "libusb-1.0-0; or pip install libusb-package)")


def default_backend(backend=None):
    """``backend`` if given; else the system's libusb-1.0, else the one the libusb-package
    wheel ships; None (pyusb's own search, which then raises NoBackendError) when neither."""
    if backend is not None:
        return backend
    import usb.backend.libusb1

    found = usb.backend.libusb1.get_backend()
    if found is None:
        try:
            import libusb_package
        except ImportError:
            return None
        found = libusb_package.get_libusb1_backend()
    return found


def _usb_core():
    import usb.core

    return usb.core


def _string(device, name: str) -> str | None:
    try:
        return getattr(device, name)
    except Exception:  # no permission, no langid, a device that went away: unknown
        return None


class UsbTrackerSource:
    """A USB tracker as a marker source (see the module docstring).

    ``backend`` is a pyusb backend (None: libusb); ``clock`` gives host seconds.
    Counters: ``reports`` (decoded), ``dropped_reports`` (sequence gaps), ``corrupt_reports``,
    ``stalls`` (halted endpoint cleared), ``reconnects``, ``blob_reports`` (2D reports, which
    this version cannot triangulate).
    """

    name = "usb"

    def __init__(self, *, vendor_id: int = usbproto.DEFAULT_VENDOR_ID, product_id: int,
                 serial: str = "", rate_hz: int = 0, registration: np.ndarray | None = None,
                 backend=None, clock: Callable[[], float] = time.monotonic,
                 reconnect_interval_s: float = RECONNECT_INTERVAL_S,
                 read_timeout_ms: int = READ_TIMEOUT_MS) -> None:
        self.vendor_id, self.product_id, self.serial = vendor_id, product_id, serial
        self.rate_hz = rate_hz
        matrix = IDENTITY_REGISTRATION if registration is None else np.asarray(registration,
                                                                                 float)
        self._rotation, self._translation_m = matrix[:3, :3].copy(), matrix[:3, 3].copy()
        self._backend = backend
        self._clock = clock
        self._reconnect_interval_s = reconnect_interval_s
        self._read_timeout_ms = read_timeout_ms
        self._mailbox = Mailbox(QUEUE_LIMIT)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._device = None
        self._endpoint = None
        self._interface = 0
        self.identity: usbproto.Identity | None = None
        self.reports = 0
        self.dropped_reports = 0
        self.corrupt_reports = 0
        self.stalls = 0
        self.reconnects = 0
        self.blob_reports = 0
        self._last_sequence: int | None = None
        self._last_report_t_s = 0.0
        self._silent = False
        self._reconnecting_said = False

    @property
    def connected(self) -> bool:
        return self._device is not None

    # --- the game's side ------------------------------------------------------------------
    def open(self) -> None:
        """Find, claim and start the tracker; raises TrackerError saying what to check."""
        if self._thread is not None:
            return
        try:
            self._connect()
        except TrackerError:
            self._release()
            raise
        except Exception as error:  # a USB error while setting up: the operator checks cabling
            self._release()
            raise TrackerError(f"USB tracker {self._ids()}: cannot be set up ({error}); "
                               "unplug and replug it, and check its permissions "
                               "(a udev rule on Linux)") from None
        self._emit(SourceStatus.CONNECTED, f"USB tracker {self._ids()} connected")
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="usb-tracker", daemon=True)
        self._thread.start()

    def poll(self) -> list[MarkerFrame | PointCloud | StatusEvent]:
        return self._mailbox.drain()

    def wait(self, timeout_s: float) -> bool:
        """Block until something arrived (or ``timeout_s`` passed); True when it did. For
        callers that have nothing else to do between polls (``clonemotion record``, tests)."""
        return self._mailbox.wait(timeout_s)

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        if self._device is not None:
            try:
                self._control_out(usbproto.Request.STOP)
            except Exception:  # already gone: nothing to stop
                pass
        self._release()
        self._emit(SourceStatus.CLOSED, "USB tracker closed")

    # --- connecting -----------------------------------------------------------------------
    def _ids(self) -> str:
        serial = f" serial {self.serial!r}" if self.serial else ""
        return f"{self.vendor_id:04x}:{self.product_id:04x}{serial}"

    def _find(self):
        usb_core = _usb_core()
        try:
            if self._backend is None:
                self._backend = default_backend()
            devices = usb_core.find(find_all=True, idVendor=self.vendor_id,
                                    idProduct=self.product_id, backend=self._backend)
            for device in devices:
                if not self.serial or _string(device, "serial_number") == self.serial:
                    return device
        except usb_core.NoBackendError:
            raise TrackerError(_NO_BACKEND) from None
        return None

    def _connect(self) -> None:
        import usb.util

        device = self._find()
        if device is None:
            others = [f"{d.product_id:04x} (serial {d.serial})" for d in
                      find_trackers(self.vendor_id, backend=self._backend)]
            seen = (f"; devices of vendor {self.vendor_id:04x} present: {', '.join(others)}"
                    if others else "")
            raise TrackerError(f"no USB tracker {self._ids()} found{seen}; check the cable, "
                               "tracker.usb_vendor_id, tracker.usb_product_id and "
                               "tracker.usb_serial (`clonemotion doctor` lists what it sees)")
        self._device = device
        try:
            device.set_configuration()
        except _usb_core().USBError as error:
            if error.errno != errno.EBUSY:  # busy: already configured by the system
                raise
        configuration = device.get_active_configuration()
        interface = usb.util.find_descriptor(
            configuration, bInterfaceClass=usbproto.INTERFACE_CLASS,
            bInterfaceSubClass=usbproto.INTERFACE_SUBCLASS)
        if interface is None:
            interface = configuration[(0, 0)]
        self._interface = interface.bInterfaceNumber
        self._endpoint = usb.util.find_descriptor(
            interface, custom_match=lambda e: (
                usb.util.endpoint_direction(e.bEndpointAddress) == usb.util.ENDPOINT_IN
                and usb.util.endpoint_type(e.bmAttributes) == usb.util.ENDPOINT_TYPE_INTR))
        if self._endpoint is None:
            raise TrackerError(f"USB device {self._ids()} has no interrupt IN endpoint: it is "
                               "not a tracker of this protocol (docs/usb-tracker-protocol.md)")
        try:
            if device.is_kernel_driver_active(self._interface):
                device.detach_kernel_driver(self._interface)
        except (NotImplementedError, _usb_core().USBError):
            pass
        usb.util.claim_interface(device, self._interface)
        answer = device.ctrl_transfer(usbproto.REQUEST_TYPE_IN, usbproto.Request.IDENTIFY, 0,
                                      self._interface, 64, CONTROL_TIMEOUT_MS)
        try:
            identity = usbproto.decode_identity(bytes(answer))
        except usbproto.ReportError as error:
            raise TrackerError(f"USB device {self._ids()} does not identify as a tracker of "
                               f"this protocol ({error})") from None
        if identity.version != usbproto.PROTOCOL_VERSION:
            raise TrackerError(f"USB tracker {self._ids()} speaks protocol version "
                               f"{identity.version}; this version of the game speaks "
                               f"{usbproto.PROTOCOL_VERSION}: update its firmware or the game")
        if self.rate_hz:
            if not identity.min_rate_hz <= self.rate_hz <= identity.max_rate_hz:
                raise TrackerError(f"tracker.rate_hz = {self.rate_hz}: the USB tracker runs "
                                   f"at {identity.min_rate_hz} to {identity.max_rate_hz} Hz; "
                                   "set a rate in that range, or 0 for its own")
            self._control_out(usbproto.Request.SET_RATE, self.rate_hz)
        self._control_out(usbproto.Request.START)
        self.identity = identity
        self._last_sequence = None
        self._last_report_t_s = self._clock()
        self._silent = False

    def _control_out(self, request: int, value: int = 0) -> None:
        self._device.ctrl_transfer(usbproto.REQUEST_TYPE_OUT, request, value, self._interface,
                                   None, CONTROL_TIMEOUT_MS)

    def _release(self) -> None:
        import usb.util

        device, self._device = self._device, None
        if device is not None:
            try:
                usb.util.dispose_resources(device)
            except Exception:  # a device that vanished cannot be released any further
                pass

    # --- the reader thread ----------------------------------------------------------------
    def _run(self) -> None:
        buffer = _usb_buffer(READ_SIZE)
        while not self._stop.is_set():
            if self._device is None:
                self._reconnect()
                continue
            try:
                size = self._device.read(self._endpoint.bEndpointAddress, buffer,
                                         self._read_timeout_ms)
            except Exception as error:
                self._read_failed(error)
                continue
            try:
                self._received(bytes(buffer[:size]), self._clock())
            except Exception:  # a fault of ours must not kill the reader: count, go on
                self.corrupt_reports += 1

    def _read_failed(self, error: Exception) -> None:
        usb_core = _usb_core()
        if isinstance(error, usb_core.USBTimeoutError):
            if not self._silent and self._clock() - self._last_report_t_s >= SILENCE_S:
                self._silent = True
                self._emit(SourceStatus.LOST, f"USB tracker {self._ids()} is connected but "
                           f"has sent nothing for {SILENCE_S:g} s")
            return
        if isinstance(error, usb_core.USBError) and error.errno == errno.EPIPE:
            self.stalls += 1
            try:
                self._device.clear_halt(self._endpoint.bEndpointAddress)
            except Exception as clear_error:
                self._lost(clear_error)
            return
        if isinstance(error, usb_core.USBError) and error.errno == errno.EOVERFLOW:
            self.corrupt_reports += 1  # the device sent more than any report can be
            return
        self._lost(error)

    def _lost(self, error: Exception) -> None:
        self._release()
        self._reconnecting_said = False
        self._emit(SourceStatus.LOST, f"USB tracker {self._ids()} lost ({error}); looking "
                   "for it again")

    def _reconnect(self) -> None:
        try:
            self._connect()
        except Exception as error:  # not back yet, or half plugged: try again shortly
            self._release()
            if not self._reconnecting_said:
                self._reconnecting_said = True
                self._emit(SourceStatus.RECONNECTING, f"still looking: {error}")
            self._stop.wait(self._reconnect_interval_s)
            return
        self.reconnects += 1
        self._emit(SourceStatus.CONNECTED, f"USB tracker {self._ids()} reconnected")

    def _received(self, data: bytes, t_s: float) -> None:
        try:
            report = usbproto.decode_report(data)
        except usbproto.ReportError:
            self.corrupt_reports += 1
            return
        self.reports += 1
        if self._last_sequence is not None:
            self.dropped_reports += usbproto.sequence_gap(self._last_sequence, report.sequence)
        self._last_sequence = report.sequence
        self._last_report_t_s = t_s
        if self._silent:
            self._silent = False
            self._emit(SourceStatus.CONNECTED, f"USB tracker {self._ids()} is sending again")
        if report.kind is usbproto.ReportType.BLOBS_2D:
            if self.blob_reports == 0:
                self._emit(SourceStatus.CONNECTED, f"USB tracker {self._ids()} sends 2D "
                           "blobs, which this version cannot triangulate yet: no markers")
            self.blob_reports += 1
            return
        self._put(self.sample(report, t_s))

    def sample(self, report: usbproto.Report, t_s: float) -> MarkerFrame | PointCloud:
        """The sample a 3D report stands for, in the world frame (metres)."""
        points_m = report.points_mm / 1000.0 @ self._rotation.T + self._translation_m
        device_t_s = report.device_time_us / 1e6
        if not report.flags & usbproto.FLAG_MARKER_IDS:
            return PointCloud(t_s, points_m, np.full(report.count, -1), device_t_s,
                              report.sequence)
        positions = np.full((len(MARKERS), 3), np.nan)
        visible = np.zeros(len(MARKERS), dtype=bool)
        ids = report.marker_ids.astype(int)
        known = np.flatnonzero(ids < usbproto.MARKER_ID_COUNT)
        markers, first = np.unique(ids[known], return_index=True)  # the first of repeated ids
        positions[markers] = points_m[known[first]]
        visible[markers] = True
        return MarkerFrame(t_s, positions, visible, device_t_s, report.sequence)

    def _emit(self, status: SourceStatus, detail: str) -> None:
        self._put(StatusEvent(self._clock(), status, detail))

    def _put(self, item) -> None:
        self._mailbox.put(item)


def _usb_buffer(size: int):
    import usb.util

    return usb.util.create_buffer(size)
