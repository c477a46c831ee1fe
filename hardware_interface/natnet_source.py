"""Live motion capture: a MarkerSource on OptiTrack NatNet (the PyPI ``natnet`` client).

``NatNetMarkerSource`` runs ``natnet.NatNetClient`` on its own threads (unicast, or multicast
when a group is given), and on every frame of data:

1. finds the head LU's rigid body (``HardwareParams.natnet_head_body_id``); a frame where it
   is missing or not tracked gives no estimate;
2. takes the single markers (labeled markers of no rigid body, model id 0; the frame's
   "other markers" when a server sends no labeled markers) and orders them head -> tail by
   walking nearest neighbours from the head LU's body; a frame with another number of them
   than ``natnet_bridge_markers`` (an occluded or stray marker) gives no estimate, since the
   spline estimate needs the two end markers;
3. keeps the object's rigid body (``natnet_object_body_id``) as a world pose [x, y, theta].

``poll()`` hands the newest bridge markers to the hardware interface (Motive coordinates, as
every MarkerSource) and never blocks; the interface's mocap watchdog turns a silent stream
into MOCAP_STALE. ``frame_rate_hz``, ``age_s()``, ``frames_received``, ``frames_dropped`` (gaps
in Motive's frame numbers) and ``frames_incomplete`` tell how the stream is doing.

Axes: Motive is y-up; world x = -X, y = Z (mocap.motive_to_world).
"""

from __future__ import annotations

import collections
import threading
import time
import urllib.parse
from collections.abc import Callable

import numpy as np

from twosr_drake.hardware_interface.mocap import (
    MarkerSource,
    even_arc_fractions,
    motive_pose_to_world,
)
from twosr_drake.params import HardwareParams

NATNET_COMMAND_PORT = 1510
"""Motive's default command port (the client's requests, and unicast data)."""

NATNET_DATA_PORT = 1511
"""Motive's default multicast data port."""

FRAME_RATE_WINDOW = 240
"""Frames the rate estimate averages over (2 s of Motive's default 120 Hz)."""


def parse_natnet_url(url: str) -> tuple[str, int, str | None]:
    """(server, command port, multicast group or None) of ``natnet://SERVER[:PORT][?multicast=GROUP]``
    (``natnet_url_options`` reads the other options)."""
    parsed = urllib.parse.urlparse(url)
    if parsed.scheme != "natnet" or not parsed.hostname:
        raise ValueError(f"motion capture must be natnet://SERVER[:PORT], got {url!r}")
    try:
        port = parsed.port or NATNET_COMMAND_PORT
    except ValueError as e:
        raise ValueError(f"bad port in {url!r}: {e}") from None
    query = urllib.parse.parse_qs(parsed.query)
    unknown = set(query) - set(URL_OPTIONS)
    if unknown:
        raise ValueError(
            f"unknown option(s) {sorted(unknown)} in {url!r}; known: {', '.join(URL_OPTIONS)}"
        )
    multicast = query.get("multicast", [None])[0]
    return parsed.hostname, port, multicast


URL_OPTIONS = ("multicast", "data_port", "local")
"""Query options of a natnet:// URL: the multicast group, its data port (default
NATNET_DATA_PORT) and this machine's address on the capture network (default 127.0.0.1)."""


def natnet_url_options(url: str) -> dict:
    """``data_port`` (int) and ``local_address`` of a natnet:// URL, where given."""
    query = urllib.parse.parse_qs(urllib.parse.urlparse(url).query)
    options: dict[str, int | str] = {}
    if "data_port" in query:
        text = query["data_port"][0]
        if not text.isdigit() or not 1 <= int(text) <= 65535:
            raise ValueError(f"data_port {text!r} in {url!r} must be an integer in 1..65535")
        options["data_port"] = int(text)
    if "local" in query:
        options["local_address"] = query["local"][0]
    return options


def order_chain(points: np.ndarray, start: np.ndarray) -> np.ndarray:
    """Indices of points (n, k) walking nearest neighbours from a start point."""
    remaining = list(range(len(points)))
    order, here = [], np.asarray(start, dtype=float)
    while remaining:
        distances = [np.linalg.norm(points[i] - here) for i in remaining]
        nearest = remaining.pop(int(np.argmin(distances)))
        order.append(nearest)
        here = points[nearest]
    return np.array(order, dtype=int)


class NatNetMarkerSource(MarkerSource):
    """Bridge markers and the object's pose from a NatNet server (Motive, or the emulator).

    Args:
        server: the NatNet server's address.
        command_port: its command port (unicast data arrives on the client's command socket).
        hardware: marker layout and body ids.
        local_address: this machine's address on the capture network.
        multicast_group: receive data by multicast on this group (Motive's default
            239.255.42.99) instead of unicast.
        data_port: the multicast data port.
        clock: monotonic clock the age and rate are measured on.
    """

    def __init__(
        self,
        server: str,
        command_port: int = NATNET_COMMAND_PORT,
        *,
        hardware: HardwareParams | None = None,
        local_address: str = "127.0.0.1",
        multicast_group: str | None = None,
        data_port: int = NATNET_DATA_PORT,
        clock: Callable[[], float] = time.monotonic,
    ):
        import natnet

        self._hw = hardware if hardware is not None else HardwareParams()
        self._clock = clock
        self._client = natnet.NatNetClient(
            server_ip_address=server,
            local_ip_address=local_address,
            multicast_address=multicast_group or "239.255.42.99",
            command_port=command_port,
            data_port=data_port,
            use_multicast=multicast_group is not None,
        )
        self._lock = threading.Lock()
        self._markers: np.ndarray | None = None
        self._markers_received_s: float | None = None
        self._polled_received_s: float | None = None
        self._object: np.ndarray | None = None
        self._arrivals: collections.deque[float] = collections.deque(maxlen=FRAME_RATE_WINDOW)
        self._last_frame_number: int | None = None
        self.frames_received = 0
        self.frames_dropped = 0
        self.frames_incomplete = 0

    @classmethod
    def from_url(
        cls, url: str, hardware: HardwareParams | None = None, **kwargs
    ) -> NatNetMarkerSource:
        """A source for ``natnet://SERVER[:PORT][?multicast=GROUP[&data_port=N]][&local=ADDR]``."""
        server, port, group = parse_natnet_url(url)
        return cls(
            server,
            port,
            hardware=hardware,
            multicast_group=group,
            **{**natnet_url_options(url), **kwargs},
        )

    def start(self, timeout_s: float = 5.0) -> NatNetMarkerSource:
        """Connect (TimeoutError if the server does not answer) and start receiving."""
        self._client.on_data_frame_received_event.handlers.append(self._on_frame)
        self._client.connect(timeout=timeout_s)
        self._client.run_async()
        return self

    def close(self) -> None:
        self._client.shutdown()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.close()

    # The client's receive thread calls this for every frame.
    def _on_frame(self, frame) -> None:
        now = self._clock()
        markers, pose = self._extract(frame)
        with self._lock:
            number = frame.prefix.frame_number
            if self._last_frame_number is not None and number > self._last_frame_number + 1:
                self.frames_dropped += number - self._last_frame_number - 1
            self._last_frame_number = number
            self.frames_received += 1
            self._arrivals.append(now)
            if markers is None:
                self.frames_incomplete += 1
            else:
                self._markers, self._markers_received_s = markers, now
            if pose is not None:
                self._object = pose

    def _extract(self, frame) -> tuple[np.ndarray | None, np.ndarray | None]:
        bodies = {body.id_num: body for body in frame.rigid_bodies or ()}
        pose = None
        obj = bodies.get(self._hw.natnet_object_body_id)
        if obj is not None and obj.tracking_valid is not False:
            pose = motive_pose_to_world(obj.pos, obj.rot)
        head = bodies.get(self._hw.natnet_head_body_id)
        if head is None or head.tracking_valid is False:
            return None, pose
        labeled = [m.pos for m in frame.labeled_markers or () if m.model_id == 0]
        singles = np.array(
            labeled if labeled else list(frame.unlabeled_marker_pos or ()), dtype=float
        )
        if len(singles) != self._hw.natnet_bridge_markers:
            return None, pose
        # Order on the floor (X, Z): the markers' heights do not tell head from tail.
        order = order_chain(singles[:, [0, 2]], np.asarray(head.pos, dtype=float)[[0, 2]])
        return singles[order], pose

    def poll(self) -> np.ndarray | None:
        with self._lock:
            markers, self._markers = self._markers, None
            self._polled_received_s = self._markers_received_s if markers is not None else None
        return markers

    def frame_received_s(self) -> float | None:
        with self._lock:
            return self._polled_received_s

    def marker_arc_fractions(self) -> np.ndarray:
        return even_arc_fractions(self._hw.natnet_bridge_markers)

    def object_pose(self) -> np.ndarray | None:
        with self._lock:
            return None if self._object is None else self._object.copy()

    @property
    def frame_rate_hz(self) -> float:
        """Frames per second over the last FRAME_RATE_WINDOW frames (0 before two arrived)."""
        with self._lock:
            if len(self._arrivals) < 2 or self._arrivals[-1] <= self._arrivals[0]:
                return 0.0
            return (len(self._arrivals) - 1) / (self._arrivals[-1] - self._arrivals[0])

    def age_s(self) -> float:
        """Seconds since the last frame arrived (inf before the first)."""
        with self._lock:
            return self._clock() - self._arrivals[-1] if self._arrivals else float("inf")
