"""prepare_run: a run's plans made once each, none while a scenario loads (issue 18 item 1).

The planners are counted where they are called from (``task.plan_grasp``, the grasp's poses;
``grasp_rollout.rollout_grasp_bend``, the bend into the grasp shape rolled out with the closed
loop; ``planning.plan_vmmp``), so a second call from anywhere on the way from the scenario to
the diagram counts.
"""

from __future__ import annotations

import dataclasses as dc

import pytest

from twosr_drake import planning, task
from twosr_drake.diagrams import grasp_rollout
from twosr_drake.diagrams.simulation import make_simulation_diagram, simulate
from twosr_drake.errors import ConfigError
from twosr_drake.run_plan import RunPlan, prepare_run
from twosr_drake.scenario import Scenario, load_scenario

GRASP = "grasp_ellipse"
"""A shipped grasp task (no obstacle: its traverse is still planned, the object is in the way),
the cheapest of them to plan."""


@pytest.fixture
def calls(monkeypatch):
    """Planner name -> number of calls since the fixture was made."""
    counts = {"plan_grasp": 0, "rollout_grasp_bend": 0, "plan_vmmp": 0}

    def counting(name, function):
        def counted(*args, **kwargs):
            counts[name] += 1
            return function(*args, **kwargs)

        return counted

    monkeypatch.setattr(task, "plan_grasp", counting("plan_grasp", task.plan_grasp))
    monkeypatch.setattr(
        grasp_rollout,
        "rollout_grasp_bend",
        counting("rollout_grasp_bend", grasp_rollout.rollout_grasp_bend),
    )
    monkeypatch.setattr(planning, "plan_vmmp", counting("plan_vmmp", planning.plan_vmmp))
    return counts


def test_loading_a_grasp_task_plans_nothing(calls):
    scenario = load_scenario(GRASP)
    assert scenario.goal.grasp
    assert calls == {"plan_grasp": 0, "rollout_grasp_bend": 0, "plan_vmmp": 0}


def test_simulate_of_a_scenario_plans_the_grasp_and_the_traverse_once(calls):
    log = simulate(load_scenario(GRASP), duration_s=0.3)
    assert log.termination == "time_budget"
    assert calls == {"plan_grasp": 1, "rollout_grasp_bend": 1, "plan_vmmp": 1}


def test_a_prepared_run_is_planned_once_however_often_it_is_built(calls):
    run = prepare_run(load_scenario(GRASP), duration_s=0.3)
    assert calls == {"plan_grasp": 1, "rollout_grasp_bend": 1, "plan_vmmp": 1}
    assert run.grasp_plan is not None and run.vmmp_plan is not None and run.time_budget_s == 0.3
    # The traverse goes to the grasp's approach configuration.
    assert run.traverse_view.goal == pytest.approx(list(run.grasp_plan.approach))
    simulate(run)
    make_simulation_diagram(run)
    assert calls == {"plan_grasp": 1, "rollout_grasp_bend": 1, "plan_vmmp": 1}
    with pytest.raises(dc.FrozenInstanceError):
        run.time_budget_s = 1.0  # type: ignore[misc]


def test_the_budget_comes_from_the_plan_and_is_bounded_like_a_stated_one(calls):
    scenario = load_scenario(GRASP)
    scenario.duration_s = None
    run = prepare_run(scenario)
    margin = scenario.params.planning.execution.duration_margin
    # Independently: the traverse's expected time plus the task after it, times the margin.
    after = task.grasp_and_transport_duration_s(run.view, run.grasp_plan)
    assert run.expected_duration_s == pytest.approx(run.vmmp_plan.expected_duration_s + after)
    assert run.time_budget_s == pytest.approx(run.expected_duration_s * margin)
    with pytest.raises(ConfigError, match="duration_s"):
        prepare_run(load_scenario("open_floor"), duration_s=1e9)


def test_an_open_floor_run_follows_no_plan_and_a_schedule_replay_none_either(calls):
    run = prepare_run(load_scenario("open_floor"))
    assert isinstance(run, RunPlan) and run.vmmp_plan is None and run.grasp_plan is None
    assert run.time_budget_s == load_scenario("open_floor").duration_s
    replay = prepare_run(load_scenario("open_floor"), controller="schedule")
    assert (
        replay.vmmp_plan is None and replay.time_budget_s == replay.scenario.schedule_duration_s()
    )
    with pytest.raises(ConfigError, match="no schedule"):
        prepare_run(Scenario(name="empty"), controller="schedule")
    assert calls == {"plan_grasp": 0, "rollout_grasp_bend": 0, "plan_vmmp": 0}


def test_a_noisy_twin_gets_the_budget_of_the_slowest_robot_its_preset_draws():
    # The measured preset's robot moves at its drawn gains (0.42-0.59 of the commands), which
    # the run cannot know: the budget is the plan timed on the slow end of the preset's draws
    # (each rigid gain two standard deviations below its mean, the soft gains at the low end
    # of their range), the same for every seed; the nominal run keeps the plan's own estimate.
    from twosr_drake.noise import NoiseParams
    from twosr_drake.run_plan import plan_scenario

    scenario = load_scenario("pocket_1")
    plan = plan_scenario(scenario)
    margin = scenario.params.planning.execution.duration_margin
    nominal = prepare_run(scenario, vmmp_plan=plan)
    assert nominal.time_budget_s == pytest.approx(plan.expected_duration_s * margin, rel=1e-12)
    noisy = [
        prepare_run(
            dc.replace(scenario, noise=NoiseParams(preset="measured"), random_seed=seed),
            vmmp_plan=plan,
        )
        for seed in (1000, 1001)
    ]
    assert noisy[0].time_budget_s == noisy[1].time_budget_s
    assert noisy[0].time_budget_s == pytest.approx(noisy[0].expected_duration_s * margin)
    # The preset's means 0.42 / 0.54 / 0.59 less two 5 % standard deviations, by hand.
    slowest_rigid = min(g * (1.0 - 2 * 0.05) for g in (0.42, 0.54, 0.59))
    assert (
        plan.expected_duration_s / 0.54
        < noisy[0].expected_duration_s
        <= plan.expected_duration_s / slowest_rigid
    )
