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

        (graph,) = pydot.graph_from_dot_data(dot_text)
        path = out_dir / "diagram.svg"
        graph.write_svg(str(path))
        return path
    path = out_dir / "diagram.dot"
    path.write_text(dot_text)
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
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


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
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_stiffness(log, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(8, 3))
    for j in (0, 1):
        ax.step(log.time, log.stiffness[:, j] + 0.02 * j, where="post", label=f"segment {j + 1}")
    ax.set_yticks([0, 1], ["rigid", "flexible"])
    ax.set_xlabel("time (s)")
    ax.set_title(f"{log.scenario_name}: physical stiffness")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_trajectory(log, scenario: Scenario, path: Path, *, outlines: int = 6) -> Path:
    """Top view: obstacles, the path of {B}, and robot outlines at evenly spaced times."""
    fig, ax = plt.subplots(figsize=(7, 7))
    for poly in scenario.obstacle_polygons():
        ax.fill(*poly.exterior.xy, color="0.6")
    manipulandum = scenario.manipulandum_polygon()
    if manipulandum is not None:
        ax.fill(*manipulandum.exterior.xy, color="tab:orange", alpha=0.6)
    q = log.configuration
    ax.plot(q[:, 0], q[:, 1], "k-", lw=1, label="body frame {B}")
    robot = scenario.params.robot
    for k, i in enumerate(np.linspace(0, len(q) - 1, outlines).astype(int)):
        footprint = robot_geometry(q[i], robot).footprint()
        ax.fill(*footprint.exterior.xy, color=plt.cm.viridis(k / max(outlines - 1, 1)), alpha=0.5)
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
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_report(log, diagram, scenario: Scenario, out_dir: str | Path) -> list[Path]:
    """Write the diagram graph, log.npz, the plots and summary.md into out_dir."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    files = [write_diagram_graph(diagram, out_dir), log.save(out_dir / "log.npz"),
             plot_configuration(log, out_dir / "configuration.png"),
             plot_commands(log, out_dir / "commands.png", scenario.params.robot.wheel_speed_limit_rad_s),
             plot_stiffness(log, out_dir / "stiffness.png"),
             plot_trajectory(log, scenario, out_dir / "trajectory.png")]
    q_end = log.configuration[-1]
    lines = [f"# Simulation report: {scenario.name}", "",
             f"- ended: {log.termination} at t = {log.time[-1]:.2f} s",
             f"- wall time: {log.wall_time_s:.2f} s (real-time factor {log.realtime_factor:.1f})",
             f"- final configuration: [{', '.join(f'{v:.4f}' for v in q_end)}]",
             f"- max |wheel speed|: {np.abs(log.wheel_velocities).max():.2f} rad/s", "",
             "## Files", ""] + [f"- [{f.name}]({f.name})" for f in files]
    summary = out_dir / "summary.md"
    summary.write_text("\n".join(lines) + "\n")
    return files + [summary]
