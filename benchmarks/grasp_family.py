"""The whole task on the seeded family of open-floor grasp cases (twosr_drake.task_cases).

    nice -n 10 .venv/bin/python benchmarks/grasp_family.py --seeds test --count 12 [--workers 2]
        [--params '{transport: {horizon_dt_s: 0.1}}']

Tuning runs on ``--seeds tuning`` (TUNING_SEEDS), reported figures on ``--seeds test``
(TEST_SEEDS). Per case: completed, tracking error mean / max during transport, displacement
before the final contact, final distance to the path end, simulated and CPU time; then the
medians, the worst case and how many cases meet the issue's figures (mean <= 5 mm, max <= 15 mm,
moved <= 5 mm before contact, within 18 mm of the end). Each case runs in its own process
(``--workers`` at a time).
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import time

import numpy as np
import yaml

MEAN_TARGET_M, MAX_TARGET_M, MOVED_TARGET_M, END_TARGET_M = 0.005, 0.015, 0.005, 0.018


def run_case(job):
    seed, overrides = job
    from twosr_drake.diagrams.simulation import simulate
    from twosr_drake.diagrams.task_report import task_metrics
    from twosr_drake.task_cases import grasp_task_case

    scenario = grasp_task_case(seed, overrides)
    cpu = time.process_time()
    try:
        log = simulate(scenario)
    except Exception as error:  # a planning failure is a result of the case, reported
        return {
            "name": scenario.name,
            "completed": False,
            "error": f"{type(error).__name__}: {error}",
        }
    cpu = time.process_time() - cpu
    m = task_metrics(log, scenario)
    return {
        "name": scenario.name,
        "completed": m.completed,
        "termination": log.termination,
        "mean": m.tracking_error_mean_m,
        "max": m.tracking_error_max_m,
        "moved": m.displacement_before_contact_m,
        "end": m.final_error_m,
        "simulated": m.simulated_s,
        "cpu": cpu,
    }


def main(argv=None) -> None:
    from twosr_drake.task_cases import TEST_SEEDS, TUNING_SEEDS

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", choices=("test", "tuning"), default="test")
    parser.add_argument("--count", type=int, default=12)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--params", default=None, help="YAML mapping of parameter overrides")
    args = parser.parse_args(argv)
    seeds = list((TEST_SEEDS if args.seeds == "test" else TUNING_SEEDS)[: args.count])
    overrides = yaml.safe_load(args.params) if args.params else None
    print(
        f"load average before: {os.getloadavg()[0]:.2f}; seeds {args.seeds} "
        f"{seeds[0]}..{seeds[-1]}; params {overrides}"
    )
    print(
        "| case | completed | track mean mm | track max mm | moved before contact mm | "
        "final to end mm | simulated s | CPU s |"
    )
    print("|---|---|---|---|---|---|---|---|")
    with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
        rows = []
        for row in pool.imap(run_case, [(s, overrides) for s in seeds]):
            rows.append(row)
            if "error" in row:
                print(f"| {row['name']} | {row['error']} | | | | | | |", flush=True)
                continue
            print(
                f"| {row['name']} | {'yes' if row['completed'] else row['termination']} | "
                f"{1e3 * row['mean']:.1f} | {1e3 * row['max']:.1f} | {1e3 * row['moved']:.1f} | "
                f"{1e3 * row['end']:.1f} | {row['simulated']:.0f} | {row['cpu']:.1f} |",
                flush=True,
            )
    done = [r for r in rows if r.get("completed")]
    if done:
        means, maxes = np.array([r["mean"] for r in done]), np.array([r["max"] for r in done])
        meets = sum(
            r["mean"] <= MEAN_TARGET_M
            and r["max"] <= MAX_TARGET_M
            and r["moved"] <= MOVED_TARGET_M
            and r["end"] <= END_TARGET_M
            for r in done
        )
        print(
            f"completed {len(done)}/{len(rows)}; tracking mean: median {1e3 * np.median(means):.1f}, "
            f"worst {1e3 * means.max():.1f} mm; max: median {1e3 * np.median(maxes):.1f}, worst "
            f"{1e3 * maxes.max():.1f} mm; all four figures met on {meets}/{len(rows)}; "
            f"simulated/CPU {sum(r['simulated'] for r in done) / sum(r['cpu'] for r in done):.0f}x"
        )
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
