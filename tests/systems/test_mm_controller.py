"""MotionMorphologyController alone with fixed inputs, and wired with the FSM and the MPC."""

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from twosr_drake.control.supervisor import Phase
from twosr_drake.params import Params
from twosr_drake.systems.mm_controller import MotionMorphologyController
from twosr_drake.systems.mpc import ModeSwitchedMPC
from twosr_drake.systems.plant import HybridKinematicPlant
from twosr_drake.systems.stiffness_fsm import StiffnessFSM
from twosr_drake.systems.thermal_bridge import ThermalBridge

OUTPUTS = ["stiffness_request", "reference_configuration", "mode", "hold", "target_reached", "phase"]


def fixed(system, q, goal, believed, transition):
    context = system.CreateDefaultContext()
    for name, value in (("configuration", q), ("goal_configuration", goal),
                        ("believed_stiffness", believed), ("transition_in_progress", [transition])):
        system.GetInputPort(name).FixValue(context, np.asarray(value, float))
    return context


def outputs_after_update(system, context):
    context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))
    return {name: system.GetOutputPort(name).Eval(context) for name in OUTPUTS}


def test_ports_and_no_feedthrough():
    controller = MotionMorphologyController(Params())
    assert [controller.get_output_port(i).get_name()
            for i in range(controller.num_output_ports())] == OUTPUTS
    assert not controller.HasAnyDirectFeedthrough()


def test_holds_before_the_first_update():
    controller = MotionMorphologyController(Params())
    context = fixed(controller, np.zeros(5), [0.3, 0, 0, 0, 0], [0, 0], 0)
    assert controller.GetOutputPort("hold").Eval(context)[0] == 1.0


def test_shape_error_requests_a_melt_and_holds():
    controller = MotionMorphologyController(Params())
    out = outputs_after_update(controller, fixed(controller, np.zeros(5), [0, 0, 0, 0, -9.0], [0, 0], 0))
    np.testing.assert_array_equal(out["stiffness_request"], [0, 1])
    assert out["hold"][0] == 1.0 and out["phase"][0] == Phase.TRANSITION


def test_pose_target_drives_rigid_and_reports_reached():
    controller = MotionMorphologyController(Params())
    goal = [0.3, 0.1, 0.2, 0.0, 0.0]
    out = outputs_after_update(controller, fixed(controller, np.zeros(5), goal, [0, 0], 0))
    np.testing.assert_array_equal(out["stiffness_request"], [0, 0])
    np.testing.assert_allclose(out["reference_configuration"], goal)
    np.testing.assert_array_equal(out["mode"], [0, 0])
    assert out["hold"][0] == 0.0 and out["target_reached"][0] == 0.0
    out = outputs_after_update(controller, fixed(controller, np.array(goal) + [0.01, 0, 0, 0, 0],
                                                 goal, [0, 0], 0))
    assert out["target_reached"][0] == 1.0 and out["phase"][0] == Phase.REACHED


def test_flexible_segment_is_shaped_with_its_mode():
    controller = MotionMorphologyController(Params())
    context = fixed(controller, np.zeros(5), [0, 0, 0, 10.0, 0.0], [0, 0], 0)
    outputs_after_update(controller, context)                 # requests the melt
    controller.GetInputPort("believed_stiffness").FixValue(context, np.array([1.0, 0.0]))
    context.SetTime(40.0)
    out = outputs_after_update(controller, context)
    np.testing.assert_array_equal(out["mode"], [1, 0])
    np.testing.assert_array_equal(out["stiffness_request"], [0, 0])
    assert out["hold"][0] == 0.0 and out["phase"][0] == Phase.SHAPE


def build_loop(goal):
    params = Params()
    builder = DiagramBuilder()
    plant = builder.AddSystem(HybridKinematicPlant(params.robot))
    thermal = builder.AddSystem(ThermalBridge(params.thermal))
    fsm = builder.AddSystem(StiffnessFSM(params.fsm))
    controller = builder.AddSystem(MotionMorphologyController(params))
    mpc = builder.AddSystem(ModeSwitchedMPC(params))
    source = builder.AddSystem(ConstantVectorSource(np.asarray(goal, float)))
    c = builder.Connect
    c(fsm.GetOutputPort("heater_duty"), thermal.GetInputPort("heater_duty"))
    c(thermal.GetOutputPort("sensor_temperature"), fsm.GetInputPort("sensor_temperature"))
    c(thermal.GetOutputPort("stiffness"), plant.GetInputPort("stiffness"))
    c(controller.GetOutputPort("stiffness_request"), fsm.GetInputPort("stiffness_request"))
    c(fsm.GetOutputPort("believed_stiffness"), controller.GetInputPort("believed_stiffness"))
    c(fsm.GetOutputPort("transition_in_progress"), controller.GetInputPort("transition_in_progress"))
    c(source.get_output_port(), controller.GetInputPort("goal_configuration"))
    for system in (controller, mpc):
        c(plant.GetOutputPort("configuration"), system.GetInputPort("configuration"))
    for name in ("reference_configuration", "mode", "hold"):
        c(controller.GetOutputPort(name), mpc.GetInputPort(name))
    c(mpc.GetOutputPort("velocity_command"), plant.GetInputPort("velocity_command"))
    return builder.Build(), plant, fsm, controller


def test_closed_loop_with_fsm_builds_and_reaches_a_pose_without_transitions():
    goal = [0.2, -0.1, 0.4, 0.0, 0.0]
    diagram, plant, fsm, controller = build_loop(goal)  # no algebraic loop
    simulator = Simulator(diagram)
    simulator.get_mutable_context().SetAccuracy(1e-4)
    believed = []
    t = 0.0
    reached = False
    while t < 20.0 and not reached:
        t += 0.5
        simulator.AdvanceTo(t)
        root = simulator.get_context()
        believed.append(fsm.GetOutputPort("fsm_state").Eval(fsm.GetMyContextFromRoot(root)).copy())
        reached = controller.GetOutputPort("target_reached").Eval(
            controller.GetMyContextFromRoot(root))[0] > 0.5
    assert reached
    np.testing.assert_array_equal(np.array(believed), 0.0)  # RIGID throughout
