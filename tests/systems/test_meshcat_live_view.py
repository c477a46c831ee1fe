"""The live view (``--meshcat``): the scene it sets up in a headless Meshcat, read back from
the scene tree Meshcat would send a browser, and the CLI flags."""

import base64
import math
import re

import msgpack
import numpy as np
import pytest
from pydrake.geometry import Box, Meshcat, MeshcatParams
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from twosr_drake.cli import EXIT_BAD_INPUT, GOAL_NOT_REACHED_EXIT, main
from twosr_drake.diagrams.simulation import SimulationLog
from twosr_drake.geometry import robot_geometry
from twosr_drake.meshcat_scene import (
    LU_PATHS,
    OBJECT_PATH,
    PLAN_PATH,
    ROOT,
    link_path,
    wheel_paths,
    wheel_poses_in_lu,
)
from twosr_drake.params import AnimationParams, RobotParams
from twosr_drake.scenario import Goal, Manipulandum, Obstacle, Scenario
from twosr_drake.scenario_view import view_of
from twosr_drake.systems.meshcat_live_view import MeshcatLiveView, top_down_camera_position


def _meshcat() -> Meshcat:
    params = MeshcatParams()
    params.host = "127.0.0.1"
    return Meshcat(params)


def _scene(meshcat: Meshcat) -> dict:
    """The scene tree Meshcat holds for a new browser: (type, path[, property]) -> the last
    command of that key (set_object, set_transform with its column-major matrix, set_property)."""
    scene = {}
    for data in re.findall(
        r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", meshcat.StaticHtml()
    ):
        message = msgpack.unpackb(base64.b64decode(data))
        key = (message["type"], message.get("path"), message.get("property"))
        scene[key] = message
    return scene


def _planar_pose(scene: dict, path: str) -> tuple[float, float, float]:
    matrix = np.array(scene[("set_transform", path, None)]["matrix"]).reshape(4, 4).T
    return matrix[0, 3], matrix[1, 3], math.atan2(matrix[1, 0], matrix[0, 0])


def _scenario(links=3):
    scenario = Scenario(
        obstacles=[Obstacle(vertices=[[0.2, 0.2], [0.35, 0.2], [0.35, 0.3], [0.2, 0.3]])],
        manipulandum=Manipulandum(
            outline=[[0, 0], [0.05, 0], [0.025, 0.04]], pose=[-0.3, 0.3, 0.2]
        ),
        goal=Goal(configuration=[0.1, 0.1, 0.2, 5.0, -5.0]),
    )
    scenario.params.animation.links_per_segment = links
    return scenario


def test_wheel_cylinders_stand_on_the_footprints_wheel_rectangles():
    robot, view = RobotParams(), AnimationParams()
    q = np.array([0.1, -0.2, 0.7, 12.0, -9.0])
    geometry = robot_geometry(q, robot)
    lu_of_wheel = [geometry.lu_poses[0]] * 2 + [geometry.lu_poses[1]] * 2
    for k, (pose, lu) in enumerate(zip(wheel_poses_in_lu(robot, view), lu_of_wheel)):
        c, s = math.cos(lu.theta), math.sin(lu.theta)
        rotation = np.array([[c, -s], [s, c]])
        centre = lu.center + rotation @ pose.translation()[:2]
        np.testing.assert_allclose(centre, geometry.wheel_positions[k], atol=1e-12)
        # On the floor: the cylinder's bottom at z = 0 in the world (the LU frame sits at
        # half the body height).
        assert pose.translation()[2] + view.body_height_m / 2 == pytest.approx(robot.wheel_radius_m)
        # Seen from above a cylinder with a horizontal axle is a rectangle: 2 r_w along the
        # drive direction (across the axle), the wheel's thickness along the axle.
        axle = rotation @ pose.rotation().matrix()[:2, 2]
        assert pose.rotation().matrix()[2, 2] == pytest.approx(0.0, abs=1e-12)
        drive = np.array([-axle[1], axle[0]])
        corners = np.array(
            [
                centre + a * robot.wheel_radius_m * drive + b * robot.wheel_thickness_m / 2 * axle
                for a in (-1, 1)
                for b in (-1, 1)
            ]
        )
        expected = geometry.wheel_corners[k]
        for corner in corners:
            assert np.min(np.linalg.norm(expected - corner, axis=1)) < 1e-12


def test_live_view_draws_the_scene_and_follows_its_inputs():
    scenario = _scenario()
    q = np.array([-0.1, 0.05, 0.4, 8.0, -3.0])
    waypoints = np.array([[0.0, 0.0, 0.0, 0.0, 0.0], [0.05, 0.1, 0.3, 4.0, -2.0], list(q)])
    meshcat = _meshcat()
    meshcat.SetObject(f"{ROOT}/stale", Box(0.1, 0.1, 0.1))
    builder = DiagramBuilder()
    view = builder.AddSystem(
        MeshcatLiveView(meshcat, view_of(scenario), waypoints=waypoints, moving_object=True)
    )
    for port, value in (
        ("configuration", q),
        ("stiffness", [1.0, 0.0]),
        ("object_pose", [0.2, -0.1, 0.5]),
    ):
        source = builder.AddSystem(ConstantVectorSource(np.asarray(value, dtype=float)))
        builder.Connect(source.get_output_port(), view.GetInputPort(port))
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(0.25)
    for path in [
        *LU_PATHS,
        *wheel_paths(),
        f"{ROOT}/obstacles/0",
        f"{ROOT}/goal",
        f"{ROOT}/workspace",
        OBJECT_PATH,
        f"{PLAN_PATH}/waypoints",
        link_path(1, 0),
        link_path(2, 2),
    ]:
        assert meshcat.HasPath(path), path
    assert not meshcat.HasPath(f"{ROOT}/stale")  # the scene replaces what was drawn before
    scene = _scene(meshcat)
    geometry = robot_geometry(q, scenario.params.robot)
    for path, lu in zip(LU_PATHS, geometry.lu_poses):
        x, y, yaw = _planar_pose(scene, path)
        assert (x, y) == pytest.approx(tuple(lu.center), abs=1e-12)
        assert math.remainder(yaw - lu.theta, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    assert _planar_pose(scene, OBJECT_PATH) == pytest.approx((0.2, -0.1, 0.5), abs=1e-12)
    # Segment 1 is flexible: its soft boxes show; segment 2 is rigid.
    for segment, shown in ((1, "soft"), (2, "rigid")):
        for i in range(3):
            for coloring in ("rigid", "soft"):
                key = ("set_property", f"{link_path(segment, i)}/{coloring}", "visible")
                assert scene[key]["value"] == (coloring == shown)


def test_the_camera_takes_in_the_workspace():
    scenario = _scenario()
    ws, margin = scenario.workspace, scenario.params.animation.view_margin_m
    x, y, z = top_down_camera_position(view_of(scenario))
    assert (x, y) == pytest.approx(((ws.x_min + ws.x_max) / 2, (ws.y_min + ws.y_max) / 2))
    half_fov = math.radians(Meshcat.PerspectiveCamera().fov) / 2
    for half_extent in ((ws.x_max - ws.x_min) / 2 + margin, (ws.y_max - ws.y_min) / 2 + margin):
        assert z * math.tan(half_fov) >= half_extent - 1e-12


def test_simulate_meshcat_prints_the_url_and_paces_the_run(tmp_path, repo_root, capsys):
    out = tmp_path / "report"
    assert (
        main(
            [
                "simulate",
                str(repo_root / "scenarios" / "open_floor.yaml"),
                "--duration",
                "1",
                "--meshcat",
                "--out",
                str(out),
            ]
        )
        == GOAL_NOT_REACHED_EXIT
    )
    assert re.search(r"live view: open http://127\.0\.0\.1:\d+", capsys.readouterr().out)
    log = SimulationLog.load(out / "log.npz")
    # Real time by default with --meshcat: a simulated second takes a second of wall time
    # (Drake's pacing clock starts at Initialize, which draws the scene, a little before
    # wall_time_s does; unpaced, this second takes a fifth of that).
    assert log.wall_time_s >= 0.8 * log.simulated_s
    # Every run writes run.mcap beside log.npz, over the same time, listed in the summary.
    from mcap.reader import make_reader

    with open(out / "run.mcap", "rb") as f:
        stats = make_reader(f).get_summary().statistics
    assert (stats.message_start_time, stats.message_end_time) == (
        round(log.time[0] * 1e9),
        round(log.time[-1] * 1e9),
    )
    assert "(run.mcap)" in (out / "summary.md").read_text()


@pytest.mark.parametrize("rate", ["-1", "nan", "inf"])
def test_a_bad_realtime_rate_is_bad_input(tmp_path, repo_root, rate, capsys):
    assert (
        main(
            [
                "simulate",
                "open_floor",
                "--duration",
                "0.5",
                "--realtime",
                rate,
                "--out",
                str(tmp_path / "r"),
            ]
        )
        == EXIT_BAD_INPUT
    )
    assert "--realtime" in capsys.readouterr().err


def test_on_the_robot_the_live_view_shows_the_fsms_belief_and_the_log_the_latched_fault():
    from twosr_drake.diagrams.simulation import LIVE_VIEW, make_simulation_diagram, run_simulation
    from twosr_drake.diagrams.station import MakeRobotStation
    from twosr_drake.hardware_interface.link import FakeLU, LULink, loopback_pair
    from twosr_drake.hardware_interface.mocap import ReplayMarkerSource
    from twosr_drake.hardware_interface.protocol import make_framing

    scenario = Scenario(name="bench", goal=Goal(configuration=[0.2, 0.0, 0.0, 0.0, 0.0]))
    host, robot_port = loopback_pair()
    framing = make_framing(scenario.params.hardware.framing)
    FakeLU(robot_port, framing, temperatures_degC=(25.0, 25.0))
    link = LULink(
        host,
        make_framing(scenario.params.hardware.framing),
        wheel_speed_clip_rad_s=scenario.params.robot.wheel_speed_clip_rad_s,
    )
    # No motion-capture frame ever arrives: the interface latches MOCAP_STALE.
    station = MakeRobotStation(
        scenario, hardware=True, link=link, marker_source=ReplayMarkerSource([])
    )
    meshcat = _meshcat()
    diagram = make_simulation_diagram(scenario, station=station, meshcat=meshcat)
    view, fsm = diagram.GetSubsystemByName(LIVE_VIEW), diagram.GetSubsystemByName("stiffness_fsm")
    source = diagram.connection_map()[(view, view.GetInputPort("stiffness").get_index())]
    assert source == (fsm, fsm.GetOutputPort("believed_stiffness").get_index())
    timeout_s = scenario.params.hardware.mocap_timeout_s
    log = run_simulation(diagram, scenario, duration_s=timeout_s + 0.3)
    assert all(meshcat.HasPath(path) for path in (*LU_PATHS, *wheel_paths()))
    from twosr_drake.hardware_interface.safety import HardwareFault

    codes = log.hardware_fault[:, 0]
    assert codes[0] == HardwareFault.NONE and codes[-1] == HardwareFault.MOCAP_STALE
