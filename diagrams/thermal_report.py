"""Stiffness-transition runs of the FSM closing the loop on the thermal bridge, and their plot.

The diagram is the firmware loop of one LU pair on its own::

    request source -> StiffnessFSM --heater_duty--> ThermalBridge --sensor_temperature--> (FSM)

``run_thermal_cycle`` melts both segments, holds them flexible and solidifies them again, like
the paper's transition analysis (Supporting Information S3), and plots the run;
``simulate_transition_s`` measures one transition per segment.
"""

from __future__ import annotations

import dataclasses as dc
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from pydrake.systems.analysis import Simulator  # noqa: E402
from pydrake.systems.framework import DiagramBuilder, EventStatus  # noqa: E402
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, TrajectorySource  # noqa: E402
from pydrake.trajectories import PiecewisePolynomial  # noqa: E402

from twosr_drake.diagrams.log_plots import SEGMENT_COLORS, side_legend  # noqa: E402
from twosr_drake.figures import save_figure  # noqa: E402
from twosr_drake.params import Params  # noqa: E402
from twosr_drake.stiffness import FsmState, Request, SegmentFsm  # noqa: E402
from twosr_drake.systems.stiffness_fsm import StiffnessFSM  # noqa: E402
from twosr_drake.systems.thermal_bridge import ThermalBridge  # noqa: E402
from twosr_drake.thermal import transition_duration_s  # noqa: E402

ACCURACY = 1e-6
"""Integration accuracy set in the context: the witness functions need one to isolate the
phase flips, and at 1e-6 the flips land within microseconds of the closed form."""

TAIL_S = 20.0
"""Simulated time kept after the last solidification of a cycle, to show the sensor settle."""

HOLD_S = 60.0
"""Default time both segments are held flexible in the cycle (s)."""


def _add_loop(builder: DiagramBuilder, params: Params, request_port):
    fsm = builder.AddNamedSystem("stiffness_fsm", StiffnessFSM(params.fsm, params.thermal))
    bridge = builder.AddNamedSystem("thermal_bridge", ThermalBridge(params.thermal))
    builder.Connect(request_port, fsm.GetInputPort("stiffness_request"))
    builder.Connect(fsm.GetOutputPort("heater_duty"), bridge.GetInputPort("heater_duty"))
    builder.Connect(
        bridge.GetOutputPort("sensor_temperature"), fsm.GetInputPort("sensor_temperature")
    )
    return fsm, bridge


def _simulator(diagram, accuracy: float) -> Simulator:
    simulator = Simulator(diagram)
    simulator.get_mutable_context().SetAccuracy(accuracy)
    return simulator


def simulate_transition_s(
    params: Params, start_degC: float, to_flexible: bool, *, accuracy: float = ACCURACY
) -> np.ndarray:
    """Simulated duration of one transition of both segments, from the request to the flip.

    Both segments start in equilibrium at ``start_degC``, the FSM in RIGID (to melt) or
    FLEXIBLE (to solidify), and the request is constant from t = 0. The run stops when every
    segment has flipped or faulted (a transition that outlasts its timeout faults).

    Returns:
        Per segment, the time the FSM entered the target state (s); NaN for a fault.
    """
    builder = DiagramBuilder()
    request = Request.MELT if to_flexible else Request.SOLIDIFY
    source = builder.AddNamedSystem("stiffness_request", ConstantVectorSource([float(request)] * 2))
    fsm, bridge = _add_loop(builder, params, source.get_output_port())
    diagram = builder.Build()
    simulator = _simulator(diagram, accuracy)
    root = simulator.get_mutable_context()
    fsm_context = fsm.GetMyMutableContextFromRoot(root)
    bridge.set_temperatures(bridge.GetMyMutableContextFromRoot(root), start_degC)
    start = FsmState.RIGID if to_flexible else FsmState.FLEXIBLE
    fsm.set_segment_states(fsm_context, [SegmentFsm(start)] * 2)
    target = FsmState.FLEXIBLE if to_flexible else FsmState.RIGID

    def done(context):
        states = [s.state for s in fsm.segment_states(fsm_context)]
        if all(s in (target, FsmState.FAULT) for s in states):
            return EventStatus.ReachedTermination(diagram, "all segments flipped or faulted")
        return EventStatus.DidNothing()

    simulator.set_monitor(done)
    simulator.AdvanceTo(
        max(params.fsm.melt_timeout_s, params.fsm.solidify_timeout_s)
        + 2 * params.fsm.control_period_s
    )
    return np.array(
        [s.entered_s if s.state == target else math.nan for s in fsm.segment_states(fsm_context)]
    )


@dc.dataclass
class ThermalCycleResult:
    """What a melt -> hold -> solidify cycle measured.

    Args:
        melt_duration_s: per segment, from the melt request to FLEXIBLE (NaN if never).
        solidify_duration_s: per segment, from the solidify request to RIGID (NaN if never).
        max_sensor_degC: per segment, the highest thermistor reading of the run.
        min_hold_liquid_fraction: per segment, the lowest liquid fraction while held FLEXIBLE.
        plot_path: the PNG written.
        vector_path: the SVG copy written beside it.
    """

    melt_duration_s: list[float]
    solidify_duration_s: list[float]
    max_sensor_degC: list[float]
    min_hold_liquid_fraction: list[float]
    plot_path: Path
    vector_path: Path | None = None

    @property
    def files(self) -> list[Path]:
        """Every file the cycle wrote."""
        return [p for p in (self.plot_path, self.vector_path) if p is not None]


def _round_up(t: float, period: float) -> float:
    return math.ceil(t / period - 1e-9) * period


def run_thermal_cycle(
    params: Params | None = None,
    out_dir: str | Path = ".",
    *,
    start_degC: float | None = None,
    hold_s: float = HOLD_S,
    accuracy: float = ACCURACY,
    filename: str = "thermal_cycle.png",
) -> ThermalCycleResult:
    """Melt both segments, hold them flexible, solidify them; plot and measure the run.

    The request schedule is planned with ``transition_duration_s``: melt at t = 0, solidify
    ``hold_s`` after the slower segment is expected to be flexible, and stop ``TAIL_S`` after
    the slower one is expected rigid. The durations reported are measured in the simulation.

    Args:
        params: project parameters (defaults if None).
        out_dir: directory of the PNG (created if missing).
        start_degC: initial temperature of both segments; default the ambient temperature.
        hold_s: time held flexible before the solidify request.
        accuracy: integration accuracy (see ACCURACY).
        filename: name of the PNG.
    """
    params = params if params is not None else Params()
    start = params.thermal.ambient_degC if start_degC is None else start_degC
    period = params.fsm.control_period_s
    melt_s = [transition_duration_s(seg, start, True, params) for seg in (1, 2)]
    t_solidify = _round_up(min(max(melt_s), params.fsm.melt_timeout_s) + hold_s, period)
    hot = params.fsm.hold_setpoint_degC
    cool_s = [transition_duration_s(seg, hot, False, params) for seg in (1, 2)]
    t_end = t_solidify + min(max(cool_s), params.fsm.solidify_timeout_s) + TAIL_S

    builder = DiagramBuilder()
    # ZeroOrderHold takes one sample per break; the last one only closes the final step.
    schedule = PiecewisePolynomial.ZeroOrderHold(
        [0.0, t_solidify, t_end],
        np.array([[Request.MELT, Request.SOLIDIFY, Request.SOLIDIFY]] * 2, float),
    )
    source = builder.AddNamedSystem("stiffness_request", TrajectorySource(schedule))
    fsm, bridge = _add_loop(builder, params, source.get_output_port())
    ports = {
        "sensor": bridge.GetOutputPort("sensor_temperature"),
        "alloy": bridge.GetOutputPort("alloy_temperature"),
        "liquid": bridge.GetOutputPort("liquid_fraction"),
        "stiffness": bridge.GetOutputPort("stiffness"),
        "state": fsm.GetOutputPort("fsm_state"),
        "duty": fsm.GetOutputPort("heater_duty"),
    }
    loggers = {
        name: LogVectorOutput(port, builder, publish_period=period) for name, port in ports.items()
    }
    diagram = builder.Build()
    simulator = _simulator(diagram, accuracy)
    root = simulator.get_mutable_context()
    fsm_context = fsm.GetMyMutableContextFromRoot(root)
    bridge.set_temperatures(bridge.GetMyMutableContextFromRoot(root), start)

    # The FSM records when it entered each state; read it before the solidify request lands.
    simulator.AdvanceTo(t_solidify)
    melted = [
        s.entered_s if s.state == FsmState.FLEXIBLE else math.nan
        for s in fsm.segment_states(fsm_context)
    ]
    simulator.AdvanceTo(t_end)
    solid = [
        s.entered_s - t_solidify if s.state == FsmState.RIGID else math.nan
        for s in fsm.segment_states(fsm_context)
    ]

    logs = {name: logger.FindLog(root) for name, logger in loggers.items()}
    times = logs["sensor"].sample_times()
    data = {name: log.data() for name, log in logs.items()}
    held = data["state"] == float(FsmState.FLEXIBLE)
    min_hold = [
        float(data["liquid"][i][held[i]].min()) if held[i].any() else math.nan for i in (0, 1)
    ]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    png, vector = _plot_cycle(times, data, params, t_solidify, out / filename)
    return ThermalCycleResult(
        melted, solid, [float(v) for v in data["sensor"].max(axis=1)], min_hold, png, vector
    )


def _plot_cycle(times, data, params: Params, t_solidify: float, path: Path) -> list[Path]:
    fsm, thermal = params.fsm, params.thermal
    colors = (SEGMENT_COLORS[1], SEGMENT_COLORS[2])
    fig, axes = plt.subplots(
        4,
        1,
        figsize=(9, 10),
        sharex=True,
        layout="constrained",
        gridspec_kw={"height_ratios": [3, 1.2, 1.2, 1.2]},
    )
    ax = axes[0]
    for i in (0, 1):
        ax.plot(times, data["sensor"][i], color=colors[i], label=f"segment {i + 1} sensor")
        ax.plot(
            times,
            data["alloy"][i],
            color=colors[i],
            linestyle="--",
            linewidth=1,
            label=f"segment {i + 1} alloy",
        )
    # One line per temperature, with every role it plays (the melt threshold is the melting
    # point), named in the key beside the axes: a label written on the axes lies under the
    # curves that cross it.
    lines: dict[float, list[str]] = {}
    for value, label in (
        (fsm.melt_threshold_degC, "melt threshold"),
        (thermal.melting_point_degC, "melting point"),
        (fsm.solidify_threshold_degC, "solidify threshold"),
        (fsm.max_temperature_degC, "fault limit"),
    ):
        lines.setdefault(value, []).append(label)
    for (value, labels), style in zip(lines.items(), ("--", ":", "-.", (0, (5, 1, 1, 1, 1, 1)))):
        ax.axhline(
            value,
            color="k",
            linestyle=style,
            linewidth=0.8,
            label=f"{' = '.join(labels)} {value:g} °C",
        )
    ax.axvline(t_solidify, color="k", linewidth=0.6, label="solidify request")
    ax.set_ylabel("temperature (°C)")
    ax.set_title("Stiffness transitions: melt, hold flexible, solidify")
    for i in (0, 1):
        axes[1].plot(
            times, data["liquid"][i], color=colors[i], label=f"segment {i + 1} liquid fraction"
        )
        axes[1].step(
            times,
            data["stiffness"][i],
            where="post",
            color=colors[i],
            linestyle="--",
            linewidth=1,
            label=f"segment {i + 1} physical stiffness",
        )
        axes[2].step(
            times,
            data["state"][i] + 0.08 * i,
            where="post",
            color=colors[i],
            label=f"segment {i + 1}",
        )
        axes[3].step(
            times, data["duty"][i], where="post", color=colors[i], label=f"segment {i + 1}"
        )
    axes[1].set_ylabel("phase (0-1)")
    axes[2].set_yticks([s.value for s in FsmState], [s.name for s in FsmState], fontsize=7)
    axes[2].set_ylabel("FSM state")
    axes[3].set_ylabel("heater duty (0-1)")
    axes[3].set_xlabel("time (s)")
    for ax in axes[1:]:
        ax.axvline(t_solidify, color="k", linewidth=0.6)
    for ax in axes:
        side_legend(ax)
    fig.align_ylabels(axes)
    return save_figure(fig, path)
