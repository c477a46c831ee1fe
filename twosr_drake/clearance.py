"""Clearance of a logged or planned motion: the footprint's distance to what it must not touch.

The paper's Fig. 7 plots, over a trial, how close the robot came to the obstacles (its
locomotion units "frequently approach the edges of obstacle buffer zones", section 5.1).
Here the distance is measured from the robot's full outline, wheels included
(``geometry.footprint_polygon``: LU squares, omni-wheels, bridge), to

- the obstacles (the static polygons of the scenario),
- the manipulandum, separately (a grasp ends touching it, a traverse must keep off it),
- the workspace boundary (the robot must stay inside the arena).

A value of 0 means touching or overlapping.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
import shapely
from shapely.geometry import box

from twosr_drake.geometry import footprint_polygon
from twosr_drake.params import RobotParams


@dc.dataclass(frozen=True)
class ClearanceProfile:
    """Clearances (m) of a sequence of configurations; NaN where there is nothing to measure to.

    Fields:
        obstacles: (n,) distance of each footprint to the nearest obstacle.
        manipulandum: (n,) distance to the manipulandum.
        workspace: (n,) distance to the workspace boundary (0 once the footprint crosses it).
    """

    obstacles: np.ndarray
    manipulandum: np.ndarray
    workspace: np.ndarray

    @staticmethod
    def minimum(values: np.ndarray) -> tuple[float, int] | None:
        """(smallest value, its index), or None when every value is NaN."""
        if len(values) == 0 or np.all(np.isnan(values)):
            return None
        index = int(np.nanargmin(values))
        return float(values[index]), index


def footprints(configurations, robot: RobotParams) -> np.ndarray:
    """Footprint polygons (wheels included) of configurations (n, 5), as a shapely array.

    A logged run stands still for long stretches (thermal waits), so a configuration equal to
    the previous one reuses its polygon instead of building it again.
    """
    q = np.asarray(configurations, dtype=float)
    out = np.empty(len(q), dtype=object)
    for k in range(len(q)):
        out[k] = (
            out[k - 1] if k and np.array_equal(q[k], q[k - 1]) else footprint_polygon(q[k], robot)
        )
    return out


def _distance(shapes: np.ndarray, target) -> np.ndarray:
    if target is None:
        return np.full(len(shapes), np.nan)
    return shapely.distance(shapes, target)


def clearance_profile(configurations, scenario, object_poses=None) -> ClearanceProfile:
    """Clearances of each configuration (n, 5) in a scenario's arena; see the module docstring.

    Args:
        object_poses: the manipulandum's logged pose [x, y, yaw] at each configuration (n, 3),
            when it moves (a grasp task); default the scenario's fixed pose.
    """
    shapes = footprints(configurations, scenario.params.robot)
    obstacles = scenario.obstacle_polygons()
    ws = scenario.workspace
    arena = box(ws.x_min, ws.y_min, ws.x_max, ws.y_max)
    inside = shapely.within(shapes, arena) if len(shapes) else np.zeros(0, dtype=bool)
    walls = np.where(inside, _distance(shapes, arena.exterior), 0.0)
    if object_poses is not None and scenario.manipulandum is not None:
        from twosr_drake.grasping import object_polygon

        objects = np.array(
            [object_polygon(scenario.manipulandum.outline, pose) for pose in object_poses]
        )
        to_object = shapely.distance(shapes, objects)
    else:
        to_object = _distance(shapes, scenario.manipulandum_polygon())
    return ClearanceProfile(
        obstacles=_distance(shapes, shapely.union_all(obstacles) if obstacles else None),
        manipulandum=to_object,
        workspace=walls,
    )
