"""Simulated seconds per wall second of the shipped scenarios.

    .venv/bin/python benchmarks/simulation.py [SCENARIO.yaml ...] [--repeats N]

Prints, per scenario: simulated time, median wall time over the repeats and the real-time
factor (simulated seconds per wall second).
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

from twosr_drake.diagrams.simulation import simulate
from twosr_drake.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "scenarios", nargs="*", default=[str(ROOT / "scenarios" / "open_floor.yaml")]
    )
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(
        f"{'scenario':<16} {'ended':<18} {'sim s':>8} {'wall s (median)':>16} {'sim s / wall s':>15}"
    )
    for path in args.scenarios:
        scenario = load_scenario(path)
        walls, log = [], None
        for _ in range(args.repeats):
            log = simulate(scenario)
            walls.append(log.wall_time_s)
        wall = statistics.median(walls)
        print(
            f"{scenario.name:<16} {log.termination:<18} {log.time[-1]:8.1f} {wall:16.3f} "
            f"{log.time[-1] / wall:15.0f}"
        )


if __name__ == "__main__":
    main()
