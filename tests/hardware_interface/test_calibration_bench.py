"""`twosr calibrate` on `twosr run` folders recorded against the virtual robot (`twosr emulate`)
of a robot whose physics are known: its parameters recovered, its transitions predicted, its
overlay taken by scenarios.

The emulated robot is a small one (heat capacity and latent heat a quarter of the shipped
robot's) so that a melt, a bend and a solidify take ~20 s of real time; its physics are the
host's model (HOST_PARAMS) with every thermal field off by 10-13 % (within the 15 % the
host's thermal monitor accepts: its FSM runs unrelaxed) and the gains by 30-50 %. The
tolerances come from the errors measured on such runs (benchmarks/README.md, "Calibration"),
with a margin. Nothing skips on a loaded machine: the log carries the wall-clock time of
every measurement (``measurement_wall_s``), the fit and the host's thermal monitor time the
robot by it, so a host that falls behind real time still records the robot's history.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
import yaml

from twosr_drake import calibration
from twosr_drake.calibration import THERMAL_FIELDS
from twosr_drake.cli import main
from twosr_drake.hardware_interface.recording import HOST_PARAMS, record_emulated_run
from twosr_drake.params import Params, load_params
from twosr_drake.scenario import load_scenario

pytestmark = pytest.mark.slow

TRUE_SEGMENT_1 = {
    "heat_capacity_J_per_K": 1.344,
    "latent_heat_J": 5.4,
    "loss_conductance_W_per_K": 0.033,
    "sensor_time_constant_s": 1.3,
}
"""Segment 1 of the emulated robot: +12 %, -10 %, +10 %, -13 % off the host's model."""
TRUE_RIGID_GAINS = [0.55, 0.6, 0.7]
TRUE_SOFT_GAINS = [0.5, 0.6]
ROBOT_PARAMS = f"""
  fsm: {{solidify_threshold_degC: 60.0}}
  robot: {{efficiency: {{rigid: {TRUE_RIGID_GAINS}, soft: {TRUE_SOFT_GAINS}}}}}
  thermal:
    segments:
    - {TRUE_SEGMENT_1}
    - {{heat_capacity_J_per_K: 1.17, latent_heat_J: 7.84, loss_conductance_W_per_K: 0.0225, sensor_time_constant_s: 1.7}}
"""

MARKER_NOISE = "mocap=0.0005"

RUNS = {
    # name: (start configuration, start temperatures, goal): a melt, a bend of segment 1 and
    # a drive each; the second starts warm (the first melt from room temperature, this one
    # from wherever the robot cooled to while the host started).
    "run_a": ([0.0, 0.0, 0.0, 0.0, 0.0], [20.0, 20.0], [0.15, 0.08, 0.5, 5.0, 0.0]),
    "run_b": ([0.0, 0.0, 0.0, 0.0, 0.0], [45.0, 20.0], [-0.1, 0.1, -0.4, -4.0, 0.0]),
}

THERMAL_TOLERANCE = 0.2
"""Relative error allowed on each fitted thermal field (benchmarks/README.md: at most 16 %, the
thermistor lag, on runs recorded at load 8-10)."""
RIGID_GAIN_TOLERANCE = 0.2
"""Relative error allowed on each rigid gain (at most 14 % at load 11-15)."""
SOFT_GAIN_TOLERANCE = 0.35
"""Relative error allowed on each soft gain: a bend lasts about a second, measured through
the curvature estimate's 0.5 1/m scatter (at most 16 %)."""
MOCAP_TOLERANCE = 0.3
"""Relative error allowed on the measured motion-capture scatter (the estimate's scatter
depends a little on the bend)."""
STILL_FRAMES = 200
"""Motion-capture frames of the independent scatter measurement (a relative standard error
of 5 % on the standard deviation)."""


def _record(root, seed: int, name: str, q0, temperatures, goal) -> subprocess.CompletedProcess:
    """One run of RUNS recorded against its own `twosr emulate` into root / name."""
    robot = root / f"{name}_robot.yaml"
    robot.write_text(
        f"name: {name}_robot\ninitial_configuration: {q0}\n"
        f"initial_temperatures_degC: {temperatures}\n"
        f"goal: {{configuration: {q0}}}\nparams:{ROBOT_PARAMS}"
    )
    host = root / f"{name}.yaml"
    host.write_text(
        f"name: {name}\ninitial_configuration: {q0}\ngoal: {{configuration: {goal}}}\n"
        f"duration_s: 90.0\nparams:{HOST_PARAMS}"
    )
    return record_emulated_run(
        robot, host, root / name, emulator_args=["--noise", f"{MARKER_NOISE},seed={seed}"]
    )


@pytest.fixture(scope="module")
def emulated_runs(tmp_path_factory):
    """The run folders of RUNS, recorded against `twosr emulate` (about 25 s of real time
    each), side by side: each run has its own emulator, pty and NatNet port, and the host and
    the fit time the robot by the wall clock of each measurement, so sharing the cores with
    the other recording is the loaded machine the tolerances were measured on."""
    root = tmp_path_factory.mktemp("calibration")
    with ThreadPoolExecutor(len(RUNS)) as pool:
        recordings = {
            name: pool.submit(_record, root, seed, name, *run)
            for seed, (name, run) in enumerate(RUNS.items())
        }
    folders = {}
    for name, recording in recordings.items():
        result = recording.result()
        assert result.returncode == 0, result.stderr
        folders[name] = root / name
        # On the robot's time whatever the load: never flagged as distorted.
        run = calibration.read_run(folders[name])
        assert run.wall_clock and not run.distorted
    return folders


@pytest.fixture(scope="module")
def fit_of_both(emulated_runs):
    """The calibration of both recorded runs."""
    return calibration.calibrate(list(emulated_runs.values()))


def _relative_error(value: float, truth: float) -> float:
    return abs(value - truth) / abs(truth)


def test_calibration_recovers_the_emulated_robots_parameters(fit_of_both):
    fit = fit_of_both
    segment_1, segment_2 = fit.segments
    assert segment_1.fitted
    for name in THERMAL_FIELDS:
        assert (
            _relative_error(getattr(segment_1.params, name), TRUE_SEGMENT_1[name])
            < THERMAL_TOLERANCE
        ), (name, getattr(segment_1.params, name))
    # Never heated: kept as the host's model, and said so.
    assert not segment_2.fitted
    assert (
        segment_2.params == load_params(data=HOST_PARAMS.replace("\n  ", "\n")).thermal.segments[1]
    )
    assert any("segment 2: not heated" in line for line in fit.summary_lines())
    assert all(fit.gains.rigid_fitted) and all(fit.gains.soft_fitted)
    for value, truth in zip(fit.gains.rigid, TRUE_RIGID_GAINS):
        assert _relative_error(value, truth) < RIGID_GAIN_TOLERANCE, fit.gains.rigid
    for value, truth in zip(fit.gains.soft, TRUE_SOFT_GAINS):
        assert _relative_error(value, truth) < SOFT_GAIN_TOLERANCE, fit.gains.soft
    # The fit explains the readings far better than the host's model does.
    for rms, nominal_rms in zip(segment_1.rms_K, segment_1.nominal_rms_K):
        assert rms < 0.5 * nominal_rms
    assert fit.mocap.samples > 100


def test_the_measured_motion_capture_scatter_is_the_estimates(fit_of_both, tmp_path):
    # Judged independently of the logs: the host's estimate (estimate_configuration with the
    # marker layout, as LUHardwareInterface makes it) of an emulated robot standing at a known
    # configuration, with the marker noise of the recorded runs.
    from twosr_drake.hardware_interface.mocap import estimate_configuration
    from twosr_drake.hardware_interface.natnet_source import NatNetMarkerSource

    fit = fit_of_both
    q = RUNS["run_a"][2]
    robot = tmp_path / "still.yaml"
    robot.write_text(f"name: still\ninitial_configuration: {q}\ngoal: {{configuration: {q}}}\n")
    params = Params()
    emulator = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "twosr_drake.cli",
            "emulate",
            "--scenario",
            str(robot),
            "--noise",
            f"{MARKER_NOISE},seed=7",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        natnet = dict(item.split("=", 1) for item in emulator.stdout.readline().split())["natnet"]
        errors = []
        with NatNetMarkerSource.from_url(f"natnet://{natnet}", params.hardware) as source:
            deadline = time.monotonic() + 30.0
            while len(errors) < STILL_FRAMES and time.monotonic() < deadline:
                frames = source.frames_received
                while source.frames_received == frames:
                    time.sleep(0.005)
                estimate = estimate_configuration(
                    source.poll(),
                    params.hardware,
                    robot=params.robot,
                    arc_fractions=source.marker_arc_fractions(),
                )
                errors.append(estimate[:2] - q[:2])
    finally:
        emulator.send_signal(signal.SIGTERM)
        emulator.wait(10.0)
    assert len(errors) == STILL_FRAMES
    truth_std = float(np.sqrt(np.mean(np.square(errors))))
    assert _relative_error(fit.mocap.position_std_m, truth_std) < MOCAP_TOLERANCE, (
        fit.mocap.position_std_m,
        truth_std,
    )


def test_a_model_calibrated_on_one_run_predicts_the_others_transitions_better(emulated_runs):
    fit = calibration.calibrate([emulated_runs["run_a"]])
    held_out = calibration.read_run(emulated_runs["run_b"])
    nominal = calibration.predicted_transitions_s(held_out, fit.nominal)
    calibrated = calibration.predicted_transitions_s(held_out, fit.params())
    assert {(t.segment, t.to_flexible) for t, _ in nominal} == {(1, True), (1, False)}
    for (transition, default_s), (_, fitted_s) in zip(nominal, calibrated):
        assert abs(fitted_s - transition.duration_s) < abs(default_s - transition.duration_s), (
            transition
        )


def test_twosr_calibrate_writes_an_overlay_that_scenarios_take(
    emulated_runs, fit_of_both, tmp_path, capsys
):
    overlay = tmp_path / "robot.yaml"
    assert main(["calibrate", *map(str, emulated_runs.values()), "--out", str(overlay)]) == 0
    out = capsys.readouterr().out
    for name in emulated_runs:
        assert f"{name}: segment 1 temperature RMS" in out and f"{name}: pose step RMS" in out
    assert (tmp_path / "robot_residuals.png").stat().st_size > 10_000
    fitted = fit_of_both.params()
    # As --overrides (the file's text) and pasted into a scenario's params: the same values.
    via_overrides = load_scenario(
        emulated_runs["run_a"] / "scenario.yaml", overrides=overlay.read_text()
    ).params
    pasted = tmp_path / "scenario.yaml"
    pasted.write_text(
        yaml.safe_dump(
            {
                "name": "pasted",
                "goal": {"configuration": [0.0] * 5},
                "params": yaml.safe_load(overlay.read_text())["params"],
            }
        )
    )
    for params in (via_overrides, load_scenario(pasted).params):
        assert params.thermal.segments == fitted.thermal.segments
        assert params.robot.efficiency == fitted.robot.efficiency
        assert params.calibration.mocap_position_std_m == pytest.approx(
            fitted.calibration.mocap_position_std_m
        )
        assert len(params.calibration.runs) == len(emulated_runs)
