"""Following a VMMP plan: the rigid MPC's references along the planned leg, and the local
arrival tolerances and speed each waypoint gets from the clearance the plan keeps there.

Path following. Between waypoints the rigid MPC does not aim every stage of its horizon at
the waypoint (which lets the robot cut from the leg's line toward it): stage k aims at the
point of the leg ``leg_start -> waypoint`` that a robot moving along it at the allowed speed
reaches k + 1 steps after {B}'s projection onto it (``leg_references``); the references stop
at the waypoint. So the horizon tracks the leg's line, and a robot pushed off it is pulled
back onto it, not toward the waypoint.

Local tolerances. The plan keeps ``VmmpPlan.waypoint_clearances_m[i]`` at waypoint i and along
the move into it, and assumed ``VmmpPlan.margin_m`` of the closed loop (a share of the
measured tracking envelope ``params.tracking`` plus PlanningParams.margin.safety_allowance_m,
``twosr_drake.planning.margin.planning_margin_m``). ``local_tolerances`` turns that into, per
waypoint,

- the arrival tolerances (position, heading, shape). A waypoint the robot stops at (``stops``:
  the goal, a reshape's station and the reshape's own waypoint) gets the tight ones
  (``stop_tolerances``: ControlParams.min_tolerance_fraction of the controller's
  position_tolerance_m and angle_tolerance_rad): the robot stands there, bends there, ends
  there, and the rest envelope the plan's rest margin is built on is measured with exactly
  these (benchmarks/tracking_envelope.py; with the loose ones the "rest" error was only the
  tolerance circle the moving robot entered). A waypoint the robot passes (the source moves
  on within the tolerance, the robot does not stop) gets the loose ones (``loose_tolerances``,
  the controller's) scaled by the share of the moving envelope's reach that its clearance
  leaves room for beyond the allowance (at least the share the plan's margin assumed): what
  it cuts off the corner there is in the moving envelope. The shape tolerance (a reshape's
  solidification) is the controller's scaled by the rest envelope's share: tight in a bay,
  loose in the open;
- the speed fraction: the same share of the moving envelope's reach for the move into the
  waypoint: the robot slows down where the margin is small (the MPC's rigid velocity limits
  and the references' pace are scaled by it);

The envelope's needs are the waypoint shape's margins, without the curvature term before
the plan's first reshape (the start's exact shape, margin.planning_margin_m's ``reshaped``);
floored at ControlParams.min_tolerance_fraction / min_speed_fraction (the loop cannot stop
arbitrarily precisely; below 0.7 of the speed the pocket scenarios' time to goal grew past
1.15x while their clearance did not).
"""

from __future__ import annotations

import numpy as np

from twosr_drake.geometry import wrap_angle
from twosr_drake.params import ControlParams, Params

TOLERANCE_COLUMNS = ("position_m", "heading_rad", "shape_per_m", "speed_fraction")
"""Columns of a plan's per-waypoint tolerance array (VmmpTrajectorySource's ``tolerances`` argument)."""


def loose_tolerances(params: Params) -> np.ndarray:
    """[position m, heading rad, shape 1/m] in the open: the controller's tolerances."""
    c = params.control
    return np.array([c.position_tolerance_m, c.angle_tolerance_rad, c.shape_tolerance_per_m])


def stop_tolerances(params: Params) -> np.ndarray:
    """[position m, heading rad] where the robot stops (module docstring): the loose ones at
    ControlParams.min_tolerance_fraction, the floor the loop stops at reliably."""
    return params.control.min_tolerance_fraction * loose_tolerances(params)[:2]


def stops(waypoints, params: Params) -> np.ndarray:
    """(w,) True where the robot stops: the last waypoint, one a reshape follows (its station)
    and a reshape's own waypoint (the robot drives back to its pose after the swing)."""
    from twosr_drake.planning.execution import needs_reshape

    waypoints = np.atleast_2d(np.asarray(waypoints, dtype=float))
    reshape = np.array(
        [needs_reshape(a[3:5], b[3:5], params) for a, b in zip(waypoints[:-1], waypoints[1:])],
        dtype=bool,
    )
    out = np.zeros(len(waypoints), dtype=bool)
    out[-1] = True
    out[:-1] |= reshape
    out[1:] |= reshape
    return out


def local_tolerances(waypoints, clearances_m, margin_m: float, params: Params) -> np.ndarray:
    """(w, 4) [position m, heading rad, shape 1/m, speed fraction] of each waypoint (module
    docstring; columns TOLERANCE_COLUMNS).

    Args:
        waypoints: (w, 5) the plan's waypoints (VmmpPlan.waypoints).
        clearances_m: (w,) clearance of each waypoint and of the move into it
            (VmmpPlan.waypoint_clearances_m).
        margin_m: the clearance the plan's moves were made to keep (VmmpPlan.margin_m).
        params: ``tracking``, ``control`` and planning.margin.safety_allowance_m.
    """
    from twosr_drake.planning.execution import needs_reshape
    from twosr_drake.planning.margin import planning_margin_m

    waypoints = np.atleast_2d(np.asarray(waypoints, dtype=float))
    clearances_m = np.asarray(clearances_m, dtype=float)
    if clearances_m.shape != (len(waypoints),):
        raise ValueError(
            f"clearances_m must have one value per waypoint ({len(waypoints)}), "
            f"got shape {clearances_m.shape}"
        )
    c = params.control
    allowance = params.planning.margin.safety_allowance_m
    loose = loose_tolerances(params)
    at_stop = stops(waypoints, params)
    # Before the first reshape the robot is in the start's exact shape (no curvature term).
    reshapes = [
        w
        for w in range(1, len(waypoints))
        if needs_reshape(waypoints[w - 1, 3:5], waypoints[w, 3:5], params)
    ]
    first = reshapes[0] if reshapes else len(waypoints)
    out = np.empty((len(waypoints), len(TOLERANCE_COLUMNS)))
    for i, (q, clearance) in enumerate(zip(waypoints, clearances_m)):
        reshaped = i >= first
        moving = planning_margin_m(params, q[3:5], True, reshaped=reshaped) - allowance
        rest = planning_margin_m(params, q[3:5], False, reshaped=reshaped) - allowance
        # The room the waypoint's clearance leaves beyond the allowance, as a share of what
        # the envelope at rest / while moving needs; at least what the plan's margin assumed
        # (a plan that kept its margin there was made for the loose tolerances).
        assumed = _share(margin_m - allowance, moving)
        room_rest = max(assumed, _share(clearance - allowance, rest))
        room_moving = max(assumed, _share(clearance - allowance, moving))
        out[i, :2] = (
            stop_tolerances(params)
            if at_stop[i]
            else max(c.min_tolerance_fraction, room_moving) * loose[:2]
        )
        out[i, 2] = max(c.min_tolerance_fraction, room_rest) * loose[2]
        out[i, 3] = max(c.min_speed_fraction, room_moving)
    return out


def _share(room_m: float, need_m: float) -> float:
    """room / need within [0, 1]; 1 when nothing is needed."""
    if need_m <= 0.0:
        return 1.0
    return float(np.clip(room_m / need_m, 0.0, 1.0))


def leg_duration_s(
    leg_start, leg_end, control: ControlParams, speed_fraction: float = 1.0
) -> float:
    """Time to drive the rigid leg leg_start -> leg_end at speed_fraction of the MPC's rigid
    velocity limits: the displacement in {B} at the leg's middle heading, the slowest axis."""
    a, b = np.asarray(leg_start, dtype=float), np.asarray(leg_end, dtype=float)
    dth = float(wrap_angle(b[2] - a[2]))
    mid = a[2] + dth / 2.0
    dx, dy = b[0] - a[0], b[1] - a[1]
    body = np.abs([np.cos(mid) * dx + np.sin(mid) * dy, -np.sin(mid) * dx + np.cos(mid) * dy, dth])
    return (
        float(np.max(body / np.asarray(control.rigid_velocity_limits, dtype=float)))
        / speed_fraction
    )


def leg_progress(q, leg_start, leg_end) -> float:
    """How far (0..1) configuration q is along the leg: {B}'s projection onto the segment, or
    for a turn in place the heading's share of the turn."""
    q, a, b = (np.asarray(v, dtype=float) for v in (q, leg_start, leg_end))
    d = b[:2] - a[:2]
    length2 = float(d @ d)
    if length2 > 0.0:
        return float(np.clip((q[:2] - a[:2]) @ d / length2, 0.0, 1.0))
    dth = float(wrap_angle(b[2] - a[2]))
    if dth == 0.0:
        return 1.0
    return float(np.clip(wrap_angle(q[2] - a[2]) / dth, 0.0, 1.0))


def leg_references(
    q0,
    leg_start,
    leg_end,
    n_steps: int,
    dt_s: float,
    control: ControlParams,
    speed_fraction: float = 1.0,
) -> np.ndarray:
    """(n_steps, 5) the rigid MPC's stage references along the leg (module docstring): stage
    k at the leg's point k + 1 steps of dt_s past q0's progress, at the leg's pace
    (leg_duration_s), stopping at leg_end; the heading interpolated the short way, the shape
    leg_end's."""
    a, b = np.asarray(leg_start, dtype=float), np.asarray(leg_end, dtype=float)
    duration = leg_duration_s(a, b, control, speed_fraction)
    start = leg_progress(q0, a, b)
    steps = np.arange(1, n_steps + 1) * dt_s
    s = np.ones(n_steps) if duration <= 0.0 else np.minimum(1.0, start + steps / duration)
    refs = np.tile(b, (n_steps, 1))
    refs[:, :2] = a[:2] + s[:, None] * (b[:2] - a[:2])
    refs[:, 2] = a[2] + s * wrap_angle(b[2] - a[2])
    return refs
