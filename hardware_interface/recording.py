"""Record a ``twosr run`` folder against the virtual robot (``twosr emulate``) of a known robot.

The robot's truth is a scenario file for the emulator (its ``params:`` are the robot's
physics, its initial configuration and temperatures where the robot starts); the host runs a
second scenario with the parameters it believes. What ``twosr calibrate`` should recover is
then known exactly. Used by the calibration tests and ``benchmarks/calibration.py``.
"""

from __future__ import annotations

import signal
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

TWOSR = (sys.executable, "-m", "twosr_drake.cli")

STOP_TIMEOUT_S = 10.0
"""The emulator gets this long to stop on SIGTERM before it is killed."""


HOST_PARAMS = """
  hardware: {watchdog_timeout_s: 2.0, mocap_timeout_s: 3.0, link_timeout_s: 3.0}
  fsm: {solidify_threshold_degC: 60.0, observer_gate_K: 12.2, observer_residual_bound_K: 12.7,
        flexible_max_unheated_s: 17.7, melt_max_heating_s: 23.5}
  thermal:
    segments:
    - {heat_capacity_J_per_K: 1.2, latent_heat_J: 6.0, loss_conductance_W_per_K: 0.03, sensor_time_constant_s: 1.5}
    - {heat_capacity_J_per_K: 1.3, latent_heat_J: 7.0, loss_conductance_W_per_K: 0.025, sensor_time_constant_s: 1.5}
"""
"""What the host believes: the small robot's model. Its thermal monitor accepts the same robots
as the shipped one's (model_error_fraction 0.15, not relaxed): the four numbers the monitor
derives from its honest envelope are this robot's own (``benchmarks/thermal_envelope.py
--small-robot``: worst residual 11.5 K, unheated stretch 16.8 s, melt 22.3 s, plus 5 %): it
heats four times as fast as the shipped robot, so the same 15 % error leaves about three
times the residual. The monitor and the fit time the robot by the wall clock of each
measurement (``measurement_wall_s``), so a host that falls behind real time raises no
alarm; the generous hardware timeouts ride out the longer stalls of a loaded machine.
Shared by tests/hardware_interface/test_calibration_bench.py and benchmarks/calibration.py."""


def record_emulated_run(
    robot_scenario: Path,
    host_scenario: Path,
    out: Path,
    *,
    emulator_args: Sequence[str] = (),
    run_args: Sequence[str] = (),
    timeout_s: float = 600.0,
) -> subprocess.CompletedProcess:
    """Start ``twosr emulate`` for the robot, drive it with an armed ``twosr run`` (checked
    framing) into ``out``, stop the emulator; returns the finished ``twosr run``.

    Args:
        robot_scenario: the emulator's scenario (the robot's true parameters and start).
        host_scenario: the scenario ``twosr run`` runs (the parameters the host believes).
        out: the run folder.
        emulator_args: more ``twosr emulate`` options (e.g. ``--noise mocap=0.0005``).
        run_args: more ``twosr run`` options.
        timeout_s: longest wall time of the run.

    Raises:
        RuntimeError: the emulator did not start (its error output in the message).
    """
    emulator = subprocess.Popen(
        [*TWOSR, "emulate", "--scenario", str(robot_scenario), *emulator_args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    stdout, stderr = emulator.stdout, emulator.stderr
    assert stdout is not None and stderr is not None, "both are pipes"
    try:
        fields: dict[str, str] = {}
        for item in stdout.readline().split():
            key, value = item.split("=", 1)
            fields[key] = value
        if "pty" not in fields or "natnet" not in fields:
            emulator.wait(STOP_TIMEOUT_S)
            raise RuntimeError(f"twosr emulate did not start: {stderr.read()}")
        return subprocess.run(
            [
                *TWOSR,
                "run",
                str(host_scenario),
                "--port",
                fields["pty"],
                "--mocap",
                f"natnet://{fields['natnet']}",
                "--out",
                str(out),
                "--framing",
                "checked",
                "--arm",
                *run_args,
            ],
            capture_output=True,
            text=True,
            timeout=timeout_s,
        )
    finally:
        if emulator.poll() is None:
            emulator.send_signal(signal.SIGTERM)
            try:
                emulator.wait(STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                emulator.kill()
                emulator.wait()
        stdout.close()
        stderr.close()
