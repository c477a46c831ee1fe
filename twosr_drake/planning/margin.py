"""The clearance a plan needs and the clearance it keeps.

    margin = planning_margin_m(params, shape, moving=True)   # what a rigid move keeps (m)
    rest = planning_margin_m(params, shape, moving=False)    # a pose the robot stops or bends at
    clearances = waypoint_clearances_m(waypoints, obstacles, workspace, params)
    clearances[w]   # wheel-inclusive clearance of waypoint w and of the move into it (m)

The margin is planned, not assumed (issue 16): the closed loop's measured tracking envelope
(``params.tracking``, benchmarks/tracking_envelope.py) says how far the driven robot strays
from its plan, and every footprint point strays by at most

    position error + heading error x the footprint's reach from {B}
    + the footprint's displacement when each segment's curvature is off by the curvature error
      (only for a shape the robot bent into: ``reshaped``)

(the footprint's reach and that displacement measured on the shape's own footprint,
geometry.footprint_corners, so a bent shape gets its own numbers); the plan keeps that plus
PlanningParams.margin.safety_allowance_m. ``moving`` takes the envelope while the robot drives a
leg, otherwise the one at rest (a waypoint it stops at, a reshape in place). The curvature error
is what a reshape leaves (the soft MPC solidifies within the shape tolerance): a rigid robot
holds its shape exactly, so the start's shape before any reshape (``reshaped=False``) has no
curvature term (the envelope's curvature figures come from bent goals; applied to a robot
that never bends, 14 mm of the straight robot's 40 mm margin was that term).

The moves are the ones the controller makes (execution.waypoint_move_configurations): the
straight rigid move between two waypoints of one shape, and a reshape's whole swing
(execution.reshape_configurations). Clearances are execution.footprint_clearances' (the
wheel-inclusive footprint, a lower bound of its exact distance by under 1 mm), uncapped, to
the obstacles and the walls.
"""

from __future__ import annotations

import numpy as np
import shapely

from twosr_drake.geometry import footprint_corners
from twosr_drake.params import Params
from twosr_drake.planning.execution import footprint_clearances, waypoint_move_configurations


def footprint_reach_m(shape, params: Params) -> float:
    """Largest distance (m) of the shape's wheel-inclusive footprint from its body frame {B}."""
    corners, centreline = footprint_corners(
        np.r_[0.0, 0.0, 0.0, np.asarray(shape, float)], params.robot
    )
    bridge = np.linalg.norm(centreline, axis=-1).max() + params.robot.bridge_width_m / 2.0
    return float(max(np.linalg.norm(corners, axis=-1).max(), bridge))


def curvature_displacement_m(shape, error_per_m: float, params: Params) -> float:
    """Largest displacement (m) of the shape's footprint, {B} held, when each segment's
    curvature is off by up to error_per_m (either sign, one or both segments)."""
    shape = np.asarray(shape, dtype=float)
    signs = np.array([[1, 0], [-1, 0], [0, 1], [0, -1], [1, 1], [1, -1], [-1, 1], [-1, -1]])
    q = np.column_stack(
        [np.zeros((len(signs) + 1, 3)), np.vstack([shape, shape + error_per_m * signs])]
    )
    corners, centreline = footprint_corners(q, params.robot)
    return float(
        max(
            np.linalg.norm(corners[1:] - corners[0], axis=-1).max(),
            np.linalg.norm(centreline[1:] - centreline[0], axis=-1).max(),
        )
    )


def planning_margin_m(
    params: Params,
    shape,
    moving: bool = True,
    envelope_fraction: float = 1.0,
    reshaped: bool = True,
) -> float:
    """The clearance (m) a footprint of ``shape`` keeps in the plan (module docstring).

    Args:
        params: ``tracking`` (the measured envelope), ``robot`` (the footprint) and
            planning.margin.safety_allowance_m.
        shape: (kappa1, kappa2) of the footprint (1/m).
        moving: the envelope while driving a leg (True) or at rest (False).
        envelope_fraction: the share of the tracking envelope the plan assumes (1: all of it;
            less where the search must ask the closed loop to track tighter,
            PlanningParams.margin.envelope_fractions); the allowance is always whole.
        reshaped: the robot bent into ``shape`` (its curvature is off by up to the
            envelope's); False for the start's shape before the first reshape (exact).
    """
    t = params.tracking
    if moving:
        position, heading, curvature = (
            t.position_moving_m,
            t.heading_moving_rad,
            t.curvature_moving_per_m,
        )
    else:
        position, heading, curvature = (
            t.position_rest_m,
            t.heading_rest_rad,
            t.curvature_rest_per_m,
        )
    tracking = position + heading * footprint_reach_m(shape, params)
    if reshaped:
        tracking += curvature_displacement_m(shape, curvature, params)
    return envelope_fraction * tracking + params.planning.margin.safety_allowance_m


def waypoint_clearances_m(waypoints, obstacles, workspace, params: Params) -> np.ndarray:
    """(w,) clearance (m) of each waypoint's footprint and of every footprint of the move into it.

    Args:
        waypoints: (w, 5) the controller's waypoints, the start first.
        obstacles: shapely polygons, un-inflated (the manipulandum included), or empty.
        workspace: (x_min, y_min, x_max, y_max) of the walls.
        params: robot geometry; planning.execution.check_step_m and the reshape model of
        ``planning``.

    Returns:
        (w,) entry 0 is the start's own clearance; entry w > 0 is the smallest over the move
        from waypoint w - 1 to waypoint w, both ends included (the move leaves from w - 1).
    """
    waypoints = np.atleast_2d(np.asarray(waypoints, dtype=float))
    moves = [waypoints[:1]] + [
        waypoint_move_configurations(a, b, params) for a, b in zip(waypoints[:-1], waypoints[1:])
    ]
    counts = np.array([len(m) for m in moves])
    union = shapely.union_all(list(obstacles)) if len(obstacles) else None
    values = footprint_clearances(np.vstack(moves), union, workspace, params)
    return np.minimum.reduceat(values, np.cumsum(counts) - counts)
