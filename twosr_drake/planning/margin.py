"""The clearance a plan keeps: what its waypoints and the moves between them measure.

    clearances = waypoint_clearances_m(waypoints, obstacles, workspace, params)
    clearances[w]   # wheel-inclusive clearance of waypoint w and of the move into it (m)

The moves are the ones the controller makes (execution.waypoint_move_configurations): the
straight rigid move between two waypoints of one shape, and a reshape's whole swing
(execution.reshape_configurations). Clearances are execution.footprint_clearances' (the
wheel-inclusive footprint, a lower bound of its exact distance by under 1 mm), uncapped, to
the obstacles and the walls.
"""

from __future__ import annotations

import numpy as np
import shapely

from twosr_drake.params import Params
from twosr_drake.planning.execution import footprint_clearances, waypoint_move_configurations


def waypoint_clearances_m(waypoints, obstacles, workspace, params: Params) -> np.ndarray:
    """(w,) clearance (m) of each waypoint's footprint and of every footprint of the move into it.

    Args:
        waypoints: (w, 5) the controller's waypoints, the start first.
        obstacles: shapely polygons, un-inflated (the manipulandum included), or empty.
        workspace: (x_min, y_min, x_max, y_max) of the walls.
        params: robot geometry; execution_check_step_m and the reshape model of ``planning``.

    Returns:
        (w,) entry 0 is the start's own clearance; entry w > 0 is the smallest over the move
        from waypoint w - 1 to waypoint w, both ends included (the move leaves from w - 1).
    """
    waypoints = np.atleast_2d(np.asarray(waypoints, dtype=float))
    moves = [waypoints[:1]] + [waypoint_move_configurations(a, b, params)
                               for a, b in zip(waypoints[:-1], waypoints[1:])]
    counts = np.array([len(m) for m in moves])
    union = shapely.union_all(list(obstacles)) if len(obstacles) else None
    values = footprint_clearances(np.vstack(moves), union, workspace, params)
    return np.minimum.reduceat(values, np.cumsum(counts) - counts)
