"""The serial link over pyserial's loop:// ports, with the fake LU at the robot end."""

import time

import numpy as np
import pytest
import serial

from twosr_drake.hardware_interface.link import FakeLU, LinkError, LULink, loopback_pair
from twosr_drake.hardware_interface.protocol import LUCommand, TemperatureReading, make_framing
from twosr_drake.params import Params, load_params

CLIP = 15.0


def test_link_writes_the_legacy_bytes_and_reads_without_blocking():
    port = serial.serial_for_url("loop://", timeout=0)
    link = LULink(port, make_framing("legacy"), wheel_speed_clip_rad_s=CLIP)
    start = time.monotonic()
    assert link.poll() == []
    assert time.monotonic() - start < 0.05
    link.send(LUCommand((2.0, -16.0, 0.0, 1.0), (0, 1), 2))
    # loop:// echoes the write back: exactly the firmware's bytes, clipped to 15 rad/s.
    assert port.read(port.in_waiting) == b"s2.000\n-15.000\n0.000\n1.000\n0\n1\n2\n"


def test_link_does_not_take_its_own_echo_for_temperatures():
    link = LULink(
        serial.serial_for_url("loop://", timeout=0),
        make_framing("legacy"),
        wheel_speed_clip_rad_s=CLIP,
    )
    link.send(LUCommand((1.0, 1.0, 1.0, 1.0), (1, 1), 1))
    assert link.poll() == []
    assert link.stats.malformed == 7


@pytest.mark.parametrize("framing", ["legacy", "checked"])
def test_fake_lu_receives_commands_and_answers_temperatures(framing):
    host_port, robot_port = loopback_pair()
    link = LULink(host_port, make_framing(framing), wheel_speed_clip_rad_s=CLIP)
    robot = FakeLU(robot_port, make_framing(framing), temperatures_degC=(48.5, 63.25))
    command = LUCommand((3.0, -4.0, 0.5, 99.0), (1, 0), 5, (0.75, 0.0))
    link.send(command)
    received = robot.step()
    assert len(received) == 1
    np.testing.assert_allclose(received[0].wheel_speeds_rad_s, [3.0, -4.0, 0.5, 15.0])
    assert received[0].stiffness == (1, 0)
    assert received[0].agent_id == 5
    if framing == "checked":
        np.testing.assert_allclose(received[0].heater_duty, [0.75, 0.0])
    else:
        assert received[0].heater_duty is None
    assert link.poll() == [TemperatureReading(1, 48.5), TemperatureReading(2, 63.25)]
    robot.answering = False
    robot.step()
    assert link.poll() == []


def test_link_opens_the_port_named_in_params():
    params = load_params(data="hardware: {serial_port: 'loop://', framing: checked}")
    link = LULink.open(params)
    link.send(LUCommand((0.0,) * 4, (0, 0), 1, (0.0, 0.0)))
    # The echo is one CRC-valid checked frame, of the wrong kind for telemetry.
    assert link.poll() == []
    assert link.stats.malformed == 1 and link.stats.crc_errors == 0
    link.close()


def test_a_failed_port_raises_link_error():
    params = Params()
    params.hardware.serial_port = "/dev/this-port-does-not-exist"
    with pytest.raises(LinkError):
        LULink.open(params)
    params.hardware.serial_port = "radio://bridge"
    with pytest.raises(LinkError, match="radio://bridge"):
        LULink.open(params)
    port = serial.serial_for_url("loop://", timeout=0)
    link = LULink(port, make_framing("legacy"), wheel_speed_clip_rad_s=CLIP)
    port.close()
    with pytest.raises(LinkError):
        link.send(LUCommand((0.0,) * 4, (0, 0), 1))
    with pytest.raises(LinkError):
        link.poll()


def test_a_device_that_takes_no_more_bytes_fails_the_write_after_the_timeout():
    # A pseudo-terminal whose robot end never reads: the kernel buffer fills, then a write
    # blocks, and only that blocked time counts toward write_timeout_s.
    import os
    import tty

    from twosr_drake.hardware_interface.protocol import LUCommand

    master, slave = os.openpty()
    tty.setraw(slave)
    params = Params()
    params.hardware.serial_port = os.ttyname(slave)
    link = LULink.open(params)
    command = LUCommand((1.0, 2.0, 3.0, 4.0), (0, 0), 1)
    try:
        with pytest.raises(LinkError, match="blocked"):
            for _ in range(100_000):
                link.send(command)
    finally:
        link.close()
        os.close(master)
        os.close(slave)
