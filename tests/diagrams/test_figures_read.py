"""Every report figure of a grasp task, of a run on open floor, of a hardware run, of a failed
plan, of the thermal cycle and of a sweep, checked for what a reader needs at a glance.

The checks read the drawn matplotlib figures (captured as they are saved), not pixels: no key
lies on an axes or on any tick label, axis label or title; no y label runs into tick labels;
every axis says its unit (or has word tick labels); one key entry per marked item; the faults
the lab found (issue 19) stay fixed. The grasp-task log is made here (the heart_1 field's
traverse plan, a hold while the bridge bends, a short final contact, a transport along the
reference path), so the figures are checked without a minutes-long simulation.
"""

from __future__ import annotations

import dataclasses as dc
import re
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from matplotlib.figure import Figure

from twosr_drake.clearance import clearance_profile
from twosr_drake.diagrams import report
from twosr_drake.diagrams.simulation import SimulationLog
from twosr_drake.planning import plan_vmmp
from twosr_drake.planning.errors import PlanningError
from twosr_drake.planning.plotting import write_failure_figures, write_plan_figures
from twosr_drake.run_plan import prepare_run
from twosr_drake.scenario import load_scenario
from twosr_drake.scenario_view import view_of
from twosr_drake.task import TaskPhase, reference_path

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
UNIT = re.compile(r"\((?:[^()]*)\)\s*$")
COUNTS = {"runs"}
"""Y labels of counts, which have no unit."""
SAMPLE_S = 0.05


@dc.dataclass
class Drawn:
    """A saved figure and the display-space boxes of its axes, keys and texts as drawn."""

    figure: Figure
    axes_boxes: list
    legends: list
    texts: list


@pytest.fixture
def saved(monkeypatch):
    """stem -> Drawn, for every figure saved as PNG while the fixture is active (the SVG
    copies are not written: the same figure, and the slowest to write)."""
    figures: dict[str, Drawn] = {}
    original = Figure.savefig

    def savefig(self, fname, *args, **kwargs):
        if not str(fname).endswith(".png"):
            return None
        # Drawn and measured at the figure's own resolution (a save at another dpi leaves
        # label positions of its own behind), before the writer closes it.
        self.canvas.draw()
        figures[Path(fname).stem] = Drawn(self, *_boxes(self, self.canvas.get_renderer()))
        return original(self, fname, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", savefig)
    return figures


def _grasp_log(scenario, plan) -> SimulationLog:
    """A grasp task's log: the traverse along the plan's waypoints (20 s), pre-grasp with the
    bridge bending (20 s), final contact (1 s), transport of robot and object along the
    reference path (15 s)."""
    path = reference_path(scenario)
    phases = [
        (TaskPhase.TRAVERSE, 20.0),
        (TaskPhase.PREGRASP, 20.0),
        (TaskPhase.FINAL_CONTACT, 1.0),
        (TaskPhase.TRANSPORT, 15.0),
    ]
    counts = [round(d / SAMPLE_S) for _, d in phases]
    n = sum(counts)
    t = np.arange(n) * SAMPLE_S
    phase = np.concatenate([np.full(c, float(p)) for (p, _), c in zip(phases, counts)])
    w = plan.waypoints
    traverse = w[np.linspace(0, len(w) - 1, counts[0]).round().astype(int)]
    hold = np.repeat(w[-1:], counts[1] + counts[2], axis=0)
    hold[:, 3] = np.linspace(0.0, 8.0, len(hold))
    along = path.points[np.linspace(0, len(path.points) - 1, counts[3]).round().astype(int)]
    moved = np.column_stack(
        [
            along[:, :2] + (w[-1, :2] - along[0, :2]),
            np.full(counts[3], w[-1, 2]),
            np.full((counts[3], 2), hold[-1, 3:]),
        ]
    )
    q = np.vstack([traverse, hold, moved])
    pose0 = np.asarray(scenario.manipulandum.pose, float)
    object_pose = np.vstack(
        [
            np.repeat(pose0[None], n - counts[3], axis=0),
            np.column_stack(
                [along[:, :2] - along[0, :2] + pose0[:2], np.full(counts[3], pose0[2])]
            ),
        ]
    )
    flexible = (phase == TaskPhase.PREGRASP).astype(float)
    temperature = 20.0 + 45.0 * flexible
    signals = {
        "configuration": q,
        "object_pose": object_pose,
        "task_phase": phase[:, None],
        "stiffness": np.column_stack([flexible, np.zeros(n)]),
        "believed_stiffness": np.column_stack([flexible, np.zeros(n)]),
        "stiffness_request": np.column_stack(
            [np.where(phase == TaskPhase.PREGRASP, 1.0, -1.0), np.zeros(n)]
        ),
        "sensor_temperature": np.column_stack([temperature, np.full(n, 20.0)]),
        "alloy_temperature": np.column_stack([temperature + 1.0, np.full(n, 20.0)]),
        "heater_duty": np.column_stack([flexible, np.zeros(n)]),
        "velocity_command": np.column_stack(
            [
                np.gradient(q[:, 0], t),
                np.gradient(q[:, 1], t),
                np.gradient(q[:, 2], t),
                np.zeros((n, 2)),
            ]
        ),
        "wheel_velocities": np.zeros((n, 4)),
        "fsm_state": np.zeros((n, 2)),
        "transition_in_progress": np.zeros((n, 1)),
    }
    return SimulationLog(
        time=t,
        signals=signals,
        termination="task_complete",
        wall_time_s=5.0,
        scenario_name=scenario.name,
    )


def _render(writers, log, scenario, out: Path):
    out.mkdir(parents=True, exist_ok=True)
    inputs = report.ReportInputs(
        log=log,
        scenario=scenario,
        out_dir=out,
        clearance=clearance_profile(
            log.configuration, scenario, object_poses=log.signals.get("object_pose")
        ),
    )
    for writer in writers:
        writer(inputs)


# ---------------------------------------------------------------- independent layout checks


def _boxes(fig, renderer):
    """Drawn (display-space) boxes: axes areas, keys, and every text that must stay clear."""
    axes_boxes, legends, texts = [], [], []
    for ax in fig.axes:
        axes_boxes.append((ax, ax.get_window_extent(renderer)))
        if ax.get_legend() is not None:
            legends.append((ax, ax.get_legend().get_window_extent(renderer)))
        labels = [t for t in _drawn_ticklabels(ax) if t.get_visible() and t.get_text()]
        labels += [
            a.label for a in (ax.xaxis, ax.yaxis) if a.label.get_visible() and a.label.get_text()
        ]
        labels += [t for t in (ax.title, ax._left_title, ax._right_title) if t.get_text()]
        texts += [(ax, t, t.get_window_extent(renderer)) for t in labels]
    return axes_boxes, legends, texts


def _drawn_ticklabels(ax):
    """The tick labels inside the view limits (matplotlib keeps, undrawn, the others too)."""
    out = []
    for labels, (lo, hi), k in (
        (ax.get_xticklabels(), ax.get_xlim(), 0),
        (ax.get_yticklabels(), ax.get_ylim(), 1),
    ):
        lo, hi = sorted((lo, hi))
        tolerance = 1e-9 * max(1.0, abs(hi - lo))
        out += [t for t in labels if lo - tolerance <= t.get_position()[k] <= hi + tolerance]
    return out


def _overlap(a, b) -> bool:
    return (
        a.overlaps(b)
        and min(a.x1, b.x1) - max(a.x0, b.x0) > 0.5
        and min(a.y1, b.y1) - max(a.y0, b.y0) > 0.5
    )


def check_layout(name: str, drawn: Drawn) -> None:
    axes_boxes, legends, texts = drawn.axes_boxes, drawn.legends, drawn.texts
    for owner, legend in legends:
        for _, box in axes_boxes:
            assert not _overlap(legend, box), (
                f"{name}: the key of {owner.get_title()!r} lies on an axes"
            )
        for _, text, box in texts:
            assert not _overlap(legend, box), f"{name}: a key lies on the text {text.get_text()!r}"
        labels = [t.get_text() for t in owner.get_legend().get_texts()]
        assert len(labels) == len(set(labels)), f"{name}: a key names an item twice: {labels}"
    # Every label, tick label and title clear of every other one (a y label on its ticks, a
    # title on the ticks of the axes above).
    for i, (_, a, box_a) in enumerate(texts):
        for _, b, box_b in texts[i + 1 :]:
            if a is not b:
                assert not _overlap(box_a, box_b), (
                    f"{name}: {a.get_text()!r} runs into {b.get_text()!r}"
                )
    for ax, _ in axes_boxes:
        if not ax.get_lines() and not ax.collections and not ax.patches:
            continue
        label = ax.get_ylabel()
        words = [t.get_text() for t in ax.get_yticklabels() if t.get_text()]
        categorical = words and not any(re.fullmatch(r"[−\-\d.]+", w) for w in words)
        if ax.get_label() == "<colorbar>":
            continue
        assert UNIT.search(label) or categorical or label in COUNTS, (
            f"{name}: y axis {label!r} gives no unit"
        )


def _legend_labels(ax) -> list[str]:
    return [t.get_text() for t in ax.get_legend().get_texts()] if ax.get_legend() else []


def _all_labels(fig) -> list[str]:
    return [label for ax in fig.axes for label in _legend_labels(ax)]


# ---------------------------------------------------------------- the figures


@pytest.fixture(scope="module")
def heart():
    return prepare_run(load_scenario(SCENARIOS / "heart_1.yaml"))


@pytest.mark.slow
def test_every_figure_of_a_grasp_task_reads_at_a_glance(heart, saved, tmp_path):
    scenario, plan = heart.scenario, heart.vmmp_plan
    log = _grasp_log(scenario, plan)
    _render(report.REPORT_FIGURES, log, scenario, tmp_path)
    write_plan_figures(plan, heart.traverse_view, tmp_path, goal_name="grasp approach")
    expected = {
        "overview",
        "clearance",
        "trajectory",
        "configuration",
        "commands",
        "thermal",
        "grasp",
        "transport",
        "voronoi",
        "paths",
        "key_configurations",
        "waypoints",
    }
    assert expected <= set(saved)
    for name, drawn in saved.items():
        check_layout(name, drawn)

    # overview: one kind of quantity per axis; a clearance row when there are obstacles
    ylabels = [ax.get_ylabel() for ax in saved["overview"].figure.axes]
    assert "body velocity (m/s)" in ylabels and "LU velocity (m/s)" in ylabels
    assert "ω (rad/s)" in ylabels and "clearance (mm)" in ylabels
    for ax in saved["overview"].figure.axes:
        assert len(set(re.findall(r"\(([^()]*)\)", ax.get_ylabel()))) <= 1
        if ax.get_ylabel() == "body velocity (m/s)":
            assert _legend_labels(ax) == ["v_x", "v_y"]

    # trajectory: start and end of {B}, the object at its start and at its end, each once
    labels = _all_labels(saved["trajectory"].figure)
    for item in ("start of {B}", "end of {B}", "object at start", "object at end"):
        assert labels.count(item) == 1, labels

    # grasp: the phases named in the key (not in the title's colour words), velocities split
    grasp = saved["grasp"].figure
    assert {"pre-grasp", "final contact", "transport"} <= set(_legend_labels(grasp.axes[0]))
    assert "green" not in grasp.axes[0].get_title() and "blue" not in grasp.axes[0].get_title()
    assert not any("," in ax.get_ylabel() for ax in grasp.axes)

    # thermal: the requests on their own axis, not scaled onto the stiffness axis
    thermal = saved["thermal"].figure
    assert not any("0.5" in label for label in _all_labels(thermal))
    request = [ax for ax in thermal.axes if ax.get_ylabel() == "stiffness request"]
    assert len(request) == 1
    assert [t.get_text() for t in request[0].get_yticklabels()] == ["solidify", "keep", "melt"]
    # one colour per segment: a segment's sensor and alloy curves share it
    temperature = thermal.axes[0]
    colors = {
        line.get_label(): matplotlib.colors.to_hex(line.get_color())
        for line in temperature.get_lines()
    }
    for j in (1, 2):
        assert colors[f"segment {j} sensor"] == colors[f"segment {j} alloy"]
    assert colors["segment 1 sensor"] != colors["segment 2 sensor"]

    # transport: panels (a) to (e), the top views not squashed into strips
    transport = saved["transport"].figure
    titles = [ax.get_title() for ax in transport.axes]
    for panel in "abcde":
        assert sum(t.startswith(f"({panel})") for t in titles) == 1, titles
    for ax, box in saved["transport"].axes_boxes:
        if ax.get_title().startswith(("(a)", "(c)")):
            assert box.height > 0.5 * box.width, (ax.get_title(), box)

    # key configurations: a colour key with one tick per configuration, each numbered legibly
    keys = saved["key_configurations"].figure
    n = len(plan.key_configurations)
    colorbars = [ax for ax in keys.axes if ax.get_label() == "<colorbar>"]
    assert len(colorbars) == 1
    ticks = [
        t.get_text()
        for t in colorbars[0].get_xticklabels() + colorbars[0].get_yticklabels()
        if t.get_text()
    ]
    assert ticks == [str(i) for i in range(1, n + 1)]
    numbers = [t for t in keys.axes[0].texts if t.get_text().isdigit()]
    assert sorted(int(t.get_text()) for t in numbers) == list(range(1, n + 1))
    assert all(t.get_fontsize() >= 8 and t.get_bbox_patch() is not None for t in numbers)

    # plan figures: start and goal marked, the waypoints' time says what it covers
    for name in ("voronoi", "paths", "key_configurations", "waypoints"):
        labels = _all_labels(saved[name].figure)
        assert labels.count("start") == 1 and labels.count("grasp approach") == 1, (name, labels)
    assert "grasp approach" in saved["waypoints"].figure.axes[0].get_title()


def test_open_floor_overview_has_no_empty_clearance_row(saved, tmp_path):
    scenario = load_scenario(SCENARIOS / "open_floor.yaml")
    n = 400
    t = np.arange(n) * SAMPLE_S
    q = np.zeros((n, 5))
    q[:, 0] = np.linspace(0.0, 0.3, n)
    signals = {
        "configuration": q,
        "stiffness": np.zeros((n, 2)),
        "believed_stiffness": np.zeros((n, 2)),
        "stiffness_request": np.zeros((n, 2)),
        "sensor_temperature": np.full((n, 2), 20.0),
        "alloy_temperature": np.full((n, 2), 20.0),
        "velocity_command": np.zeros((n, 5)),
        "wheel_velocities": np.zeros((n, 4)),
    }
    log = SimulationLog(
        time=t,
        signals=signals,
        termination="goal_reached",
        wall_time_s=1.0,
        scenario_name=scenario.name,
    )
    _render([report.REPORT_FIGURES[0]], log, scenario, tmp_path)
    check_layout("overview", saved["overview"])
    assert not any("clearance" in ax.get_ylabel() for ax in saved["overview"].figure.axes)

    # The same run as a robot logs it (no physical stiffness, no alloy temperature): the
    # overview and the thermal figure still draw what was measured.
    for name in ("stiffness", "alloy_temperature"):
        signals.pop(name)
    saved.clear()
    _render([report.REPORT_FIGURES[0], report.REPORT_FIGURES[5]], log, scenario, tmp_path / "robot")
    assert {"overview", "thermal"} <= set(saved)
    for name in ("overview", "thermal"):
        check_layout(name, saved[name])
    assert "believed stiffness" in [ax.get_ylabel() for ax in saved["overview"].figure.axes]
    assert not any("alloy" in label for label in _all_labels(saved["thermal"].figure))


def test_the_figures_of_a_failed_plan_draw_start_goal_and_where_it_stuck(saved, tmp_path):
    scenario = load_scenario(SCENARIOS / "no_passage.yaml")
    with pytest.raises(PlanningError) as failure:
        plan_vmmp(scenario)
    files = write_failure_figures(failure.value, view_of(scenario), tmp_path)
    assert files and set(saved) == {Path(f).stem for f in files if Path(f).suffix == ".png"}
    for name, drawn in saved.items():
        check_layout(name, drawn)
        fig = drawn.figure
        labels = _all_labels(fig)
        assert labels.count("start") == 1 and labels.count("goal") == 1, labels
        assert labels.count(f"failed: {failure.value.stage}") == 1, labels
        # the goal is drawn where the scenario puts it
        goal = np.asarray(scenario.goal.configuration[:2])
        marked = [line for line in fig.axes[0].get_lines() if line.get_label() == "goal"]
        assert np.allclose(np.ravel(marked[0].get_xydata()), goal)


def test_thermal_cycle_keeps_its_threshold_names_off_the_curves(saved, tmp_path):
    from twosr_drake.diagrams.thermal_report import run_thermal_cycle

    run_thermal_cycle(out_dir=tmp_path, hold_s=10.0)
    check_layout("thermal_cycle", saved["thermal_cycle"])
    fig = saved["thermal_cycle"].figure
    temperature = fig.axes[0]
    # the thresholds are named in the key beside the axes, not written over the curves
    assert not temperature.texts
    labels = _legend_labels(temperature)
    assert any(label.startswith("melt threshold") for label in labels)
    assert any(label.startswith("solidify threshold") for label in labels)


def test_sweep_histograms_count_whole_runs_and_clearance_in_mm(saved, tmp_path):
    from twosr_drake.diagrams.sweep_report import _histogram

    # Three runs: matplotlib's default ticks would count half runs.
    _histogram(
        [4.0, 6.0, 6.5],
        tmp_path / "min_clearance.png",
        "smallest clearance to an obstacle or wall (mm)",
        "All finished runs",
    )
    ax = saved["min_clearance"].figure.axes[0]
    assert all(float(tick).is_integer() for tick in ax.get_yticks())
    check_layout("min_clearance", saved["min_clearance"])
