"""MotionMorphologyController alone with fixed inputs, and wired with the FSM and the MPC."""

import numpy as np

from twosr_drake.control.supervisor import Phase
from twosr_drake.params import Params
from twosr_drake.systems.mm_controller import MotionMorphologyController

OUTPUTS = [
    "stiffness_request",
    "reference_configuration",
    "mode",
    "hold",
    "target_reached",
    "phase",
]


def fixed(system, q, goal, believed, transition):
    context = system.CreateDefaultContext()
    for name, value in (
        ("configuration", q),
        ("goal_configuration", goal),
        ("believed_stiffness", believed),
        ("transition_in_progress", [transition]),
    ):
        system.GetInputPort(name).FixValue(context, np.asarray(value, float))
    return context


def outputs_after_update(system, context):
    context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))
    return {name: system.GetOutputPort(name).Eval(context) for name in OUTPUTS}


def test_ports_and_no_feedthrough():
    controller = MotionMorphologyController(Params())
    assert [
        controller.get_output_port(i).get_name() for i in range(controller.num_output_ports())
    ] == OUTPUTS
    assert not controller.HasAnyDirectFeedthrough()


def test_holds_before_the_first_update():
    controller = MotionMorphologyController(Params())
    context = fixed(controller, np.zeros(5), [0.3, 0, 0, 0, 0], [0, 0], 0)
    assert controller.GetOutputPort("hold").Eval(context)[0] == 1.0


def test_shape_error_requests_a_melt_and_holds():
    controller = MotionMorphologyController(Params())
    out = outputs_after_update(
        controller, fixed(controller, np.zeros(5), [0, 0, 0, 0, -9.0], [0, 0], 0)
    )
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
    out = outputs_after_update(
        controller, fixed(controller, np.array(goal) + [0.01, 0, 0, 0, 0], goal, [0, 0], 0)
    )
    assert out["target_reached"][0] == 1.0 and out["phase"][0] == Phase.REACHED


def test_flexible_segment_is_shaped_with_its_mode():
    controller = MotionMorphologyController(Params())
    context = fixed(controller, np.zeros(5), [0, 0, 0, 10.0, 0.0], [0, 0], 0)
    outputs_after_update(controller, context)  # requests the melt
    controller.GetInputPort("believed_stiffness").FixValue(context, np.array([1.0, 0.0]))
    context.SetTime(40.0)
    out = outputs_after_update(controller, context)
    np.testing.assert_array_equal(out["mode"], [1, 0])
    np.testing.assert_array_equal(out["stiffness_request"], [0, 0])
    assert out["hold"][0] == 0.0 and out["phase"][0] == Phase.SHAPE


def test_tolerances_input_replaces_the_arrival_tolerances():
    controller = MotionMorphologyController(Params())
    # Rigid, 10 mm short of the goal: within the default 18 mm, not within a bay's 5 mm.
    context = fixed(controller, np.zeros(5), [0.01, 0, 0, 0, 0], [0, 0], 0)
    assert outputs_after_update(controller, context)["target_reached"][0] == 1.0
    context = fixed(controller, np.zeros(5), [0.01, 0, 0, 0, 0], [0, 0], 0)
    controller.GetInputPort("tolerances").FixValue(context, [0.005, 0.05, 1.0])
    assert outputs_after_update(controller, context)["target_reached"][0] == 0.0
    controller.GetInputPort("tolerances").FixValue(context, [0.012, 0.05, 1.0])
    assert outputs_after_update(controller, context)["target_reached"][0] == 1.0


def test_curvature_std_input_holds_the_wheels_while_a_shape_is_measured():
    # The head shaping, its estimate 0.05 1/m from the goal (within the band on the twin's
    # noise). Unconnected (the estimate taken as exact) it solidifies; with the estimator's
    # deviation too large to be sure it holds the wheels, still shaping.
    params = Params()
    params.control.curvature_measurement_std_per_m = 0.5
    for std, request, hold in (((0.0, 0.0), [-1, 0], 1.0), ((0.6, 0.0), [0, 0], 1.0)):
        controller = MotionMorphologyController(params)
        context = fixed(controller, np.zeros(5), [0, 0, 0, 10.0, 0.0], [0, 0], 0)
        outputs_after_update(controller, context)  # requests the melt
        controller.GetInputPort("believed_stiffness").FixValue(context, np.array([1.0, 0.0]))
        controller.GetInputPort("configuration").FixValue(context, [0, 0, 0, 10.05, 0])
        if std != (0.0, 0.0):
            controller.GetInputPort("curvature_std").FixValue(context, np.array(std))
        context.SetTime(40.0)
        out = outputs_after_update(controller, context)
        np.testing.assert_array_equal(out["stiffness_request"], request)
        assert out["hold"][0] == hold
        assert out["phase"][0] == (Phase.TRANSITION if request[0] else Phase.SHAPE)
