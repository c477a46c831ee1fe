"""Independent checks of a plan's waypoints, shared through the ``check_waypoints`` fixture.

The footprint is robot_geometry's (everything the robot covers on the floor), checked with
shapely against the un-inflated obstacles and the workspace box, at every waypoint and along
the straight interpolation between consecutive waypoints of one shape (the move the rigid MPC
makes between them), so densely that no point of the body moves more than STEP_M between two
checked poses. Nothing here calls the planner's own checks.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import box

from twosr_drake.geometry import robot_geometry

STEP_M = 0.004
BODY_RADIUS_M = 0.25  # larger than any point of the 2SR body from {B} (tip to tip 0.30 m)


def _dense(a, b):
    delta = np.asarray(b, dtype=float) - np.asarray(a, dtype=float)
    delta[2] = math.remainder(delta[2], 2 * math.pi)
    n = max(1, math.ceil((math.hypot(delta[0], delta[1]) + abs(delta[2]) * BODY_RADIUS_M) / STEP_M))
    return [np.asarray(a, dtype=float) + t * delta for t in np.linspace(0.0, 1.0, n + 1)]


def waypoint_clearance(waypoints, obstacles, workspace, robot) -> float:
    """Smallest distance (m) of the footprint to obstacles and walls along the waypoints.

    Rigid moves are interpolated densely; a shape change is checked at both ends only (the
    bend itself follows the soft kinematics). Returns 0 for a touching footprint.
    """
    room = box(*workspace)
    union = shapely.union_all(obstacles) if obstacles else None
    smallest = math.inf
    waypoints = np.asarray(waypoints, dtype=float)
    poses = [waypoints[0]]
    for a, b in zip(waypoints[:-1], waypoints[1:]):
        poses += _dense(a, b)[1:] if np.allclose(a[3:5], b[3:5]) else [b]
    for q in poses:
        footprint = robot_geometry(q, robot).footprint()
        if not room.contains(footprint) or (union is not None and footprint.intersects(union)):
            return 0.0
        d = footprint.distance(room.exterior)
        if union is not None:
            d = min(d, footprint.distance(union))
        smallest = min(smallest, d)
    return smallest


@pytest.fixture
def check_waypoints():
    """check(waypoints, scenario): start and goal ends, and clearance > 0 along the moves."""

    def check(waypoints, scenario):
        obstacles = list(scenario.obstacle_polygons())
        if scenario.manipulandum_polygon() is not None:
            obstacles.append(scenario.manipulandum_polygon())
        ws = scenario.workspace
        np.testing.assert_allclose(waypoints[0][:3], scenario.initial_configuration[:3])
        np.testing.assert_allclose(waypoints[-1], scenario.goal.configuration)
        clearance = waypoint_clearance(waypoints, obstacles, (ws.x_min, ws.y_min, ws.x_max, ws.y_max),
                                       scenario.params.robot)
        assert clearance > 0.0, f"{scenario.name}: the waypoints touch an obstacle or a wall"
        return clearance

    return check
