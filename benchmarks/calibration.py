"""Accuracy of ``twosr calibrate`` on emulated robots whose physics are known.

    python benchmarks/calibration.py [--robots 3] [--out /tmp/calibration_bench]

Each robot is the small robot of recording.HOST_PARAMS (the host's model)
with every thermal field of both segments drawn +-15 % off it and actuation gains drawn in the
0.42-0.7 the authors' logs span (seeded). Three runs are recorded through ``twosr emulate``
(real time): segment 1 bent from room temperature, segment 2 bent from room temperature,
segment 1 bent again from 45 degC, each followed by a drive. The calibration of all three is
compared with the truth, field by field; the calibration of the first two predicts the third
run's melt and solidify durations, beside the host's model. Prints a markdown table.
"""

from __future__ import annotations

import argparse
import resource
import time
from pathlib import Path

import numpy as np

from twosr_drake import calibration
from twosr_drake.calibration import THERMAL_FIELDS
from twosr_drake.hardware_interface.recording import HOST_PARAMS, record_emulated_run
from twosr_drake.params import load_params

SPREAD = 0.15
GAIN_RANGE = (0.42, 0.7)
MARKER_NOISE_M = 0.0005

RUNS = (
    # name, start temperatures, goal (a bend of one segment, then a drive)
    ("seg1_cold", [20.0, 20.0], [0.15, 0.08, 0.5, 5.0, 0.0]),
    ("seg2_cold", [20.0, 20.0], [0.12, -0.08, -0.4, 0.0, -5.0]),
    ("seg1_warm", [45.0, 20.0], [-0.1, 0.1, -0.4, -4.0, 0.0]),
)
HELD_OUT = "seg1_warm"


def _robot(seed: int) -> dict:
    rng = np.random.default_rng(seed)
    host = load_params(data=HOST_PARAMS.replace("\n  ", "\n"))
    segments = [
        {
            name: float(getattr(seg, name) * rng.uniform(1 - SPREAD, 1 + SPREAD))
            for name in THERMAL_FIELDS
        }
        for seg in host.thermal.segments
    ]
    for seg in segments:
        # The model's domain: a thermistor faster than the segment (ThermalParams.validate).
        assert (
            seg["sensor_time_constant_s"]
            < seg["heat_capacity_J_per_K"] / seg["loss_conductance_W_per_K"]
        )
    return {
        "segments": segments,
        "rigid": rng.uniform(*GAIN_RANGE, 3).round(3).tolist(),
        "soft": rng.uniform(*GAIN_RANGE, 2).round(3).tolist(),
    }


def _record(robot: dict, seed: int, root: Path) -> dict:
    folders = {}
    q0 = [0.0] * 5
    params = (
        f"\n  fsm: {{solidify_threshold_degC: 60.0}}\n"
        f"  robot: {{efficiency: {{rigid: {robot['rigid']}, soft: {robot['soft']}}}}}\n"
        f"  thermal: {{segments: {robot['segments']}}}\n"
    )
    for k, (name, temperatures, goal) in enumerate(RUNS):
        truth = root / f"{name}_robot.yaml"
        truth.write_text(
            f"name: {name}_robot\ninitial_temperatures_degC: {temperatures}\n"
            f"goal: {{configuration: {q0}}}\nparams:{params}"
        )
        host = root / f"{name}.yaml"
        host.write_text(
            f"name: {name}\ngoal: {{configuration: {goal}}}\nduration_s: 120.0\n"
            f"params:{HOST_PARAMS}"
        )
        result = record_emulated_run(
            truth,
            host,
            root / name,
            emulator_args=["--noise", f"mocap={MARKER_NOISE_M},seed={10 * seed + k}"],
        )
        if result.returncode != 0:
            raise RuntimeError(
                f"{name}: twosr run exited {result.returncode}: {result.stderr[-500:]}"
            )
        folders[name] = root / name
    return folders


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=3)
    parser.add_argument("--out", type=Path, default=Path("/tmp/calibration_bench"))
    args = parser.parse_args(argv)
    rows, predictions = [], []
    wall = time.perf_counter()
    for seed in range(args.robots):
        robot = _robot(seed)
        root = args.out / f"robot_{seed}"
        root.mkdir(parents=True, exist_ok=True)
        try:
            folders = _record(robot, seed, root)
        except RuntimeError as e:
            # A loaded machine starves the host: its monitor latches, or its log is distorted.
            print(f"robot {seed}: not recorded: {e}", flush=True)
            continue
        gaps = {
            name: calibration.read_run(f).longest_reading_gap_s() for name, f in folders.items()
        }
        print(
            f"robot {seed}: longest reading gap per run (s): "
            + ", ".join(f"{n} {g:.2f}" for n, g in gaps.items()),
            flush=True,
        )
        start = time.process_time()
        fit = calibration.calibrate(list(folders.values()))
        fit_cpu_s = time.process_time() - start
        for j, seg in enumerate(fit.segments):
            for name in THERMAL_FIELDS:
                truth = robot["segments"][j][name]
                rows.append(
                    (
                        seed,
                        f"segment {j + 1} {name}",
                        truth,
                        getattr(seg.params, name),
                        getattr(seg.nominal, name),
                    )
                )
        for label, values, truths, flags in (
            ("rigid gain", fit.gains.rigid, robot["rigid"], fit.gains.rigid_fitted),
            ("soft gain", fit.gains.soft, robot["soft"], fit.gains.soft_fitted),
        ):
            for i, (value, truth, fitted) in enumerate(zip(values, truths, flags)):
                rows.append((seed, f"{label} {i}", truth, value if fitted else float("nan"), 1.0))
        run = calibration.read_run(folders[RUNS[0][0]])
        moving = np.flatnonzero(np.any(run.wheel_velocities != 0.0, axis=1))
        still = run.configuration[1 : moving[0], :2]
        rows.append(
            (
                seed,
                "mocap position std (m)",
                float(np.sqrt(np.mean(still**2))),
                fit.mocap.position_std_m,
                float("nan"),
            )
        )
        trained = calibration.calibrate([folders[n] for n, _, _ in RUNS if n != HELD_OUT])
        held = calibration.read_run(folders[HELD_OUT])
        for (t, nominal_s), (_, fitted_s) in zip(
            calibration.predicted_transitions_s(held, trained.nominal),
            calibration.predicted_transitions_s(held, trained.params()),
        ):
            predictions.append((seed, t, nominal_s, fitted_s))
        print(f"robot {seed}: calibrated in {fit_cpu_s:.1f} s CPU", flush=True)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    print(
        f"\n{args.robots} robots x {len(RUNS)} runs; wall {time.perf_counter() - wall:.0f} s, "
        f"recording CPU {children.ru_utime + children.ru_stime:.0f} s\n"
    )
    print("| robot | parameter | truth | calibrated | error | host's model error |")
    print("|---|---|---|---|---|---|")
    worst: dict[str, float] = {}
    for seed, name, truth, value, nominal in rows:
        error = (value - truth) / truth
        group = name.split(" ", 2)[-1] if name.startswith("segment") else name.rsplit(" ", 1)[0]
        worst[group] = (
            max(worst.get(group, 0.0), abs(error)) if np.isfinite(error) else worst.get(group, 0.0)
        )
        print(
            f"| {seed} | {name} | {truth:.4g} | {value:.4g} | {100 * error:+.1f} % "
            f"| {100 * (nominal - truth) / truth:+.1f} % |"
        )
    print("\n| parameter | worst error |\n|---|---|")
    for group, error in worst.items():
        print(f"| {group} | {100 * error:.1f} % |")
    print("\n| robot | held-out transition | measured (s) | host's model (s) | calibrated (s) |")
    print("|---|---|---|---|---|")
    for seed, t, nominal_s, fitted_s in predictions:
        kind = "melt" if t.to_flexible else "solidify"
        print(
            f"| {seed} | segment {t.segment} {kind} from {t.start_degC:.1f} °C | {t.duration_s:.1f} "
            f"| {nominal_s:.1f} | {fitted_s:.1f} |"
        )


if __name__ == "__main__":
    main()
