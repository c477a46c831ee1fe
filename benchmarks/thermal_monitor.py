"""The FSM's thermal monitor against a frozen thermistor, on TUNING seeds (the tests judge
TEST seeds): every frozen value 40-75 degC in 0.1 degC steps, and the reading stuck at its
own value, while MELTING, FLEXIBLE and SOLIDIFYING, on robots whose every thermal parameter
is off the model by up to --spread, in air at 15-30 degC (twosr_drake.thermal_faults); honest
robots of the same family held flexible up to 600 s; and a seeded subset of both through the
Drake diagram (StiffnessFSM + ThermalBridge, twosr_drake.diagrams.thermal_fault_case).

    .venv/bin/python benchmarks/thermal_monitor.py [--seeds 1000 1001] [--robots 4]
        [--spread 0.15] [--honest 40] [--drake 6] [--verify]

``--verify`` takes TEST seeds instead (the check of numbers tuned on TUNING seeds: nothing may
be tuned on what it prints).

The numpy family shares each robot's honest run up to the freezes (``run_cases``: the same
``supervised_step`` the Drake FSM runs, branched at every freeze) instead of a vectorised
copy of the monitor. Prints per state the cases caught in time (SENSOR_IMPLAUSIBLE after the
freeze, the alloy below 75 degC, a rigid alloy held FLEXIBLE for at most one period) and the
worst figures, every miss, the honest false alarms, and the Drake subset beside its numpy run.
"""

import argparse
import dataclasses as dc
import math
import time

import numpy as np

from twosr_drake.diagrams.thermal_fault_case import run_case_in_drake, run_honest_hold_in_drake
from twosr_drake.params import Params
from twosr_drake.thermal_faults import (
    AIR_RANGE_DEGC,
    FLEXIBLE,
    HEATING,
    SOLIDIFYING,
    TEST_SEEDS,
    TUNING_SEEDS,
    corner_robots,
    frozen_sensor_robots,
    perturbed_robot,
    run_cases,
    run_honest_cycle,
)

VALUES_DEGC = [round(40.0 + 0.1 * k, 1) for k in range(351)] + [math.nan]
"""40-75 degC in 0.1 degC steps, and NaN: the reading sticks at what it shows."""

BLIND_BAND_DEGC = [round(62.0 + 0.1 * k, 1) for k in range(11)]
"""The former blind band (62.2-62.9 degC, issue 17) and its edges."""


def honest_robots(seed: int, count: int, spread: float, params: Params):
    """(truth, segment, start, hold) of honest robots: air from AIR_RANGE_DEGC, start at the
    air or up to 15 K above, held flexible 5-600 s."""
    rng = np.random.default_rng(seed + 500_000)
    for _ in range(count):
        truth = perturbed_robot(params.thermal, rng, spread)
        yield (
            truth,
            int(rng.integers(2)),
            truth.ambient_degC + float(rng.uniform(0.0, 15.0)),
            float(rng.uniform(5.0, 600.0)),
        )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, nargs="+", default=[TUNING_SEEDS[0], TUNING_SEEDS[1]])
    parser.add_argument("--robots", type=int, default=4, help="robots per seed (x3 states)")
    parser.add_argument("--spread", type=float, default=0.15)
    parser.add_argument("--honest", type=int, default=40, help="honest robots per seed")
    parser.add_argument(
        "--drake",
        type=int,
        default=6,
        help="robots per seed whose blind-band and stuck cases also run in Drake",
    )
    parser.add_argument(
        "--no-corners",
        action="store_true",
        help="skip the 128 corner-robot holds (thermal_envelope.py runs them)",
    )
    parser.add_argument(
        "--verify", action="store_true", help="run TEST seeds (verification of the tuned numbers)"
    )
    args = parser.parse_args()
    allowed = TEST_SEEDS if args.verify else TUNING_SEEDS
    assert all(s in allowed for s in args.seeds), (
        "--verify takes TEST_SEEDS"
        if args.verify
        else "tune on TUNING_SEEDS only (--verify: TEST_SEEDS)"
    )
    params = Params()
    melt_limit = params.fsm.melt_max_heating_s
    start = time.process_time()
    false = 0
    corners = [] if args.no_corners else corner_robots(params)
    for k, truth in enumerate(corners):
        for segment in (0, 1):
            verdict, reason, at = run_honest_cycle(
                params, truth, segment, truth.ambient_degC, melt_limit + 600.0, melt_limit + 800.0
            )
            if verdict:
                false += 1
                print(
                    f"  FALSE ALARM corner {k} segment {segment + 1}: {verdict} at {at:.1f} s: {reason}"
                )
    print(
        f"corner robots {len(corners)} x 2 segments, melt + 600 s hold + solidify: false alarms "
        f"{false}, {time.process_time() - start:.1f} s CPU"
    )
    for seed in args.seeds:
        start = time.process_time()
        by_state = {HEATING: [], FLEXIBLE: [], SOLIDIFYING: []}
        by_robot = []  # per (robot, state): its cases and results
        robots = frozen_sensor_robots(seed, args.robots, spread=args.spread, params=params)
        for template, truth in robots:
            cases = [dc.replace(template, value_degC=v) for v in VALUES_DEGC]
            results = run_cases(cases, params, truth)
            by_robot.append((truth, list(zip(cases, results))))
            for case, r in zip(cases, results):
                by_state[case.when].append((case, truth, r))
                if not r.caught_in_time:
                    print(f"  MISSED seed {seed} air {truth.ambient_degC:.1f} {case}: {r}")
        cpu = time.process_time() - start
        for when, rows in by_state.items():
            rs = [r for _, _, r in rows]
            delays = [r.fault_s - r.frozen_s for r in rs if r.fault_s < math.inf]
            flexible = [r.liquid_fraction_at_fault for c, _, r in rows if c.when == FLEXIBLE]
            print(
                f"seed {seed} {when}: {sum(r.caught_in_time for r in rs)}/{len(rs)} caught in time; "
                f"delay max {max(delays):.1f} s, alloy peak max {max(r.peak_degC for r in rs):.1f} degC, "
                f"rigid held FLEXIBLE max {max(r.believed_flexible_while_rigid_s for r in rs):.1f} s"
                + (f", liquid fraction at fault min {np.nanmin(flexible):.2f}" if flexible else "")
            )
        print(
            f"seed {seed}: numpy family {sum(len(v) for v in by_state.values())} cases, "
            f"{cpu:.1f} s CPU"
        )
        start = time.process_time()
        false = 0
        for k, (truth, segment, t0, hold) in enumerate(
            honest_robots(seed, args.honest, args.spread, params)
        ):
            melt_s = melt_limit + params.fsm.melt_timeout_s  # the melt ends long before
            verdict, reason, at = run_honest_cycle(
                params, truth, segment, t0, melt_s + hold, melt_s + hold + 200.0
            )
            if verdict:
                false += 1
                print(
                    f"  FALSE ALARM seed {seed} robot {k} air {truth.ambient_degC:.1f}: {verdict} at "
                    f"{at:.1f} s: {reason}"
                )
        print(
            f"seed {seed}: honest robots {args.honest} (air {AIR_RANGE_DEGC[0]:.0f}-"
            f"{AIR_RANGE_DEGC[1]:.0f} degC, holds 5-600 s), false alarms {false}, "
            f"{time.process_time() - start:.1f} s CPU"
        )
        start = time.process_time()
        agree = caught = total = 0
        for truth, rows in by_robot[: 3 * args.drake]:
            for case, r in rows:
                if not (case.value_degC in BLIND_BAND_DEGC or math.isnan(case.value_degC)):
                    continue
                if math.isinf(r.frozen_s):
                    continue
                d = run_case_in_drake(case, params, truth, r)
                total += 1
                caught += d.caught_in_time
                agree += d.caught_in_time == r.caught_in_time
                if not d.caught_in_time:
                    print(f"  DRAKE MISSED seed {seed} {case}: {d}")
        honest_false = 0
        drake_honest = list(honest_robots(seed, args.honest, args.spread, params))[: args.drake]
        for truth, segment, t0, hold in drake_honest:
            verdict, at = run_honest_hold_in_drake(params, truth, segment, t0, hold)
            if verdict:
                honest_false += 1
                print(
                    f"  DRAKE FALSE ALARM seed {seed} air {truth.ambient_degC:.1f}: {verdict} at {at:.1f} s"
                )
        print(
            f"seed {seed}: Drake blind band 62.0-63.0 + stuck: {caught}/{total} caught in time "
            f"({agree} agree with numpy); Drake honest holds {len(drake_honest)}, false alarms "
            f"{honest_false}; {time.process_time() - start:.1f} s CPU"
        )


if __name__ == "__main__":
    main()
