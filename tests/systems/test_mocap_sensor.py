"""MocapSensor alone: noise scaling, dropouts hold the last estimate, sampling before the update."""

import numpy as np

from twosr_drake.noise import NoiseParams
from twosr_drake.systems.mocap_sensor import MocapSensor


def fixed(sensor, q, normal, uniform):
    context = sensor.CreateDefaultContext()
    sensor.GetInputPort("configuration").FixValue(context, np.asarray(q, float))
    sensor.GetInputPort("standard_normal").FixValue(context, np.asarray(normal, float))
    sensor.GetInputPort("uniform").FixValue(context, [float(uniform)])
    return context


def sample(sensor, context):
    context.SetDiscreteState(sensor.EvalUniquePeriodicDiscreteUpdate(context))
    return sensor.GetOutputPort("measured_configuration").Eval(context)


def test_estimate_is_truth_plus_scaled_noise_and_a_dropout_holds_the_last_one():
    noise = NoiseParams(
        mocap_position_std_m=0.001,
        mocap_heading_std_rad=0.01,
        mocap_curvature_std_per_m=0.5,
        mocap_dropout_probability=0.2,
    )
    sensor = MocapSensor(noise, 0.2)
    q = np.array([0.1, -0.2, 0.3, 4.0, -5.0])
    normal = np.array([1.0, -2.0, 0.5, 1.0, -1.0])
    context = fixed(sensor, q, normal, uniform=0.5)
    measured = sample(sensor, context)
    np.testing.assert_allclose(measured, q + [0.001, -0.002, 0.005, 0.5, -0.5], atol=1e-15)
    # a lost sample (uniform draw below the dropout probability) keeps the previous estimate
    sensor.GetInputPort("configuration").FixValue(context, q + 1.0)
    sensor.GetInputPort("uniform").FixValue(context, [0.1])
    np.testing.assert_array_equal(sample(sensor, context), measured)
    sensor.GetInputPort("uniform").FixValue(context, [0.3])
    np.testing.assert_allclose(sample(sensor, context), q + 1.0 + [0.001, -0.002, 0.005, 0.5, -0.5])


def test_sample_is_taken_latency_before_the_control_update_and_at_initialization():
    sensor = MocapSensor(NoiseParams(latency_s=0.05), 0.2)
    timing = sensor.GetUniquePeriodicDiscreteUpdateAttribute()
    assert timing.period_sec() == 0.2 and abs(timing.offset_sec() - 0.15) < 1e-12
    context = fixed(sensor, [1, 2, 3, 4, 5], np.zeros(5), 0.5)
    np.testing.assert_array_equal(sensor.GetOutputPort("measured_configuration").Eval(context), 0.0)
    sensor.ExecuteInitializationEvents(context)
    np.testing.assert_array_equal(
        sensor.GetOutputPort("measured_configuration").Eval(context), [1, 2, 3, 4, 5]
    )
    assert not sensor.HasAnyDirectFeedthrough()
