"""Figures and figures of merit of a grasp task run (paper Fig. 8 and Fig. 9).

    metrics = task_metrics(log, scenario)   # tracking error, displacement, final error, RTF
    plot_grasp(log, scenario, "grasp.png")           # Fig. 8-like: the three grasp phases
    plot_transport(log, scenario, "transport.png")   # Fig. 9-like: transport

Everything is computed from the log and the scenario only: the reference path is resampled from
the scenario's control points, the tracking error is the object's distance to that polyline.
"""

from __future__ import annotations

import dataclasses as dc
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from twosr_drake.control.transport import ReferencePath  # noqa: E402
from twosr_drake.figures import save_figure  # noqa: E402
from twosr_drake.task import TaskPhase, reference_path  # noqa: E402

_PHASE_NAMES = {TaskPhase.TRAVERSE: "traverse", TaskPhase.PREGRASP: "pre-grasp",
                TaskPhase.FINAL_CONTACT: "final contact", TaskPhase.TRANSPORT: "transport",
                TaskPhase.DONE: "done"}
_PHASE_COLORS = {TaskPhase.PREGRASP: "tab:blue", TaskPhase.FINAL_CONTACT: "tab:green",
                 TaskPhase.TRANSPORT: "tab:orange"}


@dc.dataclass
class TaskMetrics:
    """Figures of merit of one task run (the issue's benchmark figures).

    Fields:
        completed: the run ended with termination "task_complete".
        phase_start_s: time each phase began (NaN if never reached), by TaskPhase name.
        tracking_error_mean_m, tracking_error_max_m: the object's distance to the reference
            path during transport.
        displacement_before_contact_m: largest distance of the object from its start before
            the final-contact phase.
        final_error_m: the object's final distance to the path end.
        simulated_s, wall_s, realtime_factor: of the whole run.
    """

    completed: bool
    phase_start_s: dict
    tracking_error_mean_m: float
    tracking_error_max_m: float
    displacement_before_contact_m: float
    final_error_m: float
    simulated_s: float
    wall_s: float
    realtime_factor: float


def phase_mask(log, phase: TaskPhase) -> np.ndarray:
    return np.round(log.task_phase[:, 0]).astype(int) == int(phase)


def tracking_errors(log, path: ReferencePath) -> np.ndarray:
    """Distance of the object to the reference path at each transport sample (m)."""
    xy = log.object_pose[phase_mask(log, TaskPhase.TRANSPORT), :2]
    return np.array([path.project(p)[1] for p in xy])


def task_metrics(log, scenario) -> TaskMetrics:
    """The benchmark figures of a grasp-task log; see TaskMetrics."""
    path = reference_path(scenario)
    phases = np.round(log.task_phase[:, 0]).astype(int)
    starts = {}
    for phase in TaskPhase:
        hits = np.flatnonzero(phases >= int(phase))
        starts[phase.name.lower()] = float(log.time[hits[0]]) if len(hits) else float("nan")
    errors = tracking_errors(log, path)
    xy = log.object_pose[:, :2]
    before = phases < int(TaskPhase.FINAL_CONTACT)
    displacement = np.hypot(*(xy[before] - xy[0]).T)
    return TaskMetrics(
        completed=log.termination == "task_complete", phase_start_s=starts,
        tracking_error_mean_m=float(errors.mean()) if len(errors) else float("nan"),
        tracking_error_max_m=float(errors.max()) if len(errors) else float("nan"),
        displacement_before_contact_m=float(displacement.max()) if len(displacement) else 0.0,
        final_error_m=float(np.hypot(*(xy[-1] - path.end))),
        simulated_s=log.simulated_s, wall_s=log.wall_time_s, realtime_factor=log.realtime_factor)


def _shade_phases(ax, log, phases=(TaskPhase.PREGRASP, TaskPhase.FINAL_CONTACT, TaskPhase.TRANSPORT)):
    for phase in phases:
        t = log.time[phase_mask(log, phase)]
        if len(t):
            ax.axvspan(t[0], t[-1], color=_PHASE_COLORS[phase], alpha=0.12, lw=0)


def _save(fig, path) -> list[Path]:
    return save_figure(fig, path)


def plot_grasp(log, scenario, path) -> list[Path]:
    """Fig. 8-like: pose, curvatures, temperatures and inputs through pre-grasp and final contact
    (with a margin of the traverse before and the transport after)."""
    phases = np.round(log.task_phase[:, 0]).astype(int)
    grasp = np.flatnonzero((phases == TaskPhase.PREGRASP) | (phases == TaskPhase.FINAL_CONTACT))
    if len(grasp) == 0:
        grasp = np.arange(len(log.time))
    margin = max(1, len(grasp) // 20)
    sel = slice(max(grasp[0] - margin, 0), min(grasp[-1] + margin, len(log.time) - 1) + 1)
    t = log.time[sel]
    q = log.configuration[sel]
    fig, axes = plt.subplots(6, 1, figsize=(8, 11), sharex=True)
    for i, label in enumerate(("x", "y", "θ")):
        axes[0 if i < 2 else 1].plot(t, q[:, i], label=label)
    axes[0].set_ylabel("position (m)", fontsize=8)
    axes[1].set_ylabel("θ (rad)", fontsize=8)
    for j in (0, 1):
        axes[2].plot(t, q[:, 3 + j], label=f"κ{j + 1}")
    axes[2].set_ylabel("curvature (1/m)", fontsize=8)
    for j in (0, 1):
        axes[3].plot(t, log.sensor_temperature[sel, j], label=f"T{j + 1} sensor")
    fsm = scenario.params.fsm
    for level in (fsm.melt_threshold_degC, fsm.solidify_threshold_degC):
        axes[3].axhline(level, color="0.5", lw=0.8, ls="--")
    axes[3].set_ylabel("temperature (°C)", fontsize=8)
    u = log.velocity_command[sel]
    for i, label in enumerate(("v_x (m/s)", "v_y (m/s)", "ω (rad/s)", "v1 (m/s)", "v2 (m/s)")):
        axes[4].plot(t, u[:, i], label=label)
    axes[4].set_ylabel("velocity input (m/s, rad/s)", fontsize=8)
    for j in (0, 1):
        axes[5].step(t, log.stiffness_request[sel, j] + 0.05 * j, where="post", label=f"request s{j + 1}")
    axes[5].set_yticks([-1, 0, 1], ["solidify", "keep", "melt"], fontsize=7)
    axes[5].set_ylabel("stiffness request", fontsize=8)
    axes[5].set_xlabel("time (s)")
    for ax in axes:
        _shade_phases(ax, log)
        ax.legend(fontsize=7, ncol=5, loc="upper right")
        ax.grid(alpha=0.3)
    axes[0].set_title(f"{log.scenario_name}: full-body grasp (pre-grasp blue, final contact green)")
    return _save(fig, path)


def _path_frame_velocities(xy, time, path: ReferencePath) -> tuple[np.ndarray, np.ndarray]:
    """Velocity along the path's tangent and normal at the point's projection (m/s)."""
    v = np.gradient(xy, time, axis=0)
    yaw = np.array([path.at(path.project(p)[0])[2] for p in xy])
    tangent = np.column_stack([np.cos(yaw), np.sin(yaw)])
    normal = np.column_stack([-np.sin(yaw), np.cos(yaw)])
    return (v * tangent).sum(axis=1), (v * normal).sum(axis=1)


def plot_transport(log, scenario, path) -> list[Path]:
    """Fig. 9-like: trajectories against the reference path, heading and lateral velocities of
    robot and object, their orientations, and the object's tracking error over time."""
    reference = reference_path(scenario)
    mask = phase_mask(log, TaskPhase.TRANSPORT)
    if not mask.any():
        mask = np.ones(len(log.time), dtype=bool)
    t = log.time[mask]
    obj = log.object_pose[mask]
    robot = log.configuration[mask]
    fig = plt.figure(figsize=(12, 9))
    grid = fig.add_gridspec(3, 2)
    ax = fig.add_subplot(grid[:, 0])
    ax.plot(*reference.points[:, :2].T, "k--", lw=1, label="reference path")
    ax.plot(*obj[:, :2].T, color="tab:orange", label="object")
    ax.plot(*robot[:, :2].T, color="tab:blue", label="robot {B}")
    ax.plot(*scenario.transport.control_points[-1], "kx")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize=8)
    ax.set_title("(c) trajectories")
    ax_v = fig.add_subplot(grid[0, 1])
    if len(t) > 2:
        for xy, name, color in ((obj[:, :2], "object", "tab:orange"), (robot[:, :2], "robot", "tab:blue")):
            heading, lateral = _path_frame_velocities(xy, t, reference)
            ax_v.plot(t, heading, color=color, label=f"{name} heading")
            ax_v.plot(t, lateral, color=color, ls=":", label=f"{name} lateral")
    ax_v.axhline(scenario.transport.speed_m_s, color="k", lw=0.8, ls="--", label="commanded")
    ax_v.set_ylabel("velocity (m/s)")
    ax_v.legend(fontsize=7, ncol=3)
    ax_v.set_title("(b) heading and lateral velocities (path frame)")
    ax_o = fig.add_subplot(grid[1, 1], sharex=ax_v)
    ax_o.plot(t, np.unwrap(obj[:, 2]) - obj[0, 2], color="tab:orange", label="object yaw change")
    ax_o.plot(t, np.unwrap(robot[:, 2]) - robot[0, 2], color="tab:blue", label="robot theta change")
    ax_o.set_ylabel("orientation (rad)")
    ax_o.legend(fontsize=7)
    ax_o.set_title("(d) orientations")
    ax_e = fig.add_subplot(grid[2, 1], sharex=ax_v)
    errors = np.array([reference.project(p)[1] for p in obj[:, :2]])
    ax_e.plot(t, 1e3 * errors, color="tab:red")
    ax_e.set_ylabel("tracking error (mm)")
    ax_e.set_xlabel("time (s)")
    ax_e.set_title(f"(e) object tracking error: mean {1e3 * errors.mean():.1f} mm, "
                   f"max {1e3 * errors.max():.1f} mm")
    for a in (ax_v, ax_o, ax_e):
        a.grid(alpha=0.3)
    fig.suptitle(f"{log.scenario_name}: object transport")
    return _save(fig, path)


def metrics_lines(metrics: TaskMetrics) -> list[str]:
    """Markdown bullet lines of the task figures, for summary.md."""
    starts = ", ".join(f"{name} {value:.1f} s" for name, value in metrics.phase_start_s.items())
    return [f"- task completed: {'yes' if metrics.completed else 'no'} (phases began: {starts})",
            f"- object tracking error in transport: mean {1e3 * metrics.tracking_error_mean_m:.1f} mm, "
            f"max {1e3 * metrics.tracking_error_max_m:.1f} mm",
            f"- object displaced before final contact: {1e3 * metrics.displacement_before_contact_m:.1f} mm",
            f"- object's final distance to the path end: {1e3 * metrics.final_error_m:.1f} mm"]
