"""The twosr command line: help, a full run, clear errors for bad input, exit statuses,
packaging (shipped scenarios, --version, python -m), logging and the output folder."""

import contextlib
import io
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from twosr_drake import __version__
from twosr_drake.cli import EXIT_BAD_INPUT, EXIT_OK, GOAL_NOT_REACHED_EXIT, main
from twosr_drake.run_folder import RunFolder
from twosr_drake.scenario import load_scenario, scenario_path
from twosr_drake.yaml_io import to_plain

EXIT_TIME_BUDGET = GOAL_NOT_REACHED_EXIT
ROOT = Path(__file__).resolve().parents[1]


def _main_captured(argv: list[str]) -> tuple[int, str, str]:
    """``main(argv)``: its exit status and what it printed to stdout and stderr (the CLI's
    console handler looks the streams up at each message, so redirecting them captures it)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(argv)
    return status, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def no_passage_plan(tmp_path_factory):
    """(folder, exit status, stdout, stderr) of ``twosr plan no_passage.yaml --out folder``, a
    plan that fails at its last stage: run once for the tests that read its messages and its
    figures (planning it takes ~10 s)."""
    out = tmp_path_factory.mktemp("no_passage")
    return (
        out,
        *_main_captured(["plan", str(ROOT / "scenarios" / "no_passage.yaml"), "--out", str(out)]),
    )


@pytest.fixture(scope="module")
def time_budget_run(tmp_path_factory):
    """(folder, exit status, stdout, stderr) of ``twosr simulate open_floor --duration 2``, a run
    that ends on its time budget before the goal (open_floor needs ~180 s, benchmarks/README.md):
    run once for the tests of its exit status and what it says."""
    out = tmp_path_factory.mktemp("time_budget")
    return (out, *_main_captured(["simulate", "open_floor", "--duration", "2", "--out", str(out)]))


def test_help_documents_every_command(capsys):
    try:
        main(["--help"])
    except SystemExit as e:
        assert e.code == 0
    out = capsys.readouterr().out
    assert "simulate" in out


def test_simulate_writes_a_report(tmp_path, repo_root):
    out = tmp_path / "report"
    rc = main(["simulate", str(repo_root / "scenarios" / "open_floor.yaml"), "--out", str(out)])
    assert rc == 0
    assert (out / "log.npz").exists() and (out / "configuration.png").exists()


def test_bad_override_is_a_clear_error_not_a_traceback(tmp_path, repo_root):
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "twosr_drake.cli",
            "simulate",
            str(repo_root / "scenarios" / "open_floor.yaml"),
            "--out",
            str(tmp_path),
            "--overrides",
            "goal: {configuration: [0, 0, 0, 99, 0]}",
        ],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2
    assert "goal.configuration[3]" in result.stderr and "Traceback" not in result.stderr


def test_thermal_command_plots_a_cycle(tmp_path, capsys):
    assert main(["thermal", "--out", str(tmp_path), "--hold", "10"]) == 0
    out = capsys.readouterr().out
    assert "segment 1: rigid->flexible" in out and "segment 2" in out
    assert (tmp_path / "thermal_cycle.png").stat().st_size > 0


@pytest.mark.parametrize(
    "argv, fragments",
    [
        (["--start-temperature", "200"], ["--start-temperature", "must lie in", "200"]),
        (["--start-temperature", "nan"], ["--start-temperature", "must lie in"]),
        (["--hold", "-5"], ["--hold", "must be in [0, 3600] s"]),
    ],
)
def test_thermal_command_rejects_a_start_or_hold_it_cannot_run(tmp_path, capsys, argv, fragments):
    assert main(["thermal", "--out", str(tmp_path)] + argv) == 2
    err = capsys.readouterr().err
    assert all(f in err for f in fragments), err
    assert not (tmp_path / "thermal_cycle.png").exists()


def test_plan_command_writes_the_planner_figures(tmp_path, repo_root, capsys):
    assert (
        main(["plan", str(repo_root / "scenarios" / "heart_1.yaml"), "--out", str(tmp_path)]) == 0
    )
    assert "key configurations" in capsys.readouterr().out
    assert len(list(tmp_path.glob("*.png"))) >= 3


def test_plan_without_passage_names_the_stage(no_passage_plan):
    _, status, _, err = no_passage_plan
    assert status == 3
    assert "planning failed" in err and "paths" in err


def test_simulate_a_cluttered_scenario_plans_and_lists_the_planner_figures(
    tmp_path, repo_root, capsys
):
    out = tmp_path / "heart"
    # pocket_1: its guide runs through every stage (pocket_4's goal pocket is entered only
    # through gaps narrower than tau, so its guide stops at stage 3 and draws no paths)
    assert (
        main(["simulate", str(repo_root / "scenarios" / "pocket_1.yaml"), "--out", str(out)]) == 0
    )
    printed = capsys.readouterr().out
    assert "goal_reached" in printed
    for name in ("voronoi.png", "paths.png", "key_configurations.png", "overview.png"):
        assert (out / name).stat().st_size > 0 and name in printed


def test_simulate_exits_non_zero_when_the_goal_is_not_reached(time_budget_run):
    _, status, _, err = time_budget_run
    assert status == GOAL_NOT_REACHED_EXIT
    assert "not reached" in err


@pytest.mark.slow
def test_plan_failure_writes_the_figures_of_the_stages_that_ran(no_passage_plan):
    out, status, _, err = no_passage_plan
    assert status == 3
    assert "stuck at" in err and str(out / "voronoi.png") in err
    assert (out / "voronoi.png").stat().st_size > 0
    # The verdict first, on a line a terminal shows whole; the details on the lines after it.
    first, *details = err.strip().splitlines()
    assert (
        first
        == "twosr: planning failed: execution: no rigid-move/reshape sequence reaches the goal"
    )
    assert len(details) >= 3 and all(line.startswith("  ") for line in details)
    assert any(line.strip().startswith("stuck at") for line in details)


# --- exit statuses, packaging, logging and the output folder --------------------------------


def _run(args, cwd=None, **kwargs):
    return subprocess.run(
        [sys.executable, "-m", "twosr_drake", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        **kwargs,
    )


@pytest.mark.parametrize(
    "argv, field",
    [
        (["simulate", "open_floor", "--duration", "-5"], "--duration"),
        (["simulate", "open_floor", "--duration", "nan"], "--duration"),
        (["simulate", "heart_1", "--controller", "schedule"], "--controller"),
        (
            [
                "simulate",
                "open_floor",
                "--overrides",
                "goal: {configuration: [3.0, 0.0, 0.0, 0.0, 0.0]}",
            ],
            "goal.configuration",
        ),
        (["plan", "no_such_scenario"], "<file>"),
    ],
)
def test_bad_input_exits_2_with_one_file_field_reason_line(tmp_path, capsys, argv, field):
    assert main(argv + ["--out", str(tmp_path / "out")]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("twosr: error: ")
    source, got_field, reason = err[0][len("twosr: error: ") :].split(": ", 2)
    assert got_field == field and source and reason, err


def test_a_run_that_ends_on_its_time_budget_exits_4(time_budget_run):
    # open_floor needs ~180 s to reach its goal (benchmarks/README.md); 2 s cannot.
    out, status, printed, _ = time_budget_run
    assert status == EXIT_TIME_BUDGET
    assert "time_budget" in printed
    assert yaml.safe_load((out / "run.yaml").read_text())["exit_status"] == EXIT_TIME_BUDGET


def test_help_documents_the_exit_statuses(capsys):
    for argv in (["--help"], ["simulate", "--help"], ["plan", "--help"]):
        with pytest.raises(SystemExit):
            main(argv)
        out = " ".join(capsys.readouterr().out.split())
        for status, meaning in (
            (0, "goal or task reached"),
            (2, "bad input"),
            (3, "planning failed"),
            (4, "time budget ran out"),
        ):
            assert f"{status} {meaning}" in out, (argv, out)


def test_version_and_module_entry_point(tmp_path):
    result = _run(["--version"], cwd=tmp_path)
    assert result.returncode == 0 and result.stdout.split()[:2] == ["twosr", __version__]
    assert "simulate" in _run(["--help"], cwd=tmp_path).stdout


def test_a_shipped_scenario_by_name_from_another_folder(tmp_path):
    result = _run(["plan", "heart_2", "--out", "figures"], cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "figures" / "voronoi.png").stat().st_size > 0
    saved = load_scenario(tmp_path / "figures" / "scenario.yaml")
    assert saved.name == "heart_2" and len(saved.obstacles) == 6


@pytest.mark.slow
def test_quiet_prints_nothing_and_verbose_shows_drake_info(tmp_path, repo_root):
    quiet = _run(["-q", "plan", "heart_1", "--out", str(tmp_path / "q")])
    assert quiet.returncode == 0 and quiet.stdout == "" and quiet.stderr == ""
    normal = _run(
        ["simulate", "open_floor", "--duration", "1", "--animate", "--out", str(tmp_path / "n")]
    )
    assert (
        normal.returncode == EXIT_TIME_BUDGET
        and "Meshcat listening" not in normal.stderr + normal.stdout
    )
    verbose = _run(
        [
            "-v",
            "simulate",
            "open_floor",
            "--duration",
            "1",
            "--animate",
            "--out",
            str(tmp_path / "v"),
        ]
    )
    assert "Meshcat listening" in verbose.stderr + verbose.stdout


@pytest.mark.slow
def test_simulation_needs_no_pyserial(tmp_path):
    # pyserial is the [hardware] extra: block it and simulate.
    code = (
        "import sys; sys.modules['serial'] = None; from twosr_drake.cli import main; "
        f"sys.exit(main(['simulate', 'open_floor', '--duration', '1', '--out', {str(tmp_path)!r}]))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == EXIT_TIME_BUDGET, result.stderr


def test_out_naming_a_file_or_an_uncreatable_folder_fails_before_the_run(tmp_path, capsys):
    a_file = tmp_path / "report.txt"
    a_file.write_text("mine")
    assert main(["plan", "heart_1", "--out", str(a_file)]) == EXIT_BAD_INPUT
    assert "is a file" in capsys.readouterr().err
    assert main(["plan", "heart_1", "--out", str(a_file / "sub")]) == EXIT_BAD_INPUT
    assert "cannot create" in capsys.readouterr().err
    assert a_file.read_text() == "mine"


def test_a_second_run_into_a_locked_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    with RunFolder(out, command="another twosr run"):
        assert main(["plan", "heart_1", "--out", str(out)]) == EXIT_BAD_INPUT
        assert "another twosr run is writing into this folder" in capsys.readouterr().err
    assert main(["plan", "heart_1", "--out", str(out)]) == EXIT_OK


@pytest.mark.slow
def test_each_run_writes_into_a_clean_folder(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["plan", "heart_1", "--out", str(out)]) == EXIT_OK
    first = yaml.safe_load((out / "run.yaml").read_text())
    assert {"voronoi.png", "scenario.yaml"} <= set(first["files"])
    assert first["versions"]["twosr_drake"] == __version__ and first["exit_status"] == 0
    # A rerun of another command replaces the earlier report: no plan figure stays behind.
    assert (
        main(["simulate", "open_floor", "--duration", "1", "--out", str(out)]) == EXIT_TIME_BUDGET
    )
    second = yaml.safe_load((out / "run.yaml").read_text())
    assert "voronoi.png" not in second["files"] and not (out / "voronoi.png").exists()
    present = {p.name for p in out.iterdir()} - {".twosr.lock"}
    assert present == set(second["files"]) | {"run.yaml"}
    summary = (out / "summary.md").read_text()
    assert all(f"]({name})" in summary for name in present), "summary.md lists every file"
    # A folder with someone else's files gets a fresh timestamped subfolder; theirs stay.
    (out / "notes.txt").write_text("mine")
    capsys.readouterr()
    assert main(["plan", "heart_1", "--out", str(out)]) == EXIT_OK
    (fresh,) = [p for p in out.iterdir() if p.is_dir()]
    assert fresh.name.startswith("run-") and (fresh / "voronoi.png").exists()
    assert str(fresh) in capsys.readouterr().out and (out / "notes.txt").read_text() == "mine"


def test_the_saved_scenario_is_the_resolved_one(tmp_path):
    overrides = "duration_s: 42\nparams: {control: {dkappa_min_per_m: 5.0}}"
    assert main(["plan", "heart_3", "--overrides", overrides, "--out", str(tmp_path)]) == EXIT_OK
    saved = load_scenario(tmp_path / "scenario.yaml")
    expected = load_scenario(scenario_path("heart_3"), overrides=overrides)
    assert to_plain(saved) == to_plain(expected)
    assert saved.duration_s == 42 and saved.params.control.dkappa_min_per_m == 5.0
