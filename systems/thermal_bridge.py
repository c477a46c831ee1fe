"""ThermalBridge: heaters, Field's metal and thermistors of the two bridge segments."""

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

from twosr_drake import thermal
from twosr_drake.parameter_vector import ParameterLayout
from twosr_drake.params import ThermalParams
from twosr_drake.scalars import float_value
from twosr_drake.systems.lifetime import weak_callback
from twosr_drake.systems.parameter_view import declare_parameter_view

THERMAL_PARAMETER_FIELDS = tuple(
    f"segments[{i}].{name}"
    for i in (0, 1)
    for name in (
        "heat_capacity_J_per_K",
        "latent_heat_J",
        "loss_conductance_W_per_K",
        "sensor_time_constant_s",
    )
) + (
    "ambient_degC",
    "melting_point_degC",
    "supply_voltage_V",
    "heater_module_resistance_ohm",
    "flexible_liquid_fraction",
    "rigid_liquid_fraction",
)
"""ThermalParams fields in the bridge's ``thermal_parameters`` numeric parameter, in order."""


@TemplateSystem.define("ThermalBridge_")
def ThermalBridge_(T):

    class Impl(LeafSystem_[T]):
        """The physical thermal state of the variable-stiffness bridge (model: twosr_drake.thermal).

        Input ports:
            heater_duty (2): PWM duty of each segment's heater, 0..1 (clipped).
        Output ports:
            sensor_temperature (2): what each NTC thermistor reads (degC), lagging the alloy.
            alloy_temperature (2): temperature of each heated node (degC).
            liquid_fraction (2): fraction of each segment's alloy that is liquid, 0..1.
            stiffness (2): physical phase, 1 where the alloy is molten enough to bend, else 0.
                This is the truth the plant's ``stiffness`` input takes.

        Continuous state: [e1, e2, T_s1, T_s2], the enthalpies of the heated nodes (J, from solid
        alloy at the melting point) and the thermistor temperatures. Discrete state: the phase.
        Witness functions locate the instant the liquid fraction crosses its threshold, so the
        phase flips at that instant and not at the next step. Every output depends on state only.

        Numeric parameter ``thermal_parameters``: the numbers of ``THERMAL_PARAMETER_FIELDS``
        (each segment's C, L, G and sensor lag; ambient, melting point, supply, heater
        resistance and the phase fractions), default from ``params``. Every calculation reads
        them from the context, so contexts of one bridge can have different physics
        (``set_thermal_params``); the heater module count stays structural.

        Scalar types: float, AutoDiffXd (``ToAutoDiffXd()``: ``Linearize`` and
        ``FirstOrderTaylorApproximation`` of the heat balance) and Expression (``ToSymbolic()``).
        """

        # No instance __dict__ of its own (the base's is used): see systems/lifetime.py.
        # The base LeafSystem_[T] reads as Any (pydrake untyped), and mypy then takes these
        # empty slots as the only attributes: its [misc] on each assignment below is that.
        __slots__ = ()

        def _construct(self, params: ThermalParams | None = None, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._params = params if params is not None else ThermalParams()  # type: ignore[misc]
            self._layout = ParameterLayout.of(self._params, THERMAL_PARAMETER_FIELDS)  # type: ignore[misc]
            self._parameter_index = self.DeclareNumericParameter(  # type: ignore[misc]
                BasicVector_[T](np.array([T(v) for v in self._layout.vector(self._params)]))
            )
            # The ThermalParams rebuilt from the parameter, once per parameter change (every
            # derivative needs it, and rebuilding costs more than the heat balance itself).
            self._params_cache_index = declare_parameter_view(  # type: ignore[misc]
                self, "thermal_params", weak_callback(self._thermal_params_of_parameter)
            )
            ambient = self._params.ambient_degC
            x0 = [thermal.enthalpy_J(seg, self._params, ambient) for seg in self._params.segments]
            self.DeclareContinuousState(
                BasicVector_[T](np.array([T(v) for v in x0 + [ambient, ambient]]))
            )
            self._phase_index = self.DeclareDiscreteState(2)  # type: ignore[misc]
            self._duty_port = self.DeclareVectorInputPort("heater_duty", 2)  # type: ignore[misc]
            state_only = {self.xc_ticket()}
            self.DeclareVectorOutputPort(
                "sensor_temperature",
                2,
                weak_callback(self._calc_sensor),
                prerequisites_of_calc=state_only,
            )
            self.DeclareVectorOutputPort(
                "alloy_temperature",
                2,
                weak_callback(self._calc_alloy),
                prerequisites_of_calc=state_only,
            )
            self.DeclareVectorOutputPort(
                "liquid_fraction",
                2,
                weak_callback(self._calc_liquid_fraction),
                prerequisites_of_calc=state_only,
            )
            self.DeclareStateOutputPort("stiffness", self._phase_index)
            direction = WitnessFunctionDirection.kPositiveThenNonPositive
            self._melt_witnesses = [  # type: ignore[misc]
                self.MakeWitnessFunction(
                    f"segment{i + 1}_turns_flexible",
                    direction,
                    weak_callback(self._enthalpy_below_flexible, i),
                    UnrestrictedUpdateEvent_[T](weak_callback(self._flip, i, 1.0)),
                )
                for i in (0, 1)
            ]
            self._freeze_witnesses = [  # type: ignore[misc]
                self.MakeWitnessFunction(
                    f"segment{i + 1}_turns_rigid",
                    direction,
                    weak_callback(self._enthalpy_above_rigid, i),
                    UnrestrictedUpdateEvent_[T](weak_callback(self._flip, i, 0.0)),
                )
                for i in (0, 1)
            ]

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._params, converter=converter)

        def thermal_params(self, context) -> ThermalParams:
            """This context's bridge parameters (its numeric parameter over the defaults)."""
            return self.get_cache_entry(self._params_cache_index).Eval(context)

        def _thermal_params_of_parameter(self, context) -> ThermalParams:
            return self._layout.apply(
                self._params, context.get_numeric_parameter(self._parameter_index).CopyToVector()
            )

        def set_thermal_params(self, context, params: ThermalParams) -> None:
            """Give this context other bridge physics, starting in equilibrium at its ambient.

            The state is reset as a new bridge's would be (enthalpy and sensor at
            ``params.ambient_degC``); ``set_temperatures`` may follow.
            """
            context.get_mutable_numeric_parameter(self._parameter_index).SetFromVector(
                self._layout.vector(params)
            )
            self.set_temperatures(context, params.ambient_degC)

        def set_temperatures(self, context, degC) -> None:
            """Start both nodes of each segment at a temperature, in equilibrium.

            The phase is made consistent: solid at or below the melting point, liquid above.

            Args:
                context: this system's context.
                degC: one temperature for both segments, or one per segment.
            """
            params = self.thermal_params(context)
            temperatures = np.broadcast_to(np.asarray(degC, dtype=float), (2,))
            enthalpies = [
                thermal.enthalpy_J(seg, params, t) for seg, t in zip(params.segments, temperatures)
            ]
            context.SetContinuousState(np.concatenate([enthalpies, temperatures]))
            phase = [
                1.0 if thermal.liquid_fraction(seg, e) >= params.flexible_liquid_fraction else 0.0
                for seg, e in zip(params.segments, enthalpies)
            ]
            context.SetDiscreteState(self._phase_index, phase)

        def DoCalcTimeDerivatives(self, context, derivatives):
            x = context.get_continuous_state_vector().CopyToVector()
            duty = self._duty_port.Eval(context)
            params = self.thermal_params(context)
            rates = [
                thermal.time_derivatives(seg, params, x[i], x[2 + i], duty[i])
                for i, seg in enumerate(params.segments)
            ]
            derivatives.get_mutable_vector().SetFromVector(
                np.array([rates[0][0], rates[1][0], rates[0][1], rates[1][1]])
            )

        def DoGetWitnessFunctions(self, context):
            # Only the crossing that would change the current phase is watched.
            phase = context.get_discrete_state(self._phase_index).get_value()
            return [
                self._freeze_witnesses[i]
                if float_value(phase[i]) > 0.5
                else self._melt_witnesses[i]
                for i in (0, 1)
            ]

        def _enthalpy(self, context, i: int) -> float:
            return context.get_continuous_state_vector().GetAtIndex(i)

        def _enthalpy_below_flexible(self, context, i: int) -> float:
            params = self.thermal_params(context)
            return thermal.flexible_enthalpy_J(params.segments[i], params) - self._enthalpy(
                context, i
            )

        def _enthalpy_above_rigid(self, context, i: int) -> float:
            params = self.thermal_params(context)
            return self._enthalpy(context, i) - thermal.rigid_enthalpy_J(params.segments[i], params)

        def _flip(self, context, event, state, i: int, phase: float):
            state.get_mutable_discrete_state(self._phase_index).SetAtIndex(i, T(phase))
            return EventStatus.Succeeded()

        def _calc_sensor(self, context, output):
            output.SetFromVector(context.get_continuous_state_vector().CopyToVector()[2:])

        def _calc_alloy(self, context, output):
            x = context.get_continuous_state_vector().CopyToVector()
            params = self.thermal_params(context)
            output.SetFromVector(
                np.array(
                    [
                        thermal.alloy_temperature_degC(seg, params, x[i])
                        for i, seg in enumerate(params.segments)
                    ]
                )
            )

        def _calc_liquid_fraction(self, context, output):
            x = context.get_continuous_state_vector().CopyToVector()
            output.SetFromVector(
                np.array(
                    [
                        thermal.liquid_fraction(seg, x[i])
                        for i, seg in enumerate(self.thermal_params(context).segments)
                    ]
                )
            )

    return Impl


ThermalBridge = ThermalBridge_[None]
"""The float bridge (``ThermalBridge_[float]``); ``ToAutoDiffXd()`` and ``ToSymbolic()`` convert it."""
