"""Tracker input: decoding cost, loopback latency and USB reconnection.

Data: the live Motive session of the corpus (``natnet/traffic.pcapng``, 518 frames of data, one
rigid body and its labeled markers) and a USB report of the five markers with ids.

Figures:
``natnet_frame_decode.live_capture`` (us a frame, goal <= 100: a 240 Hz stream leaves 4 ms a
frame for everything) the decoder alone; ``natnet_packet_to_marker_frame.live_capture`` (us)
decode + map + queue, what the reader thread spends a packet;
``natnet_loopback_latency_median`` / ``_max`` (ms, goal median <= 1) from ``sendto`` on
127.0.0.1 to the frame stamped in the source's queue, packets paced at about 500 Hz;
``usb_report_decode.5_markers`` (us); ``usb_replug_to_connected_median`` / ``_max`` (ms, goal
<= 1000) from the simulated tracker's return to the bus (tests/fake_usb.py through the real
pyusb core) to the source's CONNECTED event, over 5 replugs.
"""

from __future__ import annotations

import importlib.util
import socket
import time
from pathlib import Path

import numpy as np

from benchmarks.common import Figure, best_time_s

CAPTURE = Path("natnet") / "traffic.pcapng"
FAKE_USB = Path(__file__).resolve().parents[1] / "tests" / "fake_usb.py"


def _live_frames(corpus: Path) -> list[bytes]:
    import struct

    path = corpus / CAPTURE
    if not path.is_file():
        return []
    data, offset, frames = path.read_bytes(), 0, []
    while offset + 8 <= len(data):
        kind, length = struct.unpack_from("<II", data, offset)
        if kind == 6:  # enhanced packet block: Ethernet / IPv4 / UDP
            captured = struct.unpack_from("<I", data, offset + 20)[0]
            ip = data[offset + 28 + 14:offset + 28 + captured]
            header = (ip[0] & 0x0F) * 4
            if ip[9] == 17:
                _, port, size = struct.unpack_from("!HHH", ip, header)
                payload = ip[header + 8:header + size]
                if port == 1511 and payload[:2] == b"\x07\x00":
                    frames.append(bytes(payload))
        offset += length
    return frames


def _natnet(corpus: Path) -> list[Figure]:
    from clonemotion.tracking import natnet

    packets = _live_frames(corpus)
    if not packets:
        return []
    payloads = [natnet.split_packet(p)[1] for p in packets]
    decode_s = best_time_s(lambda: [natnet.decode_frame(p) for p in payloads], repeats=5)

    def through_source() -> None:
        source = natnet.NatNetSource({"head": "label:2:1", "left_hand": "rigidbody:2"},
                                     clock=time.perf_counter)
        for packet in packets:
            source.receive(packet, 0.0)

    receive_s = best_time_s(through_source, repeats=5)
    figures = [Figure("natnet_frame_decode.live_capture", decode_s / len(packets) * 1e6, "us"),
               Figure("natnet_packet_to_marker_frame.live_capture",
                      receive_s / len(packets) * 1e6, "us")]

    source = natnet.NatNetSource({"head": "label:2:1"}, multicast="", interface="127.0.0.1",
                                 data_port=0, clock=time.perf_counter)
    source.open()
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sent: dict[int, float] = {}
    try:
        for packet in packets[:300]:
            number = natnet.decode_frame(natnet.split_packet(packet)[1]).frame_number
            sent[number] = time.perf_counter()
            sender.sendto(packet, source.address)
            time.sleep(0.002)
        deadline = time.perf_counter() + 2.0
        latencies = []
        while len(latencies) < len(sent) and time.perf_counter() < deadline:
            source.wait(0.05)
            latencies += [item.t_s - sent[item.sequence] for item in source.poll()
                          if getattr(item, "sequence", None) in sent]
    finally:
        sender.close()
        source.close()
    if latencies:
        figures += [Figure("natnet_loopback_latency_median", float(np.median(latencies)) * 1e3,
                           "ms"),
                    Figure("natnet_loopback_latency_max", float(np.max(latencies)) * 1e3, "ms")]
    return figures


def _usb() -> list[Figure]:
    from clonemotion.tracking import usbproto
    from clonemotion.tracking.source import SourceStatus
    from clonemotion.tracking.usb import UsbTrackerSource

    points = np.array([[0, 1700, 0], [-300, 1000, 0], [300, 1000, 0], [-100, 80, 0],
                       [100, 80, 0]], float)
    report = usbproto.encode_report(usbproto.ReportType.POINTS_F32_MM, 1, 0, points_mm=points,
                                    marker_ids=[0, 1, 2, 3, 4])
    repeats = 2000
    decode_s = best_time_s(lambda: [usbproto.decode_report(report) for _ in range(repeats)],
                           repeats=5)
    figures = [Figure("usb_report_decode.5_markers", decode_s / repeats * 1e6, "us")]
    if not FAKE_USB.is_file():  # an installed copy without the tests: no simulated bus
        return figures
    spec = importlib.util.spec_from_file_location("fake_usb", FAKE_USB)
    fake_usb = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fake_usb)
    tracker = fake_usb.FakeTracker(product_id=0x4242)
    tracker.stream = lambda sequence: usbproto.encode_report(
        usbproto.ReportType.POINTS_F32_MM, sequence, 0, points_mm=points,
        marker_ids=[0, 1, 2, 3, 4])
    backend = fake_usb.FakeBackend(tracker)
    source = UsbTrackerSource(product_id=0x4242, backend=backend)
    source.open()
    delays = []
    try:
        for _ in range(5):
            backend.unplug(tracker)
            _wait_for(source, lambda item: item.status is SourceStatus.RECONNECTING)
            back = time.monotonic()
            backend.plug(tracker)
            _wait_for(source, lambda item: item.status is SourceStatus.CONNECTED)
            delays.append(time.monotonic() - back)
    finally:
        source.close()
    figures += [Figure("usb_replug_to_connected_median", float(np.median(delays)) * 1e3, "ms"),
                Figure("usb_replug_to_connected_max", float(np.max(delays)) * 1e3, "ms")]
    return figures


def _wait_for(source, matches, timeout_s: float = 3.0) -> None:
    from clonemotion.tracking.source import StatusEvent

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        source.wait(0.01)
        if any(isinstance(item, StatusEvent) and matches(item) for item in source.poll()):
            return
    raise RuntimeError("the USB source did not report the expected status in time")


def run(corpus: Path) -> list[Figure]:
    return _natnet(corpus) + _usb()
