"""The honest envelope the thermal monitor's four hand-set numbers are derived from, on
TUNING seeds: the worst observer residual, FLEXIBLE unheated stretch and MELTING full-duty
heating that honest robots within the model's error show (``thermal_faults.honest_envelope``:
the FSM run with those numbers out of the way), and the numbers that follow from it with
``ALLOWANCE``:

    observer_gate_K            = worst residual (1 + ALLOWANCE)        the observer corrects on every honest run
    observer_residual_bound_K  = worst residual (1 + 2 ALLOWANCE)      latched only past the gate's allowance again
    flexible_max_unheated_s    = worst unheated stretch (1 + ALLOWANCE)
    melt_max_heating_s         = worst melt heating (1 + ALLOWANCE)    (below melt_timeout_s)

each rounded up to 0.1. The robots: every corner of ``model_error_fraction`` in air at 15 and
30 degC (``thermal_faults.corner_robots``, both segments, melt + 600 s hold + solidify), the
slowest accepted robot in the coldest accepted air (``slowest_robot``: the longest melt), and
random robots of TUNING seeds (``frozen_sensor_robots``' family: every parameter U(1 +- spread),
air 15-30 degC, start at the air or up to 15 K above, holds 5-600 s). ``--test`` measures the
same on TEST seeds beside them (never used to derive: it checks the allowance).

    nice -n 10 .venv/bin/python benchmarks/thermal_envelope.py [--seeds 1000 1001] [--robots 40] [--test 0]
        [--small-robot]

``--small-robot``: the same for the small robot the calibration bench emulates
(``hardware_interface/recording.py``'s HOST_PARAMS, a quarter of the shipped heat capacity
and latent heat: it heats four times as fast, so the same 15 % error leaves four times the
residual); its derived numbers are the ones HOST_PARAMS sets.
"""

import argparse
import math
import time

import numpy as np

from twosr_drake.params import Params, load_params
from twosr_drake.thermal_faults import (
    AIR_RANGE_DEGC,
    TEST_SEEDS,
    TUNING_SEEDS,
    HonestEnvelope,
    corner_robots,
    honest_envelope,
    perturbed_robot,
    slowest_robot,
)

ALLOWANCE = 0.05
"""Relative allowance over the measured worst: what a robot between the sampled ones (an air
between 15 and 30 degC, a parameter between the corners) may add. Checked on TEST seeds
(``--test``): their worst stays within it."""

HOLD_S = 600.0
"""The longest hold issue 17 asks for."""


def random_envelope(
    seed: int, robots: int, spread: float, params: Params
) -> tuple[HonestEnvelope, list]:
    rng = np.random.default_rng(seed + 700_000)
    env, alarms = HonestEnvelope(), []
    for _ in range(robots):
        truth = perturbed_robot(params.thermal, rng, spread)
        segment = int(rng.integers(2))
        start = truth.ambient_degC + float(rng.uniform(0.0, 15.0))
        hold = float(rng.uniform(5.0, HOLD_S))
        melt = params.fsm.melt_timeout_s
        e, verdict = honest_envelope(
            params, truth, segment, start, melt + hold, melt + hold + 200.0
        )
        env = env.worst(e)
        if verdict:
            alarms.append((seed, truth.ambient_degC, verdict))
    return env, alarms


def small_robot_params() -> Params:
    """The small robot's model (recording.HOST_PARAMS)."""
    from twosr_drake.hardware_interface.recording import HOST_PARAMS

    return load_params(data=HOST_PARAMS.replace("\n  ", "\n"))


def derived(env: HonestEnvelope) -> dict:
    def up(x: float) -> float:
        return math.ceil(10.0 * x - 1e-9) / 10.0

    return {
        "observer_gate_K": up(env.residual_K * (1.0 + ALLOWANCE)),
        "observer_residual_bound_K": up(env.residual_K * (1.0 + 2.0 * ALLOWANCE)),
        "flexible_max_unheated_s": up(env.flexible_unheated_s * (1.0 + ALLOWANCE)),
        "melt_max_heating_s": up(env.melt_full_heating_s * (1.0 + ALLOWANCE)),
    }


def show(label: str, env: HonestEnvelope, cpu_s: float) -> None:
    print(
        f"| {label} | {env.runs} | {env.residual_K:.2f} K | {env.flexible_unheated_s:.1f} s | "
        f"{env.melt_full_heating_s:.1f} s | {cpu_s:.0f} s |",
        flush=True,
    )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, nargs="+", default=[TUNING_SEEDS[0], TUNING_SEEDS[1]])
    parser.add_argument("--robots", type=int, default=40, help="random robots per seed")
    parser.add_argument(
        "--spread", type=float, default=None, help="default: fsm.model_error_fraction"
    )
    parser.add_argument(
        "--test",
        type=int,
        nargs="*",
        default=[],
        help="TEST seeds measured beside (checks the allowance)",
    )
    parser.add_argument(
        "--small-robot",
        action="store_true",
        help="the calibration bench's small robot (recording.HOST_PARAMS)",
    )
    args = parser.parse_args()
    assert all(s in TUNING_SEEDS for s in args.seeds), "derive on TUNING_SEEDS only"
    assert all(s in TEST_SEEDS for s in args.test), "--test takes TEST_SEEDS"
    params = small_robot_params() if args.small_robot else Params()
    spread = params.fsm.model_error_fraction if args.spread is None else args.spread
    alarms = []
    print("| robots | runs | residual | FLEXIBLE unheated | MELTING full duty | CPU |")
    print("|---|---|---|---|---|---|")
    start = time.process_time()
    corners = HonestEnvelope()
    melt = params.fsm.melt_timeout_s
    for k, truth in enumerate(corner_robots(params)):
        for segment in (0, 1):
            e, verdict = honest_envelope(
                params, truth, segment, truth.ambient_degC, melt + HOLD_S, melt + HOLD_S + 200.0
            )
            corners = corners.worst(e)
            if verdict:
                alarms.append(("corner", k, segment, verdict))
    show(
        f"corners (64, air {AIR_RANGE_DEGC[0]:.0f} / {AIR_RANGE_DEGC[1]:.0f} degC) x 2 segments",
        corners,
        time.process_time() - start,
    )
    start = time.process_time()
    slow, slowest = slowest_robot(params).thermal, HonestEnvelope()
    for segment in (0, 1):
        e, verdict = honest_envelope(
            params, slow, segment, slow.ambient_degC, melt + 60.0, melt + 260.0
        )
        slowest = slowest.worst(e)
        if verdict:
            alarms.append(("slowest", segment, verdict))
    show(
        f"slowest accepted robot, air {slow.ambient_degC:.0f} degC, 2 segments",
        slowest,
        time.process_time() - start,
    )
    total = corners.worst(slowest)
    for seed in args.seeds:
        start = time.process_time()
        env, found = random_envelope(seed, args.robots, spread, params)
        alarms += found
        show(
            f"TUNING seed {seed}: random robots +-{100 * spread:.0f} %",
            env,
            time.process_time() - start,
        )
        total = total.worst(env)
    show("**all (derived from)**", total, 0.0)
    for seed in args.test:
        start = time.process_time()
        env, found = random_envelope(seed, args.robots, spread, params)
        alarms += found
        show(
            f"TEST seed {seed}: random robots +-{100 * spread:.0f} % (check only)",
            env,
            time.process_time() - start,
        )
    print(f"\nother alarms on these honest runs: {alarms if alarms else 'none'}\n")
    print(f"| field | derived (allowance {100 * ALLOWANCE:.0f} %) | now |\n|---|---|---|")
    for name, value in derived(total).items():
        print(f"| {name} | {value} | {getattr(params.fsm, name)} |")


if __name__ == "__main__":
    main()
