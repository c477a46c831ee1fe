"""Figures of a VMMP plan in the manner of the paper's Fig. 3-6 (matplotlib, no display needed).

    paths = write_plan_figures(plan, view, "out/heart_1")   # the view planned

writes, each as PNG with an SVG beside it, ``voronoi.png`` (G in grey, the traversable passages of G^ in blue, obstacles with their
inflation, entry vertex and target control points), ``paths.png`` (the control-point paths
before and after smoothing), ``key_configurations.png`` (the key configurations Q* drawn as
robot outlines from the geometry, over the fitted sequence's middle-point trace) and
``waypoints.png`` (the execution stage's waypoints, reshapes in red). When planning fails,
``write_failure_figures`` draws the figures of the stages that ran, the place the planner got
stuck marked in red.
"""

from __future__ import annotations

import dataclasses as dc
import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402
from shapely.geometry import Polygon  # noqa: E402

from twosr_drake.figures import save_figure  # noqa: E402
from twosr_drake.geometry import robot_geometry  # noqa: E402
from twosr_drake.planning.pipeline import VmmpPlan  # noqa: E402
from twosr_drake.scenario_view import ScenarioView  # noqa: E402

_PATH_COLORS = {"front": "tab:red", "middle": "tab:purple", "rear": "black"}


@dc.dataclass(frozen=True)
class _Scene:
    """What every figure draws of the run planned, read from its view once (``_scene``): the
    scenario's name, the floor (x_min, y_min, x_max, y_max, m), what the planner keeps clear
    of (the obstacles and the object), the start and the configuration planned to (None:
    none)."""

    name: str
    workspace_bounds: tuple[float, float, float, float]
    obstacles: list[Polygon]
    start: list[float]
    goal: list[float] | None


def _scene(view: ScenarioView) -> _Scene:
    return _Scene(
        name=view.name,
        workspace_bounds=view.workspace_bounds,
        obstacles=list(view.planning_obstacles),
        start=view.start,
        goal=view.goal,
    )


def _polygon_xy(poly):
    return np.asarray(poly.exterior.coords).T


def _base(ax, params, scene: _Scene) -> None:
    x_min, y_min, x_max, y_max = scene.workspace_bounds
    ax.plot(
        [x_min, x_max, x_max, x_min, x_min],
        [y_min, y_min, y_max, y_max, y_min],
        color="0.3",
        lw=0.8,
    )
    for poly in scene.obstacles:
        grown = poly.buffer(params.planning.voronoi.obstacle_inflation_m)
        ax.fill(*_polygon_xy(grown), color="0.88", lw=0)
        ax.fill(*_polygon_xy(poly), color="0.55", lw=0)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def _robot(ax, q, params, label=None, **style) -> None:
    outline = robot_geometry(q, params.robot).footprint()
    geoms = getattr(outline, "geoms", [outline])
    for k, g in enumerate(geoms):
        ax.plot(*_polygon_xy(g), label=label if k == 0 else None, **style)


def _start_goal(ax, scene: _Scene, params, goal_name: str) -> None:
    """The start (green) and the configuration planned to (red, dashed) as robot outlines with
    their pose marked, both named in the key."""
    for q, name, color, style, marker in (
        (scene.start, "start", "tab:green", "-", "o"),
        (scene.goal, goal_name, "tab:red", "--", "*"),
    ):
        if q is None:
            continue
        _robot(ax, q, params, color=color, ls=style, lw=1.2, zorder=4)
        ax.plot(q[0], q[1], marker, color=color, ms=8, mec="k", mew=0.6, zorder=5, label=name)


TITLE_CHARACTERS = 60
"""Longest title line of a plan figure (its axes are about that many characters wide)."""


def _title(name: str, what: str) -> str:
    """``<scenario>: <what>``, broken into lines at spaces so a long name or goal stays over
    the axes instead of running past the figure's edge."""
    return textwrap.fill(f"{name}: {what}", TITLE_CHARACTERS, break_long_words=False)


def _legend(ax) -> None:
    """The key beside the axes: inside, it would hide part of the workspace."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=7)


def _mark(ax, failure) -> None:
    """The place a failed plan got stuck: a red ring and cross at its pose."""
    if failure is None or failure.pose is None:
        return
    x, y = float(failure.pose[0]), float(failure.pose[1])
    # Above the start and goal outlines: a plan often gets stuck right at its start.
    ax.plot(x, y, "x", color="red", ms=12, mew=2, zorder=7)
    ax.add_patch(plt.Circle((x, y), 0.05, fill=False, color="red", lw=1.5, zorder=7))
    ax.plot([], [], "x", color="red", label=f"failed: {failure.stage}")


def _figures(
    parts: dict, scene: _Scene, out: Path, failure=None, goal_name: str = "goal"
) -> list[Path]:
    """One figure per stage output present in ``parts`` (stage name -> output); every figure
    shows the start and the goal (named ``goal_name``)."""
    params = parts["params"]
    written = []
    suffix = "" if failure is None else f" (failed at {failure.stage})"
    graph, traversable = parts.get("graph"), parts.get("traversable")
    control = parts.get("control_paths")
    if graph is not None:
        fig, ax = plt.subplots(figsize=(6, 8))
        _base(ax, params, scene)
        for _, _, data in graph.edges(data=True):
            ax.plot(*data["points"].T, color="0.7", lw=0.6)
        for _, _, data in traversable.edges(data=True) if traversable is not None else []:
            ax.plot(*data["points"].T, color="tab:blue", lw=1.4)
        if control is not None:
            entry = control.graph.nodes[control.entry]["pos"]
            ax.plot(*entry, "o", color="tab:green", label="entry vertex")
            ax.plot(*control.targets.T, "x", color="tab:red", ms=8, label="target control points")
        ax.plot([], [], color="0.7", label="Voronoi diagram G")
        ax.plot([], [], color="tab:blue", label="traversable passages")
        _start_goal(ax, scene, params, goal_name)
        _mark(ax, failure)
        _legend(ax)
        ax.set_title(_title(scene.name, f"Voronoi analysis{suffix}"))
        written += save_figure(fig, out / "voronoi.png")

    coordinated, smoothed = parts.get("coordinated"), parts.get("smoothed")
    if coordinated is not None:
        fig, ax = plt.subplots(figsize=(6, 8))
        _base(ax, params, scene)
        for _, _, data in traversable.edges(data=True) if traversable is not None else []:
            ax.plot(*data["points"].T, color="tab:blue", lw=0.6, alpha=0.5)
        for name in ("front", "middle", "rear"):
            ax.plot(
                *getattr(coordinated, name).T,
                ":",
                color=_PATH_COLORS[name],
                lw=1.0,
                label=f"{name} CP, raw",
            )
            if smoothed is not None:
                ax.plot(
                    *getattr(smoothed, name).T,
                    "-",
                    color=_PATH_COLORS[name],
                    lw=1.4,
                    label=f"{name} CP, smoothed",
                )
        _start_goal(ax, scene, params, goal_name)
        _mark(ax, failure)
        _legend(ax)
        front = control.front if control is not None else "?"
        ax.set_title(_title(scene.name, f"control-point paths (front = {front} LU){suffix}"))
        written += save_figure(fig, out / "paths.png")

    fit, keys = parts.get("fit"), parts.get("key_configurations")
    if fit is not None and keys is not None:
        fig, ax = plt.subplots(figsize=(6, 8))
        _base(ax, params, scene)
        ax.plot(
            *fit.configurations[:, :2].T,
            color="tab:purple",
            lw=0.8,
            alpha=0.6,
            label="fitted middle point",
        )
        # One colour per key configuration, keyed by the colour bar's index (1 = the start).
        colormap = plt.get_cmap("viridis", len(keys))
        norm = matplotlib.colors.BoundaryNorm(np.arange(0.5, len(keys) + 1), len(keys))
        for i, q in enumerate(keys):
            color = colormap(i)
            _robot(ax, q, params, color=color, lw=1.2)
            ax.annotate(
                str(i + 1),
                q[:2],
                fontsize=8,
                fontweight="bold",
                ha="center",
                va="center",
                bbox={"boxstyle": "circle,pad=0.2", "fc": "white", "ec": color, "lw": 1.2},
                zorder=6,
            )
        colorbar = fig.colorbar(
            plt.cm.ScalarMappable(norm=norm, cmap=colormap),
            ax=ax,
            shrink=0.5,
            ticks=range(1, len(keys) + 1),
            location="bottom",
            pad=0.08,
        )
        colorbar.set_label("key configuration (1 = start)")
        _start_goal(ax, scene, params, goal_name)
        _mark(ax, failure)
        _legend(ax)
        ax.set_title(_title(scene.name, f"key configurations Q* ({len(keys)}){suffix}"))
        written += save_figure(fig, out / "key_configurations.png")

    execution = parts.get("execution")
    if execution is not None:
        fig, ax = plt.subplots(figsize=(6, 8))
        _base(ax, params, scene)
        w = execution.waypoints
        ax.plot(*w[:, :2].T, ".-", color="tab:orange", lw=0.8, ms=3, label="waypoints ({B})")
        reshapes = set(execution.reshape_waypoints)
        for i, q in enumerate(w):
            if i in reshapes:
                _robot(ax, q, params, color="tab:red", lw=1.2)
            elif i % 3 == 0 or i == len(w) - 1:
                _robot(ax, q, params, color="tab:orange", lw=0.5, alpha=0.6)
        ax.plot([], [], color="tab:red", label=f"reshapes ({len(reshapes)})")
        _start_goal(ax, scene, params, goal_name)
        _legend(ax)
        ax.set_title(
            _title(
                scene.name,
                f"{len(w)} waypoints to the {goal_name}, expected "
                f"{execution.expected_duration_s:.0f} s of motion and reshapes",
            )
        )
        written += save_figure(fig, out / "waypoints.png")
    return written


def write_plan_figures(
    plan: VmmpPlan, view: ScenarioView, out_dir, *, goal_name: str = "goal"
) -> list[Path]:
    """Write the plan's figures into out_dir (created if missing); returns the files written.

    ``view`` is the view planned (twosr_drake.scenario_view; a grasp task's traverse,
    RunPlan.traverse_view).

    ``goal_name`` names the configuration planned to in the figures (a grasp task's plan ends
    at its approach configuration: the traverse, the grasp and transport follow)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    parts = {
        name: getattr(plan, name)
        for name in (
            "params",
            "graph",
            "traversable",
            "control_paths",
            "coordinated",
            "smoothed",
            "fit",
            "execution",
        )
    }
    parts["key_configurations"] = plan.key_configurations if plan.fit is not None else None
    return _figures(parts, _scene(view), out, goal_name=goal_name)


def write_failure_figures(
    error, view: ScenarioView, out_dir, *, goal_name: str = "goal"
) -> list[Path]:
    """The figures of every stage that ran before ``error`` (a PlanningError from plan_vmmp
    of ``view``), the place it got stuck marked in red, the goal drawn; returns the files
    written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if "params" not in error.partial:
        return []
    return _figures(error.partial, _scene(view), out, failure=error, goal_name=goal_name)
