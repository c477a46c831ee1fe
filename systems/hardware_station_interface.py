"""LUHardwareInterface: the real 2SR robot behind the simulated station's ports."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from twosr_drake.hardware_interface.link import LinkError, LULink
from twosr_drake.hardware_interface.mocap import MarkerSource, MocapError, estimate_configuration
from twosr_drake.hardware_interface.protocol import LUCommand, clip_wheel_speeds
from twosr_drake.hardware_interface.safety import (
    HardwareFault,
    check_command,
    check_faults,
    check_host_stall,
    check_mocap_jump,
    estimate_stiffness,
    heat_requests,
)
from twosr_drake.kinematics import StiffnessMode, wheel_map
from twosr_drake.params import Params
from twosr_drake.systems.lifetime import weak_callback

_log = logging.getLogger(__name__)


class LUHardwareInterface(LeafSystem):
    """Drives the two LUs over the serial link and reads back motion capture and temperatures.

    Input ports:
        velocity_command (5): u = [v_x, v_y, omega, v1, v2] (m/s, rad/s).
        heater_duty (2): heater duty per segment from the stiffness FSM, 0..1.
    Output ports (all state: no direct feedthrough):
        configuration (5): q estimated from the latest motion-capture frame.
        wheel_velocities (4): the wheel speeds last sent (rad/s), zero while stopped.
        sensor_temperature (2): the latest segment temperatures (degC).
        fault (1): the latched HardwareFault code, 0 while healthy.
        measurement_wall_s (1): when the latest measurement was taken, on the wall clock
            (``clock``), in seconds since the run's initialization (NaN before the first).
            A host that falls behind real time and races to catch up compresses its
            simulated time, not this: the thermal monitor (StiffnessFSM's input of the same
            name) times the heat it applied by it, and ``twosr run`` logs it
            (``twosr calibrate`` fits against it).

    Two periodic unrestricted updates per ``params.hardware.control_period_s``:

    - *measure*, at offset 0 (the controllers' instant): reads the link and the marker
      source, updates the configuration, the temperatures and the stiffness belief (FSM
      hysteresis on the sensor temperatures) and checks the measurement faults. Drake
      handles the unrestricted updates of an instant before its discrete updates, so the
      controllers' updates of the same instant act on this measurement, not on one a
      period old (a real-time reshape overshot its target by ~1.5 1/m with that latency);
    - *send*, ``params.hardware.update_offset_s`` later (the Simulator, paced in real time,
      reaches it as soon as the controllers are done): checks the command, computes
      w = wheel_map(q, s_est) u and sends one frame. An update and not a publish on purpose:
      the Simulator runs a publish event *before* the updates of the same instant, so a
      publish would send the command of the previous period.

    The robot therefore acts on a command computed from a measurement taken the controllers'
    computing time earlier (milliseconds), and a fault found while measuring stops it with
    the frame of the same period.

    Until every input (both temperatures and a mocap estimate) has arrived once, the frame
    sent is the safe one (wheels zero, heaters off). A lost link, stale mocap data, an
    impossible jump of the mocap estimate, an over-temperature, an invalid temperature, a
    non-finite command or an exception inside the update itself latch a fault: from
    that period on every frame is the safe one, the reason is logged and available from
    GetFaultReason(). The fault clears only with a new context (a restart).

    Args:
        params: all parameters (robot, fsm, thermal and hardware sections are used).
        link: the open serial link to the LUs.
        marker_source: where motion-capture frames come from.
        initial_configuration: configuration output before the first mocap estimate.
        clock: monotonic wall clock (s) the watchdogs measure ages on; the data age in
            wall time whatever pace the simulator keeps.
    """

    # No instance __dict__ of its own (the base's is used): see systems/lifetime.py.
    __slots__ = ()

    def __init__(
        self,
        params: Params,
        link: LULink,
        marker_source: MarkerSource,
        *,
        initial_configuration=None,
        clock: Callable[[], float] = time.monotonic,
    ):
        super().__init__()
        self._params = params
        self._link = link
        self._markers = marker_source
        self._clock = clock
        q0 = (
            np.zeros(5)
            if initial_configuration is None
            else np.asarray(initial_configuration, float)
        )
        ambient = params.thermal.ambient_degC
        self._velocity_port = self.DeclareVectorInputPort("velocity_command", 5)
        self._duty_port = self.DeclareVectorInputPort("heater_duty", 2)
        self._q_index = self.DeclareDiscreteState(BasicVector(q0))
        self._wheels_index = self.DeclareDiscreteState(4)
        # Ambient stands in until the first reading; it is a valid reading for the FSM.
        self._temperature_index = self.DeclareDiscreteState(BasicVector([ambient, ambient]))
        self._fault_index = self.DeclareDiscreteState(1)
        self._stiffness_index = self.DeclareDiscreteState(2)
        # Clock times of the last arrival of [T1, T2, mocap], and whether each arrived yet.
        self._seen_index = self.DeclareDiscreteState(3)
        self._received_index = self.DeclareDiscreteState(3)
        # [clock time of the last measurement, the marker source's arrival time of the last
        # accepted frame (NaN where the source keeps none)].
        self._timing_index = self.DeclareDiscreteState(BasicVector([np.nan, np.nan]))
        # The clock at the run's initialization: measurement_wall_s counts from there.
        self._clock_start_index = self.DeclareDiscreteState(BasicVector([np.nan]))
        self._reason_index = self.DeclareAbstractState(AbstractValue.Make(""))
        self._vector_states = {
            "q": self._q_index,
            "wheels": self._wheels_index,
            "temperature": self._temperature_index,
            "fault": self._fault_index,
            "stiffness": self._stiffness_index,
            "seen": self._seen_index,
            "received": self._received_index,
            "timing": self._timing_index,
            "clock_start": self._clock_start_index,
        }
        self.DeclareStateOutputPort("configuration", self._q_index)
        self.DeclareStateOutputPort("wheel_velocities", self._wheels_index)
        self.DeclareStateOutputPort("sensor_temperature", self._temperature_index)
        self.DeclareStateOutputPort("fault", self._fault_index)
        self.DeclareVectorOutputPort(
            "measurement_wall_s",
            1,
            weak_callback(self._calc_measurement_wall),
            prerequisites_of_calc={self.all_state_ticket()},
        )
        self.DeclareInitializationUnrestrictedUpdateEvent(weak_callback(self._start_watchdogs))
        period = params.hardware.control_period_s
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, weak_callback(self._measure))
        self.DeclarePeriodicUnrestrictedUpdateEvent(
            period, params.hardware.update_offset_s, weak_callback(self._send)
        )

    def GetFault(self, context) -> HardwareFault:
        return HardwareFault(int(context.get_discrete_state(self._fault_index).GetAtIndex(0)))

    def GetFaultReason(self, context) -> str:
        """Why the interface stopped the robot ("" while healthy)."""
        return context.get_abstract_state(self._reason_index).get_value()

    def SendStop(self) -> None:
        """Send the safe frame now; call it when the run ends, since the firmware keeps
        executing the last command it received."""
        try:
            self._link.send(self._safe_command())
        except LinkError as e:
            _log.error("could not send the stop frame: %s", e)

    def _safe_command(self) -> LUCommand:
        # s = 0 makes the legacy firmware switch its heaters off; duty 0 does the same in
        # the checked framing.
        return LULink.stop_command(self._params.hardware.agent_id)

    def _start_watchdogs(self, context, state):
        # Every input gets a full timeout from the start of the run to arrive the first time.
        now = self._clock()
        seen = np.full(3, now)
        received = np.zeros(3)
        temperatures = context.get_discrete_state(self._temperature_index).CopyToVector()
        # Readings already there (LULink.wait_for_telemetry) are the outputs from t = 0, so
        # the stiffness FSM's thermal monitor starts on the robot's temperature, not on the
        # ambient stand-in. A failing port is left to the first update to latch.
        try:
            for reading in self._link.poll():
                temperatures[reading.segment - 1] = reading.degC
                received[reading.segment - 1] = 1.0
        except LinkError:
            pass
        discrete = state.get_mutable_discrete_state()
        discrete.get_mutable_vector(self._seen_index).SetFromVector(seen)
        discrete.get_mutable_vector(self._received_index).SetFromVector(received)
        discrete.get_mutable_vector(self._temperature_index).SetFromVector(temperatures)
        # No measurement yet: the first one may come any time after the set-up (arming).
        discrete.get_mutable_vector(self._timing_index).SetFromVector([np.nan, np.nan])
        discrete.get_mutable_vector(self._clock_start_index).SetFromVector([now])
        return EventStatus.Succeeded()

    def _calc_measurement_wall(self, context, output):
        measured = context.get_discrete_state(self._timing_index).GetAtIndex(0)
        start = context.get_discrete_state(self._clock_start_index).GetAtIndex(0)
        output.SetAtIndex(0, measured - start)

    def _values(self, context) -> tuple[dict, HardwareFault, str]:
        return (
            {
                name: context.get_discrete_state(index).CopyToVector()
                for name, index in self._vector_states.items()
            },
            self.GetFault(context),
            self.GetFaultReason(context),
        )

    def _store(self, state, values, fault, reason) -> None:
        values["fault"] = np.array([float(fault)])
        discrete = state.get_mutable_discrete_state()
        for name, index in self._vector_states.items():
            discrete.get_mutable_vector(index).SetFromVector(values[name])
        state.get_mutable_abstract_state(self._reason_index).set_value(reason)

    def _measure(self, context, state):
        now = self._clock()
        values, fault, reason = self._values(context)
        try:
            values, fault, reason = self._read_inputs(now, values, fault, reason)
        except Exception as e:  # noqa: BLE001 - a raising update must stop the robot, not the run
            if fault == HardwareFault.NONE:
                fault, reason = self._latch(
                    HardwareFault.UPDATE_FAILED, f"hardware update failed: {e!r}"
                )
        self._store(state, values, fault, reason)
        return EventStatus.Succeeded()

    def _send(self, context, state):
        values, fault, reason = self._values(context)
        try:
            fault, reason, command = self._command(context, values, fault, reason)
        except Exception as e:  # noqa: BLE001 - a raising update must stop the robot, not the run
            if fault == HardwareFault.NONE:
                fault, reason = self._latch(
                    HardwareFault.UPDATE_FAILED, f"hardware update failed: {e!r}"
                )
            command = self._safe_command()
        # While faulted the safe frame is repeated every period: the legacy firmware keeps
        # its last command, so a repeated stop covers a stop frame lost on the radio.
        try:
            self._link.send(command)
        except LinkError as e:
            if fault == HardwareFault.NONE:
                fault, reason = self._latch(HardwareFault.LINK_LOST, str(e))
            command = self._safe_command()
        values["wheels"] = np.asarray(command.wheel_speeds_rad_s, float)
        self._store(state, values, fault, reason)
        return EventStatus.Succeeded()

    def _read_inputs(self, now, values, fault, reason):
        """Measurements and their fault checks (may raise: see _measure)."""
        params, hw = self._params, self._params.hardware
        q, temperatures = values["q"], values["temperature"]
        seen, received, timing = values["seen"], values["received"], values["timing"]
        new_fault, new_reason = HardwareFault.NONE, ""
        last_measure_s, timing[0] = timing[0], now
        try:
            for reading in self._link.poll():
                temperatures[reading.segment - 1] = reading.degC
                seen[reading.segment - 1], received[reading.segment - 1] = now, 1.0
        except LinkError as e:
            new_fault, new_reason = HardwareFault.LINK_LOST, str(e)
        status = getattr(self._link, "firmware_status", None)
        if status is not None and status.watchdog_tripped and new_fault == HardwareFault.NONE:
            # The LUs stopped themselves and ignore commands until re-armed: the host was
            # silent for longer than the watchdog timeout (stalled, or frames lost).
            new_fault, new_reason = (
                HardwareFault.FIRMWARE_WATCHDOG,
                "the LU firmware watchdog stopped the robot: no valid command "
                f"frame for {self._params.hardware.watchdog_timeout_s} s",
            )
        stall = check_host_stall(now, last_measure_s, hw)
        if stall and new_fault == HardwareFault.NONE:
            # Before the mocap checks: the frames buffered during the stall make the estimate
            # leap once the host polls again, which is the stall's effect, not the mocap's.
            if getattr(self._link, "has_firmware_watchdog", False):
                # A stall past the watchdog timeout sent no frame for that long, so LUs with a
                # watchdog have stopped themselves, whether or not their status frame saying
                # so has arrived yet: the same diagnosis either way.
                new_fault, new_reason = (
                    HardwareFault.FIRMWARE_WATCHDOG,
                    f"the LU firmware watchdog stopped the robot: {stall}",
                )
            else:
                new_fault, new_reason = HardwareFault.HOST_STALLED, stall
        try:
            frame = self._markers.poll()
        except Exception as e:  # noqa: BLE001 - any failure of a live source must stop the robot
            frame = None
            if new_fault == HardwareFault.NONE:
                new_fault, new_reason = HardwareFault.MOCAP_FAILED, f"motion capture failed: {e!r}"
        if frame is not None:
            try:
                estimate = estimate_configuration(
                    frame,
                    hw,
                    arc_fractions=self._markers.marker_arc_fractions(),
                    robot=params.robot,
                )
            except MocapError as e:
                _log.warning("motion-capture frame rejected: %s", e)
            else:
                # The motion is divided by the frames' arrival times where the source keeps
                # them (a NatNet client), not by the host's poll times.
                arrived = self._markers.frame_received_s()
                frame_dt = (
                    arrived - timing[1]
                    if arrived is not None and np.isfinite(timing[1])
                    else now - seen[2]
                )
                jump = (
                    check_mocap_jump(q, estimate, frame_dt, hw, params.robot) if received[2] else ""
                )
                if jump and new_fault == HardwareFault.NONE:
                    new_fault, new_reason = HardwareFault.MOCAP_IMPLAUSIBLE, jump
                if not jump:
                    q, seen[2], received[2] = estimate, now, 1.0
                    timing[1] = np.nan if arrived is None else arrived
        # The cable chain cannot bend past its stop; an estimate beyond it is measurement
        # error and would put the cardioid rate law outside its range.
        limit = params.robot.curvature_limit_per_m
        q[3:5] = np.clip(q[3:5], -limit, limit)
        stiffness = estimate_stiffness(values["stiffness"], temperatures, params.fsm)
        if new_fault == HardwareFault.NONE:
            new_fault, new_reason = check_faults(
                now_s=now,
                last_temperature_s=seen[:2],
                last_mocap_s=seen[2],
                temperatures_degC=temperatures,
                hardware=hw,
                fsm=params.fsm,
            )
        if fault == HardwareFault.NONE and new_fault != HardwareFault.NONE:
            fault, reason = self._latch(new_fault, new_reason)
        values.update(
            q=q,
            temperature=temperatures,
            stiffness=stiffness,
            seen=seen,
            received=received,
            timing=timing,
        )
        return values, fault, reason

    def _command(self, context, values, fault, reason):
        """The frame of this period: the safe one while faulted or still waiting for data
        (may raise: see _send)."""
        params = self._params
        u = self._velocity_port.Eval(context)
        duty = self._duty_port.Eval(context)
        if fault == HardwareFault.NONE:
            new_fault, new_reason = check_command(u, duty)
            if new_fault != HardwareFault.NONE:
                fault, reason = self._latch(new_fault, new_reason)
        if fault != HardwareFault.NONE or not np.all(values["received"]):
            return fault, reason, self._safe_command()
        with np.errstate(over="ignore", invalid="ignore"):
            wheels = (
                wheel_map(
                    values["q"], StiffnessMode.from_stiffness(values["stiffness"]), params.robot
                )
                @ u
            )
        if not np.all(np.isfinite(wheels)):
            # A finite but absurd command (1e307) overflows the wheel map.
            fault, reason = self._latch(
                HardwareFault.COMMAND_NOT_FINITE,
                f"wheel speeds {wheels.tolist()} not finite for velocity_command {u.tolist()}",
            )
            return fault, reason, self._safe_command()
        heat, duty_sent = heat_requests(duty)
        return (
            fault,
            reason,
            LUCommand(
                tuple(clip_wheel_speeds(wheels, params.robot.wheel_speed_clip_rad_s)),
                heat,
                params.hardware.agent_id,
                duty_sent,
            ),
        )

    @staticmethod
    def _latch(fault: HardwareFault, reason: str) -> tuple[HardwareFault, str]:
        _log.error("hardware fault %s, robot stopped and heaters off: %s", fault.name, reason)
        return fault, reason
