"""Transport math: the Bezier reference, the adjoint map against rigid-body motion, the limits,
and the object-frame MPC steering a simulated unicycle object onto the path."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twosr_drake.control.transport import (
    ReferencePath,
    TransportMpc,
    adjoint_robot_twist,
    bezier_path,
    limit_rigid_twist,
)
from twosr_drake.geometry import rot, wrap_angle
from twosr_drake.kinematics import StiffnessMode, wheel_map
from twosr_drake.params import ControlParams, RobotParams, TransportParams

CONTROL_POINTS = [[0.0, 0.0], [0.3, 0.0], [0.5, 0.1], [0.7, 0.1]]


def test_bezier_path_ends_on_its_control_points_and_heads_along_them():
    path = bezier_path(CONTROL_POINTS, 100)
    assert path.shape == (100, 3)
    assert path[0, :2] == pytest.approx(CONTROL_POINTS[0]) and path[-1, :2] == pytest.approx(
        CONTROL_POINTS[3]
    )
    # B'(0) = 3 (p1 - p0), B'(1) = 3 (p3 - p2), to within a one-sided difference's error
    assert path[0, 2] == pytest.approx(0.0, abs=0.01)
    assert path[-1, 2] == pytest.approx(math.atan2(0.0, 0.2), abs=0.02)
    assert np.abs(np.diff(path[:, 2])).max() < 0.1


def test_reference_path_projection_and_lookup():
    path = ReferencePath.from_points(bezier_path([[0, 0], [0.1, 0], [0.2, 0], [0.3, 0]], 50))
    s, d = path.project([0.1, 0.02])
    assert s == pytest.approx(0.1, abs=1e-9) and d == pytest.approx(0.02)
    assert path.at(0.25)[:2] == pytest.approx([0.25, 0.0])
    assert path.at(5.0)[:2] == pytest.approx([0.3, 0.0])  # clamped at the end


@pytest.mark.parametrize("seed", range(4))
def test_adjoint_map_is_the_velocity_of_a_rigidly_attached_robot(seed):
    """Move the object by its twist over a short time (exact planar exponential) with the robot
    rigidly attached; the robot's finite-difference body twist equals Ad v_o."""
    rng = np.random.default_rng(seed)
    obj = rng.uniform([-1, -1, -math.pi], [1, 1, math.pi])
    robot = rng.uniform([-1, -1, -math.pi], [1, 1, math.pi])
    v_o = rng.uniform(-0.1, 0.1, 3)
    dt = 1e-6

    def compose(a, b):
        return np.r_[a[:2] + rot(a[2]) @ b[:2], a[2] + b[2]]

    def inverse(a):
        return np.r_[-rot(-a[2]) @ a[:2], -a[2]]

    moved_obj = compose(obj, v_o * dt)  # body-frame twist applied for dt
    moved_robot = compose(moved_obj, compose(inverse(obj), robot))
    delta = compose(inverse(robot), moved_robot)
    finite = np.r_[delta[:2], wrap_angle(delta[2])] / dt
    assert adjoint_robot_twist(v_o, obj, robot) == pytest.approx(finite, abs=1e-6)


def test_limit_rigid_twist_keeps_direction_and_respects_the_limits():
    robot, control = RobotParams(), ControlParams()
    q = np.array([0.0, 0.0, 0.3, 8.0, -5.0])
    u = np.array([0.5, -0.2, 2.0])
    limited = limit_rigid_twist(u, q, robot, control)
    assert np.cross(limited, u) == pytest.approx(np.zeros(3), abs=1e-12)
    assert np.all(np.abs(limited) <= np.asarray(control.rigid_velocity_limits) + 1e-12)
    wheels = wheel_map(q, StiffnessMode.RIGID, robot)[:, :3] @ limited
    assert np.abs(wheels).max() <= robot.wheel_speed_limit_rad_s + 1e-9
    small = np.array([0.01, 0.0, 0.0])
    assert limit_rigid_twist(small, q, robot, control) == pytest.approx(small)


def test_mpc_at_zero_error_drives_at_the_reference_speed():
    params = TransportParams()
    path = ReferencePath.from_points(bezier_path([[0, 0], [0.2, 0], [0.4, 0], [0.6, 0]], 100))
    mpc = TransportMpc(params, 0.06)
    pose = np.array([0.1 - params.lookahead_m * 0, 0.0, 0.0])
    solution = mpc.solve(pose, path)
    assert solution.success
    assert solution.object_twist[0] == pytest.approx(0.06, abs=2e-3)
    assert abs(solution.object_twist[1]) < 1e-3


@pytest.mark.parametrize("offset_m, heading_error", [(0.02, 0.0), (-0.015, 0.1), (0.01, -0.2)])
def test_mpc_steers_a_unicycle_object_onto_a_curved_path(offset_m, heading_error):
    """The object as the MPC's own kinematics (twist in its heading frame), the MPC at 10 Hz:
    started off the path it comes onto it within a few mm (the 0.04 m look-ahead cuts the
    curve's corner by a few mm) and ends within 3 mm, having moved on along the path."""
    params = TransportParams()
    path = ReferencePath.from_points(bezier_path(CONTROL_POINTS, params.path_samples))
    mpc = TransportMpc(params, 0.06)
    start = path.at(0.0)
    pose = np.r_[
        start[:2] + offset_m * np.array([-math.sin(start[2]), math.cos(start[2])]),
        start[2] + heading_error,
    ]
    u_prev = np.zeros(3)
    errors = []
    for _ in range(80):  # 8 s at the 0.1 s control period
        solution = mpc.solve(pose, path, u_prev)
        u_prev = solution.inputs[0]
        v = solution.object_twist
        for _ in range(10):  # integrate 0.1 s in 10 ms steps
            pose = pose + 0.01 * np.r_[rot(pose[2]) @ v[:2], v[2]]
        errors.append(path.project(pose[:2])[1])
    assert errors[-1] < 0.003 and max(errors[10:]) < 0.008
    assert path.project(pose[:2])[0] > 0.4  # it went on along the path
