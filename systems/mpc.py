"""ModeSwitchedMPC: the four mode MPCs of paper eq. 10 as a zero-order-hold Drake system."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from twosr_drake.control.mpc import ModeSwitchedMpc, Solver
from twosr_drake.kinematics import StiffnessMode
from twosr_drake.parameter_vector import ParameterLayout
from twosr_drake.params import ControlParams, Params
from twosr_drake.systems.lifetime import weak_callback
from twosr_drake.systems.parameter_view import declare_parameter_view

MPC_PARAMETER_FIELDS = (
    "rigid_state_weights",
    "rigid_input_weights",
    "soft_state_weights",
    "soft_input_weights",
    "rigid_velocity_limits",
    "soft_velocity_limit_m_s",
    "rigid_rate_limits",
    "soft_rate_limit_m_s2",
    "wheel_speed_margin",
)
"""ControlParams fields in the MPC's ``mpc_parameters`` numeric parameter (weights and limits);
the horizon, control period, solver and linearization shape the programs and stay structural."""

STATS_FIELDS = ("solve_time_s", "status", "iterations", "failures")
"""Entries of the ``solver_stats`` port. status: 1 solved, 0 failed (zero command), -1 held."""


class ModeSwitchedMPC(LeafSystem):
    """Solves the MPC of the current stiffness mode every control period, holds u in between.

    Input ports:
        configuration (5): measured q = [x, y, theta, kappa1, kappa2].
        reference_configuration (5): q_ref (the heading error is wrapped).
        mode (2): stiffness [s1, s2] to plan for (the FSM's believed stiffness), > 0.5 soft.
        hold (1, optional): > 0.5 holds the wheels at zero without solving (a stiffness
            transition is pending). Left unconnected, the MPC never holds.
        leg_start (5, optional): the start of the planned leg that ends at the reference
            (a VMMP plan's previous waypoint): in the rigid mode the horizon then tracks the
            leg's line (twosr_drake.control.tracking). Left unconnected, every stage aims at
            the reference.
        speed_fraction (1, optional): scales the rigid velocity limits and the leg's pace
            (the plan's local speed). Left unconnected, 1.
    Output ports:
        velocity_command (5): u = [v_x, v_y, omega, v1, v2], constant between solves.
        solver_stats (4): [solve_time_s, status, iterations, failures] of the last update,
            status 1 solved, 0 failed (zero command), -1 held; failures counts all failures.

    The solve runs in a periodic discrete update (never in an output calc), so the outputs are
    state and feed through from nothing. A failed solve gives a zero command and a logged,
    counted failure; it never raises.

    Discrete state: the held command, the statistics, and one warm start per stiffness mode
    (that mode's previous plan shifted by one step, zeros until its first success; in the
    default ``linearization="trajectory"`` it also decides where J is evaluated along the
    horizon). Everything a run remembers is in its context, so two contexts of one system
    (two Monte-Carlo runs, or a context and its clone) never see each other's plans.

    Numeric parameter ``mpc_parameters``: the numbers of ``MPC_PARAMETER_FIELDS`` (default
    from ``params.control``), read from the context at every solve and written into the mode
    programs, which are built once (``set_mpc_params`` gives a context other numbers).

    Args:
        params: all parameters (``robot`` and ``control`` are used).
        solver: optional solver replacing the one ``params.control.solver`` names.
    """

    # No instance __dict__ of its own (the base's is used): see systems/lifetime.py.
    __slots__ = ()

    def __init__(self, params: Params | None = None, *, solver: Solver | None = None):
        super().__init__()
        params = params if params is not None else Params()
        self._mpc = ModeSwitchedMpc(params.robot, params.control, solver=solver)
        self._layout = ParameterLayout.of(params.control, MPC_PARAMETER_FIELDS)
        self._parameter_index = self.DeclareNumericParameter(
            BasicVector(self._layout.vector(params.control))
        )
        self._view_index = declare_parameter_view(
            self, "mpc_params", weak_callback(self._mpc_params_of_parameter)
        )
        self._q_port = self.DeclareVectorInputPort("configuration", 5)
        self._ref_port = self.DeclareVectorInputPort("reference_configuration", 5)
        self._mode_port = self.DeclareVectorInputPort("mode", 2)
        self._hold_port = self.DeclareVectorInputPort("hold", 1)
        self._leg_port = self.DeclareVectorInputPort("leg_start", 5)
        self._speed_port = self.DeclareVectorInputPort("speed_fraction", 1)
        self._u_index = self.DeclareDiscreteState(5)
        self._stats_index = self.DeclareDiscreteState(BasicVector([0.0, -1.0, 0.0, 0.0]))
        self._warm_start_index = {
            mode: self.DeclareDiscreteState(self._mpc.warm_start_size(mode))
            for mode in StiffnessMode
        }
        self.DeclareStateOutputPort("velocity_command", self._u_index)
        self.DeclareStateOutputPort("solver_stats", self._stats_index)
        self.DeclarePeriodicDiscreteUpdateEvent(
            params.control.control_period_s, 0.0, weak_callback(self._update)
        )

    @property
    def controller(self) -> ModeSwitchedMpc:
        """The mode programs (stateless: the run's plans are in the context)."""
        return self._mpc

    def mpc_params(self, context) -> ControlParams:
        """This context's control numbers (its numeric parameter over the controller's), rebuilt
        once per parameter change (systems/parameter_view.py); read-only."""
        return self.get_cache_entry(self._view_index).Eval(context)

    def _mpc_params_of_parameter(self, context) -> ControlParams:
        return self._layout.apply(
            self._mpc.control, context.get_numeric_parameter(self._parameter_index).CopyToVector()
        )

    def set_mpc_params(self, context, control: ControlParams) -> None:
        """Solve this context's programs with ``control``'s weights and limits (its horizon,
        period, solver and linearization are the system's own)."""
        context.get_mutable_numeric_parameter(self._parameter_index).SetFromVector(
            self._layout.vector(control)
        )

    def failure_count(self, context) -> int:
        """Failed solves so far in this context (a run's count, not all runs')."""
        return int(context.get_discrete_state(self._stats_index).get_value()[3])

    def warm_start(self, context, mode) -> np.ndarray:
        """The warm start (shifted previous plan) of a stiffness mode in this context."""
        index = self._warm_start_index[StiffnessMode.from_stiffness(mode)]
        return context.get_discrete_state(index).get_value().copy()

    def _update(self, context, discrete_state):
        stats = context.get_discrete_state(self._stats_index).get_value()
        failures = stats[3]
        if self._hold_port.HasValue(context) and self._hold_port.Eval(context)[0] > 0.5:
            command, new_stats = np.zeros(5), [0.0, -1.0, 0.0, failures]
        else:
            u_prev = context.get_discrete_state(self._u_index).get_value()
            mode = StiffnessMode.from_stiffness(self._mode_port.Eval(context))
            warm_index = self._warm_start_index[mode]
            leg_start = self._leg_port.Eval(context) if self._leg_port.HasValue(context) else None
            speed = self._speed_port.Eval(context)[0] if self._speed_port.HasValue(context) else 1.0
            solution = self._mpc.solve(
                self._q_port.Eval(context),
                self._ref_port.Eval(context),
                mode,
                u_prev,
                context.get_discrete_state(warm_index).get_value(),
                control=self.mpc_params(context),
                leg_start=leg_start,
                speed_fraction=speed,
            )
            discrete_state.get_mutable_vector(warm_index).SetFromVector(solution.warm_start)
            ok = solution.stats.success
            command = solution.command
            new_stats = [
                solution.stats.solve_time_s,
                1.0 if ok else 0.0,
                float(solution.stats.iterations),
                failures + (0.0 if ok else 1.0),
            ]
        discrete_state.get_mutable_vector(self._u_index).SetFromVector(command)
        discrete_state.get_mutable_vector(self._stats_index).SetFromVector(new_stats)
        return EventStatus.Succeeded()
