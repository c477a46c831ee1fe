"""Configuration q = [x, y, theta, kappa1, kappa2] from motion-capture markers, as pure math.

The lab runs OptiTrack Motive, streaming over NatNet (reference_facts section 8). Motive is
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

The NatNet client is NOT built here. A live source implements ``MarkerSource.poll()``: it
would run a NatNet client (for instance the NatNetClient.py of OptiTrack's NatNet SDK)
on its own thread, take each frame's labeled bridge markers (a Motive marker set, or the
unlabeled markers ordered by distance along the chain from the head LU's rigid body), and
hand the newest frame's (n, 3) positions, ordered head -> tail, to ``poll()``. Nothing else
in the package changes. ``ReplayMarkerSource`` replays recorded or synthetic frames.
"""

from __future__ import annotations

import abc
from typing import Iterable

import numpy as np
from scipy.integrate import cumulative_trapezoid
from scipy.interpolate import CubicSpline

from twosr_drake.params import HardwareParams


class MocapError(ValueError):
    """The markers of a frame do not give a configuration (too few, coincident, not finite)."""


def motive_to_world(points_motive: np.ndarray) -> np.ndarray:
    """Motive positions (n, 3), y-up, to world floor positions (n, 2): x = -X, y = Z."""
    try:
        points = np.asarray(points_motive, dtype=float)
    except (TypeError, ValueError) as e:   # a ragged list, a string
        raise MocapError(f"marker positions are not an (n, 3) array of numbers: {e}") from None
    if points.ndim != 2 or points.shape[1] != 3:
        raise MocapError(f"marker positions must be (n, 3), got shape {points.shape}")
    return np.column_stack([-points[:, 0], points[:, 2]])


def configuration_from_bridge_points(points_xy: np.ndarray,
                                     params: HardwareParams | None = None) -> np.ndarray:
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


def estimate_configuration(bridge_markers_motive: np.ndarray,
                           params: HardwareParams | None = None) -> np.ndarray:
    """q from one frame's bridge markers in Motive coordinates (n, 3), ordered head -> tail."""
    return configuration_from_bridge_points(motive_to_world(bridge_markers_motive), params)


class MarkerSource(abc.ABC):
    """Where bridge-marker frames come from (a live NatNet client, a recording, a test)."""

    @abc.abstractmethod
    def poll(self) -> np.ndarray | None:
        """The newest frame not returned before, (n, 3) Motive positions ordered head ->
        tail, or None when no new frame has arrived. Must not block."""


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
