"""Closed loop on an open floor: seeded random reachable targets, no-shape targets, angle wrap.

Each run is the full diagram (plant + thermal bridge + FSM + M&M controller + MPC). The checks
are made on the logged signals, independently of the controller's own bookkeeping.
"""

import math

import numpy as np
import pytest

from twosr_drake.diagrams.simulation import simulate
from twosr_drake.geometry import wrap_angle
from twosr_drake.scenario import Goal, Scenario, Workspace

TIME_BUDGET_S = 480.0
"""Budget of one run: the slowest case (both segments reshaped one after the other, melt from
ambient ~48 s, solidify ~51/74 s, plus driving) takes about 3-4 simulated minutes."""

SHAPE_KINDS = ("none", "head", "tail", "both")


def random_target(seed: int):
    """A reachable target from the straight robot at the origin: pose within 0.5 m, shape by kind."""
    rng = np.random.default_rng(seed)
    kind = SHAPE_KINDS[seed % len(SHAPE_KINDS)]
    radius, angle = 0.5 * np.sqrt(rng.uniform()), rng.uniform(-np.pi, np.pi)
    kappa = np.zeros(2)
    for j, needed in enumerate((kind in ("head", "both"), kind in ("tail", "both"))):
        if needed:
            kappa[j] = rng.choice([-1.0, 1.0]) * rng.uniform(6.0, 15.0)
    return kind, [
        radius * np.cos(angle),
        radius * np.sin(angle),
        rng.uniform(-np.pi, np.pi),
        *kappa,
    ]


def _scenario(name, goal, q0=(0.0, 0.0, 0.0, 0.0, 0.0)):
    return Scenario(
        name=name,
        workspace=Workspace(-1.0, 1.0, -1.0, 1.0),
        initial_configuration=list(q0),
        goal=Goal(configuration=list(goal)),
        duration_s=TIME_BUDGET_S,
    )


def _check_invariants(log, scenario):
    w_max = scenario.params.robot.wheel_speed_limit_rad_s
    assert np.abs(log.wheel_velocities).max() <= w_max * (1 + 1e-6)
    moving = np.abs(log.wheel_velocities).max(axis=1) > 1e-9
    assert not np.any(moving & (log.transition_in_progress[:, 0] > 0.5)), (
        "the wheels turned while the FSM reported a transition"
    )
    np.testing.assert_array_equal(
        log.stiffness[moving],
        log.mode[moving],
        err_msg="the physical stiffness differed from the MPC's mode",
    )
    assert log.signals["solver_stats"][-1, 3] == 0, "an MPC solve failed"


def _check_reached(log, scenario):
    control = scenario.params.control
    q, goal = log.configuration[-1], np.asarray(scenario.goal.configuration)
    assert log.termination == "goal_reached", f"ended on {log.termination} at {log.time[-1]:.0f} s"
    assert np.linalg.norm(q[:2] - goal[:2]) <= control.position_tolerance_m
    assert abs(wrap_angle(q[2] - goal[2])) <= control.angle_tolerance_rad
    assert np.all(np.abs(q[3:] - goal[3:]) <= control.dkappa_min_per_m)


@pytest.mark.parametrize("seed", range(20))
def test_random_reachable_target_is_reached(seed):
    kind, goal = random_target(seed)
    scenario = _scenario(f"target_{seed}_{kind}", goal)
    log = simulate(scenario)
    _check_reached(log, scenario)
    _check_invariants(log, scenario)
    transitions = log.stiffness_transitions()
    # A segment whose shape must change melts and solidifies; one that need not, never does.
    for j, needed in enumerate((kind in ("head", "both"), kind in ("tail", "both"))):
        if needed:
            assert transitions[j] >= 2 and transitions[j] % 2 == 0
        else:
            assert transitions[j] == 0
    assert np.all(log.stiffness[-1] == 0), "the robot must end rigid"


def test_target_needing_no_shape_change_has_no_transition():
    scenario = _scenario("pose_only", [0.3, -0.2, 1.0, 0.0, 0.0])
    log = simulate(scenario)
    _check_reached(log, scenario)
    assert log.stiffness_transitions().tolist() == [0, 0]
    assert np.all(log.stiffness_request == 0)
    assert np.all(log.heater_duty == 0)
    assert np.all(log.fsm_state == 0), "both segments stay RIGID throughout"


def test_angle_error_is_wrapped_in_closed_loop():
    """From theta = -pi + 0.1 to pi - 0.1 the short way is -0.2 rad, not 2 pi - 0.2."""
    start, goal = -math.pi + 0.1, math.pi - 0.1
    scenario = _scenario("wrap", [0.0, 0.0, goal, 0.0, 0.0], q0=(0.0, 0.0, start, 0.0, 0.0))
    log = simulate(scenario)
    _check_reached(log, scenario)
    theta = np.unwrap(log.configuration[:, 2])
    assert np.max(np.abs(theta - start)) <= 0.2 + scenario.params.control.angle_tolerance_rad
