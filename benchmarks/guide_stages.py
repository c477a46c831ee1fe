"""VMMP's guide stages (1-7) on 1000-box arenas, and the key configuration counts Q*.

    .venv/bin/python benchmarks/guide_stages.py big [--seeds test|tuning] [--count 5]
    .venv/bin/python benchmarks/guide_stages.py keys [--seeds test|tuning] [--count 40]

``big``: plan_vmmp on fields.box_arena(1000, seed) for the first --count seeds: whole-plan
wall and CPU time (time.process_time of this process), the guide stages' and the execution
search's wall times, and the outcome. Each plan runs in a fresh subprocess capped at
--limit-s of wall time and 4 GiB, so one runaway case cannot hold the machine.

``keys``: the number of key configurations Q* (stage 7, the straight start included) from
the guide stages alone (pipeline.plan_guide: no execution search) on the shipped
scenarios/heart_1..4 (to the approach configuration when one is a grasp task, as
``twosr plan`` does) and on fields of the real kind (fields.real_field, both start headings),
with the share of cases with 4-6 keys (the paper reports 4-5, Fig. 6).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import resource
import statistics
import time
from pathlib import Path

import numpy as np

from twosr_drake.diagrams.grasp_rollout import rollout_grasp_bend
from twosr_drake.planning import PlanningError, fields, pipeline
from twosr_drake.scenario import load_scenario
from twosr_drake.scenario_view import view_of
from twosr_drake.task import traverse_scenario

ROOT = Path(__file__).resolve().parents[1]
GUIDE_STAGES = tuple(stage for stage in pipeline.STAGES if stage != "execution")
"""The guide's stages: every stage of the pipeline before the mode-graph execution."""


def _plan_big(seed: int, queue) -> None:
    resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))
    scenario = fields.box_arena(1000, seed)
    wall, cpu = time.perf_counter(), time.process_time()
    try:
        plan = pipeline.plan_vmmp(scenario)
        timings, outcome = plan.timings_s, f"planned, {len(plan.waypoints)} waypoints"
    except PlanningError as error:
        timings, outcome = error.partial.get("timings_s", {}), f"PlanningError {error}"[:160]
    queue.put(
        {
            "case": scenario.name,
            "wall_s": time.perf_counter() - wall,
            "cpu_s": time.process_time() - cpu,
            "timings_s": timings,
            "outcome": outcome,
        }
    )


def big(seeds, limit_s: float) -> None:
    print(
        f"{'case':<18} {'wall s':>7} {'CPU s':>6} {'guide s':>7} {'search s':>8}  stages (s)  outcome"
    )
    for seed in seeds:
        queue = mp.get_context("spawn").Queue()
        worker = mp.get_context("spawn").Process(target=_plan_big, args=(seed, queue))
        used = resource.getrusage(resource.RUSAGE_CHILDREN)
        worker.start()
        worker.join(limit_s)
        if worker.is_alive():
            worker.kill()
            worker.join()
            now = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu = now.ru_utime + now.ru_stime - used.ru_utime - used.ru_stime
            print(
                f"random_1000_{seed:<6} more than {limit_s:.0f} s wall (stopped after "
                f"{cpu:.1f} s CPU, start-up included)",
                flush=True,
            )
            continue
        row = queue.get() if not queue.empty() else None
        if row is None:
            print(f"random_1000_{seed:<6} no result (exit {worker.exitcode})")
            continue
        t = row["timings_s"]
        guide = sum(t.get(s, 0.0) for s in GUIDE_STAGES)
        stages = " ".join(f"{s[:4]} {t[s]:.2f}" for s in GUIDE_STAGES if s in t)
        print(
            f"{row['case']:<18} {row['wall_s']:7.2f} {row['cpu_s']:6.2f} {guide:7.2f} "
            f"{t.get('execution', float('nan')):8.2f}  {stages}  {row['outcome']}",
            flush=True,
        )


def keys(seeds) -> None:
    counts = {}
    cases = [load_scenario(ROOT / "scenarios" / f"heart_{i}.yaml") for i in range(1, 5)]
    cases += [
        fields.real_field(seed, heading) for seed in seeds for heading in fields.START_HEADINGS_RAD
    ]
    for scenario in cases:
        try:
            # a grasp task is planned to its approach configuration (as twosr plan does)
            view = view_of(scenario)
            grasp = rollout_grasp_bend(view) if view.grasp else None
            part = pipeline.plan_guide(traverse_scenario(view, grasp))
        except PlanningError as error:
            print(f"{scenario.name:<16} PlanningError {error}"[:120])
            continue
        if part.key_configurations is None:
            print(f"{scenario.name:<16} guide failed: {part.guide_errors[-1]}"[:120])
            continue
        counts[scenario.name] = len(part.key_configurations)
        if scenario.name.startswith("heart"):
            goal = "grasp task" if scenario.goal.grasp else "pose goal"
            print(f"{scenario.name:<16} Q* {counts[scenario.name]} ({goal})")
    real = np.array([n for name, n in counts.items() if name.startswith("field")])
    if len(real):
        print(
            f"real kind: {len(real)} cases with a guide of {2 * len(seeds)}; Q* median "
            f"{statistics.median(real):.0f}, range {real.min()}-{real.max()}, "
            f"4-6 keys in {np.mean((real >= 4) & (real <= 6)) * 100:.0f} %; histogram "
            + json.dumps({int(k): int(v) for k, v in zip(*np.unique(real, return_counts=True))})
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=["big", "keys"])
    parser.add_argument("--seeds", choices=["test", "tuning"], default="test")
    parser.add_argument(
        "--count", type=int, default=None, help="first N seeds (default 5 for big, 40 for keys)"
    )
    parser.add_argument(
        "--limit-s", type=float, default=120.0, help="wall-time cap of one 1000-box plan"
    )
    args = parser.parse_args()
    pool = fields.TEST_SEEDS if args.seeds == "test" else fields.TUNING_SEEDS
    count = args.count if args.count is not None else (5 if args.what == "big" else 40)
    seeds = list(pool[:count])
    if args.what == "big":
        big(seeds, args.limit_s)
    else:
        keys(seeds)


if __name__ == "__main__":
    main()
