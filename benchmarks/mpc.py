"""MPC solve time per stiffness mode: OSQP (two linearizations) against the SNOPT variant.

Each run drives the kinematic model (Euler at the control period) from random starts toward
random references inside the limits, the way the closed loop calls the MPC (warm starts
included), and times every call (coefficient update + solve). It also reports how well each
variant's plan predicts the real kinematics: the median error between the predicted q_N and
the plan's inputs rolled out through J(q, s) in fine steps (every call, warm starts
included), and the closed-loop error after each 5 s episode.

    .venv/bin/python benchmarks/mpc.py [--calls 200] [--seed 0]
"""

from __future__ import annotations

import argparse

import numpy as np

from twosr_drake.control.mpc import ModeSwitchedMpc
from twosr_drake.control.supervisor import mode11_curvature_pair
from twosr_drake.geometry import wrap_angle
from twosr_drake.kinematics import StiffnessMode, applied_command, jacobian
from twosr_drake.params import Params

VARIANTS = {
    "osqp, J along the plan": dict(solver="osqp", linearization="trajectory"),
    "osqp, J(q0)": dict(solver="osqp", linearization="initial"),
    "snopt, J(q_k)": dict(solver="snopt", linearization="trajectory"),
}
EPISODE_CALLS = 50
FINE_STEPS = 20


def random_problem(rng, mode: StiffnessMode, params: Params):
    """A start and a reference the mode can reach: a pose change when rigid, else a change of
    the flexible segments' shape (in mode 11 along its reachable curve) with the pose held."""
    limit = 0.8 * params.robot.curvature_limit_per_m
    q0 = np.r_[rng.uniform(-0.3, 0.3, 2), rng.uniform(-np.pi, np.pi), rng.uniform(-limit, limit, 2)]
    ref = q0.copy()
    if mode == StiffnessMode.RIGID:
        ref[:3] += np.r_[rng.uniform(-0.3, 0.3, 2), rng.uniform(-2.0, 2.0)]
    elif mode == StiffnessMode.BOTH_SOFT:
        ref[3] = rng.uniform(-limit, limit)
        ref[4] = mode11_curvature_pair(q0[3:5], ref[3], params.robot)
    else:
        ref[2 + mode.value] = rng.uniform(-limit, limit)
    return q0, ref


def rollout(q, mode, inputs, dt, params):
    """The plan's inputs through the nonlinear kinematics in fine Euler steps."""
    for u in inputs:
        for _ in range(FINE_STEPS):
            q = q + jacobian(q, mode, params.robot) @ applied_command(q, mode, u, params.robot) * (
                dt / FINE_STEPS
            )
    return q


def benchmark(variant: dict, calls: int, seed: int) -> dict:
    params = Params()
    for key, value in variant.items():
        setattr(params.control, key, value)
    mpc = ModeSwitchedMpc(params.robot, params.control)
    dt = params.control.horizon_dt_s
    period = params.control.control_period_s
    rng = np.random.default_rng(seed)
    out = {}
    for mode in StiffnessMode:
        stats = []
        prediction_error, tracking_error = [], []
        for _ in range(calls // EPISODE_CALLS):
            q, ref = random_problem(rng, mode, params)
            u, warm_start = np.zeros(5), None
            for _ in range(EPISODE_CALLS):
                sol = mpc.solve(q, ref, mode, u, warm_start)
                stats.append(sol.stats)
                warm_start = sol.warm_start
                err = rollout(q, mode, sol.inputs, dt, params) - sol.predicted[-1]
                err[2] = wrap_angle(err[2])
                prediction_error.append(np.abs(err))
                u = sol.command
                q = rollout(q, mode, [u], period, params)
            err = q - ref
            err[2] = wrap_angle(err[2])
            tracking_error.append(np.abs(err))
        times = np.array([s.solve_time_s for s in stats]) * 1e3
        iters = [s.iterations for s in stats if s.iterations >= 0]
        out[mode] = dict(
            median=np.median(times),
            p95=np.percentile(times, 95),
            max=times.max(),
            failures=sum(not s.success for s in stats),
            iterations=np.median(iters) if iters else float("nan"),
            prediction=np.median(prediction_error, axis=0),
            tracking=np.median(tracking_error, axis=0),
        )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=200, help="MPC calls per mode and variant")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    p = Params().control
    print(
        f"horizon N={p.horizon_steps}, dt={p.horizon_dt_s} s ({p.horizon_steps * p.horizon_dt_s:.1f} s), "
        f"{args.calls} calls per mode"
    )
    print(
        f"{'variant':24s} {'mode':4s} {'median ms':>9s} {'p95 ms':>7s} {'max ms':>7s} {'iters':>5s} "
        f"{'fail':>4s}  {'median pred. err (xy m, th rad, k 1/m)':36s} {'median final err':s}"
    )
    for name, variant in VARIANTS.items():
        for mode, r in benchmark(variant, args.calls, args.seed).items():
            pred, track = r["prediction"], r["tracking"]
            print(
                f"{name:24s} {mode.label:4s} {r['median']:9.2f} {r['p95']:7.2f} {r['max']:7.2f} "
                f"{r['iterations']:5.0f} {r['failures']:4d}  "
                f"{max(pred[:2]):.4f} {pred[2]:.4f} {max(pred[3:]):6.3f}         "
                f"{max(track[:2]):.4f} {track[2]:.4f} {max(track[3:]):.3f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
