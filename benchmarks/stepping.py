"""Real-time factor and integrator step counts of the shipped scenarios, one run each.

    nice -n 10 .venv/bin/python benchmarks/stepping.py [SCENARIO.yaml ...] [--save DIR]

Per scenario (default every ``scenarios/*.yaml``): how the run ended, simulated seconds, wall
and CPU seconds of the simulation (planning excluded, it is timed apart), the real-time factor
on each (simulated s per wall s, per CPU s), and the simulator's counters
(``SimulationLog.step_counts``): integrator steps, how many error control shortened, steps per
simulated second, publishes and discrete updates. The last row sums every run (the whole-task
figure). ``--save DIR`` writes each run's log (``DIR/NAME.npz``, ``SimulationLog.save``) and the
table (``DIR/stepping.json``) so two commits can be compared run by run. A scenario whose
planning fails (``no_passage`` by design) is listed as unplanned and not simulated.

Run it niced, alone, and note ``uptime`` next to the figures: prefer the CPU column under load.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from twosr_drake.diagrams.simulation import simulate
from twosr_drake.planning.errors import PlanningError
from twosr_drake.run_plan import needs_plan, prepare_run
from twosr_drake.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def run(path: Path, save: Path | None) -> dict:
    """One scenario's row (and its log under ``save``)."""
    scenario = load_scenario(path)
    start = time.process_time()
    try:
        prepared = prepare_run(scenario)  # the grasp plan and the VMMP plan, when it has them
    except PlanningError as error:
        return {"scenario": scenario.name, "ended": "unplanned", "reason": str(error)}
    plan_cpu_s = time.process_time() - start if needs_plan(scenario) else 0.0
    log = simulate(prepared)
    if save is not None:
        log.save(save / f"{scenario.name}.npz")
    steps = log.step_counts
    return {
        "scenario": scenario.name,
        "ended": log.termination,
        "simulated_s": log.simulated_s,
        "wall_s": log.wall_time_s,
        "cpu_s": log.cpu_time_s,
        "rtf_wall": log.realtime_factor,
        "rtf_cpu": log.cpu_realtime_factor,
        "plan_cpu_s": plan_cpu_s,
        **steps,
        "steps_per_simulated_s": steps["integrator_steps"] / max(log.simulated_s, 1e-9),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "scenarios", nargs="*", type=Path, default=sorted((ROOT / "scenarios").glob("*.yaml"))
    )
    parser.add_argument("--save", type=Path, default=None, help="folder for the logs and table")
    args = parser.parse_args()
    if args.save is not None:
        args.save.mkdir(parents=True, exist_ok=True)
    print(f"load average at start: {os.getloadavg()[0]:.1f}")
    header = (
        f"{'scenario':<14} {'ended':<15} {'sim s':>7} {'wall s':>7} {'CPU s':>7} "
        f"{'RTF':>6} {'RTF CPU':>7} {'steps':>7} {'shrunk':>6} {'steps/s':>7} "
        f"{'publishes':>9} {'discrete':>8}"
    )
    print(header)
    rows = []
    for path in args.scenarios:
        row = run(path, args.save)
        rows.append(row)
        if row["ended"] == "unplanned":
            print(f"{row['scenario']:<14} unplanned")
            continue
        print(
            f"{row['scenario']:<14} {row['ended']:<15} {row['simulated_s']:7.1f} "
            f"{row['wall_s']:7.2f} {row['cpu_s']:7.2f} {row['rtf_wall']:6.1f} "
            f"{row['rtf_cpu']:7.1f} {row['integrator_steps']:7d} "
            f"{row['error_control_shrinkages']:6d} {row['steps_per_simulated_s']:7.1f} "
            f"{row['publishes']:9d} {row['discrete_updates']:8d}",
            flush=True,
        )
    ran = [r for r in rows if r["ended"] != "unplanned"]
    sim, wall, cpu = (sum(r[k] for r in ran) for k in ("simulated_s", "wall_s", "cpu_s"))
    print(
        f"{'all':<14} {'':<15} {sim:7.1f} {wall:7.2f} {cpu:7.2f} {sim / wall:6.1f} "
        f"{sim / cpu:7.1f} {sum(r['integrator_steps'] for r in ran):7d}"
    )
    print(f"load average at end: {os.getloadavg()[0]:.1f}")
    if args.save is not None:
        (args.save / "stepping.json").write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
