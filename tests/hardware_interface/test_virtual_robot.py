"""The emulator's robot and firmware alone (no pty, no sockets): its motion against the
kinematic model, its temperatures against the closed-form transition times, its watchdog."""

import numpy as np
import pytest

from twosr_drake import thermal
from twosr_drake.hardware_interface.emulator import Noise, VirtualRobot, parse_noise
from twosr_drake.hardware_interface.protocol import ArmRequest, LUCommand
from twosr_drake.kinematics import StiffnessMode, applied_command, jacobian, wheel_map
from twosr_drake.params import Params

Q0 = np.array([0.1, -0.05, 0.3, 6.0, -4.0])


def _robot(temperatures=(20.0, 20.0), q0=Q0, noise=None):
    return VirtualRobot(
        Params(), q0, temperatures, noise if noise is not None else Noise(), now_s=0.0
    )


def _command(wheels, stiffness=(0, 0), duty=(0.0, 0.0), timeout_ms=200, agent=1):
    return LUCommand(tuple(wheels), stiffness, agent, duty, timeout_ms)


def test_rigid_motion_from_the_wheel_speeds_is_the_kinematic_models():
    params = Params()
    u = np.array([0.02, -0.01, 0.1, 0.0, 0.0])
    wheels = wheel_map(Q0, StiffnessMode.RIGID, params.robot) @ u
    robot = _robot()
    robot.receive(_command(wheels), "legacy", 0.0)
    dt = 0.001
    for k in range(1, 101):
        robot.step(k * dt)
    expected = Q0 + 0.1 * jacobian(Q0, StiffnessMode.RIGID, params.robot) @ applied_command(
        Q0, StiffnessMode.RIGID, u, params.robot
    )
    np.testing.assert_allclose(robot.q, expected, atol=2e-5)  # Euler over 0.1 s
    assert robot.q[3:] == pytest.approx(Q0[3:])  # rigid: curvatures frozen


def test_a_soft_segment_bends_from_the_head_wheels():
    params = Params()
    robot = _robot(temperatures=(70.0, 20.0))  # segment 1 molten
    assert robot.phase.tolist() == [1.0, 0.0]
    u = np.array([0.0, 0.0, 0.0, -0.01, 0.0])
    mode = StiffnessMode.HEAD_SOFT
    robot.receive(_command(wheel_map(Q0, mode, params.robot) @ u, stiffness=(1, 0)), "legacy", 0.0)
    robot.step(0.05)
    rate = jacobian(Q0, mode, params.robot) @ applied_command(Q0, mode, u, params.robot)
    np.testing.assert_allclose((robot.q - Q0) / 0.05, rate, rtol=1e-6, atol=1e-9)
    assert rate[3] != 0.0


def test_legacy_stiffness_request_melts_in_the_closed_form_time():
    params = Params()
    robot = _robot()
    robot.receive(_command([0.0] * 4, stiffness=(1, 1), duty=None, timeout_ms=None), "legacy", 0.0)
    dt, t, crossed = 0.005, 0.0, None
    while t < 80.0 and crossed is None:
        t += dt
        robot.step(t)
        if robot.sensor[0] >= params.fsm.melt_threshold_degC:
            crossed = t
    expected = thermal.transition_duration_s(1, 20.0, True, params)
    assert crossed == pytest.approx(expected, abs=0.2)


def test_checked_firmware_obeys_only_when_armed_and_its_watchdog_latches():
    robot = _robot()
    robot.receive(_command([3.0] * 4), "checked", 0.0)
    robot.step(0.01)
    assert robot.wheels.tolist() == [0.0] * 4  # not armed: ignored
    robot.receive(ArmRequest(1, 200), "checked", 0.02)
    robot.receive(_command([3.0] * 4, duty=(0.5, 0.0)), "checked", 0.03)
    robot.step(0.04)
    assert robot.wheels.tolist() == [3.0] * 4 and robot.heater_duty()[0] == 0.5
    for k in range(1, 6):  # the host keeps sending
        robot.receive(_command([3.0] * 4, duty=(0.5, 0.0)), "checked", 0.03 + 0.1 * k)
        robot.step(0.04 + 0.1 * k)
    assert robot.watchdog_tripped_s is None
    last = 0.03 + 0.5
    robot.step(last + 0.2)  # exactly the timeout: still on
    assert robot.armed
    robot.step(last + 0.205)
    assert not robot.armed and robot.watchdog_tripped_s == pytest.approx(last + 0.205)
    assert robot.wheels.tolist() == [0.0] * 4 and robot.heater_duty().tolist() == [0.0, 0.0]
    robot.receive(_command([3.0] * 4, duty=(0.5, 0.0)), "checked", last + 0.3)
    robot.step(last + 0.31)
    assert robot.wheels.tolist() == [0.0] * 4  # commands alone do not restart it
    robot.receive(ArmRequest(1, 200), "checked", last + 0.4)
    robot.receive(_command([1.0] * 4), "checked", last + 0.41)
    robot.step(last + 0.42)
    assert robot.wheels.tolist() == [1.0] * 4  # a fresh arm frame does


def test_legacy_firmware_has_no_watchdog_and_another_agent_is_ignored():
    robot = _robot()
    robot.receive(_command([2.0] * 4, duty=None, timeout_ms=None, agent=7), "legacy", 0.0)
    robot.step(0.01)
    assert robot.wheels.tolist() == [0.0] * 4
    robot.receive(_command([2.0] * 4, duty=None, timeout_ms=None), "legacy", 0.0)
    robot.step(60.0)
    assert robot.wheels.tolist() == [2.0] * 4


def test_wheel_slip_only_slows_and_noise_options_parse():
    params = Params()
    u = np.array([0.03, 0.0, 0.0, 0.0, 0.0])
    wheels = wheel_map(Q0, StiffnessMode.RIGID, params.robot) @ u
    ideal, slipping = _robot(), _robot(noise=parse_noise(["slip=0.3,seed=4"]))
    for robot in (ideal, slipping):
        robot.receive(_command(wheels, duty=None, timeout_ms=None), "legacy", 0.0)
        for k in range(1, 201):
            robot.step(0.005 * k)
    travelled = [np.hypot(*(r.q[:2] - Q0[:2])) for r in (ideal, slipping)]
    assert 0.7 * travelled[0] < travelled[1] < travelled[0]
    assert parse_noise(["mocap=0.001", "seed=2"]) == Noise(mocap_m=0.001, wheel_slip=0.0, seed=2)
    for bad in (["slip=1.5"], ["mocap=-1"], ["wobble=1"], ["mocap=abc"]):
        with pytest.raises(ValueError, match="--noise"):
            parse_noise(bad)
