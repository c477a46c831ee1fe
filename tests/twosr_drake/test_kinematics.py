"""Hybrid kinematics J(q, s) and the wheel map against finite differences of the geometry, the
cardioid rate law written out here (paper eq. 2-4) and the exact-geometry body pose with the
stationary LU's segment end held fixed (paper section 3.1.2)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twosr_drake.geometry import robot_geometry
from twosr_drake.kinematics import (
    StiffnessMode,
    applied_command,
    jacobian,
    wheel_map,
    wheel_velocities,
)
from twosr_drake.params import ActuatorEfficiency, RobotParams

MODES = ["00", "10", "01", "11"]
SOFT_COLUMNS = [("10", 3), ("10", 4), ("01", 3), ("01", 4), ("11", 3), ("11", 4)]
N_CONFIGS = 240


@pytest.fixture(scope="module")
def configs(ref):
    return ref.random_configurations(np.random.default_rng(20240601), N_CONFIGS)


def test_configurations_cover_zero_and_the_limits(configs, ref):
    kappas = np.array([q[3:5] for q in configs]).ravel()
    assert len(configs) >= 200
    assert np.any(kappas == 0.0)
    assert np.any(kappas > ref.LIMIT * 0.999) and np.any(kappas < -ref.LIMIT * 0.999)


# --- poses of the parts, from robot_geometry -------------------------------------------------


def _parts(q):
    """Pose vectors [x, y, angle] of the body frame, both segment ends and both LUs."""
    g = robot_geometry(q)
    return {
        "body": np.array([q[0], q[1], q[2]]),
        "head_end": np.r_[g.segment_ends[0], g.segment_end_headings[0]],
        "tail_end": np.r_[g.segment_ends[1], g.segment_end_headings[1]],
        "head_lu": np.r_[g.lu_poses[0].center, g.lu_poses[0].theta],
        "tail_lu": np.r_[g.lu_poses[1].center, g.lu_poses[1].theta],
    }


def _part_rates(q, qdot, h=1e-6):
    """Central differences of every part's pose along q + qdot * t."""
    plus, minus = _parts(q + h * qdot), _parts(q - h * qdot)
    return {k: (plus[k] - minus[k]) / (2 * h) for k in plus}


HEAD_PARTS = ("head_end", "head_lu")
TAIL_PARTS = ("tail_end", "tail_lu")


@pytest.mark.parametrize("mode,col", SOFT_COLUMNS, ids=[f"{m}-v{c - 2}" for m, c in SOFT_COLUMNS])
def test_stationary_parts_by_finite_differences_of_geometry(configs, ref, mode, col):
    """Step q along J[:, col]: the LU that paper 3.1.2 keeps still (and its segment end) must not
    move, nor {B} for cardioid 1; everything else must move."""
    still_lu, body_still = ref.STATIONARY[(mode, col)]
    still = set(HEAD_PARTS if still_lu == 1 else TAIL_PARTS)
    if body_still:
        still.add("body")
    for q in configs:
        rates = _part_rates(q, jacobian(q, mode)[:, col])
        for name, rate in rates.items():
            if name in still:
                assert np.max(np.abs(rate)) < 1e-6, (mode, col, name, q, rate)
            else:
                assert np.linalg.norm(rate) > 1e-3, (mode, col, name, q, rate)


@pytest.mark.parametrize("col", [0, 1, 2])
def test_rigid_columns_move_the_robot_as_one_body(configs, col):
    """Mode 00: every part moves as a rigid body with the twist R(theta) u_r; shape unchanged."""
    for q in configs[:120]:
        jcol = jacobian(q, "00")[:, col]
        assert jcol[3] == 0.0 and jcol[4] == 0.0
        u = np.zeros(3)
        u[col] = 1.0
        c, s = math.cos(q[2]), math.sin(q[2])
        v_world = np.array([c * u[0] - s * u[1], s * u[0] + c * u[1]])
        omega = u[2]
        rates = _part_rates(q, jcol)
        parts = _parts(q)
        for name, rate in rates.items():
            r = parts[name][:2] - q[:2]
            expected = np.r_[v_world + omega * np.array([-r[1], r[0]]), omega]
            np.testing.assert_allclose(rate, expected, rtol=0, atol=1e-8, err_msg=name)


@pytest.mark.parametrize("mode", MODES)
def test_curvature_rows_follow_the_rate_law(configs, ref, mode):
    """kappa rows equal the cardioid rate law K_n (phi_n, rho_n = 2 r (1 - cos phi),
    K_n = pi / (L dphi rho)) with the signs and the mask of eq. 9."""
    for q in configs:
        jac = jacobian(q, mode)
        np.testing.assert_allclose(
            jac[3:5, 3:5], ref.curvature_rates(q, mode), rtol=1e-12, atol=1e-12
        )
        np.testing.assert_array_equal(jac[3:5, :3], 0.0)


def test_rate_law_numbers():
    """Spot values of K_n computed by hand from Table 1: at kappa = 0, phi_n is the middle of
    its range, and rho_1 = 2 * 0.021 * (1 - cos 3.145)."""
    params = RobotParams()
    q = np.zeros(5)
    k1 = math.pi / (0.077 * 1.45 * 2 * 0.021 * (1 - math.cos(3.145)))
    k2 = math.pi / (0.077 * 1.90 * 2 * 0.049 * (1 - math.cos(3.14)))
    assert jacobian(q, "10", params)[3, 3] == pytest.approx(-k1, rel=1e-12)
    assert jacobian(q, "10", params)[3, 4] == pytest.approx(k2, rel=1e-12)
    assert k1 == pytest.approx(335.0, rel=0.01) and k2 == pytest.approx(109.6, rel=0.01)


def test_soft_pose_rows_are_the_exact_geometry(configs, ref):
    """Change the curvature by dkappa (at the J rate) with the stationary LU's segment end pose
    held fixed, solve the body pose from the arc formula: J gives the same body displacement."""
    dt = 1e-6
    for q in configs:
        for mode, col in SOFT_COLUMNS:
            still_lu, body_still = ref.STATIONARY[(mode, col)]
            jcol = jacobian(q, mode)[:, col]
            if body_still:
                np.testing.assert_array_equal(jcol[:3], 0.0)
                continue
            j = still_lu
            dkappa = jcol[2 + j] * dt
            kappa = q[2 + j]
            displacement = (
                ref.body_with_end_fixed(q, j, kappa + dkappa)
                - ref.body_with_end_fixed(q, j, kappa - dkappa)
            ) / 2
            np.testing.assert_allclose(
                jcol[:3] * dt,
                displacement,
                rtol=1e-6,
                atol=1e-13,
                err_msg=f"{mode} col {col} q={q}",
            )
            # the orientation rule of paper §3.1: +L dk1 (head still), -L dk2 (tail still)
            assert jcol[2] == pytest.approx(ref.SIGMA[3 - j] * ref.L * jcol[2 + j], rel=1e-12)


@pytest.mark.parametrize("mode", MODES)
def test_whole_jacobian_against_independent_reference(configs, ref, mode):
    for q in configs:
        np.testing.assert_allclose(
            jacobian(q, mode), ref.reference_jacobian(q, mode), rtol=1e-9, atol=1e-9, err_msg=str(q)
        )


def test_paper_statements_per_mode(ref):
    """The issue's list: 10 with only v1 -> {B} still; only v2 -> head LU still; mirrored for 01;
    11 with only v1 -> tail LU still, only v2 -> head LU still; both curvatures at K_3."""
    rng = np.random.default_rng(7)
    for q in ref.random_configurations(rng, 30):
        v1, v2 = rng.uniform(-0.05, 0.05, 2)
        u1 = np.array([0, 0, 0, v1, 0.0])
        u2 = np.array([0, 0, 0, 0.0, v2])
        r = _part_rates(q, jacobian(q, "10") @ u1)
        assert np.allclose(r["body"], 0, atol=1e-12) and np.allclose(r["tail_lu"], 0, atol=1e-9)
        r = _part_rates(q, jacobian(q, "10") @ u2)
        assert np.allclose(r["head_lu"], 0, atol=1e-8)
        r = _part_rates(q, jacobian(q, "01") @ u2)
        assert np.allclose(r["body"], 0, atol=1e-12) and np.allclose(r["head_lu"], 0, atol=1e-9)
        r = _part_rates(q, jacobian(q, "01") @ u1)
        assert np.allclose(r["tail_lu"], 0, atol=1e-8)
        r = _part_rates(q, jacobian(q, "11") @ u1)
        assert np.allclose(r["tail_lu"], 0, atol=1e-8)
        r = _part_rates(q, jacobian(q, "11") @ u2)
        assert np.allclose(r["head_lu"], 0, atol=1e-8)
        # mode 11, both inputs: kappa_j rate = K_3(kappa_j)(v2 - v1); theta rate
        # L (K_3(kappa2) v1 + K_3(kappa1) v2)
        qdot = jacobian(q, "11") @ np.array([0, 0, 0, v1, v2])
        assert qdot[3] == pytest.approx(ref.K(q[3], 3) * (v2 - v1), rel=1e-12, abs=1e-15)
        assert qdot[4] == pytest.approx(ref.K(q[4], 3) * (v2 - v1), rel=1e-12, abs=1e-15)
        assert qdot[2] == pytest.approx(
            ref.L * (ref.K(q[4], 3) * v1 + ref.K(q[3], 3) * v2), rel=1e-12, abs=1e-15
        )
        # the sign rule: LU1 moving forward lowers curvature, LU2 raises it
        for mode in ("10", "11"):
            assert (jacobian(q, mode) @ np.array([0, 0, 0, 1.0, 0]))[3] < 0
            assert (jacobian(q, mode) @ np.array([0, 0, 0, 0, 1.0]))[3] > 0
        for mode in ("01", "11"):
            assert (jacobian(q, mode) @ np.array([0, 0, 0, 1.0, 0]))[4] < 0
            assert (jacobian(q, mode) @ np.array([0, 0, 0, 0, 1.0]))[4] > 0


def test_masks_of_eq9(configs):
    for q in configs[:50]:
        np.testing.assert_array_equal(jacobian(q, "00")[:, 3:], 0.0)
        for mode in ("10", "01", "11"):
            np.testing.assert_array_equal(jacobian(q, mode)[:, :3], 0.0)
        # a rigid segment's curvature row is zero
        np.testing.assert_array_equal(jacobian(q, "10")[4], 0.0)
        np.testing.assert_array_equal(jacobian(q, "01")[3], 0.0)


def test_cardioid_magnitudes_at_zero_curvature(ref):
    """Plausibility against the published rates: in cardioid 1 the moving segment end travels at
    about the LU speed; in cardioid 2 the body moves at |p_b_dot| ~ 0.33 |v|."""
    q = np.zeros(5)
    r = _part_rates(q, jacobian(q, "10") @ np.array([0, 0, 0, 1.0, 0]))
    assert np.linalg.norm(r["head_end"][:2]) == pytest.approx(1.0, rel=0.05)
    r = _part_rates(q, jacobian(q, "10") @ np.array([0, 0, 0, 0, 1.0]))
    assert np.linalg.norm(r["body"][:2]) == pytest.approx(0.33, rel=0.05)
    r = _part_rates(q, jacobian(q, "01") @ np.array([0, 0, 0, 1.0, 0]))
    assert np.linalg.norm(r["body"][:2]) == pytest.approx(0.33, rel=0.05)


def test_stiffness_inputs_are_equivalent():
    q = np.array([0.1, 0.2, 0.3, 4.0, -7.0])
    for label, vec, mode in (
        ("00", [0, 0], StiffnessMode.RIGID),
        ("10", [1, 0], StiffnessMode.HEAD_SOFT),
        ("01", [0, 1], StiffnessMode.TAIL_SOFT),
        ("11", [1, 1], StiffnessMode.BOTH_SOFT),
    ):
        assert StiffnessMode.from_stiffness(label) == mode
        assert StiffnessMode.from_stiffness(vec) == mode
        assert mode.label == label and list(mode.stiffness) == vec
        np.testing.assert_array_equal(jacobian(q, label), jacobian(q, vec))
        np.testing.assert_array_equal(jacobian(q, label), jacobian(q, mode))
    assert StiffnessMode.from_stiffness([0.7, 0.2]) == StiffnessMode.HEAD_SOFT
    with pytest.raises(ValueError, match="00, 10, 01, 11"):
        StiffnessMode.from_stiffness("12")


# --- wheels ----------------------------------------------------------------------------------


def _body_frame(points, q):
    c, s = math.cos(q[2]), math.sin(q[2])
    return (np.asarray(points) - q[:2]) @ np.array([[c, -s], [s, c]])


def test_rigid_wheel_rows_from_wheel_positions_in_body_frame(configs, ref):
    """Rigid rows [cos b, sin b, x sin b - y cos b, 0, 0] / r_w with (x, y), b in {B}."""
    for q in configs:
        g = ref.geometry(q)
        pos = _body_frame(g["wheels"], q)
        beta = g["drive"] - q[2]
        rows = np.zeros((4, 5))
        rows[:, 0] = np.cos(beta)
        rows[:, 1] = np.sin(beta)
        rows[:, 2] = pos[:, 0] * np.sin(beta) - pos[:, 1] * np.cos(beta)
        rows /= ref.WHEEL_RADIUS
        np.testing.assert_allclose(wheel_map(q, "00"), rows, rtol=0, atol=1e-12)


def test_straight_rigid_wheel_numbers():
    """Straight robot: head w1 sits at (-0.1575, -0.021) and drives along +y_B; v_y = 0.01 m/s
    gives 1 rad/s on the two wheels with drive +-pi/2, 0 on the others."""
    w = wheel_velocities(np.zeros(5), "00", [0, 0.01, 0, 0, 0])
    np.testing.assert_allclose(w, [1.0, 0.0, -1.0, 0.0], rtol=0, atol=1e-12)
    w = wheel_velocities(np.zeros(5), "00", [0.01, 0, 0, 0, 0])
    np.testing.assert_allclose(w, [0.0, -1.0, 0.0, -1.0], rtol=0, atol=1e-12)
    # omega = 1: head w1 at x = -0.1575 moves along -y_B = against its drive direction +y_B
    w = wheel_velocities(np.zeros(5), "00", [0, 0, 1.0, 0, 0])
    np.testing.assert_allclose(w[[0, 2]], [-15.75, -15.75], rtol=0, atol=1e-9)


@pytest.mark.parametrize("mode", MODES)
def test_wheel_speeds_are_contact_point_velocities_along_drive(configs, ref, mode):
    """w_i = d_i . d(wheel point)/dt / r_w, finite differences of robot_geometry along q + J u dt."""
    rng = np.random.default_rng(99)
    h = 1e-6
    for q in configs:
        u = rng.uniform(-0.05, 0.05, 5)
        u[2] = rng.uniform(-0.7, 0.7)
        qdot = jacobian(q, mode) @ u
        g0 = robot_geometry(q)
        fd = (
            robot_geometry(q + h * qdot).wheel_positions
            - robot_geometry(q - h * qdot).wheel_positions
        ) / (2 * h)
        drive = np.stack([np.cos(g0.wheel_drive_angles), np.sin(g0.wheel_drive_angles)], axis=1)
        expected = np.sum(drive * fd, axis=1) / ref.WHEEL_RADIUS
        np.testing.assert_allclose(
            wheel_velocities(q, mode, u), expected, rtol=1e-6, atol=1e-7, err_msg=str(q)
        )


@pytest.mark.parametrize("mode,col", SOFT_COLUMNS, ids=[f"{m}-v{c - 2}" for m, c in SOFT_COLUMNS])
def test_stationary_lu_wheels_do_not_turn(configs, ref, mode, col):
    still_lu, _ = ref.STATIONARY[(mode, col)]
    still = [0, 1] if still_lu == 1 else [2, 3]
    moving = [2, 3] if still_lu == 1 else [0, 1]
    for q in configs:
        u = np.zeros(5)
        u[col] = 0.03
        w = wheel_velocities(q, mode, u)
        np.testing.assert_allclose(w[still], 0.0, rtol=0, atol=1e-9)
        assert np.max(np.abs(w[moving])) > 1e-2


# --- applied command: efficiency and the chain stop -----------------------------------------


def test_applied_command_efficiency_scales_inputs():
    params = RobotParams(efficiency=ActuatorEfficiency(rigid=[0.42, 0.54, 0.59], soft=[0.2, 0.3]))
    u = np.array([0.1, -0.2, 0.3, 0.04, -0.05])
    np.testing.assert_allclose(
        applied_command(np.zeros(5), "11", u, params), u * [0.42, 0.54, 0.59, 0.2, 0.3], rtol=1e-15
    )
    np.testing.assert_array_equal(applied_command(np.zeros(5), "11", u), u)


def test_applied_command_blocks_only_the_input_pushing_into_the_stop(ref):
    lim = RobotParams().curvature_limit_per_m
    assert lim == pytest.approx(ref.LIMIT, rel=1e-15)
    q = np.array([0, 0, 0, lim, 0.0])
    # mode 10: v1 < 0 raises kappa1 -> blocked; v1 > 0 lowers it -> passes
    np.testing.assert_array_equal(applied_command(q, "10", [0, 0, 0, -0.02, 0]), 0.0)
    np.testing.assert_array_equal(applied_command(q, "10", [0, 0, 0, 0.02, 0]), [0, 0, 0, 0.02, 0])
    # v2 > 0 raises kappa1 in mode 10 -> blocked
    np.testing.assert_array_equal(applied_command(q, "10", [0, 0, 0, 0, 0.02]), 0.0)
    q = np.array([0, 0, 0, 0.0, -lim])
    # mode 01: v2 < 0 lowers kappa2 -> blocked at the lower stop; v1 > 0 too
    np.testing.assert_array_equal(applied_command(q, "01", [0, 0, 0, 0, -0.02]), 0.0)
    np.testing.assert_array_equal(applied_command(q, "01", [0, 0, 0, 0.02, 0]), 0.0)
    np.testing.assert_array_equal(
        applied_command(q, "01", [0, 0, 0, -0.02, 0.02]), [0, 0, 0, -0.02, 0.02]
    )
    # rigid commands pass at the stop
    np.testing.assert_array_equal(
        applied_command(q, "00", [0.1, 0, 0.2, 0, 0]), [0.1, 0, 0.2, 0, 0]
    )


@pytest.mark.parametrize("mode", list(StiffnessMode))
def test_autodiff_and_symbolic_kinematics_match_the_float_ones(mode):
    """The polynomial arc functions of the non-float path against geometry's exact ones, and
    the AutoDiffXd gradient of J u against central differences."""
    from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
    from pydrake.symbolic import Variable

    params = RobotParams()
    rng = np.random.default_rng(40 + int(mode))
    limit = params.curvature_limit_per_m
    q_vars = np.array([Variable(f"q{i}") for i in range(5)])
    with np.errstate(invalid="ignore"):  # numpy's object loops flag pydrake's symbolic ops
        j_sym, w_sym = jacobian(q_vars, mode, params), wheel_map(q_vars, mode, params)
    for _ in range(5):
        q = np.r_[rng.uniform(-1, 1, 2), rng.uniform(-3, 3), rng.uniform(-limit, limit, 2)]
        env = dict(zip(q_vars, q))
        evaluate = np.vectorize(
            lambda e, env=env: e.Evaluate(env) if hasattr(e, "Evaluate") else float(e),
            otypes=[float],
        )
        np.testing.assert_allclose(evaluate(j_sym), jacobian(q, mode, params), atol=1e-10)
        np.testing.assert_allclose(evaluate(w_sym), wheel_map(q, mode, params), atol=1e-8)
        u = rng.uniform(-0.05, 0.05, 5)
        q_ad = InitializeAutoDiff(q).flatten()
        qdot = jacobian(q_ad, mode, params) @ u
        np.testing.assert_allclose(
            ExtractValue(qdot).ravel(), jacobian(q, mode, params) @ u, atol=1e-14
        )
        h = 1e-6
        fd = np.column_stack(
            [
                (jacobian(q + h * e, mode, params) @ u - jacobian(q - h * e, mode, params) @ u)
                / (2 * h)
                for e in np.eye(5)
            ]
        )
        np.testing.assert_allclose(ExtractGradient(qdot), fd, atol=1e-7)
