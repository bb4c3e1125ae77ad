"""The USB tracker: protocol encode/decode against the specification's bytes, and the driver
through the real pyusb core with a simulated device (tests/fake_usb.py): streaming, lost and
corrupt reports, stalls, timeouts, unplug and replug."""

from __future__ import annotations

import re
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from clonemotion.errors import TrackerError
from clonemotion.tracking import usbproto
from clonemotion.tracking.frame import MarkerFrame
from clonemotion.tracking.source import PointCloud, SourceStatus, StatusEvent
from clonemotion.tracking.usb import UsbTrackerSource, find_trackers
from clonemotion.tracking.usbproto import ReportError, ReportType
from tests.fake_usb import STALL, TIMEOUT, FakeBackend, FakeTracker

DOC = Path(__file__).resolve().parents[1] / "docs" / "usb-tracker-protocol.md"


def _doc_examples() -> list[bytes]:
    """The hex examples of the specification, each code block's hex pairs joined."""
    blocks = re.findall(r"```\n(.*?)```", DOC.read_text(), flags=re.S)
    examples = []
    for block in blocks:
        pairs = []
        for line in block.splitlines():
            hexpart = re.match(r"((?:[0-9a-f]{2}(?: {1,2}|$))+)", line.strip())
            if hexpart:
                pairs += hexpart.group(1).split()
        examples.append(bytes.fromhex("".join(pairs)))
    return examples


# --- protocol --------------------------------------------------------------------------------

def test_crc_is_ccitt_false_with_the_documented_test_vector():
    assert usbproto.crc16(b"123456789") == 0x29B1
    assert "0x29B1" in DOC.read_text()


def test_the_documented_3d_example_decodes_to_what_the_text_says():
    example = _doc_examples()[0]
    report = usbproto.decode_report(example)
    assert report.kind is ReportType.POINTS_F32_MM
    assert report.sequence == 258 and report.device_time_us == 1_000_000
    np.testing.assert_array_equal(report.points_mm, [[100, 1500, -250.5], [-320.25, 900, 0]])
    assert list(report.marker_ids) == [0, 0xFF]
    assert usbproto.encode_report(ReportType.POINTS_F32_MM, 258, 1_000_000,
                                  points_mm=report.points_mm, marker_ids=[0, 0xFF]) == example


def test_the_documented_blob_example_decodes_to_what_the_text_says():
    report = usbproto.decode_report(_doc_examples()[1])
    assert report.kind is ReportType.BLOBS_2D and report.sequence == 7
    assert report.device_time_us == 5000
    np.testing.assert_array_equal(report.blobs_px, [[320.5, 240.25]])
    assert list(report.sensors) == [1] and list(report.sizes_px) == [12]
    assert list(report.brightness) == [200] and list(report.marker_ids) == [0xFF]


def test_the_documented_identity_example_decodes():
    identity = usbproto.decode_identity(_doc_examples()[2])
    assert identity == usbproto.Identity(1, usbproto.CAP_POINTS_F32 | usbproto.CAP_MARKER_IDS,
                                         2, 16, 30, 250, 120, 0x0102)
    assert identity.encode() == _doc_examples()[2]


points_st = st.lists(st.tuples(*[st.floats(-5000, 5000, width=32)] * 3), max_size=32)


@given(points_st, st.integers(0, 0xFFFF), st.integers(0, 2**32 - 1), st.booleans())
def test_3d_reports_round_trip(points, sequence, time_us, with_ids):
    ids = [i % 6 if i % 6 < 5 else 0xFF for i in range(len(points))] if with_ids else None
    for kind in (ReportType.POINTS_F32_MM, ReportType.POINTS_I32_UM):
        data = usbproto.encode_report(kind, sequence, time_us,
                                      points_mm=np.array(points).reshape(-1, 3), marker_ids=ids)
        report = usbproto.decode_report(data)
        assert (report.sequence, report.device_time_us, report.count) == (
            sequence, time_us, len(points))
        tolerance = 0 if kind is ReportType.POINTS_F32_MM else 0.000501  # half a micrometre
        np.testing.assert_allclose(report.points_mm, np.array(points).reshape(-1, 3),
                                   atol=tolerance, rtol=0)
        assert list(report.marker_ids) == (ids if ids is not None else [0xFF] * len(points))


@given(st.binary(max_size=600))
def test_no_byte_sequence_raises_anything_but_a_report_error(data):
    try:
        usbproto.decode_report(data)
    except ReportError:
        pass


@given(st.data())
def test_any_single_corrupted_byte_is_caught(data):
    report = usbproto.encode_report(ReportType.POINTS_F32_MM, 9, 99,
                                    points_mm=[[1, 2, 3], [4, 5, 6]], marker_ids=[1, 2])
    at = data.draw(st.integers(0, len(report) - 1))
    flip = data.draw(st.integers(1, 255))
    broken = bytearray(report)
    broken[at] ^= flip
    with pytest.raises(ReportError):
        usbproto.decode_report(bytes(broken))


@pytest.mark.parametrize("previous, current, lost", [
    (5, 6, 0), (5, 9, 3), (65535, 0, 0), (65534, 2, 3), (10, 10, 0), (10, 3, 0)])
def test_sequence_gaps_wrap_and_ignore_backward_jumps(previous, current, lost):
    assert usbproto.sequence_gap(previous, current) == lost


# --- driver ----------------------------------------------------------------------------------

def marker_report(sequence: int, offset_mm: float = 0.0, ids=(0, 1, 2, 3, 4)) -> bytes:
    points = np.array([[0, 1700, 0], [-300, 1000, 0], [300, 1000, 0], [-100, 80, 0],
                       [100, 80, 0]], float)[:len(ids)] + offset_mm
    return usbproto.encode_report(ReportType.POINTS_F32_MM, sequence, sequence * 10_000,
                                  points_mm=points, marker_ids=list(ids))


def drain(source: UsbTrackerSource, until, timeout_s: float = 2.0) -> list:
    """Poll until ``until(items)`` holds for everything polled so far (or fail after
    ``timeout_s``): the reader is a real thread."""
    items: list = []
    deadline = time.monotonic() + timeout_s
    while not until(items):
        remaining = deadline - time.monotonic()
        assert remaining > 0, f"timed out; got {items}"
        source.wait(min(remaining, 0.05))
        items += source.poll()
    return items


def frames_of(items) -> list:
    return [i for i in items if isinstance(i, MarkerFrame | PointCloud)]


def statuses(items) -> list[SourceStatus]:
    return [i.status for i in items if isinstance(i, StatusEvent)]


@pytest.fixture
def tracker():
    return FakeTracker(product_id=0x4242, serial="CM-7")


@pytest.fixture
def open_source(tracker):
    sources = []

    def make(**options) -> UsbTrackerSource:
        backend = options.pop("backend", None) or FakeBackend(tracker)
        source = UsbTrackerSource(product_id=0x4242, backend=backend, **options)
        sources.append(source)
        source.open()
        return source

    yield make
    for source in sources:
        source.close()


def test_streams_marker_frames_in_metres_through_the_registration(tracker, open_source):
    # A rig hung 2 m up, turned 180 degrees about Y: world = R @ device + t.
    registration = np.array([[-1, 0, 0, 0.5], [0, 1, 0, 0.0], [0, 0, -1, 2.0]], float)
    tracker.feed(*(marker_report(s) for s in range(10)))
    source = open_source(registration=registration)
    items = drain(source, lambda got: len(frames_of(got)) == 10)
    assert statuses(items)[0] is SourceStatus.CONNECTED
    frames = frames_of(items)
    assert all(isinstance(f, MarkerFrame) for f in frames)
    assert [f.sequence for f in frames] == list(range(10))
    assert frames[3].source_t_s == pytest.approx(0.03)
    np.testing.assert_allclose(frames[0].positions_m[1], [0.5 + 0.3, 1.0, 2.0])
    assert frames[0].visible.all()
    assert source.reports == 10 and source.dropped_reports == 0
    assert (usbproto.Request.START, 0) in tracker.requests


def test_reports_without_marker_ids_are_point_clouds_for_the_labeling(tracker, open_source):
    points = np.array([[10, 20, 30], [40, 50, 60], [70, 80, 90]], float)
    tracker.feed(usbproto.encode_report(ReportType.POINTS_I32_UM, 1, 0, points_mm=points))
    source = open_source()
    (cloud,) = frames_of(drain(source, lambda got: frames_of(got)))
    assert isinstance(cloud, PointCloud)
    np.testing.assert_allclose(cloud.points_m, points / 1000)
    assert list(cloud.marker_ids) == [-1, -1, -1]


def test_missing_and_unknown_ids_are_invisible_and_repeated_ids_keep_the_first(tracker,
                                                                                open_source):
    tracker.feed(usbproto.encode_report(
        ReportType.POINTS_F32_MM, 0, 0, points_mm=[[1, 1, 1], [2, 2, 2], [3, 3, 3], [4, 4, 4]],
        marker_ids=[2, 0xFF, 2, 7]))
    source = open_source()
    (frame,) = frames_of(drain(source, lambda got: frames_of(got)))
    assert list(frame.visible) == [False, False, True, False, False]
    np.testing.assert_allclose(frame.positions_m[2], [0.001, 0.001, 0.001])


def test_dropped_reports_are_counted_across_the_sequence_wrap(tracker, open_source):
    tracker.feed(marker_report(65533), marker_report(65535), marker_report(3), marker_report(4))
    source = open_source()
    drain(source, lambda got: len(frames_of(got)) == 4)
    assert source.dropped_reports == 1 + 3  # 65534, then 0, 1, 2


def test_corrupt_reports_timeouts_and_stalls_are_counted_never_raised(tracker, open_source):
    good = marker_report(1)
    tracker.feed(marker_report(0), b"\x00" * 7, good[:-1] + bytes([good[-1] ^ 1]), TIMEOUT,
                 STALL, b"CM" + bytes(40), b"\xff" * 600, good, marker_report(2))
    source = open_source()
    items = drain(source, lambda got: len(frames_of(got)) == 3)
    assert [f.sequence for f in frames_of(items)] == [0, 1, 2]
    assert source.corrupt_reports == 4  # short, bad CRC, zeros after the magic, oversized
    assert source.stalls == 1 and tracker.halts_cleared == 1
    assert source.dropped_reports == 0
    assert SourceStatus.LOST not in statuses(items)


@given(st.lists(st.binary(max_size=80), max_size=20))
def test_no_report_bytes_raise_out_of_the_reader(garbage):
    source = UsbTrackerSource(product_id=1, clock=lambda: 0.0)
    for data in garbage:
        source._received(data, 0.0)  # the reader thread's handling of each transfer
    assert source.corrupt_reports + source.reports == len(garbage)


def test_silence_is_reported_once_and_cleared_when_reports_resume(tracker):
    now = [0.0]
    gate = threading.Event()

    def stream(sequence):
        return marker_report(sequence) if gate.is_set() else None

    tracker.stream = stream
    source = UsbTrackerSource(product_id=0x4242, backend=FakeBackend(tracker),
                              clock=lambda: now[0])
    source.open()
    try:
        now[0] = 0.5
        tracker.feed(TIMEOUT, TIMEOUT)
        now[0] = 1.2  # past one second without a report
        items = drain(source, lambda got: SourceStatus.LOST in statuses(got))
        assert "sent nothing for 1 s" in [i for i in items if isinstance(i, StatusEvent)][-1].detail
        gate.set()
        items = drain(source, lambda got: frames_of(got) and statuses(got))
        assert statuses(items)[0] is SourceStatus.CONNECTED
        assert source.connected
    finally:
        source.close()


def test_unplug_mid_stream_reports_lost_and_replug_reconnects_within_a_second(tracker):
    backend = FakeBackend(tracker)
    tracker.stream = lambda sequence: marker_report(sequence)
    source = UsbTrackerSource(product_id=0x4242, backend=backend)
    source.open()
    try:
        drain(source, lambda got: len(frames_of(got)) >= 20)
        backend.unplug(tracker)
        items = drain(source, lambda got: SourceStatus.RECONNECTING in statuses(got))
        assert statuses(items)[-2:] == [SourceStatus.LOST, SourceStatus.RECONNECTING]
        source.poll()
        replugged_at = time.monotonic()
        backend.plug(tracker)
        items = drain(source, lambda got: any(
            isinstance(i, StatusEvent) and i.status is SourceStatus.CONNECTED for i in got))
        assert time.monotonic() - replugged_at < 1.0
        assert source.reconnects == 1
        assert tracker.started and tracker.requests.count((usbproto.Request.START, 0)) == 2
        items = drain(source, lambda got: len(frames_of(got)) >= 5)
        assert source.connected
    finally:
        source.close()
    assert statuses(source.poll())[-1] is SourceStatus.CLOSED


def test_close_stops_the_device_and_joins_the_reader(tracker, open_source):
    tracker.stream = lambda sequence: marker_report(sequence)
    source = open_source()
    drain(source, lambda got: frames_of(got))
    source.close()
    assert source._thread is None
    assert not tracker.started and tracker.requests[-1] == (usbproto.Request.STOP, 0)
    assert not any(t.name == "usb-tracker" and t.is_alive() for t in threading.enumerate())


def test_the_rate_is_set_before_starting_and_an_impossible_rate_is_refused(tracker):
    source = UsbTrackerSource(product_id=0x4242, backend=FakeBackend(tracker), rate_hz=200)
    source.open()
    source.close()
    assert tracker.requests[:3] == [(usbproto.Request.IDENTIFY, 0),
                                    (usbproto.Request.SET_RATE, 200),
                                    (usbproto.Request.START, 0)]
    with pytest.raises(TrackerError, match="30 to 250 Hz"):
        UsbTrackerSource(product_id=0x4242, backend=FakeBackend(tracker), rate_hz=1000).open()


def test_the_serial_chooses_among_trackers():
    first = FakeTracker(product_id=0x4242, serial="A")
    second = FakeTracker(product_id=0x4242, serial="B")
    second.feed(marker_report(0))
    source = UsbTrackerSource(product_id=0x4242, serial="B", backend=FakeBackend(first, second))
    source.open()
    try:
        assert frames_of(drain(source, lambda got: frames_of(got)))
        assert second.started and not first.started
    finally:
        source.close()


def test_a_missing_tracker_says_what_to_check_and_what_is_there(tracker):
    other = FakeTracker(product_id=0x1111, serial="X-1")
    with pytest.raises(TrackerError) as caught:
        UsbTrackerSource(product_id=0x4242, serial="nope",
                         backend=FakeBackend(tracker, other)).open()
    message = str(caught.value)
    assert "1209:4242 serial 'nope'" in message and "tracker.usb_product_id" in message
    assert "4242 (serial CM-7)" in message and "1111 (serial X-1)" in message


def test_a_device_of_another_protocol_version_is_refused():
    old = FakeTracker(product_id=0x4242, identity=usbproto.Identity(2, 1, 1, 8, 30, 60, 60, 1))
    with pytest.raises(TrackerError, match="protocol version 2"):
        UsbTrackerSource(product_id=0x4242, backend=FakeBackend(old)).open()


def test_blob_reports_are_counted_and_announced_once(tracker, open_source):
    blob = usbproto.encode_report(ReportType.BLOBS_2D, 0, 0, blobs_px=[[1, 2]])
    tracker.feed(blob, blob, marker_report(2))
    source = open_source()
    items = drain(source, lambda got: frames_of(got))
    assert source.blob_reports == 2
    assert sum("2D blobs" in i.detail for i in items if isinstance(i, StatusEvent)) == 1


def test_find_trackers_lists_matching_devices(tracker):
    found = find_trackers(usbproto.DEFAULT_VENDOR_ID, backend=FakeBackend(tracker))
    assert [(d.product_id, d.serial, d.product) for d in found] == [
        (0x4242, "CM-7", "Fake tracker")]
    assert find_trackers(0x0001, backend=FakeBackend(tracker)) == []
