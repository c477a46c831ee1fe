"""MocapSensor: the motion-capture estimate of q the controllers see in the noisy twin."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem

from twosr_drake.noise import NoiseParams
from twosr_drake.systems.lifetime import weak_callback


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

    Args:
        noise: the scenario's noise section (stds, dropout probability, latency).
        period_s: the control period.
    """

    # No instance __dict__ of its own (the base's is used): see systems/lifetime.py.
    __slots__ = ()

    def __init__(self, noise: NoiseParams, period_s: float):
        super().__init__()
        r = noise.resolved()
        self._std = np.array([r.mocap_position_std_m, r.mocap_position_std_m,
                              r.mocap_heading_std_rad, r.mocap_curvature_std_per_m,
                              r.mocap_curvature_std_per_m])
        self._dropout = r.mocap_dropout_probability
        self._q_port = self.DeclareVectorInputPort("configuration", 5)
        self._normal_port = self.DeclareVectorInputPort("standard_normal", 5)
        self._uniform_port = self.DeclareVectorInputPort("uniform", 1)
        self._measured_index = self.DeclareDiscreteState(5)
        self.DeclareStateOutputPort("measured_configuration", self._measured_index)
        offset = (period_s - r.latency_s) % period_s
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, offset, weak_callback(self._sample))
        self.DeclareInitializationDiscreteUpdateEvent(weak_callback(self._first_sample))

    def _estimate(self, context) -> np.ndarray:
        return self._q_port.Eval(context) + self._std * self._normal_port.Eval(context)

    def _first_sample(self, context, discrete_state):
        discrete_state.get_mutable_vector(self._measured_index).SetFromVector(self._estimate(context))
        return EventStatus.Succeeded()

    def _sample(self, context, discrete_state):
        if self._uniform_port.Eval(context)[0] >= self._dropout:
            discrete_state.get_mutable_vector(self._measured_index).SetFromVector(self._estimate(context))
        return EventStatus.Succeeded()
