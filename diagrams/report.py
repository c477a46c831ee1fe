"""Reports of a run: the diagram as SVG (or .dot text), plots of the log, and a summary."""

from __future__ import annotations

import shutil
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from twosr_drake.geometry import robot_geometry  # noqa: E402
from twosr_drake.scenario import Scenario  # noqa: E402

_CONFIGURATION_LABELS = ("x (m)", "y (m)", "theta (rad)", "kappa1 (1/m)", "kappa2 (1/m)")
_COMMAND_LABELS = ("v_x (m/s)", "v_y (m/s)", "omega (rad/s)", "v1 (m/s)", "v2 (m/s)")


def write_diagram_graph(diagram, out_dir: Path, *, max_depth: int = 2) -> Path:
    """Save the diagram as diagram.svg through Graphviz, or diagram.dot when `dot` is absent."""
    dot_text = diagram.GetGraphvizString(max_depth=max_depth)
    if shutil.which("dot") is not None:
        import pydot
        import pyparsing

        try:
            (graph,) = pydot.graph_from_dot_data(dot_text)
        finally:
            # pyparsing's packrat cache (matplotlib turns it on) keeps the parse's exceptions,
            # whose tracebacks hold every calling frame, and so the diagram and the log, alive.
            pyparsing.ParserElement.reset_cache()
        path = out_dir / "diagram.svg"
        graph.write_svg(str(path))
        return path
    path = out_dir / "diagram.dot"
    path.write_text(dot_text)
    return path


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _plot_rows(ax_rows, time, data, labels, colors=None):
    for i, (ax, label) in enumerate(zip(ax_rows, labels)):
        ax.plot(time, data[:, i], color=None if colors is None else colors[i])
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)


def plot_configuration(log, path: Path) -> Path:
    fig, axes = plt.subplots(5, 1, figsize=(8, 9), sharex=True)
    _plot_rows(axes, log.time, log.configuration, _CONFIGURATION_LABELS)
    axes[0].set_title(f"{log.scenario_name}: configuration q(t)")
    axes[-1].set_xlabel("time (s)")
    return _save(fig, path)


def plot_commands(log, path: Path, wheel_limit_rad_s: float) -> Path:
    fig, axes = plt.subplots(6, 1, figsize=(8, 10), sharex=True)
    _plot_rows(axes[:5], log.time, log.velocity_command, _COMMAND_LABELS)
    axes[0].set_title(f"{log.scenario_name}: velocity commands and wheel speeds")
    ax = axes[5]
    for i, name in enumerate(("head w1", "head w2", "tail w1", "tail w2")):
        ax.plot(log.time, log.wheel_velocities[:, i], label=name)
    for sign in (1, -1):
        ax.axhline(sign * wheel_limit_rad_s, color="k", ls="--", lw=0.8)
    ax.set_ylabel("wheels (rad/s)", fontsize=8)
    ax.legend(fontsize=7, ncol=4)
    ax.grid(alpha=0.3)
    ax.set_xlabel("time (s)")
    return _save(fig, path)


def plot_thermal(log, path: Path, fsm) -> Path:
    """Sensor and alloy temperatures against the FSM thresholds, and the stiffness signals."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    ax = axes[0]
    for j in (0, 1):
        ax.plot(log.time, log.sensor_temperature[:, j], label=f"sensor {j + 1}")
        ax.plot(log.time, log.alloy_temperature[:, j], ls=":", label=f"alloy {j + 1}")
    for value, name in ((fsm.melt_threshold_degC, "melt"), (fsm.solidify_threshold_degC, "solidify"),
                        (fsm.max_temperature_degC, "fault")):
        ax.axhline(value, color="k", ls="--", lw=0.7)
        ax.annotate(name, (log.time[0], value), fontsize=7, va="bottom")
    ax.set_ylabel("temperature (degC)", fontsize=8)
    ax.legend(fontsize=7, ncol=4)
    ax.set_title(f"{log.scenario_name}: variable-stiffness bridge")
    for j, ax in zip((0, 1), axes[1:]):
        ax.step(log.time, log.stiffness[:, j], where="post", label="physical")
        ax.step(log.time, log.believed_stiffness[:, j] + 0.03, where="post", label="FSM belief")
        ax.step(log.time, log.stiffness_request[:, j] * 0.5, where="post", alpha=0.6,
                label="request (x0.5)")
        ax.set_ylabel(f"segment {j + 1}", fontsize=8)
        ax.set_yticks([-0.5, 0, 1], ["solidify", "rigid", "flexible"], fontsize=7)
        ax.legend(fontsize=7, ncol=3)
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    return _save(fig, path)


def plot_overview(log, path: Path, fsm) -> Path:
    """One page like the paper's Fig. 7: configuration, temperatures, velocity and stiffness inputs."""
    fig, axes = plt.subplots(5, 1, figsize=(9, 11), sharex=True)
    q = log.configuration
    for i, label in enumerate(("x", "y", "theta")):
        axes[0].plot(log.time, q[:, i], label=label)
    axes[0].set_ylabel("pose (m, rad)", fontsize=8)
    for j in (0, 1):
        axes[1].plot(log.time, q[:, 3 + j], label=f"kappa{j + 1}")
    axes[1].set_ylabel("curvature (1/m)", fontsize=8)
    for j in (0, 1):
        axes[2].plot(log.time, log.sensor_temperature[:, j], label=f"VSS{j + 1}")
    axes[2].axhline(fsm.melt_threshold_degC, color="k", ls="--", lw=0.7)
    axes[2].axhline(fsm.solidify_threshold_degC, color="k", ls=":", lw=0.7)
    axes[2].set_ylabel("temperature (degC)", fontsize=8)
    u = log.velocity_command
    for i, label in enumerate(("v_x", "v_y", "omega", "v1", "v2")):
        axes[3].plot(log.time, u[:, i], label=label)
    axes[3].set_ylabel("velocity inputs", fontsize=8)
    for j in (0, 1):
        axes[4].step(log.time, log.stiffness[:, j] + 0.03 * j, where="post", label=f"s{j + 1}")
    axes[4].set_yticks([0, 1], ["rigid", "flexible"], fontsize=7)
    axes[4].set_ylabel("stiffness", fontsize=8)
    axes[4].set_xlabel("time (s)")
    axes[0].set_title(f"{log.scenario_name}: {log.termination} at t = {log.time[-1]:.1f} s")
    for ax in axes:
        ax.legend(fontsize=7, ncol=5, loc="upper right")
        ax.grid(alpha=0.3)
    return _save(fig, path)


def plot_trajectory(log, scenario: Scenario, path: Path, *, outlines: int = 6) -> Path:
    """Top view: obstacles, the path of {B}, and robot outlines at evenly spaced times; with a
    logged object_pose the object's outline at the same times and its path (and the transport
    reference path of a grasp task)."""
    fig, ax = plt.subplots(figsize=(7, 7))
    for poly in scenario.obstacle_polygons():
        ax.fill(*poly.exterior.xy, color="0.6")
    manipulandum = scenario.manipulandum_polygon()
    moving_object = manipulandum is not None and "object_pose" in log.signals
    if manipulandum is not None and not moving_object:
        ax.fill(*manipulandum.exterior.xy, color="tab:orange", alpha=0.6)
    if scenario.transport is not None:
        from twosr_drake.task import reference_path

        ax.plot(*reference_path(scenario).points[:, :2].T, "k--", lw=1, label="transport reference")
    q = log.configuration
    ax.plot(q[:, 0], q[:, 1], "k-", lw=1, label="body frame {B}")
    robot = scenario.params.robot
    for k, i in enumerate(np.linspace(0, len(q) - 1, outlines).astype(int)):
        footprint = robot_geometry(q[i], robot).footprint()
        color = plt.cm.viridis(k / max(outlines - 1, 1))
        ax.fill(*footprint.exterior.xy, color=color, alpha=0.5)
        if moving_object:
            from twosr_drake.grasping import object_polygon

            outline = object_polygon(scenario.manipulandum.outline, log.object_pose[i])
            ax.fill(*outline.exterior.xy, facecolor="tab:orange", edgecolor=color, alpha=0.45)
    if moving_object:
        ax.plot(*log.object_pose[:, :2].T, color="tab:orange", lw=1, label="object")
    if scenario.goal.configuration is not None:
        goal = robot_geometry(scenario.goal.configuration, robot).footprint()
        ax.plot(*goal.exterior.xy, "r--", lw=1, label="goal")
    ws = scenario.workspace
    ax.set_xlim(ws.x_min, ws.x_max)
    ax.set_ylim(ws.y_min, ws.y_max)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize=8)
    ax.set_title(f"{log.scenario_name}: top view")
    return _save(fig, path)


def write_report(log, diagram, scenario: Scenario, out_dir: str | Path) -> list[Path]:
    """Write the diagram graph, log.npz, the plots and summary.md into out_dir.

    Args:
        log: the SimulationLog of the run.
        diagram: the simulated root Diagram (drawn to depth 2).
        scenario: the scenario that was run.
        out_dir: created if needed.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    files = [write_diagram_graph(diagram, out_dir), log.save(out_dir / "log.npz"),
             plot_configuration(log, out_dir / "configuration.png"),
             plot_commands(log, out_dir / "commands.png", scenario.params.robot.wheel_speed_limit_rad_s),
             plot_thermal(log, out_dir / "thermal.png", scenario.params.fsm),
             plot_overview(log, out_dir / "overview.png", scenario.params.fsm),
             plot_trajectory(log, scenario, out_dir / "trajectory.png")]
    q_end = log.configuration[-1]
    lines = [f"# Simulation report: {scenario.name}", "",
             f"- ended: {log.termination} at t = {log.time[-1]:.2f} s",
             f"- wall time: {log.wall_time_s:.2f} s (real-time factor {log.realtime_factor:.1f})",
             f"- final configuration: [{', '.join(f'{v:.4f}' for v in q_end)}]",
             f"- goal configuration: {scenario.goal.configuration}",
             f"- max |wheel speed|: {np.abs(log.wheel_velocities).max():.2f} rad/s "
             f"(limit {scenario.params.robot.wheel_speed_limit_rad_s:.1f})",
             f"- physical stiffness transitions (segment 1, 2): {log.stiffness_transitions().tolist()}",
             ] + ([f"- MPC solves: {len(log.solve_times_s)}, median "
                   f"{1e3 * np.median(log.solve_times_s):.2f} ms, p95 "
                   f"{1e3 * np.percentile(log.solve_times_s, 95):.2f} ms"]
                  if len(log.solve_times_s) else []) + ["",
             "## Files", ""] + [f"- [{f.name}]({f.name})" for f in files]
    if "task_phase" in log.signals:
        from twosr_drake.diagrams.task_report import (metrics_lines, plot_grasp, plot_transport,
                                                      task_metrics)

        task_files = [plot_grasp(log, scenario, out_dir / "grasp.png"),
                      plot_transport(log, scenario, out_dir / "transport.png")]
        at = lines.index("## Files")
        lines[at:at] = ["## Task (traverse, grasp, transport)", ""] + metrics_lines(
            task_metrics(log, scenario)) + [""]
        lines += [f"- [{f.name}]({f.name})" for f in task_files]
        files += task_files
    summary = out_dir / "summary.md"
    summary.write_text("\n".join(lines) + "\n")
    return files + [summary]
