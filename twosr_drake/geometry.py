"""Forward geometry of the 2SR robot from its configuration q = [x, y, theta, kappa1, kappa2].

Conventions (paper §3.1): the body frame {B} sits at the bridge midpoint with
x_B along the bridge, pointing head -> tail. Segment 1 (head, LU1) lies on -x_B, segment 2
(tail, LU2) on +x_B; sigma = (-1, +1). A positive curvature turns counter-clockwise walking
head -> tail. Each segment is a constant-curvature arc of length L (paper section 3 assumptions).

The footprint on the floor is the two LU squares, the bridge (its centreline buffered by half
the bridge width) and the four omni-wheels, each a 2 r_w x wheel_thickness rectangle centred at
the wheel centre with its long side along the drive direction (`footprint_polygon`).

Arc points are written with S(phi) = sin(phi)/phi and C(phi) = (1 - cos(phi))/phi, evaluated by
their Taylor series near phi = 0, so the geometry is exact and smooth through kappa = 0.
"""

from __future__ import annotations

import dataclasses as dc

import math

import numpy as np
from shapely.geometry import LineString, Polygon
from shapely.ops import unary_union

from twosr_drake.params import RobotParams

SIGMA = (-1.0, 1.0)
"""Side of each segment along x_B: segment 1 (head) on -x_B, segment 2 (tail) on +x_B."""

_WHEEL_MOUNT_GAP_M = 1e-3
"""Gaps narrower than twice this between a wheel's rectangle and its LU square (0.5 mm with
the reference wheel positions: that is where the hub is, no obstacle fits there) are closed
so that the footprint is one polygon; a geometric tolerance, not a dimension of the robot."""

_SERIES_BELOW = 1e-3
"""|phi| under which S and C use their series; at 1e-3 the series error is below 1e-19."""


def arc_s(phi):
    """S(phi) = sin(phi) / phi, exact through phi = 0."""
    phi = np.asarray(phi, dtype=float)
    small = np.abs(phi) < _SERIES_BELOW
    safe = np.where(small, 1.0, phi)
    p2 = phi * phi
    return np.where(small, 1.0 - p2 / 6.0 + p2 * p2 / 120.0, np.sin(safe) / safe)


def arc_c(phi):
    """C(phi) = (1 - cos(phi)) / phi, exact through phi = 0."""
    phi = np.asarray(phi, dtype=float)
    small = np.abs(phi) < _SERIES_BELOW
    safe = np.where(small, 1.0, phi)
    p2 = phi * phi
    return np.where(small, phi / 2.0 - phi * p2 / 24.0 + phi * p2 * p2 / 720.0,
                    (1.0 - np.cos(safe)) / safe)


def arc_s_prime(phi):
    """dS/dphi = (phi cos(phi) - sin(phi)) / phi^2."""
    phi = np.asarray(phi, dtype=float)
    small = np.abs(phi) < _SERIES_BELOW
    safe = np.where(small, 1.0, phi)
    p2 = phi * phi
    return np.where(small, -phi / 3.0 + phi * p2 / 30.0,
                    (safe * np.cos(safe) - np.sin(safe)) / (safe * safe))


def arc_c_prime(phi):
    """dC/dphi = (phi sin(phi) - (1 - cos(phi))) / phi^2."""
    phi = np.asarray(phi, dtype=float)
    small = np.abs(phi) < _SERIES_BELOW
    safe = np.where(small, 1.0, phi)
    p2 = phi * phi
    return np.where(small, 0.5 - p2 / 8.0 + p2 * p2 / 144.0,
                    (safe * np.sin(safe) - (1.0 - np.cos(safe))) / (safe * safe))


def arc_terms(phi: float) -> tuple[float, float, float, float]:
    """S, C, S', C' (arc_s, arc_c, arc_s_prime, arc_c_prime) of one float phi, on Python floats.

    The same formulas and series as the array versions; numpy's per-call overhead on a scalar
    (~30 us each) was most of the plant's Jacobian and wheel-map time in a simulation.
    """
    if abs(phi) < _SERIES_BELOW:
        p2 = phi * phi
        return (1.0 - p2 / 6.0 + p2 * p2 / 120.0, phi / 2.0 - phi * p2 / 24.0 + phi * p2 * p2 / 720.0,
                -phi / 3.0 + phi * p2 / 30.0, 0.5 - p2 / 8.0 + p2 * p2 / 144.0)
    sp, cp = math.sin(phi), math.cos(phi)
    return sp / phi, (1.0 - cp) / phi, (phi * cp - sp) / (phi * phi), (phi * sp - (1.0 - cp)) / (phi * phi)


def rot(angle: float) -> np.ndarray:
    """2x2 rotation matrix R(angle)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


def tangent(angle: float) -> np.ndarray:
    """t(angle) = [cos, sin]."""
    return np.array([np.cos(angle), np.sin(angle)])


def normal(angle: float) -> np.ndarray:
    """n(angle) = [-sin, cos], t rotated by +pi/2."""
    return np.array([-np.sin(angle), np.cos(angle)])


def wrap_angle(angle):
    """Wrap to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def segment_point(q, segment: int, arc_length_m, params: RobotParams) -> np.ndarray:
    """Point of segment 1 or 2 at arc length(s) from {B} (0..L); shape (2,) or (n, 2)."""
    x, y, theta = q[0], q[1], q[2]
    sigma = SIGMA[segment - 1]
    kappa = q[2 + segment]
    ell = np.asarray(arc_length_m, dtype=float)
    phi = sigma * kappa * ell
    local = sigma * ell[..., None] * np.stack([arc_s(phi), arc_c(phi)], axis=-1)
    return np.array([x, y]) + local @ rot(theta).T


def segment_end(q, segment: int, params: RobotParams) -> tuple[np.ndarray, float]:
    """End point E_j and end heading theta_jE = theta + sigma_j kappa_j L of a segment."""
    length = params.segment_length_m
    end = segment_point(q, segment, length, params)
    return end, q[2] + SIGMA[segment - 1] * q[2 + segment] * length


@dc.dataclass(frozen=True)
class LUPose:
    """Pose of one locomotion unit: centre (m) and orientation (rad) in the world."""

    center: np.ndarray
    theta: float


@dc.dataclass(frozen=True)
class RobotGeometry:
    """Everything the planner, controller and checks need to know of one configuration.

    Fields:
        q: the configuration [x, y, theta, kappa1, kappa2].
        segment_ends: E_1, E_2 (2x2, world, m).
        segment_end_headings: theta_1E, theta_2E (rad); they are also the LU orientations.
        connector_ends: C_1, C_2, where the bridge meets each LU's corner (2x2).
        lu_poses: head (LU1) and tail (LU2) poses.
        lu_corners: 2x4x2 corner points of the two LU squares, counter-clockwise.
        wheel_corners: 4x4x2 corner points of the wheels' rectangles, counter-clockwise, in
            the order of wheel_positions.
        wheel_positions: 4x2, [head w1, head w2, tail w1, tail w2] (world).
        wheel_drive_angles: 4 drive directions (world, rad).
        control_points: VMMP points [head end, middle, tail end] (3x2): the far LU edges on
            the bridge axis and the body-frame origin.
        centerline: polyline (n x 2) from C_1 through both arcs to C_2, each end run half a
            bridge width into its LU.
        bridge_width_m: width of the cable chain, buffered around the centreline.
    """

    q: np.ndarray
    segment_ends: np.ndarray
    segment_end_headings: np.ndarray
    connector_ends: np.ndarray
    lu_poses: tuple[LUPose, LUPose]
    lu_corners: np.ndarray
    wheel_corners: np.ndarray
    wheel_positions: np.ndarray
    wheel_drive_angles: np.ndarray
    control_points: np.ndarray
    centerline: np.ndarray
    bridge_width_m: float

    @property
    def head_point(self) -> np.ndarray:
        return self.control_points[0]

    @property
    def middle_point(self) -> np.ndarray:
        return self.control_points[1]

    @property
    def tail_point(self) -> np.ndarray:
        return self.control_points[2]

    def lu_polygons(self) -> list[Polygon]:
        return [Polygon(c) for c in self.lu_corners]

    def wheel_polygons(self) -> list[Polygon]:
        return [Polygon(c) for c in self.wheel_corners]

    def bridge_polygon(self) -> Polygon:
        return LineString(self.centerline).buffer(self.bridge_width_m / 2.0, cap_style="flat")

    def footprint_parts(self) -> list[Polygon]:
        """The footprint's convex parts: LU squares, wheel rectangles, the bridge."""
        return [*self.lu_polygons(), *self.wheel_polygons(), self.bridge_polygon()]

    def footprint(self) -> Polygon:
        """The robot's outline on the floor: LU squares, wheels and the buffered bridge.

        The wheels' hub gaps (under 2 _WHEEL_MOUNT_GAP_M) are closed with a mitred
        dilation-erosion, which leaves every other corner where it is, so the outline is one
        Polygon.
        """
        outline = unary_union(self.footprint_parts())
        if outline.geom_type != "Polygon":
            outline = outline.buffer(_WHEEL_MOUNT_GAP_M, join_style="mitre").buffer(
                -_WHEEL_MOUNT_GAP_M, join_style="mitre")
        return outline


def wheel_rectangles_local(params: RobotParams) -> np.ndarray:
    """Corners (4, 4, 2) of the wheels' rectangles in their own LU's frame, counter-clockwise.

    Order [head w1, head w2, tail w1, tail w2]; each is 2 r_w along its drive direction (the
    LU orientation plus drive_angle_offsets_rad) and wheel_thickness_m across, centred at the
    wheel centre (paper §3.1).
    """
    half = np.array([params.wheel_diameter_m, params.wheel_thickness_m]) / 2.0
    box = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=float) * half
    centres = [*params.head_wheels_m, *params.tail_wheels_m]
    return np.array([np.asarray(c, dtype=float) + box @ rot(offset).T
                     for c, offset in zip(centres, params.drive_angle_offsets_rad)])


def wheel_overhang_m(params: RobotParams) -> float:
    """How far the wheels reach past their LU's square (m): the largest distance of a wheel
    rectangle's corner outside the square of side a, along the LU's own axes (12.5 mm with the
    default wheels: a 20 mm wheel centred 27.5 mm from the centre of a 42 mm LU)."""
    corners = wheel_rectangles_local(params)
    return max(0.0, float(np.abs(corners).max()) - params.lu_side_m / 2.0)


def lu_poses_and_ends(q, params: RobotParams):
    """Segment ends, end headings, connector ends and LU centres (the core of the geometry)."""
    c_len, half_a = params.connector_length_m, params.lu_side_m / 2.0
    ends, headings, connectors, centers = [], [], [], []
    for j in (1, 2):
        sigma = SIGMA[j - 1]
        end, heading = segment_end(q, j, params)
        t, n = tangent(heading), normal(heading)
        connector = end + sigma * c_len * t
        # The bridge meets each LU at a corner and the LU sits to the right of the axis.
        center = connector + half_a * (sigma * t - n)
        ends.append(end)
        headings.append(heading)
        connectors.append(connector)
        centers.append(center)
    return np.array(ends), np.array(headings), np.array(connectors), np.array(centers)


def robot_geometry(q, params: RobotParams | None = None, *, arc_samples: int = 9) -> RobotGeometry:
    """Geometry of the robot at q; see RobotGeometry for the fields."""
    params = params if params is not None else RobotParams()
    q = np.asarray(q, dtype=float)
    if q.shape != (5,):
        raise ValueError(f"q must have 5 entries [x, y, theta, kappa1, kappa2], got shape {q.shape}")
    ends, headings, connectors, centers = lu_poses_and_ends(q, params)
    half_a = params.lu_side_m / 2.0
    square = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=float) * half_a
    wheels_local = [params.head_wheels_m, params.tail_wheels_m]
    offsets = params.drive_angle_offsets_rad
    wheel_boxes = wheel_rectangles_local(params)
    corners, wheel_pos, drive, wheel_corners = [], [], [], []
    for j in range(2):
        r = rot(headings[j])
        corners.append(centers[j] + square @ r.T)
        for k in range(2):
            wheel_pos.append(centers[j] + r @ np.asarray(wheels_local[j][k]))
            drive.append(headings[j] + offsets[2 * j + k])
            wheel_corners.append(centers[j] + wheel_boxes[2 * j + k] @ r.T)
    reach = params.connector_length_m + params.lu_side_m
    control = np.array([ends[0] - reach * tangent(headings[0]), q[:2],
                        ends[1] + reach * tangent(headings[1])])
    ell = np.linspace(0.0, params.segment_length_m, arc_samples)
    head_arc = segment_point(q, 1, ell[::-1], params)
    tail_arc = segment_point(q, 2, ell[1:], params)
    # The chain meets each LU only at a corner; running the centreline half a bridge width into
    # the LU makes the footprint one polygon instead of pieces touching along an edge.
    overlap = params.bridge_width_m / 2.0
    centerline = np.vstack([connectors[0] - overlap * tangent(headings[0]), head_arc, tail_arc,
                            connectors[1] + overlap * tangent(headings[1])])
    return RobotGeometry(
        q=q, segment_ends=ends, segment_end_headings=headings, connector_ends=connectors,
        lu_poses=(LUPose(centers[0], float(headings[0])), LUPose(centers[1], float(headings[1]))),
        lu_corners=np.array(corners), wheel_corners=np.array(wheel_corners),
        wheel_positions=np.array(wheel_pos),
        wheel_drive_angles=np.array(drive), control_points=control, centerline=centerline,
        bridge_width_m=params.bridge_width_m)


def footprint_polygon(q, params: RobotParams | None = None) -> Polygon:
    """The robot's footprint at q as one shapely Polygon, wheels included (world, m).

    The reference outline for independent clearance checks of a plan or a logged trajectory:
    ``footprint_polygon(q, params).distance(obstacle)`` at each sample. It is
    ``robot_geometry(q, params).footprint()``: both LU squares, the four wheel rectangles and
    the bridge; the planner's vectorised check (planning.execution.footprint_clearances) is
    a separate implementation of the same outline.
    """
    return robot_geometry(q, params).footprint()


def body_travel_scales(params: RobotParams) -> np.ndarray:
    """Metres of body-point travel per unit of each q component (an upper bound).

    1 for x and y; the body's reach (half the tip-to-tip length plus a wheel's thickness) for
    theta; L (L/2 + connector + a) for each curvature, how far a segment's rigid end moves
    per 1/m.
    """
    reach = params.tip_to_tip_m / 2 + params.wheel_thickness_m
    lever = params.segment_length_m * (params.segment_length_m / 2 + params.connector_length_m
                                       + params.lu_side_m)
    return np.array([1.0, 1.0, reach, lever, lever])


def interpolate_configurations(waypoints, params: RobotParams, step_m: float) -> np.ndarray:
    """Consecutive configurations joined by straight lines in q (heading along the wrapped
    difference), sampled so that no body point moves more than about step_m between two
    samples (body_travel_scales); the waypoints themselves are among the samples."""
    w = np.asarray(waypoints, dtype=float)
    scales = body_travel_scales(params)
    out = [w[:1]]
    for a, b in zip(w[:-1], w[1:]):
        delta = b - a
        delta[2] = wrap_angle(delta[2])
        n = max(1, int(np.ceil(np.abs(delta * scales).sum() / step_m)))
        steps = a + np.outer(np.arange(1, n + 1) / n, delta)
        steps[:, 2] = wrap_angle(steps[:, 2])
        out.append(steps)
    return np.vstack(out)


def control_points(q, params: RobotParams | None = None) -> np.ndarray:
    """The three VMMP control points [head end, middle, tail end] (3x2), without shapely."""
    params = params if params is not None else RobotParams()
    q = np.asarray(q, dtype=float)
    reach = params.connector_length_m + params.lu_side_m
    e1, h1 = segment_end(q, 1, params)
    e2, h2 = segment_end(q, 2, params)
    return np.array([e1 - reach * tangent(h1), q[:2], e2 + reach * tangent(h2)])


def control_points_jacobian(q, params: RobotParams | None = None) -> np.ndarray:
    """d(control points)/dq, shape (3, 2, 5), analytic (for the VMMP configuration fit)."""
    params = params if params is not None else RobotParams()
    q = np.asarray(q, dtype=float)
    length = params.segment_length_m
    reach = params.connector_length_m + params.lu_side_m
    jac = np.zeros((3, 2, 5))
    jac[1, :, :2] = np.eye(2)
    for row, j in ((0, 1), (2, 2)):
        sigma = SIGMA[j - 1]
        kappa = q[2 + j]
        phi = sigma * kappa * length
        r, dr = rot(q[2]), rot(q[2] + np.pi / 2)
        local = sigma * length * np.array([arc_s(phi), arc_c(phi)])
        heading = q[2] + phi
        # point = [x, y] + R(theta) local + sigma * reach * t(heading)
        jac[row, :, :2] = np.eye(2)
        jac[row, :, 2] = dr @ local + sigma * reach * normal(heading)
        dlocal = sigma * length * np.array([arc_s_prime(phi), arc_c_prime(phi)]) * sigma * length
        jac[row, :, 2 + j] = r @ dlocal + sigma * reach * normal(heading) * sigma * length
    return jac
