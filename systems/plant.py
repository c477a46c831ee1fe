"""HybridKinematicPlant: the 2SR robot's hybrid kinematics as a continuous-time Drake system."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import (
    BasicVector_,
    EventStatus,
    LeafSystem_,
    UnrestrictedUpdateEvent_,
    WitnessFunctionDirection,
)
from pydrake.systems.scalar_conversion import TemplateSystem

from twosr_drake.kinematics import StiffnessMode, applied_command, jacobian, wheel_map
from twosr_drake.params import RobotParams
from twosr_drake.scalars import float_value
from twosr_drake.systems.lifetime import weak_callback


@TemplateSystem.define("HybridKinematicPlant_")
def HybridKinematicPlant_(T):

    class Impl(LeafSystem_[T]):
        """q_dot = J(q, s) u (paper eq. 9) with the cable-chain stop at |kappa| = pi/(2L).

        Input ports:
            velocity_command (5): u = [v_x, v_y, omega, v1, v2] (m/s, rad/s).
            stiffness (2): physical stiffness per segment, 0 rigid, 1 flexible (> 0.5 counts
                as flexible).
        Output ports:
            configuration (5): q = [x, y, theta, kappa1, kappa2] (continuous state).
            wheel_velocities (4): [head w1, head w2, tail w1, tail w2] (rad/s) of the applied
                command.

        Numeric parameter ``actuation_gains`` (5): achieved / commanded velocity per input
        (wheel slip), default ``params.efficiency``; per context, so runs of one diagram can
        differ (``set_actuation_gains``).

        A rigid segment's curvature never changes (its rows of J are zero). Witness functions
        locate the instant a flexible segment's curvature reaches the chain stop and clamp it
        there, so the state never leaves the valid set; past the stop the blocked soft input
        is dropped. A rigid segment's stops are not watched (they cannot be reached).

        Scalar types: float, AutoDiffXd (``ToAutoDiffXd()``, so ``Linearize`` and
        ``FirstOrderTaylorApproximation`` work) and Expression (``ToSymbolic()``); the mode
        comes from the stiffness input's value, which must be numeric.
        """

        # No instance __dict__ of its own (the base's is used): see systems/lifetime.py.
        # The base LeafSystem_[T] reads as Any (pydrake untyped), and mypy then takes these
        # empty slots as the only attributes: its [misc] on each assignment below is that.
        __slots__ = ()

        def _construct(
            self, params: RobotParams | None = None, *, initial_configuration=None, converter=None
        ):
            LeafSystem_[T].__init__(self, converter)
            self._params = params if params is not None else RobotParams()  # type: ignore[misc]
            self._q0 = (  # type: ignore[misc]
                np.zeros(5)
                if initial_configuration is None
                else np.asarray(initial_configuration, float)
            )
            eff = self._params.efficiency
            self._velocity_port = self.DeclareVectorInputPort("velocity_command", 5)  # type: ignore[misc]
            self._stiffness_port = self.DeclareVectorInputPort("stiffness", 2)  # type: ignore[misc]
            self._gains_index = self.DeclareNumericParameter(  # type: ignore[misc]
                BasicVector_[T](np.array([T(g) for g in list(eff.rigid) + list(eff.soft)]))
            )
            state_index = self.DeclareContinuousState(
                BasicVector_[T](np.array([T(v) for v in self._q0]))
            )
            self.DeclareStateOutputPort("configuration", state_index)
            self.DeclareVectorOutputPort(
                "wheel_velocities", 4, weak_callback(self._calc_wheel_velocities)
            )
            # Per segment: its upper and lower stop.
            self._witnesses = [  # type: ignore[misc]
                [
                    self.MakeWitnessFunction(
                        f"kappa{j + 1}_at_{side}_stop",
                        WitnessFunctionDirection.kPositiveThenNonPositive,
                        weak_callback(self._distance_to_stop, j, sign),
                        UnrestrictedUpdateEvent_[T](weak_callback(self._clamp_to_stop)),
                    )
                    for side, sign in (("upper", 1.0), ("lower", -1.0))
                ]
                for j in (0, 1)
            ]

        def _construct_copy(self, other, converter=None):
            Impl._construct(
                self, other._params, initial_configuration=other._q0, converter=converter
            )

        def set_actuation_gains(self, context, gains) -> None:
            """Set this context's [v_x, v_y, omega, v1, v2] gains."""
            context.get_mutable_numeric_parameter(self._gains_index).SetFromVector(
                np.asarray(gains, dtype=float if T is float else object)
            )

        def actuation_gains(self, context) -> np.ndarray:
            return context.get_numeric_parameter(self._gains_index).CopyToVector()

        def _mode_rates(self, context, mode: StiffnessMode, wheels: bool) -> np.ndarray:
            """q_dot (5), or the wheel velocities (4) when ``wheels``, in one mode."""
            q = context.get_continuous_state_vector().CopyToVector()
            u = self._velocity_port.Eval(context)
            gains = context.get_numeric_parameter(self._gains_index).CopyToVector()
            # numpy's object-array loops leave floating-point flags behind on Expressions.
            with np.errstate(invalid="ignore", divide="ignore"):
                jac = jacobian(q, mode, self._params)
                applied = applied_command(q, mode, u, self._params, jac=jac, gains=gains)
                if wheels:
                    return wheel_map(q, mode, self._params, jac=jac) @ applied
                return jac @ applied

        def _rates(self, context, wheels: bool) -> np.ndarray:
            """q_dot or the wheel velocities in the mode the stiffness input says.

            A symbolic stiffness with free variables (Drake's symbolic inspection of the
            converted plant asks for one when it looks for direct feedthrough) gives the four
            modes' values under if_then_else.
            """
            if T is float and not np.any(self._velocity_port.Eval(context)):
                # Wheels held (a stiffness transition: most of a reshaping run): nothing moves,
                # the same zeros J(q) @ (gains * 0) gives, without building J every derivative.
                return np.zeros(4 if wheels else 5)
            stiffness = self._stiffness_port.Eval(context)
            if not any(hasattr(s, "GetVariables") and len(s.GetVariables()) for s in stiffness):
                mode = StiffnessMode.from_stiffness([float_value(s) for s in stiffness])
                return self._mode_rates(context, mode, wheels)
            from pydrake.symbolic import Expression, if_then_else

            per_mode = [
                [
                    r if isinstance(r, Expression) else Expression(float(r))
                    for r in self._mode_rates(context, mode, wheels)
                ]
                for mode in StiffnessMode
            ]
            soft1, soft2 = stiffness[0] > 0.5, stiffness[1] > 0.5
            return np.array(
                [
                    if_then_else(
                        soft2, if_then_else(soft1, v[3], v[2]), if_then_else(soft1, v[1], v[0])
                    )
                    for v in zip(*per_mode)
                ]
            )

        def DoCalcTimeDerivatives(self, context, derivatives):
            derivatives.get_mutable_vector().SetFromVector(self._rates(context, wheels=False))

        def _calc_wheel_velocities(self, context, output):
            output.SetFromVector(self._rates(context, wheels=True))

        def DoGetWitnessFunctions(self, context):
            # Only a flexible segment's curvature moves (a rigid one's rows of J are zero), so
            # only its stops can be reached; a phase flip ends the integrator step (the
            # bridge's witness), so the next step asks again with the new stiffness.
            stiffness = self._stiffness_port.Eval(context)
            return [
                witness
                for j in (0, 1)
                if float_value(stiffness[j]) > 0.5
                for witness in self._witnesses[j]
            ]

        def _distance_to_stop(self, context, j: int, sign: float):
            kappa = context.get_continuous_state_vector().GetAtIndex(3 + j)
            return self._params.curvature_limit_per_m - sign * kappa

        def _clamp_to_stop(self, context, event, state):
            q = context.get_continuous_state_vector().CopyToVector()
            limit = self._params.curvature_limit_per_m
            q[3:5] = np.clip(q[3:5], -limit, limit)
            state.get_mutable_continuous_state().get_mutable_vector().SetFromVector(q)
            return EventStatus.Succeeded()

    return Impl


HybridKinematicPlant = HybridKinematicPlant_[None]
"""The float plant (``HybridKinematicPlant_[float]``): ``HybridKinematicPlant(params, initial_configuration=q0)``."""
