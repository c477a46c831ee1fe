"""``twosr emulate``: the virtual 2SR robot on real transports, the bench twin of the lab.

A pseudo-terminal speaks the LU firmware protocol (legacy or checked framing, whatever the
host sends), a NatNet server on 127.0.0.1 streams the markers of the authors' lab set-up (paper §5),
and between them runs the robot:

- motion from the wheel speeds it received: the body twist the four wheels imply,
  u = pinv(W(q, s)) w (least squares: the wheels of a real robot do not agree exactly),
  through the hybrid kinematics q_dot = J(q, s) applied_command(u) with the physical
  stiffness s of the alloy (twosr_drake.kinematics, the same model as the simulated plant);
- temperatures from the thermal model (twosr_drake.thermal: enthalpy node and lagging
  thermistor per segment), the phase hysteretic in the liquid fraction;
- the firmware: legacy commands are obeyed at once and forever (no watchdog; s_j = 1 runs
  the firmware's thermostat near the hold setpoint); checked commands only after an arm
  frame, the duty applied as sent, and the watchdog: no valid command frame for its
  timeout_ms stops the wheels, switches the heaters off and disarms until a fresh arm frame
  (docs/firmware_watchdog.md).

``--noise`` adds Gaussian marker noise and wheel slip (seeded); ``--natnet-multicast
GROUP:PORT`` streams by multicast on 127.0.0.1 instead of unicast. On start it prints exactly
one line ``pty=<path> natnet=127.0.0.1:<port>`` (`` multicast=GROUP:PORT`` appended when
multicast) and serves until SIGINT or SIGTERM; SIGUSR1
"unplugs the cable" (closes the pseudo-terminal). ``--status-file`` is rewritten atomically
every STATUS_PERIOD_S with JSON {"time_s", "wheel_speeds_rad_s", "heaters_on",
"configuration", "last_valid_frame_s", ...}; times are on the system's monotonic clock
(CLOCK_MONOTONIC, comparable between processes on one machine).
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import errno
import json
import math
import os
import select
import signal
import sys
import time
import tty
from pathlib import Path

import numpy as np

from twosr_drake import stiffness as fsm_logic
from twosr_drake import thermal
from twosr_drake.geometry import lu_poses_and_ends
from twosr_drake.hardware_interface.mocap import (
    bridge_marker_points,
    world_to_motive,
    yaw_to_motive_quaternion,
)
from twosr_drake.hardware_interface.natnet_stream import (
    NatNetServer,
    RigidBodySample,
    encode_frame,
    parse_multicast,
)
from twosr_drake.hardware_interface.protocol import (
    SYNC,
    ArmRequest,
    CheckedCommandDecoder,
    FirmwareStatus,
    LegacyCommandDecoder,
    encode_checked_status,
    encode_checked_temperatures,
    encode_legacy_temperatures,
)
from twosr_drake.kinematics import StiffnessMode, applied_command, jacobian, wheel_map
from twosr_drake.params import Params
from twosr_drake.stiffness import FsmState

LOOP_PERIOD_S = 0.02
"""Longest sleep of the firmware loop; it wakes earlier for bytes on the pty, a frame due or
the watchdog's deadline, so commands are applied and the watchdog trips without this delay."""

TELEMETRY_PERIOD_S = 0.1
"""The LUs report both temperatures this often."""

MOCAP_PERIOD_S = 1.0 / 120.0
"""Motive's default frame rate."""

STATUS_PERIOD_S = 0.05
"""The status file is rewritten this often."""

MARKER_HEIGHT_M = 0.02
"""Height of the markers above the floor (Motive Y); the estimate ignores it."""

RIGID_BODY_MARKER_OFFSETS_M = ((0.012, 0.0), (-0.010, 0.012), (-0.010, -0.012))
"""The three markers of a rigid body around its pivot (body frame, m)."""


@dc.dataclass
class Noise:
    """Disturbances of the bench twin.

    Args:
        mocap_m: standard deviation of every marker coordinate (m).
        wheel_slip: each wheel realises its speed times (1 - U(0, wheel_slip)).
        seed: seeds both.
    """

    mocap_m: float = 0.0
    wheel_slip: float = 0.0
    seed: int = 0


class VirtualRobot:
    """The robot and its firmware, without I/O: feed it messages, step it in time.

    Args:
        params: all parameters (robot, thermal, fsm for the firmware's thermostat).
        q0: initial configuration.
        temperatures_degC: initial temperature of both nodes of each segment.
        noise: mocap noise and wheel slip.
        now_s: the clock at start.
    """

    def __init__(self, params: Params, q0, temperatures_degC, noise: Noise, now_s: float):
        self.params = params
        self.q = np.asarray(q0, dtype=float).copy()
        th = params.thermal
        self.enthalpy = np.array(
            [
                thermal.enthalpy_J(seg, th, t, liquid_fraction_at_melting_point=0.0)
                for seg, t in zip(th.segments, temperatures_degC)
            ]
        )
        self.sensor = np.asarray(temperatures_degC, dtype=float).copy()
        self.phase = np.array(
            [
                1.0 if thermal.liquid_fraction(seg, e) >= th.flexible_liquid_fraction else 0.0
                for seg, e in zip(th.segments, self.enthalpy)
            ]
        )
        self.noise = noise
        self._rng = np.random.default_rng(noise.seed)
        self.wheels = np.zeros(4)
        self.stiffness_request = (0, 0)
        self.duty: np.ndarray | None = None  # checked framing: the duty sent; legacy: None
        self.armed = False
        self.framing: str | None = None  # "legacy" or "checked", from the first valid message
        self.watchdog_timeout_s = math.inf
        self.last_valid_frame_s: float | None = None
        self.watchdog_tripped_s: float | None = None
        self.now_s = now_s

    # Firmware -------------------------------------------------------------------------
    def receive(self, message, framing: str, now_s: float) -> None:
        """Act on one decoded message."""
        if message.agent_id != self.params.hardware.agent_id:
            return
        self.framing = framing
        if isinstance(message, ArmRequest):
            self.armed = True
            self.watchdog_tripped_s = None
            self.watchdog_timeout_s = message.watchdog_timeout_ms / 1000.0
            self.last_valid_frame_s = now_s
            return
        if framing == "checked" and not self.armed:
            return
        clip = self.params.robot.wheel_speed_clip_rad_s
        self.wheels = np.clip(np.asarray(message.wheel_speeds_rad_s, dtype=float), -clip, clip)
        self.stiffness_request = tuple(message.stiffness)
        self.duty = None if message.heater_duty is None else np.asarray(message.heater_duty, float)
        self.last_valid_frame_s = now_s
        if message.watchdog_timeout_ms is not None:
            self.watchdog_timeout_s = message.watchdog_timeout_ms / 1000.0

    def _check_watchdog(self, now_s: float) -> None:
        if (
            self.framing == "checked"
            and self.armed
            and self.last_valid_frame_s is not None
            and now_s - self.last_valid_frame_s > self.watchdog_timeout_s
        ):
            self.armed = False
            self.watchdog_tripped_s = now_s
            self.stop()

    def stop(self) -> None:
        """Wheels zero, heaters off (what the watchdog and an unplugged radio leave)."""
        self.wheels = np.zeros(4)
        self.stiffness_request = (0, 0)
        self.duty = None

    def heater_duty(self) -> np.ndarray:
        """The duty each heater runs at now."""
        fsm = self.params.fsm
        if self.duty is not None:
            duty = self.duty.copy()
        else:
            # The legacy firmware's own thermostat while s_j = 1.
            duty = np.array(
                [
                    fsm_logic.heater_duty(FsmState.FLEXIBLE, t, fsm) if s else 0.0
                    for s, t in zip(self.stiffness_request, self.sensor)
                ]
            )
        duty[self.sensor > fsm.max_temperature_degC] = 0.0  # the firmware's own cut-off
        return duty

    # Physics --------------------------------------------------------------------------
    def step(self, now_s: float) -> None:
        """Advance from the last step to now_s."""
        dt = now_s - self.now_s
        self._check_watchdog(now_s)
        if dt <= 0.0:
            return
        robot, th = self.params.robot, self.params.thermal
        mode = StiffnessMode.from_stiffness(self.phase)
        realised = self.wheels * (1.0 - self._rng.uniform(0.0, self.noise.wheel_slip, 4))
        if np.any(realised != 0.0):
            jac = jacobian(self.q, mode, robot)
            u = np.linalg.pinv(wheel_map(self.q, mode, robot, jac=jac)) @ realised
            self.q = self.q + dt * (jac @ applied_command(self.q, mode, u, robot, jac=jac))
            limit = robot.curvature_limit_per_m
            self.q[3:5] = np.clip(self.q[3:5], -limit, limit)
        duty = self.heater_duty()
        for i, seg in enumerate(th.segments):
            de, ds = thermal.time_derivatives(seg, th, self.enthalpy[i], self.sensor[i], duty[i])
            self.enthalpy[i] += dt * de
            self.sensor[i] += dt * ds
            phi = thermal.liquid_fraction(seg, self.enthalpy[i])
            if phi >= th.flexible_liquid_fraction:
                self.phase[i] = 1.0
            elif phi <= th.rigid_liquid_fraction:
                self.phase[i] = 0.0
        self.now_s = now_s

    def alloy_temperatures_degC(self) -> list[float]:
        th = self.params.thermal
        return [
            thermal.alloy_temperature_degC(seg, th, e) for seg, e in zip(th.segments, self.enthalpy)
        ]

    # Motion capture -------------------------------------------------------------------
    def mocap_bodies(self, object_pose) -> tuple[list[RigidBodySample], np.ndarray]:
        """The frame's rigid bodies (head LU, object) and single bridge markers (Motive)."""
        robot, hw = self.params.robot, self.params.hardware
        _, headings, _, centers = lu_poses_and_ends(self.q, robot)
        bodies = [self._body(hw.natnet_head_body_id, centers[0], headings[0])]
        if object_pose is not None:
            bodies.append(self._body(hw.natnet_object_body_id, object_pose[:2], object_pose[2]))
        singles = world_to_motive(
            bridge_marker_points(self.q, hw.natnet_bridge_markers, robot), MARKER_HEIGHT_M
        )
        return bodies, self._noisy(singles)

    def _body(self, body_id: int, center_xy, theta: float) -> RigidBodySample:
        c, s = math.cos(theta), math.sin(theta)
        markers_xy = [
            np.asarray(center_xy) + [c * dx - s * dy, s * dx + c * dy]
            for dx, dy in RIGID_BODY_MARKER_OFFSETS_M
        ]
        position = world_to_motive(np.asarray(center_xy), MARKER_HEIGHT_M)[0]
        return RigidBodySample(
            body_id,
            tuple(self._noisy(position[None])[0]),
            yaw_to_motive_quaternion(theta),
            [tuple(m) for m in self._noisy(world_to_motive(np.array(markers_xy), MARKER_HEIGHT_M))],
        )

    def _noisy(self, points: np.ndarray) -> np.ndarray:
        if self.noise.mocap_m <= 0.0:
            return points
        return points + self._rng.normal(0.0, self.noise.mocap_m, points.shape)

    def status(self) -> dict:
        duty = self.heater_duty()
        return {
            "time_s": self.now_s,
            "wheel_speeds_rad_s": self.wheels.tolist(),
            "heaters_on": [bool(d > 0.0) for d in duty],
            "configuration": self.q.tolist(),
            "last_valid_frame_s": self.last_valid_frame_s,
            "heater_duty": duty.tolist(),
            "sensor_temperatures_degC": self.sensor.tolist(),
            "alloy_temperatures_degC": self.alloy_temperatures_degC(),
            "stiffness": self.phase.tolist(),
            "armed": self.armed,
            "framing": self.framing,
            "watchdog_tripped_s": self.watchdog_tripped_s,
        }


class _Pty:
    """The robot's end of a pseudo-terminal, raw, non-blocking."""

    def __init__(self):
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.path = os.ttyname(self._slave)
        os.set_blocking(self.master, False)
        self.open = True

    def read(self) -> bytes:
        if not self.open:
            return b""
        chunks = []
        while True:
            try:
                data = os.read(self.master, 65536)
            except BlockingIOError:
                break
            except OSError as e:
                if e.errno == errno.EIO:  # no process has the other end open
                    break
                raise
            if not data:
                break
            chunks.append(data)
        return b"".join(chunks)

    def write(self, data: bytes) -> None:
        if not self.open:
            return
        try:
            os.write(self.master, data)
        except OSError:
            pass  # nobody reading and the buffer full: the radio drops the line

    def close(self) -> None:
        if self.open:
            self.open = False
            os.close(self.master)
            os.close(self._slave)


class _AutoDecoder:
    """Decodes whichever framing the host speaks: checked frames start with the sync bytes."""

    def __init__(self):
        self._decoders = {"checked": CheckedCommandDecoder(), "legacy": LegacyCommandDecoder()}
        self.framing: str | None = None

    def feed(self, data: bytes) -> list[tuple[str, object]]:
        if not data:
            return []
        if self.framing is not None:
            return [(self.framing, m) for m in self._decoders[self.framing].feed(data)]
        # Until the first valid message both decoders see every byte and each discards what
        # is not its own (a legacy command is ASCII: it never holds the sync 0xAA 0x55).
        messages = [("checked", m) for m in self._decoders["checked"].feed(data)]
        if not messages and SYNC not in data:
            messages = [("legacy", m) for m in self._decoders["legacy"].feed(data)]
        if messages:
            self.framing = messages[0][0]
        return messages


def _write_status(path: Path, status: dict) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(status))
    os.replace(tmp, path)


def serve(
    params: Params,
    q0,
    temperatures_degC,
    *,
    noise: Noise,
    object_pose=None,
    status_file: Path | None = None,
    natnet_port: int = 0,
    natnet_multicast: tuple[str, int] | None = None,
    out=sys.stdout,
) -> int:
    """Run the virtual robot until SIGINT/SIGTERM; returns the exit status (0)."""
    stop = {"now": False, "unplug": False}

    def on_stop(_signum, _frame):
        stop["now"] = True

    def on_unplug(_signum, _frame):
        stop["unplug"] = True

    signal.signal(signal.SIGINT, on_stop)
    signal.signal(signal.SIGTERM, on_stop)
    signal.signal(signal.SIGUSR1, on_unplug)
    pty, server = _Pty(), NatNetServer("127.0.0.1", natnet_port, multicast=natnet_multicast)
    start = time.monotonic()
    robot = VirtualRobot(params, q0, temperatures_degC, noise, start)
    decoder = _AutoDecoder()

    def checked_telemetry(temperatures, sequence):
        status = FirmwareStatus(robot.armed, robot.watchdog_tripped_s is not None)
        return encode_checked_temperatures(temperatures, sequence) + encode_checked_status(
            status, sequence + 1
        )

    framing_out = {
        "legacy": lambda t, k: encode_legacy_temperatures(t),
        "checked": checked_telemetry,
    }
    telemetry_sequence = 0
    next_telemetry = next_mocap = next_status = start
    frame_number = 0
    multicast = (
        f" multicast={natnet_multicast[0]}:{natnet_multicast[1]}" if natnet_multicast else ""
    )
    print(f"pty={pty.path} natnet=127.0.0.1:{server.port}{multicast}", file=out, flush=True)
    try:
        while not stop["now"]:
            if stop["unplug"] and pty.open:
                pty.close()
                robot.stop()  # the radio gone: the LUs see no more commands
            waits = [server.fileno()] + ([pty.master] if pty.open else [])
            # Sleep until the next thing due (a frame, telemetry, the status file, the
            # watchdog's deadline) or until bytes arrive, at most one firmware loop.
            due = (
                [next_telemetry]
                + ([next_mocap] if server.has_clients() else [])
                + ([next_status] if status_file is not None else [])
            )
            if robot.armed and robot.last_valid_frame_s is not None:
                due.append(robot.last_valid_frame_s + robot.watchdog_timeout_s)
            wait = min(LOOP_PERIOD_S, max(0.0, min(due) - time.monotonic()))
            select.select(waits, [], [], wait)
            now = time.monotonic()
            for framing, message in decoder.feed(pty.read()):
                robot.receive(message, framing, now)
            robot.step(now)
            server.serve_requests(now)
            if now >= next_telemetry:
                reading = robot.sensor.tolist()
                pty.write(framing_out[robot.framing or "legacy"](reading, telemetry_sequence))
                telemetry_sequence += 2
                next_telemetry += TELEMETRY_PERIOD_S
            if now >= next_mocap:
                frame_number += 1  # Motive numbers its frames whether anyone listens or not
                if server.has_clients(now):
                    bodies, singles = robot.mocap_bodies(object_pose)
                    server.broadcast(encode_frame(frame_number, bodies, singles, now - start), now)
                next_mocap = max(next_mocap + MOCAP_PERIOD_S, now - MOCAP_PERIOD_S)
            if status_file is not None and now >= next_status:
                _write_status(status_file, robot.status())
                next_status += STATUS_PERIOD_S
    finally:
        pty.close()
        server.close()
    return 0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--scenario",
        type=Path,
        default=None,
        help="scenario YAML: initial configuration, initial temperatures, the "
        "object's pose and the parameters",
    )
    parser.add_argument("--scenario-name", default=None, help="scenario inside a file of several")
    parser.add_argument(
        "--status-file",
        type=Path,
        default=None,
        help=f"rewrite this JSON file every {STATUS_PERIOD_S * 1e3:.0f} ms",
    )
    parser.add_argument(
        "--natnet-port",
        type=int,
        default=0,
        help="NatNet command port on 127.0.0.1 (default: a free one)",
    )
    parser.add_argument(
        "--natnet-multicast",
        default=None,
        metavar="GROUP:PORT",
        help="stream NatNet by multicast to GROUP:PORT on 127.0.0.1 (Motive's "
        "default is 239.255.42.99:1511) instead of unicast; the start line "
        "then ends with ' multicast=GROUP:PORT'",
    )
    parser.add_argument(
        "--temperature",
        type=float,
        default=None,
        help="start both segments at this temperature (degC; overrides the "
        "scenario's initial_temperatures_degC; default ambient)",
    )
    parser.add_argument(
        "--noise",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="mocap=<std dev m> (marker noise), slip=<0..1> (wheel slip), "
        "seed=<int>; repeatable or comma-separated",
    )


def parse_noise(items: list[str]) -> Noise:
    """Noise from ``--noise`` items such as "mocap=0.001,slip=0.1"; ValueError naming the item."""
    noise = Noise()
    names = {"mocap": "mocap_m", "slip": "wheel_slip", "seed": "seed"}
    for item in (part for text in items for part in text.split(",") if part):
        name, _, value = item.partition("=")
        if name not in names or not value:
            raise ValueError(f"--noise: {item!r}: expected one of {sorted(names)} as NAME=VALUE")
        try:
            number = int(value) if name == "seed" else float(value)
        except ValueError:
            raise ValueError(f"--noise: {item!r}: {value!r} is not a number") from None
        if name != "seed" and not (math.isfinite(number) and number >= 0):
            raise ValueError(f"--noise: {item!r}: must be >= 0")
        if name == "slip" and number >= 1:
            raise ValueError(f"--noise: {item!r}: slip must be below 1")
        setattr(noise, names[name], number)
    return noise


def run(args) -> int:
    """``twosr emulate``: see the module docstring."""
    from twosr_drake.errors import ConfigError
    from twosr_drake.scenario import Scenario, load_scenario

    scenario = (
        load_scenario(args.scenario, scenario_name=args.scenario_name)
        if args.scenario is not None
        else Scenario()
    )
    params = scenario.params
    try:
        noise = parse_noise(args.noise)
    except ValueError as e:
        raise ConfigError("--noise", str(e).split(": ", 2)[-1]) from None
    temperatures = scenario.initial_temperatures_degC or [params.thermal.ambient_degC] * 2
    if args.temperature is not None:
        fsm = params.fsm
        if not fsm.sensor_min_degC <= args.temperature <= fsm.max_temperature_degC:
            raise ConfigError(
                "--temperature",
                f"must lie in [{fsm.sensor_min_degC}, "
                f"{fsm.max_temperature_degC}] degC, got {args.temperature}",
            )
        temperatures = [args.temperature] * 2
    multicast = None
    if args.natnet_multicast is not None:
        try:
            multicast = parse_multicast(args.natnet_multicast)
        except ValueError as e:
            raise ConfigError("--natnet-multicast", str(e)) from None
    object_pose = (
        np.asarray(scenario.manipulandum.pose, dtype=float)
        if scenario.manipulandum is not None
        else None
    )
    return serve(
        params,
        scenario.initial_configuration,
        temperatures,
        noise=noise,
        object_pose=object_pose,
        status_file=args.status_file,
        natnet_port=args.natnet_port,
        natnet_multicast=multicast,
    )
