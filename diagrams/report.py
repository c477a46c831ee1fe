"""Reports of a run: the diagram graphs, plots of the log, and a summary a reader takes in at once.

``write_report`` writes into one folder:

- ``summary.md``: the outcome, the final error against the goal (with the controller's
  tolerances), the minimum clearance of the footprint with its wheels, and every file of the
  report with what it shows;
- ``diagram.svg``, the control loop (the diagram without its log sinks), and
  ``diagram_full.svg`` with them (Graphviz; ``.dot`` text when ``dot`` is absent);
- ``log.npz``, the SimulationLog arrays, and ``run.mcap``, the same log for Foxglove
  (diagrams/mcap_log.py);
- the figures of ``REPORT_FIGURES``, each a PNG with an SVG beside it (``figures.save_figure``);
- ``animation.html`` when asked (diagrams/animation.py).

Each figure writer takes a ``ReportInputs`` and returns the files it wrote; a new figure is one
more entry in ``REPORT_FIGURES`` (``FILE_DESCRIPTIONS`` says in the summary what it shows).
"""

from __future__ import annotations

import dataclasses as dc
import math
import shutil
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import shapely  # noqa: E402

from twosr_drake.clearance import ClearanceProfile, clearance_profile  # noqa: E402
from twosr_drake.diagrams.log_plots import (  # noqa: E402
    MM_PER_M,
    SEGMENT_COLORS,
    segment_temperatures,
    side_legend,
    stiffness_requests,
)
from twosr_drake.figures import save_figure  # noqa: E402
from twosr_drake.geometry import footprint_polygon, wrap_angle  # noqa: E402
from twosr_drake.scenario import Scenario  # noqa: E402

if TYPE_CHECKING:
    from twosr_drake.diagrams.simulation import SimulationLog

_CONFIGURATION_LABELS = ("x (m)", "y (m)", "θ (rad)", "κ1 (1/m)", "κ2 (1/m)")
_COMMAND_LABELS = ("v_x (m/s)", "v_y (m/s)", "ω (rad/s)", "v1 (m/s)", "v2 (m/s)")
_CLEARANCE_COLORS = {"obstacles": "tab:red", "manipulandum": "tab:orange", "workspace": "tab:blue"}
_CLEARANCE_NAMES = {
    "obstacles": "obstacles",
    "manipulandum": "manipulandum",
    "workspace": "workspace boundary",
}

TERMINATIONS = {
    "goal_reached": "goal reached",
    "time_budget": "time budget ran out before the goal was reached",
    "schedule_complete": "schedule replayed to its end",
    "task_complete": "task completed (traverse, grasp, transport)",
    "collision": "collision: the footprint (wheels included) met an obstacle or a wall, the run "
    "ended there (exit status 5)",
    "hardware_fault": "stopped by a hardware fault",
    "stopped": "stopped on request (SIGINT/SIGTERM)",
}
"""How summary.md words each SimulationLog.termination (others are shown as they are)."""

FILE_DESCRIPTIONS = {
    "summary.md": "this summary",
    "diagram": "the control loop: Drake diagram without its log sinks",
    "diagram_full": "the full Drake diagram, log sinks included",
    "log": "every logged signal (SimulationLog.load)",
    "overview": "the run at a glance, like the paper's Fig. 7: pose, shape, temperatures, "
    "body, angular and LU velocity inputs, stiffness, clearance to the obstacles",
    "clearance": "footprint clearance (wheels included) over time, like Fig. 7's clearance plot",
    "trajectory": "top view: obstacles, path of {B} from its start to its end, robot outlines "
    "colored by time, the object at its start and end, the closest approach",
    "configuration": "configuration q(t) against the goal",
    "commands": "velocity commands and wheel speeds against the wheel limit",
    "thermal": "temperatures against the FSM thresholds; per segment physical and believed "
    "stiffness; the stiffness requests",
    "voronoi": "VMMP: Voronoi diagram and traversable passages (Fig. 3-4)",
    "paths": "VMMP: control-point paths before and after smoothing (Fig. 5)",
    "key_configurations": "VMMP: key configurations Q* (Fig. 6)",
    "waypoints": "VMMP: the waypoints the controller follows, reshapes in red",
    "grasp": "full-body grasp like the paper's Fig. 8: pose, shape, temperatures, inputs",
    "transport": "object transport like Fig. 9: time-lapse, velocities, trajectories, "
    "orientations, tracking error",
    "animation": "top-down animation with a time readout; open in a browser",
    "scenario": "the scenario as it was run, overrides applied",
    "run": "package versions, command, times, outcome and exit status of the run",
    "run.mcap": "the log as MCAP with Foxglove schemas (diagrams/mcap_log.py): open it in "
    "Foxglove with the layout the package ships",
}
"""What each report file shows, by file stem (the PNG and its SVG share one line), or by
file name where one stem names two files (run.yaml and run.mcap)."""


@dc.dataclass(frozen=True)
class ReportInputs:
    """What a figure writer may draw on.

    Fields:
        log: the run's SimulationLog.
        scenario: the scenario that was run.
        clearance: the footprint clearances of every logged configuration.
        out_dir: the report folder.
    """

    log: SimulationLog
    scenario: Scenario
    clearance: ClearanceProfile
    out_dir: Path


FigureWriter = Callable[[ReportInputs], list]


def _parse_dot(dot_text: str) -> list[Any]:
    import pydot

    graphs = pydot.graph_from_dot_data(dot_text)
    if not graphs:
        raise ValueError("the diagram's Graphviz text does not parse as DOT")
    return graphs


def _svg(dot_text: str, path: Path) -> Path:
    import pyparsing

    try:
        (graph,) = _parse_dot(dot_text)
    finally:
        # pyparsing's packrat cache (matplotlib turns it on) keeps the parse's exceptions,
        # whose tracebacks hold every calling frame, and so the diagram and the log, alive.
        pyparsing.ParserElement.reset_cache()
    graph.write_svg(str(path))
    return path


def log_sink_node_ids(diagram) -> set[str]:
    """Graphviz node ids of the diagram's VectorLogSinks (at any depth)."""
    ids: set[str] = set()
    for system in diagram.GetSystems():
        if type(system).__name__ == "VectorLogSink":
            ids.update(port.split(":")[0] for port in system.GetGraphvizFragment().input_ports)
        elif hasattr(system, "GetSystems"):
            ids |= log_sink_node_ids(system)
    return ids


def _without_nodes(dot_text: str, node_ids: set[str]) -> str:
    """The DOT text with the named nodes and every edge into or out of them removed."""
    import pyparsing

    try:
        (graph,) = _parse_dot(dot_text)
    finally:
        pyparsing.ParserElement.reset_cache()

    def strip(g) -> None:
        for edge in g.get_edges():
            ends = {str(edge.get_source()).split(":")[0], str(edge.get_destination()).split(":")[0]}
            if ends & node_ids:
                g.del_edge(edge.get_source(), edge.get_destination())
        for node in node_ids:
            g.del_node(node)
        for sub in g.get_subgraphs():
            strip(sub)

    strip(graph)
    return graph.to_string()


def write_diagram_graph(diagram, out_dir: Path, *, max_depth: int = 2) -> list[Path]:
    """Save the diagram as diagram.svg (its log sinks left out: the control loop) and
    diagram_full.svg (everything) through Graphviz, or as .dot text when `dot` is absent."""
    full = diagram.GetGraphvizString(max_depth=max_depth)
    loop = _without_nodes(full, log_sink_node_ids(diagram))
    if shutil.which("dot") is None:
        paths = [out_dir / "diagram.dot", out_dir / "diagram_full.dot"]
        for path, text in zip(paths, (loop, full)):
            path.write_text(text)
        return paths
    return [_svg(loop, out_dir / "diagram.svg"), _svg(full, out_dir / "diagram_full.svg")]


def _plot_rows(ax_rows, time, data, labels, colors=None):
    for i, (ax, label) in enumerate(zip(ax_rows, labels)):
        ax.plot(time, data[:, i], color=None if colors is None else colors[i])
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)


def _goal(scenario: Scenario | None):
    return None if scenario is None else scenario.goal.configuration


def plot_configuration(log, path: Path, scenario: Scenario | None = None) -> list[Path]:
    """q(t), one row per entry, with the goal value dashed when the scenario has one."""
    fig, axes = plt.subplots(5, 1, figsize=(8, 9), sharex=True, layout="constrained")
    _plot_rows(axes, log.time, log.configuration, _CONFIGURATION_LABELS)
    goal = _goal(scenario)
    if goal is not None:
        for ax, value in zip(axes, goal):
            ax.axhline(value, color="tab:red", ls="--", lw=0.8, label="goal")
        side_legend(axes[0])
    axes[0].set_title(f"{log.scenario_name}: configuration q(t)")
    axes[-1].set_xlabel("time (s)")
    return save_figure(fig, path)


def plot_commands(log, path: Path, wheel_limit_rad_s: float) -> list[Path]:
    fig, axes = plt.subplots(6, 1, figsize=(8, 10), sharex=True, layout="constrained")
    _plot_rows(axes[:5], log.time, log.velocity_command, _COMMAND_LABELS)
    axes[0].set_title(f"{log.scenario_name}: velocity commands and wheel speeds")
    ax = axes[5]
    for i, name in enumerate(("head w1", "head w2", "tail w1", "tail w2")):
        ax.plot(log.time, log.wheel_velocities[:, i], label=name)
    for sign in (1, -1):
        ax.axhline(
            sign * wheel_limit_rad_s,
            color="k",
            ls="--",
            lw=0.8,
            label=f"limit ±{wheel_limit_rad_s:g} rad/s" if sign > 0 else None,
        )
    ax.set_ylabel("wheel speed (rad/s)", fontsize=8)
    side_legend(ax)
    ax.grid(alpha=0.3)
    ax.set_xlabel("time (s)")
    return save_figure(fig, path)


def plot_thermal(log, path: Path, fsm) -> list[Path]:
    """Sensor (and, simulated, alloy) temperatures against the FSM thresholds; per segment the
    physical stiffness (simulated) and the FSM's belief; the stiffness requests. Each segment
    has one colour throughout."""
    fig, axes = plt.subplots(
        4,
        1,
        figsize=(9, 8.5),
        sharex=True,
        layout="constrained",
        gridspec_kw={"height_ratios": [1.6, 1, 1, 1]},
    )
    segment_temperatures(axes[0], log, fsm)
    top = max(fsm.max_temperature_degC, float(np.nanmax(log.sensor_temperature)))
    axes[0].set_ylim(top=top + 5.0)
    axes[0].set_title(f"{log.scenario_name}: variable-stiffness bridge")
    for j, ax in zip((0, 1), axes[1:3]):
        color = SEGMENT_COLORS[j + 1]
        if "stiffness" in log.signals:
            ax.step(log.time, log.stiffness[:, j], where="post", color=color, label="physical")
        ax.step(
            log.time,
            log.believed_stiffness[:, j] + 0.04,
            where="post",
            color=color,
            ls="--",
            label="FSM belief",
        )
        ax.set_ylabel(f"segment {j + 1} stiffness", fontsize=8)
        ax.set_yticks([0, 1], ["rigid", "flexible"], fontsize=7)
    stiffness_requests(axes[3], log)
    for ax in axes:
        ax.grid(alpha=0.3)
        side_legend(ax)
    axes[-1].set_xlabel("time (s)")
    return save_figure(fig, path)


def _clearance_curves(
    ax, log, clearance: ClearanceProfile, names: Sequence[str], required_m: float | None = None
) -> None:
    """Clearance curves (mm) of the named ClearanceProfile fields, with the planner's clearance."""
    for name in names:
        values = getattr(clearance, name)
        if not np.all(np.isnan(values)):
            ax.plot(
                log.time,
                MM_PER_M * values,
                color=_CLEARANCE_COLORS[name],
                lw=1.0,
                label=f"to {_CLEARANCE_NAMES[name]}",
            )
    if required_m is not None:
        ax.axhline(
            MM_PER_M * required_m,
            color="k",
            ls="--",
            lw=0.8,
            label=f"planner's clearance {MM_PER_M * required_m:g} mm",
        )
    ax.set_ylim(bottom=0.0)
    ax.set_ylabel("clearance (mm)", fontsize=8)


def plot_overview(
    log,
    path: Path,
    fsm,
    clearance: ClearanceProfile | None = None,
    required_clearance_m: float | None = None,
) -> list[Path]:
    """One page like the paper's Fig. 7: pose, shape, temperatures, the body's and the LUs'
    velocity inputs (each on its own axis: they are different quantities), stiffness and, when
    given and there are obstacles, the footprint clearance to them. Each segment (κ, its
    temperature, its stiffness) has one colour throughout."""
    obstacles = clearance is not None and ClearanceProfile.minimum(clearance.obstacles) is not None
    rows = 9 if obstacles else 8
    fig, axes = plt.subplots(
        rows, 1, figsize=(9, 1.45 * rows + 1.0), sharex=True, layout="constrained"
    )
    q = log.configuration
    for i, label in enumerate(("x", "y")):
        axes[0].plot(log.time, q[:, i], label=label)
    axes[0].set_ylabel("position (m)", fontsize=8)
    axes[1].plot(log.time, q[:, 2], label="θ")
    axes[1].set_ylabel("heading (rad)", fontsize=8)
    for j in (0, 1):
        axes[2].plot(log.time, q[:, 3 + j], color=SEGMENT_COLORS[j + 1], label=f"κ{j + 1}")
    axes[2].set_ylabel("curvature (1/m)", fontsize=8)
    segment_temperatures(axes[3], log, fsm, names=("melt", "solidify"))
    u = log.velocity_command
    for i, label in ((0, "v_x"), (1, "v_y")):
        axes[4].plot(log.time, u[:, i], label=label)
    axes[4].set_ylabel("body velocity (m/s)", fontsize=8)
    axes[5].plot(log.time, u[:, 2], color="tab:green", label="ω")
    axes[5].set_ylabel("ω (rad/s)", fontsize=8)
    for i, label in ((3, "v1"), (4, "v2")):
        axes[6].plot(log.time, u[:, i], label=label)
    axes[6].set_ylabel("LU velocity (m/s)", fontsize=8)
    stiffness, what = _stiffness_shown(log)
    for j in (0, 1):
        axes[7].step(
            log.time,
            stiffness[:, j] + 0.03 * j,
            where="post",
            color=SEGMENT_COLORS[j + 1],
            label=f"s{j + 1}",
        )
    axes[7].set_yticks([0, 1], ["rigid", "flexible"], fontsize=7)
    axes[7].set_ylabel("stiffness" if what == "flexible" else "believed stiffness", fontsize=8)
    if obstacles and clearance is not None:
        _clearance_curves(axes[8], log, clearance, ["obstacles"], required_clearance_m)
    axes[-1].set_xlabel("time (s)")
    termination = TERMINATIONS.get(log.termination, log.termination)
    axes[0].set_title(f"{log.scenario_name}: {termination} at t = {log.time[-1]:.1f} s")
    for ax in axes:
        # The shading's legend entries once, on the stiffness row they mirror.
        _shade_flexible(ax, log, labelled=ax is axes[7])
        side_legend(ax)
        ax.grid(alpha=0.3)
    # One column of y labels, left of the widest tick labels, so none runs into a tick.
    fig.align_ylabels(axes)
    return save_figure(fig, path)


def _stiffness_shown(log) -> tuple[np.ndarray, str]:
    """The physical stiffness of a simulation, else (a robot) the FSM's belief, and its name."""
    if "stiffness" in log.signals:
        return np.asarray(log.stiffness), "flexible"
    return np.asarray(log.believed_stiffness), "believed flexible"


def _flexible_spans(log):
    """(start s, end s, segment 1 or 2) of every stretch a segment was physically flexible
    (believed flexible, on a robot)."""
    spans = []
    stiffness, _ = _stiffness_shown(log)
    for j in (0, 1):
        flexible = stiffness[:, j] > 0.5
        edges = np.flatnonzero(np.diff(np.r_[False, flexible, False].astype(int)))
        for start, stop in zip(edges[::2], edges[1::2]):
            spans.append((log.time[start], log.time[min(stop, len(log.time) - 1)], j + 1))
    return spans


def _shade_flexible(ax, log, labelled: bool = True) -> None:
    """Shade the stretches each segment is flexible (the stiffness input of Fig. 7)."""
    named = set() if labelled else {1, 2}
    _, what = _stiffness_shown(log)
    for start, stop, segment in _flexible_spans(log):
        ax.axvspan(
            start,
            stop,
            color=SEGMENT_COLORS[segment],
            alpha=0.12,
            lw=0,
            label=None if segment in named else f"segment {segment} {what}",
        )
        named.add(segment)


def plot_clearance(
    log, path: Path, clearance: ClearanceProfile, required_clearance_m: float | None = None
) -> list[Path]:
    """Clearance of the footprint (wheels included) over time, like the paper's Fig. 7: to the
    obstacles (the closest approach marked) above, when there are any, to the manipulandum and
    the workspace boundary below, the stretches each segment is flexible shaded."""
    closest = ClearanceProfile.minimum(clearance.obstacles)
    rows = 2 if closest is not None else 1
    fig, axes = plt.subplots(
        rows, 1, figsize=(9, 2.75 * rows), sharex=True, squeeze=False, layout="constrained"
    )
    axes = axes[:, 0]
    if closest is not None:
        _clearance_curves(axes[0], log, clearance, ["obstacles"], required_clearance_m)
        value, k = closest
        axes[0].plot(
            log.time[k],
            MM_PER_M * value,
            "v",
            color="tab:red",
            label=f"closest: {MM_PER_M * value:.1f} mm at t = {log.time[k]:.1f} s",
        )
    _clearance_curves(axes[-1], log, clearance, ["manipulandum", "workspace"])
    for ax in axes:
        _shade_flexible(ax, log)
        ax.grid(alpha=0.3)
        side_legend(ax)
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title(
        f"{log.scenario_name}: clearance of the footprint (wheels included)"
        + ("" if closest is not None else ", no obstacles")
    )
    return save_figure(fig, path)


def plot_trajectory(
    log,
    scenario: Scenario,
    path: Path,
    *,
    outlines: int = 6,
    clearance: ClearanceProfile | None = None,
) -> list[Path]:
    """Top view: obstacles, the path of {B}, robot outlines at evenly spaced times (colored by
    time) and, given the clearance, the footprint at the closest approach to an obstacle."""
    fig, ax = plt.subplots(figsize=(7.5, 7))
    for k, poly in enumerate(scenario.obstacle_polygons()):
        ax.fill(*poly.exterior.xy, color="0.6", label="obstacles" if k == 0 else None)
    manipulandum = scenario.manipulandum_polygon()
    moving_object = manipulandum is not None and "object_pose" in log.signals
    if manipulandum is not None and not moving_object:
        ax.fill(*manipulandum.exterior.xy, color="tab:orange", alpha=0.6, label="manipulandum")
    if scenario.transport is not None:
        from twosr_drake.task import reference_path

        ax.plot(*reference_path(scenario).points[:, :2].T, "k--", lw=1, label="transport reference")
    q = log.configuration
    ax.plot(q[:, 0], q[:, 1], "k-", lw=1, label="body frame {B}")
    ax.plot(*q[0, :2], "o", color="k", mfc="white", ms=7, mew=1.5, label="start of {B}", zorder=5)
    ax.plot(*q[-1, :2], "s", color="k", ms=6, label="end of {B}", zorder=5)
    robot = scenario.params.robot
    colormap = plt.cm.viridis
    norm = plt.Normalize(log.time[0], log.time[-1])
    for i in np.linspace(0, len(q) - 1, outlines).astype(int):
        color = colormap(norm(log.time[i]))
        outline = footprint_polygon(q[i], robot)
        ax.fill(*outline.exterior.xy, color=color, alpha=0.55)
    if moving_object and scenario.manipulandum is not None:
        from twosr_drake.grasping import object_polygon

        # Where the object started (outline) and where it ended (filled), told apart in the key.
        start, end = (
            object_polygon(scenario.manipulandum.outline, log.object_pose[k]) for k in (0, -1)
        )
        ax.plot(*start.exterior.xy, color="tab:orange", ls="--", lw=1.2, label="object at start")
        ax.fill(*end.exterior.xy, color="tab:orange", alpha=0.6, label="object at end")
        ax.plot(*log.object_pose[:, :2].T, color="tab:orange", lw=1, label="path of the object")
    colorbar = fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=colormap), ax=ax, shrink=0.7)
    colorbar.set_label("time of the robot outline (s)")
    goal = _goal(scenario)
    if goal is not None:
        ax.plot(*footprint_polygon(goal, robot).exterior.xy, "r--", lw=1, label="goal")
    closest = None if clearance is None else ClearanceProfile.minimum(clearance.obstacles)
    if closest is not None:
        value, k = closest
        outline = footprint_polygon(q[k], robot)
        ax.plot(
            *outline.exterior.xy,
            color="tab:red",
            lw=1.2,
            label=f"closest approach, t = {log.time[k]:.1f} s",
        )
        gap = np.asarray(
            shapely.shortest_line(outline, shapely.union_all(scenario.obstacle_polygons())).coords
        )
        ax.plot(
            *gap.mean(axis=0),
            "o",
            ms=14,
            mfc="none",
            mec="tab:red",
            mew=1.5,
            label=f"clearance there {MM_PER_M * value:.1f} mm",
        )
    ws = scenario.workspace
    ax.set_xlim(ws.x_min, ws.x_max)
    ax.set_ylim(ws.y_min, ws.y_max)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2)
    ax.set_title(f"{log.scenario_name}: top view")
    return save_figure(fig, path)


def _required_clearance_m(scenario: Scenario) -> float | None:
    """The least clearance a plan keeps (its margin at the last share of the tracking envelope
    the planner falls back on, in the start's shape), drawn for reference when the run
    followed a plan."""
    from twosr_drake.planning.margin import planning_margin_m

    if not scenario.obstacles:
        return None
    params = scenario.params
    return planning_margin_m(
        params,
        scenario.initial_configuration[3:5],
        moving=True,
        envelope_fraction=params.planning.margin.envelope_fractions[-1],
    )


def _task_figures(r: ReportInputs) -> list[Path]:
    """Fig. 8- and 9-like figures of a grasp task (diagrams/task_report.py), when the log has one."""
    if "task_phase" not in r.log.signals:
        return []
    from twosr_drake.diagrams.task_report import plot_grasp, plot_transport

    return [
        *plot_grasp(r.log, r.scenario, r.out_dir / "grasp.png"),
        *plot_transport(r.log, r.scenario, r.out_dir / "transport.png"),
    ]


def _overview_figure(r: ReportInputs) -> list[Path]:
    return plot_overview(
        r.log,
        r.out_dir / "overview.png",
        r.scenario.params.fsm,
        r.clearance,
        _required_clearance_m(r.scenario),
    )


def _clearance_figure(r: ReportInputs) -> list[Path]:
    return plot_clearance(
        r.log, r.out_dir / "clearance.png", r.clearance, _required_clearance_m(r.scenario)
    )


def _trajectory_figure(r: ReportInputs) -> list[Path]:
    return plot_trajectory(r.log, r.scenario, r.out_dir / "trajectory.png", clearance=r.clearance)


def _configuration_figure(r: ReportInputs) -> list[Path]:
    return plot_configuration(r.log, r.out_dir / "configuration.png", r.scenario)


def _commands_figure(r: ReportInputs) -> list[Path]:
    return plot_commands(
        r.log, r.out_dir / "commands.png", r.scenario.params.robot.wheel_speed_limit_rad_s
    )


def _thermal_figure(r: ReportInputs) -> list[Path]:
    return plot_thermal(r.log, r.out_dir / "thermal.png", r.scenario.params.fsm)


REPORT_FIGURES: list[FigureWriter] = [
    _overview_figure,
    _clearance_figure,
    _trajectory_figure,
    _configuration_figure,
    _commands_figure,
    _thermal_figure,
    _task_figures,
]
"""The figures of a report, in the order summary.md lists them; append a writer to add one."""

MEASURED_FIGURES: list[FigureWriter] = [
    _overview_figure,
    _clearance_figure,
    _trajectory_figure,
    _configuration_figure,
    _commands_figure,
    _thermal_figure,
]
"""The figures of a run on the robot: what motion capture and the LUs measure. The overview
and the thermal figure draw the thermistors and the FSM's belief only (the alloy's
temperature and physical phase are known only to a simulation)."""


def _fmt(values, digits: int = 4) -> str:
    return " | ".join(f"{v:.{digits}f}" for v in values)


def _clearance_line(name: str, values: np.ndarray, time: np.ndarray) -> str | None:
    closest = ClearanceProfile.minimum(values)
    if closest is None:
        return None
    value, k = closest
    return f"{MM_PER_M * value:.1f} mm to the {_CLEARANCE_NAMES[name]} (at t = {time[k]:.1f} s)"


def _time_lines(log, termination: str) -> list[str]:
    """When the run ended: in simulated time and wall time for a simulation; in wall time for
    a run on the robot (its log has no physical stiffness), where the two are one clock."""
    if "stiffness" not in log.signals:
        return [
            f"- ended: {termination} (`{log.termination}`) at t = {log.time[-1]:.2f} s "
            f"(wall time of the run on the robot, real time)"
        ]
    return [
        f"- ended: {termination} (`{log.termination}`) at t = {log.time[-1]:.2f} s simulated",
        f"- wall time: {log.wall_time_s:.2f} s (real-time factor {log.realtime_factor:.1f})",
    ]


def summary_lines(
    log, scenario: Scenario, clearance: ClearanceProfile, notes: Sequence[str] = ()
) -> list[str]:
    """The outcome and figures of summary.md (without the file list), with units; ``notes``
    are more outcome lines, as they are."""
    params = scenario.params
    control = params.control
    termination = TERMINATIONS.get(log.termination, log.termination)
    lines = [
        f"# {scenario.name}: {termination} at t = {log.time[-1]:.2f} s",
        "",
        "## Outcome",
        "",
        *_time_lines(log, termination),
        *(f"- {note}" for note in notes),
    ]
    q_start, q_end = log.configuration[0], log.configuration[-1]
    goal = _goal(scenario)
    error = None
    if goal is not None:
        goal = np.asarray(goal, dtype=float)
        error = q_end - goal
        error[2] = float(wrap_angle(error[2]))
        position_mm = MM_PER_M * math.hypot(error[0], error[1])
        lines.append(
            f"- final error: position {position_mm:.1f} mm (tolerance "
            f"{MM_PER_M * control.position_tolerance_m:.0f} mm), heading {abs(error[2]):.3f} rad = "
            f"{math.degrees(abs(error[2])):.1f}° (tolerance {control.angle_tolerance_rad:g} rad), "
            f"curvature |Δκ1| {abs(error[3]):.2f} 1/m, |Δκ2| {abs(error[4]):.2f} 1/m (tolerance "
            f"{control.shape_tolerance_per_m:g} 1/m)"
        )
    parts = [
        line
        for line in (
            _clearance_line(name, getattr(clearance, name), log.time) for name in _CLEARANCE_NAMES
        )
        if line is not None
    ]
    required = _required_clearance_m(scenario)
    lines.append(
        "- minimum clearance of the footprint, wheels included: "
        + "; ".join(parts)
        + (
            f" (the planner keeps at least {MM_PER_M * required:g} mm)"
            if required is not None
            else ""
        )
    )
    limit = params.robot.wheel_speed_limit_rad_s
    lines.append(
        f"- largest wheel speed: {np.abs(log.wheel_velocities).max():.2f} rad/s "
        f"(limit {limit:g} rad/s)"
    )
    if "stiffness" in log.signals:
        lines.append(
            f"- physical stiffness transitions (segment 1, segment 2): "
            f"{', '.join(str(n) for n in log.stiffness_transitions())}"
        )
    else:  # a robot: only the FSM's belief is known
        believed = np.abs(np.diff(log.believed_stiffness, axis=0)).sum(axis=0).astype(int)
        lines.append(
            f"- stiffness transitions believed by the FSM (segment 1, segment 2): "
            f"{', '.join(str(n) for n in believed)}"
        )
    if len(log.solve_times_s):
        lines.append(
            f"- MPC solves: {len(log.solve_times_s)}, median "
            f"{1e3 * np.median(log.solve_times_s):.2f} ms, p95 "
            f"{1e3 * np.percentile(log.solve_times_s, 95):.2f} ms"
        )
    if "task_phase" in log.signals:
        from twosr_drake.diagrams.task_report import metrics_lines, task_metrics

        lines += ["", "## Task (traverse, grasp, transport)", ""] + metrics_lines(
            task_metrics(log, scenario)
        )
    lines += [
        "",
        "## Configuration",
        "",
        "| | x (m) | y (m) | θ (rad) | κ1 (1/m) | κ2 (1/m) |",
        "|---|---|---|---|---|---|",
        f"| start | {_fmt(q_start)} |",
        f"| final | {_fmt(q_end)} |",
    ]
    if error is not None:
        lines += [f"| goal | {_fmt(goal)} |", f"| final − goal (θ wrapped) | {_fmt(error)} |"]
    return lines


def _file_lines(files: Sequence[Path], out_dir: Path) -> list[str]:
    """One line per file stem: its files (PNG and SVG together) as links, and what it shows."""
    by_stem: dict[str, list[Path]] = {}
    for f in files:
        name = Path(f).name
        by_stem.setdefault(name if name in FILE_DESCRIPTIONS else Path(f).stem, []).append(Path(f))
    lines = []
    for stem, paths in by_stem.items():
        links = ", ".join(f"[{_relative(p, out_dir)}]({_relative(p, out_dir)})" for p in paths)
        description = FILE_DESCRIPTIONS.get(stem)
        lines.append(f"- {links}" + (f": {description}" if description else ""))
    return lines


def _relative(path: Path, out_dir: Path) -> str:
    try:
        return Path(path).resolve().relative_to(Path(out_dir).resolve()).as_posix()
    except ValueError:
        return str(path)


def write_report(
    log,
    diagram,
    scenario: Scenario,
    out_dir: str | Path,
    *,
    plan_files: Sequence[Path] = (),
    animation: bool = False,
    animation_speed: float | None = None,
    figures: Sequence[FigureWriter] | None = None,
    notes: Sequence[str] = (),
    waypoints=None,
    fault: str = "",
) -> list[Path]:
    """Write the diagram graphs, log.npz, the figures, optionally the animation, and
    summary.md (which lists all of them, plan_files included) into out_dir.

    Args:
        log: the SimulationLog of the run.
        diagram: the simulated root Diagram (drawn to depth 2).
        scenario: the scenario that was run.
        out_dir: created if needed.
        plan_files: files already written into out_dir for this run (the VMMP figures),
            listed in the summary.
        animation: also write animation.html (diagrams/animation.write_animation).
        animation_speed: its playback speed; None fast-forwards through thermal waits.
        figures: the figure writers; default REPORT_FIGURES.
        notes: more outcome lines for summary.md (a hardware run's fault and transports).
        waypoints: the VMMP waypoints the run followed, for run.mcap's /plan/waypoints.
        fault: a hardware run's latched fault "NAME: reason", for run.mcap's /faults.

    Returns:
        Every file written, summary.md last.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    inputs = ReportInputs(
        log=log,
        scenario=scenario,
        out_dir=out_dir,
        clearance=clearance_profile(
            log.configuration, scenario, object_poses=log.signals.get("object_pose")
        ),
    )
    from twosr_drake.diagrams.mcap_log import write_run_mcap

    files = [
        *write_diagram_graph(diagram, out_dir),
        log.save(out_dir / "log.npz"),
        *write_run_mcap(log, scenario, out_dir, waypoints=waypoints, fault=fault),
    ]
    for writer in REPORT_FIGURES if figures is None else figures:
        files += writer(inputs)
    files += list(plan_files)
    if animation:
        from twosr_drake.diagrams.animation import write_animation

        files.append(
            write_animation(log, scenario, out_dir / "animation.html", speed=animation_speed)
        )
    summary = out_dir / "summary.md"
    lines = summary_lines(log, scenario, inputs.clearance, notes)
    lines += ["", "## Files", ""] + _file_lines([summary, *files], out_dir)
    summary.write_text("\n".join(lines) + "\n")
    return files + [summary]
