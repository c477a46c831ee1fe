"""Everything a run needs decided before its diagram is built, computed once: ``prepare_run``.

    scenario = load_scenario("heart_1")      # read and validated; nothing planned
    run = prepare_run(scenario)              # the grasp plan, the VMMP plan, the time budget
    log = simulate(run)                      # diagrams/simulation.py builds and runs it

``prepare_run`` reads the scenario once (``scenario_view.view_of``) and calls its stages one
after the other, each with the view: the grasp (``diagrams.grasp_rollout.rollout_grasp_bend``),
the traverse and the task's timing (``task``), the VMMP plan (``planning.plan_vmmp``); the
time budget is computed here from plain values. No stage calls back into ``run_plan`` or
``scenario_view`` (``benchmarks/pipeline_walk.py`` measures the walk).

``load_scenario`` checks what the scenario says on its own; the checks that need a plan (can
the bridge grasp the object at all, does the bend into the grasp shape clear it) are made
here, where the plan is made, and raise the same ``ConfigError`` (field ``goal.grasp``). A
VMMP failure raises ``PlanningError``. The ``twosr`` commands map the two to their exit
statuses 2 and 3 (twosr_drake/cli.py).
"""

from __future__ import annotations

import dataclasses as dc
import functools
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING

from twosr_drake.errors import ConfigError
from twosr_drake.grasping import GraspPlan
from twosr_drake.noise import budget_params
from twosr_drake.scenario import Scenario, check_work
from twosr_drake.scenario_view import ScenarioView, view_of
from twosr_drake.task import grasp_and_transport_duration_s, traverse_scenario

if TYPE_CHECKING:
    from twosr_drake.params import Params
    from twosr_drake.planning import PlanningError, VmmpPlan

CONTROLLERS = ("closed_loop", "schedule")
"""closed_loop: M&M controller, mode-switched MPC and stiffness FSM (following a VMMP plan when
the scenario has obstacles or an object); schedule: replay the scenario's open-loop schedule."""

DEFAULT_DURATION_S = 60.0
"""Simulated time budget of a run without duration_s and without a plan to estimate it."""


@dc.dataclass(frozen=True)
class RunPlan:
    """One run, decided: what ``make_simulation_diagram``, ``simulate`` and the run loop need.

    Fields:
        scenario: the scenario, as load_scenario validated it.
        controller: one of CONTROLLERS.
        grasp_plan: the grasp of the scenario's object for its transport path (a grasp task
            only, whatever the controller: it is what says the grasp can be made), else None.
        vmmp_plan: the VMMP plan the closed loop follows (to the goal, or for a grasp task to
            the grasp's approach configuration); None when the run follows none (no obstacle
            and no object, or a schedule replay).
        time_budget_s: simulated (on the robot: wall-clock) seconds the run may last.
        expected_duration_s: what the run is expected to take when a plan says so (the
            progress bar's estimate), else None.
        view: the scenario as the stages read it (twosr_drake.scenario_view), resolved once.
        traverse_view: the view of what the VMMP plan is (or would be) made for
            (``task.traverse_scenario`` of the view): a grasp task's goal is the grasp's
            approach configuration, any other run's is its own.
    """

    scenario: Scenario
    controller: str
    grasp_plan: GraspPlan | None
    vmmp_plan: VmmpPlan | None
    time_budget_s: float
    expected_duration_s: float | None
    view: ScenarioView
    traverse_view: ScenarioView


def needs_plan(scenario: Scenario | ScenarioView, controller: str = "closed_loop") -> bool:
    """Whether the closed loop follows a VMMP plan: the scenario has obstacles or an object."""
    view = scenario if isinstance(scenario, ScenarioView) else view_of(scenario)
    return _follows_plan(controller, view.planning_obstacles)


def _follows_plan(controller: str, planning_obstacles: tuple) -> bool:
    """needs_plan of the scenario's parts (prepare_run's decision)."""
    return controller == "closed_loop" and bool(planning_obstacles)


def plan_scenario(scenario: Scenario, params: Params | None = None) -> VmmpPlan:
    """The VMMP plan a closed-loop run of ``scenario`` follows (a grasp task: to the grasp's
    approach configuration), planned from scratch; ``prepare_run`` keeps it with the rest."""
    from twosr_drake.diagrams.grasp_rollout import rollout_grasp_bend
    from twosr_drake.planning import plan_vmmp

    view = view_of(scenario)
    grasp = rollout_grasp_bend(view) if view.grasp else None
    return plan_vmmp(traverse_scenario(view, grasp), params=params)


def default_duration_s(
    scenario: Scenario | ScenarioView,
    controller: str = "closed_loop",
    expected_s: float | None = None,
) -> float:
    """Simulated time budget of a run.

    The schedule's length for a replay; else the scenario's duration_s; else, for a closed
    loop following a VMMP plan expected to take ``expected_s`` (what ``prepare_run`` estimates),
    that times planning.execution.duration_margin (one reshape alone takes longer than
    DEFAULT_DURATION_S); else DEFAULT_DURATION_S.
    """
    view = scenario if isinstance(scenario, ScenarioView) else view_of(scenario)
    return _budget_s(controller, view.duration_s, view.schedule_duration_s, expected_s, view.params)


def _budget_s(
    controller: str,
    stated_s: float | None,
    schedule_s: float,
    expected_s: float | None,
    params: Params,
) -> float:
    """default_duration_s of the scenario's parts (prepare_run's budget)."""
    if controller == "schedule":
        return schedule_s
    if stated_s is not None:
        return stated_s
    if expected_s is not None:
        return expected_s * params.planning.execution.duration_margin
    return DEFAULT_DURATION_S


def prepare_run(
    scenario: Scenario,
    *,
    controller: str = "closed_loop",
    duration_s: float | None = None,
    duration_field: str = "duration_s",
    vmmp_plan: VmmpPlan | None = None,
    on_planning_error: Callable[[PlanningError, ScenarioView], Iterable[str]] | None = None,
) -> RunPlan:
    """Decide a run of a validated scenario: each plan made once, the time budget checked.

    Args:
        scenario: from load_scenario (validated; nothing planned yet).
        controller: one of CONTROLLERS.
        duration_s: the time budget; default ``default_duration_s``.
        duration_field: what a ConfigError on ``duration_s`` names (``twosr``: ``--duration``);
            a given budget is checked before anything is planned.
        vmmp_plan: a VMMP plan made already for this scenario (``plan_scenario``) to follow
            instead of planning one (a benchmark sharing one plan between noise draws).
        on_planning_error: called on a PlanningError with the error and the view planned (the
            traverse); see ``planning.plan_vmmp``.

    Raises:
        ConfigError: ``goal.grasp`` when the object cannot be grasped; ``duration_s`` when the
            budget is more work than a run may be (``scenario.check_work``); ``controller``
            for an unknown controller or a schedule replay of a scenario without a schedule.
        PlanningError: VMMP found no plan.
    """
    from twosr_drake.diagrams.grasp_rollout import rollout_grasp_bend
    from twosr_drake.planning import plan_vmmp
    from twosr_drake.planning.modegraph import achieved_duration_s

    if controller not in CONTROLLERS:
        raise ConfigError(
            "controller",
            f"unknown controller {controller!r}; choose one of {', '.join(CONTROLLERS)}",
        )
    if controller == "schedule" and not scenario.schedule:
        raise ConfigError("controller", f"scenario {scenario.name!r} has no schedule to replay")
    # Read once: the stages below get the view, none calls back into the scenario.
    view = view_of(scenario)
    check_budget = functools.partial(
        check_work,
        params=view.params,
        noise=view.noise,
        grasp=view.grasp,
        max_step_size_s=view.simulator_config.max_step_size,
    )
    if duration_s is not None:
        check_budget(duration_s, duration_field)
    # The robot the run knows before it starts (noise.budget_params): its robot.efficiency as
    # stated or calibrated, on the noisy twin the slow end of the preset's draws, the same for
    # every seed (a seed's own draw is hidden from the run, as the real robot's gains are).
    # The measured preset's robot moves at 0.42-0.59 of what the MPC commands, and the plan's
    # own estimate (at the MPC's limits) left the pocket scenarios a budget shorter than their
    # drive (pocket_1: 16.5 s, goal reached at 17.6 s). At efficiency 1 the plan's timing is
    # its own expected_duration_s.
    robot = budget_params(view.params, view.noise)
    # The grasp (a grasp task only, whatever the controller: it says the grasp can be made).
    grasp = rollout_grasp_bend(view) if view.grasp else None
    traverse = traverse_scenario(view, grasp)
    # A grasp task's reshape, rigid moves and transport after the traverse, on that robot.
    task_s = None if grasp is None else grasp_and_transport_duration_s(view, grasp, robot)
    if vmmp_plan is None and _follows_plan(controller, view.planning_obstacles):
        vmmp_plan = plan_vmmp(traverse, params=view.params, on_planning_error=on_planning_error)
    expected_s = None
    if vmmp_plan is not None and controller == "closed_loop":
        # The progress bar's estimate: the plan's waypoints timed on the robot, the task after
        # them; the budget adds planning.execution.duration_margin to it.
        expected_s = achieved_duration_s(vmmp_plan.waypoints, robot, view.start_temperatures_degC)
        if task_s is not None:
            expected_s += task_s
    if duration_s is None:
        duration_s = _budget_s(
            controller, view.duration_s, view.schedule_duration_s, expected_s, view.params
        )
        # A budget derived from the plan is bounded like one the scenario states.
        check_budget(duration_s, "duration_s")
    return RunPlan(
        scenario=scenario,
        controller=controller,
        grasp_plan=grasp,
        vmmp_plan=vmmp_plan if controller == "closed_loop" else None,
        time_budget_s=duration_s,
        expected_duration_s=expected_s,
        view=view,
        traverse_view=traverse,
    )
