"""The calibration's bad-input errors, and a calibrated overlay's values in the thermal monitor
and the noisy twin (no emulator: tests/hardware_interface/test_calibration_bench.py records
and calibrates real-time runs)."""

from __future__ import annotations

import dataclasses as dc
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from twosr_drake import calibration
from twosr_drake.cli import main
from twosr_drake.params import Params, load_params
from twosr_drake.scenario import load_scenario

CALIBRATED_ROBOT = """
  robot: {efficiency: {rigid: [0.5, 0.62, 0.68], soft: [0.45, 0.6]}}
  thermal:
    segments:
    - {heat_capacity_J_per_K: 1.35, latent_heat_J: 5.5, loss_conductance_W_per_K: 0.033, sensor_time_constant_s: 1.2}
    - {heat_capacity_J_per_K: 1.2, latent_heat_J: 7.8, loss_conductance_W_per_K: 0.023, sensor_time_constant_s: 1.8}
"""
"""A small robot as `twosr calibrate` could have fitted it: a quarter of the shipped robot's heat
capacity and latent heat, so it heats four times faster than the shipped model predicts."""
RIGID_GAINS = [0.5, 0.62, 0.68]
SOFT_GAINS = [0.45, 0.6]


# --- bad input: no emulator needed ------------------------------------------------------


def _run_folder(path: Path, *, header: str, rows: int) -> Path:
    path.mkdir()
    (path / "run.yaml").write_text("command: twosr run\n")
    (path / "scenario.yaml").write_text("name: x\ngoal: {configuration: [0, 0, 0, 0, 0]}\n")
    width = len(header.split(","))
    (path / "log.csv").write_text(
        header
        + "\n"
        + "".join(",".join([f"{0.05 * k}"] + ["20.0"] * (width - 1)) + "\n" for k in range(rows))
    )
    return path


FULL_HEADER = ",".join(
    ["time"]
    + [
        f"{name}[{k}]"
        for name, width in (
            ("believed_stiffness", 2),
            ("configuration", 5),
            ("fsm_state", 2),
            ("heater_duty", 2),
            ("sensor_temperature", 2),
            ("wheel_velocities", 4),
        )
        for k in range(width)
    ]
)


@pytest.mark.parametrize(
    "case, file, field",
    [
        ("not a folder", "not_a_run", "RUN_DIR"),
        ("no log", "no_log", "log.csv"),
        ("no thermal data", "no_thermal/log.csv", "sensor_temperature"),
        ("too few samples", "short/log.csv", "time"),
    ],
)
def test_twosr_calibrate_bad_input_is_one_clear_line(tmp_path, capsys, case, file, field):
    if case == "not a folder":
        (tmp_path / "not_a_run").write_text("x")
    elif case == "no log":
        folder = _run_folder(tmp_path / "no_log", header=FULL_HEADER, rows=40)
        (folder / "log.csv").unlink()
    elif case == "no thermal data":
        header = ",".join(
            c for c in FULL_HEADER.split(",") if not c.startswith("sensor_temperature")
        )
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
    """CALIBRATED_ROBOT with the figures the calibration records beside the fitted values."""
    params = load_params(data=CALIBRATED_ROBOT.replace("\n  ", "\n"))
    cal = params.calibration
    cal.runs = ["run_a"]
    cal.rigid_gains = list(RIGID_GAINS)
    cal.soft_gains = list(SOFT_GAINS)
    cal.mocap_position_std_m, cal.mocap_heading_std_rad, cal.mocap_curvature_std_per_m = (
        3e-4,
        0.02,
        0.6,
    )
    return params


def _faults_of_a_melt_and_solidify(scenario, physics: Params | None) -> list:
    """Segment 1 melted, held and solidified by a schedule, in a simulated station; the FSM's
    fault reasons at the end. ``physics`` replaces the simulated robot's gains and bridge."""
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

    from twosr_drake.diagrams.simulation import make_simulation_diagram, set_run_parameters
    from twosr_drake.stiffness import FsmState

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
    overlay = yaml.safe_dump({"params": {"thermal": to_plain(calibrated.thermal)}})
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
    reasons = _faults_of_a_melt_and_solidify(load_scenario(path), calibrated)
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
    np.testing.assert_allclose(rigid, RIGID_GAINS, rtol=0.05)
    soft = np.array([d.robot.efficiency.soft for d in draws])
    assert soft.min() >= min(SOFT_GAINS) and soft.max() <= max(SOFT_GAINS)
    capacity = np.mean([d.thermal.segments[0].heat_capacity_J_per_K for d in draws])
    assert capacity == pytest.approx(params.thermal.segments[0].heat_capacity_J_per_K, rel=0.05)
    # An explicit noise field wins; a twin that is off stays off.
    assert (
        calibrated_noise(dc.replace(measured, rigid_gains=[0.3, 0.3, 0.3]), params).rigid_gains
        == [0.3] * 3
    )
    assert not calibrated_noise(NoiseParams(), params).enabled
    # The simulated motion capture carries the measured scatter.
    scenario = Scenario(
        name="twin",
        params=params,
        noise=measured,
        goal=Goal(configuration=[0.1, 0.0, 0.0, 0.0, 0.0]),
    )
    diagram = make_simulation_diagram(scenario)
    mocap = diagram.GetSubsystemByName("mocap")
    vector = mocap.CreateDefaultContext().get_numeric_parameter(0).CopyToVector()
    values = dict(zip(MOCAP_PARAMETER_FIELDS, vector))
    assert values["mocap_position_std_m"] == pytest.approx(3e-4)
    assert values["mocap_heading_std_rad"] == pytest.approx(0.02)
    assert values["mocap_curvature_std_per_m"] == pytest.approx(0.6)
    # The preset's dropout probability is not a calibrated figure: it stays.
    assert values["mocap_dropout_probability"] == pytest.approx(
        measured.resolved().mocap_dropout_probability
    )
    assert math.isfinite(sum(vector))


def test_a_log_with_measurement_wall_times_is_read_on_the_robots_clock(tmp_path):
    # A host that stalled 0.8 s and raced to catch up: on its simulated axis (0.05 s rows)
    # the stall vanishes, on the measurements' wall clock it is there. Each measurement shows
    # in two rows; its sample is the first, with the duty of the row before (what was held
    # until it was taken).
    folder = _run_folder(
        tmp_path / "stalled", header=FULL_HEADER + ",measurement_wall_s[0]", rows=0
    )
    measured = [math.nan] + [0.1 * k + (0.8 if k >= 10 else 0.0) for k in range(30) for _ in (0, 1)]
    columns = FULL_HEADER.split(",")
    duty = columns.index("heater_duty[0]")
    rows = []
    for i, wall in enumerate(measured):
        row = [f"{0.05 * i}"] + ["20.0"] * (len(columns) - 1) + [repr(wall)]
        row[duty] = f"{i}"
        rows.append(",".join(row))
    (folder / "log.csv").write_text(
        FULL_HEADER + ",measurement_wall_s[0]\n" + "\n".join(rows) + "\n"
    )
    run = calibration.read_run(folder)
    assert run.wall_clock
    firsts = list(range(1, len(measured), 2))
    np.testing.assert_allclose(run.time_s, [measured[i] for i in firsts])
    assert np.max(np.diff(run.time_s)) == pytest.approx(0.9)
    assert run.heater_duty[:, 0].tolist() == [i - 1 for i in firsts]
