"""Following a VMMP plan: the rigid MPC's references along the planned leg, and the arrival
tolerances and speed each waypoint gets.

Path following. Between waypoints the rigid MPC does not aim every stage of its horizon at
the waypoint (which lets the robot cut from the leg's line toward it): stage k aims at the
point of the leg ``leg_start -> waypoint`` that a robot moving along it at the allowed speed
reaches k + 1 steps after {B}'s projection onto it (``leg_references``); the references stop
at the waypoint. So the horizon tracks the leg's line, and a robot pushed off it is pulled
back onto it, not toward the waypoint.

Tolerances. In the open a waypoint's arrival tolerances are the controller's
(ControlParams position_tolerance_m, angle_tolerance_rad, shape_tolerance_per_m), never above
the measured rest envelope ``params.tracking`` the planning margin covers
(``loose_tolerances``).
"""

from __future__ import annotations

import numpy as np

from twosr_drake.geometry import wrap_angle
from twosr_drake.params import ControlParams, Params

TOLERANCE_COLUMNS = ("position_m", "heading_rad", "shape_per_m", "speed_fraction")
"""Columns of a plan's per-waypoint tolerance array (VmmpTrajectorySource's ``tolerances`` argument)."""


def loose_tolerances(params: Params) -> np.ndarray:
    """[position m, heading rad, shape 1/m] in the open: the controller's tolerances, never
    above the measured rest envelope (the planning margin covers no more)."""
    c, t = params.control, params.tracking
    return np.array([min(c.position_tolerance_m, t.position_rest_m),
                     min(c.angle_tolerance_rad, t.heading_rest_rad),
                     min(c.shape_tolerance_per_m, t.curvature_rest_per_m)])


def leg_duration_s(leg_start, leg_end, control: ControlParams, speed_fraction: float = 1.0) -> float:
    """Time to drive the rigid leg leg_start -> leg_end at speed_fraction of the MPC's rigid
    velocity limits: the displacement in {B} at the leg's middle heading, the slowest axis."""
    a, b = np.asarray(leg_start, dtype=float), np.asarray(leg_end, dtype=float)
    dth = float(wrap_angle(b[2] - a[2]))
    mid = a[2] + dth / 2.0
    dx, dy = b[0] - a[0], b[1] - a[1]
    body = np.abs([np.cos(mid) * dx + np.sin(mid) * dy, -np.sin(mid) * dx + np.cos(mid) * dy, dth])
    return float(np.max(body / np.asarray(control.rigid_velocity_limits, dtype=float))) / speed_fraction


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


def leg_references(q0, leg_start, leg_end, n_steps: int, dt_s: float, control: ControlParams,
                   speed_fraction: float = 1.0) -> np.ndarray:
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
