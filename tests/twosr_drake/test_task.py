"""The task supervisor's logic, step by step, on synthetic measurements."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twosr_drake.grasping import plan_grasp
from twosr_drake.params import Params
from twosr_drake.task import TaskPhase, TaskState, TaskSupervisorLogic

PARAMS = Params()
DISC = np.column_stack(
    [0.08 * np.cos(a := np.linspace(0, 2 * math.pi, 60, endpoint=False)), 0.08 * np.sin(a)]
)
PLAN = plan_grasp(DISC, [0.0, 0.0, 0.0], 0.0)
END = np.array([0.7, 0.1])
SETTLE = PARAMS.planning.source.settle_s


def step(
    logic,
    state,
    t,
    q,
    *,
    obj=(0.0, 0.0, 0.0),
    force=(0.0, 0.0, 0.0),
    complete=False,
    reached=False,
    reference=None,
):
    reference = PLAN.approach if reference is None else reference
    return logic.step(
        state,
        t,
        q,
        np.asarray(obj),
        None if force is None else np.asarray(force),
        reference,
        complete,
        reached,
    )


def test_phases_advance_in_order_on_their_conditions():
    logic = TaskSupervisorLogic(PLAN, END, PARAMS)
    state = TaskState()
    q = PLAN.approach
    state, goal = step(logic, state, 0.0, q, reference=q)
    assert state.phase == TaskPhase.TRAVERSE and goal == pytest.approx(q)
    state, goal = step(logic, state, 1.0, q, complete=True)
    assert state.phase == TaskPhase.PREGRASP and goal == pytest.approx(PLAN.pregrasp)
    # target_reached right after the switch answers the old goal: ignored until settled
    state, _ = step(logic, state, 1.0 + SETTLE / 2, q, complete=True, reached=True)
    assert state.phase == TaskPhase.PREGRASP
    state, goal = step(logic, state, 1.0 + SETTLE, q, complete=True, reached=True)
    assert state.phase == TaskPhase.FINAL_CONTACT and goal == pytest.approx(PLAN.final_contact)
    # at the pre-grasp pose, not touching: stays; the bridge touching: transport
    t = 1.0 + 2 * SETTLE
    state, _ = step(logic, state, t, PLAN.pregrasp, complete=True)
    assert state.phase == TaskPhase.FINAL_CONTACT
    force = [2 * PARAMS.grasp.contact_force_threshold_n, 0.0, 0.0]
    state, goal = step(logic, state, t + 0.1, PLAN.pregrasp, force=force, complete=True)
    assert state.phase == TaskPhase.TRANSPORT
    assert goal == pytest.approx(np.r_[PLAN.pregrasp[:3], PLAN.curvatures])
    state, _ = step(logic, state, t + 0.2, PLAN.pregrasp, obj=[0.6, 0.1, 0.0], complete=True)
    assert state.phase == TaskPhase.TRANSPORT
    near = END + [PARAMS.transport.goal_tolerance_m * 0.9, 0.0]
    state, _ = step(logic, state, t + 0.3, PLAN.pregrasp, obj=[*near, 0.0], complete=True)
    assert state.phase == TaskPhase.DONE


def test_final_contact_ends_at_the_final_contact_pose_without_a_force_signal():
    """On hardware there is no contact force: reaching the pose within its tolerance ends it."""
    logic = TaskSupervisorLogic(PLAN, END, PARAMS)
    state = TaskState(TaskPhase.FINAL_CONTACT, 0.0)
    tol = PARAMS.grasp.final_contact_tolerance_m
    off = PLAN.final_contact + [2 * tol, 0, 0, 0, 0]
    state, _ = step(logic, state, 1.0, off, force=None)
    assert state.phase == TaskPhase.FINAL_CONTACT
    state, _ = step(logic, state, 1.1, PLAN.final_contact + [0.5 * tol, 0, 0, 0, 0], force=None)
    assert state.phase == TaskPhase.TRANSPORT


def test_grasp_and_transport_duration_covers_reshape_moves_and_path():
    """Against its parts computed independently: transport at least path length / speed, the
    reshape at least both segments' melt from ambient (they must both bend by > dkappa_min)."""
    from pathlib import Path

    from twosr_drake import thermal
    from twosr_drake.scenario import load_scenario
    from twosr_drake.scenario_view import view_of
    from twosr_drake.task import grasp_and_transport_duration_s, grasp_plan

    scenario = load_scenario(Path(__file__).resolve().parents[2] / "scenarios" / "grasp_heart.yaml")
    view = view_of(scenario)
    plan = grasp_plan(view)
    p = np.asarray(scenario.transport.control_points)
    chord = np.hypot(*(p[3] - p[0]))
    melt = min(
        thermal.transition_duration_s(
            j, scenario.params.thermal.ambient_degC, True, scenario.params
        )
        for j in (1, 2)
    )
    assert np.all(np.abs(plan.curvatures) > scenario.params.control.dkappa_min_per_m)
    total = grasp_and_transport_duration_s(view, plan)
    assert total > chord / scenario.transport.speed_m_s + melt
    assert total < 1200.0
