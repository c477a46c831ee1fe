"""Configuration q = [x, y, theta, kappa1, kappa2] from motion-capture markers, as pure math.

The lab runs OptiTrack Motive, streaming over NatNet (the authors' lab set-up, paper §5). Motive is
y-up; the floor plane is its X-Z plane, and the project's world frame is

    x = -X_motive,    y = Z_motive.

The estimate follows the paper's method: a cubic spline (scipy, chord-length parameter,
not-a-knot ends) through the bridge markers ordered head -> tail; {B} and theta are the point
and tangent direction at half the spline's arc length, and kappa_j is the mean signed
curvature of each half (the turning angle of the half over its length, positive
counter-clockwise walking head -> tail, as in twosr_drake.geometry). This assumes the first
and last markers sit at the two segment ends, so that each half of the spline is one segment.

Accuracy (noise-free markers at the segment ends and at L/3, 2L/3 of each segment): position
better than 1 mm; theta and kappa degrade with the curvature jump |kappa1 - kappa2| at the
midpoint, which a C2 spline has to smooth over: about 0.02 rad and 0.4 1/m for a jump of
5 1/m, up to 0.15 rad and 2 1/m for the S shape at both chain limits. See the tests.

Correction where the marker layout is known (``MarkerSource.marker_arc_fractions``, as for
the NatNet layout): the spline estimate is refined by least squares of the two-arc model to
the markers (``refine_on_arcs``), exact for noise-free markers (the bridge is two arcs, the
kinematic model's own assumption). Without it a real-time reshape through the emulator
ended 2 1/m from its target while the estimate said it was there.

Marker layout (the authors' lab set-up, ``bridge_marker_points``): the head LU carries a
3-marker rigid body, the bridge and tail ``HardwareParams.natnet_bridge_markers`` (6) single
markers spaced evenly along the bridge's arc length from the head end of segment 1 to the
tail end of segment 2 (so the first and last sit at the segment ends), the object a 3-marker
rigid body. The live source is ``natnet_source.NatNetMarkerSource`` (the PyPI ``natnet``
client); ``ReplayMarkerSource`` replays recorded or synthetic frames.
"""

from __future__ import annotations

import abc
from collections.abc import Iterable, Sequence

import numpy as np
from scipy.integrate import cumulative_trapezoid
from scipy.interpolate import CubicSpline

from twosr_drake.geometry import SIGMA, arc_c, arc_c_prime, arc_s, arc_s_prime, rot, segment_point
from twosr_drake.params import HardwareParams, RobotParams


class MocapError(ValueError):
    """The markers of a frame do not give a configuration (too few, coincident, not finite)."""


def motive_to_world(points_motive: np.ndarray) -> np.ndarray:
    """Motive positions (n, 3), y-up, to world floor positions (n, 2): x = -X, y = Z."""
    try:
        points = np.asarray(points_motive, dtype=float)
    except (TypeError, ValueError) as e:  # a ragged list, a string
        raise MocapError(f"marker positions are not an (n, 3) array of numbers: {e}") from None
    if points.ndim != 2 or points.shape[1] != 3:
        raise MocapError(f"marker positions must be (n, 3), got shape {points.shape}")
    return np.column_stack([-points[:, 0], points[:, 2]])


def configuration_from_bridge_points(
    points_xy: np.ndarray, params: HardwareParams | None = None
) -> np.ndarray:
    """q from the bridge markers' world positions (n, 2), ordered head -> tail."""
    params = params if params is not None else HardwareParams()
    points = np.asarray(points_xy, dtype=float)
    if points.ndim != 2 or points.shape[1] != 2:
        raise MocapError(f"bridge points must be (n, 2), got shape {points.shape}")
    if len(points) < params.mocap_min_bridge_markers:
        raise MocapError(f"{len(points)} bridge markers, need {params.mocap_min_bridge_markers}")
    if not np.all(np.isfinite(points)):
        raise MocapError("a bridge marker position is not finite")
    chords = np.linalg.norm(np.diff(points, axis=0), axis=1)
    if np.any(chords <= 0.0):
        raise MocapError("two consecutive bridge markers coincide")
    knots = np.concatenate([[0.0], np.cumsum(chords)])
    spline = CubicSpline(knots, points, axis=0, bc_type="not-a-knot")
    u = np.linspace(0.0, knots[-1], params.mocap_spline_samples)
    d1, d2 = spline(u, 1), spline(u, 2)
    speed = np.linalg.norm(d1, axis=1)
    arc = cumulative_trapezoid(speed, u, initial=0.0)
    # Signed curvature times ds/du: integrating it over u gives the turning angle.
    turning_rate = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / speed**2
    turning = cumulative_trapezoid(turning_rate, u, initial=0.0)
    half = arc[-1] / 2.0
    u_mid = np.interp(half, arc, u)
    turning_mid = np.interp(half, arc, turning)
    middle, direction = spline(u_mid), spline(u_mid, 1)
    theta = np.arctan2(direction[1], direction[0])
    kappa1 = turning_mid / half
    kappa2 = (turning[-1] - turning_mid) / (arc[-1] - half)
    return np.array([middle[0], middle[1], theta, kappa1, kappa2])


def bridge_arc_positions(arc_fractions, robot: RobotParams) -> list[tuple[int, float]]:
    """(segment, arc length from {B}) of points at fractions 0..1 of the bridge, head -> tail."""
    length = robot.segment_length_m
    positions = []
    for s in 2.0 * length * np.asarray(arc_fractions, dtype=float):
        positions.append((1, length - s) if s <= length else (2, s - length))
    return positions


STEP_SCALE = np.array([1.0, 1.0, 0.1, 0.01, 0.01])
"""Weights making a step in q comparable to marker displacement (m): 1 rad of theta moves a
marker ~0.1 m, 1 1/m of curvature ~0.01 m at the segment's end."""


def refine_on_arcs(
    points_xy: np.ndarray,
    q_start: np.ndarray,
    arc_fractions,
    robot: RobotParams,
    *,
    iterations: int = 10,
    tolerance: float = 1e-9,
) -> np.ndarray:
    """q whose two constant-curvature arcs pass closest to the markers (least squares).

    The spline of the paper's estimate is C2: it has to smooth the jump of curvature where
    the segments meet, which biases theta and both kappas (2 1/m at the S shape, and in a real
    time reshape the robot stopped 2 1/m from its target while the estimate said it was
    there). The bridge *is* two arcs (the kinematic model's assumption), so when the markers'
    places along it are known, fitting that model to them removes the bias; the spline
    estimate is the starting point.

    Args:
        points_xy: marker world positions (n, 2), head -> tail.
        q_start: the starting estimate.
        arc_fractions: each marker's place along the bridge, 0 (head end) .. 1 (tail end).
        robot: segment length and curvature limit.
        iterations: Gauss-Newton iterations at most (HardwareParams.mocap_fit_iterations).
        tolerance: stop once no step moves a marker more than this (m).
    """
    positions = bridge_arc_positions(arc_fractions, robot)
    if len(positions) != len(points_xy):
        raise MocapError(f"{len(points_xy)} markers for a layout of {len(positions)}")
    segment = np.array([j - 1 for j, _ in positions])
    ell = np.array([e for _, e in positions])
    sigma = np.asarray(SIGMA)[segment]
    target = np.asarray(points_xy, dtype=float)

    def local(q):
        phi = sigma * q[3 + segment] * ell
        return phi, (sigma * ell)[:, None] * np.column_stack([arc_s(phi), arc_c(phi)])

    def residuals(q):
        return (q[:2] + local(q)[1] @ rot(q[2]).T - target).ravel()

    def jacobian(q):
        # d/dx, d/dy: identity; d/dtheta: the local offset turned a quarter; d/dkappa_j:
        # ell^2 [S'(phi), C'(phi)] turned by theta, for the markers on segment j.
        phi, offset = local(q)
        jac = np.zeros((len(ell), 2, 5))
        jac[:, 0, 0] = jac[:, 1, 1] = 1.0
        jac[:, :, 2] = offset @ rot(q[2] + np.pi / 2.0).T
        d_kappa = (
            (ell**2)[:, None] * np.column_stack([arc_s_prime(phi), arc_c_prime(phi)]) @ rot(q[2]).T
        )
        for j in (0, 1):
            jac[segment == j, :, 3 + j] = d_kappa[segment == j]
        return jac.reshape(-1, 5)

    # Gauss-Newton from the spline estimate, which is close: a few iterations, no solver
    # overhead (this runs every control period, inside the real-time loop).
    limit = robot.curvature_limit_per_m
    q = np.asarray(q_start, dtype=float).copy()
    q[3:5] = np.clip(q[3:5], -limit, limit)
    for _ in range(iterations):
        step = np.linalg.lstsq(jacobian(q), -residuals(q), rcond=None)[0]
        q += step
        q[3:5] = np.clip(q[3:5], -limit, limit)  # the chain stop
        if np.max(np.abs(step) * STEP_SCALE) < tolerance:
            break
    return q


def estimate_configuration(
    bridge_markers_motive: np.ndarray,
    params: HardwareParams | None = None,
    *,
    arc_fractions=None,
    robot: RobotParams | None = None,
) -> np.ndarray:
    """q from one frame's bridge markers in Motive coordinates (n, 3), ordered head -> tail.

    Args:
        bridge_markers_motive: the markers.
        params: spline settings.
        arc_fractions: where each marker sits along the bridge (0 head end .. 1 tail end),
            when the layout is known (``MarkerSource.marker_arc_fractions``): the spline
            estimate is then refined on the two-arc model (``refine_on_arcs``).
        robot: segment length and curvature limit for the refinement.
    """
    points = motive_to_world(bridge_markers_motive)
    q = configuration_from_bridge_points(points, params)
    if arc_fractions is None:
        return q
    hw = params if params is not None else HardwareParams()
    return refine_on_arcs(
        points,
        q,
        arc_fractions,
        robot if robot is not None else RobotParams(),
        iterations=hw.mocap_fit_iterations,
        tolerance=hw.mocap_fit_tolerance_m,
    )


def even_arc_fractions(count: int) -> np.ndarray:
    """The NatNet layout: markers evenly spaced from the head end to the tail end."""
    return np.linspace(0.0, 1.0, count)


def bridge_marker_points(q, count: int, robot: RobotParams) -> np.ndarray:
    """World floor positions (count, 2) of the bridge markers of the NatNet layout at q."""
    return np.array(
        [
            segment_point(q, j, ell, robot)
            for j, ell in bridge_arc_positions(even_arc_fractions(count), robot)
        ]
    )


def world_to_motive(points_xy: np.ndarray, height_m: float = 0.0) -> np.ndarray:
    """World floor positions (n, 2) to Motive positions (n, 3) at a height: X = -x, Z = y."""
    points = np.asarray(points_xy, dtype=float).reshape(-1, 2)
    return np.column_stack([-points[:, 0], np.full(len(points), height_m), points[:, 1]])


def yaw_to_motive_quaternion(theta_rad: float) -> tuple[float, float, float, float]:
    """Motive quaternion (x, y, z, w) of a body turned by world yaw theta (about Motive +Y).

    A rigid body created aligned with the world (its x axis on world x = Motive -X) and turned
    by theta about the vertical: R_y(theta) maps Motive -X to (-cos theta, 0, sin theta),
    which is world (cos theta, sin theta).
    """
    return (0.0, float(np.sin(theta_rad / 2.0)), 0.0, float(np.cos(theta_rad / 2.0)))


def motive_pose_to_world(position: Sequence[float], quaternion_xyzw: Sequence[float]) -> np.ndarray:
    """World [x, y, theta] of a Motive rigid body (the inverse of the two functions above)."""
    from scipy.spatial.transform import Rotation

    world_x_axis = Rotation.from_quat(np.asarray(quaternion_xyzw, dtype=float)).apply(
        [-1.0, 0.0, 0.0]
    )
    x, y = motive_to_world(np.asarray(position, dtype=float).reshape(1, 3))[0]
    return np.array([x, y, np.arctan2(world_x_axis[2], -world_x_axis[0])])


class MarkerSource(abc.ABC):
    """Where bridge-marker frames come from (a live NatNet client, a recording, a test)."""

    @abc.abstractmethod
    def poll(self) -> np.ndarray | None:
        """The newest frame not returned before, (n, 3) Motive positions ordered head ->
        tail, or None when no new frame has arrived. Must not block."""

    def object_pose(self) -> np.ndarray | None:
        """The object's newest world pose [x, y, theta] (m, rad), None if not tracked."""
        return None

    def frame_received_s(self) -> float | None:
        """When the frame the last ``poll`` returned arrived, on the source's own monotonic
        clock; None where the source keeps no arrival times (a replay): the caller then
        takes its poll time. What a frame's motion is divided by: a host that resumes from a
        stall polls a stale buffered frame and the newest one in quick succession, yet they
        arrived the stall apart."""
        return None

    def marker_arc_fractions(self) -> np.ndarray | None:
        """Where each bridge marker sits along the bridge (0 head end .. 1 tail end) when the
        layout is known, which lets the estimate fit the two arcs; None: spline only."""
        return None


class ReplayMarkerSource(MarkerSource):
    """Replays frames in order, one per poll; returns None once they are used up.

    Args:
        frames: (n, 3) Motive marker positions per frame.
    """

    def __init__(self, frames: Iterable[np.ndarray]):
        self._frames = [np.asarray(f, dtype=float) for f in frames]
        self._next = 0

    def poll(self) -> np.ndarray | None:
        if self._next >= len(self._frames):
            return None
        frame = self._frames[self._next]
        self._next += 1
        return frame
