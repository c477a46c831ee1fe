"""Repeated runs in one process hold memory flat (issue: 40 runs grew by ~3 MB each)."""

from __future__ import annotations

import gc
import weakref
from pathlib import Path

import pytest

from twosr_drake.diagrams.report import write_report
from twosr_drake.diagrams.simulation import make_simulation_diagram, run_simulation
from twosr_drake.scenario import load_scenario

RUNS = 8
WARMUP_RUNS = 3
"""Runs before the baseline is taken: allocator pools and first-use caches fill there (the
RSS of open_floor's 2 s run with its report stays within 0.2 MiB from the third run on, over
12 runs)."""

GROWTH_BOUND_MB = 5.0
"""RSS growth allowed over the RUNS - WARMUP_RUNS runs after the warm-up. The leak this
guards against grew 2.6 MiB per run (13 MiB over these 5 runs, benchmarks/memory.py); the
bound leaves room for allocator noise and stays far below that."""


def _rss_mb() -> float:
    status = Path("/proc/self/status")
    if not status.exists():
        pytest.skip("needs /proc/self/status (Linux) to read the resident set size")
    line = next(ln for ln in status.read_text().splitlines() if ln.startswith("VmRSS:"))
    return int(line.split()[1]) / 1024.0


@pytest.mark.slow
def test_repeated_runs_with_reports_hold_memory_flat(tmp_path, repo_root):
    scenario = load_scenario(repo_root / "scenarios" / "open_floor.yaml")
    baseline = None
    for run in range(RUNS):
        diagram = make_simulation_diagram(scenario)
        freed = weakref.ref(diagram)
        log = run_simulation(diagram, scenario, 2.0)
        write_report(log, diagram, scenario, tmp_path)
        del diagram, log
        gc.collect()
        assert freed() is None, f"run {run + 1}: the diagram was not freed"
        if run + 1 == WARMUP_RUNS:
            baseline = _rss_mb()
    growth = _rss_mb() - baseline
    assert growth < GROWTH_BOUND_MB, f"RSS grew {growth:.1f} MiB over {RUNS - WARMUP_RUNS} runs"
