"""Memory of repeated runs in one process: resident set size after each run.

Each run builds the simulation diagram of a scenario, simulates it for --duration simulated
seconds and, unless --no-report, writes the full report (plots, diagram graph, summary)
and --animate's HTML into a temporary folder, as ``twosr simulate`` does. The figure is the
RSS growth per run over the runs after --warmup (allocator pools and import-time caches
fill during the first runs).
"""

from __future__ import annotations

import argparse
import gc
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from twosr_drake.diagrams.report import write_report
from twosr_drake.diagrams.simulation import make_simulation_diagram, run_simulation
from twosr_drake.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def rss_mb() -> float:
    """Resident set size of this process (MiB), from /proc/self/status."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS in /proc/self/status")


def run_once(scenario, duration_s: float, out: Path | None, animate: bool) -> None:
    diagram = make_simulation_diagram(scenario)
    log = run_simulation(diagram, scenario, duration_s)
    if out is not None:
        write_report(log, diagram, scenario, out)
        if animate:
            from twosr_drake.diagrams.animation import write_animation

            write_animation(log, scenario, out / "animation.html")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=str(ROOT / "scenarios" / "open_floor.yaml"))
    parser.add_argument("--runs", type=int, default=40)
    parser.add_argument("--warmup", type=int, default=5)
    parser.add_argument("--duration", type=float, default=20.0, help="simulated s per run")
    parser.add_argument("--no-report", action="store_true", help="simulate only")
    parser.add_argument("--animate", action="store_true", help="also write animation.html")
    args = parser.parse_args(argv)
    scenario = load_scenario(args.scenario)
    rss = []
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        out = None if args.no_report else Path(tmp)
        for _ in range(args.runs):
            run_once(scenario, args.duration, out, args.animate)
            gc.collect()
            rss.append(rss_mb())
    rss = np.array(rss)
    steady = rss[args.warmup :]
    per_run = np.polyfit(np.arange(len(steady)), steady, 1)[0] if len(steady) > 1 else float("nan")
    print(
        f"{args.runs} runs of {scenario.name} ({args.duration:g} simulated s"
        f"{'' if args.no_report else ', report'}{', animation' if args.animate else ''}) "
        f"in {time.perf_counter() - start:.1f} s wall"
    )
    print(
        f"RSS after run 1: {rss[0]:.1f} MiB, after run {args.warmup}: {rss[args.warmup - 1]:.1f} MiB, "
        f"after run {args.runs}: {rss[-1]:.1f} MiB"
    )
    print(
        f"growth after the warm-up: {steady[-1] - steady[0]:+.1f} MiB over {len(steady) - 1} runs, "
        f"slope {per_run:+.3f} MiB/run"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
