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


def arc_sc(phi) -> tuple[np.ndarray, np.ndarray]:
    """S(phi) = sin(phi) / phi and C(phi) = (1 - cos(phi)) / phi elementwise, exact through
    phi = 0 (one pass for both: the footprint evaluates them at every simulation step)."""
    phi = np.asarray(phi, dtype=float)
    small = np.abs(phi) < _SERIES_BELOW
    safe = np.where(small, 1.0, phi)
    p2 = phi * phi
    return (
        np.where(small, 1.0 - p2 / 6.0 + p2 * p2 / 120.0, np.sin(safe) / safe),
        np.where(
            small, phi / 2.0 - phi * p2 / 24.0 + phi * p2 * p2 / 720.0, (1.0 - np.cos(safe)) / safe
        ),
    )


def arc_s(phi):
    """S(phi) = sin(phi) / phi, exact through phi = 0."""
    return arc_sc(phi)[0]


def arc_c(phi):
    """C(phi) = (1 - cos(phi)) / phi, exact through phi = 0."""
    return arc_sc(phi)[1]


def arc_s_prime(phi):
    """dS/dphi = (phi cos(phi) - sin(phi)) / phi^2."""
    phi = np.asarray(phi, dtype=float)
    small = np.abs(phi) < _SERIES_BELOW
    safe = np.where(small, 1.0, phi)
    p2 = phi * phi
    return np.where(
        small, -phi / 3.0 + phi * p2 / 30.0, (safe * np.cos(safe) - np.sin(safe)) / (safe * safe)
    )


def arc_c_prime(phi):
    """dC/dphi = (phi sin(phi) - (1 - cos(phi))) / phi^2."""
    phi = np.asarray(phi, dtype=float)
    small = np.abs(phi) < _SERIES_BELOW
    safe = np.where(small, 1.0, phi)
    p2 = phi * phi
    return np.where(
        small,
        0.5 - p2 / 8.0 + p2 * p2 / 144.0,
        (safe * np.sin(safe) - (1.0 - np.cos(safe))) / (safe * safe),
    )


def arc_terms(phi: float) -> tuple[float, float, float, float]:
    """S, C, S', C' (arc_s, arc_c, arc_s_prime, arc_c_prime) of one float phi, on Python floats.

    The same formulas and series as the array versions; numpy's per-call overhead on a scalar
    (~30 us each) was most of the plant's Jacobian and wheel-map time in a simulation.
    """
    if abs(phi) < _SERIES_BELOW:
        p2 = phi * phi
        return (
            1.0 - p2 / 6.0 + p2 * p2 / 120.0,
            phi / 2.0 - phi * p2 / 24.0 + phi * p2 * p2 / 720.0,
            -phi / 3.0 + phi * p2 / 30.0,
            0.5 - p2 / 8.0 + p2 * p2 / 144.0,
        )
    sp, cp = math.sin(phi), math.cos(phi)
    return (
        sp / phi,
        (1.0 - cp) / phi,
        (phi * cp - sp) / (phi * phi),
        (phi * sp - (1.0 - cp)) / (phi * phi),
    )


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


def arc_points(configurations, segment: int, arc_length_m) -> np.ndarray:
    """Points of segment 1 or 2 of many configurations (n, 5) at arc lengths (m,) from {B}
    (0..L): shape (n, m, 2). The one formula of the arcs: {B} + R(theta) sigma ell [S, C](phi),
    phi = sigma kappa_j ell, written out per component (the footprint, the segment ends and
    the control points of every module are built on it)."""
    q = np.atleast_2d(np.asarray(configurations, dtype=float))
    sigma = SIGMA[segment - 1]
    ell = np.asarray(arc_length_m, dtype=float)[None, :]
    s, c = arc_sc(sigma * q[:, 2 + segment : 3 + segment] * ell)
    lx, ly = sigma * ell * s, sigma * ell * c
    ct, st = np.cos(q[:, 2:3]), np.sin(q[:, 2:3])
    return np.stack([q[:, 0:1] + ct * lx - st * ly, q[:, 1:2] + st * lx + ct * ly], axis=-1)


def segment_ends(configurations, segment: int, length_m: float) -> tuple[np.ndarray, np.ndarray]:
    """End points E_j (n, 2) and end headings theta_jE = theta + sigma_j kappa_j L (n,) of one
    segment of many configurations (n, 5)."""
    q = np.atleast_2d(np.asarray(configurations, dtype=float))
    ends = arc_points(q, segment, [length_m])[:, 0]
    return ends, q[:, 2] + SIGMA[segment - 1] * q[:, 2 + segment] * length_m


def segment_point(q, segment: int, arc_length_m, params: RobotParams) -> np.ndarray:
    """Point of segment 1 or 2 at arc length(s) from {B} (0..L); shape (2,) or (n, 2)."""
    ell = np.asarray(arc_length_m, dtype=float)
    points = arc_points(q, segment, np.atleast_1d(ell))[0]
    return points[0] if ell.ndim == 0 else points


def segment_end(q, segment: int, params: RobotParams) -> tuple[np.ndarray, float]:
    """End point E_j and end heading theta_jE = theta + sigma_j kappa_j L of a segment."""
    ends, headings = segment_ends(q, segment, params.segment_length_m)
    return ends[0], float(headings[0])


def _lu_frame(end, heading, sigma: float, robot: RobotParams):
    """Tangent t (n, 2), normal n, connector end and LU centre of one segment's LU, from its
    end points E_j (n, 2) and end headings (n,): the connector runs from E_j along t; the
    bridge meets the LU at a corner and the LU sits to the right of the axis."""
    t = np.column_stack([np.cos(heading), np.sin(heading)])
    n = np.column_stack([-t[:, 1], t[:, 0]])
    connector = end + sigma * robot.connector_length_m * t
    return t, n, connector, connector + robot.lu_side_m / 2.0 * (sigma * t - n)


def lu_frames(
    configurations, robot: RobotParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Segment ends (n, 2, 2), end headings (n, 2), connector ends (n, 2, 2) and LU centres
    (n, 2, 2) of many configurations (n, 5), [head, tail] on the second axis."""
    q = np.atleast_2d(np.asarray(configurations, dtype=float))
    ends, headings, connectors, centres = [], [], [], []
    for j in (1, 2):
        end, heading = segment_ends(q, j, robot.segment_length_m)
        _, _, connector, centre = _lu_frame(end, heading, SIGMA[j - 1], robot)
        ends.append(end)
        headings.append(heading)
        connectors.append(connector)
        centres.append(centre)
    return (
        np.stack(ends, axis=1),
        np.stack(headings, axis=1),
        np.stack(connectors, axis=1),
        np.stack(centres, axis=1),
    )


FOOTPRINT_QUADS = 6
"""Quadrilaterals of one footprint in footprint_corners: [head LU, tail LU, head w1, head w2,
tail w1, tail w2]."""


def footprint_corners(
    configurations, robot: RobotParams, arc_samples: int = 9
) -> tuple[np.ndarray, np.ndarray]:
    """Quadrilateral corners (n, 6, 4, 2) and bridge centrelines (n, m, 2) of many
    configurations (n, 5): the footprint's one definition (paper section 3.1).

    The footprint is the two LU squares, the four wheel rectangles (order FOOTPRINT_QUADS,
    each counter-clockwise) and the centreline buffered by half the bridge width; the
    centreline runs from C_1 through both arcs to C_2, each end run half a bridge width into
    its LU (the chain meets each LU only at a corner; the overlap makes the footprint one
    polygon instead of pieces touching along an edge). RobotGeometry's corners and
    centreline, the planner's vectorised clearances (planning.execution) and the margin's
    reach (planning.margin) all read it.
    """
    q = np.atleast_2d(np.asarray(configurations, dtype=float))
    length = robot.segment_length_m
    ell = np.linspace(0.0, length, arc_samples)
    square = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=float) * robot.lu_side_m / 2.0
    wheels = wheel_rectangles_local(robot)
    corners: list[np.ndarray] = []
    wheel_corners: list[np.ndarray] = []
    arcs, caps = [], []
    for j, sigma in ((0, -1.0), (1, 1.0)):
        arcs.append(arc_points(q, j + 1, ell))
        # The arc's last sample is E_j (linspace ends exactly at L), the end heading is
        # segment_ends' (one arc evaluation per segment: this runs at every simulation step).
        heading = q[:, 2] + sigma * q[:, 3 + j] * length
        t, n, connector, centre = _lu_frame(arcs[-1][:, -1], heading, sigma, robot)
        for local, out in ((square[None], corners), (wheels[2 * j : 2 * j + 2], wheel_corners)):
            out.append(
                centre[:, None, None, :]
                + local[None, ..., :1] * t[:, None, None, :]
                + local[None, ..., 1:] * n[:, None, None, :]
            )
        caps.append(connector + sigma * robot.bridge_width_m / 2.0 * t)
    centreline = np.concatenate(
        [caps[0][:, None], arcs[0][:, ::-1], arcs[1][:, 1:], caps[1][:, None]], axis=1
    )
    return np.concatenate([*corners, *wheel_corners], axis=1), centreline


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
                -_WHEEL_MOUNT_GAP_M, join_style="mitre"
            )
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
    return np.array(
        [
            np.asarray(c, dtype=float) + box @ rot(offset).T
            for c, offset in zip(centres, params.drive_angle_offsets_rad)
        ]
    )


def wheel_overhang_m(params: RobotParams) -> float:
    """How far the wheels reach past their LU's square (m): the largest distance of a wheel
    rectangle's corner outside the square of side a, along the LU's own axes (12.5 mm with the
    default wheels: a 20 mm wheel centred 27.5 mm from the centre of a 42 mm LU)."""
    corners = wheel_rectangles_local(params)
    return max(0.0, float(np.abs(corners).max()) - params.lu_side_m / 2.0)


def lu_poses_and_ends(q, params: RobotParams):
    """Segment ends, end headings, connector ends and LU centres of one configuration
    (lu_frames of q alone)."""
    ends, headings, connectors, centers = lu_frames(q, params)
    return ends[0], headings[0], connectors[0], centers[0]


def robot_geometry(q, params: RobotParams | None = None, *, arc_samples: int = 9) -> RobotGeometry:
    """Geometry of the robot at q; see RobotGeometry for the fields."""
    params = params if params is not None else RobotParams()
    q = np.asarray(q, dtype=float)
    if q.shape != (5,):
        raise ValueError(
            f"q must have 5 entries [x, y, theta, kappa1, kappa2], got shape {q.shape}"
        )
    ends, headings, connectors, centers = lu_poses_and_ends(q, params)
    quads, centreline = footprint_corners(q, params, arc_samples)
    wheels_local = [params.head_wheels_m, params.tail_wheels_m]
    offsets = params.drive_angle_offsets_rad
    wheel_pos, drive = [], []
    for j in range(2):
        r = rot(headings[j])
        for k in range(2):
            wheel_pos.append(centers[j] + r @ np.asarray(wheels_local[j][k]))
            drive.append(headings[j] + offsets[2 * j + k])
    return RobotGeometry(
        q=q,
        segment_ends=ends,
        segment_end_headings=headings,
        connector_ends=connectors,
        lu_poses=(LUPose(centers[0], float(headings[0])), LUPose(centers[1], float(headings[1]))),
        lu_corners=quads[0, :2],
        wheel_corners=quads[0, 2:],
        wheel_positions=np.array(wheel_pos),
        wheel_drive_angles=np.array(drive),
        control_points=control_points(q, params),
        centerline=centreline[0],
        bridge_width_m=params.bridge_width_m,
    )


def footprint_polygon(q, params: RobotParams | None = None) -> Polygon:
    """The robot's footprint at q as one shapely Polygon, wheels included (world, m).

    The reference outline for independent clearance checks of a plan or a logged trajectory:
    ``footprint_polygon(q, params).distance(obstacle)`` at each sample. It is
    ``robot_geometry(q, params).footprint()``: both LU squares, the four wheel rectangles and
    the bridge (footprint_corners, which the planner's vectorised check
    planning.execution.footprint_clearances reads too), joined by shapely.
    """
    return robot_geometry(q, params).footprint()


def body_travel_scales(params: RobotParams) -> np.ndarray:
    """Metres of body-point travel per unit of each q component (an upper bound).

    1 for x and y; the body's reach (half the tip-to-tip length plus a wheel's thickness) for
    theta; L (L/2 + connector + a) for each curvature, how far a segment's rigid end moves
    per 1/m.
    """
    reach = params.tip_to_tip_m / 2 + params.wheel_thickness_m
    lever = params.segment_length_m * (
        params.segment_length_m / 2 + params.connector_length_m + params.lu_side_m
    )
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


def control_points_with_jacobian(q, robot: RobotParams) -> tuple[np.ndarray, np.ndarray]:
    """Control points [head end, middle, tail end] (3x2, m) and their Jacobian (3, 2, 5).

    point_j = [x, y] + R(theta) sigma L [S, C](phi) + sigma (connector + a) t(theta + phi),
    phi = sigma kappa_j L: the far LU edges on the bridge axis and {B}. One pass over
    scalars: the configuration fit evaluates it about forty times per configuration, and
    array versions spent most of their 0.12 ms per pair on small-array overhead
    (tests/twosr_drake/planning/test_fitting.py checks it against an independent geometry
    and finite differences).
    """
    x, y, theta = float(q[0]), float(q[1]), float(q[2])
    length = robot.segment_length_m
    reach = robot.connector_length_m + robot.lu_side_m
    ct, st = math.cos(theta), math.sin(theta)
    points = [[0.0, 0.0], [x, y], [0.0, 0.0]]
    jac = np.zeros((3, 2, 5))
    jac[:, 0, 0] = jac[:, 1, 1] = 1.0
    for row, j, sigma in ((0, 0, -1.0), (2, 1, 1.0)):
        phi = sigma * float(q[3 + j]) * length
        s, c, ds, dc_ = arc_terms(phi)
        lx, ly = sigma * length * s, sigma * length * c
        heading = theta + phi
        ch, sh = math.cos(heading), math.sin(heading)
        points[row] = [
            x + ct * lx - st * ly + sigma * reach * ch,
            y + st * lx + ct * ly + sigma * reach * sh,
        ]
        jac[row, 0, 2] = -st * lx - ct * ly - sigma * reach * sh
        jac[row, 1, 2] = ct * lx - st * ly + sigma * reach * ch
        # d/dkappa_j: dphi/dkappa = sigma L, and the local arc scales by sigma L.
        dlx, dly = length * length * ds, length * length * dc_
        jac[row, 0, 3 + j] = ct * dlx - st * dly - reach * length * sh
        jac[row, 1, 3 + j] = st * dlx + ct * dly + reach * length * ch
    return np.array(points), jac


def control_points(q, params: RobotParams | None = None) -> np.ndarray:
    """The three VMMP control points [head end, middle, tail end] (3x2), without shapely."""
    return control_points_with_jacobian(q, params if params is not None else RobotParams())[0]


def control_points_jacobian(q, params: RobotParams | None = None) -> np.ndarray:
    """d(control points)/dq, shape (3, 2, 5), analytic (for the VMMP configuration fit)."""
    return control_points_with_jacobian(q, params if params is not None else RobotParams())[1]
