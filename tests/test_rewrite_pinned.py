"""tests/rewrite_pinned.py: it runs both ways its docstring says, and writes a fixture only
when its contents change (its full run on unchanged code leaving the three fixtures as they
are is checked by hand: it plans and simulates every shipped scenario, about 90 s CPU)."""

from __future__ import annotations

import importlib
import subprocess
import sys

import numpy as np
import pytest
from pinned_plans import ROOT


@pytest.mark.parametrize("how", [["tests/rewrite_pinned.py"], ["-m", "tests.rewrite_pinned"]])
def test_the_script_imports_the_package_not_the_tests_mirror_of_it(how):
    """Run as a file, tests/ would come first on sys.path and tests/twosr_drake shadow the
    package (twosr_drake.control is then the tests' folder): the script imports run_plan,
    which imports twosr_drake.control.transport."""
    out = subprocess.run(
        [sys.executable, *how, "--help"], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert "search, model, runs" in out.stdout


def test_a_fixture_is_written_only_when_a_bit_of_it_changes(tmp_path, monkeypatch, capsys):
    monkeypatch.syspath_prepend(str(ROOT))
    rewrite = importlib.import_module("tests.rewrite_pinned")
    path = tmp_path / "f.npz"
    table = {"a/x": np.array([0.0, 1.5]), "a/t": np.array("goal_reached")}
    np.savez_compressed(path, **table)
    before = path.read_bytes()
    rewrite._write_arrays(path, dict(table))
    assert path.read_bytes() == before
    assert "unchanged" in capsys.readouterr().out
    rewrite._write_arrays(path, {**table, "a/x": np.array([-0.0, 1.5])})
    assert "wrote" in capsys.readouterr().out
    with np.load(path) as data:
        assert np.signbit(data["a/x"][0])
    rewrite._write_arrays(path, {**table, "b/x": np.array([1.0])})
    assert "changed: a, b" in capsys.readouterr().out
