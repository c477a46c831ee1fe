"""End to end: the closed loop drives the VMMP plan of the heart scenarios to the goal.

Each run is the whole diagram (station, FSM, M&M controller, mode-switched MPC, VMMP source)
for up to the scenario's own time budget (900 s, the paper's trials took 2.5-11 min). The
checks read only the log and the scenario: the goal from the scenario file, w_max from the
parameters, collisions of the wheel-inclusive footprint against the un-inflated obstacles and
the walls with shapely (tests/independent_checks.py, not the planner's clearance code).

heart_1 crosses its sharp corner with the execution stage's rigid shortcuts (the straight robot
carried from one fitted pose to one 14 samples ahead), found only when following every fitted
sample finds no sequence.
"""

from __future__ import annotations


import numpy as np
import pytest
from independent_checks import assert_goal_reached, assert_log_clear

from twosr_drake.diagrams.simulation import simulate

HEARTS = ["heart_1", "heart_2", "heart_3", "heart_4"]


@pytest.fixture(scope="module")
def runs(heart_plans):
    return {name: (scenario, simulate(scenario, plan=plan))
            for name, (scenario, plan) in heart_plans.items()}


@pytest.mark.parametrize("name", HEARTS)
def test_reaches_the_goal_within_the_budget(runs, name):
    scenario, log = runs[name]
    assert_goal_reached(log, scenario)


@pytest.mark.parametrize("name", HEARTS)
def test_wheels_within_limits_and_still_during_transitions(runs, name):
    scenario, log = runs[name]
    w_max = scenario.params.robot.wheel_speed_limit_rad_s
    assert np.abs(log.wheel_velocities).max() <= w_max * (1 + 1e-6)
    moving = np.abs(log.wheel_velocities).max(axis=1) > 1e-9
    assert moving.any()
    assert not np.any(moving & (log.transition_in_progress[:, 0] > 0.5))
    # Few transitions: the paper's trials needed 2-10 phase changes per segment.
    assert np.all(log.stiffness_transitions() <= 12)


@pytest.mark.parametrize("name", HEARTS)
def test_moving_robot_never_touches_an_obstacle(runs, name):
    # At every logged sample while the wheels turn, the footprint with its wheels keeps a
    # clearance > 0 to every obstacle, the heart and the walls.
    scenario, log = runs[name]
    assert assert_log_clear(log, scenario) > 0.0
