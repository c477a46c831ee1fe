"""MocapSensor: the motion-capture estimate of q the controllers see in the noisy twin."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from twosr_drake.noise import NoiseParams
from twosr_drake.parameter_vector import ParameterLayout
from twosr_drake.systems.lifetime import weak_callback

MOCAP_PARAMETER_FIELDS = (
    "mocap_position_std_m",
    "mocap_heading_std_rad",
    "mocap_curvature_std_per_m",
    "mocap_dropout_probability",
)
"""NoiseParams fields in the sensor's ``mocap_parameters`` numeric parameter; the latency and
the period are the sampling event's and stay structural."""


class MocapSensor(LeafSystem):
    """Samples the true configuration with noise and dropouts, once per control period.

    Input ports:
        configuration (5): the true q = [x, y, theta, kappa1, kappa2].
        standard_normal (5): independent N(0, 1) draws (a Drake RandomSource, so the run's
            seed decides them through ``SetRandomContext``).
        uniform (1): a U(0, 1) draw; below the dropout probability the sample is lost.
    Output ports:
        measured_configuration (5): the last estimate, held (discrete state).

    The sample is taken ``latency_s`` before each control update (period ``period_s``,
    offset ``period_s - latency_s``), so the controllers at t = k period act on the robot as
    it was at t - latency. A lost sample keeps the previous estimate, as the real pipeline
    holds the last mocap frame. An initialization event takes the first (noisy) estimate, so
    the controllers never see an empty measurement.

    Numeric parameter ``mocap_parameters``: the numbers of ``MOCAP_PARAMETER_FIELDS``
    (default from ``noise``), read at every sample (``set_mocap_noise``).

    Args:
        noise: the scenario's noise section (stds, dropout probability, latency).
        period_s: the control period.
    """

    # No instance __dict__ of its own (the base's is used): see systems/lifetime.py.
    __slots__ = ()

    def __init__(self, noise: NoiseParams, period_s: float):
        super().__init__()
        r = noise.resolved()
        self._layout = ParameterLayout.of(r, MOCAP_PARAMETER_FIELDS)
        self._parameter_index = self.DeclareNumericParameter(BasicVector(self._layout.vector(r)))
        self._q_port = self.DeclareVectorInputPort("configuration", 5)
        self._normal_port = self.DeclareVectorInputPort("standard_normal", 5)
        self._uniform_port = self.DeclareVectorInputPort("uniform", 1)
        self._measured_index = self.DeclareDiscreteState(5)
        self.DeclareStateOutputPort("measured_configuration", self._measured_index)
        offset = (period_s - r.latency_s) % period_s
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, offset, weak_callback(self._sample))
        self.DeclareInitializationDiscreteUpdateEvent(weak_callback(self._first_sample))

    def set_mocap_noise(self, context, noise: NoiseParams) -> None:
        """Sample this context with ``noise``'s standard deviations and dropout probability."""
        context.get_mutable_numeric_parameter(self._parameter_index).SetFromVector(
            self._layout.vector(noise.resolved())
        )

    def _parameters(self, context) -> np.ndarray:
        return context.get_numeric_parameter(self._parameter_index).CopyToVector()

    def _estimate(self, context) -> np.ndarray:
        position, heading, curvature, _ = self._parameters(context)
        std = np.array([position, position, heading, curvature, curvature])
        return self._q_port.Eval(context) + std * self._normal_port.Eval(context)

    def _first_sample(self, context, discrete_state):
        discrete_state.get_mutable_vector(self._measured_index).SetFromVector(
            self._estimate(context)
        )
        return EventStatus.Succeeded()

    def _sample(self, context, discrete_state):
        if self._uniform_port.Eval(context)[0] >= self._parameters(context)[3]:
            discrete_state.get_mutable_vector(self._measured_index).SetFromVector(
                self._estimate(context)
            )
        return EventStatus.Succeeded()
