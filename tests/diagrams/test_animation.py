"""The browser animation: link poses on the exact arcs, resampling, and the recorded HTML."""

import base64
import math
import re
import struct

import numpy as np
import pytest
from pydrake.geometry import Meshcat
from shapely.geometry import Polygon

from twosr_drake.cli import GOAL_NOT_REACHED_EXIT, main
from twosr_drake.diagrams.animation import (
    LU_PATHS,
    extruded_polygon_mesh,
    keyframe_mask,
    link_path,
    link_poses,
    resample,
    write_animation,
)
from twosr_drake.diagrams.simulation import SimulationLog
from twosr_drake.errors import ConfigError
from twosr_drake.geometry import segment_point
from twosr_drake.params import Params, RobotParams

ALLOWED_URLS = {
    # The WebXR controller-profile CDN: referenced by meshcat's VR code, never loaded here.
    "https://cdn.jsdelivr.net/npm/@webxr-input-profiles/assets@1.0/dist/profiles",
    # Namespace and documentation links in the page's text, not resources.
    "http://www.w3.org/1999/xhtml",
    "https://beej.us/blog/data/javascript-gamepad/",
    "https://developer.mozilla.org/en-US/docs/Web/Security/Secure_Contexts",
    "https://immersiveweb.dev/",
}


def _synthetic_log(duration_s=2.0, sample_s=0.05, flip_s=1.0):
    """A robot that drives, turns and bends throughout; segment 1 turns flexible at flip_s."""
    t = np.arange(round(duration_s / sample_s) + 1) * sample_s
    q = np.column_stack([0.02 * t, 0.01 * np.sin(t), 0.3 * t, 5.0 * t, -4.0 * t])
    stiffness = np.column_stack([(t >= flip_s - 1e-9).astype(float), np.zeros_like(t)])
    return SimulationLog(
        time=t,
        signals={"configuration": q, "stiffness": stiffness},
        termination="time_budget",
        wall_time_s=0.0,
        scenario_name="synthetic",
    )


def test_link_centres_lie_on_the_arc_and_follow_its_tangent():
    robot, links = RobotParams(), 7
    q = np.array([0.1, -0.2, 0.7, 12.0, -9.0])
    body, t_b = q[:2], np.array([math.cos(q[2]), math.sin(q[2])])
    n_b = np.array([-t_b[1], t_b[0]])
    spacing = robot.segment_length_m / links
    for segment, sigma in ((1, -1.0), (2, 1.0)):
        kappa = q[2 + segment]
        radius = 1.0 / kappa
        # Both arcs leave {B} tangent to x_B, so each lies on the circle through {B} centred
        # 1/kappa along the body normal.
        centre = body + radius * n_b
        poses = link_poses(q, segment, robot, links)
        assert poses.shape == (links, 3)
        for i, (x, y, yaw) in enumerate(poses):
            p = np.array([x, y])
            assert np.linalg.norm(p - centre) == pytest.approx(abs(radius), abs=1e-12)
            # Arc length from {B} to the link centre: the middle of link i.
            swept = math.acos(np.clip(np.dot(body - centre, p - centre) / radius**2, -1, 1))
            assert swept * abs(radius) == pytest.approx((i + 0.5) * spacing, abs=1e-12)
            assert np.sign(np.dot(p - body, t_b)) == sigma
            # The link's x axis is tangent to the circle there (a box is symmetric under pi).
            assert abs(np.dot([math.cos(yaw), math.sin(yaw)], p - centre)) < 1e-12


def test_straight_links_lie_on_the_body_axis():
    robot = RobotParams()
    q = np.array([0.3, 0.1, -0.4, 0.0, 0.0])
    t_b = np.array([math.cos(q[2]), math.sin(q[2])])
    poses = link_poses(q, 1, robot, 5)
    expected = q[:2] - np.outer((np.arange(5) + 0.5) * robot.segment_length_m / 5, t_b)
    np.testing.assert_allclose(poses[:, :2], expected, atol=1e-15)
    np.testing.assert_allclose(poses[:, 2], q[2])


def test_resample_interpolates_pose_and_holds_stiffness():
    # The flip at 0.45 s lies between frames 3 (0.43 s) and 4: frame 3 must not look ahead.
    log = _synthetic_log(duration_s=1.0, flip_s=0.45)
    frames = resample(log, 7.0)
    assert len(frames.time) == 8  # frames at 0, 1/7, ..., 7/7 s
    np.testing.assert_allclose(frames.configuration[:, 0], 0.02 * np.arange(8) / 7.0, atol=1e-15)
    np.testing.assert_array_equal(frames.stiffness[:, 0], [0, 0, 0, 0, 1, 1, 1, 1])


def test_still_stretches_are_dropped_and_replayed_by_interpolation():
    k = np.arange(30, dtype=float)
    x = np.where(k <= 24, np.minimum(k, 10.0), 10.0 + (k - 24.0))
    q = np.column_stack([x * 0.01, np.zeros((30, 4))])
    keep = keyframe_mask(q, 1e-6)
    assert not keep[11:24].any() and keep[:11].all() and keep[24:].all()
    replayed = np.interp(k, k[keep], q[keep, 0])
    np.testing.assert_allclose(replayed, q[:, 0], atol=1e-15)


def test_extruded_mesh_stays_inside_a_non_convex_polygon(drawn_scenario):
    polygon = Polygon(drawn_scenario.obstacles[0].vertices)
    height = 0.02
    mesh = extruded_polygon_mesh(polygon, height)
    # Two caps and the walls; a triangulation that filled the notch would be larger.
    assert mesh.total_area() == pytest.approx(2 * polygon.area + polygon.length * height, rel=1e-12)


def _mp_str(text: str) -> bytes:
    """msgpack encoding of a short string (fixstr or str8)."""
    data = text.encode()
    return (bytes([0xA0 | len(data)]) if len(data) < 32 else bytes([0xD9, len(data)])) + data


def _mp_uint(value: int) -> bytes:
    return bytes([value]) if value < 128 else b"\xcc" + bytes([value])


def _animation_blob(html: str) -> bytes:
    """The msgpack set_animation command that StaticHtml embeds as a base64 data URL."""
    for data in re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html):
        blob = base64.b64decode(data)
        if _mp_str("set_animation") in blob[:32]:
            return blob
    raise AssertionError("the HTML holds no recorded animation")


def _recorded_pose(blob: bytes, path: str, frame: int) -> tuple[float, float, float]:
    """x, y (m) and yaw (rad) recorded for path at frame."""
    start = blob.index(_mp_str(path))
    end = blob.find(b"/twosr", start + len(path) + 1)
    track = blob[start : end if end > 0 else len(blob)]
    key = b"\x82\xa4time" + _mp_uint(frame) + b"\xa5value"
    position = re.search(
        re.escape(_mp_str(".position"))
        + b".*?"
        + re.escape(key + b"\x93")
        + b"\xcb(.{8})\xcb(.{8})\xcb(.{8})",
        track,
        re.DOTALL,
    )
    quaternion = re.search(
        re.escape(_mp_str(".quaternion")) + b".*?" + re.escape(key + b"\x94") + b"\xcb(.{8})" * 4,
        track,
        re.DOTALL,
    )
    x, y = (struct.unpack(">d", g)[0] for g in position.groups()[:2])
    qx, qy, qz, qw = (struct.unpack(">d", g)[0] for g in quaternion.groups())
    return x, y, 2.0 * math.atan2(qz, qw)


def test_write_animation_records_every_frame_offline(tmp_path, drawn_scenario):
    # At 11 Hz, 15 / 11 s floors to frame 14 in MeshcatAnimation: frame 15 checks the offset.
    log, scenario, fps, links = _synthetic_log(), drawn_scenario, 11.0, 4
    scenario.params.animation.links_per_segment = links
    path = write_animation(
        log, scenario, tmp_path / "run" / "animation.html", meshcat=Meshcat(), frames_per_second=fps
    )
    html = path.read_text()
    assert not re.search(r"<script[^>]*\ssrc\s*=", html)
    assert set(re.findall(r"https?://[^\s\"'<>)]+", html)) <= ALLOWED_URLS
    blob = _animation_blob(html)
    for segment in (1, 2):
        for i in range(links):
            assert _mp_str(link_path(segment, i)) in blob
    frames = math.floor(2.0 * fps) + 1  # the robot never stands still: every frame is a key
    animated = len(LU_PATHS) + 2 * links
    # Each link's rigid and soft boxes get their visibility at frame 0; segment 1's flip once more.
    visibility = 2 * links * 2 + 2 * links * 1
    assert blob.count(b"\x82\xa4time") == animated * 2 * frames + visibility
    k = 15
    q_k = np.array([np.interp(k / fps, log.time, column) for column in log.configuration.T])
    s = (2 + 0.5) * scenario.params.robot.segment_length_m / links
    expected = segment_point(q_k, 2, s, scenario.params.robot)
    x, y, yaw = _recorded_pose(blob, link_path(2, 2), k)
    assert (x, y) == pytest.approx(tuple(expected), abs=1e-12)
    assert yaw == pytest.approx(q_k[2] + q_k[4] * s, abs=1e-9)


def test_lines_below_the_box_tops_are_rejected():
    params = Params()
    params.animation.line_lift_m = params.animation.obstacle_height_m / 2
    with pytest.raises(ConfigError, match="animation.line_lift_m"):
        params.validate()


def test_simulate_animate_writes_and_lists_the_animation(tmp_path, repo_root, capsys):
    out = tmp_path / "report"
    # One simulated second does not reach the goal: the report and the animation are still
    # written, and the exit status says the goal was missed.
    assert (
        main(
            [
                "simulate",
                str(repo_root / "scenarios" / "open_floor.yaml"),
                "--duration",
                "1",
                "--animate",
                "--out",
                str(out),
            ]
        )
        == GOAL_NOT_REACHED_EXIT
    )
    assert str(out / "animation.html") in capsys.readouterr().out
    assert _animation_blob((out / "animation.html").read_text())


def test_a_logged_object_pose_moves_the_object_in_the_animation(tmp_path, drawn_scenario):
    from twosr_drake.diagrams.animation import OBJECT_PATH

    log, scenario, fps = _synthetic_log(), drawn_scenario, 10.0
    scenario.params.animation.links_per_segment = 2
    t = log.time
    log.signals["object_pose"] = np.column_stack([-0.3 + 0.05 * t, 0.3 + 0.0 * t, 0.2 + 0.4 * t])
    path = write_animation(
        log, scenario, tmp_path / "animation.html", meshcat=Meshcat(), frames_per_second=fps
    )
    blob = _animation_blob(path.read_text())
    for k in (0, 12):
        x, y, yaw = _recorded_pose(blob, OBJECT_PATH, k)
        assert (x, y) == pytest.approx((-0.3 + 0.05 * k / fps, 0.3), abs=1e-12)
        assert yaw == pytest.approx(0.2 + 0.4 * k / fps, abs=1e-9)


def test_the_page_fits_the_workspace_into_its_window_and_draws_the_wheels(tmp_path, drawn_scenario):
    import json

    import msgpack

    from twosr_drake.meshcat_scene import wheel_paths

    scenario = drawn_scenario
    scenario.params.animation.links_per_segment = 2
    html = write_animation(
        _synthetic_log(), scenario, tmp_path / "animation.html", meshcat=Meshcat()
    ).read_text()
    ws, margin = scenario.workspace, scenario.params.animation.view_margin_m
    box = json.loads(re.search(r"const box = (\{[^}]*\});", html).group(1))
    assert box == pytest.approx(
        {
            "xmin": ws.x_min - margin,
            "xmax": ws.x_max + margin,
            "ymin": ws.y_min - margin,
            "ymax": ws.y_max + margin,
        }
    )
    # The fit runs after the page's viewer exists, and again on every resize of the pane.
    assert html.index("var viewer") < html.index("const box =")
    assert "viewer.set_3d_pane_size = function" in html
    drawn = set()
    for data in re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html):
        message = msgpack.unpackb(base64.b64decode(data))
        if message.get("type") == "set_object":
            drawn.add(message["path"])
    assert set(wheel_paths()) <= drawn
