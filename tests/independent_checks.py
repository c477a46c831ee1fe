"""Independent checks of plans and runs: shapely on the wheel-inclusive footprint.

Nothing here calls the planner's own clearance code (planning.execution): the footprint is
geometry.footprint_polygon (LU squares, wheels, bridge; itself tested against the
independent reference model in tests/twosr_drake/conftest.py), measured with shapely against
the scenario's un-inflated obstacles, its manipulandum and its walls.

    from independent_checks import assert_log_clear, assert_waypoints_clear

(tests/ is on sys.path: pytest puts the rootdir conftest's directory there.)
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.affinity import affine_transform
from shapely.geometry import Polygon, box

from twosr_drake.geometry import footprint_polygon, interpolate_configurations, wrap_angle

WAYPOINT_STEP_M = 0.004
"""Largest body-point travel between two poses checked along a rigid move."""

WHEELS_TURNING_RAD_S = 1e-9
"""A logged sample counts as moving when some wheel turns faster than this."""


def obstacles_of(scenario) -> list:
    """The scenario's static obstacles and its manipulandum (shapely polygons)."""
    out = list(scenario.obstacle_polygons())
    if scenario.manipulandum_polygon() is not None:
        out.append(scenario.manipulandum_polygon())
    return out


def object_outline(scenario, pose) -> Polygon:
    """The manipulandum's outline at a (logged) pose [x, y, theta], in the world frame."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    return affine_transform(Polygon(scenario.manipulandum.outline), [c, -s, s, c, pose[0], pose[1]])


def polygon_clearances(polygons, scenario, obstacles=None) -> np.ndarray:
    """Per polygon: its distance to the nearest of the obstacles (default obstacles_of) or a
    wall (m); 0 when it touches or crosses one or leaves the floor."""
    ws = scenario.workspace
    floor = box(ws.x_min, ws.y_min, ws.x_max, ws.y_max)
    obstacles = obstacles_of(scenario) if obstacles is None else obstacles
    union = shapely.union_all(obstacles) if obstacles else None
    out = []
    for fp in polygons:
        if not floor.contains(fp) or (union is not None and fp.intersects(union)):
            out.append(0.0)
            continue
        d = fp.distance(floor.exterior)
        out.append(min(d, fp.distance(union)) if union is not None else d)
    return np.array(out)


def clearances(configurations, scenario, obstacles=None) -> np.ndarray:
    """Per configuration: the wheel-inclusive footprint's clearance (polygon_clearances)."""
    return polygon_clearances(
        (
            footprint_polygon(np.asarray(q, dtype=float), scenario.params.robot)
            for q in np.atleast_2d(configurations)
        ),
        scenario,
        obstacles,
    )


def moving_samples(log) -> np.ndarray:
    """Mask of the logged samples at which some wheel turns."""
    return np.abs(log.wheel_velocities).max(axis=1) > WHEELS_TURNING_RAD_S


def assert_log_clear(log, scenario) -> float:
    """Every logged sample while the wheels turn keeps clearance > 0; returns the minimum (m)."""
    moving = moving_samples(log)
    assert moving.any(), f"{scenario.name}: the wheels never turn"
    clear = clearances(log.configuration[moving], scenario)
    worst = int(np.argmin(clear))
    assert clear[worst] > 0.0, (
        f"{scenario.name}: the footprint touches an obstacle or a wall at t = "
        f"{log.time[moving][worst]:.1f} s (q = {np.round(log.configuration[moving][worst], 4)}), "
        f"{np.count_nonzero(clear <= 0)} of {len(clear)} moving samples"
    )
    return float(clear.min())


def assert_task_log_clear(log, scenario) -> dict[str, float]:
    """The clearances of a grasp task's run (goal: {grasp: true}), from the log alone.

    At every logged sample while the wheels turn, the wheel-inclusive footprint keeps
    clearance > 0 to every static obstacle and wall, in every phase; and to the object at its
    logged pose in every moving sample before the final-contact phase (the traverse and the
    pre-grasp must not touch it: from the final contact on the bridge presses on it by
    design). The object itself, at every logged pose, keeps clearance > 0 to the static
    obstacles and walls (the push must not shove it into a box). Returns the minima (m):
    "obstacles" (robot), "object" (robot before contact) and "object_to_obstacles".
    """
    from twosr_drake.task import TaskPhase

    moving = moving_samples(log)
    assert moving.any(), f"{scenario.name}: the wheels never turn"
    static = list(scenario.obstacle_polygons())
    robot = clearances(log.configuration[moving], scenario, static)
    before = moving & (np.round(log.task_phase[:, 0]) < int(TaskPhase.FINAL_CONTACT))
    to_object = np.array(
        [
            footprint_polygon(q, scenario.params.robot).distance(object_outline(scenario, pose))
            for q, pose in zip(log.configuration[before], log.object_pose[before])
        ]
    )
    carried = polygon_clearances(
        (object_outline(scenario, pose) for pose in log.object_pose), scenario, static
    )
    for label, clear, times in (
        ("the robot to an obstacle or a wall", robot, log.time[moving]),
        ("the robot to the object before contact", to_object, log.time[before]),
        ("the object to an obstacle or a wall", carried, log.time),
    ):
        assert len(clear), f"{scenario.name}: no samples for {label}"
        worst = int(np.argmin(clear))
        assert clear[worst] > 0.0, (
            f"{scenario.name}: no clearance from {label} at t = {times[worst]:.1f} s"
        )
    return {
        "obstacles": float(robot.min()),
        "object": float(to_object.min()),
        "object_to_obstacles": float(carried.min()),
    }


def waypoint_clearance(waypoints, scenario, step_m: float = WAYPOINT_STEP_M) -> float:
    """Smallest clearance (m) of the footprint along the waypoints; 0 when one touches.

    A move between two waypoints of one shape is the rigid MPC's straight interpolation of
    the pose, checked so densely that no body point moves more than step_m between two checked
    poses (geometry.interpolate_configurations); a shape change is checked at both ends only
    (the bend itself follows the soft kinematics, which the closed-loop log check covers).
    """
    w = np.asarray(waypoints, dtype=float)
    robot = scenario.params.robot
    poses = [w[:1]]
    for a, b in zip(w[:-1], w[1:]):
        poses.append(
            interpolate_configurations([a, b], robot, step_m)[1:]
            if np.allclose(a[3:5], b[3:5])
            else b[None]
        )
    return float(clearances(np.vstack(poses), scenario).min())


def assert_waypoints_clear(waypoints, scenario, step_m: float = WAYPOINT_STEP_M) -> float:
    """The waypoints start at the scenario's start pose, end on its goal and keep clearance
    > 0 along every move (waypoint_clearance); returns that clearance (m)."""
    np.testing.assert_allclose(waypoints[0][:3], scenario.initial_configuration[:3])
    np.testing.assert_allclose(waypoints[-1], scenario.goal.configuration)
    clearance = waypoint_clearance(waypoints, scenario, step_m)
    assert clearance > 0.0, f"{scenario.name}: the waypoints touch an obstacle or a wall"
    return clearance


def assert_goal_reached(log, scenario) -> None:
    """The run ended on the scenario's goal within the controller's tolerances, rigid, in budget."""
    assert log.termination == "goal_reached", f"{scenario.name}: {log.termination}"
    if scenario.duration_s is not None:  # else the plan's expected duration set the budget
        assert log.time[-1] < scenario.duration_s
    q, goal = log.configuration[-1], np.asarray(scenario.goal.configuration)
    c = scenario.params.control
    assert np.hypot(*(q[:2] - goal[:2])) <= c.position_tolerance_m
    assert abs(wrap_angle(q[2] - goal[2])) <= c.angle_tolerance_rad
    assert np.all(np.abs(q[3:] - goal[3:]) <= c.dkappa_min_per_m)
    assert np.all(log.stiffness[-1] == 0)
