"""A progress bar over simulated time that ends at 100 % when the run ends.

A closed-loop run stops when its goal is reached, usually well before its time budget; a bar
whose total is the budget would stop at, say, "26 %". This bar counts simulated seconds
against the budget while the run goes and, at ``finish``, takes the time the run actually
ended at as its total, so it closes full and says why it ended.
"""

from __future__ import annotations

from typing import TextIO

from tqdm import tqdm


class SimulationProgress:
    """tqdm bar in simulated seconds; pass it as ``run_simulation(..., progress=bar)``.

    Args:
        budget_s: the run's simulated time budget (s), the total while it runs.
        description: shown before the bar (the scenario name).
        file: where the bar is drawn (default stderr).
    """

    def __init__(self, budget_s: float, description: str, *, file: TextIO | None = None):
        self._bar = tqdm(total=float(budget_s), unit="sim s", desc=description, file=file,
                         bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} sim s "
                                    "[{elapsed}<{remaining}]{postfix}")

    def __call__(self, t_s: float, end_s: float) -> None:
        self._bar.update(min(t_s, self._bar.total) - self._bar.n)

    def finish(self, end_time_s: float, outcome: str = "") -> None:
        """Close the bar full at the run's end time (s), with the outcome beside it."""
        self._bar.total = float(end_time_s)
        self._bar.n = float(end_time_s)
        if outcome:
            self._bar.set_postfix_str(outcome, refresh=False)
        self._bar.refresh()
        self._bar.close()
