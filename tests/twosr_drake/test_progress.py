"""The progress bar counts towards the run's expected duration, then its budget."""

from __future__ import annotations

import io
import re

from twosr_drake.progress import SimulationProgress


def _percent(stream: io.StringIO) -> int:
    return int(re.findall(r"(\d+)%", stream.getvalue())[-1])


def test_the_bar_counts_towards_the_expected_duration_then_the_budget():
    stream = io.StringIO()
    # A plan expected to take 40 s, with a budget of twice that.
    bar = SimulationProgress(80.0, "run", expected_s=40.0, file=stream)
    bar(20.0, 80.0)
    bar._bar.refresh()
    assert bar.total_s == 40.0 and _percent(stream) == 50  # half of the expected time
    bar(60.0, 80.0)
    bar._bar.refresh()
    assert bar.total_s == 80.0 and _percent(stream) == 75  # past it: against the budget
    assert "past the expected duration" in stream.getvalue()
    bar.finish(61.0, "goal reached")
    assert "100%" in stream.getvalue().split("\r")[-1]


def test_without_an_expectation_the_budget_is_the_total():
    stream = io.StringIO()
    bar = SimulationProgress(30.0, "run", file=stream)
    bar(15.0, 30.0)
    bar._bar.refresh()
    assert bar.total_s == 30.0 and _percent(stream) == 50
    bar.finish(15.0)
