"""Forward geometry (twosr_drake.geometry) against paper §3.1 and an independent
implementation (tests/conftest.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from twosr_drake.geometry import (
    control_points,
    control_points_jacobian,
    footprint_polygon,
    robot_geometry,
)
from twosr_drake.params import RobotParams


def _body_frame(points, q):
    """World points -> {B} coordinates."""
    c, s = math.cos(q[2]), math.sin(q[2])
    r = np.array([[c, -s], [s, c]])
    return (np.asarray(points) - q[:2]) @ r


def test_straight_robot_lu_centres_and_length():
    g = robot_geometry(np.zeros(5))
    np.testing.assert_allclose(g.lu_poses[0].center, [-0.130, -0.021], rtol=0, atol=1e-12)
    np.testing.assert_allclose(g.lu_poses[1].center, [0.130, -0.021], rtol=0, atol=1e-12)
    assert g.lu_poses[0].theta == 0.0 and g.lu_poses[1].theta == 0.0
    np.testing.assert_allclose(g.segment_ends, [[-0.077, 0.0], [0.077, 0.0]], rtol=0, atol=1e-15)
    np.testing.assert_allclose(g.connector_ends, [[-0.109, 0.0], [0.109, 0.0]], rtol=0, atol=1e-15)
    # tip to tip 2 (L + 0.032 + a) = 0.302 m, as control points and as the footprint's extent
    np.testing.assert_allclose(
        np.linalg.norm(g.control_points[2] - g.control_points[0]), 0.302, rtol=0, atol=1e-12
    )
    # With the wheels: head w1 at x = -0.130 - 0.0275, 6 mm thick across x, so the footprint
    # reaches 0.1635 m each way; head w2 at y = -0.021 - 0.0275 reaches down to -0.0545; the
    # bridge (10 mm wide) is the top at +0.005.
    np.testing.assert_allclose(
        g.footprint().bounds, [-0.1635, -0.0545, 0.1635, 0.005], rtol=0, atol=1e-9
    )
    assert RobotParams().tip_to_tip_m == pytest.approx(0.302, abs=1e-12)


def test_straight_robot_in_body_frame_at_any_pose():
    q = np.array([0.3, -0.2, 1.1, 0.0, 0.0])
    g = robot_geometry(q)
    local = _body_frame([p.center for p in g.lu_poses], q)
    np.testing.assert_allclose(local, [[-0.130, -0.021], [0.130, -0.021]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        _body_frame(g.control_points, q),
        [[-0.151, 0.0], [0.0, 0.0], [0.151, 0.0]],
        rtol=0,
        atol=1e-12,
    )


def test_control_points_151_mm_from_middle_when_straight():
    cp = control_points(np.array([0.1, 0.2, -0.4, 0.0, 0.0]))
    np.testing.assert_allclose(
        np.linalg.norm(cp - cp[1], axis=1), [0.151, 0.0, 0.151], rtol=0, atol=1e-12
    )


def test_limits_and_parameters_defaults():
    p = RobotParams()
    assert p.curvature_limit_per_m == pytest.approx(20.40, abs=0.01)
    assert p.curvature_limit_per_m * p.segment_length_m == pytest.approx(math.pi / 2)


def test_against_independent_geometry(ref):
    rng = np.random.default_rng(11)
    for q in ref.random_configurations(rng, 300):
        g = robot_geometry(q)
        r = ref.geometry(q)
        np.testing.assert_allclose(g.segment_ends, r["ends"], rtol=0, atol=1e-13)
        np.testing.assert_allclose(g.segment_end_headings, r["headings"], rtol=0, atol=1e-13)
        np.testing.assert_allclose(g.connector_ends, r["connectors"], rtol=0, atol=1e-13)
        np.testing.assert_allclose([p.center for p in g.lu_poses], r["centers"], rtol=0, atol=1e-13)
        np.testing.assert_allclose([p.theta for p in g.lu_poses], r["headings"], rtol=0, atol=1e-13)
        # LU orientations: head theta - kappa1 L, tail theta + kappa2 L
        assert g.lu_poses[0].theta == pytest.approx(q[2] - q[3] * ref.L, abs=1e-13)
        assert g.lu_poses[1].theta == pytest.approx(q[2] + q[4] * ref.L, abs=1e-13)
        np.testing.assert_allclose(g.wheel_positions, r["wheels"], rtol=0, atol=1e-13)
        np.testing.assert_allclose(g.wheel_drive_angles, r["drive"], rtol=0, atol=1e-13)
        np.testing.assert_allclose(g.control_points, r["control"], rtol=0, atol=1e-13)
        np.testing.assert_allclose(control_points(q), r["control"], rtol=0, atol=1e-13)


def test_positive_curvature_turns_counter_clockwise_head_to_tail():
    g = robot_geometry(np.array([0.0, 0.0, 0.0, 10.0, 10.0]))
    # walking head -> tail the path turns left, so its centre of curvature is at +y and both
    # segment ends bend towards it; the head end's tangent points down, the tail end's up.
    assert g.segment_ends[0][1] > 0 and g.segment_ends[1][1] > 0
    assert g.segment_end_headings[0] < 0 < g.segment_end_headings[1]
    g = robot_geometry(np.array([0.0, 0.0, 0.0, -10.0, -10.0]))
    assert g.segment_ends[0][1] < 0 and g.segment_ends[1][1] < 0


def test_arc_points_lie_on_a_circle(ref):
    """Every centreline sample of a bent segment is 1/|kappa| from the arc's centre."""
    q = np.array([0.2, 0.1, 0.7, 13.0, -6.0])
    g = robot_geometry(q, arc_samples=17)
    pts = g.centerline[1:-1]  # both arcs, without the connector ends
    head, tail = pts[:17], pts[16:]
    for kappa, arc in ((q[3], head), (q[4], tail)):
        centre = q[:2] + ref.n(q[2]) / kappa
        np.testing.assert_allclose(
            np.linalg.norm(arc - centre, axis=1), 1 / abs(kappa), rtol=0, atol=1e-12
        )
    # arc length of each polyline approaches L
    for arc in (head, tail):
        assert np.sum(np.linalg.norm(np.diff(arc, axis=0), axis=1)) == pytest.approx(
            ref.L, rel=1e-3
        )


@pytest.mark.parametrize("segment", [1, 2])
def test_exact_and_continuous_at_zero_curvature(ref, segment):
    base = np.array([0.05, -0.03, 0.6, 0.0, 0.0])
    g0 = robot_geometry(base)
    tiny = 1e-9
    q = base.copy()
    q[2 + segment] = tiny
    g = robot_geometry(q)
    sigma = ref.SIGMA[segment]
    # tiny-kappa closed form: E = p + sigma L t + (kappa L^2 / 2) n - sigma kappa^2 L^3 / 6 t
    th = base[2]
    expected = (
        base[:2]
        + sigma * ref.L * ref.t(th)
        + tiny * ref.L**2 / 2 * ref.n(th)
        - sigma * tiny**2 * ref.L**3 / 6 * ref.t(th)
    )
    np.testing.assert_allclose(g.segment_ends[segment - 1], expected, rtol=0, atol=1e-17)
    # continuous: moves by O(kappa) from kappa = 0, no blow-up
    diff = g.segment_ends[segment - 1] - g0.segment_ends[segment - 1]
    np.testing.assert_allclose(diff, tiny * ref.L**2 / 2 * ref.n(th), rtol=0, atol=1e-17)
    assert np.all(np.isfinite(g.wheel_positions))
    np.testing.assert_allclose(g.wheel_positions, g0.wheel_positions, rtol=0, atol=1e-9)
    np.testing.assert_allclose(g.centerline, g0.centerline, rtol=0, atol=1e-9)


def test_smooth_across_the_series_switch(ref):
    """A sweep of kappa over 12 decades, both signs, matches the reference everywhere."""
    for kappa in np.concatenate(
        [
            np.logspace(-12, math.log10(ref.LIMIT), 200),
            -np.logspace(-12, math.log10(ref.LIMIT), 200),
        ]
    ):
        q = np.array([0.0, 0.0, 0.3, kappa, -kappa])
        g = robot_geometry(q)
        r = ref.geometry(q)
        np.testing.assert_allclose(g.segment_ends, r["ends"], rtol=0, atol=1e-14)
        np.testing.assert_allclose(g.control_points, r["control"], rtol=0, atol=1e-14)


def _fd_control_points(q, h=1e-6):
    jac = np.zeros((3, 2, 5))
    for k in range(5):
        dq = np.zeros(5)
        dq[k] = h
        jac[:, :, k] = (control_points(q + dq) - control_points(q - dq)) / (2 * h)
    return jac


def test_control_points_jacobian_against_finite_differences(ref):
    rng = np.random.default_rng(5)
    for q in ref.random_configurations(rng, 200):
        np.testing.assert_allclose(
            control_points_jacobian(q), _fd_control_points(q), rtol=0, atol=1e-8
        )


def test_control_points_jacobian_straight_closed_form():
    """Straight robot at theta = 0: d(tail point)/dtheta = (0, 0.151), d/dkappa2 = (0, L^2/2 + L*0.074)."""
    jac = control_points_jacobian(np.zeros(5))
    np.testing.assert_allclose(jac[2, :, 2], [0.0, 0.151], rtol=0, atol=1e-15)
    np.testing.assert_allclose(jac[0, :, 2], [0.0, -0.151], rtol=0, atol=1e-15)
    np.testing.assert_allclose(
        jac[2, :, 4], [0.0, 0.077**2 / 2 + 0.077 * 0.074], rtol=0, atol=1e-15
    )
    # head point: E1 = p - L t + kappa1 L^2/2 n, end heading theta - kappa1 L, point E1 - 0.074 t
    np.testing.assert_allclose(
        jac[0, :, 3], [0.0, 0.077**2 / 2 + 0.077 * 0.074], rtol=0, atol=1e-15
    )
    np.testing.assert_allclose(jac[:, :, :2], np.broadcast_to(np.eye(2), (3, 2, 2)), rtol=0, atol=0)


def test_footprint_valid_and_plausible(ref):
    p = RobotParams()
    a, w = ref.LU_SIDE, p.bridge_width_m
    # the wheels (20 x 12 mm each) lie outside the LU squares, 0.5 mm off them at most
    squares = 2 * a * a + 4 * 2 * ref.WHEEL_RADIUS * ref.WHEEL_THICKNESS
    bridge = (2 * ref.L + 2 * ref.CONNECTOR) * w
    straight = robot_geometry(np.zeros(5)).footprint()
    assert isinstance(straight, Polygon) and straight.is_valid
    assert squares + 0.9 * bridge <= straight.area <= squares + bridge + w * w
    rng = np.random.default_rng(3)
    for q in ref.random_configurations(rng, 60):
        g = robot_geometry(q)
        fp = g.footprint()
        assert fp.is_valid and isinstance(fp, Polygon), q
        assert squares + 0.8 * bridge <= fp.area <= squares + bridge + w * w, (q, fp.area)
        for lu in g.lu_polygons():
            assert lu.is_valid and lu.area == pytest.approx(a * a, rel=1e-12)
        r = ref.geometry(q)
        for wheel, corners in zip(g.wheel_polygons(), r["wheel_boxes"]):
            assert fp.buffer(1e-12).contains(wheel)
            assert wheel.symmetric_difference(Polygon(corners)).area < 1e-15
        for c in r["centers"]:
            assert fp.contains(Point(c))
        assert fp.contains(Point(q[:2]))
        # the end control points are LU corners: on the outline
        for c in r["control"][[0, 2]]:
            assert fp.distance(Point(c)) < 1e-9 and fp.buffer(1e-9).contains(Point(c))
        # the LU squares are centred at the LU centres, turned by the LU orientation
        for j in range(2):
            corners = g.lu_corners[j]
            np.testing.assert_allclose(corners.mean(axis=0), r["centers"][j], rtol=0, atol=1e-13)
            edge = corners[1] - corners[0]
            angle_error = math.atan2(edge[1], edge[0]) - r["headings"][j]
            assert abs((angle_error + math.pi) % (2 * math.pi) - math.pi) < 1e-12
            assert np.linalg.norm(edge) == pytest.approx(a, rel=1e-12)


def test_robot_geometry_rejects_wrong_shape():
    with pytest.raises(ValueError, match="5 entries"):
        robot_geometry(np.zeros(4))


def test_wheels_stick_out_of_the_lu_squares_by_up_to_12_5_mm(ref):
    # Issue 8: the omni-wheels reach 6.5 + 6 = 12.5 mm beyond their LU square (head w1 centre
    # 27.5 mm from the LU centre, 12 mm thick, the square's half side 21 mm), at any q, and the
    # footprint covers them.
    rng = np.random.default_rng(11)
    for q in ref.random_configurations(rng, 20):
        g, r = robot_geometry(q), ref.geometry(q)
        fp = footprint_polygon(q)
        beyond = max(
            Point(c).distance(Polygon(g.lu_corners[k // 2]))
            for k, box in enumerate(r["wheel_boxes"])
            for c in box
        )
        assert beyond == pytest.approx(0.0125, abs=1e-12)
        for box in r["wheel_boxes"]:
            assert fp.buffer(1e-12).contains(Polygon(box))


def test_interpolated_configurations_move_no_body_point_more_than_the_step(ref):
    # Between two consecutive samples no footprint vertex (LU and wheel corners, control
    # points) moves more than the step, measured on the geometry; the waypoints are kept.
    from twosr_drake.geometry import interpolate_configurations

    rng = np.random.default_rng(5)
    waypoints = np.vstack([ref.random_configurations(rng, 6)])
    waypoints[:, :2] = rng.uniform(-0.2, 0.2, (6, 2))
    step = 0.005
    dense = interpolate_configurations(waypoints, RobotParams(), step)
    for w in waypoints:
        assert np.min(np.abs(dense - w).max(axis=1)) < 1e-12

    def points(q):
        r = ref.geometry(q)
        g = robot_geometry(q)
        return np.vstack(
            [g.lu_corners.reshape(-1, 2), np.asarray(r["wheel_boxes"]).reshape(-1, 2), r["control"]]
        )

    moves = [
        np.linalg.norm(points(b) - points(a), axis=1).max() for a, b in zip(dense[:-1], dense[1:])
    ]
    assert max(moves) <= step * (1 + 1e-9)
    assert max(moves) > 0.5 * step  # not needlessly dense


def test_scalar_arc_terms_are_the_array_functions():
    from twosr_drake.geometry import arc_c, arc_c_prime, arc_s, arc_s_prime, arc_terms

    for phi in (0.0, 1e-7, -5e-4, 9.99e-4, 1e-3, -0.3, 1.2, -np.pi / 2):
        arrays = [f(np.array([phi]))[0] for f in (arc_s, arc_c, arc_s_prime, arc_c_prime)]
        np.testing.assert_allclose(arc_terms(phi), arrays, rtol=1e-13, atol=1e-15)
    # and the closed forms themselves at a large angle
    phi = 1.2
    np.testing.assert_allclose(arc_terms(phi)[:2], [np.sin(phi) / phi, (1 - np.cos(phi)) / phi])
