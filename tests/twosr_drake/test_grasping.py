"""Grasp planning against hand-worked cases: circles, an ellipse, and the error paths."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq
from shapely.geometry import Polygon

from twosr_drake.geometry import wrap_angle
from twosr_drake.grasping import GraspError, fourier_contour, plan_grasp
from twosr_drake.params import GraspParams, RobotParams

ROBOT = RobotParams()
GRASP = GraspParams()


def circle(radius, n=180):
    a = np.linspace(0, 2 * math.pi, n, endpoint=False)
    return np.column_stack([radius * np.cos(a), radius * np.sin(a)])


def ellipse(a_m, b_m, n=400):
    t = np.linspace(0, 2 * math.pi, n, endpoint=False)
    return np.column_stack([a_m * np.cos(t), b_m * np.sin(t)])


@pytest.mark.parametrize(
    "radius, pose, heading",
    [
        (0.10, [0.0, 0.0, 0.0], 0.0),
        (0.08, [0.3, -0.2, 0.7], 2.0),
        (0.12, [-0.1, 0.4, -2.5], -1.2),
    ],
)
def test_circle_gives_one_over_r_minus_three_on_both_segments(radius, pose, heading):
    plan = plan_grasp(circle(radius), pose, heading)
    expected = 1.0 / radius - GRASP.curvature_relaxation_per_m
    # A 180-gon's Fourier contour is a circle of the polygon's mean radius (within 0.02 %).
    assert plan.curvatures == pytest.approx([expected, expected], rel=2e-3)
    d = np.array([math.cos(heading - math.pi), math.sin(heading - math.pi)])
    centre = np.asarray(pose[:2])
    # the grasp point: the circle point farthest along d, to within the 200-sample grid
    assert np.linalg.norm(plan.grasp_point - (centre + radius * d)) < 2 * math.pi * radius / 200
    # tangent of the counter-clockwise circle there: d turned by +90 deg
    theta = math.atan2(d[1], d[0]) + math.pi / 2
    assert abs(wrap_angle(plan.grasp_heading_rad - theta)) < 2 * math.pi / 200
    t = np.array([math.cos(plan.grasp_heading_rad), math.sin(plan.grasp_heading_rad)])
    for q, offset, shaped in (
        (plan.approach, 0.052, False),
        (plan.pregrasp, 0.032, True),
        (plan.final_contact, 0.012, True),
    ):
        assert q[:2] == pytest.approx(plan.grasp_point + offset * d - 0.005 * t, abs=1e-12)
        assert q[2] == pytest.approx(plan.grasp_heading_rad)
        assert q[3:] == pytest.approx(plan.curvatures if shaped else [0.0, 0.0])


def test_outline_orientation_does_not_matter():
    pts = ellipse(0.1, 0.07)
    ccw = plan_grasp(pts, [0.1, 0.2, 0.3], 1.0)
    cw = plan_grasp(pts[::-1], [0.1, 0.2, 0.3], 1.0)
    # the same contour; only the 200-sample grid of the search starts elsewhere
    assert cw.pregrasp[:2] == pytest.approx(ccw.pregrasp[:2], abs=3e-3)
    assert cw.pregrasp[2] == pytest.approx(ccw.pregrasp[2], abs=0.05)
    assert cw.pregrasp[3:] == pytest.approx(ccw.pregrasp[3:], rel=0.05)


def test_ellipse_co_vertex_mean_curvature_against_the_exact_curve():
    """Pushing an ellipse (a=0.1, b=0.06) along +y grasps the co-vertex (0, -b); the mean of the
    exact curvature kappa(t) = ab / (a^2 sin^2 t + b^2 cos^2 t)^1.5 over one segment length of
    arc each side, sampled at 21 equal arc steps, minus 3, is the shape (both sides equal)."""
    a, b = 0.1, 0.06
    plan = plan_grasp(ellipse(a, b), [0.0, 0.0, 0.0], math.pi / 2)

    def speed(t):
        return math.hypot(a * math.sin(t), b * math.cos(t))

    t0 = -math.pi / 2
    kappas = []
    for ell in np.linspace(0, ROBOT.segment_length_m, 21):
        t = brentq(lambda t, ell=ell: quad(speed, t0, t)[0] - ell, t0, t0 + math.pi)
        kappas.append(a * b / (a**2 * math.sin(t) ** 2 + b**2 * math.cos(t) ** 2) ** 1.5)
    expected = np.mean(kappas) - 3.0
    assert plan.grasp_point == pytest.approx([0.0, -b], abs=2e-3)
    assert plan.curvatures == pytest.approx([expected, expected], rel=0.02)


def test_fourier_contour_of_a_square_keeps_its_area_and_centre():
    """Order-10 descriptors round a square's corners but keep its centre and nearly its area."""
    square = np.array([[0.1, 0.2], [0.2, 0.2], [0.2, 0.3], [0.1, 0.3]])
    contour = fourier_contour(square, 10)
    smooth = Polygon(contour.point(np.linspace(0, 1, 400, endpoint=False)))
    assert contour.center == pytest.approx([0.15, 0.25], abs=1e-12)
    assert contour.perimeter_m == pytest.approx(0.4)
    assert smooth.area == pytest.approx(0.01, rel=0.03)


def test_outline_too_tight_for_the_bridge():
    # kappa = 1/0.03 - 3 = 30 1/m, past pi / (2 L) = 20.4 1/m
    with pytest.raises(GraspError, match="cannot wrap"):
        plan_grasp(circle(0.03), [0, 0, 0], 0.0)


def test_grasp_pose_in_collision_with_an_obstacle():
    # pushing along +x puts the bridge at x = -0.152 +- 0.005 behind a 0.1 m disc; a box there
    box = Polygon([(-0.2, -0.02), (-0.15, -0.02), (-0.15, 0.02), (-0.2, 0.02)])
    with pytest.raises(GraspError, match="approach configuration .* collides with an obstacle"):
        plan_grasp(circle(0.1), [0, 0, 0], 0.0, obstacles=[box])
    plan_grasp(circle(0.1), [0, 0, 0], math.pi, obstacles=[box])  # the other side is free
