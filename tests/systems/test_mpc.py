"""ModeSwitchedMPC alone with fixed inputs, and in a tiny closed loop with the plant."""

import numpy as np
import pytest
from pydrake.solvers import MathematicalProgramResult
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from twosr_drake.control.supervisor import mode11_curvature_pair
from twosr_drake.geometry import wrap_angle
from twosr_drake.params import Params
from twosr_drake.systems.mpc import STATS_FIELDS, ModeSwitchedMPC
from twosr_drake.systems.plant import HybridKinematicPlant


class _FailingSolver:
    def Solve(self, prog, initial_guess, solver_options):
        return MathematicalProgramResult()


def fixed(system, q, ref, mode, hold=None):
    context = system.CreateDefaultContext()
    system.GetInputPort("configuration").FixValue(context, np.asarray(q, float))
    system.GetInputPort("reference_configuration").FixValue(context, np.asarray(ref, float))
    system.GetInputPort("mode").FixValue(context, np.asarray(mode, float))
    if hold is not None:
        system.GetInputPort("hold").FixValue(context, [float(hold)])
    return context


def update(system, context):
    context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))
    return (
        system.GetOutputPort("velocity_command").Eval(context),
        system.GetOutputPort("solver_stats").Eval(context),
    )


def test_ports_and_no_feedthrough():
    mpc = ModeSwitchedMPC(Params())
    assert [mpc.get_input_port(i).get_name() for i in range(mpc.num_input_ports())] == [
        "configuration",
        "reference_configuration",
        "mode",
        "hold",
        "leg_start",
        "speed_fraction",
    ]
    assert mpc.GetOutputPort("velocity_command").size() == 5
    assert mpc.GetOutputPort("solver_stats").size() == len(STATS_FIELDS)
    assert not mpc.HasAnyDirectFeedthrough()


def test_command_is_held_between_updates_and_points_at_the_target():
    mpc = ModeSwitchedMPC(Params())
    context = fixed(mpc, np.zeros(5), [0.2, 0, 0, 0, 0], [0, 0])
    np.testing.assert_array_equal(mpc.GetOutputPort("velocity_command").Eval(context), 0.0)
    u, stats = update(mpc, context)
    assert u[0] > 0 and abs(u[1]) < 1e-3 and np.all(u[3:] == 0)
    assert stats[1] == 1.0 and stats[3] == 0.0 and stats[0] > 0
    # a new input alone does not change the output: only the next update does
    mpc.GetInputPort("reference_configuration").FixValue(context, np.array([-0.2, 0, 0, 0, 0]))
    np.testing.assert_array_equal(mpc.GetOutputPort("velocity_command").Eval(context), u)
    # the plan is kept as this context's warm start for the rigid mode only
    assert mpc.warm_start(context, [0, 0]).any() and not mpc.warm_start(context, [1, 0]).any()


def test_soft_mode_input_gives_only_lu_speeds():
    mpc = ModeSwitchedMPC(Params())
    u, _ = update(mpc, fixed(mpc, np.zeros(5), [0.1, 0.1, 0.5, 10.0, 0.0], [1, 0]))
    np.testing.assert_array_equal(u[:3], 0.0)
    assert abs(u[3]) > 1e-3


def test_hold_zeroes_the_command_without_solving():
    mpc = ModeSwitchedMPC(Params())
    u, stats = update(mpc, fixed(mpc, np.zeros(5), [0.2, 0, 0, 0, 0], [0, 0], hold=1))
    np.testing.assert_array_equal(u, 0.0)
    assert stats[1] == -1.0 and stats[0] == 0.0


def test_forced_failure_gives_zero_command_and_counts():
    mpc = ModeSwitchedMPC(Params(), solver=_FailingSolver())
    context = fixed(mpc, np.zeros(5), [0.2, 0, 0, 0, 0], [0, 0])
    for expected in (1.0, 2.0):
        u, stats = update(mpc, context)
        np.testing.assert_array_equal(u, 0.0)
        assert stats[1] == 0.0 and stats[3] == expected
    assert mpc.failure_count(context) == 2
    # the count is the context's: a fresh context of the same system has none
    assert mpc.failure_count(mpc.CreateDefaultContext()) == 0


def test_two_contexts_give_identical_commands_whatever_the_other_did():
    """Context purity: a run's commands depend on its own context only."""
    mpc = ModeSwitchedMPC(Params())
    ref = [0.15, -0.05, 0.4, 0.0, 0.0]
    a = fixed(mpc, np.zeros(5), ref, [0, 0])
    b = fixed(mpc, np.zeros(5), ref, [0, 0])
    other = fixed(mpc, [0.05, 0.1, -1.0, 3.0, -2.0], [-0.2, 0.1, 2.0, 0.0, 0.0], [0, 0])
    commands_a = []
    for _ in range(5):
        commands_a.append(update(mpc, a)[0].copy())
        # the other context solves a different problem in between
        update(mpc, other)
    commands_b = [update(mpc, b)[0].copy() for _ in range(5)]
    np.testing.assert_array_equal(commands_a, commands_b)
    for mode in ([0, 0], [1, 0], [0, 1], [1, 1]):
        np.testing.assert_array_equal(mpc.warm_start(a, mode), mpc.warm_start(b, mode))
    # and a clone continues exactly as the original does
    clone = a.Clone()
    np.testing.assert_array_equal(update(mpc, clone)[0], update(mpc, a)[0])


def closed_loop(stiffness, q0, goal, duration):
    params = Params()
    builder = DiagramBuilder()
    plant = builder.AddSystem(HybridKinematicPlant(params.robot, initial_configuration=q0))
    mpc = builder.AddSystem(ModeSwitchedMPC(params))
    mode = builder.AddSystem(ConstantVectorSource(np.asarray(stiffness, float)))
    ref = builder.AddSystem(ConstantVectorSource(np.asarray(goal, float)))
    builder.Connect(mode.get_output_port(), plant.GetInputPort("stiffness"))
    builder.Connect(mode.get_output_port(), mpc.GetInputPort("mode"))
    builder.Connect(ref.get_output_port(), mpc.GetInputPort("reference_configuration"))
    builder.Connect(plant.GetOutputPort("configuration"), mpc.GetInputPort("configuration"))
    builder.Connect(mpc.GetOutputPort("velocity_command"), plant.GetInputPort("velocity_command"))
    q_log = LogVectorOutput(plant.GetOutputPort("configuration"), builder)
    w_log = LogVectorOutput(plant.GetOutputPort("wheel_velocities"), builder)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(duration)
    root = simulator.get_context()
    return (
        params,
        q_log.FindLog(root).data(),
        w_log.FindLog(root).data(),
        mpc,
        mpc.GetMyContextFromRoot(root),
    )


@pytest.mark.parametrize(
    "stiffness,goal",
    [
        ([0, 0], [0.25, -0.15, 2.5, 0.0, 0.0]),
        ([1, 0], [0.0, 0.0, 0.0, 14.0, 0.0]),
        ([0, 1], [0.0, 0.0, 0.0, 0.0, -12.0]),
        ([1, 1], None),
    ],
)
def test_plant_and_mpc_reach_a_reachable_target(stiffness, goal):
    q0 = np.zeros(5)
    if goal is None:
        # mode 11 reaches only its curve through q0 (and moves the body on the way): the
        # target is a point on that curve, with the pose weights kept at the start pose
        k1 = -10.0
        goal = [0.0, 0.0, 0.0, k1, mode11_curvature_pair(q0[3:5], k1, Params().robot)]
    params, q, w, mpc, context = closed_loop(stiffness, q0, goal, 15.0)
    c = params.control
    final = q[:, -1]
    if stiffness == [0, 0]:
        assert np.hypot(*(final[:2] - goal[:2])) < c.position_tolerance_m
        assert abs(wrap_angle(final[2] - goal[2])) < c.angle_tolerance_rad
    assert np.max(np.abs(final[3:] - goal[3:])) < c.shape_tolerance_per_m
    assert np.max(np.abs(w)) <= params.robot.wheel_speed_limit_rad_s
    assert mpc.failure_count(context) == 0
    rigid_segments = [i for i in (0, 1) if stiffness[i] == 0]
    for i in rigid_segments:
        np.testing.assert_array_equal(q[3 + i], q0[3 + i])


def test_held_command_respects_the_wheel_bound_at_every_step_near_the_chain_limit():
    """[0.02, 0, 0, 19.5, 19.5] from straight in mode 11: both curvatures run towards the stop
    while the command is held, and W(q) moves with them (a wheel reached 10.04 rad/s against
    w_max = 10 with the bound checked at q_0 only). The plant's wheel speeds are logged at
    every integrator step."""
    params, q, w, mpc, context = closed_loop([1, 1], np.zeros(5), [0.02, 0, 0, 19.5, 19.5], 15.0)
    assert np.max(np.abs(w)) <= params.robot.wheel_speed_limit_rad_s
    # the bound is active (the run is at the limit, not trivially far from it)
    assert np.max(np.abs(w)) > 0.9 * params.robot.wheel_speed_limit_rad_s
    assert q[3, -1] > 15.0 and q[4, -1] > 15.0
