"""NatNetMarkerSource on frames the emulator's encoder writes and the natnet package parses
(no sockets): marker ordering, incomplete frames, drops, the object pose, URLs."""

import numpy as np
import pytest
from natnet import DataFrame, Version
from natnet.packet_buffer import PacketBuffer

from twosr_drake.hardware_interface.mocap import (
    bridge_marker_points,
    estimate_configuration,
    world_to_motive,
    yaw_to_motive_quaternion,
)
from twosr_drake.hardware_interface.natnet_source import (
    NatNetMarkerSource,
    natnet_url_options,
    parse_natnet_url,
)
from twosr_drake.hardware_interface.natnet_stream import (
    PROTOCOL_VERSION,
    RigidBodySample,
    encode_frame,
)
from twosr_drake.params import Params

Q = np.array([0.12, -0.3, 2.2, 9.0, 6.0])


def _decoded(number, bodies, singles):
    packet = encode_frame(number, bodies, singles, 0.5)
    buffer = PacketBuffer(packet)
    assert (buffer.read_uint16(), buffer.read_uint16()) == (7, len(packet) - 4)
    frame = DataFrame.read_from_buffer(buffer, Version(*PROTOCOL_VERSION))
    assert buffer.pointer == len(packet)  # the parser read exactly what was written
    return frame


def _frame(number, params, *, shuffle_seed=0, drop_marker=False):
    from twosr_drake.geometry import lu_poses_and_ends

    _, headings, _, centers = lu_poses_and_ends(Q, params.robot)
    head = RigidBodySample(
        params.hardware.natnet_head_body_id,
        tuple(world_to_motive(centers[0])[0]),
        yaw_to_motive_quaternion(headings[0]),
        [(0.0, 0.0, 0.0)] * 3,
    )
    obj = RigidBodySample(
        params.hardware.natnet_object_body_id,
        tuple(world_to_motive(np.array([0.4, 0.2]))[0]),
        yaw_to_motive_quaternion(-2.0),
        [(1.0, 0.0, 1.0)] * 3,
    )
    singles = world_to_motive(
        bridge_marker_points(Q, params.hardware.natnet_bridge_markers, params.robot)
    )
    order = np.random.default_rng(shuffle_seed).permutation(len(singles))
    singles = singles[order][1:] if drop_marker else singles[order]
    return _decoded(number, [head, obj], [tuple(m) for m in singles])


def test_frames_give_head_to_tail_markers_once_and_the_object_pose():
    params = Params()
    source = NatNetMarkerSource("127.0.0.1", hardware=params.hardware)
    expected = world_to_motive(
        bridge_marker_points(Q, params.hardware.natnet_bridge_markers, params.robot)
    )
    for seed in range(5):  # whatever order the server lists the markers in
        source._on_frame(_frame(seed + 1, params, shuffle_seed=seed))
        np.testing.assert_allclose(source.poll(), expected, atol=1e-6)
        assert source.poll() is None  # no new frame, nothing returned
    q = estimate_configuration(expected, params.hardware)
    assert np.hypot(*(q[:2] - Q[:2])) < 1e-3
    np.testing.assert_allclose(source.object_pose(), [0.4, 0.2, -2.0], atol=1e-6)
    assert source.frames_received == 5 and source.frames_dropped == 0


def test_an_incomplete_frame_gives_no_markers_and_gaps_count_as_drops():
    params = Params()
    source = NatNetMarkerSource("127.0.0.1", hardware=params.hardware)
    source._on_frame(_frame(1, params))
    source.poll()
    source._on_frame(_frame(5, params, drop_marker=True))
    assert source.poll() is None
    assert source.frames_incomplete == 1 and source.frames_dropped == 3
    assert source.object_pose() is not None  # the object is still tracked


@pytest.mark.parametrize(
    "url, expected",
    [
        ("natnet://10.0.0.5", ("10.0.0.5", 1510, None)),
        ("natnet://127.0.0.1:40123", ("127.0.0.1", 40123, None)),
        ("natnet://10.0.0.5:1510?multicast=239.255.42.99", ("10.0.0.5", 1510, "239.255.42.99")),
    ],
)
def test_natnet_urls(url, expected):
    assert parse_natnet_url(url) == expected


def test_natnet_url_data_port_and_local_address():
    url = "natnet://10.0.0.5?multicast=239.255.42.99&data_port=1600&local=10.0.0.9"
    assert natnet_url_options(url) == {"data_port": 1600, "local_address": "10.0.0.9"}
    assert natnet_url_options("natnet://10.0.0.5") == {}
    with pytest.raises(ValueError, match="data_port"):
        natnet_url_options("natnet://10.0.0.5?multicast=239.255.42.99&data_port=x")


@pytest.mark.parametrize(
    "url", ["http://10.0.0.5", "natnet://", "natnet://h:notaport", "natnet://h?x=1"]
)
def test_bad_natnet_urls_are_rejected(url):
    with pytest.raises(ValueError):
        parse_natnet_url(url)
