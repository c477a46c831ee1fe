"""Where the computational bounds of twosr_drake.bounds come from: cost of the inputs that grow.

Prints, on this machine, the wall time (and peak memory where it matters) of:
- VMMP planning against the obstacle count (random box arenas of benchmarks/planning.py),
- VMMP planning of heart_1 against planning.traversable.edge_samples and
planning.voronoi.curve_step_m,
- one MPC solve against horizon_steps,
- the closed loop against the control period and the integrator's max_step_size.

Each case runs in a subprocess with a wall-time limit and an address-space limit, so a case
that explodes is reported as such instead of taking the machine down.

    .venv/bin/python benchmarks/input_bounds.py [--only planning_obstacles ...]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TIMEOUT_S = 120.0
MEMORY_LIMIT_BYTES = 4 << 30


def _obstacles(count: int) -> dict:
    import numpy as np
    from planning import random_arena  # benchmarks/planning.py

    from twosr_drake.planning import plan_vmmp
    from twosr_drake.planning.errors import PlanningError

    scenario = random_arena(count, np.random.default_rng(0))
    clock = time.perf_counter()
    try:
        plan_vmmp(scenario)
        outcome = "planned"
    except PlanningError as e:
        outcome = f"PlanningError ({e.stage})"
    return {
        "s": time.perf_counter() - clock,
        "outcome": outcome,
        "vertices": sum(len(o.vertices) for o in scenario.obstacles),
    }


def _heart_plan(field: str, value) -> dict:
    from twosr_drake.planning import plan_vmmp
    from twosr_drake.planning.errors import PlanningError
    from twosr_drake.scenario import load_scenario

    scenario = load_scenario(ROOT / "scenarios" / "heart_1.yaml")
    stage, name = field.split(".")
    setattr(getattr(scenario.params.planning, stage), name, value)
    clock = time.perf_counter()
    try:
        plan_vmmp(scenario, params=scenario.params)
        outcome = "planned"
    except PlanningError as e:
        outcome = f"PlanningError ({e.stage})"
    return {"s": time.perf_counter() - clock, "outcome": outcome}


def _mpc(horizon_steps: int) -> dict:
    import numpy as np

    from twosr_drake.control.mpc import ModeSwitchedMpc
    from twosr_drake.kinematics import StiffnessMode
    from twosr_drake.params import Params

    params = Params()
    params.control.horizon_steps = horizon_steps
    clock = time.perf_counter()
    mpc = ModeSwitchedMpc(params.robot, params.control)
    build_s = time.perf_counter() - clock
    q0, q_ref = np.zeros(5), np.array([0.2, 0.1, 0.3, 0.0, 0.0])
    clock = time.perf_counter()
    for _ in range(20):
        mpc.solve(q0, q_ref, StiffnessMode.RIGID)
    return {"build_s": build_s, "solve_ms": (time.perf_counter() - clock) / 20 * 1e3}


def _closed_loop(field: str, value, duration_s: float) -> dict:
    from twosr_drake.diagrams.simulation import simulate
    from twosr_drake.scenario import load_scenario

    scenario = load_scenario(ROOT / "scenarios" / "open_floor.yaml")
    section, name = field.split(".")
    setattr(
        scenario.params.control if section == "control" else scenario.simulator_config, name, value
    )
    if name == "control_period_s":
        scenario.params.control.horizon_dt_s = value
        scenario.params.fsm.control_period_s = value
        scenario.params.planning.source.update_period_s = value
    log = simulate(scenario, duration_s)
    return {
        "wall_s": log.wall_time_s,
        "simulated_s": float(log.time[-1]),
        "wall_per_simulated_s": log.wall_time_s / max(float(log.time[-1]), 1e-9),
    }


CASES = {
    "planning_obstacles": [("_obstacles", (n,)) for n in (50, 100, 200, 400, 800)],
    "planning_edge_samples": [
        ("_heart_plan", ("traversable.edge_samples", n)) for n in (10, 100, 1000, 5000)
    ],
    "planning_curve_step": [
        ("_heart_plan", ("voronoi.curve_step_m", s)) for s in (5e-3, 1e-3, 3e-4, 1e-4)
    ],
    "planning_spacing": [
        ("_heart_plan", (f, v))
        for f, vs in (
            ("route.rear_sample_spacing_m", (0.02, 0.005, 0.002, 0.001)),
            ("execution.check_step_m", (0.008, 0.002, 0.001)),
            ("waypoint.step_m", (0.05, 0.01, 0.002, 0.001)),
        )
        for v in vs
    ],
    "mpc_horizon": [("_mpc", (n,)) for n in (10, 30, 100, 300)],
    "closed_loop_period": [
        ("_closed_loop", ("control.control_period_s", p, 10.0)) for p in (0.1, 0.03, 0.01)
    ],
    "closed_loop_step": [
        ("_closed_loop", ("simulator_config.max_step_size", h, 10.0)) for h in (0.1, 0.01, 0.001)
    ],
}


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT_BYTES, MEMORY_LIMIT_BYTES))


def _run_case(function: str, args: tuple) -> str:
    code = (
        f"import json, resource, sys; sys.path.insert(0, {str(ROOT / 'benchmarks')!r}); "
        f"import input_bounds as b; r = b.{function}(*{args!r}); "
        "r['peak_MiB'] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024; "
        "print(json.dumps(r))"
    )
    try:
        done = subprocess.run(
            [sys.executable, "-c", code],
            capture_output=True,
            text=True,
            timeout=TIMEOUT_S,
            preexec_fn=_limit_memory,
            cwd=ROOT,
        )
    except subprocess.TimeoutExpired:
        return f"over {TIMEOUT_S:.0f} s"
    if done.returncode != 0:
        return f"exit {done.returncode}: {done.stderr.strip().splitlines()[-1:]}"
    result = json.loads(done.stdout.strip().splitlines()[-1])
    return ", ".join(
        f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in result.items()
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", choices=sorted(CASES), default=sorted(CASES))
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}")
    for group in args.only:
        for function, case_args in CASES[group]:
            print(f"{group:<22} {case_args!s:<48} {_run_case(function, case_args)}", flush=True)


if __name__ == "__main__":
    main()
