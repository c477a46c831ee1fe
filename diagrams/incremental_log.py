"""``log.csv``, the log a run on the robot writes as it goes: its writer (IncrementalLog) and
its reader (read_incremental_log), in one place below both of their users (hardware_run.py
writes and reads it, mcap_log.py's ``twosr export`` reads it).
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from twosr_drake.diagrams.simulation import SimulationLog


class IncrementalLog:
    """``log.csv``: one row per logged sample, columns ``time`` and ``<signal>[<k>]``."""

    def __init__(self, path: Path, loggers: dict):
        self.path = Path(path)
        self._loggers = loggers
        self._written = 0
        self._columns: list[tuple[str, int]] | None = None

    def append(self, root_context) -> None:
        logs = {name: sink.FindLog(root_context) for name, sink in self._loggers.items()}
        times = next(iter(logs.values())).sample_times()
        n = min(len(log.sample_times()) for log in logs.values())
        if n <= self._written:
            return
        data = {name: log.data()[:, :n] for name, log in logs.items()}
        new_file = self._columns is None
        columns = self._columns
        if columns is None:
            columns = self._columns = [
                (name, k) for name in sorted(data) for k in range(data[name].shape[0])
            ]
        with open(self.path, "a", newline="") as f:
            writer = csv.writer(f)
            if new_file:
                writer.writerow(["time"] + [f"{name}[{k}]" for name, k in columns])
            for i in range(self._written, n):
                writer.writerow(
                    [repr(float(times[i]))] + [repr(float(data[name][k, i])) for name, k in columns]
                )
            f.flush()
            os.fsync(f.fileno())
        self._written = n


def read_incremental_log(
    path: Path, *, termination: str, wall_time_s: float, scenario_name: str
) -> SimulationLog:
    """The SimulationLog of a ``log.csv`` written by IncrementalLog."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, values = rows[0], np.array(rows[1:], dtype=float).reshape(-1, len(rows[0]))
    signals: dict[str, list[int]] = {}
    for column, name in enumerate(header[1:], start=1):
        signals.setdefault(name.split("[")[0], []).append(column)
    return SimulationLog(
        time=values[:, 0],
        signals={name: values[:, cols] for name, cols in signals.items()},
        termination=termination,
        wall_time_s=wall_time_s,
        scenario_name=scenario_name,
    )
