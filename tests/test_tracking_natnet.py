"""NatNet 3.x: every decoded value of the real Motive packets in the corpus checked against the
packet's bytes at offsets read off a hex dump, the live session in traffic.pcapng decoded whole,
the marker map, and the source over loopback with a local sender (and a local fake Motive)."""

from __future__ import annotations

import socket
import struct
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from clonemotion.errors import TrackerError
from clonemotion.tracking import natnet
from clonemotion.tracking.frame import MarkerFrame
from clonemotion.tracking.natnet import NatNetError, NatNetSource
from clonemotion.tracking.source import SourceStatus, StatusEvent


@pytest.fixture(scope="module")
def packets(corpus) -> dict[str, bytes]:
    folder = corpus / "natnet"
    if not folder.is_dir():
        pytest.skip("the corpus has no natnet folder")
    return {p.stem: p.read_bytes() for p in folder.glob("*.bin")}


def read_pcapng_udp(path: Path) -> list[tuple[str, int, bytes]]:
    """(destination address, destination port, payload) of each UDP/IPv4 packet of an
    Ethernet pcapng capture (enhanced packet blocks only)."""
    data = path.read_bytes()
    found, offset = [], 0
    while offset + 8 <= len(data):
        kind, length = struct.unpack_from("<II", data, offset)
        if kind == 6:
            captured = struct.unpack_from("<I", data, offset + 20)[0]
            frame = data[offset + 28:offset + 28 + captured]
            ip = frame[14:]
            if struct.unpack_from("!H", frame, 12)[0] == 0x0800 and ip[9] == 17:
                header = (ip[0] & 0x0F) * 4
                _, port, size = struct.unpack_from("!HHH", ip, header)
                found.append((socket.inet_ntoa(ip[16:20]), port,
                              bytes(ip[header + 8:header + size])))
        offset += length
    return found


@pytest.fixture(scope="module")
def live_frames(corpus) -> list[bytes]:
    path = corpus / "natnet" / "traffic.pcapng"
    if not path.is_file():
        pytest.skip("the corpus has no natnet/traffic.pcapng")
    return [payload for address, port, payload in read_pcapng_udp(path)
            if port == natnet.DATA_PORT and payload[:2] == b"\x07\x00"]


def at(data: bytes, fmt: str, offset: int):
    values = struct.unpack_from("<" + fmt, data, offset)
    return values[0] if len(values) == 1 else values


# --- the corpus packets, value by value ------------------------------------------------------

def test_packet_headers_give_message_and_size(packets):
    expected = {"mocapframe_packet_v3": (7, 332), "mocapframe_packet_occluded_v3": (7, 361),
                "modeldef_packet_v3": (5, 245), "serverinfo_packet_v3": (1, 279),
                "requestmodeldef_packet_v3": (4, 0), "connect_packet_v3": (0, 264)}
    for name, (message, size) in expected.items():
        got, payload = natnet.split_packet(packets[name])
        assert (got, len(payload)) == (message, size) == at(packets[name], "HH", 0)


def test_a_frame_decodes_to_the_bytes_of_the_packet(packets):
    data = packets["mocapframe_packet_v3"]
    frame = natnet.decode_frame(natnet.split_packet(data)[1])
    assert frame.frame_number == at(data, "i", 0x04) == 162734
    assert frame.marker_sets == {} and at(data, "i", 0x08) == 0
    assert at(data, "i", 0x0C) == 5
    np.testing.assert_array_equal(frame.legacy_markers_m,
                                  np.array(at(data, "15f", 0x10)).reshape(5, 3))
    (body,) = frame.rigid_bodies
    assert body.id == at(data, "i", 0x50) == 2
    np.testing.assert_array_equal(body.position_m, at(data, "3f", 0x54))
    np.testing.assert_array_equal(body.rotation_xyzw, at(data, "4f", 0x60))
    assert body.mean_error_m == at(data, "f", 0x70) and body.params == at(data, "h", 0x74) == 1
    assert body.tracking_valid
    assert frame.skeletons == {} and at(data, "i", 0x76) == 0
    labeled = frame.labeled
    assert len(labeled.ids) == at(data, "i", 0x7A) == 6
    for i in range(6):
        record = 0x7E + 26 * i
        assert labeled.ids[i] == at(data, "I", record)
        np.testing.assert_array_equal(labeled.positions_m[i], at(data, "3f", record + 4))
        assert labeled.sizes_m[i] == at(data, "f", record + 16)
        assert labeled.params[i] == at(data, "h", record + 20)
        assert labeled.residuals_m[i] == at(data, "f", record + 22)
    assert list(labeled.model_ids) == [2, 2, 2, 2, 2, 0]
    assert list(labeled.marker_ids) == [1, 2, 3, 4, 5, 50007]
    assert not labeled.occluded.any()
    assert (frame.force_plate_count, frame.device_count) == at(data, "ii", 0x11A) == (0, 0)
    assert (frame.timecode, frame.timecode_sub) == at(data, "II", 0x122)
    assert frame.timestamp_s == at(data, "d", 0x12A)
    assert (frame.mid_exposure_ticks, frame.data_received_ticks, frame.transmit_ticks) == \
        at(data, "QQQ", 0x132)
    assert frame.transmit_ticks > 2**32  # the uint64 the `natnet` package misreads
    assert frame.params == at(data, "h", 0x14A)


def test_a_frame_with_occluded_markers_decodes_to_the_bytes_of_the_packet(packets):
    data = packets["mocapframe_packet_occluded_v3"]
    frame = natnet.decode_frame(natnet.split_packet(data)[1])
    assert frame.frame_number == at(data, "i", 0x04) == 269007
    assert list(frame.marker_sets) == ["FakeTree", "all"]
    np.testing.assert_array_equal(frame.marker_sets["FakeTree"],
                                  np.array(at(data, "15f", 0x19)).reshape(5, 3))
    np.testing.assert_array_equal(frame.marker_sets["all"],
                                  np.array(at(data, "15f", 0x5D)).reshape(5, 3))
    assert len(frame.legacy_markers_m) == at(data, "i", 0x99) == 0
    (body,) = frame.rigid_bodies
    assert body.id == at(data, "i", 0xA1) == 7
    np.testing.assert_array_equal(body.position_m, at(data, "3f", 0xA5))
    np.testing.assert_array_equal(body.rotation_xyzw, at(data, "4f", 0xB1))
    assert body.mean_error_m == at(data, "f", 0xC1) and body.params == at(data, "h", 0xC5)
    assert len(frame.labeled.ids) == at(data, "i", 0xCB) == 4
    for i in range(4):
        record = 0xCF + 26 * i
        assert frame.labeled.ids[i] == at(data, "I", record)
        np.testing.assert_array_equal(frame.labeled.positions_m[i], at(data, "3f", record + 4))
        assert frame.labeled.params[i] == at(data, "h", record + 20)
        assert frame.labeled.residuals_m[i] == at(data, "f", record + 22)
    assert list(frame.labeled.marker_ids) == [2, 3, 4, 5]  # marker 1 is not seen at all
    assert list(frame.labeled.occluded) == [True, False, False, False]
    assert frame.timestamp_s == at(data, "d", 0x147)
    assert (frame.mid_exposure_ticks, frame.data_received_ticks, frame.transmit_ticks) == \
        at(data, "QQQ", 0x14F)
    assert frame.params == at(data, "h", 0x167)


def test_model_definitions_decode_to_the_bytes_of_the_packet(packets):
    data = packets["modeldef_packet_v3"]
    definitions = natnet.decode_model_definitions(natnet.split_packet(data)[1])
    assert at(data, "ii", 0x04) == (3, 1)  # three descriptions, the first a rigid body
    (body,) = definitions.rigid_bodies
    assert data[0x0C:0x15] == b"RaceQuad\0" and body.name == "RaceQuad"
    assert (body.id, body.parent_id) == at(data, "ii", 0x15) == (2, -1)
    np.testing.assert_array_equal(body.offset_m, at(data, "3f", 0x1D))
    assert at(data, "i", 0x29) == 5
    np.testing.assert_array_equal(body.marker_positions_m,
                                  np.array(at(data, "15f", 0x2D)).reshape(5, 3))
    assert list(body.marker_labels) == list(at(data, "5i", 0x69))
    assert definitions.marker_sets == {
        "RaceQuad": [f"Marker{i}" for i in range(1, 6)],
        "all": [f"RaceQuad_{i}" for i in range(1, 6)]}
    assert definitions.complete


def test_server_info_decodes_to_the_bytes_of_the_packet(packets):
    data = packets["serverinfo_packet_v3"]
    info = natnet.decode_server_info(natnet.split_packet(data)[1])
    assert info.app_name == "Motive"
    assert info.app_version == at(data, "4B", 0x104) == (2, 1, 0, 0)
    assert info.natnet_version == at(data, "4B", 0x108) == (3, 0, 0, 0)
    assert info.clock_hz == at(data, "Q", 0x10C)
    assert info.data_port == at(data, "H", 0x114) == 1511
    assert info.multicast and info.multicast_address == "239.255.42.99"


def test_every_frame_of_the_live_capture_decodes_in_order(live_frames):
    assert len(live_frames) == 518
    frames = [natnet.decode_frame(natnet.split_packet(p)[1]) for p in live_frames]
    numbers = np.array([f.frame_number for f in frames])
    assert (np.diff(numbers) > 0).all()
    stamps = np.array([f.timestamp_s for f in frames])
    assert (np.diff(stamps) > 0).all()
    exposure = np.array([f.mid_exposure_ticks for f in frames], dtype=np.uint64)
    transmit = np.array([f.transmit_ticks for f in frames], dtype=np.uint64)
    assert (transmit >= exposure).all()
    for frame in frames:
        assert all(np.isfinite(b.position_m).all() for b in frame.rigid_bodies)
        np.testing.assert_allclose([np.linalg.norm(b.rotation_xyzw) for b in frame.rigid_bodies],
                                   1.0, atol=1e-5)

    source = NatNetSource({"head": "label:2:1"}, clock=lambda: 0.0)
    for packet in live_frames:
        source.receive(packet, 0.0)
    assert source.frames == 518 and source.out_of_order == 0
    assert source.lost_frames == int(numbers[-1] - numbers[0] + 1 - len(numbers))


@pytest.mark.parametrize("name", ["mocapframe_packet_v3", "mocapframe_packet_occluded_v3",
                                  "modeldef_packet_v3", "serverinfo_packet_v3"])
def test_every_truncation_of_a_real_packet_is_refused(packets, name):
    data = packets[name]
    message, size = at(data, "HH", 0)
    decode = {7: natnet.decode_frame, 5: natnet.decode_model_definitions,
              1: natnet.decode_server_info}[message]
    # The frame's last 4 bytes are the end-of-data tag this parser does not need.
    needed = size - 4 if message == 7 else size
    for cut in range(needed):
        with pytest.raises(NatNetError):
            decode(data[4:4 + cut])


# --- the marker map ---------------------------------------------------------------------------

def test_the_map_picks_labels_rigid_bodies_and_set_markers(packets):
    source = NatNetSource({"head": "rigidbody:RaceQuad", "left_hand": "label:2:1",
                           "right_hand": "label:0:50007", "left_foot": "rigidbody:2",
                           "right_foot": "RaceQuad:Marker3"}, server="127.0.0.1")
    frame = natnet.decode_frame(natnet.split_packet(packets["mocapframe_packet_v3"])[1])
    without = source.marker_frame(frame, 5.0)
    assert list(without.visible) == [False, True, True, True, False]  # names need definitions
    source.receive(packets["modeldef_packet_v3"], 0.0)
    marker_frame = source.marker_frame(frame, 5.0)
    assert marker_frame.t_s == 5.0 and marker_frame.sequence == 162734
    assert marker_frame.source_t_s == frame.timestamp_s
    np.testing.assert_array_equal(marker_frame.positions_m[0], frame.rigid_bodies[0].position_m)
    np.testing.assert_array_equal(marker_frame.positions_m[1], frame.labeled.positions_m[0])
    np.testing.assert_array_equal(marker_frame.positions_m[2], frame.labeled.positions_m[5])
    # The frame streams no marker sets, so the set marker is not seen.
    assert list(marker_frame.visible) == [True, True, True, True, False]


def test_set_markers_no_unoccluded_label_confirms_are_occluded(packets):
    frame = natnet.decode_frame(natnet.split_packet(
        packets["mocapframe_packet_occluded_v3"])[1])
    source = NatNetSource({name: f"FakeTree:{i + 1}" for i, name in enumerate(
        ("head", "left_hand", "right_hand", "left_foot", "right_foot"))})
    marker_frame = source.marker_frame(frame, 0.0)
    # Marker 1 is missing from the labeled markers, marker 2 is there but flagged occluded.
    assert list(marker_frame.visible) == [False, False, True, True, True]
    np.testing.assert_array_equal(marker_frame.positions_m[2:], frame.marker_sets["FakeTree"][2:])


def test_the_registration_takes_motive_z_up_to_the_game_frame(packets):
    frame = natnet.decode_frame(natnet.split_packet(packets["mocapframe_packet_v3"])[1])
    z_up_to_y_up = np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0]], float)
    source = NatNetSource({"head": "label:2:1"}, registration=z_up_to_y_up)
    x, y, z = frame.labeled.positions_m[0]
    np.testing.assert_allclose(source.marker_frame(frame, 0.0).positions_m[0], [x, z, -y])


@pytest.mark.parametrize("marker_map, phrase", [
    ({}, "is empty"),
    ({"nose": "A:1"}, "unknown marker"),
    ({"head": "nocolon"}, "is not 'Set:Marker'"),
    ({"head": "label:x:1"}, "is not 'Set:Marker'"),
    ({"head": "Set:0"}, "counted from 1"),
    ({"head": "Set:HeadTop"}, "natnet_server"),
    ({"head": "rigidbody:Head"}, "natnet_server"),
])
def test_bad_marker_maps_say_what_is_wrong(marker_map, phrase):
    with pytest.raises(TrackerError, match=phrase):
        NatNetSource(marker_map)


# --- bad input --------------------------------------------------------------------------------

@given(st.binary(max_size=400))
def test_no_byte_sequence_raises_out_of_the_decoders(data):
    for decode in (natnet.decode_frame, natnet.decode_model_definitions,
                   natnet.decode_server_info, natnet.split_packet):
        try:
            decode(data)
        except NatNetError:
            pass


@given(st.binary(max_size=200), st.sampled_from([0, 1, 5, 7]))
def test_no_packet_raises_out_of_the_source(body, message):
    source = NatNetSource({"head": "label:2:1"}, clock=lambda: 0.0)
    source.receive(struct.pack("<HH", message, len(body)) + body, 0.0)
    source.receive(body, 0.0)
    assert source.frames + source.corrupt_packets <= 2


# --- over loopback ----------------------------------------------------------------------------

def drain(source, until, timeout_s: float = 3.0) -> list:
    items: list = []
    deadline = time.monotonic() + timeout_s
    while not until(items):
        remaining = deadline - time.monotonic()
        assert remaining > 0, f"timed out; got {items}"
        source.wait(min(remaining, 0.05))
        items += source.poll()
    return items


def marker_frames(items) -> list[MarkerFrame]:
    return [i for i in items if isinstance(i, MarkerFrame)]


def test_loopback_frames_are_decoded_mapped_and_late_ones_dropped(live_frames):
    source = NatNetSource({"head": "label:2:1", "right_hand": "rigidbody:2"}, multicast="",
                          interface="127.0.0.1", data_port=0)
    source.open()
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        order = list(range(30))
        order[10], order[11] = order[11], order[10]  # one packet overtakes another
        for k in order:
            sender.sendto(live_frames[k], source.address)
        sender.sendto(b"\x07\x00\xff\xff garbage", source.address)
        sender.sendto(live_frames[40], source.address)  # 9 frames lost on the way
        items = drain(source, lambda got: len(marker_frames(got)) == 30)
        frames = marker_frames(items)
        expected = [natnet.decode_frame(natnet.split_packet(live_frames[k])[1])
                    for k in list(range(10)) + [11] + list(range(12, 30)) + [40]]
        assert [f.sequence for f in frames] == [e.frame_number for e in expected]
        for frame, decoded in zip(frames, expected):
            head = decoded.labeled.positions_m[(decoded.labeled.model_ids == 2)
                                               & (decoded.labeled.marker_ids == 1)]
            if frame.visible[0]:
                np.testing.assert_array_equal(frame.positions_m[0], head[0])
            assert frame.visible[2] == decoded.rigid_bodies[0].tracking_valid
        assert source.out_of_order == 1 and source.corrupt_packets == 1
        numbers = np.array([e.frame_number for e in expected])
        # Gaps between the frames taken: the late one, the nine not sent, and any in the capture.
        assert source.lost_frames == int((np.diff(numbers) - 1).sum())
        assert source.lost_frames >= 1 + 9
    finally:
        sender.close()
        source.close()
    assert [e.status for e in source.poll() if isinstance(e, StatusEvent)][-1] is \
        SourceStatus.CLOSED


class FakeMotive:
    """A command port on loopback that answers like Motive: server info to NAT_CONNECT, model
    definitions to NAT_REQUEST_MODELDEF, both to the address that asked."""

    def __init__(self, server_info: bytes, definitions: bytes) -> None:
        self.socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.socket.bind(("127.0.0.1", 0))
        self.socket.settimeout(0.05)
        self.answers = {natnet.NAT_CONNECT: server_info,
                        natnet.NAT_REQUEST_MODELDEF: definitions}
        self.received: list[int] = []
        self.disconnected = threading.Event()
        self.client = None
        self.connected = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    @property
    def port(self) -> int:
        return self.socket.getsockname()[1]

    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                data, client = self.socket.recvfrom(2048)
            except TimeoutError:
                continue
            message = struct.unpack_from("<H", data)[0]
            self.received.append(message)
            if message == natnet.NAT_DISCONNECT:
                self.disconnected.set()
            self.client = client
            if message in self.answers:
                self.socket.sendto(self.answers[message], client)
                if message == natnet.NAT_REQUEST_MODELDEF:
                    self.connected.set()

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
        self.socket.close()


def test_unicast_connects_asks_for_definitions_and_maps_marker_names(packets):
    motive = FakeMotive(packets["serverinfo_packet_v3"], packets["modeldef_packet_v3"])
    source = NatNetSource({"head": "rigidbody:RaceQuad", "left_hand": "label:2:2"},
                          server="127.0.0.1", command_port=motive.port, multicast="",
                          interface="127.0.0.1", data_port=0)
    try:
        source.open()
        assert motive.connected.wait(2.0)
        assert motive.received[:2] == [natnet.NAT_CONNECT, natnet.NAT_REQUEST_MODELDEF]
        assert motive.client[1] == source.address[1]  # asked from the data socket
        drain(source, lambda got: source.definitions is not None, timeout_s=2.0)
        motive.socket.sendto(packets["mocapframe_packet_v3"], source.address)
        (frame,) = marker_frames(drain(source, lambda got: marker_frames(got)))
        assert source.server_info.natnet_version == (3, 0, 0, 0)
        assert frame.visible[0] and frame.visible[1]
    finally:
        source.close()
        said_goodbye = motive.disconnected.wait(2.0)
        motive.close()
    assert said_goodbye


def test_a_server_streaming_another_natnet_version_is_reported_and_not_misread(packets):
    info = bytearray(packets["serverinfo_packet_v3"])
    info[0x108] = 4  # NatNet 4.0
    source = NatNetSource({"head": "label:2:1"}, clock=lambda: 0.0)
    source.receive(bytes(info), 0.0)
    source.receive(packets["mocapframe_packet_v3"], 0.0)
    events = source.poll()
    assert source.frames == 0
    assert "NatNet 4.0.0.0" in events[-1].detail and events[-1].status is SourceStatus.LOST


def test_silence_is_reported_once(packets):
    now = [0.0]
    source = NatNetSource({"head": "label:2:1"}, multicast="", interface="127.0.0.1",
                          data_port=0, clock=lambda: now[0])
    source.open()
    try:
        now[0] = 1.5
        items = drain(source, lambda got: SourceStatus.LOST in
                      [i.status for i in got if isinstance(i, StatusEvent)])
        sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sender.sendto(packets["mocapframe_packet_v3"], source.address)
        sender.close()
        items = drain(source, lambda got: marker_frames(got))
        assert [i.status for i in items if isinstance(i, StatusEvent)] == [
            SourceStatus.CONNECTED]
    finally:
        source.close()


def test_an_address_it_cannot_listen_on_is_a_tracker_error():
    source = NatNetSource({"head": "label:1:1"}, multicast="", interface="203.0.113.9",
                          data_port=0)  # not an address of this machine
    with pytest.raises(TrackerError, match="natnet_data_port"):
        source.open()
