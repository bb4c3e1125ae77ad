"""OptiTrack NatNet 3.x: decode Motive's UDP packets and deliver the five markers.

A NatNet packet is ``message id (uint16) | payload size (uint16) | payload``, little-endian.
This module decodes the messages a marker source needs — frames of data (7), model
definitions (5), server info (1) — with its own parser (the ``natnet`` package reads uint64
with a native ``"L"``, 4 bytes on Windows). Any bytes that are not a well-formed packet raise
:class:`NatNetError` (a ``ValueError``), which the source counts and skips; nothing else
escapes.

A frame of data, NatNet 3.0/3.1 (what Motive 2.x streams)::

    frame number i32
    marker sets:     count i32, each: name (NUL-terminated), count i32, count x (x, y, z) f32
    legacy markers:  count i32, count x (x, y, z) f32      (unlabelled "other" markers)
    rigid bodies:    count i32, each: id i32, (x, y, z) f32, (qx, qy, qz, qw) f32,
                                      mean error f32, params i16 (bit 0: tracking valid)
    skeletons:       count i32, each: id i32, rigid body count i32, rigid bodies as above
    labeled markers: count i32, each: id i32 (model id << 16 | marker id), (x, y, z) f32,
                                      size f32, params i16 (bit 0 occluded, 1 point-cloud
                                      solved, 2 model solved, 3 has model, 4 unlabeled,
                                      5 active), residual f32
    force plates, devices: count i32, each: id i32, channels i32, each: n i32, n x f32
    timecode u32, timecode sub-frame u32, timestamp f64 (s), mid-exposure, data received and
    transmit timestamps u64 (ticks of the server's high-resolution clock), params i16
    (bit 0 recording, bit 1 tracked models changed)

Positions are metres in Motive's streaming frame (Y up unless Motive is set otherwise); the
source applies ``tracker.registration`` to reach the game's world frame.

Marker map: each of the five markers names where it comes from —
``"Set:Name"`` (a marker of a marker set, by the name in the model definitions),
``"Set:3"`` (the third marker of the set, counting from 1; needs no definitions),
``"rigidbody:Name"`` or ``"rigidbody:7"`` (a rigid body's position, by name or id) and
``"label:7:2"`` (the labeled marker with model id 7 and marker id 2). A marker-set marker is
visible when a labeled marker of the frame sits exactly at its position and is not occluded
(Motive repeats the same floats; a set marker no labeled marker confirms is occluded); a frame
without labeled markers takes every finite, non-zero set position as seen.
"""

from __future__ import annotations

import ipaddress
import socket
import struct
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from clonemotion.errors import TrackerError
from clonemotion.kinematics.markers import MARKERS
from clonemotion.tracking.frame import MarkerFrame
from clonemotion.tracking.source import Mailbox, SourceStatus, StatusEvent

NAT_CONNECT = 0
NAT_SERVERINFO = 1
NAT_REQUEST = 2
NAT_RESPONSE = 3
NAT_REQUEST_MODELDEF = 4
NAT_MODELDEF = 5
NAT_REQUEST_FRAMEOFDATA = 6
NAT_FRAMEOFDATA = 7
NAT_MESSAGESTRING = 8
NAT_DISCONNECT = 9
NAT_KEEPALIVE = 10
NAT_UNRECOGNIZED_REQUEST = 100

COMMAND_PORT = 1510
DATA_PORT = 1511
MULTICAST_GROUP = "239.255.42.99"
MAX_PACKET = 65507
SILENCE_S = 1.0
KEEPALIVE_S = 1.0
RESTART_GAP = 1000  # a frame number this far back is a restarted server, not a late packet
QUEUE_LIMIT = 4096

LABEL_OCCLUDED = 0x01
RIGID_BODY_VALID = 0x01


class NatNetError(ValueError):
    """Bytes that are not a well-formed NatNet 3.x packet."""


@dataclass(frozen=True)
class RigidBody:
    id: int
    position_m: np.ndarray  # (3,)
    rotation_xyzw: np.ndarray  # (4,), scalar last
    mean_error_m: float
    params: int

    @property
    def tracking_valid(self) -> bool:
        return bool(self.params & RIGID_BODY_VALID)


@dataclass(frozen=True)
class LabeledMarkers:
    """The frame's labeled markers as arrays over markers: ``ids`` ``(n,)`` the raw 32-bit id,
    ``positions_m`` ``(n, 3)``, ``sizes_m``, ``params``, ``residuals_m`` ``(n,)``."""

    ids: np.ndarray
    positions_m: np.ndarray
    sizes_m: np.ndarray
    params: np.ndarray
    residuals_m: np.ndarray

    @property
    def model_ids(self) -> np.ndarray:
        return self.ids >> 16

    @property
    def marker_ids(self) -> np.ndarray:
        return self.ids & 0xFFFF

    @property
    def occluded(self) -> np.ndarray:
        return (self.params & LABEL_OCCLUDED) != 0


@dataclass(frozen=True)
class Frame:
    """One frame of data (message 7). ``marker_sets`` maps a set's name to its ``(n, 3)``
    positions; ``skeletons`` maps a skeleton id to its rigid bodies."""

    frame_number: int
    marker_sets: dict[str, np.ndarray]
    legacy_markers_m: np.ndarray
    rigid_bodies: list[RigidBody]
    skeletons: dict[int, list[RigidBody]]
    labeled: LabeledMarkers
    force_plate_count: int
    device_count: int
    timecode: int
    timecode_sub: int
    timestamp_s: float
    mid_exposure_ticks: int
    data_received_ticks: int
    transmit_ticks: int
    params: int


@dataclass(frozen=True)
class ServerInfo:
    """Message 1, the answer to NAT_CONNECT."""

    app_name: str
    app_version: tuple[int, int, int, int]
    natnet_version: tuple[int, int, int, int]
    clock_hz: int
    data_port: int
    multicast: bool
    multicast_address: str


@dataclass(frozen=True)
class RigidBodyDescription:
    name: str
    id: int
    parent_id: int
    offset_m: np.ndarray
    marker_positions_m: np.ndarray  # (n, 3)
    marker_labels: np.ndarray  # (n,) required active labels, 0 when none


@dataclass(frozen=True)
class ModelDefinitions:
    """Message 5: marker sets (name → marker names), rigid bodies and skeletons.
    ``complete`` is False when a description of a kind this parser skips (force plates,
    devices, cameras) cut the list short."""

    marker_sets: dict[str, list[str]] = field(default_factory=dict)
    rigid_bodies: list[RigidBodyDescription] = field(default_factory=list)
    skeletons: dict[str, tuple[int, list[RigidBodyDescription]]] = field(default_factory=dict)
    complete: bool = True


class _Reader:
    """Little-endian reads from a payload; running past its end is a NatNetError."""

    def __init__(self, data: bytes, offset: int = 0) -> None:
        self.data, self.at = data, offset

    def _take(self, size: int) -> int:
        start = self.at
        if size < 0 or start + size > len(self.data):
            raise NatNetError(f"packet ends at byte {len(self.data)}, needed {size} more "
                              f"bytes at {start}")
        self.at += size
        return start

    def unpack(self, fmt: str) -> tuple:
        layout = struct.Struct("<" + fmt)
        return layout.unpack_from(self.data, self._take(layout.size))

    def int32(self) -> int:
        return self.unpack("i")[0]

    def count(self, item_size: int, what: str) -> int:
        n = self.int32()
        if n < 0 or n * item_size > len(self.data) - self.at:
            raise NatNetError(f"{what} count {n} does not fit the packet")
        return n

    def floats(self, n: int, width: int) -> np.ndarray:
        start = self._take(4 * n * width)
        return np.frombuffer(self.data, "<f4", n * width, start).reshape(n, width)

    def string(self, fixed: int | None = None) -> str:
        if fixed is not None:
            start = self._take(fixed)
            raw = self.data[start:start + fixed].split(b"\0", 1)[0]
        else:
            end = self.data.find(b"\0", self.at)
            if end < 0:
                raise NatNetError(f"a name at byte {self.at} has no terminating NUL")
            raw = self.data[self.at:end]
            self.at = end + 1
        return raw.decode("utf-8", errors="replace")


def split_packet(data: bytes) -> tuple[int, bytes]:
    """The message id and payload of one packet (the size field must fit the bytes)."""
    if len(data) < 4:
        raise NatNetError(f"a packet of {len(data)} bytes has no header")
    message, size = struct.unpack_from("<HH", data)
    if size > len(data) - 4:
        raise NatNetError(f"message {message} says {size} bytes, the packet has "
                          f"{len(data) - 4}")
    return message, bytes(data[4:4 + size])


def _rigid_body(reader: _Reader) -> RigidBody:
    values = reader.unpack("i3f4ffh")
    return RigidBody(values[0], np.array(values[1:4], float), np.array(values[4:8], float),
                     float(values[8]), int(values[9]))


def decode_frame(payload: bytes) -> Frame:
    """Decode a frame of data (the payload of message 7, NatNet 3.0/3.1)."""
    reader = _Reader(payload)
    frame_number = reader.int32()
    marker_sets: dict[str, np.ndarray] = {}
    for _ in range(reader.count(5, "marker set")):
        name = reader.string()
        marker_sets[name] = reader.floats(reader.count(12, f"marker set {name!r} marker"), 3)
    legacy = reader.floats(reader.count(12, "legacy marker"), 3)
    rigid_bodies = [_rigid_body(reader) for _ in range(reader.count(38, "rigid body"))]
    skeletons: dict[int, list[RigidBody]] = {}
    for _ in range(reader.count(8, "skeleton")):
        skeleton_id = reader.int32()
        skeletons[skeleton_id] = [_rigid_body(reader)
                                  for _ in range(reader.count(38, "skeleton bone"))]
    n_labeled = reader.count(26, "labeled marker")
    start = reader._take(26 * n_labeled)
    records = np.frombuffer(payload, np.dtype([("id", "<u4"), ("xyz", "<f4", 3), ("size", "<f4"),
                                               ("params", "<i2"), ("residual", "<f4")]),
                            n_labeled, start)
    labeled = LabeledMarkers(records["id"].astype(np.int64), records["xyz"].astype(float),
                             records["size"].astype(float), records["params"].astype(int),
                             records["residual"].astype(float))
    counts = []
    for what in ("force plate", "device"):
        n = reader.count(8, what)
        for _ in range(n):
            reader.int32()
            for _ in range(reader.count(4, f"{what} channel")):
                reader.floats(reader.count(4, f"{what} sample"), 1)
        counts.append(n)
    timecode, timecode_sub, timestamp, exposure, received, transmit, params = \
        reader.unpack("IIdQQQh")
    return Frame(frame_number, {k: v.astype(float) for k, v in marker_sets.items()},
                 legacy.astype(float), rigid_bodies, skeletons, labeled, counts[0], counts[1],
                 timecode, timecode_sub, timestamp, exposure, received, transmit, params)


def decode_server_info(payload: bytes) -> ServerInfo:
    """Decode server info (message 1, NatNet 3.x: with the connection information)."""
    reader = _Reader(payload)
    name = reader.string(256)
    app = reader.unpack("4B")
    version = reader.unpack("4B")
    clock_hz, port, multicast, address = reader.unpack("QHB4s")
    return ServerInfo(name, app, version, clock_hz, port, bool(multicast),
                      str(ipaddress.IPv4Address(address)))


def _rigid_body_description(reader: _Reader) -> RigidBodyDescription:
    name = reader.string()
    body_id, parent_id = reader.unpack("ii")
    offset = np.array(reader.unpack("3f"), float)
    n = reader.count(16, "rigid body marker")
    positions = reader.floats(n, 3).astype(float)
    labels = np.array(reader.unpack(f"{n}i"), dtype=int)
    return RigidBodyDescription(name, body_id, parent_id, offset, positions, labels)


def decode_model_definitions(payload: bytes) -> ModelDefinitions:
    """Decode model definitions (message 5): marker sets, rigid bodies, skeletons."""
    reader = _Reader(payload)
    definitions = ModelDefinitions()
    for _ in range(reader.count(4, "description")):
        kind = reader.int32()
        if kind == 0:
            name = reader.string()
            definitions.marker_sets[name] = [reader.string()
                                             for _ in range(reader.count(1, "marker name"))]
        elif kind == 1:
            definitions.rigid_bodies.append(_rigid_body_description(reader))
        elif kind == 2:
            name = reader.string()
            skeleton_id = reader.int32()
            bones = [_rigid_body_description(reader)
                     for _ in range(reader.count(25, "skeleton bone"))]
            definitions.skeletons[name] = (skeleton_id, bones)
        else:  # force plates, devices, cameras: not needed for markers, and not sized
            return ModelDefinitions(definitions.marker_sets, definitions.rigid_bodies,
                                    definitions.skeletons, complete=False)
    return definitions


def command_packet(message: int, text: str = "") -> bytes:
    """A request to the server's command port (NAT_CONNECT carries the client's name)."""
    payload = text.encode("utf-8") + b"\0" if text else b""
    return struct.pack("<HH", message, len(payload)) + payload


# --- the marker map --------------------------------------------------------------------------

@dataclass(frozen=True)
class _Pick:
    kind: str  # "set", "rigidbody", "label"
    set_name: str = ""
    marker_name: str = ""  # by name (needs definitions) ...
    index: int = -1  # ... or 0-based index in the set
    body: str | int = ""
    label: tuple[int, int] = (0, 0)


def parse_marker_map(marker_map: Mapping[str, str]) -> dict[int, _Pick]:
    """Check a marker map (see the module docstring); TrackerError saying what is wrong."""
    unknown = sorted(set(marker_map) - set(MARKERS))
    if unknown:
        raise TrackerError(f"tracker.marker_map: unknown marker(s) {', '.join(unknown)}; the "
                           f"markers are {', '.join(MARKERS)}")
    if not marker_map:
        raise TrackerError("tracker.marker_map is empty: say where each marker comes from, e.g. "
                           "{ head = \"Player:HeadTop\", left_hand = \"Player:3\", right_foot = "
                           "\"rigidbody:RFoot\" }")
    picks = {}
    for marker, spec in marker_map.items():
        picks[MARKERS.index(marker)] = _parse_pick(marker, str(spec))
    return picks


def _parse_pick(marker: str, spec: str) -> _Pick:
    head, _, rest = spec.partition(":")
    bad = TrackerError(f"tracker.marker_map: {marker} = {spec!r} is not 'Set:Marker', "
                       "'Set:N', 'rigidbody:Name' or 'label:MODEL:MARKER'")
    if not rest:
        raise bad
    if head == "rigidbody":
        return _Pick("rigidbody", body=int(rest) if rest.isdigit() else rest)
    if head == "label":
        model, _, number = rest.partition(":")
        if not (model.isdigit() and number.isdigit()):
            raise bad
        return _Pick("label", label=(int(model), int(number)))
    if rest.isdigit():
        if int(rest) < 1:
            raise TrackerError(f"tracker.marker_map: {marker} = {spec!r}: markers of a set are "
                               "counted from 1")
        return _Pick("set", set_name=head, index=int(rest) - 1)
    return _Pick("set", set_name=head, marker_name=rest)


def needs_definitions(picks: Mapping[int, _Pick]) -> bool:
    return any(p.marker_name or (p.kind == "rigidbody" and isinstance(p.body, str))
               for p in picks.values())


def pick_markers(frame: Frame, picks: Mapping[int, _Pick],
                 definitions: ModelDefinitions | None) -> tuple[np.ndarray, np.ndarray]:
    """The five markers' ``(5, 3)`` positions (NatNet frame, metres) and ``(5,)`` visibility."""
    positions = np.full((len(MARKERS), 3), np.nan)
    visible = np.zeros(len(MARKERS), dtype=bool)
    labeled = frame.labeled
    seen = labeled.positions_m[~labeled.occluded]
    for marker, pick in picks.items():
        if pick.kind == "label":
            hit = np.flatnonzero((labeled.model_ids == pick.label[0])
                                 & (labeled.marker_ids == pick.label[1]) & ~labeled.occluded)
            if len(hit):
                positions[marker], visible[marker] = labeled.positions_m[hit[0]], True
        elif pick.kind == "rigidbody":
            body_id = pick.body
            if isinstance(body_id, str):
                body_id = next((d.id for d in (definitions.rigid_bodies if definitions else [])
                                if d.name == pick.body), None)
            body = next((b for b in frame.rigid_bodies if b.id == body_id), None)
            if body is not None and body.tracking_valid:
                positions[marker], visible[marker] = body.position_m, True
        else:
            points = frame.marker_sets.get(pick.set_name)
            index = pick.index
            if pick.marker_name:
                names = (definitions.marker_sets.get(pick.set_name, []) if definitions
                         else [])
                index = names.index(pick.marker_name) if pick.marker_name in names else -1
            if points is None or not 0 <= index < len(points):
                continue
            point = points[index]
            if not np.isfinite(point).all() or not point.any():
                continue
            if len(labeled.ids) and not (seen == point).all(axis=1).any():
                continue  # no labeled marker confirms it: occluded
            positions[marker], visible[marker] = point, True
    return positions, visible


# --- the source ------------------------------------------------------------------------------

class NatNetSource:
    """Motive's NatNet stream as a marker source (MarkerFrames: the map knows identities).

    ``server``: Motive's address for commands (connect, model definitions, keep-alive; "" to
    only listen). ``multicast``: the group to join ("" for unicast). ``data_port``: the UDP
    port frames arrive on (0: any free port, for tests). Requests are sent from the data
    socket, so a unicast server's answers and frames come back to it whichever port it
    answers. Counters: ``frames``, ``out_of_order`` (late frames dropped), ``lost_frames``
    (gaps in frame numbers), ``corrupt_packets``, ``restarts``.
    """

    name = "natnet"

    def __init__(self, marker_map: Mapping[str, str], *, server: str = "",
                 multicast: str = MULTICAST_GROUP, data_port: int = DATA_PORT,
                 command_port: int = COMMAND_PORT, interface: str = "0.0.0.0",
                 registration: np.ndarray | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.picks = parse_marker_map(marker_map)
        self.server, self.multicast = server, multicast
        self.data_port, self.command_port, self.interface = data_port, command_port, interface
        matrix = (np.hstack([np.eye(3), np.zeros((3, 1))]) if registration is None
                  else np.asarray(registration, float))
        self._rotation, self._translation_m = matrix[:3, :3].copy(), matrix[:3, 3].copy()
        self._clock = clock
        self.definitions: ModelDefinitions | None = None
        self.server_info: ServerInfo | None = None
        self._socket: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._mailbox = Mailbox(QUEUE_LIMIT)
        self._last_frame: int | None = None
        self._last_packet_t_s = 0.0
        self._last_keepalive_t_s = -KEEPALIVE_S
        self._silent = False
        self._version_refused = False
        self.frames = 0
        self.out_of_order = 0
        self.lost_frames = 0
        self.corrupt_packets = 0
        self.restarts = 0
        if needs_definitions(self.picks) and not server:
            raise TrackerError("tracker.marker_map names markers or rigid bodies, which needs "
                               "the model definitions from Motive: set tracker.natnet_server, "
                               "or give positions in a set by number ('Set:3') or bodies by "
                               "id ('rigidbody:7')")

    @property
    def address(self) -> tuple[str, int]:
        """Where the data socket listens (its port is the real one when data_port was 0)."""
        return self._socket.getsockname() if self._socket else ("", self.data_port)

    def open(self) -> None:
        if self._thread is not None:
            return
        try:
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
        except OSError as error:
            raise TrackerError(f"NatNet: cannot make a UDP socket ({error.strerror})") from None
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
            sock.bind((self.interface, self.data_port))
            if self.multicast:
                request = socket.inet_aton(self.multicast) + socket.inet_aton(self.interface)
                sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, request)
            sock.settimeout(0.1)
        except OSError as error:
            sock.close()
            raise TrackerError(f"NatNet: cannot listen on {self.interface}:{self.data_port}"
                               + (f" in group {self.multicast}" if self.multicast else "")
                               + f" ({error.strerror or error}); check tracker.natnet_data_port "
                               "and tracker.natnet_multicast, and that no other program "
                               "holds the port") from None
        self._socket = sock
        if self.server:
            try:
                self._send(NAT_CONNECT, "CloneMotion")
                self._send(NAT_REQUEST_MODELDEF)
            except OSError as error:
                self._socket = None
                sock.close()
                raise TrackerError(f"NatNet: cannot reach the server {self.server}:"
                                   f"{self.command_port} ({error.strerror or error}); check "
                                   "tracker.natnet_server") from None
        self._last_packet_t_s = self._clock()
        self._emit(SourceStatus.CONNECTED, f"NatNet listening on {self.address[0]}:"
                   f"{self.address[1]}" + (f", group {self.multicast}" if self.multicast else ""))
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="natnet", daemon=True)
        self._thread.start()

    def poll(self) -> list[MarkerFrame | StatusEvent]:
        return self._mailbox.drain()

    def wait(self, timeout_s: float) -> bool:
        """Block until something arrived (or ``timeout_s`` passed); True when it did."""
        return self._mailbox.wait(timeout_s)

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        if self._socket is not None:
            if self.server:
                try:
                    self._send(NAT_DISCONNECT)
                except OSError:
                    pass
            self._socket.close()
            self._socket = None
        self._emit(SourceStatus.CLOSED, "NatNet closed")

    def _send(self, message: int, text: str = "") -> None:
        self._socket.sendto(command_packet(message, text), (self.server, self.command_port))

    def _run(self) -> None:
        while not self._stop.is_set():
            now = self._clock()
            if self.server and now - self._last_keepalive_t_s >= KEEPALIVE_S:
                self._last_keepalive_t_s = now
                try:
                    self._send(NAT_KEEPALIVE)
                    if self.definitions is None and needs_definitions(self.picks):
                        self._send(NAT_REQUEST_MODELDEF)
                except OSError:
                    pass  # the server is unreachable now; frames tell when it is back
            try:
                data, _ = self._socket.recvfrom(MAX_PACKET)
            except TimeoutError:
                self._check_silence()
                continue
            except OSError as error:
                self._emit(SourceStatus.LOST, f"NatNet socket error ({error}); still "
                           "listening")
                self._stop.wait(0.1)
                continue
            try:
                self.receive(data, self._clock())
            except Exception:  # a fault of ours must not kill the reader: count, go on
                self.corrupt_packets += 1

    def _check_silence(self) -> None:
        if not self._silent and self._clock() - self._last_packet_t_s >= SILENCE_S:
            self._silent = True
            self._emit(SourceStatus.LOST, f"no NatNet frames for {SILENCE_S:g} s: is Motive "
                       "streaming, and to this address?")

    def receive(self, data: bytes, t_s: float) -> None:
        """Handle one packet that arrived at host time ``t_s`` (the reader thread's step; never
        raises)."""
        try:
            message, payload = split_packet(data)
            if message == NAT_FRAMEOFDATA:
                self._frame(decode_frame(payload), t_s)
            elif message == NAT_MODELDEF:
                self.definitions = decode_model_definitions(payload)
            elif message == NAT_SERVERINFO:
                self._server_info(decode_server_info(payload))
        except NatNetError:
            self.corrupt_packets += 1

    def _server_info(self, info: ServerInfo) -> None:
        self.server_info = info
        if info.natnet_version[0] != 3:
            self._version_refused = True
            self._emit(SourceStatus.LOST, f"{info.app_name} streams NatNet "
                       f"{'.'.join(map(str, info.natnet_version))}; this source reads 3.x: "
                       "set Motive's streaming to NatNet 3")

    def _frame(self, frame: Frame, t_s: float) -> None:
        if self._version_refused:
            return
        last = self._last_frame
        if last is not None and frame.frame_number <= last:
            if last - frame.frame_number < RESTART_GAP:
                self.out_of_order += 1
                return
            self.restarts += 1
        elif last is not None:
            self.lost_frames += frame.frame_number - last - 1
        self._last_frame = frame.frame_number
        self._last_packet_t_s = t_s
        if self._silent:
            self._silent = False
            self._emit(SourceStatus.CONNECTED, "NatNet frames arrive again")
        self.frames += 1
        self._put(self.marker_frame(frame, t_s))

    def marker_frame(self, frame: Frame, t_s: float) -> MarkerFrame:
        """The five markers of a decoded frame, in the world frame."""
        positions, visible = pick_markers(frame, self.picks, self.definitions)
        world = positions @ self._rotation.T + self._translation_m
        return MarkerFrame(t_s, world, visible, frame.timestamp_s, frame.frame_number)

    def _emit(self, status: SourceStatus, detail: str) -> None:
        self._put(StatusEvent(self._clock(), status, detail))

    def _put(self, item) -> None:
        self._mailbox.put(item)
