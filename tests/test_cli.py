"""The twosr command line: help, a full run, and clear errors for bad input."""

import subprocess
import sys

from twosr_drake.cli import main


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
