"""TaskSupervisor and TransportController alone: inputs fixed, one update evaluated, outputs read."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twosr_drake.control.transport import bezier_path
from twosr_drake.grasping import plan_grasp
from twosr_drake.params import Params
from twosr_drake.systems.task_supervisor import TaskSupervisor
from twosr_drake.systems.transport_controller import TransportController
from twosr_drake.task import TaskPhase

PARAMS = Params()
DISC = np.column_stack(
    [0.08 * np.cos(a := np.linspace(0, 2 * math.pi, 60, endpoint=False)), 0.08 * np.sin(a)]
)
PLAN = plan_grasp(DISC, [0.0, 0.0, 0.0], 0.0)
PATH = bezier_path([[0.0, 0.0], [0.3, 0.0], [0.5, 0.1], [0.7, 0.1]], 100)


def update(system, context):
    context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))


def test_supervisor_passes_the_traverse_reference_then_switches_to_the_pre_grasp():
    system = TaskSupervisor(PLAN, PATH[-1, :2], PARAMS, initial_goal=PLAN.approach)
    context = system.CreateDefaultContext()
    waypoint = PLAN.approach + [-0.1, 0, 0, 0, 0]
    for name, value in (
        ("configuration", waypoint),
        ("object_pose", [0, 0, 0]),
        ("contact_force", [0, 0, 0]),
        ("traverse_reference", waypoint),
        ("traverse_complete", [0.0]),
        ("target_reached", [0.0]),
    ):
        system.GetInputPort(name).FixValue(context, np.asarray(value, float))
    assert system.GetOutputPort("goal_configuration").Eval(context) == pytest.approx(PLAN.approach)
    update(system, context)
    assert system.GetOutputPort("goal_configuration").Eval(context) == pytest.approx(waypoint)
    assert system.GetOutputPort("task_phase").Eval(context)[0] == TaskPhase.TRAVERSE
    system.GetInputPort("traverse_complete").FixValue(context, [1.0])
    update(system, context)
    assert system.GetOutputPort("task_phase").Eval(context)[0] == TaskPhase.PREGRASP
    assert system.GetOutputPort("goal_configuration").Eval(context) == pytest.approx(PLAN.pregrasp)
    assert system.GetOutputPort("task_complete").Eval(context)[0] == 0.0


def test_supervisor_without_contact_force_input_still_builds_and_steps():
    system = TaskSupervisor(PLAN, PATH[-1, :2], PARAMS, initial_goal=PLAN.approach)
    context = system.CreateDefaultContext()
    for name, value in (
        ("configuration", PLAN.approach),
        ("object_pose", [0, 0, 0]),
        ("traverse_reference", PLAN.approach),
        ("traverse_complete", [0.0]),
        ("target_reached", [0.0]),
    ):
        system.GetInputPort(name).FixValue(context, np.asarray(value, float))
    update(system, context)
    assert system.GetOutputPort("task_phase").Eval(context)[0] == TaskPhase.TRAVERSE


def transport_context(system, phase, q, obj, motion):
    context = system.CreateDefaultContext()
    system.GetInputPort("configuration").FixValue(context, np.asarray(q, float))
    system.GetInputPort("object_pose").FixValue(context, np.asarray(obj, float))
    system.GetInputPort("task_phase").FixValue(context, [float(phase)])
    system.GetInputPort("motion_command").FixValue(context, np.asarray(motion, float))
    return context


def test_transport_controller_passes_the_motion_command_outside_transport():
    system = TransportController(PATH, 0.06, PARAMS)
    motion = [0.01, 0.02, 0.03, 0.0, 0.0]
    context = transport_context(system, TaskPhase.PREGRASP, PLAN.final_contact, [0, 0, 0], motion)
    update(system, context)
    assert system.GetOutputPort("velocity_command").Eval(context) == pytest.approx(motion)
    assert np.isnan(system.GetOutputPort("transport_reference").Eval(context)).all()
    context = transport_context(system, TaskPhase.DONE, PLAN.final_contact, [0, 0, 0], motion)
    assert not system.GetOutputPort("velocity_command").Eval(context).any()


def test_transport_controller_pushes_the_object_forward_along_the_path():
    """Robot behind the disc (grasp for heading 0): the command drives the robot along the
    path heading (+x in the world) at about v_ref, rigid (no soft inputs)."""
    system = TransportController(PATH, 0.06, PARAMS)
    q = PLAN.final_contact
    context = transport_context(system, TaskPhase.TRANSPORT, q, [0, 0, 0], np.zeros(5))
    update(system, context)
    u = system.GetOutputPort("velocity_command").Eval(context)
    assert u[3:] == pytest.approx([0.0, 0.0])
    world = np.array([[math.cos(q[2]), -math.sin(q[2])], [math.sin(q[2]), math.cos(q[2])]]) @ u[:2]
    assert world[0] == pytest.approx(0.06, abs=0.01) and abs(world[1]) < 0.01
    reference = system.GetOutputPort("transport_reference").Eval(context)
    assert reference[0] == pytest.approx(PARAMS.transport.lookahead_m, abs=0.005)
    assert system.GetOutputPort("transport_solver_stats").Eval(context)[1] == 1.0
