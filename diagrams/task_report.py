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
import shapely  # noqa: E402

from twosr_drake.control.transport import ReferencePath  # noqa: E402
from twosr_drake.diagrams.log_plots import (  # noqa: E402
    MM_PER_M,
    SEGMENT_COLORS,
    segment_temperatures,
    side_legend,
    stiffness_requests,
)
from twosr_drake.figures import save_figure  # noqa: E402
from twosr_drake.geometry import footprint_polygon  # noqa: E402
from twosr_drake.grasping import object_polygon  # noqa: E402
from twosr_drake.task import TaskPhase, reference_path  # noqa: E402

_PHASE_NAMES = {
    TaskPhase.TRAVERSE: "traverse",
    TaskPhase.PREGRASP: "pre-grasp",
    TaskPhase.FINAL_CONTACT: "final contact",
    TaskPhase.TRANSPORT: "transport",
    TaskPhase.DONE: "done",
}
_PHASE_COLORS = {
    TaskPhase.PREGRASP: "tab:cyan",
    TaskPhase.FINAL_CONTACT: "tab:red",
    TaskPhase.TRANSPORT: "tab:gray",
}
"""Shading of the grasp phases, away from the colours of the curves drawn over them."""

TIME_LAPSE_FRAMES = 5
"""Robot and object outlines drawn in the transport figure's time-lapse panel (a)."""

VIEW_MARGIN_M = 0.05
"""Room kept around the drawn paths and outlines in the transport figure's top views (m)."""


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
        completed=log.termination == "task_complete",
        phase_start_s=starts,
        tracking_error_mean_m=float(errors.mean()) if len(errors) else float("nan"),
        tracking_error_max_m=float(errors.max()) if len(errors) else float("nan"),
        displacement_before_contact_m=float(displacement.max()) if len(displacement) else 0.0,
        final_error_m=float(np.hypot(*(xy[-1] - path.end))),
        simulated_s=log.simulated_s,
        wall_s=log.wall_time_s,
        realtime_factor=log.realtime_factor,
    )


def _shade_phases(
    ax,
    log,
    labelled: bool = False,
    phases=(TaskPhase.PREGRASP, TaskPhase.FINAL_CONTACT, TaskPhase.TRANSPORT),
):
    """Shade each phase, with a line where it begins (a phase of a second or two is a sliver
    of shading on a minutes-long axis; its line stays visible); named in the key if labelled."""
    for phase in phases:
        t = log.time[phase_mask(log, phase)]
        if len(t):
            color = _PHASE_COLORS[phase]
            ax.axvspan(
                t[0],
                t[-1],
                color=color,
                alpha=0.1,
                lw=0,
                label=_PHASE_NAMES[phase] if labelled else None,
            )
            ax.axvline(t[0], color=color, lw=0.9)


def _save(fig, path) -> list[Path]:
    return save_figure(fig, path)


def plot_grasp(log, scenario, path) -> list[Path]:
    """Fig. 8-like: pose, curvatures, temperatures, the body's and the LUs' velocity inputs and
    the stiffness requests through pre-grasp and final contact (with a margin of the traverse
    before and the transport after); the phases shaded and named in the top row's key."""
    phases = np.round(log.task_phase[:, 0]).astype(int)
    grasp = np.flatnonzero((phases == TaskPhase.PREGRASP) | (phases == TaskPhase.FINAL_CONTACT))
    if len(grasp) == 0:
        grasp = np.arange(len(log.time))
    margin = max(1, len(grasp) // 20)
    sel = slice(max(grasp[0] - margin, 0), min(grasp[-1] + margin, len(log.time) - 1) + 1)
    window = dc.replace(
        log, time=log.time[sel], signals={k: v[sel] for k, v in log.signals.items()}
    )
    t = window.time
    q = window.configuration
    fig, axes = plt.subplots(8, 1, figsize=(9, 13), sharex=True, layout="constrained")
    for i, label in enumerate(("x", "y")):
        axes[0].plot(t, q[:, i], label=label)
    axes[0].set_ylabel("position (m)", fontsize=8)
    axes[1].plot(t, q[:, 2], label="θ")
    axes[1].set_ylabel("heading (rad)", fontsize=8)
    for j in (0, 1):
        axes[2].plot(t, q[:, 3 + j], color=SEGMENT_COLORS[j + 1], label=f"κ{j + 1}")
    axes[2].set_ylabel("curvature (1/m)", fontsize=8)
    segment_temperatures(axes[3], window, scenario.params.fsm, names=("melt", "solidify"))
    u = window.velocity_command
    for i, label in ((0, "v_x"), (1, "v_y")):
        axes[4].plot(t, u[:, i], label=label)
    axes[4].set_ylabel("body velocity (m/s)", fontsize=8)
    axes[5].plot(t, u[:, 2], color="tab:green", label="ω")
    axes[5].set_ylabel("ω (rad/s)", fontsize=8)
    for i, label in ((3, "v1"), (4, "v2")):
        axes[6].plot(t, u[:, i], label=label)
    axes[6].set_ylabel("LU velocity (m/s)", fontsize=8)
    stiffness_requests(axes[7], window)
    axes[7].set_xlabel("time (s)")
    for ax in axes:
        _shade_phases(ax, window, labelled=ax is axes[0])
        side_legend(ax)
        ax.grid(alpha=0.3)
    fig.align_ylabels(axes)
    axes[0].set_title(f"{log.scenario_name}: full-body grasp (phases shaded, named in the key)")
    return _save(fig, path)


def _path_frame_velocities(xy, time, path: ReferencePath) -> tuple[np.ndarray, np.ndarray]:
    """Velocity along the path's tangent and normal at the point's projection (m/s)."""
    v = np.gradient(xy, time, axis=0)
    yaw = np.array([path.at(path.project(p)[0])[2] for p in xy])
    tangent = np.column_stack([np.cos(yaw), np.sin(yaw)])
    normal = np.column_stack([-np.sin(yaw), np.cos(yaw)])
    return (v * tangent).sum(axis=1), (v * normal).sum(axis=1)


def _top_view(ax, scenario, shapes) -> None:
    """Equal-scale top view around ``shapes`` (shapely geometries) that fills its panel: the
    data limits grow, not the panel shrinks (a transport is often a long thin strip), with the
    obstacles in that box drawn grey."""
    box = shapely.box(*shapely.union_all(shapes).buffer(VIEW_MARGIN_M).bounds)
    named = False
    for poly in scenario.obstacle_polygons():
        for piece in getattr(poly.intersection(box), "geoms", [poly.intersection(box)]):
            if isinstance(piece, shapely.Polygon) and not piece.is_empty:
                ax.fill(*piece.exterior.xy, color="0.6", lw=0, label=None if named else "obstacles")
                named = True
    # Autoscaled (not fixed) limits, so the equal aspect may widen them to fill the panel.
    ax.update_datalim(np.reshape(box.bounds, (2, 2)))
    ax.autoscale_view()
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def plot_transport(log, scenario, path) -> list[Path]:
    """Fig. 9-like: (a) time-lapse of robot and object, (b) heading and lateral velocities of
    robot and object in the path frame, (c) their trajectories against the reference path,
    (d) their orientations, (e) the object's tracking error over time."""
    reference = reference_path(scenario)
    mask = phase_mask(log, TaskPhase.TRANSPORT)
    if not mask.any():
        mask = np.ones(len(log.time), dtype=bool)
    t = log.time[mask]
    obj = log.object_pose[mask]
    robot = log.configuration[mask]
    outline = scenario.manipulandum.outline
    frames = np.linspace(0, len(t) - 1, TIME_LAPSE_FRAMES).astype(int)
    footprints = [footprint_polygon(robot[k], scenario.params.robot) for k in frames]
    objects = [object_polygon(outline, obj[k]) for k in frames]
    reference_line = shapely.LineString(reference.points[:, :2])
    fig = plt.figure(figsize=(13, 11), layout="constrained")
    grid = fig.add_gridspec(3, 2, height_ratios=[1.3, 1, 1])

    ax_a = fig.add_subplot(grid[0, 0])
    _top_view(ax_a, scenario, [*footprints, *objects, reference_line])
    ax_a.plot(*reference.points[:, :2].T, "k--", lw=1, label="reference path")
    colormap = plt.cm.viridis
    norm = plt.Normalize(t[0], t[-1])
    for k, robot_shape, object_shape in zip(frames, footprints, objects):
        color = colormap(norm(t[k]))
        ax_a.fill(*robot_shape.exterior.xy, color=color, alpha=0.5, lw=0)
        ax_a.fill(
            *object_shape.exterior.xy, facecolor="tab:orange", edgecolor=color, lw=1.5, alpha=0.5
        )
    ax_a.fill([], [], color=colormap(0.5), alpha=0.5, label="robot (colour: time)")
    ax_a.fill([], [], facecolor="tab:orange", alpha=0.5, label="object")
    colorbar = fig.colorbar(
        plt.cm.ScalarMappable(norm=norm, cmap=colormap), ax=ax_a, shrink=0.6, location="bottom"
    )
    colorbar.set_label("time of the outline (s)")
    side_legend(ax_a)
    ax_a.set_title(f"(a) time-lapse, {TIME_LAPSE_FRAMES} instants")

    ax_c = fig.add_subplot(grid[0, 1])
    _top_view(
        ax_c,
        scenario,
        [shapely.LineString(obj[:, :2]), shapely.LineString(robot[:, :2]), reference_line],
    )
    ax_c.plot(*reference.points[:, :2].T, "k--", lw=1, label="reference path")
    ax_c.plot(*obj[:, :2].T, color="tab:orange", label="object")
    ax_c.plot(*robot[:, :2].T, color="tab:blue", label="robot {B}")
    ax_c.plot(
        *obj[0, :2], "o", color="tab:orange", mfc="white", ms=7, mew=1.5, label="object at start"
    )
    ax_c.plot(*scenario.transport.control_points[-1], "kx", ms=9, mew=2, label="path end")
    side_legend(ax_c)
    ax_c.set_title("(c) trajectories")

    ax_v = fig.add_subplot(grid[1, 0])
    if len(t) > 2:
        for xy, name, color in (
            (obj[:, :2], "object", "tab:orange"),
            (robot[:, :2], "robot", "tab:blue"),
        ):
            heading, lateral = _path_frame_velocities(xy, t, reference)
            ax_v.plot(t, heading, color=color, label=f"{name} heading")
            ax_v.plot(t, lateral, color=color, ls=":", label=f"{name} lateral")
    ax_v.axhline(scenario.transport.speed_m_s, color="k", lw=0.8, ls="--", label="commanded")
    ax_v.set_ylabel("velocity (m/s)")
    ax_v.set_xlabel("time (s)")
    side_legend(ax_v)
    ax_v.set_title("(b) heading and lateral velocities (path frame)")

    ax_o = fig.add_subplot(grid[1, 1], sharex=ax_v)
    ax_o.plot(t, np.unwrap(obj[:, 2]) - obj[0, 2], color="tab:orange", label="object yaw")
    ax_o.plot(t, np.unwrap(robot[:, 2]) - robot[0, 2], color="tab:blue", label="robot θ")
    ax_o.set_ylabel("change since start (rad)")
    ax_o.set_xlabel("time (s)")
    side_legend(ax_o)
    ax_o.set_title("(d) orientations")

    ax_e = fig.add_subplot(grid[2, :], sharex=ax_v)
    errors = np.array([reference.project(p)[1] for p in obj[:, :2]])
    ax_e.plot(t, MM_PER_M * errors, color="tab:red")
    ax_e.set_ylabel("tracking error (mm)")
    ax_e.set_xlabel("time (s)")
    ax_e.set_title(
        f"(e) object's distance to the reference path: mean "
        f"{MM_PER_M * errors.mean():.1f} mm, max {MM_PER_M * errors.max():.1f} mm"
    )
    for a in (ax_v, ax_o, ax_e):
        a.grid(alpha=0.3)
    fig.suptitle(f"{log.scenario_name}: object transport")
    return _save(fig, path)


def metrics_lines(metrics: TaskMetrics) -> list[str]:
    """Markdown bullet lines of the task figures, for summary.md."""
    starts = ", ".join(f"{name} {value:.1f} s" for name, value in metrics.phase_start_s.items())
    return [
        f"- task completed: {'yes' if metrics.completed else 'no'} (phases began: {starts})",
        f"- object tracking error in transport: mean {1e3 * metrics.tracking_error_mean_m:.1f} mm, "
        f"max {1e3 * metrics.tracking_error_max_m:.1f} mm",
        f"- object displaced before final contact: {1e3 * metrics.displacement_before_contact_m:.1f} mm",
        f"- object's final distance to the path end: {1e3 * metrics.final_error_m:.1f} mm",
    ]
