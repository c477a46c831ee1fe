"""The server end of NatNet for the virtual robot: Motive's stream, protocol 3.1, unicast or
multicast.

Speaks what ``natnet.NatNetClient`` (and Motive's own clients) expect on the command port:
a client's NAT_CONNECT is answered with NAT_SERVERINFO. Unicast: every client heard from
(connect or keep-alive) within ``CLIENT_TIMEOUT_S`` receives each NAT_FRAMEOFDATA on the
address it spoke from. Multicast (Motive's default): every frame goes to the group and data
port, whoever listens, and to no client directly. Frames follow the NatNet 3.1 layout: frame number, marker sets (none), other
markers, rigid bodies (id, position, quaternion, mean error, tracking flag), skeletons
(none), labeled markers (id = model id << 16 | marker id, position, size, flags, residual),
force plates and devices (none), and the suffix (timecode, timestamp, high-resolution stamps,
flags). The socket is bound to 127.0.0.1 by default, and multicast goes out on that
interface: nothing leaves the machine.
"""

from __future__ import annotations

import dataclasses as dc
import socket
import struct
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

NAT_CONNECT = 0
NAT_SERVERINFO = 1
NAT_REQUEST_MODELDEF = 4
NAT_FRAMEOFDATA = 7
NAT_KEEPALIVE = 10
PROTOCOL_VERSION = (3, 1, 0, 0)
SERVER_VERSION = (3, 1, 0, 0)
APPLICATION_NAME = b"twosr emulate"
CLIENT_TIMEOUT_S = 10.0
"""A unicast client not heard from for this long gets no more frames."""

MARKER_SIZE_M = 0.012
"""Diameter reported for every marker (a 12 mm passive marker)."""

UNLABELED_FLAG = 0x10
TRACKING_VALID_FLAG = 0x01


@dc.dataclass(frozen=True)
class RigidBodySample:
    """One rigid body in a frame: Motive position (m), quaternion (x, y, z, w), its markers."""

    body_id: int
    position: tuple[float, float, float]
    quaternion_xyzw: tuple[float, float, float, float]
    markers: Sequence[Sequence[float]] = ()


def _packet(message_id: int, payload: bytes) -> bytes:
    return struct.pack("<HH", message_id, len(payload)) + payload


def encode_server_info() -> bytes:
    name = APPLICATION_NAME.ljust(256, b"\0")
    return _packet(NAT_SERVERINFO, name + bytes(SERVER_VERSION) + bytes(PROTOCOL_VERSION))


def encode_frame(
    frame_number: int,
    bodies: Sequence[RigidBodySample],
    single_markers: Sequence[Sequence[float]] | np.ndarray,
    timestamp_s: float,
) -> bytes:
    """A NAT_FRAMEOFDATA packet, NatNet 3.1."""
    out = bytearray(struct.pack("<I", frame_number))
    out += struct.pack("<I", 0)  # marker sets
    out += struct.pack("<I", len(single_markers))  # other (unlabeled) markers
    for m in single_markers:
        out += struct.pack("<3f", *m)
    out += struct.pack("<I", len(bodies))
    for body in bodies:
        out += struct.pack(
            "<I3f4ffH",
            body.body_id,
            *body.position,
            *body.quaternion_xyzw,
            0.0,
            TRACKING_VALID_FLAG,
        )
    out += struct.pack("<I", 0)  # skeletons
    labeled = [
        ((body.body_id << 16) | (k + 1), m, 0)
        for body in bodies
        for k, m in enumerate(body.markers)
    ]
    labeled += [(k + 1, m, UNLABELED_FLAG) for k, m in enumerate(single_markers)]
    out += struct.pack("<I", len(labeled))
    for marker_id, m, flags in labeled:
        out += struct.pack("<I3ffHf", marker_id, *m, MARKER_SIZE_M, flags, 0.0)
    out += struct.pack("<II", 0, 0)  # force plates, devices
    stamp = int(timestamp_s * 1e9)
    out += struct.pack("<IIdQQQH", 0, 0, timestamp_s, stamp, stamp, stamp, 0)
    return _packet(NAT_FRAMEOFDATA, bytes(out))


MULTICAST_TTL = 1
"""Hops a multicast frame may take (one subnet, as Motive's stream)."""


def parse_multicast(text: str) -> tuple[str, int]:
    """(group, data port) of ``GROUP:PORT``; ValueError saying what is wrong."""
    group, _, port = text.rpartition(":")
    try:
        first = int(socket.inet_aton(group)[0]) if group.count(".") == 3 else -1
    except OSError:
        first = -1
    if not 224 <= first <= 239:
        raise ValueError(
            f"{group or text!r} is not an IPv4 multicast group (224.0.0.0-239.255.255.255)"
        )
    if not port.isdigit() or not 1 <= int(port) <= 65535:
        raise ValueError(f"data port {port!r} must be an integer in 1..65535")
    return group, int(port)


class NatNetServer:
    """A NatNet server on a UDP socket (non-blocking; the owner's loop drives it).

    Args:
        address: the address to bind (127.0.0.1: local only); multicast leaves on it too.
        port: the command port; 0 picks a free one (see ``port``).
        multicast: (group, data port) to stream to by multicast instead of unicast.
    """

    def __init__(
        self, address: str = "127.0.0.1", port: int = 0, multicast: tuple[str, int] | None = None
    ):
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
        self._socket.bind((address, port))
        self._socket.setblocking(False)
        self.multicast = multicast
        if multicast is not None:
            self._socket.setsockopt(
                socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton(address)
            )
            self._socket.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, MULTICAST_TTL)
            self._socket.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
        self._clients: dict[tuple[str, int], float] = {}
        self.frames_sent = 0

    @property
    def port(self) -> int:
        return self._socket.getsockname()[1]

    def fileno(self) -> int:
        return self._socket.fileno()

    def serve_requests(self, now_s: float | None = None) -> None:
        """Answer every request waiting on the socket."""
        now_s = time.monotonic() if now_s is None else now_s
        while True:
            try:
                data, sender = self._socket.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                return
            except ConnectionError:  # an ICMP "port unreachable" from a client gone away
                continue
            if len(data) < 4:
                continue
            (message_id,) = struct.unpack_from("<H", data)
            if message_id == NAT_CONNECT:
                self._send(encode_server_info(), sender)
            if message_id in (NAT_CONNECT, NAT_KEEPALIVE, NAT_REQUEST_MODELDEF):
                self._clients[sender] = now_s

    def has_clients(self, now_s: float | None = None) -> bool:
        """Whether frames have anyone to go to: multicast always (whoever joined the group),
        unicast while a client was heard from within CLIENT_TIMEOUT_S."""
        if self.multicast is not None:
            return True
        now_s = time.monotonic() if now_s is None else now_s
        return any(now_s - heard <= CLIENT_TIMEOUT_S for heard in self._clients.values())

    def broadcast(self, packet: bytes, now_s: float | None = None) -> None:
        """Send a frame to the multicast group, or to every client heard from recently."""
        if self.multicast is not None:
            self._send(packet, self.multicast)
            self.frames_sent += 1
            return
        now_s = time.monotonic() if now_s is None else now_s
        for client, heard in list(self._clients.items()):
            if now_s - heard > CLIENT_TIMEOUT_S:
                del self._clients[client]
                continue
            self._send(packet, client)
        self.frames_sent += 1

    def _send(self, packet: bytes, client) -> None:
        try:
            self._socket.sendto(packet, client)
        except (BlockingIOError, ConnectionError):
            pass  # a frame dropped, as on a busy network: the next one follows in 8 ms

    def close(self) -> None:
        self._socket.close()
