"""HybridKinematicPlant: the 2SR robot's hybrid kinematics as a continuous-time Drake system."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import (BasicVector, EventStatus, LeafSystem,
                                       UnrestrictedUpdateEvent, WitnessFunctionDirection)

from twosr_drake.kinematics import StiffnessMode, applied_command, jacobian, wheel_map
from twosr_drake.params import RobotParams
from twosr_drake.systems.lifetime import weak_callback


class HybridKinematicPlant(LeafSystem):
    """q_dot = J(q, s) u (paper eq. 9) with the cable-chain stop at |kappa| = pi/(2L).

    Input ports:
        velocity_command (5): u = [v_x, v_y, omega, v1, v2] (m/s, rad/s).
        stiffness (2): physical stiffness per segment, 0 rigid, 1 flexible (> 0.5 counts as
            flexible).
    Output ports:
        configuration (5): q = [x, y, theta, kappa1, kappa2] (continuous state).
        wheel_velocities (4): [head w1, head w2, tail w1, tail w2] (rad/s) of the applied command.

    A rigid segment's curvature never changes (its rows of J are zero). Witness functions
    locate the instant a curvature reaches the chain stop and clamp it there, so the state
    never leaves the valid set; past the stop the blocked soft input is dropped.
    """

    # No instance __dict__ of its own (the base's is used): see systems/lifetime.py.
    __slots__ = ()

    def __init__(self, params: RobotParams | None = None, *, initial_configuration=None):
        super().__init__()
        self._params = params if params is not None else RobotParams()
        q0 = np.zeros(5) if initial_configuration is None else np.asarray(initial_configuration, float)
        self._velocity_port = self.DeclareVectorInputPort("velocity_command", 5)
        self._stiffness_port = self.DeclareVectorInputPort("stiffness", 2)
        state_index = self.DeclareContinuousState(BasicVector(q0))
        self.DeclareStateOutputPort("configuration", state_index)
        self.DeclareVectorOutputPort("wheel_velocities", 4, weak_callback(self._calc_wheel_velocities))
        self._witnesses = [
            self.MakeWitnessFunction(
                f"kappa{j + 1}_at_{side}_stop", WitnessFunctionDirection.kPositiveThenNonPositive,
                weak_callback(self._distance_to_stop, j, sign),
                UnrestrictedUpdateEvent(weak_callback(self._clamp_to_stop)))
            for j in (0, 1) for side, sign in (("upper", 1.0), ("lower", -1.0))]

    def _inputs(self, context):
        """q, mode, J(q, mode) and the applied command, J evaluated once."""
        q = context.get_continuous_state_vector().CopyToVector()
        u = self._velocity_port.Eval(context)
        mode = StiffnessMode.from_stiffness(self._stiffness_port.Eval(context))
        jac = jacobian(q, mode, self._params)
        return q, mode, jac, applied_command(q, mode, u, self._params, jac=jac)

    def DoCalcTimeDerivatives(self, context, derivatives):
        _, _, jac, u = self._inputs(context)
        derivatives.get_mutable_vector().SetFromVector(jac @ u)

    def _calc_wheel_velocities(self, context, output):
        q, mode, jac, u = self._inputs(context)
        output.SetFromVector(wheel_map(q, mode, self._params, jac=jac) @ u)

    def DoGetWitnessFunctions(self, context):
        return self._witnesses

    def _distance_to_stop(self, context, j: int, sign: float) -> float:
        kappa = context.get_continuous_state_vector().GetAtIndex(3 + j)
        return self._params.curvature_limit_per_m - sign * kappa

    def _clamp_to_stop(self, context, event, state):
        q = context.get_continuous_state_vector().CopyToVector()
        limit = self._params.curvature_limit_per_m
        q[3:5] = np.clip(q[3:5], -limit, limit)
        state.get_mutable_continuous_state().get_mutable_vector().SetFromVector(q)
        return EventStatus.Succeeded()
