"""The twosr command line: help, a full run, and clear errors for bad input."""

import subprocess
import sys

import pytest

from twosr_drake.cli import GOAL_NOT_REACHED_EXIT, main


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
        [sys.executable, "-m", "twosr_drake.cli", "simulate",
         str(repo_root / "scenarios" / "open_floor.yaml"), "--out", str(tmp_path),
         "--overrides", "goal: {configuration: [0, 0, 0, 99, 0]}"],
        capture_output=True, text=True)
    assert result.returncode == 2
    assert "goal.configuration[3]" in result.stderr and "Traceback" not in result.stderr


def test_thermal_command_plots_a_cycle(tmp_path, capsys):
    assert main(["thermal", "--out", str(tmp_path), "--hold", "10"]) == 0
    out = capsys.readouterr().out
    assert "segment 1: rigid->flexible" in out and "segment 2" in out
    assert (tmp_path / "thermal_cycle.png").stat().st_size > 0


@pytest.mark.parametrize("argv, fragments", [
    (["--start-temperature", "200"], ["--start-temperature", "must lie in", "200"]),
    (["--start-temperature", "nan"], ["--start-temperature", "must lie in"]),
    (["--hold", "-5"], ["--hold", ">= 0"]),
])
def test_thermal_command_rejects_a_start_or_hold_it_cannot_run(tmp_path, capsys, argv, fragments):
    assert main(["thermal", "--out", str(tmp_path)] + argv) == 2
    err = capsys.readouterr().err
    assert all(f in err for f in fragments), err
    assert not (tmp_path / "thermal_cycle.png").exists()


def test_plan_command_writes_the_planner_figures(tmp_path, repo_root, capsys):
    assert main(["plan", str(repo_root / "scenarios" / "heart_1.yaml"), "--out", str(tmp_path)]) == 0
    assert "key configurations" in capsys.readouterr().out
    assert len(list(tmp_path.glob("*.png"))) >= 3


def test_plan_without_passage_names_the_stage(tmp_path, repo_root, capsys):
    assert main(["plan", str(repo_root / "scenarios" / "no_passage.yaml"), "--out", str(tmp_path)]) == 3
    err = capsys.readouterr().err
    assert "planning failed" in err and "paths" in err


def test_simulate_a_cluttered_scenario_plans_and_lists_the_planner_figures(tmp_path, repo_root, capsys):
    out = tmp_path / "heart"
    assert main(["simulate", str(repo_root / "scenarios" / "heart_4.yaml"), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "goal_reached" in printed
    for name in ("voronoi.png", "paths.png", "key_configurations.png", "overview.png"):
        assert (out / name).stat().st_size > 0 and name in printed


def test_simulate_exits_non_zero_when_the_goal_is_not_reached(tmp_path, repo_root, capsys):
    assert main(["simulate", str(repo_root / "scenarios" / "open_floor.yaml"), "--duration", "2",
                 "--out", str(tmp_path)]) == GOAL_NOT_REACHED_EXIT
    assert "not reached" in capsys.readouterr().err


def test_plan_failure_writes_the_figures_of_the_stages_that_ran(tmp_path, repo_root, capsys):
    assert main(["plan", str(repo_root / "scenarios" / "no_passage.yaml"), "--out", str(tmp_path)]) == 3
    err = capsys.readouterr().err
    assert "stuck at" in err and str(tmp_path / "voronoi.png") in err
    assert (tmp_path / "voronoi.png").stat().st_size > 0
