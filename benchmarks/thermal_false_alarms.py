"""Zero false alarms of the thermal monitor on honest noisy-twin runs (issue 17 item 2):

- numpy: the noisy twin's thermal draws (``noise.true_params`` with ``noise: {preset:
  measured}``, seeded per run), in air U(15, 30) degC, melted from rest, held flexible
  U(5, 600) s, solidified (``thermal_faults.run_honest_cycle``, both segments);
- Drake: every shipped scenario with ``noise: {preset: measured}`` and a seeded
  ``random_seed`` through ``twosr simulate``'s closed loop; any FAULT of the stiffness FSM
  (its logged ``fsm_state``, the reason from its error log) is a false alarm.

    nice -n 10 .venv/bin/python benchmarks/thermal_false_alarms.py [--seeds 1000 1001 ...]
        [--twin-runs 80] [--drake-seeds 1000] [--scenarios open_floor heart_1 ...]

``--unclipped`` draws the twin's thermal numbers as before issue 17 (the 0.1 relative spread
not clipped to ``fsm.model_error_fraction``) for the numpy part.
"""

import argparse
import copy
import dataclasses as dc
import logging
import time

import numpy as np

from twosr_drake.noise import NoiseParams, true_params
from twosr_drake.params import Params
from twosr_drake.planning.errors import PlanningError
from twosr_drake.stiffness import FsmState
from twosr_drake.thermal_faults import AIR_RANGE_DEGC, TUNING_SEEDS, run_honest_cycle

UNCLIPPED_ERROR_FRACTION = 0.5
"""model_error_fraction that leaves the twin's draws unclipped (they are floored at 4 sigma,
0.6, before)."""


def twin_runs(first_seed: int, runs: int, *, unclipped: bool) -> tuple[int, list, float, float]:
    """(runs, false alarms, widest draw off the model, CPU s) of the numpy family."""
    params, noise = Params(), NoiseParams(preset="measured")
    twin = copy.deepcopy(params)
    if unclipped:
        twin.fsm.model_error_fraction = UNCLIPPED_ERROR_FRACTION
    rng = np.random.default_rng(first_seed)
    alarms, widest, start = [], 0.0, time.process_time()
    melt_s = params.fsm.melt_timeout_s
    for seed in range(first_seed, first_seed + runs):
        truth = dc.replace(
            true_params(twin, noise, seed).thermal, ambient_degC=float(rng.uniform(*AIR_RANGE_DEGC))
        )
        hold = float(rng.uniform(5.0, 600.0))
        for k, (seg, nominal) in enumerate(zip(truth.segments, params.thermal.segments)):
            widest = max(
                widest,
                *(
                    abs(getattr(seg, f) / getattr(nominal, f) - 1.0)
                    for f in ("heat_capacity_J_per_K", "latent_heat_J", "loss_conductance_W_per_K")
                ),
            )
            verdict, reason, at = run_honest_cycle(
                params, truth, k, truth.ambient_degC, melt_s + hold, melt_s + hold + 200.0
            )
            if verdict:
                alarms.append(
                    (seed, k + 1, round(truth.ambient_degC, 1), verdict, round(at, 1), reason)
                )
    return 2 * runs, alarms, widest, time.process_time() - start


class _FsmErrors(logging.Handler):
    def __init__(self):
        super().__init__(logging.ERROR)
        self.messages = []

    def emit(self, record):
        self.messages.append(record.getMessage())


def drake_run(name: str, seed: int) -> tuple[str, str, float, float]:
    """(termination, fault or "", simulated s, CPU s) of one shipped scenario on the noisy twin."""
    from twosr_drake.diagrams.simulation import simulate
    from twosr_drake.scenario import load_scenario

    scenario = dc.replace(
        load_scenario(name), noise=NoiseParams(preset="measured"), random_seed=seed
    )
    errors = _FsmErrors()
    logger = logging.getLogger("twosr_drake.systems.stiffness_fsm")
    logger.addHandler(errors)
    start = time.process_time()
    try:
        log = simulate(scenario)
    finally:
        logger.removeHandler(errors)
    faulted = np.any(np.asarray(log.fsm_state) == float(FsmState.FAULT))
    fault = "; ".join(errors.messages) or ("FAULT" if faulted else "")
    return log.termination, fault, float(log.time[-1]), time.process_time() - start


def main() -> None:
    from twosr_drake.scenario import shipped_scenarios

    parser = argparse.ArgumentParser()
    parser.add_argument("--twin-seed", type=int, default=TUNING_SEEDS[0])
    parser.add_argument("--twin-runs", type=int, default=80, help="twin draws (x 2 segments)")
    parser.add_argument("--unclipped", action="store_true")
    parser.add_argument("--drake-seeds", type=int, nargs="*", default=[TUNING_SEEDS[0]])
    parser.add_argument("--scenarios", nargs="*", default=None, help="default: every shipped one")
    args = parser.parse_args()
    if args.twin_runs:
        runs, alarms, widest, cpu = twin_runs(
            args.twin_seed, args.twin_runs, unclipped=args.unclipped
        )
        print(
            f"numpy noisy twin ({'unclipped' if args.unclipped else 'clipped'} thermal draws, widest "
            f"{100 * widest:.0f} % off), seeds {args.twin_seed}-{args.twin_seed + args.twin_runs - 1}, "
            f"air 15-30 degC, holds 5-600 s: {runs} runs, false alarms {len(alarms)}, {cpu:.0f} s CPU",
            flush=True,
        )
        for alarm in alarms:
            print("  FALSE ALARM", alarm, flush=True)
    names = shipped_scenarios() if args.scenarios is None else args.scenarios
    total = false = 0
    for seed in args.drake_seeds:
        for name in names:
            try:
                termination, fault, simulated, cpu = drake_run(name, seed)
            except PlanningError as e:
                # no_passage ships as a scenario that cannot be planned: nothing runs.
                print(
                    f"| {name} | {seed} | not planned: {str(e).splitlines()[0]} | | | |", flush=True
                )
                continue
            total += 1
            false += bool(fault)
            print(
                f"| {name} | {seed} | {termination} | {simulated:.0f} s | {fault or 'none'} | {cpu:.0f} s |",
                flush=True,
            )
    if total:
        print(f"Drake noisy twin: {total} runs, false alarms {false}")


if __name__ == "__main__":
    main()
