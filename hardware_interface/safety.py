"""Host-side safety logic of the hardware interface, as plain functions (no Drake, no I/O).

The legacy firmware has no watchdog and no acknowledgement: it keeps driving the last wheel
speeds it received and keeps heating while told a segment should be flexible. The host must
therefore notice on its own when it is flying blind and send the safe command (wheels zero,
heaters off) itself. ``check_faults`` (the measurements) and ``check_command`` (what the
controllers ask for) decide that once per control period.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence

import numpy as np

from twosr_drake.geometry import wrap_angle
from twosr_drake.params import HardwareParams, RobotParams, StiffnessFSMParams


class HardwareFault(enum.IntEnum):
    """Why the interface stopped the robot; the value is the ``fault`` output port's code."""

    NONE = 0
    LINK_LOST = 1  # no temperature from a segment for longer than link_timeout_s
    MOCAP_STALE = 2  # no configuration estimate for longer than mocap_timeout_s
    OVER_TEMPERATURE = 3  # a segment above the FSM's max_temperature_degC
    COMMAND_NOT_FINITE = 4  # a NaN or infinite velocity command or heater duty
    SENSOR_INVALID = 5  # a temperature that is not a number or outside the NTC range
    MOCAP_FAILED = 6  # the motion-capture source raised while being polled
    MOCAP_IMPLAUSIBLE = 7  # the estimate moved faster than the robot can between two frames
    UPDATE_FAILED = 8  # the interface's own update raised (a bug, a corrupt input)
    FIRMWARE_WATCHDOG = 9  # the LUs report their watchdog stopped the robot (host too slow)
    HOST_STALLED = 10  # the host's own loop did not run for longer than the watchdog timeout


def estimate_stiffness(
    previous: Sequence[float], temperatures_degC: Sequence[float], fsm: StiffnessFSMParams
) -> np.ndarray:
    """Host-side belief of each segment's physical stiffness (1 flexible, 0 rigid).

    The same hysteresis as the stiffness FSM: flexible once the sensor reads at least the
    melt threshold, rigid again once it reads at most the solidify threshold, unchanged in
    between. The wheel map needs the stiffness the alloy has, not the one requested: a
    segment still melting drives like a rigid one.
    """
    s = np.asarray(previous, dtype=float).copy()
    t = np.asarray(temperatures_degC, dtype=float)
    s[t >= fsm.melt_threshold_degC] = 1.0
    s[t <= fsm.solidify_threshold_degC] = 0.0
    return s


def heat_requests(heater_duty: Sequence[float]) -> tuple[tuple[int, int], tuple[float, float]]:
    """Target stiffness and duty to send for the FSM's heater duty.

    The legacy firmware does not take a duty: while told s_j = 1 it heats segment j and
    regulates it near 63 degC itself, at s_j = 0 it switches the heater off. "Heat wanted"
    (duty > 0) is therefore sent as s_j = 1. The checked framing carries the duty as well,
    clipped to 0..1, for firmware that applies it directly.
    """
    duty = np.clip(np.asarray(heater_duty, dtype=float), 0.0, 1.0)
    return (int(duty[0] > 0.0), int(duty[1] > 0.0)), (float(duty[0]), float(duty[1]))


def mocap_jump_bounds(
    dt_s: float, hardware: HardwareParams, robot: RobotParams
) -> tuple[float, float]:
    """(position m, heading rad) a configuration estimate can plausibly change in dt_s.

    No point of the robot between its LUs moves faster than the fastest wheel rim, and the
    body turns at most that speed over half a segment length (the tightest lever the LUs
    have on {B}); ``mocap_speed_margin`` covers slip and the spline's smoothing, the
    tolerances the marker noise of a single frame.
    """
    speed = hardware.mocap_speed_margin * robot.wheel_radius_m * robot.wheel_speed_clip_rad_s
    rate = speed / (0.5 * robot.segment_length_m)
    return (
        speed * dt_s + hardware.mocap_jump_tolerance_m,
        rate * dt_s + hardware.mocap_jump_tolerance_rad,
    )


def check_mocap_jump(
    previous_q: Sequence[float],
    q: Sequence[float],
    dt_s: float,
    hardware: HardwareParams,
    robot: RobotParams,
) -> str:
    """Why the step from previous_q to q in dt_s is physically impossible ("" if it is not)."""
    max_move, max_turn = mocap_jump_bounds(dt_s, hardware, robot)
    move = float(np.hypot(q[0] - previous_q[0], q[1] - previous_q[1]))
    turn = abs(float(wrap_angle(q[2] - previous_q[2])))
    if move > max_move:
        return (
            f"motion-capture estimate jumped {move:.3f} m in {dt_s:.3f} s "
            f"(at most {max_move:.3f} m is physically possible)"
        )
    if turn > max_turn:
        return (
            f"motion-capture heading jumped {turn:.3f} rad in {dt_s:.3f} s "
            f"(at most {max_turn:.3f} rad is physically possible)"
        )
    return ""


def check_host_stall(now_s: float, last_measure_s: float, hardware: HardwareParams) -> str:
    """Why the host's loop ran too late ("" if it did not): a measurement more than
    ``watchdog_timeout_s`` after the previous one means the host was stopped or starved
    that long, and the robot drove on its last command unsupervised (with the legacy
    framing, which has no firmware watchdog, it is still driving). The same limit as the
    checked framing's firmware watchdog: what that firmware would not tolerate, the host
    does not either."""
    gap = now_s - last_measure_s
    if gap > hardware.watchdog_timeout_s:
        return (
            f"host stalled: its control loop did not run for {gap:.2f} s (longer than the "
            f"watchdog timeout {hardware.watchdog_timeout_s} s); the robot drove on its last "
            f"command unsupervised meanwhile"
        )
    return ""


def check_command(
    velocity_command: Sequence[float], heater_duty: Sequence[float]
) -> tuple[HardwareFault, str]:
    """COMMAND_NOT_FINITE with its reason if the controllers' command is not finite."""
    u, duty = np.asarray(velocity_command, float), np.asarray(heater_duty, float)
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(duty))):
        return (
            HardwareFault.COMMAND_NOT_FINITE,
            f"command not finite: velocity_command {u.tolist()}, heater_duty {duty.tolist()}",
        )
    return HardwareFault.NONE, ""


def check_faults(
    *,
    now_s: float,
    last_temperature_s: Sequence[float],
    last_mocap_s: float,
    temperatures_degC: Sequence[float],
    hardware: HardwareParams,
    fsm: StiffnessFSMParams,
) -> tuple[HardwareFault, str]:
    """The first fault of the measurements that holds now, with a reason for the log (NONE
    and "" if none); the command is ``check_command``'s.

    Times are on one clock (seconds); a ``last_*`` time is when that input last arrived.
    """
    for j, t in enumerate(temperatures_degC, start=1):
        if np.isfinite(t) and t > fsm.max_temperature_degC:
            return (
                HardwareFault.OVER_TEMPERATURE,
                f"segment {j} at {t:.1f} degC, above the maximum {fsm.max_temperature_degC:.1f} degC",
            )
        if not (np.isfinite(t) and fsm.sensor_min_degC <= t <= fsm.sensor_max_degC):
            return (
                HardwareFault.SENSOR_INVALID,
                f"segment {j} reads {t} degC, outside the sensor range "
                f"[{fsm.sensor_min_degC}, {fsm.sensor_max_degC}] degC",
            )
    for j, seen in enumerate(last_temperature_s, start=1):
        if now_s - seen > hardware.link_timeout_s:
            return (
                HardwareFault.LINK_LOST,
                f"no temperature from segment {j} for {now_s - seen:.2f} s "
                f"(timeout {hardware.link_timeout_s} s)",
            )
    if now_s - last_mocap_s > hardware.mocap_timeout_s:
        return (
            HardwareFault.MOCAP_STALE,
            f"no motion-capture estimate for {now_s - last_mocap_s:.2f} s "
            f"(timeout {hardware.mocap_timeout_s} s)",
        )
    return HardwareFault.NONE, ""
