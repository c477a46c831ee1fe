"""Reports: summary.md against the log recomputed here, diagram graphs, vector figures, the
progress bar and the animation's playback (time readout, fast-forward through thermal waits)."""

from __future__ import annotations

import io
import json
import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from twosr_drake.diagrams.animation import (
    READOUT_ID,
    resample,
    thermal_waits,
    time_map,
    time_readout_html,
    write_animation,
)
from twosr_drake.diagrams.report import FILE_DESCRIPTIONS, write_diagram_graph, write_report
from twosr_drake.diagrams.simulation import (
    SimulationLog,
    diagram_loggers,
    make_simulation_diagram,
    run_simulation,
)
from twosr_drake.figures import save_figure
from twosr_drake.geometry import robot_geometry
from twosr_drake.progress import SimulationProgress
from twosr_drake.scenario import Goal, Obstacle, Scenario, load_scenario

ROOT = Path(__file__).resolve().parents[2]


def _scenario() -> Scenario:
    return Scenario(
        name="corridor",
        # Ahead of the tail LU, whose leading wheel sticks out past its square.
        obstacles=[Obstacle(vertices=[[0.3, -0.1], [0.4, -0.1], [0.4, 0.1], [0.3, 0.1]])],
        goal=Goal(configuration=[0.3, 0.0, 0.0, 0.0, 0.0]),
    )


def _diagram():
    """A diagram to draw in the report (the run's own diagram would be planned first)."""
    return make_simulation_diagram(Scenario(goal=Goal(configuration=[0.3, 0.0, 0.0, 0.0, 0.0])))


def _log(wait=(2.0, 62.0), end_s=70.0, sample_s=0.05) -> SimulationLog:
    """A robot driving +x at 5 mm/s, standing still through a thermal wait, then driving on."""
    t = np.arange(round(end_s / sample_s) + 1) * sample_s
    moving = np.clip(t, None, wait[0]) + np.clip(t - wait[1], 0.0, None)
    q = np.column_stack(
        [0.005 * moving, np.zeros_like(t), np.zeros_like(t), np.zeros_like(t), np.zeros_like(t)]
    )
    in_wait = (t >= wait[0]) & (t <= wait[1])
    stiffness = np.column_stack([in_wait.astype(float), np.zeros_like(t)])
    signals = {
        "configuration": q,
        "stiffness": stiffness,
        "believed_stiffness": stiffness,
        "stiffness_request": np.zeros((len(t), 2)),
        "sensor_temperature": np.full((len(t), 2), 40.0),
        "alloy_temperature": np.full((len(t), 2), 41.0),
        "velocity_command": np.zeros((len(t), 5)),
        "wheel_velocities": np.column_stack([np.linspace(0, 3.0, len(t))] * 4),
        "transition_in_progress": in_wait.astype(float)[:, None],
    }
    return SimulationLog(
        time=t,
        signals=signals,
        termination="time_budget",
        wall_time_s=1.5,
        scenario_name="corridor",
        solve_times_s=np.array([1e-3, 2e-3, 3e-3]),
    )


def _number(pattern: str, text: str) -> float:
    match = re.search(pattern, text)
    assert match, f"{pattern!r} not in the summary:\n{text}"
    return float(match.group(1))


@pytest.mark.slow
def test_summary_states_error_and_clearance_with_units_as_recomputed_here(tmp_path):
    scenario, log = _scenario(), _log()
    files = write_report(log, _diagram(), scenario, tmp_path)
    text = (tmp_path / "summary.md").read_text()

    q_end, goal = log.configuration[-1], np.asarray(scenario.goal.configuration)
    position_mm = 1e3 * math.hypot(*(q_end[:2] - goal[:2]))
    assert _number(r"final error: position ([\d.]+) mm", text) == pytest.approx(
        position_mm, abs=0.05
    )
    assert _number(r"heading ([\d.]+) rad", text) == pytest.approx(0.0, abs=5e-4)

    # Clearance recomputed from the footprint's convex parts (LU squares, wheel rectangles, the
    # bridge) one by one, not through the report's union outline.
    obstacle = scenario.obstacle_polygons()[0]
    per_sample = [
        min(
            part.distance(obstacle)
            for part in robot_geometry(q, scenario.params.robot).footprint_parts()
        )
        for q in log.configuration
    ]
    k = int(np.argmin(per_sample))
    assert _number(r"([\d.]+) mm to the obstacles", text) == pytest.approx(
        1e3 * per_sample[k], abs=0.05
    )
    assert _number(r"to the obstacles \(at t = ([\d.]+) s\)", text) == pytest.approx(
        log.time[k], abs=0.05
    )
    # The wheels stick out of the LU squares: the clearance without them would be larger.
    without_wheels = min(
        min(
            p.distance(obstacle)
            for p in robot_geometry(q, scenario.params.robot).lu_polygons()
            + [robot_geometry(q, scenario.params.robot).bridge_polygon()]
        )
        for q in log.configuration
    )
    assert without_wheels > per_sample[k] + 1e-4
    assert "wheels included" in text

    assert _number(r"largest wheel speed: ([\d.]+) rad/s", text) == pytest.approx(3.0, abs=0.005)
    assert "physical stiffness transitions (segment 1, segment 2): 2, 0" in text
    for unit in ("x (m)", "y (m)", "θ (rad)", "κ1 (1/m)", "κ2 (1/m)"):
        assert unit in text
    final_row = re.search(r"\| final \| (.*) \|", text).group(1).split(" | ")
    np.testing.assert_allclose([float(v) for v in final_row], q_end, atol=5e-5)

    # Every file written is listed, and every listed file exists.
    listed = set(re.findall(r"\]\(([^)]+)\)", text))
    assert {f.name for f in files} == listed == {p.name for p in tmp_path.iterdir()}
    for stem in ("overview", "clearance", "trajectory", "configuration", "commands", "thermal"):
        assert {f"{stem}.png", f"{stem}.svg"} <= listed
        assert (tmp_path / f"{stem}.svg").read_text().lstrip().startswith(("<?xml", "<svg"))
        assert FILE_DESCRIPTIONS[stem] in text


@pytest.fixture(scope="module")
def short_report(tmp_path_factory):
    """The folder of one report of a 10 s _log with a plan figure and the animation, written
    once for the tests that read its summary and its figures (a report costs ~7 s CPU)."""
    out = tmp_path_factory.mktemp("short_report")
    scenario, log = _scenario(), _log(end_s=10.0, wait=(2.0, 6.0))
    plan_figure = out / "voronoi.png"
    plan_figure.write_bytes(b"png")
    write_report(log, _diagram(), scenario, out, plan_files=[plan_figure], animation=True)
    return out


def test_summary_lists_plan_figures_and_the_animation(short_report):
    text = (short_report / "summary.md").read_text()
    assert "[voronoi.png](voronoi.png)" in text and "[animation.html](animation.html)" in text
    assert READOUT_ID in (short_report / "animation.html").read_text()


def test_figure_text_uses_one_degree_notation(short_report):
    texts = [p.read_text() for p in short_report.glob("*.svg")]
    assert texts and not any("degC" in t for t in texts)
    assert any("°C" in t for t in texts)


@pytest.mark.skipif(shutil.which("dot") is None, reason="needs Graphviz dot")
def test_report_diagram_shows_the_loop_and_the_full_one_the_log_sinks(tmp_path):
    scenario = load_scenario(ROOT / "scenarios" / "open_floor.yaml")
    diagram = make_simulation_diagram(scenario)
    loop, full = write_diagram_graph(diagram, tmp_path)
    assert (loop.name, full.name) == ("diagram.svg", "diagram_full.svg")
    loop_text, full_text = loop.read_text(), full.read_text()
    assert full_text.count("VectorLogSink") == len(diagram_loggers(diagram)) + (
        full_text.count("name=mpc_solve_log")
    )
    assert "VectorLogSink" not in loop_text and "name=log_" not in loop_text
    for system in ("mm_controller", "mpc", "stiffness_fsm", "plant", "thermal_bridge"):
        assert f"name={system}" in loop_text
    # Edges into the sinks go with them; the loop's own edges stay (Graphviz titles them a->b).
    assert loop_text.count('class="edge"') < full_text.count('class="edge"')
    assert loop_text.count('class="edge"') >= 15


def test_save_figure_writes_png_and_svg_and_closes_the_figure(tmp_path):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    ax.set_xlabel("time (s)")
    png, svg = save_figure(fig, tmp_path / "f.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and "time (s)" in svg.read_text()
    assert not plt.fignum_exists(fig.number)


def test_progress_bar_completes_when_the_run_ends_before_its_budget():
    scenario = load_scenario(ROOT / "scenarios" / "open_floor.yaml")
    stream = io.StringIO()
    budget_s = 2.0 * scenario.duration_s
    bar = SimulationProgress(budget_s, scenario.name, file=stream)
    log = run_simulation(make_simulation_diagram(scenario), scenario, budget_s, progress=bar)
    assert log.termination == "goal_reached" and log.time[-1] < 0.7 * budget_s
    before = stream.getvalue()
    percents = [int(p) for p in re.findall(r"(\d+)%", before)]
    assert max(percents) < 100  # against the budget the run stops short of it
    bar.finish(log.time[-1], "goal reached")
    last = stream.getvalue()[len(before) :].strip().split("\r")[-1]
    assert "100%" in last and f"{log.time[-1]:.1f}/{log.time[-1]:.1f} sim s" in last
    assert "goal reached" in last


def test_thermal_waits_are_fast_forwarded_and_a_speed_plays_uniformly():
    scenario, log = _scenario(), _log(wait=(2.0, 62.0), end_s=70.0)
    view = scenario.params.animation
    waits = thermal_waits(log, view)
    assert len(waits) == 1 and waits[0] == pytest.approx((2.0, 62.0), abs=0.051)
    default, real_time = time_map(log, view), time_map(log, view, speed=1.0)
    # 10 s of motion at motion_speed, 60 s of waiting at wait_speed.
    start, stop = waits[0]
    expected = (start + (70.0 - stop)) / view.motion_speed + (stop - start) / view.wait_speed
    assert default.duration_s == pytest.approx(expected, rel=1e-9)
    assert real_time.duration_s == pytest.approx(70.0) and default.duration_s < 0.25 * 70.0
    assert time_map(log, view, speed=7.0).duration_s == pytest.approx(10.0)
    fps = view.frames_per_second
    assert len(resample(log, fps, default).time) == math.floor(default.duration_s * fps + 1e-9) + 1
    assert len(resample(log, fps, real_time).time) == math.floor(70.0 * fps + 1e-9) + 1
    # Fast-forwarded frames still show the run's configurations at their own times.
    frames = resample(log, fps, default)
    expected_x = np.interp(frames.time, log.time, log.configuration[:, 0])
    np.testing.assert_allclose(frames.configuration[:, 0], expected_x, atol=1e-12)
    with pytest.raises(ValueError, match="positive"):
        time_map(log, view, speed=0.0)


@pytest.mark.skipif(shutil.which("node") is None, reason="needs node to run the page's script")
@pytest.mark.parametrize(
    "animation_s, simulated_s, fast", [(1.0, 1.0, False), (3.0, 22.0, True), (6.0, 63.0, False)]
)
def test_time_readout_shows_the_simulated_time_at_the_players_clock(animation_s, simulated_s, fast):
    scenario, log = _scenario(), _log(wait=(2.0, 62.0), end_s=70.0)
    view = scenario.params.animation
    view.motion_speed, view.wait_speed = 1.0, 20.0
    html = time_readout_html(time_map(log, view), view.motion_speed, fast_forward=True)
    script = re.search(r"<script>(.*)</script>", html, re.DOTALL).group(1)
    harness = f"""
        const element = {{textContent: ""}};
        global.document = {{getElementById: () => element}};
        global.viewer = {{animator: {{time: {animation_s}}}}};
        global.requestAnimationFrame = () => {{}};
        {script}
        console.log(JSON.stringify(element.textContent));
    """
    out = subprocess.run(["node", "-e", harness], capture_output=True, text=True, timeout=30)
    assert out.returncode == 0, out.stderr
    text = json.loads(out.stdout)
    # 2 s of motion, then the 60 s wait in 3 s at 20x, then motion again.
    assert _number(r"t = ([\d.]+) s of", text) == pytest.approx(simulated_s, abs=0.06)
    assert ("thermal wait" in text) == fast


def test_write_animation_speed_shortens_or_stretches_the_recording(tmp_path):
    scenario, log = _scenario(), _log(wait=(2.0, 32.0), end_s=40.0)
    fast = write_animation(log, scenario, tmp_path / "fast.html")
    slow = write_animation(log, scenario, tmp_path / "slow.html", speed=1.0)

    # The recording's length is in the readout's map: its last animation knot.
    def duration(path):
        data = re.search(r"const map = (\{.*?\});", path.read_text()).group(1)
        return json.loads(data)["animation_s"][-1]

    assert duration(slow) == pytest.approx(40.0)
    assert duration(fast) == pytest.approx(10.0 + 30.0 / scenario.params.animation.wait_speed)


@pytest.mark.slow
def test_simulate_heart_1_writes_a_report_a_reader_can_follow(tmp_path, capsys):
    from twosr_drake.cli import main

    out = tmp_path / "heart_1"
    main(["simulate", str(ROOT / "scenarios" / "heart_1.yaml"), "--out", str(out), "--animate"])
    printed = capsys.readouterr().out
    text = (out / "summary.md").read_text()
    listed = set(re.findall(r"\]\(([^)]+)\)", text))
    report_files = {
        p.name
        for p in out.iterdir()
        if p.suffix in (".png", ".svg", ".md", ".npz", ".html", ".yaml", ".mcap", ".csv")
    }
    assert report_files == listed and all(name in printed for name in listed - {"summary.md"})
    for png in out.glob("*.png"):
        assert png.with_suffix(".svg").exists(), png.name
    assert {
        "voronoi.png",
        "key_configurations.svg",
        "animation.html",
        "clearance.png",
        "diagram.svg",
        "diagram_full.svg",
    } <= listed
    log = SimulationLog.load(out / "log.npz")
    assert f"at t = {log.time[-1]:.2f} s" in text
    # The minimum clearance is that of the footprint with wheels, against the obstacles.
    scenario = load_scenario(ROOT / "scenarios" / "heart_1.yaml")
    obstacles = scenario.obstacle_polygons()
    clearance = min(
        min(
            part.distance(o)
            for o in obstacles
            for part in robot_geometry(q, scenario.params.robot).footprint_parts()
        )
        for q in log.configuration[::10]
    )
    assert _number(r"([\d.]+) mm to the obstacles", text) <= 1e3 * clearance + 0.05
