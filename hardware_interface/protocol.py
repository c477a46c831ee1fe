"""Wire formats between the host and the two LUs, as pure functions and byte-fed decoders.

No I/O happens here: encoders return bytes, decoders are fed whatever bytes arrived and
return the messages completed so far, so every framing is testable without a serial port.

Legacy framing (the authors' public firmware)
---------------------------------------------------------------
Host -> robot, one message per control step: the byte ``s`` immediately followed by seven
newline-terminated ASCII values: the four wheel speeds (rad/s; head w1, head w2, tail w1,
tail w2), the target stiffness s1 and s2 (0 or 1) and the agent id::

    s1.500\\n-2.000\\n0.000\\n0.250\\n1\\n0\\n1\\n

Wheel speeds are written with ``LEGACY_DECIMALS`` decimals (1 mrad/s, far below what the
motors resolve), stiffness and id as integers. Robot -> host: lines ``A<T1>`` and ``B<T2>``,
the segment temperatures in degC (``\\r\\n`` is accepted too). There is no checksum and no
acknowledgement: a corrupted digit is indistinguishable from a real command, which is why the
checked framing below exists.

Checked framing (version 2, this project's design)
--------------------------------------------------
Little-endian binary frames::

    sync  0xAA 0x55          2 bytes, start of a frame
    version                  u8, CHECKED_VERSION
    kind                     u8, KIND_COMMAND, KIND_TEMPERATURES, KIND_ARM or KIND_STATUS
    sequence                 u16, incremented per frame by the sender, wraps at 2**16
    length                   u16, payload bytes (at most MAX_PAYLOAD_BYTES)
    payload                  `length` bytes
    crc                      u32, zlib.crc32 of version .. payload

Command payload (29 bytes): 4 x f32 wheel speeds (rad/s), 2 x u8 target stiffness,
2 x f32 heater duty (0..1), u8 agent id, u16 watchdog timeout (ms): the legacy payload plus
the heater duty and the firmware watchdog's timeout. Arm payload (3 bytes): u8 agent id,
u16 watchdog timeout (ms). Temperature payload (8 bytes): 2 x f32 segment temperatures (degC).
Status payload (2 bytes, robot -> host with every temperature frame): u8 armed, u8 watchdog
tripped (set when the watchdog stopped the robot, cleared by the next arm frame).

The firmware watchdog (docs/firmware_watchdog.md): an LU starts disarmed and obeys command
frames only after an arm frame; once armed, when no valid command frame has arrived for the
last frame's timeout it stops the wheels, switches the heaters off and disarms, and stays so
until a fresh arm frame. Version 1 (the same frames without the timeout and the arm frame)
could not do this and is rejected as an unknown version.

The decoder resynchronizes after garbage: it scans for the sync bytes, and when a candidate
frame fails (impossible length, bad CRC) it drops one byte and scans again, so a real frame
that starts inside a corrupted one is still found. Every rejection is counted in
``DecoderStats``; sequence gaps count frames lost on the way.
"""

from __future__ import annotations

import dataclasses as dc
import functools
import math
import numbers
import struct
import zlib
from collections.abc import Sequence

import numpy as np

from twosr_drake.bounds import MAX_AGENT_ID, MAX_WHEEL_SPEED_RAD_S

LEGACY_DECIMALS = 3
"""Decimals of the wheel speeds in a legacy command."""

MAX_LINE_BYTES = 64
"""A legacy line longer than this without a newline is garbage and is dropped."""

LEGACY_COMMAND_FIELDS = 7
"""Lines of a legacy command after its ``s``: four wheel speeds, s1, s2 and the agent id."""

SYNC = b"\xaa\x55"
CHECKED_VERSION = 2
KIND_COMMAND = 1
KIND_TEMPERATURES = 2
KIND_ARM = 3
KIND_STATUS = 4
MAX_PAYLOAD_BYTES = 64
"""Longest payload any version-1 frame carries; a longer length field marks a false sync."""

_HEADER = struct.Struct("<2sBBHH")
_CRC = struct.Struct("<I")
_COMMAND_PAYLOAD = struct.Struct("<4f2B2fBH")
_ARM_PAYLOAD = struct.Struct("<BH")
_STATUS_PAYLOAD = struct.Struct("<BB")
_TEMPERATURE_PAYLOAD = struct.Struct("<2f")
MAX_WATCHDOG_TIMEOUT_MS = 65535
"""The longest watchdog timeout a u16 carries."""


class ProtocolError(ValueError):
    """A message that cannot be put on the wire (a value that is not a finite number, an id
    that is not an integer in range, a wrong count). Every encoder raises only this."""


def _raises_protocol_error(encode):
    """The encoder raises only ProtocolError: what a bad value makes float(), numpy or struct
    raise (ValueError, TypeError, OverflowError, struct.error) becomes one, naming the encoder."""

    @functools.wraps(encode)
    def wrapper(*args, **kwargs):
        try:
            return encode(*args, **kwargs)
        except ProtocolError:
            raise
        except (ValueError, TypeError, OverflowError, AttributeError, struct.error) as e:
            raise ProtocolError(f"{encode.__name__}: {e}") from None

    return wrapper


def _agent_id(value) -> int:
    """The agent id as sent: an integer (not a bool, not 1.7 truncated to 1) in 0..MAX_AGENT_ID."""
    if (
        isinstance(value, bool)
        or not isinstance(value, numbers.Integral)
        or not 0 <= int(value) <= MAX_AGENT_ID
    ):
        raise ProtocolError(f"agent id must be an integer in 0..{MAX_AGENT_ID}, got {value!r}")
    return int(value)


@dc.dataclass(frozen=True)
class LUCommand:
    """One command to both LUs.

    Fields:
        wheel_speeds_rad_s: [head w1, head w2, tail w1, tail w2].
        stiffness: target stiffness (s1, s2), 1 asks the firmware to melt and hold a segment
            flexible, 0 to let it solidify (heater off).
        agent_id: robot id the firmware answers to.
        heater_duty: PWM duty per segment, 0..1. Only the checked framing carries it; a
            decoded legacy command has None.
        watchdog_timeout_ms: the firmware watchdog's timeout for this frame (checked framing;
            None in a legacy command, and filled in by ``CheckedFraming`` when None).
    """

    wheel_speeds_rad_s: tuple[float, float, float, float]
    stiffness: tuple[int, int]
    agent_id: int
    heater_duty: tuple[float, float] | None = None
    watchdog_timeout_ms: int | None = None


@dc.dataclass(frozen=True)
class FirmwareStatus:
    """What the LU firmware reports of its watchdog (checked framing)."""

    armed: bool
    watchdog_tripped: bool


@dc.dataclass(frozen=True)
class ArmRequest:
    """An arm frame (checked framing): the LU obeys commands from now on, with this timeout."""

    agent_id: int
    watchdog_timeout_ms: int


@dc.dataclass(frozen=True)
class TemperatureReading:
    """One segment temperature from the robot: segment 1 (head) or 2 (tail), degC."""

    segment: int
    degC: float


@dc.dataclass
class DecoderStats:
    """What a decoder has accepted and rejected so far.

    Fields:
        messages: complete messages returned.
        bytes_discarded: bytes skipped while looking for the start of a message.
        malformed: legacy lines or checked payloads that did not parse.
        crc_errors: checked frames whose CRC did not match.
        version_errors: checked frames of an unknown version (CRC valid).
        sequence_gaps: checked frames missing between two received sequence numbers.
    """

    messages: int = 0
    bytes_discarded: int = 0
    malformed: int = 0
    crc_errors: int = 0
    version_errors: int = 0
    sequence_gaps: int = 0


@_raises_protocol_error
def clip_wheel_speeds(wheel_speeds_rad_s: Sequence[float], clip_rad_s: float) -> np.ndarray:
    """The four wheel speeds clipped to +-clip_rad_s, rejecting anything not finite.

    Each wheel is clipped on its own, as the firmware does; the MPC keeps |w| within the
    lower w_max, so the clip only acts on a faulty command.
    """
    w = np.asarray(wheel_speeds_rad_s, dtype=float)
    if w.shape != (4,):
        raise ProtocolError(f"needs 4 wheel speeds, got shape {w.shape}")
    if not np.all(np.isfinite(w)):
        raise ProtocolError(f"wheel speeds must be finite, got {w.tolist()}")
    return np.clip(w, -clip_rad_s, clip_rad_s)


def _check_command(command: LUCommand) -> None:
    if len(command.stiffness) != 2 or any(s not in (0, 1) for s in command.stiffness):
        raise ProtocolError(f"stiffness must be two values in {{0, 1}}, got {command.stiffness}")
    _agent_id(command.agent_id)


def _legacy_number(value: float) -> str:
    # round() then + 0.0 turns a tiny negative into "0.000" instead of "-0.000".
    return f"{round(float(value), LEGACY_DECIMALS) + 0.0:.{LEGACY_DECIMALS}f}"


@_raises_protocol_error
def encode_legacy_command(command: LUCommand, wheel_speed_clip_rad_s: float) -> bytes:
    """The legacy ASCII message for a command; the heater duty is not part of it."""
    _check_command(command)
    wheels = clip_wheel_speeds(command.wheel_speeds_rad_s, wheel_speed_clip_rad_s)
    values = [_legacy_number(w) for w in wheels]
    values += [str(int(s)) for s in command.stiffness] + [str(_agent_id(command.agent_id))]
    return b"s" + "".join(v + "\n" for v in values).encode("ascii")


@_raises_protocol_error
def encode_legacy_temperatures(temperatures_degC: Sequence[float]) -> bytes:
    """The robot's two legacy lines ``A<T1>`` and ``B<T2>``."""
    t1, t2 = (float(t) for t in temperatures_degC)
    return f"A{t1:.2f}\nB{t2:.2f}\n".encode("ascii")


class _LineSplitter:
    """Splits a byte stream into lines, dropping over-long garbage."""

    def __init__(self, stats: DecoderStats):
        self._buffer = bytearray()
        self._stats = stats

    def feed(self, data: bytes) -> list[bytes]:
        # One pass with a read position and a single deletion at the end: deleting each line
        # from the front of the buffer would make a large read quadratic.
        self._buffer += data
        lines, pos = [], 0
        while True:
            end = self._buffer.find(b"\n", pos)
            if end < 0:
                break
            lines.append(bytes(self._buffer[pos:end]).strip())
            pos = end + 1
        del self._buffer[:pos]
        if len(self._buffer) > MAX_LINE_BYTES:
            self._stats.bytes_discarded += len(self._buffer)
            self._buffer.clear()
        return lines


def _parse_float(text: bytes) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


class LegacyTelemetryDecoder:
    """Host side of the legacy framing: bytes in, TemperatureReadings out.

    A reading that parses but is not finite ("nan" from a broken thermistor) is passed on:
    judging the value is the safety layer's job, not the framing's.
    """

    def __init__(self):
        self.stats = DecoderStats()
        self._lines = _LineSplitter(self.stats)

    def feed(self, data: bytes) -> list[TemperatureReading]:
        readings = []
        for line in self._lines.feed(data):
            if not line:
                continue
            value = _parse_float(line[1:]) if line[:1] in (b"A", b"B") else None
            if value is None:
                self.stats.malformed += 1
                continue
            readings.append(TemperatureReading(1 if line[:1] == b"A" else 2, value))
        self.stats.messages += len(readings)
        return readings


class LegacyCommandDecoder:
    """Robot side of the legacy framing (for test endpoints): bytes in, LUCommands out.

    Waits for ``s``, then for LEGACY_COMMAND_FIELDS lines. Without a checksum only a value that
    does not parse can be detected; the decoder then drops the message and waits for the next
    ``s``.
    """

    def __init__(self):
        self.stats = DecoderStats()
        self._buffer = bytearray()

    def feed(self, data: bytes) -> list[LUCommand]:
        # Linear in the input: a read position moves through the buffer, each candidate
        # message looks at most LEGACY_COMMAND_FIELDS lines of MAX_LINE_BYTES ahead, and the
        # consumed prefix is deleted once at the end.
        buffer = self._buffer
        buffer += data
        commands, pos = [], 0
        while True:
            start = buffer.find(b"s", pos)
            if start < 0:
                self.stats.bytes_discarded += len(buffer) - pos
                pos = len(buffer)
                break
            self.stats.bytes_discarded += start - pos
            pos = start
            fields, end, state = [], pos + 1, "complete"
            for _ in range(LEGACY_COMMAND_FIELDS):
                newline = buffer.find(b"\n", end, end + MAX_LINE_BYTES + 1)
                if newline < 0:
                    state = "overlong" if len(buffer) - end > MAX_LINE_BYTES else "partial"
                    break
                fields.append(bytes(buffer[end:newline]))
                end = newline + 1
            if state == "partial":
                break
            command = self._parse(fields) if state == "complete" else None
            if command is None:
                self.stats.malformed += 1
                pos += 1
                continue
            commands.append(command)
            pos = end
        del buffer[:pos]
        self.stats.messages += len(commands)
        return commands

    @staticmethod
    def _parse(fields: list[bytes]) -> LUCommand | None:
        parsed = [_parse_float(f) for f in fields]
        values = [v for v in parsed if v is not None and math.isfinite(v)]
        if len(values) < len(parsed):
            return None
        if any(v != int(v) for v in values[4:]):
            return None
        s1, s2, agent = (int(v) for v in values[4:])
        if s1 not in (0, 1) or s2 not in (0, 1) or not _plausible(values[:4], agent):
            return None
        w1, w2, w3, w4 = values[:4]
        return LUCommand((w1, w2, w3, w4), (s1, s2), agent)


def _plausible(wheel_speeds_rad_s, agent_id: int) -> bool:
    """What no host of this project sends: a wheel speed past MAX_WHEEL_SPEED_RAD_S (every
    configurable clip is within it) or an agent id outside 0..MAX_AGENT_ID."""
    return (
        all(abs(w) <= MAX_WHEEL_SPEED_RAD_S for w in wheel_speeds_rad_s)
        and 0 <= agent_id <= MAX_AGENT_ID
    )


@_raises_protocol_error
def encode_frame(kind: int, sequence: int, payload: bytes, version: int = CHECKED_VERSION) -> bytes:
    """One checked frame around a payload."""
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise ProtocolError(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD_BYTES}")
    body = _HEADER.pack(SYNC, version, kind, sequence % 65536, len(payload))[len(SYNC) :] + payload
    return SYNC + body + _CRC.pack(zlib.crc32(body))


def _check_watchdog_timeout(timeout_ms) -> int:
    if (
        isinstance(timeout_ms, bool)
        or not isinstance(timeout_ms, numbers.Real)
        or not math.isfinite(float(timeout_ms))
        or int(float(timeout_ms)) != timeout_ms
        or not 0 < float(timeout_ms) <= MAX_WATCHDOG_TIMEOUT_MS
    ):
        raise ProtocolError(
            f"watchdog timeout must be an integer in 1..{MAX_WATCHDOG_TIMEOUT_MS} ms, "
            f"got {timeout_ms!r}"
        )
    return int(float(timeout_ms))


@_raises_protocol_error
def encode_checked_command(
    command: LUCommand, sequence: int, wheel_speed_clip_rad_s: float
) -> bytes:
    """The checked frame of a command, heater duty (clipped to 0..1) and watchdog timeout included."""
    _check_command(command)
    if command.heater_duty is None:
        raise ProtocolError("the checked framing needs the heater duty")
    timeout_ms = _check_watchdog_timeout(command.watchdog_timeout_ms)
    duty = np.asarray(command.heater_duty, dtype=float)
    if duty.shape != (2,) or not np.all(np.isfinite(duty)):
        raise ProtocolError(f"heater duty must be 2 finite values, got {command.heater_duty}")
    wheels = clip_wheel_speeds(command.wheel_speeds_rad_s, wheel_speed_clip_rad_s)
    payload = _COMMAND_PAYLOAD.pack(
        *wheels,
        *(int(s) for s in command.stiffness),
        *np.clip(duty, 0.0, 1.0),
        _agent_id(command.agent_id),
        timeout_ms,
    )
    return encode_frame(KIND_COMMAND, sequence, payload)


@_raises_protocol_error
def encode_checked_arm(arm: ArmRequest, sequence: int) -> bytes:
    """The checked arm frame: the LU obeys command frames from its arrival on."""
    return encode_frame(
        KIND_ARM,
        sequence,
        _ARM_PAYLOAD.pack(
            _agent_id(arm.agent_id), _check_watchdog_timeout(arm.watchdog_timeout_ms)
        ),
    )


@_raises_protocol_error
def encode_checked_status(status: FirmwareStatus, sequence: int) -> bytes:
    """The robot's checked status frame (armed, watchdog tripped)."""
    return encode_frame(
        KIND_STATUS, sequence, _STATUS_PAYLOAD.pack(int(status.armed), int(status.watchdog_tripped))
    )


@_raises_protocol_error
def encode_checked_temperatures(temperatures_degC: Sequence[float], sequence: int) -> bytes:
    """The robot's checked frame of its two segment temperatures."""
    return encode_frame(
        KIND_TEMPERATURES,
        sequence,
        _TEMPERATURE_PAYLOAD.pack(*(float(t) for t in temperatures_degC)),
    )


@dc.dataclass(frozen=True)
class Frame:
    """A checked frame that passed its CRC."""

    version: int
    kind: int
    sequence: int
    payload: bytes


class FrameDecoder:
    """Incremental decoder of checked frames: bytes in, CRC-valid frames out."""

    def __init__(self):
        self.stats = DecoderStats()
        self._buffer = bytearray()
        self._last_sequence: int | None = None

    def feed(self, data: bytes) -> list[Frame]:
        # Linear in the input: a read position moves through the buffer (a false start
        # advances it by one byte) and the consumed prefix is deleted once at the end.
        buffer = self._buffer
        buffer += data
        frames, pos = [], 0
        while True:
            start = buffer.find(SYNC, pos)
            if start < 0:
                # Keep a last byte that may be the first half of a sync split across reads.
                keep = 1 if buffer[-1:] == SYNC[:1] and len(buffer) > pos else 0
                self.stats.bytes_discarded += len(buffer) - keep - pos
                pos = len(buffer) - keep
                break
            self.stats.bytes_discarded += start - pos
            pos = start
            if len(buffer) - pos < _HEADER.size:
                break
            _, version, kind, sequence, length = _HEADER.unpack_from(buffer, pos)
            if length > MAX_PAYLOAD_BYTES:
                self.stats.bytes_discarded += 1
                pos += 1
                continue
            total = _HEADER.size + length + _CRC.size
            if len(buffer) - pos < total:
                break
            body = bytes(buffer[pos + len(SYNC) : pos + _HEADER.size + length])
            (crc,) = _CRC.unpack_from(buffer, pos + _HEADER.size + length)
            if crc != zlib.crc32(body):
                self.stats.crc_errors += 1
                self.stats.bytes_discarded += 1
                pos += 1
                continue
            pos += total
            if version != CHECKED_VERSION:
                self.stats.version_errors += 1
                continue
            self._count_gap(sequence)
            frames.append(Frame(version, kind, sequence, body[_HEADER.size - len(SYNC) :]))
        del buffer[:pos]
        return frames

    def _count_gap(self, sequence: int) -> None:
        if self._last_sequence is not None:
            self.stats.sequence_gaps += (sequence - self._last_sequence - 1) % 65536
        self._last_sequence = sequence


class CheckedTelemetryDecoder:
    """Host side of the checked framing: bytes in, TemperatureReadings out; the newest
    FirmwareStatus is kept in ``firmware_status`` (None before the first)."""

    def __init__(self):
        self._frames = FrameDecoder()
        self.stats = self._frames.stats
        self.firmware_status: FirmwareStatus | None = None

    def feed(self, data: bytes) -> list[TemperatureReading]:
        readings = []
        for frame in self._frames.feed(data):
            if frame.kind == KIND_STATUS and len(frame.payload) == _STATUS_PAYLOAD.size:
                armed, tripped = _STATUS_PAYLOAD.unpack(frame.payload)
                self.firmware_status = FirmwareStatus(bool(armed), bool(tripped))
                self.stats.messages += 1
                continue
            if frame.kind != KIND_TEMPERATURES or len(frame.payload) != _TEMPERATURE_PAYLOAD.size:
                self.stats.malformed += 1
                continue
            t1, t2 = _TEMPERATURE_PAYLOAD.unpack(frame.payload)
            readings += [TemperatureReading(1, t1), TemperatureReading(2, t2)]
            self.stats.messages += 1
        return readings


class CheckedCommandDecoder:
    """Robot side of the checked framing: bytes in, LUCommands and ArmRequests out.

    A CRC only proves the frame arrived as sent; the values are checked as the legacy decoder
    checks its digits, so a host bug cannot command what the firmware cannot do: wheel speeds
    and duties must be finite, stiffness 0 or 1, duty within 0..1, the timeout positive.
    A frame that fails counts as malformed and is dropped.
    """

    def __init__(self):
        self._frames = FrameDecoder()
        self.stats = self._frames.stats

    def feed(self, data: bytes) -> list[LUCommand | ArmRequest]:
        messages = []
        for frame in self._frames.feed(data):
            message = self._parse(frame)
            if message is None:
                self.stats.malformed += 1
                continue
            messages.append(message)
            self.stats.messages += 1
        return messages

    @staticmethod
    def _parse(frame: Frame) -> LUCommand | ArmRequest | None:
        if frame.kind == KIND_ARM and len(frame.payload) == _ARM_PAYLOAD.size:
            agent, timeout_ms = _ARM_PAYLOAD.unpack(frame.payload)
            return ArmRequest(agent, timeout_ms) if timeout_ms > 0 else None
        if frame.kind != KIND_COMMAND or len(frame.payload) != _COMMAND_PAYLOAD.size:
            return None
        values = _COMMAND_PAYLOAD.unpack(frame.payload)
        wheels, stiffness, duty = values[0:4], values[4:6], values[6:8]
        agent, timeout_ms = values[8], values[9]
        if not all(math.isfinite(v) for v in wheels + duty):
            return None
        if any(s not in (0, 1) for s in stiffness) or not all(0.0 <= d <= 1.0 for d in duty):
            return None
        if timeout_ms == 0 or not _plausible(wheels, agent):
            return None
        return LUCommand(tuple(wheels), tuple(stiffness), agent, tuple(duty), timeout_ms)


class LegacyFraming:
    """The public firmware's framing, both directions."""

    name = "legacy"

    def encode_command(self, command: LUCommand, wheel_speed_clip_rad_s: float) -> bytes:
        return encode_legacy_command(command, wheel_speed_clip_rad_s)

    def encode_temperatures(self, temperatures_degC: Sequence[float]) -> bytes:
        return encode_legacy_temperatures(temperatures_degC)

    def telemetry_decoder(self) -> LegacyTelemetryDecoder:
        return LegacyTelemetryDecoder()

    def command_decoder(self) -> LegacyCommandDecoder:
        return LegacyCommandDecoder()

    def encode_arm(self, agent_id: int) -> bytes:
        """Nothing: the legacy firmware has no arm frame and no watchdog."""
        return b""


DEFAULT_WATCHDOG_TIMEOUT_MS = 200
"""HardwareParams.watchdog_timeout_s in ms, for framings built without parameters."""


class CheckedFraming:
    """The checked framing, both directions; numbers the frames it encodes.

    Args:
        watchdog_timeout_ms: the timeout put in every command and arm frame that does not
            carry its own.
    """

    name = "checked"

    def __init__(self, watchdog_timeout_ms: int = DEFAULT_WATCHDOG_TIMEOUT_MS):
        self.watchdog_timeout_ms = _check_watchdog_timeout(watchdog_timeout_ms)
        self._sequence = 0

    def _next_sequence(self) -> int:
        sequence = self._sequence
        self._sequence = (self._sequence + 1) % 65536
        return sequence

    def encode_command(self, command: LUCommand, wheel_speed_clip_rad_s: float) -> bytes:
        if command.watchdog_timeout_ms is None:
            command = dc.replace(command, watchdog_timeout_ms=self.watchdog_timeout_ms)
        return encode_checked_command(command, self._next_sequence(), wheel_speed_clip_rad_s)

    def encode_arm(self, agent_id: int) -> bytes:
        return encode_checked_arm(
            ArmRequest(agent_id, self.watchdog_timeout_ms), self._next_sequence()
        )

    def encode_temperatures(self, temperatures_degC: Sequence[float]) -> bytes:
        return encode_checked_temperatures(temperatures_degC, self._next_sequence())

    def encode_status(self, status: FirmwareStatus) -> bytes:
        return encode_checked_status(status, self._next_sequence())

    def telemetry_decoder(self) -> CheckedTelemetryDecoder:
        return CheckedTelemetryDecoder()

    def command_decoder(self) -> CheckedCommandDecoder:
        return CheckedCommandDecoder()


def make_framing(
    name: str, watchdog_timeout_ms: int = DEFAULT_WATCHDOG_TIMEOUT_MS
) -> LegacyFraming | CheckedFraming:
    """The framing named by ``HardwareParams.framing``: "legacy" or "checked"."""
    if name == "legacy":
        return LegacyFraming()
    if name == "checked":
        return CheckedFraming(watchdog_timeout_ms)
    raise ValueError(f"unknown framing {name!r}; expected 'legacy' or 'checked'")
