"""The CloneMotion USB tracker protocol, version 1: reports and control requests, encoded and
decoded. Pure functions, shared by the driver (:mod:`clonemotion.tracking.usb`), the simulated
device in the tests and the specification in ``docs/usb-tracker-protocol.md``.

Every multi-byte field is little-endian. A report is::

    header (12 bytes) | points (count x record) | marker ids (count, if flagged) | CRC-16

and the CRC is CRC-16/CCITT-FALSE (polynomial 0x1021, initial value 0xFFFF, no reflection, no
final XOR; ``"123456789"`` gives 0x29B1) over everything before it. Point records: 3D points in
millimetres of the device's frame as float32 or as int32 micrometres; 2D blobs with the sensor
that saw them, a position in 1/16 pixel, a size in pixels and a brightness. Marker id 0..4 is
the five markers in :data:`~clonemotion.kinematics.markers.MARKERS` order, 0xFF is unknown.

Decoding never raises anything but :class:`ReportError` (a subclass of ``ValueError`` the driver
counts as a corrupt report), whatever bytes it is given.
"""

from __future__ import annotations

import binascii
import enum
import struct
from dataclasses import dataclass

import numpy as np

PROTOCOL_VERSION = 1
MAGIC = b"CM"
DEFAULT_VENDOR_ID = 0x1209  # pid.codes, the vendor id shared by open-source hardware
INTERFACE_CLASS = 0xFF  # vendor specific
INTERFACE_SUBCLASS = 0x43  # "C"
INTERFACE_PROTOCOL = PROTOCOL_VERSION
MAX_POINTS = 32
UNKNOWN_MARKER = 0xFF
MARKER_ID_COUNT = 5  # ids 0..4 are the five markers

HEADER = struct.Struct("<2sBBBBHI")  # magic, version, type, flags, count, sequence, time_us
CRC = struct.Struct("<H")
IDENTITY = struct.Struct("<2sBBBBHHHHH")  # 16 bytes, see IDENTIFY
IDENTITY_SIZE = IDENTITY.size
MAX_REPORT_SIZE = HEADER.size + MAX_POINTS * 12 + MAX_POINTS + CRC.size  # 430 bytes

FLAG_MARKER_IDS = 0x01  # a block of one marker id per point follows the points
FLAG_OVERFLOW = 0x02  # the device saw more points than it could send; the extra were dropped


class ReportType(enum.IntEnum):
    POINTS_F32_MM = 1  # x, y, z float32 millimetres: 12 bytes
    POINTS_I32_UM = 2  # x, y, z int32 micrometres: 12 bytes
    BLOBS_2D = 3  # sensor u8, reserved u8, x u16, y u16 (1/16 px), size u16 px, brightness u8,
    #               reserved u8: 10 bytes


RECORD_SIZE = {ReportType.POINTS_F32_MM: 12, ReportType.POINTS_I32_UM: 12,
               ReportType.BLOBS_2D: 10}
_BLOB = np.dtype([("sensor", "u1"), ("reserved", "u1"), ("x", "<u2"), ("y", "<u2"),
                  ("size", "<u2"), ("brightness", "u1"), ("reserved2", "u1")])


class Request(enum.IntEnum):
    """Vendor control requests to the interface (bmRequestType 0xC1 IN, 0x41 OUT; wIndex = the
    interface number)."""

    IDENTIFY = 0x01  # IN, wLength 16: the identity block
    START = 0x02  # OUT, no data: start sending reports
    STOP = 0x03  # OUT, no data: stop sending reports
    SET_RATE = 0x04  # OUT, no data, wValue = reports per second; STALL when out of range


REQUEST_TYPE_IN = 0xC1  # device-to-host, vendor, interface
REQUEST_TYPE_OUT = 0x41  # host-to-device, vendor, interface

CAP_POINTS_F32 = 0x01
CAP_POINTS_I32 = 0x02
CAP_BLOBS_2D = 0x04
CAP_MARKER_IDS = 0x08


class ReportError(ValueError):
    """Bytes that are not a valid report of this protocol (the driver counts and skips them)."""


@dataclass(frozen=True)
class Report:
    """One decoded report. ``points_mm`` is ``(n, 3)`` for 3D reports (device frame, mm);
    ``blobs_px`` is ``(n, 2)`` pixel positions and ``sensors``, ``sizes_px``, ``brightness``
    ``(n,)`` for 2D reports (empty otherwise). ``marker_ids`` is ``(n,)``, 0xFF where unknown."""

    kind: ReportType
    sequence: int
    device_time_us: int
    flags: int
    points_mm: np.ndarray
    marker_ids: np.ndarray
    blobs_px: np.ndarray
    sensors: np.ndarray
    sizes_px: np.ndarray
    brightness: np.ndarray

    @property
    def count(self) -> int:
        return len(self.marker_ids)

    @property
    def overflow(self) -> bool:
        return bool(self.flags & FLAG_OVERFLOW)


@dataclass(frozen=True)
class Identity:
    """What IDENTIFY returns: the device's protocol version, capabilities and rates."""

    version: int
    capabilities: int
    sensor_count: int
    max_points: int
    min_rate_hz: int
    max_rate_hz: int
    rate_hz: int
    firmware: int

    def encode(self) -> bytes:
        return IDENTITY.pack(MAGIC, self.version, self.capabilities, self.sensor_count,
                             self.max_points, self.min_rate_hz, self.max_rate_hz, self.rate_hz,
                             self.firmware, 0)


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE of ``data`` (``binascii.crc_hqx`` with initial value 0xFFFF)."""
    return binascii.crc_hqx(data, 0xFFFF)


def encode_report(kind: ReportType, sequence: int, device_time_us: int, *,
                  points_mm: np.ndarray | None = None, marker_ids=None,
                  blobs_px: np.ndarray | None = None, sensors=None, sizes_px=None,
                  brightness=None, overflow: bool = False) -> bytes:
    """The bytes of one report (what a device sends; the tests' simulated device uses it)."""
    kind = ReportType(kind)
    if kind is ReportType.BLOBS_2D:
        xy = np.asarray(blobs_px, dtype=float).reshape(-1, 2)
        count = len(xy)
        records = np.zeros(count, dtype=_BLOB)
        records["sensor"] = np.zeros(count) if sensors is None else sensors
        records["x"], records["y"] = np.round(xy * 16).T
        records["size"] = np.zeros(count) if sizes_px is None else sizes_px
        records["brightness"] = np.zeros(count) if brightness is None else brightness
        body = records.tobytes()
    else:
        xyz = np.asarray(points_mm, dtype=float).reshape(-1, 3)
        count = len(xyz)
        if kind is ReportType.POINTS_F32_MM:
            body = xyz.astype("<f4").tobytes()
        else:
            body = np.round(xyz * 1000).astype("<i4").tobytes()
    if count > MAX_POINTS:
        raise ValueError(f"a report holds at most {MAX_POINTS} points, not {count}")
    flags = FLAG_OVERFLOW if overflow else 0
    if marker_ids is not None:
        flags |= FLAG_MARKER_IDS
        body += np.asarray(marker_ids, dtype="u1").reshape(count).tobytes()
    header = HEADER.pack(MAGIC, PROTOCOL_VERSION, int(kind), flags, count, sequence & 0xFFFF,
                         device_time_us & 0xFFFFFFFF)
    payload = header + body
    return payload + CRC.pack(crc16(payload))


def decode_report(data: bytes) -> Report:
    """Decode one report; any malformed input raises :class:`ReportError` saying why."""
    data = bytes(data)
    if len(data) < HEADER.size + CRC.size:
        raise ReportError(f"{len(data)} bytes is shorter than a report's header and CRC")
    magic, version, kind, flags, count, sequence, time_us = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise ReportError(f"bad magic {magic!r}")
    if version != PROTOCOL_VERSION:
        raise ReportError(f"protocol version {version}, this host speaks {PROTOCOL_VERSION}")
    if kind not in RECORD_SIZE.keys():
        raise ReportError(f"unknown report type {kind}")
    kind = ReportType(kind)
    if count > MAX_POINTS:
        raise ReportError(f"{count} points is more than the {MAX_POINTS} a report may hold")
    record = RECORD_SIZE[kind]
    ids_size = count if flags & FLAG_MARKER_IDS else 0
    expected = HEADER.size + count * record + ids_size + CRC.size
    if len(data) != expected:
        raise ReportError(f"{len(data)} bytes, but a type {int(kind)} report of {count} points "
                          f"is {expected}")
    (crc,) = CRC.unpack_from(data, expected - CRC.size)
    if crc != crc16(data[:expected - CRC.size]):
        raise ReportError("CRC mismatch")
    start, end = HEADER.size, HEADER.size + count * record
    ids = (np.frombuffer(data, "u1", count, end).copy() if ids_size
           else np.full(count, UNKNOWN_MARKER, dtype=np.uint8))
    empty = np.zeros(0)
    points = np.zeros((0, 3))
    blobs, sensors, sizes, brightness = np.zeros((0, 2)), empty, empty, empty
    if kind is ReportType.BLOBS_2D:
        records = np.frombuffer(data[start:end], _BLOB)
        blobs = np.stack([records["x"], records["y"]], axis=1) / 16.0
        sensors = records["sensor"].astype(int)
        sizes = records["size"].astype(float)
        brightness = records["brightness"].astype(float)
    elif kind is ReportType.POINTS_F32_MM:
        points = np.frombuffer(data[start:end], "<f4").reshape(count, 3).astype(float)
        if not np.isfinite(points).all():
            raise ReportError("a point is not a finite number")
    else:
        points = np.frombuffer(data[start:end], "<i4").reshape(count, 3) / 1000.0
    return Report(kind, sequence, time_us, flags, points, ids, blobs, sensors, sizes, brightness)


def decode_identity(data: bytes) -> Identity:
    """Decode IDENTIFY's answer; longer answers (a later minor version) keep their first 16
    bytes' meaning."""
    data = bytes(data)
    if len(data) < IDENTITY_SIZE:
        raise ReportError(f"identity block of {len(data)} bytes, expected {IDENTITY_SIZE}")
    magic, version, caps, sensors, max_points, low, high, rate, firmware, _ = \
        IDENTITY.unpack_from(data)
    if magic != MAGIC:
        raise ReportError(f"identity block with bad magic {magic!r}")
    return Identity(version, caps, sensors, max_points, low, high, rate, firmware)


def sequence_gap(previous: int, current: int) -> int:
    """Reports lost between two sequence numbers (16-bit, wrapping): 0 when consecutive.

    A jump backwards (a repeated report, a device that restarted its count) loses nothing:
    gaps of half the sequence space or more are taken as such and give 0."""
    gap = (current - previous - 1) & 0xFFFF
    return gap if gap < 0x8000 else 0
