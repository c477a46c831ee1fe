"""The virtual robot on real transports: `twosr emulate` (a pty, NatNet over UDP on 127.0.0.1)
against the real pyserial port, the real NatNet client and `twosr run`.

The emulator's status file is the ground truth the tests judge by: the configuration it
integrates, the wheel speeds and heaters it runs, its watchdog. Every subprocess is stopped
by the fixture, killed if it does not stop.
"""

import json
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from twosr_drake.geometry import wrap_angle
from twosr_drake.hardware_interface.mocap import estimate_configuration
from twosr_drake.hardware_interface.natnet_source import NatNetMarkerSource
from twosr_drake.hardware_interface.recording import HOST_PARAMS
from twosr_drake.params import Params

TWOSR = [sys.executable, "-m", "twosr_drake.cli"]
START_TIMEOUT_S = 20.0


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


class Emulator:
    def __init__(self, tmp_path: Path, *args):
        self.status_path = tmp_path / "status.json"
        self.process = subprocess.Popen(
            TWOSR + ["emulate", "--status-file", str(self.status_path), *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        line = self.process.stdout.readline().strip()
        if not line.startswith("pty="):
            self.process.wait(5.0)
            raise AssertionError(f"emulator did not start: {self.process.stderr.read()}")
        pty, natnet, *multicast = line.split(" ")
        self.pty = pty[len("pty=") :]
        self.natnet = natnet[len("natnet=") :]
        self.multicast = multicast[0][len("multicast=") :] if multicast else None
        assert self.natnet.startswith("127.0.0.1:")
        _wait_for(lambda: self.status_path.exists(), 5.0)

    def status(self) -> dict:
        return json.loads(self.status_path.read_text())

    def stop(self):
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(5.0)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


def _wait_for(condition, timeout_s, period_s=0.01):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(period_s)
    raise AssertionError(f"condition not met within {timeout_s} s")


@pytest.fixture
def processes():
    started = []
    yield started
    for p in started:
        if isinstance(p, Emulator):
            p.stop()
        elif p.poll() is None:
            p.kill()
            p.wait()


def _emulator(processes, tmp_path, *args) -> Emulator:
    emulator = Emulator(tmp_path, *args)
    processes.append(emulator)
    return emulator


def _run(processes, emulator, scenario, out, *extra, verbosity=()):
    process = subprocess.Popen(
        TWOSR
        + [
            *verbosity,
            "run",
            str(scenario),
            "--port",
            emulator.pty,
            "--mocap",
            f"natnet://{emulator.natnet}",
            "--out",
            str(out),
            *extra,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    processes.append(process)
    return process


BENT = [0.05, -0.02, 0.3, 8.0, -5.0]

TOLERANT = [
    "--overrides",
    "params: {hardware: {watchdog_timeout_s: 1.0, mocap_timeout_s: 2.0, link_timeout_s: 2.0}}",
]
"""For the runs that must reach a goal: timeouts that ride out the scheduling stalls of a
loaded CI machine (the host and the emulator are real-time processes sharing it with the test
suite). The fault tests keep the defaults."""


def test_the_natnet_client_sees_the_emulated_robot_and_object(processes, tmp_path):
    scenario = _write(
        tmp_path / "s.yaml",
        f"""
name: bench
initial_configuration: {BENT}
goal: {{configuration: {BENT}}}
manipulandum: {{outline: [[-0.02, -0.02], [0.02, -0.02], [0.02, 0.02], [-0.02, 0.02]], pose: [0.3, 0.1, 0.7]}}
""",
    )
    emulator = _emulator(processes, tmp_path, "--scenario", str(scenario))
    params = Params()
    with NatNetMarkerSource.from_url(f"natnet://{emulator.natnet}", params.hardware) as source:
        _wait_for(lambda: source.frames_received > 60, 5.0)
        markers = source.poll()
        assert markers.shape == (params.hardware.natnet_bridge_markers, 3)
        truth = np.array(emulator.status()["configuration"])
        # Spline alone: the mocap module's tolerances for a 13 1/m jump.
        q = estimate_configuration(markers, params.hardware)
        assert np.abs(q[:2] - truth[:2]).max() < 1e-3
        assert abs(wrap_angle(q[2] - truth[2])) < 0.05
        assert np.abs(q[3:] - truth[3:]).max() < 1.0
        # With the layout the source knows: exact up to NatNet's float32 positions.
        q = estimate_configuration(
            markers,
            params.hardware,
            robot=params.robot,
            arc_fractions=source.marker_arc_fractions(),
        )
        assert np.abs(q[:2] - truth[:2]).max() < 1e-5
        assert abs(wrap_angle(q[2] - truth[2])) < 1e-3
        assert np.abs(q[3:] - truth[3:]).max() < 0.02
        np.testing.assert_allclose(source.object_pose(), [0.3, 0.1, 0.7], atol=1e-5)
        assert source.frame_rate_hz > 30.0  # Motive's default is 120 Hz
        assert source.age_s() < 0.5
        assert source.frames_incomplete == 0


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_the_natnet_client_receives_the_emulators_multicast_stream(processes, tmp_path):
    # A group and data port of this test's own, so parallel runs on the machine do not mix.
    rng = np.random.default_rng()
    group = f"239.255.{rng.integers(100, 200)}.{rng.integers(1, 250)}"
    port = _free_udp_port()
    emulator = _emulator(
        processes,
        tmp_path,
        "--scenario",
        str(
            _write(
                tmp_path / "s.yaml",
                f"""
name: bench
initial_configuration: {BENT}
goal: {{configuration: {BENT}}}
""",
            )
        ),
        "--natnet-multicast",
        f"{group}:{port}",
    )
    assert emulator.multicast == f"{group}:{port}"
    # Independent of the client: the frames are on the group (a plain socket that joined it).
    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
    listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    listener.bind((group, port))
    listener.setsockopt(
        socket.IPPROTO_IP,
        socket.IP_ADD_MEMBERSHIP,
        socket.inet_aton(group) + socket.inet_aton("127.0.0.1"),
    )
    listener.settimeout(START_TIMEOUT_S)
    with listener:
        packet, _ = listener.recvfrom(65536)
    assert int.from_bytes(packet[:2], "little") == 7  # NAT_FRAMEOFDATA
    params = Params()
    url = f"natnet://{emulator.natnet}?multicast={group}&data_port={port}"
    with NatNetMarkerSource.from_url(url, params.hardware) as source:
        assert source._client.use_multicast and source._client.data_port == port
        _wait_for(lambda: source.frames_received > 60, START_TIMEOUT_S)
        q = estimate_configuration(
            source.poll(),
            params.hardware,
            robot=params.robot,
            arc_fractions=source.marker_arc_fractions(),
        )
        truth = np.array(emulator.status()["configuration"])
        assert np.abs(q[:2] - truth[:2]).max() < 1e-5
        assert np.abs(q[3:] - truth[3:]).max() < 0.02
        assert source.frame_rate_hz > 30.0 and source.frames_incomplete == 0


@pytest.mark.parametrize("value", ["10.0.0.1:1511", "239.255.42.99", "239.255.42.99:0", "x:1511"])
def test_twosr_emulate_bad_multicast_is_a_clear_error(value):
    result = subprocess.run(
        TWOSR + ["emulate", "--natnet-multicast", value], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 2 and "--natnet-multicast" in result.stderr
    assert "Traceback" not in result.stderr


def _pose_scenario(tmp_path, goal, duration_s=30.0):
    return _write(
        tmp_path / "pose.yaml",
        f"""
name: bench_pose
initial_configuration: [0.0, 0.0, 0.0, 0.0, 0.0]
goal: {{configuration: {goal}}}
duration_s: {duration_s}
""",
    )


@pytest.mark.slow
@pytest.mark.parametrize("framing", [pytest.param("legacy", marks=pytest.mark.slow), "checked"])
def test_twosr_run_drives_a_pose_target_to_the_goal_through_the_pty_and_natnet(
    processes, tmp_path, framing
):
    goal = [0.15, 0.05, 0.4, 0.0, 0.0]
    emulator = _emulator(processes, tmp_path, "--noise", "mocap=0.0005,slip=0.05,seed=3")
    run = _run(
        processes,
        emulator,
        _pose_scenario(tmp_path, goal),
        tmp_path / "out",
        "--framing",
        framing,
        "--arm",
        *TOLERANT,
    )
    stdout, stderr = run.communicate(timeout=180)
    assert run.returncode == 0, stderr
    truth = np.array(emulator.status()["configuration"])
    control = Params().control
    # The emulator's own integration, not the host's estimate, is at the goal: within the
    # controller's tolerances plus what 0.5 mm of marker noise moves the estimate.
    assert np.hypot(*(truth[:2] - goal[:2])) < control.position_tolerance_m + 0.002
    assert abs(wrap_angle(truth[2] - goal[2])) < control.angle_tolerance_rad + 0.02
    assert emulator.status()["wheel_speeds_rad_s"] == [0.0] * 4  # stop frame last
    assert emulator.status()["framing"] == framing
    log = (tmp_path / "out" / "log.csv").read_text().splitlines()
    assert len(log) > 10 and log[0].startswith("time,")
    summary = (tmp_path / "out" / "summary.md").read_text()
    assert "goal_reached" in summary
    assert "0 CRC errors" in summary and "0 without the full marker layout" in summary
    # The summary of `twosr simulate`: final error with units against the tolerances, the
    # clearance, and every file of the run folder linked.
    assert "final error: position" in summary and "mm (tolerance" in summary
    assert "minimum clearance of the footprint, wheels included" in summary
    present = {p.name for p in (tmp_path / "out").iterdir()} - {".twosr.lock"}
    assert {
        "log.csv",
        "log.npz",
        "run.mcap",
        "scenario.yaml",
        "run.yaml",
        "trajectory.png",
        "overview.png",
        "thermal.png",
    } <= present
    # A run on the robot ran on one clock: its summary says wall time, not simulated time.
    assert "wall time of the run on the robot" in summary and "simulated" not in summary
    assert all(f"]({name})" in summary for name in present), "summary.md lists every file"
    assert f"{goal[0]:.4f}" in summary  # the goal row of the configuration table
    assert "goal_reached after" in stdout  # the result line, through logging
    # The log ends on the measurement the run stopped on (the goal check's), not a period before.
    from twosr_drake.diagrams.simulation import SimulationLog

    final = SimulationLog.load(tmp_path / "out" / "log.npz").configuration[-1]
    assert np.hypot(*(final[:2] - goal[:2])) < control.position_tolerance_m


@pytest.mark.parametrize("verbosity", [(), ("-q",)])
def test_twosr_run_without_arm_does_not_move_the_robot(processes, tmp_path, verbosity):
    emulator = _emulator(processes, tmp_path)
    run = _run(
        processes,
        emulator,
        _pose_scenario(tmp_path, [0.15, 0.0, 0.0, 0.0, 0.0]),
        tmp_path / "out",
        "--framing",
        "checked",
        verbosity=verbosity,
    )
    stdout, stderr = run.communicate(timeout=120)
    assert run.returncode == 2 and "--arm" in stderr
    # The check's result line is a log line: -q leaves only the error.
    assert ("temperatures arriving" in stdout) == (verbosity == ())
    status = emulator.status()
    assert status["wheel_speeds_rad_s"] == [0.0] * 4 and not status["armed"]
    assert status["configuration"] == [0.0] * 5


def _wait_driving(emulator, run):
    def driving():
        if run.poll() is not None:
            raise AssertionError(f"twosr run ended early ({run.returncode}): {run.stderr.read()}")
        return max(abs(w) for w in emulator.status()["wheel_speeds_rad_s"]) > 0.5

    _wait_for(driving, 60.0)


FAR_GOAL = [0.2, 0.3, 0.0, 0.0, 0.0]
"""Several seconds of driving at the MPC's speeds, inside the default workspace."""


def _driving_run(processes, tmp_path, framing):
    """The emulator and a `twosr run` toward FAR_GOAL, returned once the wheels turn."""
    emulator = _emulator(processes, tmp_path)
    run = _run(
        processes,
        emulator,
        _pose_scenario(tmp_path, FAR_GOAL),
        tmp_path / "out",
        "--framing",
        framing,
        "--arm",
    )
    _wait_driving(emulator, run)
    return emulator, run


def test_sigkill_of_the_host_stops_wheels_and_heaters_within_the_watchdog(processes, tmp_path):
    params = Params()
    emulator, run = _driving_run(processes, tmp_path, "checked")
    time.sleep(2.0)
    run.send_signal(signal.SIGKILL)
    killed_at = time.monotonic()
    run.wait()
    _wait_for(lambda: emulator.status()["watchdog_tripped_s"] is not None, 2.0)
    status = emulator.status()
    assert status["wheel_speeds_rad_s"] == [0.0] * 4 and status["heaters_on"] == [False, False]
    assert not status["armed"]
    hw = params.hardware
    assert status["watchdog_tripped_s"] - killed_at <= hw.watchdog_timeout_s + hw.control_period_s
    # It stays stopped: no arm frame comes.
    time.sleep(0.3)
    assert emulator.status()["wheel_speeds_rad_s"] == [0.0] * 4
    # The incremental log survived the crash: the run drove for 2 s at least (real time),
    # so at most the last flush period is missing.
    from twosr_drake.diagrams.simulation import LOG_FLUSH_S

    rows = (tmp_path / "out" / "log.csv").read_text().splitlines()
    assert float(rows[-1].split(",")[0]) >= 2.0 - LOG_FLUSH_S - hw.control_period_s


@pytest.mark.slow
def test_sigterm_stops_the_robot_with_a_stop_frame_and_writes_the_report(processes, tmp_path):
    emulator, run = _driving_run(processes, tmp_path, "checked")
    run.send_signal(signal.SIGTERM)
    seen = []
    _wait_for(
        lambda: seen.append(emulator.status()) or seen[-1]["wheel_speeds_rad_s"] == [0.0] * 4, 1.0
    )
    # Stopped by the host's stop frame, not by the watchdog: in the first snapshot with the
    # wheels at zero the watchdog has not tripped.
    assert seen[-1]["watchdog_tripped_s"] is None
    stdout, stderr = run.communicate(timeout=120)
    assert run.returncode == 4, stderr
    assert "stopped" in (tmp_path / "out" / "summary.md").read_text()
    assert (tmp_path / "out" / "log.npz").exists()


@pytest.mark.slow
def test_with_the_legacy_framing_a_killed_host_leaves_the_robot_driving(processes, tmp_path):
    # What the README warns about: the public firmware has no watchdog.
    emulator, run = _driving_run(processes, tmp_path, "legacy")
    run.send_signal(signal.SIGKILL)
    run.wait()
    time.sleep(0.5)
    assert max(abs(w) for w in emulator.status()["wheel_speeds_rad_s"]) > 0.5


@pytest.mark.slow
def test_unplugging_the_serial_link_latches_a_fault_and_keeps_the_log(processes, tmp_path):
    emulator, run = _driving_run(processes, tmp_path, "checked")
    time.sleep(1.2)  # one incremental flush at least
    emulator.process.send_signal(signal.SIGUSR1)  # the pty closes
    stdout, stderr = run.communicate(timeout=120)
    assert run.returncode == 4
    assert "LINK_LOST" in stdout
    assert "stop frame" in stderr  # attempted, and failed: the cable is gone
    summary = (tmp_path / "out" / "summary.md").read_text()
    assert "LINK_LOST" in summary and "hardware_fault" in summary
    rows = (tmp_path / "out" / "log.csv").read_text().splitlines()
    assert len(rows) > 20


@pytest.mark.slow
def test_twosr_run_drives_a_reshape_target_to_the_goal_in_real_time(processes, tmp_path):
    # The small robot of the calibration bench (recording.HOST_PARAMS: a quarter of the
    # shipped heat capacity and latent heat, its FSM's thresholds and monitor bounds), for the
    # emulator and the host alike: the same melt, bend and solidify through the pty and NatNet,
    # in about a quarter of the wall clock (the shipped robot melts from 60 degC in ~10 s and
    # solidifies back to 53 degC in ~50 s). The emulator starts warm from the scenario's
    # initial temperatures. The last shaping commands bend segment 1 by ~1.5 1/m per period,
    # so a loop acting on a measurement one period old ends ~1.5 1/m past the target (as it
    # did before the interface measured at the controllers' instant); what is left is the
    # controllers' computing time between measuring and sending (0.2-0.4 1/m measured, on
    # 1-2 loaded cores).
    goal = [0.0, 0.0, 0.0, 8.0, 0.0]
    scenario = _write(
        tmp_path / "reshape.yaml",
        f"""
name: bench_reshape
initial_configuration: [0.0, 0.0, 0.0, 0.0, 0.0]
initial_temperatures_degC: [60.0, 60.0]
goal: {{configuration: {goal}}}
duration_s: 150.0
params:{HOST_PARAMS}""",
    )
    emulator = _emulator(processes, tmp_path, "--scenario", str(scenario))
    run = _run(
        processes, emulator, scenario, tmp_path / "out", "--framing", "checked", "--arm", *TOLERANT
    )
    stdout, stderr = run.communicate(timeout=300)
    assert run.returncode == 0, stderr
    status = emulator.status()
    truth = np.array(status["configuration"])
    control = Params().control
    # Judged on the emulator's integration: segment 1 bent to the target within the
    # controller's shape tolerance, rigid again, the pose kept.
    assert abs(truth[3] - goal[3]) < control.shape_tolerance_per_m
    assert abs(truth[4]) < control.shape_tolerance_per_m
    assert status["stiffness"] == [0.0, 0.0]
    assert np.hypot(*truth[:2]) < control.position_tolerance_m
    assert abs(wrap_angle(truth[2])) < control.angle_tolerance_rad
    assert "goal_reached" in (tmp_path / "out" / "summary.md").read_text()


@pytest.mark.parametrize(
    "args, field",
    [
        (["--port", "/dev/null-no-such-port", "--mocap", "natnet://127.0.0.1:1"], "--port"),
        (["--port", "loop://", "--mocap", "http://127.0.0.1"], "--mocap"),
        (["--port", "loop://", "--mocap", "natnet://127.0.0.1:1?unicast=1"], "--mocap"),
    ],
)
def test_twosr_run_bad_port_or_mocap_is_a_clear_error(tmp_path, capsys, args, field):
    from twosr_drake.cli import main

    scenario = _pose_scenario(tmp_path, [0.1, 0.0, 0.0, 0.0, 0.0])
    assert main(["run", str(scenario), *args, "--out", str(tmp_path / "out")]) == 2
    assert field in capsys.readouterr().err


def test_twosr_emulate_bad_noise_is_a_clear_error(tmp_path):
    result = subprocess.run(
        TWOSR + ["emulate", "--noise", "slip=2"], capture_output=True, text=True, timeout=60
    )
    assert (
        result.returncode == 2 and "--noise" in result.stderr and "Traceback" not in result.stderr
    )


@pytest.mark.slow
def test_a_stalled_host_finds_the_robot_stopped_by_its_watchdog_and_latches_a_fault(
    processes, tmp_path
):
    # SIGSTOP for longer than the watchdog timeout: the LUs stop and disarm; when the host
    # resumes, their status frame makes it latch FIRMWARE_WATCHDOG instead of commanding a
    # robot that no longer listens.
    emulator, run = _driving_run(processes, tmp_path, "checked")
    run.send_signal(signal.SIGSTOP)
    _wait_for(lambda: emulator.status()["watchdog_tripped_s"] is not None, 2.0)
    run.send_signal(signal.SIGCONT)
    stdout, stderr = run.communicate(timeout=120)
    assert run.returncode == 4
    assert "FIRMWARE_WATCHDOG" in stdout
    assert emulator.status()["wheel_speeds_rad_s"] == [0.0] * 4


@pytest.mark.slow
def test_with_the_legacy_framing_a_stalled_host_reports_the_stall(processes, tmp_path):
    # No firmware watchdog: during a 1 s SIGSTOP the robot drives on. Resuming, the host
    # latches HOST_STALLED (it used to report the mocap estimate's leap, MOCAP_IMPLAUSIBLE
    # "jumped 0.022 m in 0.030 s", measured on its poll times).
    emulator, run = _driving_run(processes, tmp_path, "legacy")
    run.send_signal(signal.SIGSTOP)
    time.sleep(1.0)
    run.send_signal(signal.SIGCONT)
    stdout, stderr = run.communicate(timeout=120)
    assert run.returncode == 4
    assert "HOST_STALLED" in stdout and "MOCAP_IMPLAUSIBLE" not in stdout
    assert emulator.status()["wheel_speeds_rad_s"] == [0.0] * 4
