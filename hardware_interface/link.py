"""Serial transport to the LUs over pyserial, and a fake robot endpoint for tests.

One radio serial port reaches both LUs (the authors' lab set-up, paper §5). ``LULink`` is the host
end: it encodes commands in the configured framing and collects temperature readings without
ever blocking the control loop (the port is opened with ``timeout=0`` and read only as far as
``in_waiting``). ``FakeLU`` is the robot end for tests: it decodes what the host sends and
answers temperatures the way the firmware does.

pyserial's ``loop://`` URL echoes a port's writes back to its own reads, so one loop port
cannot separate two talkers; ``loopback_pair()`` crosses two loop ports into a full-duplex
line between a host end and a robot end, all in process.
"""

from __future__ import annotations

import os
import select
import time
from collections.abc import Callable, Sequence

try:
    import serial
except ImportError as e:  # the [hardware] extra; simulating and planning never import this
    raise ImportError(
        "the LU serial link needs pyserial: pip install 'twosr-drake[hardware]'"
    ) from e

from twosr_drake.hardware_interface.protocol import (
    ArmRequest,
    CheckedFraming,
    CheckedTelemetryDecoder,
    LegacyFraming,
    LUCommand,
    TemperatureReading,
    make_framing,
)
from twosr_drake.params import HardwareParams, Params

TELEMETRY_WAIT_STEP_S = 0.01
"""Polling step of LULink.wait_for_telemetry (the LUs report every 0.1 s)."""


class LinkError(RuntimeError):
    """The serial line failed (port gone, write blocked past its timeout)."""


class LULink:
    """Host end of the serial line to both LUs.

    Args:
        port: an open pyserial port (or any object with ``write``, ``read``, ``in_waiting``
            and ``close``), opened non-blocking.
        framing: the framing both ends speak.
        wheel_speed_clip_rad_s: every command's wheel speeds are clipped to this.
        write_timeout_s: a write that stays blocked (the device takes no more bytes) this long
            fails. Only time spent blocked counts: pyserial's own write timeout also fires
            when the host process was merely descheduled during a write that went through,
            which on a loaded machine latched spurious LINK_LOST faults.
    """

    def __init__(
        self,
        port,
        framing: LegacyFraming | CheckedFraming,
        *,
        wheel_speed_clip_rad_s: float,
        write_timeout_s: float = HardwareParams.write_timeout_s,
    ):
        self._port = port
        self._write_timeout_s = write_timeout_s
        self._framing = framing
        self._clip = wheel_speed_clip_rad_s
        self._decoder = framing.telemetry_decoder()
        self._pending: list[TemperatureReading] = []

    @classmethod
    def open(cls, params: Params) -> LULink:
        """Open ``params.hardware.serial_port`` (a device name or any pyserial URL)."""
        hw = params.hardware
        try:
            port = serial.serial_for_url(hw.serial_port, baudrate=hw.baudrate, timeout=0)
        except (serial.SerialException, ValueError) as e:
            # pyserial raises ValueError for a URL whose protocol it does not know.
            raise LinkError(f"cannot open {hw.serial_port!r}: {e}") from e
        return cls(
            port,
            make_framing(hw.framing, hw.watchdog_timeout_ms),
            wheel_speed_clip_rad_s=params.robot.wheel_speed_clip_rad_s,
            write_timeout_s=hw.write_timeout_s,
        )

    @property
    def stats(self):
        """The telemetry decoder's DecoderStats (malformed lines, CRC errors, ...)."""
        return self._decoder.stats

    def send(self, command: LUCommand) -> None:
        """Encode and write one command; raises LinkError when the port fails."""
        self._write(self._framing.encode_command(command, self._clip))

    @staticmethod
    def stop_command(agent_id: int) -> LUCommand:
        """Wheels zero, s = 0 (the legacy firmware's heaters off), duty 0."""
        return LUCommand((0.0, 0.0, 0.0, 0.0), (0, 0), agent_id, (0.0, 0.0))

    @property
    def has_firmware_watchdog(self) -> bool:
        """True on the checked framing, whose firmware stops the robot by its own watchdog."""
        return isinstance(self._decoder, CheckedTelemetryDecoder)

    @property
    def firmware_status(self):
        """The newest FirmwareStatus the LUs reported (checked framing), else None."""
        return getattr(self._decoder, "firmware_status", None)

    @property
    def framing(self) -> str:
        return self._framing.name

    def arm(self, agent_id: int) -> None:
        """Send the arm frame (checked framing; the legacy firmware has none and obeys at once)."""
        data = self._framing.encode_arm(agent_id)
        if data:
            self._write(data)

    def _write(self, data: bytes) -> None:
        try:
            fd = self._port.fileno()
        except (AttributeError, OSError, ValueError, serial.SerialException):
            fd = None  # an in-process port (loop://, a test double)
        try:
            if fd is None:
                self._port.write(data)
            else:
                self._write_fd(fd, data)
        except (serial.SerialException, OSError) as e:
            raise LinkError(f"write failed: {e}") from e

    def _write_fd(self, fd: int, data: bytes) -> None:
        os.set_blocking(fd, False)
        view, deadline = memoryview(data), None
        while view:
            try:
                view = view[os.write(fd, view) :]
                continue
            except BlockingIOError:
                pass
            now = time.monotonic()
            deadline = now + self._write_timeout_s if deadline is None else deadline
            if now >= deadline or not select.select([], [fd], [], deadline - now)[1]:
                raise LinkError(
                    f"write blocked for more than {self._write_timeout_s} s "
                    f"({len(view)} of {len(data)} bytes unsent)"
                )

    def poll(self) -> list[TemperatureReading]:
        """Temperature readings completed since the last poll; never blocks."""
        try:
            # Read at least one byte's worth even when nothing is waiting: on a device whose
            # other end hung up (a pseudo-terminal closed, a USB adapter pulled) only a read
            # reports it; in_waiting keeps answering 0.
            data = self._port.read(max(self._port.in_waiting, 1))
        except (serial.SerialException, OSError) as e:
            raise LinkError(f"read failed: {e}") from e
        readings, self._pending = self._pending + self._decoder.feed(data), []
        return readings

    def wait_for_telemetry(
        self, timeout_s: float, clock: Callable[[], float] = time.monotonic
    ) -> bool:
        """Wait (at most timeout_s) until both segments have reported a temperature; the
        readings stay for the next poll(). Call it before a run starts, so the controller's
        first reading is the robot's and not a stand-in. True once both arrived."""
        deadline = clock() + timeout_s
        while True:
            self._pending = self.poll()  # everything so far, kept for the next poll
            if {r.segment for r in self._pending} == {1, 2}:
                return True
            if clock() > deadline:
                return False
            time.sleep(TELEMETRY_WAIT_STEP_S)

    def close(self) -> None:
        self._port.close()


class _CrossedLoopback:
    """One end of a full-duplex line made of two pyserial loop:// ports."""

    def __init__(self, tx, rx):
        self._tx, self._rx = tx, rx

    def write(self, data: bytes) -> int:
        return self._tx.write(data)

    def read(self, size: int = 1) -> bytes:
        return self._rx.read(size)

    @property
    def in_waiting(self) -> int:
        return self._rx.in_waiting

    def close(self) -> None:
        self._tx.close()
        self._rx.close()


def loopback_pair() -> tuple[_CrossedLoopback, _CrossedLoopback]:
    """(host end, robot end) of an in-process serial line: what one writes, the other reads."""
    up = serial.serial_for_url("loop://", timeout=0)
    down = serial.serial_for_url("loop://", timeout=0)
    return _CrossedLoopback(down, up), _CrossedLoopback(up, down)


class FakeLU:
    """Robot end of the line for tests: records commands, answers temperatures.

    Each ``step()`` plays one firmware loop: read what arrived, decode the commands, and
    (unless ``answering`` is False, which simulates a dead radio) write one temperature
    message with ``temperatures_degC``.

    Args:
        port: the robot end of a line (see loopback_pair).
        framing: the framing to speak; use a separate instance from the host's, as the real
            firmware numbers its own frames.
        temperatures_degC: the two segment temperatures it reports.
    """

    def __init__(
        self,
        port,
        framing: LegacyFraming | CheckedFraming,
        temperatures_degC: Sequence[float] = (20.0, 20.0),
    ):
        self._port = port
        self._framing = framing
        self._decoder = framing.command_decoder()
        self.temperatures_degC = list(temperatures_degC)
        self.answering = True
        self.commands: list[LUCommand | ArmRequest] = []

    @property
    def stats(self):
        return self._decoder.stats

    def step(self) -> list[LUCommand | ArmRequest]:
        """One firmware loop; returns the commands (and arm requests) decoded in it."""
        waiting = self._port.in_waiting
        new: list[LUCommand | ArmRequest] = list(
            self._decoder.feed(self._port.read(waiting) if waiting else b"")
        )
        self.commands += new
        if self.answering:
            self._port.write(self._framing.encode_temperatures(self.temperatures_degC))
        return new
