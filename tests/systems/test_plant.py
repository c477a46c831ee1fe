"""HybridKinematicPlant alone, fixed inputs, run through Drake's Simulator, against closed forms
and integrations written here (paper §2-3.1; the numbers typed in)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig

from twosr_drake.kinematics import jacobian
from twosr_drake.params import ActuatorEfficiency, RobotParams
from twosr_drake.systems.plant import HybridKinematicPlant

L = 0.077
LIMIT = math.pi / (2 * L)
CARDIOIDS = {1: (0.021, 2.42, 3.87), 2: (0.049, 2.19, 4.09), 3: (0.043, 1.73, 4.56)}
SIGMA = {1: -1.0, 2: 1.0}


def K(kappa, n):
    """Cardioid rate law, paper eq. 2-4."""
    r, lo, hi = CARDIOIDS[n]
    phi = lo + (hi - lo) * (0.5 - kappa * L / math.pi)
    return math.pi / (L * (hi - lo) * 2 * r * (1 - math.cos(phi)))


def end_pose(q, j):
    """Segment end E_j (closed form of paper §3.1, kappa != 0 here) and its heading."""
    theta, kappa, sigma = q[2], q[2 + j], SIGMA[j]
    th_j = theta + sigma * kappa * L
    if abs(kappa) < 1e-6:
        return np.asarray(q[:2]) + sigma * L * np.array([math.cos(theta), math.sin(theta)]), th_j
    off = np.array([math.sin(th_j) - math.sin(theta), math.cos(theta) - math.cos(th_j)]) / kappa
    return np.asarray(q[:2]) + off, th_j


def body_with_end_fixed(q, j, new_kappa):
    """Body pose after kappa_j -> new_kappa with segment end j's pose held fixed."""
    e, h = end_pose(q, j)
    theta = h - SIGMA[j] * new_kappa * L
    q_new = np.array([0.0, 0.0, theta, 0.0, 0.0])
    q_new[2 + j] = new_kappa
    off, _ = end_pose(q_new, j)
    return np.r_[e - off, theta]


def rk4(f, y0, t_end, dt):
    y = np.array(y0, dtype=float)
    n = int(round(t_end / dt))
    for _ in range(n):
        k1 = f(y)
        k2 = f(y + dt / 2 * k1)
        k3 = f(y + dt / 2 * k2)
        k4 = f(y + dt * k3)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return y


def make_sim(q0, u, s, params=None, accuracy=1e-11):
    plant = HybridKinematicPlant(params)
    sim = Simulator(plant)
    ApplySimulatorConfig(
        SimulatorConfig(
            integration_scheme="runge_kutta5",
            accuracy=accuracy,
            max_step_size=0.05,
            use_error_control=True,
        ),
        sim,
    )
    ctx = sim.get_mutable_context()
    # the chain-stop witnesses need an accuracy in the context to be isolated in time
    ctx.SetAccuracy(accuracy)
    ctx.SetContinuousState(np.asarray(q0, dtype=float))
    plant.GetInputPort("velocity_command").FixValue(ctx, np.asarray(u, dtype=float))
    plant.GetInputPort("stiffness").FixValue(ctx, np.asarray(s, dtype=float))
    log = []
    sim.set_monitor(
        lambda c: log.append((c.get_time(), c.get_continuous_state_vector().CopyToVector())) or None
    )
    sim.Initialize()
    return plant, sim, log


def run(q0, u, s, t_end, **kw):
    plant, sim, log = make_sim(q0, u, s, **kw)
    sim.AdvanceTo(t_end)
    q = plant.GetOutputPort("configuration").Eval(sim.get_context())
    return np.array(q), log, plant, sim


# --- ports -----------------------------------------------------------------------------------


def test_ports():
    plant = HybridKinematicPlant()
    ins = {
        plant.get_input_port(i).get_name(): plant.get_input_port(i).size()
        for i in range(plant.num_input_ports())
    }
    outs = {
        plant.get_output_port(i).get_name(): plant.get_output_port(i).size()
        for i in range(plant.num_output_ports())
    }
    assert ins == {"velocity_command": 5, "stiffness": 2}
    assert outs == {"configuration": 5, "wheel_velocities": 4}
    q0 = [0.1, 0.2, 0.3, 4.0, -5.0]
    plant = HybridKinematicPlant(initial_configuration=q0)
    ctx = plant.CreateDefaultContext()
    np.testing.assert_array_equal(plant.GetOutputPort("configuration").Eval(ctx), q0)


# --- rigid closed forms ----------------------------------------------------------------------


def _rigid_closed_form(q0, u, t):
    """Constant body twist: theta = theta0 + w t, p = p0 + int R(theta0 + w s) v ds."""
    vx, vy, w = u[:3]
    th0 = q0[2]
    if abs(w) < 1e-15:
        disp = t * np.array(
            [math.cos(th0) * vx - math.sin(th0) * vy, math.sin(th0) * vx + math.cos(th0) * vy]
        )
    else:
        # int_0^t R(th0 + w s) ds = (R(th0 + w t - pi/2) - R(th0 - pi/2)) / w
        def r(a):
            return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])

        disp = (r(th0 + w * t - math.pi / 2) - r(th0 - math.pi / 2)) / w @ np.array([vx, vy])
    return np.r_[q0[:2] + disp, th0 + w * t, q0[3:5]]


@pytest.mark.parametrize(
    "u",
    [
        [0.03, -0.02, 0.0, 0.0, 0.0],  # straight line
        [0.0, 0.0, 0.5, 0.0, 0.0],  # in-place rotation
        [0.04, 0.01, 0.3, 0.0, 0.0],  # circular arc
        [-0.05, 0.07, -0.7, 0.02, -0.03],  # soft inputs ignored when rigid
    ],
    ids=["line", "rotation", "arc", "soft-inputs-ignored"],
)
def test_rigid_motion_matches_closed_form(u):
    q0 = np.array([0.1, -0.2, 0.7, 5.0, -3.0])
    plant, sim, log = make_sim(q0, u, [0, 0])
    for t in (0.5, 1.7, 4.0):
        sim.AdvanceTo(t)
        q = sim.get_context().get_continuous_state_vector().CopyToVector()
        np.testing.assert_allclose(q, _rigid_closed_form(q0, u, t), rtol=0, atol=1e-8)
        assert q[3] == q0[3] and q[4] == q0[4]
    if u[0] == u[1] == 0.0:
        assert np.max([np.abs(x[:2] - q0[:2]).max() for _, x in log]) < 1e-12


def test_efficiency_scales_the_realized_motion():
    params = RobotParams(efficiency=ActuatorEfficiency(rigid=[0.5, 0.25, 0.1], soft=[1.0, 1.0]))
    q0 = np.zeros(5)
    u = [0.04, 0.02, 0.3, 0, 0]
    q, *_ = run(q0, u, [0, 0], 2.0, params=params)
    np.testing.assert_allclose(
        q, _rigid_closed_form(q0, [0.02, 0.005, 0.03], 2.0), rtol=0, atol=1e-8
    )


def test_rigid_wheel_velocities_output():
    """Straight robot, wheel rows [cos b, sin b, x sin b - y cos b] / r_w from the wheel
    positions in {B} of paper §3.1 (head w1 at (-0.1575, -0.021), drive pi/2, ...)."""
    pos = np.array([[-0.1575, -0.021], [-0.1195, -0.0485], [0.1575, -0.021], [0.1195, -0.048]])
    beta = np.array([math.pi / 2, math.pi, -math.pi / 2, math.pi])
    rows = (
        np.stack(
            [np.cos(beta), np.sin(beta), pos[:, 0] * np.sin(beta) - pos[:, 1] * np.cos(beta)],
            axis=1,
        )
        / 0.010
    )
    u = np.array([0.03, -0.04, 0.4, 0.0, 0.0])
    plant = HybridKinematicPlant()
    ctx = plant.CreateDefaultContext()
    ctx.SetContinuousState([0.3, -0.1, 2.0, 0.0, 0.0])
    plant.GetInputPort("velocity_command").FixValue(ctx, u)
    plant.GetInputPort("stiffness").FixValue(ctx, [0.0, 0.0])
    np.testing.assert_allclose(
        plant.GetOutputPort("wheel_velocities").Eval(ctx), rows @ u[:3], rtol=0, atol=1e-10
    )
    # at the chain stop a blocked soft input turns no wheel
    ctx.SetContinuousState([0.0, 0.0, 0.0, LIMIT, 0.0])
    plant.GetInputPort("velocity_command").FixValue(ctx, [0, 0, 0, -0.02, 0])
    plant.GetInputPort("stiffness").FixValue(ctx, [1.0, 0.0])
    np.testing.assert_array_equal(plant.GetOutputPort("wheel_velocities").Eval(ctx), 0.0)


# --- soft modes ------------------------------------------------------------------------------


def test_cardioid1_body_still_curvature_by_rate_law():
    """Mode 10, only v1: {B} and kappa2 do not move; kappa1 follows kappa_dot = -K_1 v1."""
    q0 = np.array([0.2, 0.1, -0.4, -3.0, 7.0])
    v1 = 0.01
    q, log, *_ = run(q0, [0, 0, 0, v1, 0], [1, 0], 1.0)
    kappa = rk4(lambda k: np.array([-K(k[0], 1) * v1]), [q0[3]], 1.0, 1e-4)[0]
    assert q[3] == pytest.approx(kappa, abs=1e-8)
    assert q[3] < q0[3] - 1.0  # it did move
    for _, x in log:
        np.testing.assert_array_equal(x[[0, 1, 2, 4]], q0[[0, 1, 2, 4]])


@pytest.mark.parametrize("mode,col", [("10", 4), ("01", 3)])
def test_cardioid2_stationary_lu_and_body_pose(mode, col):
    """Mode 10 only v2 (01 only v1): the LU next to the flexible segment stays put; the flexible
    curvature follows the cardioid-2 rate law; the body pose is the closed form with that LU's
    segment end fixed."""
    j = 1 if mode == "10" else 2  # the flexible segment, whose end is held
    q0 = np.array([-0.1, 0.3, 0.9, 4.0, -6.0])
    v = 0.01 if mode == "10" else -0.01
    u = np.zeros(5)
    u[col] = v
    t_end = 0.8
    q, log, *_ = run(q0, u, [1, 0] if mode == "10" else [0, 1], t_end)
    sign = 1.0 if mode == "10" else -1.0  # kappa1_dot = K_2 v2 ; kappa2_dot = -K_2 v1
    kappa = rk4(lambda k: np.array([sign * K(k[0], 2) * v]), [q0[2 + j]], t_end, 1e-4)[0]
    assert q[2 + j] == pytest.approx(kappa, abs=1e-8)
    assert abs(q[2 + j] - q0[2 + j]) > 0.5
    assert q[5 - j] == q0[5 - j]  # the rigid segment
    np.testing.assert_allclose(q[:3], body_with_end_fixed(q0, j, q[2 + j]), rtol=0, atol=1e-9)
    e0, h0 = end_pose(q0, j)
    for _, x in log:
        e, h = end_pose(x, j)
        np.testing.assert_allclose(np.r_[e, h], np.r_[e0, h0], rtol=0, atol=1e-9)


def test_both_soft_against_rk4_of_the_jacobian():
    """Mode 11 with both inputs: the plant's trajectory equals a fine RK4 of q_dot = J(q, 11) u,
    and the curvatures follow kappa_j_dot = K_3(kappa_j)(v2 - v1) (independent scalar RK4s)."""
    q0 = np.array([0.05, -0.05, 0.3, 2.0, -4.0])
    u = np.array([0.0, 0.0, 0.0, -0.006, 0.01])
    t_end = 0.6
    q, *_ = run(q0, u, [1, 1], t_end)
    expected = rk4(lambda y: jacobian(y, "11") @ u, q0, t_end, 5e-4)
    np.testing.assert_allclose(q, expected, rtol=0, atol=1e-8)
    dv = u[4] - u[3]
    for j in (1, 2):
        kappa = rk4(lambda k: np.array([K(k[0], 3) * dv]), [q0[2 + j]], t_end, 1e-4)[0]
        assert q[2 + j] == pytest.approx(kappa, abs=1e-8)


@pytest.mark.parametrize(
    "s,u",
    [
        ([1, 0], [0.05, -0.02, 0.4, 0.03, -0.04]),
        ([0, 1], [0.05, -0.02, 0.4, 0.03, -0.04]),
        ([0, 0], [0.05, -0.02, 0.4, 0.03, -0.04]),
    ],
)
def test_rigid_segment_curvature_never_changes(s, u):
    q0 = np.array([0.0, 0.0, 0.2, 6.0, -9.0])
    q, log, *_ = run(q0, u, s, 2.0, accuracy=1e-6)
    for _, x in log:
        if s[0] == 0:
            assert x[3] == q0[3]
        if s[1] == 0:
            assert x[4] == q0[4]
    if s == [1, 0]:
        assert q[3] != q0[3]


# --- the cable-chain stop --------------------------------------------------------------------


def _time_to_reach(kappa0, target, rate, n=20000):
    """t = int dkappa / kappa_dot(kappa) (trapezoid on a fine grid)."""
    ks = np.linspace(kappa0, target, n)
    inv = 1.0 / np.array([rate(k) for k in ks])
    return float(np.sum((inv[1:] + inv[:-1]) / 2 * np.diff(ks)))


def test_chain_stop_saturates_and_never_exceeds():
    """Mode 10, v1 < 0 raises kappa1 (cardioid 1): it reaches +pi/(2L) at the time the rate law
    predicts, stays there, never beyond; {B} stays put; reversing v1 leaves the stop."""
    q0 = np.array([0.0, 0.0, 0.0, 12.0, 0.0])
    v1 = -0.01
    t_hit = _time_to_reach(12.0, LIMIT, lambda k: -K(k, 1) * v1)
    assert 0.5 < t_hit < 3.0
    plant, sim, log = make_sim(q0, [0, 0, 0, v1, 0], [1, 0])
    sim.AdvanceTo(t_hit * 0.98)
    assert sim.get_context().get_continuous_state_vector()[3] < LIMIT - 1e-3
    sim.AdvanceTo(t_hit * 1.02)
    assert sim.get_context().get_continuous_state_vector()[3] == pytest.approx(LIMIT, abs=1e-12)
    sim.AdvanceTo(2 * t_hit)
    q = sim.get_context().get_continuous_state_vector().CopyToVector()
    assert q[3] == LIMIT  # clamped exactly onto the stop, not merely near it
    kappas = np.array([x[3] for _, x in log])
    # a step that ends on the witness may overshoot by round-off before the clamp event runs
    assert np.all(kappas <= LIMIT + 1e-12) and len(kappas) > 5
    np.testing.assert_array_equal(q[[0, 1, 2, 4]], 0.0)
    # leave the stop
    plant.GetInputPort("velocity_command").FixValue(sim.get_mutable_context(), [0, 0, 0, 0.01, 0])
    sim.AdvanceTo(2 * t_hit + 0.2)
    assert sim.get_context().get_continuous_state_vector()[3] < LIMIT - 0.1


def test_chain_stop_freezes_the_coupled_body_motion():
    """Mode 10, v2 > 0 raises kappa1 with the head LU still (cardioid 2): at the stop the body
    also stops, at the pose of the closed form with E1 fixed and kappa1 = +pi/(2L)."""
    q0 = np.array([0.1, 0.2, 0.3, 15.0, -2.0])
    t_hit = _time_to_reach(15.0, LIMIT, lambda k: K(k, 2) * 0.02)
    q, log, *_ = run(q0, [0, 0, 0, 0, 0.02], [1, 0], 1.5 * t_hit)
    assert q[3] == LIMIT
    np.testing.assert_allclose(q[:3], body_with_end_fixed(q0, 1, LIMIT), rtol=0, atol=1e-9)
    assert max(x[3] for _, x in log) <= LIMIT + 1e-12


@pytest.mark.parametrize(
    "s,u,index,bound",
    [
        ([0, 1], [0, 0, 0, 0, -0.02], 4, -LIMIT),  # cardioid 1 on the tail, lower stop
        ([1, 1], [0, 0, 0, 0.02, -0.02], 3, -LIMIT),  # both soft, kappa1 reaches its stop first
        ([1, 1], [0, 0, 0, -0.02, 0.02], 4, LIMIT),
    ],
)
def test_chain_stop_other_segments_and_sides(s, u, index, bound):
    q0 = np.array([0.0, 0.0, 0.0, -5.0, 5.0])
    n = 1 if s == [0, 1] else 3
    speed = 0.02 if n == 1 else 0.04
    slowest = max(
        _time_to_reach(
            k0, bound if k0 * bound < 0 else bound, lambda k: np.sign(bound) * K(k, n) * speed
        )
        for k0 in (-5.0, 5.0)
    )
    q, log, *_ = run(q0, u, s, 1.3 * slowest)
    assert q[index] == bound
    assert all(abs(x[3]) <= LIMIT + 1e-12 and abs(x[4]) <= LIMIT + 1e-12 for _, x in log)
    if s == [1, 1]:
        # each soft input bends both segments, so once one is at its stop the inputs pushing
        # it further are dropped and the other curvature freezes inside the limits too
        other = [x[7 - index] for t, x in log if t > 1.2 * slowest / 1.3]
        assert abs(other[-1]) < LIMIT - 1.0 and np.ptp(other) == 0.0


@pytest.mark.parametrize(
    "s, watched", [([0, 0], []), ([1, 0], [0, 1]), ([0, 1], [2, 3]), ([1, 1], [0, 1, 2, 3])]
)
def test_only_a_flexible_segments_stops_are_watched(s, watched):
    """A rigid segment's curvature cannot reach its stop: its witnesses are not evaluated
    (``watched`` indexes the witnesses of both segments soft: kappa1 upper, lower, kappa2
    upper, lower)."""
    plant = HybridKinematicPlant(RobotParams())
    context = plant.CreateDefaultContext()
    plant.GetInputPort("velocity_command").FixValue(context, np.zeros(5))
    plant.GetInputPort("stiffness").FixValue(context, np.ones(2))
    every = plant.GetWitnessFunctions(context)
    assert len(every) == 4
    plant.GetInputPort("stiffness").FixValue(context, np.array(s, dtype=float))
    got = plant.GetWitnessFunctions(context)
    assert len(got) == len(watched) and all(w is every[i] for w, i in zip(got, watched))


@pytest.mark.parametrize("s", [[0, 0], [1, 0], [0, 1], [1, 1]])
def test_held_wheels_move_nothing_and_the_linearization_still_sees_the_inputs(s):
    """u = 0 (a stiffness transition) gives zero rates and wheel speeds; the AutoDiffXd plant
    keeps the inputs' effect at u = 0 (its B matrix is the Jacobian of the mode times the
    gains, as in test_ports' mode checks)."""
    from pydrake.systems.primitives import Linearize

    plant = HybridKinematicPlant(RobotParams(), initial_configuration=[0.1, 0.2, 0.3, 4.0, -3.0])
    context = plant.CreateDefaultContext()
    plant.GetInputPort("velocity_command").FixValue(context, np.zeros(5))
    plant.GetInputPort("stiffness").FixValue(context, np.array(s, dtype=float))
    np.testing.assert_array_equal(plant.EvalTimeDerivatives(context).CopyToVector(), np.zeros(5))
    np.testing.assert_array_equal(
        plant.GetOutputPort("wheel_velocities").Eval(context), np.zeros(4)
    )
    params = RobotParams()
    gains = np.r_[params.efficiency.rigid, params.efficiency.soft]
    mode_jacobian = jacobian(np.array([0.1, 0.2, 0.3, 4.0, -3.0]), s, params)
    np.testing.assert_allclose(Linearize(plant, context).B(), mode_jacobian * gains, atol=1e-12)
