"""The FSM's thermal monitor on the numpy bridge model (twosr_drake.thermal_faults), on the
TUNING seeds: every frozen value 40-70 degC while heating and while flexible, and honest
robots, all with the truth's parameters off the model by up to --spread.

    .venv/bin/python benchmarks/thermal_monitor.py [--seeds 1000 1001] [--spread 0.15]

Prints per case family the worst figures: detection delay after the freeze, the alloy's
peak, the time the FSM believed a rigid alloy flexible, the liquid fraction at the fault;
sensors that stick at their own reading during the hold; and the honest robots' false alarms.
"""

import argparse
import math
import time

import numpy as np

from twosr_drake.params import Params
from twosr_drake.thermal_faults import (ALLOY_LIMIT_DEGC, TUNING_SEEDS, FrozenSensorCase, frozen_sensor_cases,
                                        perturbed_thermal, run_case, run_honest_cycle)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, nargs="+", default=[TUNING_SEEDS[0], TUNING_SEEDS[1]])
    parser.add_argument("--spread", type=float, default=0.15)
    parser.add_argument("--honest", type=int, default=40, help="honest robots per seed")
    parser.add_argument("--stuck", type=int, default=20,
                        help="sensors sticking at their own reading while flexible, per seed")
    args = parser.parse_args()
    assert all(s in TUNING_SEEDS for s in args.seeds), "tune on TUNING_SEEDS only"
    params = Params()
    start = time.perf_counter()
    for seed in args.seeds:
        results = []
        for case, truth in frozen_sensor_cases(seed, range(40, 71), spread=args.spread, params=params):
            r = run_case(case, params, truth)
            results.append((case, r))
            if not r.caught_in_time:
                print(f"  MISSED seed {seed} {case}: {r}")
        for when in ("heating", "flexible"):
            rs = [r for c, r in results if c.when == when]
            delays = [r.fault_s - r.frozen_s for r in rs]
            print(f"seed {seed} {when}: {sum(r.caught_in_time for r in rs)}/{len(rs)} caught in time; "
                  f"delay max {max(delays):.1f} s, alloy peak max {max(r.peak_degC for r in rs):.1f} degC, "
                  f"believed flexible while rigid max {max(r.believed_flexible_while_rigid_s for r in rs):.1f} s, "
                  f"liquid fraction at fault min "
                  f"{np.nanmin([r.liquid_fraction_at_fault for r in rs]):.2f}")
        rng = np.random.default_rng(seed + 200_000)
        stuck = []
        for _ in range(args.stuck):
            truth = perturbed_thermal(params.thermal, rng, args.spread)
            case = FrozenSensorCase(int(rng.integers(2)), math.nan, "flexible",
                                    float(rng.uniform(15.0, 35.0)), float(rng.uniform(0.0, 60.0)))
            stuck.append(run_case(case, params, truth))
        caught = [r for r in stuck if r.caught_in_time]
        missed = [r for r in stuck if not r.caught_in_time]
        harmful = [r for r in missed if r.peak_degC >= ALLOY_LIMIT_DEGC
                   or r.believed_flexible_while_rigid_s > 0.0]
        print(f"seed {seed} stuck at its own reading while flexible: {len(caught)}/{len(stuck)} caught "
              f"in time; of the {len(missed)} not caught {len(harmful)} harmful (alloy peaks "
              f"{sorted(round(r.peak_degC, 1) for r in missed)} degC, believed flexible while "
              f"rigid {sorted(round(r.believed_flexible_while_rigid_s, 1) for r in missed)} s)")
        rng = np.random.default_rng(seed + 500_000)
        false = 0
        for k in range(args.honest):
            truth = perturbed_thermal(params.thermal, rng, args.spread)
            verdict, reason, at = run_honest_cycle(params, truth, int(rng.integers(2)),
                                                   float(rng.uniform(15.0, 40.0)),
                                                   float(rng.uniform(60.0, 150.0)), 260.0)
            if verdict:
                false += 1
                print(f"  FALSE ALARM seed {seed} robot {k}: {verdict} at {at:.1f} s: {reason}")
        print(f"seed {seed}: honest robots {args.honest}, false alarms {false}")
    print(f"wall {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
