"""Drawing pieces every report figure shares (report.py, task_report.py, thermal_report.py):
the segments' colours, the side legend, the temperatures with the FSM's thresholds and the
stiffness requests of a SimulationLog. Here, below the figure modules, so each of them
imports these without importing another (report.py composes the others' figures).
"""

from __future__ import annotations

from collections.abc import Sequence

MM_PER_M = 1000.0
SEGMENT_COLORS = {1: "tab:purple", 2: "tab:olive"}
"""One colour per VSS segment in every figure (its curvature, temperatures, stiffness and
flexible shading), away from the default cycle the other curves use."""


def side_legend(ax, **kwargs):
    """A legend beside the axes, so it never hides a curve (the saved box is fitted to it)."""
    if ax.get_legend_handles_labels()[1]:
        ax.legend(
            fontsize=7, loc="upper left", bbox_to_anchor=(1.005, 1.0), borderaxespad=0.0, **kwargs
        )


_THRESHOLD_STYLES = {"melt": "--", "solidify": ":", "fault": "-."}
"""Line style of each FSM temperature threshold (black; named in the legend)."""


def _thresholds(ax, fsm, names: Sequence[str] = ("melt", "solidify", "fault")) -> None:
    """The FSM's temperature thresholds as black lines named in the legend (a label written
    on the axes would sit under the curves that cross it)."""
    values = {
        "melt": fsm.melt_threshold_degC,
        "solidify": fsm.solidify_threshold_degC,
        "fault": fsm.max_temperature_degC,
    }
    for name in names:
        ax.axhline(
            values[name],
            color="k",
            ls=_THRESHOLD_STYLES[name],
            lw=0.8,
            label=f"{name} threshold {values[name]:g} °C",
        )


def segment_temperatures(
    ax, log, fsm, names: Sequence[str] = ("melt", "solidify", "fault")
) -> None:
    """Each segment's thermistor (solid) and, simulated, alloy (dotted) temperature in the
    segment's colour, and the FSM thresholds."""
    for j in (0, 1):
        color = SEGMENT_COLORS[j + 1]
        ax.plot(
            log.time, log.sensor_temperature[:, j], color=color, label=f"segment {j + 1} sensor"
        )
        if "alloy_temperature" in log.signals:
            ax.plot(
                log.time,
                log.alloy_temperature[:, j],
                color=color,
                ls=":",
                label=f"segment {j + 1} alloy",
            )
    _thresholds(ax, fsm, names)
    ax.set_ylabel("temperature (°C)", fontsize=8)


REQUEST_TICKS = ([-1, 0, 1], ["solidify", "keep", "melt"])
"""Stiffness request values (Request: -1 solidify, 0 keep, 1 melt) and their tick labels."""


def stiffness_requests(ax, log) -> None:
    """Each segment's stiffness request on its own axis, in the segment's colour (offset a
    little so equal requests stay apart)."""
    for j in (0, 1):
        ax.step(
            log.time,
            log.stiffness_request[:, j] + 0.04 * j,
            where="post",
            color=SEGMENT_COLORS[j + 1],
            label=f"segment {j + 1} request",
        )
    ax.set_yticks(*REQUEST_TICKS, fontsize=7)
    ax.set_ylabel("stiffness request", fontsize=8)
