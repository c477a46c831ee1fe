"""LUHardwareInterface alone: fixed inputs, a FakeLU on a loopback line, replayed markers.

The wall clock is a fake advanced by the test, one control period per step, so the watchdog
ages are exact. Each step: the fake LU reads what arrived and answers temperatures, the
interface runs its periodic update once, the fake LU decodes the frame it was sent.
"""

import logging

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from twosr_drake.geometry import segment_point
from twosr_drake.hardware_interface.link import FakeLU, LULink, loopback_pair
from twosr_drake.hardware_interface.mocap import ReplayMarkerSource, estimate_configuration
from twosr_drake.hardware_interface.protocol import make_framing
from twosr_drake.hardware_interface.safety import HardwareFault
from twosr_drake.kinematics import StiffnessMode, wheel_map
from twosr_drake.params import Params
from twosr_drake.systems.hardware_station_interface import LUHardwareInterface

Q_TRUE = np.array([0.12, -0.05, 0.4, 6.0, -4.0])
U = np.array([0.02, 0.01, 0.1, 0.01, -0.015])


def _markers(q, params):
    length = params.robot.segment_length_m
    ell = np.array([length, 2 * length / 3, length / 3])
    world = np.vstack(
        [segment_point(q, 1, ell, params.robot), segment_point(q, 2, ell[::-1], params.robot)]
    )
    return np.column_stack([-world[:, 0], np.zeros(len(world)), world[:, 1]])


class Rig:
    def __init__(
        self,
        *,
        framing="legacy",
        temperatures=(30.0, 30.0),
        mocap_frames=1000,
        u=U,
        duty=(0.0, 0.0),
        make_marker_source=None,
    ):
        self.params = Params()
        self.params.hardware.framing = framing
        self.period = self.params.hardware.control_period_s
        self.now = 0.0
        host, robot = loopback_pair()
        self.link = LULink(
            host,
            make_framing(framing),
            wheel_speed_clip_rad_s=self.params.robot.wheel_speed_clip_rad_s,
        )
        self.lu = FakeLU(robot, make_framing(framing), temperatures_degC=temperatures)
        self.frame = _markers(Q_TRUE, self.params)
        markers = (
            ReplayMarkerSource([self.frame] * mocap_frames)
            if make_marker_source is None
            else make_marker_source(self.frame)
        )
        self.system = LUHardwareInterface(self.params, self.link, markers, clock=lambda: self.now)
        self.simulator = Simulator(self.system)
        self.context = self.simulator.get_mutable_context()
        self.set_inputs(u, duty)
        self.simulator.Initialize()
        self.steps = 0
        self.clock_lag_s = 0.0  # a host stall: the wall clock ahead of simulated time

    def set_inputs(self, u, duty):
        self.system.GetInputPort("velocity_command").FixValue(self.context, np.asarray(u, float))
        self.system.GetInputPort("heater_duty").FixValue(self.context, np.asarray(duty, float))

    def step(self):
        """One control period; returns the command the fake LU received in it."""
        self.lu.step()
        self.now = self.steps * self.period + self.clock_lag_s
        # The update at t = k * period runs inside the AdvanceTo that passes it.
        self.simulator.AdvanceTo((self.steps + 0.5) * self.period)
        self.steps += 1
        sent = self.lu.answering
        self.lu.answering = False
        new = self.lu.step()
        self.lu.answering = sent
        assert len(new) == 1
        return new[0]

    def output(self, name):
        return self.system.GetOutputPort(name).Eval(self.context)

    def fault(self):
        return HardwareFault(int(self.output("fault")[0]))


def _assert_safe(rig, command):
    np.testing.assert_array_equal(command.wheel_speeds_rad_s, [0.0, 0.0, 0.0, 0.0])
    assert command.stiffness == (0, 0)
    if command.heater_duty is not None:
        np.testing.assert_array_equal(command.heater_duty, [0.0, 0.0])
    np.testing.assert_array_equal(rig.output("wheel_velocities"), np.zeros(4))


def test_ports_and_no_direct_feedthrough():
    rig = Rig()
    system = rig.system
    inputs = {system.get_input_port(i).get_name() for i in range(system.num_input_ports())}
    outputs = {system.get_output_port(i).get_name() for i in range(system.num_output_ports())}
    assert inputs == {"velocity_command", "heater_duty"}
    assert outputs == {
        "configuration",
        "wheel_velocities",
        "sensor_temperature",
        "fault",
        "measurement_wall_s",
    }
    assert not system.HasAnyDirectFeedthrough()


def test_measurement_wall_s_is_the_clock_of_the_latest_measurement():
    # What the thermal monitor and the calibration time the robot by: the wall clock (here
    # the rig's), counted from the initialization, not the simulated time.
    rig = Rig()
    assert np.isnan(rig.output("measurement_wall_s")[0])
    rig.step()
    rig.step()
    assert rig.output("measurement_wall_s")[0] == pytest.approx(rig.period)
    rig.clock_lag_s = 0.7  # the host stalled 0.7 s
    rig.step()
    assert rig.output("measurement_wall_s")[0] == pytest.approx(2 * rig.period + 0.7)


def test_wheel_speeds_are_the_wheel_map_of_the_estimated_configuration():
    rig = Rig(temperatures=(30.0, 30.0))
    command = rig.step()
    q_est = estimate_configuration(rig.frame, rig.params.hardware)
    np.testing.assert_allclose(rig.output("configuration"), q_est, atol=1e-12)
    # And close to the truth, within the mocap module's stated tolerances for a 10 1/m jump.
    assert np.all(np.abs(rig.output("configuration") - Q_TRUE) < [1e-3, 1e-3, 0.04, 0.7, 0.7])
    expected = wheel_map(q_est, StiffnessMode.RIGID, rig.params.robot) @ U
    assert np.max(np.abs(expected)) > 0.5
    np.testing.assert_allclose(rig.output("wheel_velocities"), expected, atol=1e-12)
    # The legacy wire carries 3 decimals.
    np.testing.assert_allclose(command.wheel_speeds_rad_s, expected, atol=5e-4)
    np.testing.assert_allclose(rig.output("sensor_temperature"), [30.0, 30.0])
    assert rig.fault() == HardwareFault.NONE


def test_stiffness_estimate_follows_the_fsm_hysteresis():
    rig = Rig()
    q_est = estimate_configuration(rig.frame, rig.params.hardware)
    # Segment 1 heats past 62 degC and cools to 53 degC; segment 2 stays hot (flexible).
    # Expected modes written from the thresholds: flexible once >= 62, rigid once <= 53.
    sequence = [
        ((30.0, 70.0), StiffnessMode.TAIL_SOFT),
        ((61.9, 70.0), StiffnessMode.TAIL_SOFT),
        ((62.0, 70.0), StiffnessMode.BOTH_SOFT),
        ((55.0, 60.0), StiffnessMode.BOTH_SOFT),
        ((53.0, 60.0), StiffnessMode.TAIL_SOFT),
        ((58.0, 53.0), StiffnessMode.RIGID),
    ]
    for temperatures, mode in sequence:
        rig.lu.temperatures_degC = list(temperatures)
        command = rig.step()
        expected = wheel_map(q_est, mode, rig.params.robot) @ U
        np.testing.assert_allclose(
            rig.output("wheel_velocities"),
            expected,
            atol=1e-12,
            err_msg=f"{temperatures} should drive as {mode.name}",
        )
        np.testing.assert_allclose(command.wheel_speeds_rad_s, expected, atol=5e-4)


@pytest.mark.parametrize("framing", ["legacy", "checked"])
def test_heat_wanted_is_sent_as_target_stiffness_and_duty(framing):
    rig = Rig(framing=framing, duty=(0.4, 0.0))
    command = rig.step()
    assert command.stiffness == (1, 0)
    if framing == "checked":
        np.testing.assert_allclose(command.heater_duty, [0.4, 0.0], rtol=1e-6)
    rig.set_inputs(U, (0.0, 1.7))
    command = rig.step()
    assert command.stiffness == (0, 1)
    if framing == "checked":
        np.testing.assert_allclose(command.heater_duty, [0.0, 1.0])


def test_nothing_moves_before_every_input_has_arrived():
    rig = Rig(mocap_frames=0, duty=(1.0, 1.0))
    command = rig.step()
    _assert_safe(rig, command)
    assert rig.fault() == HardwareFault.NONE
    np.testing.assert_allclose(rig.output("sensor_temperature"), [30.0, 30.0])


def _run_until_fault(rig, age_of, timeout, code, caplog):
    """Step until the watchdog trips; it must trip in the first period its input is too old."""
    healthy = rig.step()
    assert np.max(np.abs(healthy.wheel_speeds_rad_s)) > 0.5
    while True:
        command = rig.step()
        age = age_of(rig)
        if age < timeout - 1e-9:
            assert rig.fault() == HardwareFault.NONE, f"tripped early at age {age}"
            assert np.max(np.abs(command.wheel_speeds_rad_s)) > 0.5
            continue
        if age > timeout + 1e-9:
            assert rig.fault() == code
            _assert_safe(rig, command)
            break
        if rig.fault() == code:  # exactly at the timeout: either is acceptable
            _assert_safe(rig, command)
            break
    assert any(
        code.name in record.getMessage() and record.levelno == logging.ERROR
        for record in caplog.records
    )
    return command


def _assert_latched(rig, code):
    for _ in range(3):
        _assert_safe(rig, rig.step())
        assert rig.fault() == code
    assert rig.system.GetFault(rig.context) == code
    assert rig.system.GetFaultReason(rig.context)


@pytest.mark.parametrize("framing", ["legacy", "checked"])
def test_lost_link_stops_the_robot_and_latches(framing, caplog):
    rig = Rig(framing=framing, duty=(0.5, 0.5))
    rig.step()
    rig.lu.answering = False
    silent_since = rig.now
    _run_until_fault(
        rig,
        lambda r: r.now - silent_since,
        rig.params.hardware.link_timeout_s,
        HardwareFault.LINK_LOST,
        caplog,
    )
    assert "temperature" in rig.system.GetFaultReason(rig.context)
    rig.lu.answering = True
    _assert_latched(rig, HardwareFault.LINK_LOST)


def test_stale_mocap_stops_the_robot_and_latches(caplog):
    rig = Rig(mocap_frames=3, duty=(0.5, 0.0))
    for _ in range(2):
        rig.step()
    last_frame_at = rig.now + rig.period  # the third and last frame arrives next step
    _run_until_fault(
        rig,
        lambda r: r.now - last_frame_at,
        rig.params.hardware.mocap_timeout_s,
        HardwareFault.MOCAP_STALE,
        caplog,
    )
    assert "motion-capture" in rig.system.GetFaultReason(rig.context)
    _assert_latched(rig, HardwareFault.MOCAP_STALE)


@pytest.mark.parametrize("framing", ["legacy", "checked"])
def test_over_temperature_stops_the_robot_in_the_same_period(framing, caplog):
    rig = Rig(framing=framing, duty=(1.0, 0.0))
    assert rig.step().stiffness == (1, 0)
    rig.lu.temperatures_degC = [rig.params.fsm.max_temperature_degC + 0.5, 40.0]
    _assert_safe(rig, rig.step())
    assert rig.fault() == HardwareFault.OVER_TEMPERATURE
    assert "segment 1" in rig.system.GetFaultReason(rig.context)
    assert any("OVER_TEMPERATURE" in r.getMessage() for r in caplog.records)
    rig.lu.temperatures_degC = [40.0, 40.0]
    _assert_latched(rig, HardwareFault.OVER_TEMPERATURE)


@pytest.mark.parametrize(
    "u, duty",
    [
        ([np.nan, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0]),
        ([0.0, 0.0, 0.0, 0.0, np.inf], [0.0, 0.0]),
        (U, [np.nan, 0.0]),
    ],
)
def test_non_finite_command_stops_the_robot_in_the_same_period(u, duty, caplog):
    rig = Rig(duty=(0.5, 0.5))
    rig.step()
    rig.set_inputs(u, duty)
    _assert_safe(rig, rig.step())
    assert rig.fault() == HardwareFault.COMMAND_NOT_FINITE
    assert any("COMMAND_NOT_FINITE" in r.getMessage() for r in caplog.records)
    rig.set_inputs(U, (0.5, 0.5))
    _assert_latched(rig, HardwareFault.COMMAND_NOT_FINITE)


def test_unreadable_temperature_stops_the_robot(caplog):
    rig = Rig(duty=(0.5, 0.5))
    rig.step()
    rig.lu.temperatures_degC = [40.0, float("nan")]
    _assert_safe(rig, rig.step())
    assert rig.fault() == HardwareFault.SENSOR_INVALID
    assert "segment 2" in rig.system.GetFaultReason(rig.context)


def test_a_failing_port_latches_a_lost_link(caplog):
    rig = Rig()
    rig.step()
    rig.link.close()
    rig.now = rig.steps * rig.period
    rig.simulator.AdvanceTo((rig.steps + 0.5) * rig.period)
    assert rig.fault() == HardwareFault.LINK_LOST
    np.testing.assert_array_equal(rig.output("wheel_velocities"), np.zeros(4))
    assert "failed" in rig.system.GetFaultReason(rig.context)


def test_send_stop_sends_the_safe_frame():
    rig = Rig(duty=(1.0, 1.0))
    rig.step()
    rig.system.SendStop()
    (command,) = rig.lu.step()
    np.testing.assert_array_equal(command.wheel_speeds_rad_s, np.zeros(4))
    assert command.stiffness == (0, 0)


class _BrokenMarkerSource(ReplayMarkerSource):
    """A live source whose driver dies after a few good frames."""

    def __init__(self, frame, good_frames):
        super().__init__([frame] * good_frames)
        self._left = good_frames

    def poll(self):
        if self._left == 0:
            raise OSError("NatNet socket closed")
        self._left -= 1
        return super().poll()


def test_a_crashing_marker_source_stops_the_robot_in_the_same_period(caplog):
    rig = Rig(duty=(0.5, 0.0), make_marker_source=lambda frame: _BrokenMarkerSource(frame, 2))
    for _ in range(2):
        assert rig.fault() == HardwareFault.NONE
        rig.step()
    _assert_safe(rig, rig.step())
    assert rig.fault() == HardwareFault.MOCAP_FAILED
    assert "NatNet socket closed" in rig.system.GetFaultReason(rig.context)
    _assert_latched(rig, HardwareFault.MOCAP_FAILED)


class _ScriptedMarkerSource(ReplayMarkerSource):
    """Frames from a list; each entry is a frame (any object) or None for no new frame."""

    def __init__(self, frames):
        super().__init__([])
        self._script = list(frames)

    def poll(self):
        return self._script.pop(0) if self._script else None


def _shifted(frame, dx_world_m):
    moved = np.array(frame, dtype=float)
    moved[:, 0] -= dx_world_m  # world x = -X_motive
    return moved


@pytest.mark.parametrize("jump_m", [1.0, 0.08])
def test_an_impossible_mocap_jump_latches_mocap_implausible(jump_m, caplog):
    # 0.08 m in one period is over twice what the wheels can drive (0.15 m/s * 0.1 s = 15 mm).
    rig = Rig(make_marker_source=lambda f: _ScriptedMarkerSource([f, f, _shifted(f, jump_m), f]))
    q_before = None
    for _ in range(2):
        rig.step()
        q_before = rig.output("configuration").copy()
    assert rig.fault() == HardwareFault.NONE
    _assert_safe(rig, rig.step())
    assert rig.fault() == HardwareFault.MOCAP_IMPLAUSIBLE
    assert "jumped" in rig.system.GetFaultReason(rig.context)
    # The impossible estimate is not used.
    np.testing.assert_allclose(rig.output("configuration"), q_before)
    assert any("MOCAP_IMPLAUSIBLE" in r.getMessage() for r in caplog.records)


def test_a_move_the_wheels_can_drive_is_accepted():
    # 10 mm per period (0.1 m/s, below the 0.15 m/s rim speed), and a 30 mm move after two
    # frames were missed (three periods): both plausible.
    rig = Rig(
        make_marker_source=lambda f: _ScriptedMarkerSource(
            [f, _shifted(f, 0.01), None, None, _shifted(f, 0.04)]
        )
    )
    for _ in range(5):
        rig.step()
        assert rig.fault() == HardwareFault.NONE
    assert rig.output("configuration")[0] == pytest.approx(
        estimate_configuration(rig.frame, rig.params.hardware)[0] + 0.04, abs=1e-9
    )


def test_a_ragged_marker_array_is_rejected_without_aborting_the_run(caplog):
    ragged = [[0.0, 0.0, 0.0], [0.1, 0.0], [0.2, 0.0, 0.1, 5.0]]
    rig = Rig(make_marker_source=lambda f: _ScriptedMarkerSource([f, ragged, f, f]))
    for _ in range(4):
        rig.step()
    assert rig.fault() == HardwareFault.NONE
    assert any("rejected" in r.getMessage() for r in caplog.records)


def test_a_huge_finite_command_latches_instead_of_raising(caplog):
    rig = Rig()
    rig.step()
    rig.set_inputs([1e307, 0.0, 0.0, 0.0, 1e307], (0.0, 0.0))
    _assert_safe(rig, rig.step())
    assert rig.fault() == HardwareFault.COMMAND_NOT_FINITE
    _assert_latched(rig, HardwareFault.COMMAND_NOT_FINITE)


class _CorruptLink:
    """A link whose driver returns a reading of a segment that does not exist."""

    def __init__(self, link):
        self._link = link
        self.sent = []

    def poll(self):
        readings = self._link.poll()
        return readings + [type(readings[0])(7, 40.0)] if readings else readings

    def send(self, command):
        self.sent.append(command)
        self._link.send(command)


def test_an_exception_inside_the_update_latches_update_failed_and_stops(caplog):
    rig = Rig()
    corrupt = _CorruptLink(rig.link)
    rig.system._link = corrupt  # the driver misbehaves after the system was built
    rig.lu.step()
    rig.now = 0.0
    rig.simulator.AdvanceTo(0.5 * rig.period)  # must not raise
    assert rig.fault() == HardwareFault.UPDATE_FAILED
    assert "IndexError" in rig.system.GetFaultReason(rig.context)
    _assert_safe(rig, corrupt.sent[-1])
    assert any("UPDATE_FAILED" in r.getMessage() for r in caplog.records)


def test_readings_waiting_before_the_start_are_the_outputs_from_t0():
    # twosr run waits for telemetry before Initialize, so the FSM's thermal monitor starts on
    # the robot's temperature and not on the ambient stand-in.
    params = Params()
    host, robot = loopback_pair()
    link = LULink(
        host, make_framing("legacy"), wheel_speed_clip_rad_s=params.robot.wheel_speed_clip_rad_s
    )
    lu = FakeLU(robot, make_framing("legacy"), temperatures_degC=(56.5, 54.0))
    assert not link.wait_for_telemetry(0.05)  # nothing sent yet
    lu.step()
    assert link.wait_for_telemetry(0.5)
    system = LUHardwareInterface(params, link, ReplayMarkerSource([]), clock=lambda: 0.0)
    context = system.CreateDefaultContext()
    system.GetInputPort("velocity_command").FixValue(context, U)
    system.GetInputPort("heater_duty").FixValue(context, [0.0, 0.0])
    simulator = Simulator(system, context)
    simulator.Initialize()
    np.testing.assert_allclose(
        system.GetOutputPort("sensor_temperature").Eval(context), [56.5, 54.0]
    )


def test_a_tripped_firmware_watchdog_latches_firmware_watchdog(caplog):
    from twosr_drake.hardware_interface.protocol import FirmwareStatus, encode_checked_status

    rig = Rig(framing="checked", duty=(0.5, 0.0))
    rig.lu._port.write(encode_checked_status(FirmwareStatus(True, False), 1000))
    assert np.max(np.abs(rig.step().wheel_speeds_rad_s)) > 0.5
    assert rig.fault() == HardwareFault.NONE
    rig.lu._port.write(encode_checked_status(FirmwareStatus(False, True), 1001))
    _assert_safe(rig, rig.step())
    assert rig.fault() == HardwareFault.FIRMWARE_WATCHDOG
    assert "watchdog" in rig.system.GetFaultReason(rig.context)
    _assert_latched(rig, HardwareFault.FIRMWARE_WATCHDOG)


class _KnownLayout(ReplayMarkerSource):
    """Replayed frames of markers whose places along the bridge are known (see _markers)."""

    def marker_arc_fractions(self):
        return np.array([0.0, 1 / 6, 1 / 3, 2 / 3, 5 / 6, 1.0])


def test_a_source_that_knows_its_layout_gets_the_two_arc_estimate():
    rig = Rig(make_marker_source=lambda f: _KnownLayout([f] * 10))
    rig.step()
    np.testing.assert_allclose(rig.output("configuration"), Q_TRUE, atol=1e-6)


def test_the_controllers_act_on_the_measurement_of_their_own_instant():
    # A sample-and-hold controller at the control period (a discrete update at offset 0, as
    # the MPC's) with u = [x / 5 s, 0, 0, 0, 0]; the robot moves 10 mm per period. The frame sent in
    # period k must be computed from the estimate measured in period k, not in period k - 1.
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import MatrixGain, ZeroOrderHold

    params = Params()
    period = params.hardware.control_period_s
    host, robot = loopback_pair()
    link = LULink(
        host, make_framing("legacy"), wheel_speed_clip_rad_s=params.robot.wheel_speed_clip_rad_s
    )
    lu = FakeLU(robot, make_framing("legacy"), temperatures_degC=(30.0, 30.0))
    frame = _markers(Q_TRUE, params)
    now = [0.0]
    interface = LUHardwareInterface(
        params,
        link,
        ReplayMarkerSource([_shifted(frame, 0.01 * k) for k in range(20)]),
        clock=lambda: now[0],
    )
    builder = DiagramBuilder()
    builder.AddSystem(interface)
    hold = builder.AddSystem(ZeroOrderHold(period, 5))
    gain = np.zeros((5, 5))
    gain[0, 0] = 0.2
    select_x = builder.AddSystem(MatrixGain(gain))
    builder.Connect(interface.GetOutputPort("configuration"), hold.get_input_port())
    builder.Connect(hold.get_output_port(), select_x.get_input_port())
    builder.Connect(select_x.get_output_port(), interface.GetInputPort("velocity_command"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    interface.GetInputPort("heater_duty").FixValue(
        interface.GetMyMutableContextFromRoot(context), [0.0, 0.0]
    )
    simulator.Initialize()
    for k in range(6):
        lu.step()
        now[0] = k * period
        simulator.AdvanceTo((k + 0.5) * period)
        (command,) = lu.step()
        if k == 0:
            continue
        q_k = estimate_configuration(_shifted(frame, 0.01 * k), params.hardware)
        q_before = estimate_configuration(_shifted(frame, 0.01 * (k - 1)), params.hardware)
        expected = (
            wheel_map(q_k, StiffnessMode.RIGID, params.robot) @ np.r_[0.2 * q_k[0], 0, 0, 0, 0]
        )
        stale = (
            wheel_map(q_before, StiffnessMode.RIGID, params.robot)
            @ np.r_[0.2 * q_before[0], 0, 0, 0, 0]
        )
        assert np.abs(expected - stale).max() > 0.05  # the two are told apart
        np.testing.assert_allclose(command.wheel_speeds_rad_s, expected, atol=5e-4)


class _TimedMarkerSource(ReplayMarkerSource):
    """Scripted frames with the arrival times a NatNet client would have stamped them with."""

    def __init__(self, frames_and_times):
        super().__init__([])
        self._script = list(frames_and_times)
        self._received = None

    def poll(self):
        if not self._script:
            self._received = None
            return None
        frame, self._received = self._script.pop(0)
        return frame

    def frame_received_s(self):
        return self._received


def test_a_host_stalled_longer_than_the_watchdog_timeout_latches_host_stalled(caplog):
    # The legacy framing has no firmware watchdog: a host that stops for 1 s and resumes
    # finds the robot still driving; that is what the fault must say.
    rig = Rig(framing="legacy")
    for _ in range(3):
        rig.step()
    assert rig.fault() == HardwareFault.NONE
    rig.clock_lag_s = 1.0
    _assert_safe(rig, rig.step())
    assert rig.fault() == HardwareFault.HOST_STALLED
    reason = rig.system.GetFaultReason(rig.context)
    assert "host stalled" in reason and "1.10 s" in reason  # the stall and one period
    assert any("HOST_STALLED" in r.getMessage() for r in caplog.records)
    _assert_latched(rig, HardwareFault.HOST_STALLED)


def test_the_mocap_jump_check_divides_by_the_frames_arrival_times():
    # A host resuming from a stall polls a stale buffered frame and then the newest one a few
    # milliseconds apart; they arrived 1 s apart, and 22 mm in 1 s is a drive, not a jump.
    # Timed the other way (arrived 30 ms apart), the same 22 mm is impossible.
    period = Params().hardware.control_period_s
    for arrival_gap_s, fault in (
        (1.0, HardwareFault.NONE),
        (0.03, HardwareFault.MOCAP_IMPLAUSIBLE),
    ):

        def source(f, gap=arrival_gap_s):
            return _TimedMarkerSource([(f, 0.0), (f, period), (_shifted(f, 0.022), period + gap)])

        rig = Rig(make_marker_source=source)
        for _ in range(3):
            rig.step()
        assert rig.fault() == fault, rig.system.GetFaultReason(rig.context)


def test_with_the_checked_framing_a_stalled_host_latches_the_firmware_watchdog():
    # The checked firmware stops the robot once no frame came for the watchdog timeout: a host
    # stall that long has stopped it, whether or not the status frame saying so has arrived
    # by the first measurement after the stall (it had not, at random, on a loaded machine).
    rig = Rig(framing="checked")
    for _ in range(3):
        rig.step()
    assert rig.fault() == HardwareFault.NONE
    rig.clock_lag_s = 1.0
    _assert_safe(rig, rig.step())
    assert rig.fault() == HardwareFault.FIRMWARE_WATCHDOG
    reason = rig.system.GetFaultReason(rig.context)
    assert "watchdog" in reason and "host stalled" in reason and "1.10 s" in reason
    _assert_latched(rig, HardwareFault.FIRMWARE_WATCHDOG)
