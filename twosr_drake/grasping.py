"""Full-body grasp planning (paper 5.2): from an object's outline to the three grasp poses.

Pure functions, no Drake system. The outline is smoothed with elliptic Fourier descriptors
(Kuhl & Giardina 1982) of the polygon parametrised by its normalised arc length s in [0, 1);
the smooth contour gives point, tangent and signed curvature
kappa = (x' y'' - y' x'') / (x'^2 + y'^2)^1.5 at any s. The outline is taken counter-clockwise,
so a convex stretch has kappa > 0, the same sign the robot's segments need to wrap it (the
object lies to the left of x_B, the LUs to its right).

The grasp (grasp_transport spec):
- push direction d = t(psi_0 - pi), psi_0 the heading of the transport path at its start;
- grasp point: over ``grasp_point_samples`` values of s, the contour point maximising
  (p(s) - c) . d, c the object's origin; theta_g = the contour tangent there;
- poses [p_g + delta d + tangent_offset t(theta_g), theta_g] with delta = 0.052 (approach),
  0.032 (pre-grasp) and 0.012 m (final contact);
- shape: kappa_1 (head, segment 1 on -x_B) = mean contour curvature over one segment length
  clockwise from the grasp point, kappa_2 (tail) the same counter-clockwise, each moved
  ``curvature_relaxation_per_m`` toward zero;
- configurations: approach [p_a, theta_g, 0, 0] (the VMMP target), pre-grasp
  [p_pg, theta_g, kappa_1, kappa_2], final contact [p_fc, theta_g, kappa_1, kappa_2].

The approach sits at ``approach_offset_m``. The robot bends into the grasp shape there, and the
soft kinematics (twosr_drake.kinematics) move more than the bridge while it bends: with one LU
standing, the other drags the body frame around it. Whether that bend clears the object, the
obstacles and the walls is what the closed loop does, so it is rolled out with the loop's own
Drake systems in ``twosr_drake.diagrams.grasp_rollout.rollout_grasp_bend``, which backs the
approach off along d where it must (``run_plan.prepare_run`` calls it once per run).
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
import shapely
from shapely.affinity import affine_transform
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from twosr_drake.geometry import robot_geometry, rot, tangent
from twosr_drake.params import GraspParams, RobotParams


class GraspError(ValueError):
    """No grasp exists: the bridge cannot wrap the outline, or a grasp pose collides."""


@dc.dataclass(frozen=True)
class FourierContour:
    """A closed contour as elliptic Fourier descriptors in the object frame.

    x(s) = a0 + sum_n a_n cos(2 pi n s) + b_n sin(2 pi n s), y likewise with c_n, d_n; s in
    [0, 1) is the polygon's normalised arc length, counter-clockwise.

    Fields:
        center: [a0, c0], the contour's mean point over s.
        coefficients: (order, 4) rows [a_n, b_n, c_n, d_n], n = 1..order.
        perimeter_m: length of the polygon the descriptors were fitted to.
    """

    center: np.ndarray
    coefficients: np.ndarray
    perimeter_m: float

    def derivatives(self, s, order: int = 0) -> np.ndarray:
        """d^order p / ds^order at s (scalar or array), shape (..., 2)."""
        s = np.asarray(s, dtype=float)
        n = np.arange(1, len(self.coefficients) + 1)
        w = 2.0 * np.pi * n
        phase = w * s[..., None]
        # d^k/ds^k cos(w s) = w^k cos(w s + k pi/2), likewise for sin.
        c = (w**order) * np.cos(phase + order * np.pi / 2)
        sn = (w**order) * np.sin(phase + order * np.pi / 2)
        a, b, cc, d = self.coefficients.T
        x = c @ a + sn @ b
        y = c @ cc + sn @ d
        out = np.stack([x, y], axis=-1)
        if order == 0:
            out = out + self.center
        return out

    def point(self, s) -> np.ndarray:
        return self.derivatives(s, 0)

    def tangent_angle(self, s):
        dp = self.derivatives(s, 1)
        return np.arctan2(dp[..., 1], dp[..., 0])

    def curvature(self, s):
        """Signed curvature (1/m), positive where the counter-clockwise contour turns left."""
        d1, d2 = self.derivatives(s, 1), self.derivatives(s, 2)
        cross = d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0]
        return cross / np.hypot(d1[..., 0], d1[..., 1]) ** 3

    def arc_length_table(self, samples: int = 4096) -> tuple[np.ndarray, np.ndarray]:
        """(s, cumulative arc length) of the smooth contour on a fine grid, s from 0 to 1."""
        s = np.linspace(0.0, 1.0, samples + 1)
        speed = np.linalg.norm(self.derivatives(s, 1), axis=-1)
        length = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(s))])
        return s, length


def counter_clockwise(outline) -> np.ndarray:
    """The outline's vertices (n, 2) ordered counter-clockwise, not closed."""
    poly = orient(Polygon(np.asarray(outline, dtype=float)), sign=1.0)
    return np.asarray(poly.exterior.coords)[:-1]


def fourier_contour(outline, order: int = 10) -> FourierContour:
    """Elliptic Fourier descriptors of a closed polygon (Kuhl & Giardina 1982), exact per edge.

    The polygon is parametrised by its arc length t in [0, T); for edge i with components
    (dx_i, dy_i), length dt_i and end parameter t_i, phi_i = 2 pi n t_i / T:
    a_n = T / (2 n^2 pi^2) sum_i dx_i / dt_i (cos phi_i - cos phi_{i-1}),
    b_n = T / (2 n^2 pi^2) sum_i dx_i / dt_i (sin phi_i - sin phi_{i-1}), c_n and d_n likewise
    with dy. The mean point is the exact integral of the piecewise linear contour over t.
    """
    pts = counter_clockwise(outline)
    closed = np.vstack([pts, pts[:1]])
    delta = np.diff(closed, axis=0)
    dt = np.hypot(delta[:, 0], delta[:, 1])
    keep = dt > 0
    delta, dt = delta[keep], dt[keep]
    starts = closed[:-1][keep]
    t = np.concatenate([[0.0], np.cumsum(dt)])
    perimeter = float(t[-1])
    n = np.arange(1, order + 1)[:, None]
    phi = 2.0 * np.pi * n * t[None, :] / perimeter
    dcos = np.cos(phi[:, 1:]) - np.cos(phi[:, :-1])
    dsin = np.sin(phi[:, 1:]) - np.sin(phi[:, :-1])
    scale = perimeter / (2.0 * n[:, 0] ** 2 * np.pi**2)
    rate = delta / dt[:, None]
    coefficients = np.stack(
        [
            scale * (dcos @ rate[:, 0]),
            scale * (dsin @ rate[:, 0]),
            scale * (dcos @ rate[:, 1]),
            scale * (dsin @ rate[:, 1]),
        ],
        axis=1,
    )
    center = ((starts + 0.5 * delta) * dt[:, None]).sum(axis=0) / perimeter
    return FourierContour(center=center, coefficients=coefficients, perimeter_m=perimeter)


def mean_arc_curvature(
    contour: FourierContour, s0: float, arc_length_m: float, direction: int, samples: int = 21
) -> float:
    """Mean curvature over ``samples`` points spread over an arc of the smooth contour.

    The arc starts at s0 and runs ``arc_length_m`` counter-clockwise (direction +1) or
    clockwise (direction -1).
    """
    s_grid, length = contour.arc_length_table()
    total = length[-1]
    start = np.interp(s0 % 1.0, s_grid, length)
    along = start + direction * np.linspace(0.0, arc_length_m, samples)
    s = np.interp(np.mod(along, total), length, s_grid)
    return float(np.mean(contour.curvature(s)))


def relax_curvature(kappa: float, relaxation_per_m: float) -> float:
    """kappa moved toward zero by relaxation_per_m, never past it.

    The spec writes kappa - 3 sign(kappa); clipping at zero keeps a nearly straight stretch
    straight instead of bending it the other way.
    """
    return math.copysign(max(abs(kappa) - relaxation_per_m, 0.0), kappa)


@dc.dataclass(frozen=True)
class GraspPlan:
    """The grasp of one object at one pose for one push direction (all in the world frame).

    Fields:
        push_direction: d = t(psi_0 - pi), unit (2,): from the object's centre toward the
            robot, which sits behind the object and pushes along -d.
        grasp_parameter: s of the grasp point on the smoothed contour.
        grasp_point: p_g (2,) world.
        grasp_heading_rad: theta_g, the contour tangent at p_g (world).
        contour_curvatures: mean contour curvature over one segment length, clockwise
            (head side) and counter-clockwise (tail side), before relaxation.
        curvatures: [kappa_1, kappa_2] of the grasp shape.
        approach, pregrasp, final_contact: configurations [x, y, theta, kappa1, kappa2].
    """

    push_direction: np.ndarray
    grasp_parameter: float
    grasp_point: np.ndarray
    grasp_heading_rad: float
    contour_curvatures: np.ndarray
    curvatures: np.ndarray
    approach: np.ndarray
    pregrasp: np.ndarray
    final_contact: np.ndarray


def object_polygon(outline, pose) -> Polygon:
    """The outline (object frame) placed at pose [x, y, yaw] (world): the one placement of
    the object, for the planner's obstacles (twosr_drake.scenario_view) as for the grasp."""
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    return affine_transform(Polygon(outline), [c, -s, s, c, x, y])


def plan_grasp(
    outline,
    pose,
    path_heading_rad: float,
    *,
    robot: RobotParams | None = None,
    grasp: GraspParams | None = None,
    obstacles=(),
) -> GraspPlan:
    """Grasp point, shape and the approach / pre-grasp / final-contact configurations.

    Args:
        outline: (n, 2) closed outline in the object frame (either orientation).
        pose: the object's pose [x, y, yaw] in the world.
        path_heading_rad: psi_0, heading of the transport path at its start (world).
        robot: robot parameters (segment length, curvature limit, footprint).
        grasp: grasp parameters.
        obstacles: shapely polygons the approach, pre-grasp and final-contact footprints must
            not touch.

    Raises:
        GraspError: a segment's grasp curvature is past the chain limit pi/(2L), or the
            approach or pre-grasp footprint touches the object or an obstacle, or the
            final-contact footprint touches an obstacle.
    """
    robot = robot if robot is not None else RobotParams()
    grasp = grasp if grasp is not None else GraspParams()
    contour = fourier_contour(outline, grasp.fourier_order)
    yaw = float(pose[2])
    # Work in the object frame: d rotated into it.
    d_world = tangent(path_heading_rad - math.pi)
    d_obj = rot(-yaw) @ d_world
    s = np.arange(grasp.grasp_point_samples) / grasp.grasp_point_samples
    s_g = float(s[int(np.argmax(contour.point(s) @ d_obj))])
    length = robot.segment_length_m
    raw = np.array(
        [
            mean_arc_curvature(contour, s_g, length, -1, grasp.arc_curvature_samples),
            mean_arc_curvature(contour, s_g, length, +1, grasp.arc_curvature_samples),
        ]
    )
    kappa = np.array([relax_curvature(k, grasp.curvature_relaxation_per_m) for k in raw])
    limit = robot.curvature_limit_per_m
    for j in range(2):
        if abs(kappa[j]) > limit:
            side = "clockwise (head)" if j == 0 else "counter-clockwise (tail)"
            raise GraspError(
                f"the outline bends {raw[j]:.1f} 1/m on average over one segment length "
                f"{side} of the grasp point; the grasp shape {kappa[j]:.1f} 1/m is past the "
                f"cable-chain limit +-{limit:.1f} 1/m: the bridge cannot wrap it"
            )
    p_obj = contour.point(s_g)
    heading_obj = float(contour.tangent_angle(s_g))
    p_g = rot(yaw) @ p_obj + np.asarray(pose[:2], dtype=float)
    theta_g = heading_obj + yaw
    t_g = tangent(theta_g)

    def configuration(offset_m: float, shaped: bool) -> np.ndarray:
        xy = p_g + offset_m * d_world + grasp.tangent_offset_m * t_g
        return np.r_[xy, theta_g, kappa if shaped else np.zeros(2)]

    obj = object_polygon(outline, pose)
    plan = GraspPlan(
        push_direction=d_world,
        grasp_parameter=s_g,
        grasp_point=p_g,
        grasp_heading_rad=theta_g,
        contour_curvatures=raw,
        curvatures=kappa,
        approach=configuration(grasp.approach_offset_m, False),
        pregrasp=configuration(grasp.pregrasp_offset_m, True),
        final_contact=configuration(grasp.final_contact_offset_m, True),
    )
    check_grasp_clear(plan, obj, obstacles, robot)
    return plan


def check_grasp_clear(plan: GraspPlan, obj: Polygon, obstacles, robot: RobotParams) -> None:
    """Raise GraspError when a grasp pose's footprint touches what it must not."""
    tree = shapely.STRtree(list(obstacles)) if len(obstacles) else None
    for name, q, avoid_object in (
        ("approach", plan.approach, True),
        ("pre-grasp", plan.pregrasp, True),
        ("final-contact", plan.final_contact, False),
    ):
        footprint = robot_geometry(q, robot).footprint()
        if avoid_object and footprint.intersects(obj):
            raise GraspError(
                f"the {name} configuration {np.round(q, 3).tolist()} overlaps the "
                "object (the outline is too concave at the grasp point)"
            )
        if tree is not None and len(tree.query(footprint, predicate="intersects")):
            raise GraspError(
                f"the {name} configuration {np.round(q, 3).tolist()} collides with an obstacle"
            )
