"""A progress bar over simulated time that ends at 100 % when the run ends.

A closed-loop run stops when its goal is reached, usually well before its time budget (the
budget is the plan's expected duration times a margin); a bar whose total is the budget would
stop at, say, "40 %" and estimate the remaining wall time from budget seconds the run never
simulates. This bar counts simulated seconds against the run's expected duration when there
is one (the budget otherwise, or once the run outlasts the expectation), estimates the
remaining time from the simulated seconds done per wall second over the whole run so far (a
thermal wait simulates much faster than a move: the recent rate swings), and, at ``finish``,
takes the time the run actually ended at as its total, so it closes full and says why it
ended.
"""

from __future__ import annotations

from typing import TextIO

from tqdm import tqdm


class SimulationProgress:
    """tqdm bar in simulated seconds; pass it as ``run_simulation(..., progress=bar)``.

    Args:
        budget_s: the run's simulated time budget (s).
        description: shown before the bar (the scenario name).
        expected_s: the simulated time the run is expected to take (s), the total while the
            run is within it (``RunPlan.expected_duration_s``); None: the budget.
        file: where the bar is drawn (default stderr).
    """

    def __init__(
        self,
        budget_s: float,
        description: str,
        *,
        expected_s: float | None = None,
        file: TextIO | None = None,
    ):
        self._budget_s = float(budget_s)
        total = self._budget_s if expected_s is None else min(float(expected_s), self._budget_s)
        # smoothing=0: the rate is the whole run's average, not the last few updates'.
        self._bar = tqdm(
            total=total,
            unit="sim s",
            desc=description,
            file=file,
            smoothing=0,
            bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} sim s "
            "[{elapsed}<{remaining}]{postfix}",
        )

    @property
    def total_s(self) -> float:
        """The simulated time the bar now counts towards (s)."""
        return float(self._bar.total)

    def __call__(self, t_s: float, end_s: float) -> None:
        if t_s > self._bar.total:
            # Past the expected end: the run may go on to its budget.
            self._bar.total = self._budget_s
            self._bar.set_postfix_str("past the expected duration", refresh=False)
        self._bar.update(min(t_s, self._bar.total) - self._bar.n)

    def finish(self, end_time_s: float, outcome: str = "") -> None:
        """Close the bar full at the run's end time (s), with the outcome beside it."""
        self._bar.total = float(end_time_s)
        self._bar.n = float(end_time_s)
        if outcome:
            self._bar.set_postfix_str(outcome, refresh=False)
        self._bar.refresh()
        self._bar.close()
