"""Benchmark of VMMP stage 6 (configuration fitting, eq. 20) on synthetic paths.

The paths are the control points of known configuration sequences: a robot whose middle point
travels along a smooth curve at the rear sample spacing, heading along it (with a slowly varying
offset), bending both segments through smooth profiles that start straight. Fitting them back
measures the fit time per configuration, the control-point residuals and the curvature error
against the known truth.

    python benchmarks/fitting.py [--sequences 16] [--samples 120] [--lambda-kappa 0.005]
                                 [--solver slsqp snopt]
"""

from __future__ import annotations

import argparse
import dataclasses as dc

import numpy as np

from twosr_drake.geometry import control_points, wrap_angle
from twosr_drake.params import Params
from twosr_drake.planning.fitting import fit_configurations


def synthetic_sequence(rng, n: int, front: str, params: Params) -> np.ndarray:
    """A known configuration sequence (n, 5) that starts straight and bends within limits."""
    s = np.linspace(0.0, 1.0, n)
    k_max = params.robot.curvature_limit_per_m
    travel = rng.uniform(-np.pi, np.pi) + rng.uniform(1.0, 2.5) * np.sin(
        2 * np.pi * rng.uniform(0.5, 1.5) * s
    )
    step = params.planning.route.rear_sample_spacing_m
    q = np.zeros((n, 5))
    q[1:, :2] = np.cumsum(step * np.stack([np.cos(travel), np.sin(travel)], axis=1), axis=0)[:-1]
    offset = rng.uniform(-0.3, 0.3) * np.sin(2 * np.pi * rng.uniform(0.5, 1.5) * s)
    q[:, 2] = wrap_angle(travel + offset + (np.pi if front == "head" else 0.0))
    ramp = np.clip(5.0 * s, 0.0, 1.0)  # the robot starts in its default straight shape
    for j in (3, 4):
        q[:, j] = (
            ramp
            * rng.uniform(0.3, 0.9)
            * k_max
            * np.sin(2 * np.pi * rng.uniform(0.5, 2.0) * s + rng.uniform(0, 2 * np.pi) * (j == 4))
        )
    return q


def paths_of(q: np.ndarray, front: str, params: Params):
    """The [front, middle, rear] control-point paths of a configuration sequence."""
    points = np.array([control_points(qi, params.robot) for qi in q])
    head, middle, tail = points[:, 0], points[:, 1], points[:, 2]
    return (head, middle, tail) if front == "head" else (tail, middle, head)


def run(params: Params, sequences: int, samples: int, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    times, residuals, kappa_err, bent_err, heading_err, fails = [], [], [], [], [], 0
    for k in range(sequences):
        front = ("head", "tail")[k % 2]
        truth = synthetic_sequence(rng, samples, front, params)
        fit = fit_configurations(
            *paths_of(truth, front, params), truth[0], front=front, params=params
        )
        times.append(fit.solve_time_s)
        residuals.append(fit.residuals_m)
        err = np.abs(fit.configurations[:, 3:] - truth[:, 3:])
        kappa_err.append(err.ravel())
        bent_err.append(err[np.abs(truth[:, 3:]) > params.planning.key.curvature_eta_per_m])
        heading_err.append(np.abs(wrap_angle(fit.configurations[:, 2] - truth[:, 2])))
        fails += int((~fit.success).sum())
    times, residuals = np.concatenate(times), np.concatenate(residuals)
    kappa_err, bent_err = np.concatenate(kappa_err), np.concatenate(bent_err)
    heading_err = np.concatenate(heading_err)
    return {
        "configurations": len(times),
        "time_ms_median": 1e3 * np.median(times),
        "time_ms_p95": 1e3 * np.percentile(times, 95),
        "residual_mm_median": 1e3 * np.median(residuals),
        "residual_mm_p95": 1e3 * np.percentile(residuals, 95),
        "residual_mm_max": 1e3 * residuals.max(),
        "kappa_err_median": np.median(kappa_err),
        "kappa_err_p95": np.percentile(kappa_err, 95),
        "kappa_err_max": kappa_err.max(),
        "kappa_err_bent_median": np.median(bent_err),
        "heading_err_p95": np.percentile(heading_err, 95),
        "heading_err_max": heading_err.max(),
        "unconverged": fails,
    }


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sequences", type=int, default=16)
    parser.add_argument("--samples", type=int, default=120)
    parser.add_argument(
        "--lambda-kappa",
        type=float,
        nargs="*",
        default=None,
        help="planning.fit.lambda_kappa values to compare (default: the params value)",
    )
    parser.add_argument(
        "--solver",
        nargs="*",
        default=None,
        choices=["slsqp", "snopt"],
        help="fit solvers to compare (default: the params value)",
    )
    args = parser.parse_args(argv)
    base = Params()
    for solver in args.solver or [base.planning.fit.solver]:
        for lam in args.lambda_kappa or [base.planning.fit.lambda_kappa]:
            fit = dc.replace(base.planning.fit, lambda_kappa=lam, solver=solver)
            params = dc.replace(base, planning=dc.replace(base.planning, fit=fit))
            report(solver, lam, run(params, args.sequences, args.samples))


def report(solver: str, lam: float, r: dict) -> None:
    print(
        f"{solver}, lambda_kappa {lam:g}: {r['configurations']} configurations, "
        f"time {r['time_ms_median']:.2f} ms median / {r['time_ms_p95']:.2f} ms p95, "
        f"residual {r['residual_mm_median']:.3f} / {r['residual_mm_p95']:.3f} / "
        f"{r['residual_mm_max']:.3f} mm (median / p95 / max), "
        f"|kappa error| {r['kappa_err_median']:.3f} / {r['kappa_err_p95']:.3f} / "
        f"{r['kappa_err_max']:.3f} 1/m, on |kappa| > eta {r['kappa_err_bent_median']:.3f} 1/m "
        f"median, |theta error| {r['heading_err_p95']:.3f} p95 / {r['heading_err_max']:.3f} max rad, "
        f"unconverged {r['unconverged']}"
    )


if __name__ == "__main__":
    main()
