"""Figures of a VMMP plan in the manner of the paper's Fig. 3-6 (matplotlib, no display needed).

    paths = write_plan_figures(plan, scenario, "out/heart_1")

writes ``voronoi.png`` (G in grey, the traversable passages of G^ in blue, obstacles with their
inflation, entry vertex and target control points), ``paths.png`` (the control-point paths
before and after smoothing) and ``key_configurations.png`` (the key configurations Q* drawn as
robot outlines from the geometry, over the fitted sequence's middle-point trace).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402

from twosr_drake.geometry import robot_geometry  # noqa: E402
from twosr_drake.planning.pipeline import VmmpPlan, scenario_obstacles  # noqa: E402

_PATH_COLORS = {"front": "tab:red", "middle": "tab:purple", "rear": "black"}


def _polygon_xy(poly):
    return np.asarray(poly.exterior.coords).T


def _base(ax, plan: VmmpPlan, scenario) -> None:
    ws = scenario.workspace
    ax.plot([ws.x_min, ws.x_max, ws.x_max, ws.x_min, ws.x_min],
            [ws.y_min, ws.y_min, ws.y_max, ws.y_max, ws.y_min], color="0.3", lw=0.8)
    for poly in scenario_obstacles(scenario):
        grown = poly.buffer(plan.params.planning.obstacle_inflation_m)
        ax.fill(*_polygon_xy(grown), color="0.88", lw=0)
        ax.fill(*_polygon_xy(poly), color="0.55", lw=0)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def _robot(ax, q, plan: VmmpPlan, **style) -> None:
    outline = robot_geometry(q, plan.params.robot).footprint()
    geoms = getattr(outline, "geoms", [outline])
    for g in geoms:
        ax.plot(*_polygon_xy(g), **style)


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path


def write_plan_figures(plan: VmmpPlan, scenario, out_dir) -> list[Path]:
    """Write the plan's figures into out_dir (created if missing); returns the files written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []

    fig, ax = plt.subplots(figsize=(6, 8))
    _base(ax, plan, scenario)
    for _, _, data in plan.graph.edges(data=True):
        ax.plot(*data["points"].T, color="0.7", lw=0.6)
    for _, _, data in plan.traversable.edges(data=True):
        ax.plot(*data["points"].T, color="tab:blue", lw=1.4)
    control = plan.control_paths
    entry = control.graph.nodes[control.entry]["pos"]
    ax.plot(*entry, "o", color="tab:green", label="entry vertex")
    ax.plot(*control.targets.T, "x", color="tab:red", ms=8, label="target control points")
    _robot(ax, plan.configurations[0] if len(plan.configurations) else
           scenario.initial_configuration, plan, color="tab:green", lw=0.8)
    ax.plot([], [], color="0.7", label="Voronoi diagram G")
    ax.plot([], [], color="tab:blue", label="traversable passages")
    ax.legend(loc="lower left", fontsize=7)
    ax.set_title(f"{scenario.name}: Voronoi analysis")
    written.append(_save(fig, out / "voronoi.png"))

    fig, ax = plt.subplots(figsize=(6, 8))
    _base(ax, plan, scenario)
    for _, _, data in plan.traversable.edges(data=True):
        ax.plot(*data["points"].T, color="tab:blue", lw=0.6, alpha=0.5)
    for name, path in plan.raw_paths.items():
        ax.plot(*path.T, ":", color=_PATH_COLORS[name], lw=1.0, label=f"{name} CP, raw")
    for name, path in plan.smoothed_paths.items():
        ax.plot(*path.T, "-", color=_PATH_COLORS[name], lw=1.4, label=f"{name} CP, smoothed")
    ax.legend(loc="lower left", fontsize=7)
    ax.set_title(f"{scenario.name}: control-point paths (front = {plan.front} LU)")
    written.append(_save(fig, out / "paths.png"))

    fig, ax = plt.subplots(figsize=(6, 8))
    _base(ax, plan, scenario)
    ax.plot(*plan.configurations[:, :2].T, color="tab:purple", lw=0.8, alpha=0.6,
            label="fitted middle point")
    colors = plt.cm.viridis(np.linspace(0.0, 1.0, len(plan.key_configurations)))
    for i, (q, c) in enumerate(zip(plan.key_configurations, colors)):
        _robot(ax, q, plan, color=c, lw=1.2)
        ax.annotate(str(i + 1), q[:2], fontsize=7, color=c)
    ax.legend(loc="lower left", fontsize=7)
    ax.set_title(f"{scenario.name}: key configurations Q* ({len(plan.key_configurations)})")
    written.append(_save(fig, out / "key_configurations.png"))
    return written
