"""End to end on the pocket fields (scenarios/pocket_1..4.yaml, generated test fields of the
real kind, twosr_drake.planning.fields.POCKET_CASES): plan, run the closed loop, judge the run.

The checks are independent of the planner (tests/independent_checks.py): the plan's waypoints
and the straight q-interpolation between them, then every logged sample while the wheels
turn, keep the wheel-inclusive footprint clear of every obstacle, the object and the walls
(shapely); the run ends on the scenario's goal within the controller's tolerances.
"""

from __future__ import annotations

import pytest
from independent_checks import assert_goal_reached, assert_log_clear, assert_waypoints_clear
from same_runs import assert_same_run

from twosr_drake.diagrams.simulation import simulate
from twosr_drake.planning import fields, plan_vmmp
from twosr_drake.scenario import load_scenario


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(fields.POCKET_CASES))
def test_pocket_closed_loop_reaches_the_goal_clear_of_every_obstacle(repo_root, name):
    scenario = load_scenario(repo_root / "scenarios" / f"{name}.yaml")
    plan = plan_vmmp(scenario)
    assert assert_waypoints_clear(plan.waypoints, scenario) > 0.0
    log = simulate(scenario, plan=plan)
    assert_goal_reached(log, scenario)
    assert assert_log_clear(log, scenario) > 0.0
    assert_same_run(log, name, scenario.params.control.control_period_s)
