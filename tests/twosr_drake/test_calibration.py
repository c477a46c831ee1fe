"""`twosr calibrate`: a robot's parameters recovered from `twosr run` folders recorded against
the virtual robot (`twosr emulate`) of a robot whose physics are known, and the overlay's
values in the monitor and the noisy twin.

The emulated robot is a small one (heat capacity and latent heat a quarter of the shipped
robot's) so that a melt, a bend and a solidify take ~20 s of real time; its physics are the
host's model with every thermal field and gain off by 10-45 %. The tolerances come from
benchmarks/calibration.py (benchmarks/README.md, "Calibration"): the worst error over its
robots and loads, plus a margin for a loaded CI machine.
"""

from __future__ import annotations

import dataclasses as dc
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from twosr_drake import calibration
from twosr_drake.calibration import THERMAL_FIELDS
from twosr_drake.cli import main
from twosr_drake.hardware_interface.recording import record_emulated_run
from twosr_drake.params import Params, load_params
from twosr_drake.scenario import load_scenario

HOST_PARAMS = """
  hardware: {watchdog_timeout_s: 1.0, mocap_timeout_s: 2.0, link_timeout_s: 2.0}
  fsm: {solidify_threshold_degC: 60.0}
  thermal:
    segments:
    - {heat_capacity_J_per_K: 1.2, latent_heat_J: 6.0, loss_conductance_W_per_K: 0.03, sensor_time_constant_s: 1.5}
    - {heat_capacity_J_per_K: 1.3, latent_heat_J: 7.0, loss_conductance_W_per_K: 0.025, sensor_time_constant_s: 1.5}
"""
"""What the host believes: the small robot's model. The generous timeouts ride out the
scheduling stalls of a loaded machine (as in test_emulator_bench)."""

TRUE_SEGMENT_1 = {"heat_capacity_J_per_K": 1.344, "latent_heat_J": 5.4,
                  "loss_conductance_W_per_K": 0.033, "sensor_time_constant_s": 1.2}
"""Segment 1 of the emulated robot: +12 %, -10 %, +10 %, -20 % off the host's model."""
TRUE_RIGID_GAINS = [0.55, 0.6, 0.7]
TRUE_SOFT_GAINS = [0.5, 0.6]
ROBOT_PARAMS = f"""
  fsm: {{solidify_threshold_degC: 60.0}}
  robot: {{efficiency: {{rigid: {TRUE_RIGID_GAINS}, soft: {TRUE_SOFT_GAINS}}}}}
  thermal:
    segments:
    - {TRUE_SEGMENT_1}
    - {{heat_capacity_J_per_K: 1.17, latent_heat_J: 7.84, loss_conductance_W_per_K: 0.0225, sensor_time_constant_s: 1.8}}
"""
MARKER_NOISE = "mocap=0.0005"

RUNS = {
    # name: (start configuration, start temperatures, goal): a melt, a bend of segment 1 and
    # a drive each; the second starts warm (the first melt from room temperature, this one
    # from wherever the robot cooled to while the host started).
    "run_a": ([0.0, 0.0, 0.0, 0.0, 0.0], [20.0, 20.0], [0.15, 0.08, 0.5, 5.0, 0.0]),
    "run_b": ([0.0, 0.0, 0.0, 0.0, 0.0], [45.0, 20.0], [-0.1, 0.1, -0.4, -4.0, 0.0]),
}

THERMAL_TOLERANCE = 0.12
"""Relative error allowed on each fitted thermal field (benchmark: at most 7 %)."""
RIGID_GAIN_TOLERANCE = 0.12
"""Relative error allowed on each rigid gain (benchmark: at most 9 %)."""
SOFT_GAIN_TOLERANCE = 0.35
"""Relative error allowed on each soft gain: a bend lasts about a second, measured through
the curvature estimate's 0.5 1/m scatter (benchmark: at most 16 %)."""
MOCAP_TOLERANCE = 0.3
"""Relative error allowed on the measured motion-capture scatter."""


@pytest.fixture(scope="module")
def emulated_runs(tmp_path_factory):
    """The run folders of RUNS, recorded against `twosr emulate` (about 25 s of real time each)."""
    root = tmp_path_factory.mktemp("calibration")
    folders = {}
    for seed, (name, (q0, temperatures, goal)) in enumerate(RUNS.items()):
        robot = root / f"{name}_robot.yaml"
        robot.write_text(f"name: {name}_robot\ninitial_configuration: {q0}\n"
                         f"initial_temperatures_degC: {temperatures}\n"
                         f"goal: {{configuration: {q0}}}\nparams:{ROBOT_PARAMS}")
        host = root / f"{name}.yaml"
        host.write_text(f"name: {name}\ninitial_configuration: {q0}\ngoal: {{configuration: {goal}}}\n"
                        f"duration_s: 90.0\nparams:{HOST_PARAMS}")
        result = record_emulated_run(robot, host, root / name,
                                     emulator_args=["--noise", f"{MARKER_NOISE},seed={seed}"])
        assert result.returncode == 0, result.stderr
        folders[name] = root / name
    return folders


def _relative_error(value: float, truth: float) -> float:
    return abs(value - truth) / abs(truth)


def test_calibration_recovers_the_emulated_robots_parameters(emulated_runs):
    fit = calibration.calibrate(list(emulated_runs.values()))
    segment_1, segment_2 = fit.segments
    assert segment_1.fitted
    for name in THERMAL_FIELDS:
        assert _relative_error(getattr(segment_1.params, name), TRUE_SEGMENT_1[name]) < THERMAL_TOLERANCE, name
    # Never heated: kept as the host's model, and said so.
    assert not segment_2.fitted
    assert segment_2.params == load_params(data=HOST_PARAMS.replace("\n  ", "\n")).thermal.segments[1]
    assert any("segment 2: not heated" in line for line in fit.summary_lines())
    assert all(fit.gains.rigid_fitted) and all(fit.gains.soft_fitted)
    for value, truth in zip(fit.gains.rigid, TRUE_RIGID_GAINS):
        assert _relative_error(value, truth) < RIGID_GAIN_TOLERANCE
    for value, truth in zip(fit.gains.soft, TRUE_SOFT_GAINS):
        assert _relative_error(value, truth) < SOFT_GAIN_TOLERANCE
    # The fit explains the readings far better than the host's model does.
    for rms, nominal_rms in zip(segment_1.rms_K, segment_1.nominal_rms_K):
        assert rms < 0.5 * nominal_rms
    # The motion-capture scatter, judged independently: the robot stands at its known start
    # configuration until the wheels first turn, so the estimate's error there is known.
    run = calibration.read_run(emulated_runs["run_a"])
    first_motion = int(np.flatnonzero(np.any(run.wheel_velocities != 0.0, axis=1))[0])
    error = run.configuration[1:first_motion, :2] - RUNS["run_a"][0][:2]
    assert first_motion > 20
    truth_std = float(np.sqrt(np.mean(error ** 2)))
    assert _relative_error(fit.mocap.position_std_m, truth_std) < MOCAP_TOLERANCE


def test_a_model_calibrated_on_one_run_predicts_the_others_transitions_better(emulated_runs):
    fit = calibration.calibrate([emulated_runs["run_a"]])
    held_out = calibration.read_run(emulated_runs["run_b"])
    nominal = calibration.predicted_transitions_s(held_out, fit.nominal)
    calibrated = calibration.predicted_transitions_s(held_out, fit.params())
    assert {(t.segment, t.to_flexible) for t, _ in nominal} == {(1, True), (1, False)}
    for (transition, default_s), (_, fitted_s) in zip(nominal, calibrated):
        assert abs(fitted_s - transition.duration_s) < abs(default_s - transition.duration_s), transition


def test_twosr_calibrate_writes_an_overlay_that_scenarios_take(emulated_runs, tmp_path, capsys):
    overlay = tmp_path / "robot.yaml"
    assert main(["calibrate", *map(str, emulated_runs.values()), "--out", str(overlay)]) == 0
    out = capsys.readouterr().out
    for name in emulated_runs:
        assert f"{name}: segment 1 temperature RMS" in out and f"{name}: pose step RMS" in out
    assert (tmp_path / "robot_residuals.png").stat().st_size > 10_000
    fitted = calibration.calibrate(list(emulated_runs.values())).params()
    # As --overrides (the file's text) and pasted into a scenario's params: the same values.
    via_overrides = load_scenario(emulated_runs["run_a"] / "scenario.yaml",
                                  overrides=overlay.read_text()).params
    pasted = tmp_path / "scenario.yaml"
    pasted.write_text(yaml.safe_dump({"name": "pasted", "goal": {"configuration": [0.0] * 5},
                                      "params": yaml.safe_load(overlay.read_text())["params"]}))
    for params in (via_overrides, load_scenario(pasted).params):
        assert params.thermal.segments == fitted.thermal.segments
        assert params.robot.efficiency == fitted.robot.efficiency
        assert params.calibration.mocap_position_std_m == pytest.approx(
            fitted.calibration.mocap_position_std_m)
        assert len(params.calibration.runs) == len(emulated_runs)


# --- bad input: no emulator needed ------------------------------------------------------

def _run_folder(path: Path, *, header: str, rows: int) -> Path:
    path.mkdir()
    (path / "run.yaml").write_text("command: twosr run\n")
    (path / "scenario.yaml").write_text("name: x\ngoal: {configuration: [0, 0, 0, 0, 0]}\n")
    width = len(header.split(","))
    (path / "log.csv").write_text(header + "\n" + "".join(
        ",".join([f"{0.05 * k}"] + ["20.0"] * (width - 1)) + "\n" for k in range(rows)))
    return path


FULL_HEADER = ",".join(["time"] + [f"{name}[{k}]" for name, width in (
    ("believed_stiffness", 2), ("configuration", 5), ("fsm_state", 2), ("heater_duty", 2),
    ("sensor_temperature", 2), ("wheel_velocities", 4)) for k in range(width)])


@pytest.mark.parametrize("case, file, field", [
    ("not a folder", "not_a_run", "RUN_DIR"),
    ("no log", "no_log", "log.csv"),
    ("no thermal data", "no_thermal/log.csv", "sensor_temperature"),
    ("too few samples", "short/log.csv", "time"),
])
def test_twosr_calibrate_bad_input_is_one_clear_line(tmp_path, capsys, case, file, field):
    if case == "not a folder":
        (tmp_path / "not_a_run").write_text("x")
    elif case == "no log":
        folder = _run_folder(tmp_path / "no_log", header=FULL_HEADER, rows=40)
        (folder / "log.csv").unlink()
    elif case == "no thermal data":
        header = ",".join(c for c in FULL_HEADER.split(",") if not c.startswith("sensor_temperature"))
        _run_folder(tmp_path / "no_thermal", header=header, rows=40)
    else:
        _run_folder(tmp_path / "short", header=FULL_HEADER, rows=calibration.MIN_SAMPLES - 1)
    run = tmp_path / file.split("/")[0]
    assert main(["calibrate", str(run), "--out", str(tmp_path / "robot.yaml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{tmp_path / file}: {field}: " in err[0]
    assert not (tmp_path / "robot.yaml").exists()


# --- the overlay's values in the monitor and the noisy twin -----------------------------

def _calibrated_params() -> Params:
    """A robot calibrated to the emulated robot's truth (as if the fit were exact)."""
    params = load_params(data=ROBOT_PARAMS.replace("\n  ", "\n"))
    cal = params.calibration
    cal.runs = ["run_a"]
    cal.rigid_gains = list(TRUE_RIGID_GAINS)
    cal.soft_gains = list(TRUE_SOFT_GAINS)
    cal.mocap_position_std_m, cal.mocap_heading_std_rad, cal.mocap_curvature_std_per_m = 3e-4, 0.02, 0.6
    return params


def _faults_of_a_melt_and_solidify(scenario, physics: Params | None) -> list:
    """Segment 1 melted, held and solidified by a schedule, in a simulated station; the FSM's
    fault reasons at the end. ``physics`` replaces the simulated robot's gains and bridge."""
    from pydrake.systems.analysis import Simulator

    from twosr_drake.diagrams.simulation import make_simulation_diagram, set_run_parameters
    from twosr_drake.stiffness import FsmState

    from pydrake.systems.analysis import ApplySimulatorConfig

    diagram = make_simulation_diagram(scenario, controller="schedule")
    simulator = Simulator(diagram)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    context = simulator.get_mutable_context()
    # Witness functions (the bridge's phase flips) need an accuracy, as run_simulation sets.
    context.SetAccuracy(scenario.simulator_config.accuracy)
    if physics is not None:
        set_run_parameters(diagram, context, physics=physics)
    simulator.AdvanceTo(scenario.schedule_duration_s())
    fsm = diagram.GetSubsystemByName("stiffness_fsm")
    states = fsm.segment_states(fsm.GetMyContextFromRoot(context))
    assert states[1].state == FsmState.RIGID
    return [s.reason for s in states] + [s.state for s in states]


def test_the_thermal_monitor_uses_the_calibrated_thermal_model(tmp_path):
    from twosr_drake.stiffness import FaultReason, FsmState
    from twosr_drake.yaml_io import to_plain

    calibrated = _calibrated_params()
    overlay = yaml.safe_dump({"params": {"thermal": to_plain(calibrated.thermal),
                                         "fsm": {"solidify_threshold_degC": 60.0}}})
    schedule = """
schedule:
- {duration_s: 15.0, stiffness: [1, 0]}
- {duration_s: 20.0, stiffness: [0, 0]}
"""
    path = tmp_path / "cycle.yaml"
    path.write_text("name: cycle\ngoal: {configuration: [0, 0, 0, 0, 0]}\n" + schedule)
    # The overlay applied: the station's bridge and the FSM's monitor both run the small robot,
    # which melts and solidifies within the schedule without an alarm.
    reasons = _faults_of_a_melt_and_solidify(load_scenario(path, overrides=overlay), None)
    assert reasons == [FaultReason.NONE, FaultReason.NONE, FsmState.RIGID, FsmState.RIGID]
    # The check can fail: the same robot under a monitor that kept the shipped model.
    reasons = _faults_of_a_melt_and_solidify(
        load_scenario(path, overrides="params: {fsm: {solidify_threshold_degC: 60.0}}"), calibrated)
    assert reasons[0] != FaultReason.NONE and reasons[2] == FsmState.FAULT


def test_the_noisy_twin_draws_around_the_calibrated_robot():
    from twosr_drake.diagrams.simulation import make_simulation_diagram
    from twosr_drake.noise import NoiseParams, calibrated_noise, true_params
    from twosr_drake.scenario import Goal, Scenario
    from twosr_drake.systems.mocap_sensor import MOCAP_PARAMETER_FIELDS

    params = _calibrated_params()
    measured = NoiseParams(preset="measured")
    # Rigid gains drawn around the robot's own, the soft ones within its measured range, the
    # thermal numbers around its fitted ones.
    draws = [true_params(params, measured, seed) for seed in range(40)]
    rigid = np.mean([d.robot.efficiency.rigid for d in draws], axis=0)
    np.testing.assert_allclose(rigid, TRUE_RIGID_GAINS, rtol=0.05)
    soft = np.array([d.robot.efficiency.soft for d in draws])
    assert soft.min() >= min(TRUE_SOFT_GAINS) and soft.max() <= max(TRUE_SOFT_GAINS)
    capacity = np.mean([d.thermal.segments[0].heat_capacity_J_per_K for d in draws])
    assert capacity == pytest.approx(TRUE_SEGMENT_1["heat_capacity_J_per_K"], rel=0.05)
    # An explicit noise field wins; a twin that is off stays off.
    assert calibrated_noise(dc.replace(measured, rigid_gains=[0.3, 0.3, 0.3]), params).rigid_gains == [0.3] * 3
    assert not calibrated_noise(NoiseParams(), params).enabled
    # The simulated motion capture carries the measured scatter.
    scenario = Scenario(name="twin", params=params, noise=measured,
                        goal=Goal(configuration=[0.1, 0.0, 0.0, 0.0, 0.0]))
    diagram = make_simulation_diagram(scenario)
    mocap = diagram.GetSubsystemByName("mocap")
    vector = mocap.CreateDefaultContext().get_numeric_parameter(0).CopyToVector()
    values = dict(zip(MOCAP_PARAMETER_FIELDS, vector))
    assert values["mocap_position_std_m"] == pytest.approx(3e-4)
    assert values["mocap_heading_std_rad"] == pytest.approx(0.02)
    assert values["mocap_curvature_std_per_m"] == pytest.approx(0.6)
    # The preset's dropout probability is not a calibrated figure: it stays.
    assert values["mocap_dropout_probability"] == pytest.approx(measured.resolved().mocap_dropout_probability)
    assert math.isfinite(sum(vector))
