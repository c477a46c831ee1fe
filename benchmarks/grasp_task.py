"""The whole A -> B -> C task (traverse, full-body grasp, transport): the issue's figures.

    nice -n 10 .venv/bin/python benchmarks/grasp_task.py [SCENARIO.yaml ...] [--family 12]

Default: the open-floor grasp scenarios and the four heart scenarios (the task in their
fields), then the first ``--family`` cases of the seeded test family
(twosr_drake.task_cases.TEST_SEEDS, benchmarks/grasp_family.py; 0 skips it). Prints, per
scenario: whether the task completed, the object's path-tracking error during transport (mean
and max), the object's largest displacement before the final-contact phase, its final distance
to the path end, the time of each phase, the plant steps of the contact model, and the wall
time and real-time factor of the whole run (planning excluded), and the same factor on the
process's CPU time (simulated s per CPU s: on a machine shared with other jobs the wall clock
also counts the time others hold the cores). Figures are computed from the log by
twosr_drake.diagrams.task_report.task_metrics.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from twosr_drake.diagrams.simulation import make_simulation_diagram, run_simulation
from twosr_drake.diagrams.task_report import task_metrics
from twosr_drake.run_plan import prepare_run
from twosr_drake.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ["grasp_heart", "grasp_bean", "grasp_ellipse"] + [f"heart_{i}" for i in range(1, 5)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "scenarios", nargs="*", default=[str(ROOT / "scenarios" / f"{n}.yaml") for n in DEFAULT]
    )
    parser.add_argument(
        "--family",
        type=int,
        default=12,
        help="test-family cases to run after the scenarios (0: none)",
    )
    args = parser.parse_args()
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    print(
        "| scenario | completed | track mean mm | track max mm | moved before contact mm | "
        "final to end mm | pre-grasp / contact / transport start s | end s | plan s | "
        "plant steps | wall s | RTF | CPU s | RTF (CPU) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for path in args.scenarios:
        scenario = load_scenario(path)
        clock = time.perf_counter()
        run = prepare_run(scenario)  # the grasp plan and the traverse's VMMP plan
        plan_s = time.perf_counter() - clock
        diagram = make_simulation_diagram(run)
        cpu = time.process_time()
        log = run_simulation(diagram, scenario, run.time_budget_s)
        cpu = time.process_time() - cpu
        m = task_metrics(log, scenario)
        steps = (
            diagram.GetSubsystemByName("station").GetSubsystemByName("object_contact").plant_steps
        )
        p = m.phase_start_s
        print(
            f"| {scenario.name} | {'yes' if m.completed else log.termination} | "
            f"{1e3 * m.tracking_error_mean_m:.1f} | {1e3 * m.tracking_error_max_m:.1f} | "
            f"{1e3 * m.displacement_before_contact_m:.1f} | {1e3 * m.final_error_m:.1f} | "
            f"{p['pregrasp']:.0f} / {p['final_contact']:.0f} / {p['transport']:.0f} | "
            f"{m.simulated_s:.0f} | {plan_s:.1f} | {steps} | {m.wall_s:.1f} | "
            f"{m.realtime_factor:.0f} | {cpu:.1f} | {m.simulated_s / cpu:.0f} |",
            flush=True,
        )
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    if args.family > 0:
        import grasp_family

        grasp_family.main(["--seeds", "test", "--count", str(args.family)])


if __name__ == "__main__":
    main()
