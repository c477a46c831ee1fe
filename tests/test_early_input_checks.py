"""Bad input is exit 2 with one ``FILE: FIELD: REASON`` line before any run starts: sweep
sizes, generator options, a sweep's base, overrides and dotted names, grasp parameters, the
output folder, a NUL byte, an object off the floor (issue 19, item 6)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from scenario_fuzz import ERROR_LINE

from twosr_drake.bounds import MAX_APPROACH_BACKOFFS, MAX_SWEEP_RUNS
from twosr_drake.cli import EXIT_BAD_INPUT, main
from twosr_drake.diagrams.sweep import RESULTS_FILE, load_sweep, run_sweep
from twosr_drake.errors import ConfigError
from twosr_drake.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def one_error_line(capsys) -> tuple[str, str, str]:
    """The single stderr line of a bad-input exit, as (source, field, reason)."""
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and ERROR_LINE.match(lines[0]), lines
    source, field, reason = lines[0][len("twosr: error: ") :].split(": ", 2)
    return source, field, reason


DRAW = "random:\n  draws:\n    initial_configuration[2]: {uniform: [-0.1, 0.1]}\n"
GRID = ", ".join(["0"] * 1000)


@pytest.mark.parametrize(
    "text, field, fragment",
    [
        (
            "base: open_floor\nrandom:\n  samples: 100000000\n  draws:\n"
            "    initial_configuration[2]: {uniform: [0, 1]}\n",
            "random.samples",
            f"[1, {MAX_SWEEP_RUNS}]",
        ),
        (
            f"base: open_floor\nvary: {{random_seed: [{GRID}], duration_s: [{GRID}], name: [{GRID}]}}\n",
            "vary",
            "1e+09 runs (1000 x 1000 x 1000",
        ),
        (
            "base: open_floor\nvary: {random_seed: [0, 1]}\nrandom:\n  samples: 6000\n  draws:\n"
            "    initial_configuration[2]: {uniform: [0, 1]}\n",
            "random.samples",
            "1.2e+04 runs",
        ),
        (
            "base: open_floor\nfield: {generator: box_arena, seeds: [0], options: {count: 100000}}\n",
            "field.options.count",
            "got 100000",
        ),
        (
            "base: open_floor\nfield: {generator: box_arena, seeds: [0], options: {count: -5}}\n",
            "field.options.count",
            "got -5",
        ),
        (
            "base: open_floor\nfield: {generator: box_arena, seeds: [0]}\nvary: {field.options.count: [50, 2.5]}\n",
            "vary.field.options.count[1]",
            "integer",
        ),
        (
            "base: open_floor\nfield: {generator: box_arena, seeds: [0]}\n",
            "field.options",
            "needs the option count",
        ),
        (
            "base: open_floor\nfield: {generator: real_field, seeds: [0], options: {speed: 1}}\n",
            "field.options.speed",
            "takes the options ['start_heading_rad']",
        ),
        (
            "base: open_floor\nfield: {generator: real_field, seeds: [0, true]}\n",
            "field.seeds[1]",
            "integer",
        ),
        (
            "base: open_floor\nrandom:\n  seed: true\n" + DRAW[len("random:\n") :],
            "random.seed",
            "got True",
        ),
        (
            "base: open_floor\nvary: {goal.configuraton: [[0.1, 0, 0, 0, 0]]}\n",
            "vary.goal.configuraton",
            "no field 'configuraton'",
        ),
        (
            "base: open_floor\n"
            + DRAW.replace("initial_configuration[2]", "params.control.horizon_step"),
            "random.draws.params.control.horizon_step",
            "no field 'horizon_step'",
        ),
        (
            "base: open_floor\noverrides: 'duration_s: -4'\nvary: {random_seed: [0, 1]}\n",
            "overrides",
            "duration_s: must be in (0, 3600]",
        ),
        (
            "base: open_floor\noverrides: 'duraton_s: 4'\n",
            "overrides",
            "unknown keys ['duraton_s']",
        ),
        (
            "base: broken.yaml\nvary: {random_seed: [0, 1]}\n",
            "base",
            "needs at least 3 [x, y] vertices",
        ),
        ("base: open_floor\nvary: {duration_s: [-1, 5]}\n", "vary.duration_s", "run 0 of 2"),
        ("base: open_floor\nscenario_name: [1]\n", "scenario_name", "must be the name"),
        ('base: "a\\0b"\n', "base", "needs the path"),
        ("base: " + "x" * 300 + "\n", "base", "File name too long"),
    ],
)
def test_a_bad_sweep_is_one_line_before_any_run(tmp_path, capsys, text, field, fragment):
    (tmp_path / "broken.yaml").write_text(
        "obstacles: [{vertices: [[0, 0], [1, 1]]}]\ngoal: {configuration: [0.1, 0, 0, 0, 0]}\n"
    )
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(text)
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--workers", "0", "--out", str(out)]) == EXIT_BAD_INPUT
    source, got_field, reason = one_error_line(capsys)
    assert source == str(sweep) and got_field == field and fragment in reason, (got_field, reason)
    assert not (out / RESULTS_FILE).exists()


def test_a_bad_first_run_stops_run_sweep_before_any_row(tmp_path):
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text("base: open_floor\nvary: {params.control.horizon_steps: [0, 10]}\n")
    rows = []
    with pytest.raises(ConfigError, match=r"vary\.params\.control\.horizon_steps: .*run 0 of 2"):
        run_sweep(sweep, tmp_path / "out", workers=0, progress=False, on_row=rows.append)
    assert rows == [] and not (tmp_path / "out" / RESULTS_FILE).exists()
    # A value only a later run gets still fails that run's row, not the sweep.
    sweep.write_text(
        "base: open_floor\noverrides: 'duration_s: 1'\n"
        "vary: {params.control.horizon_steps: [10, 0]}\n"
    )
    result = run_sweep(sweep, tmp_path / "out", workers=0, progress=False, on_row=rows.append)
    assert result.failed == 1 and "horizon_steps" in rows[1]["exception"]


def test_a_draw_of_a_generator_option_is_bounded_at_both_ends(tmp_path):
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(
        "base: open_floor\nfield: {generator: box_arena, seeds: [0]}\nrandom:\n  draws:\n"
        "    field.options.count: {integers: [20, 100000]}\n"
    )
    with pytest.raises(ConfigError, match=r"random\.draws\.field\.options\.count\.integers\[1\]"):
        load_sweep(sweep)
    sweep.write_text(sweep.read_text().replace("{integers: [20, 100000]}", "{normal: [40, 5]}"))
    with pytest.raises(ConfigError, match="bounded draw"):
        load_sweep(sweep)
    sweep.write_text(sweep.read_text().replace("{normal: [40, 5]}", "{integers: [20, 41]}"))
    assert load_sweep(sweep).draws


def test_a_tiny_approach_backoff_step_is_refused_at_load(tmp_path):
    # 1e-12 m passed validation and then allocated 29 GiB of poses; a step that makes more
    # than MAX_APPROACH_BACKOFFS offsets over the range it steps is refused too.
    for grasp, fragment in (
        ("approach_backoff_step_m: 1.0e-12", "must be in [0.001, 1]"),
        (
            "approach_backoff_step_m: 0.001, approach_max_offset_m: 0.9",
            f"in 848 offsets; at most {MAX_APPROACH_BACKOFFS}",
        ),
    ):
        with pytest.raises(ConfigError, match=re.escape(fragment)) as error:
            load_scenario("grasp_heart", overrides=f"params: {{grasp: {{{grasp}}}}}")
        assert error.value.field == "params.grasp.approach_backoff_step_m"
    assert load_scenario(
        "grasp_heart", overrides="params: {grasp: {approach_backoff_step_m: 0.002}}"
    )


@pytest.mark.parametrize(
    "out, fragment",
    [
        ("", "is empty"),
        ("x" * 300, "File name too long"),
    ],
)
def test_an_unusable_out_is_one_line(tmp_path, monkeypatch, capsys, out, fragment):
    monkeypatch.chdir(tmp_path)
    assert main(["plan", "heart_1", "--out", out]) == EXIT_BAD_INPUT
    option, folder, reason = one_error_line(capsys)  # like every --out error: --out: FOLDER: REASON
    assert option == "--out" and folder in ("''", out) and fragment in reason
    assert list(tmp_path.iterdir()) == [], "nothing written, no lock file left"


def test_a_nul_byte_in_a_scenario_is_one_line(tmp_path, capsys):
    path = tmp_path / "nul.yaml"
    path.write_text("name: a\0b\ngoal: {configuration: [0.1, 0, 0, 0, 0]}\n")
    assert main(["plan", str(path), "--out", str(tmp_path / "out")]) == EXIT_BAD_INPUT
    source, _, reason = one_error_line(capsys)
    assert source == str(path) and "#x0000" in reason
    assert main(["plan", "a\0b.yaml", "--out", str(tmp_path / "out")]) == EXIT_BAD_INPUT
    one_error_line(capsys)


def test_an_object_off_the_floor_is_bad_input_not_a_planning_failure(tmp_path, capsys):
    overrides = (
        "manipulandum: {pose: [3.0, 3.0, 0.0]}\n"
        "transport: {control_points: [[3.0, 3.0], [2.9, 3.0], [2.8, 3.0], [2.7, 3.0]]}"
    )
    assert (
        main(["plan", "grasp_heart", "--overrides", overrides, "--out", str(tmp_path)])
        == EXIT_BAD_INPUT
    )
    _, field, reason = one_error_line(capsys)
    assert field == "manipulandum.pose" and "not inside the workspace" in reason
