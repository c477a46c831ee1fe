"""Both framings: exact legacy bytes, checked layout, round trips, CRC rejection, resync."""

import random
import struct
import zlib

import numpy as np
import pytest

from twosr_drake.hardware_interface.protocol import (
    ArmRequest,
    CheckedCommandDecoder,
    CheckedFraming,
    CheckedTelemetryDecoder,
    FrameDecoder,
    LegacyCommandDecoder,
    LegacyFraming,
    LegacyTelemetryDecoder,
    LUCommand,
    ProtocolError,
    TemperatureReading,
    encode_checked_command,
    encode_checked_temperatures,
    encode_frame,
    encode_legacy_command,
    encode_legacy_temperatures,
    make_framing,
)

CLIP = 15.0


def _feed_bytewise(decoder, data: bytes) -> list:
    out = []
    for i in range(len(data)):
        out += decoder.feed(data[i : i + 1])
    return out


# Legacy framing (the authors' public firmware: "s" then seven newline-terminated values).


def test_legacy_command_bytes_follow_the_firmware_format():
    command = LUCommand((1.5, -2.0, 0.25, 0.0), (1, 0), 3)
    assert encode_legacy_command(command, CLIP) == b"s1.500\n-2.000\n0.250\n0.000\n1\n0\n3\n"


def test_legacy_command_clips_wheel_speeds_and_never_writes_negative_zero():
    command = LUCommand((20.0, -30.0, -0.0001, 14.9999), (0, 1), 1)
    assert encode_legacy_command(command, CLIP) == b"s15.000\n-15.000\n0.000\n15.000\n0\n1\n1\n"


@pytest.mark.parametrize(
    "bad",
    [
        LUCommand((float("nan"), 0.0, 0.0, 0.0), (0, 0), 1),
        LUCommand((0.0, float("inf"), 0.0, 0.0), (0, 0), 1),
        LUCommand((0.0, 0.0, 0.0, 0.0), (2, 0), 1),
        LUCommand((0.0, 0.0, 0.0, 0.0), (0, 0), 256),
    ],
)
def test_legacy_encoder_refuses_what_the_firmware_cannot_take(bad):
    with pytest.raises(ProtocolError):
        encode_legacy_command(bad, CLIP)


def test_legacy_temperature_lines_bytes_and_decoding():
    assert encode_legacy_temperatures([45.25, 61.0]) == b"A45.25\nB61.00\n"
    decoder = LegacyTelemetryDecoder()
    readings = _feed_bytewise(decoder, b"A45.25\r\nB61\nhello\n\nA-3.5\n")
    assert readings == [
        TemperatureReading(1, 45.25),
        TemperatureReading(2, 61.0),
        TemperatureReading(1, -3.5),
    ]
    assert decoder.stats.malformed == 1
    assert decoder.stats.messages == 3


def test_legacy_telemetry_drops_an_overlong_line_and_recovers():
    decoder = LegacyTelemetryDecoder()
    assert decoder.feed(b"x" * 200) == []
    assert decoder.stats.bytes_discarded == 200
    assert decoder.feed(b"B50.5\n") == [TemperatureReading(2, 50.5)]


def test_legacy_command_round_trip_through_garbage_and_a_truncated_message():
    first = LUCommand((1.0, -1.0, 2.5, -2.5), (1, 1), 7)
    second = LUCommand((0.0, 0.125, -9.0, 3.0), (0, 1), 7)
    truncated = encode_legacy_command(first, CLIP)[:9]  # "s1.000\n-1" then cut off
    stream = (
        b"junk"
        + encode_legacy_command(first, CLIP)
        + truncated
        + encode_legacy_command(second, CLIP)
    )
    decoder = LegacyCommandDecoder()
    assert _feed_bytewise(decoder, stream) == [first, second]
    assert decoder.stats.malformed >= 1


# Checked framing (layout written out from the protocol module's docstring).


def _expected_frame(kind, sequence, payload):
    body = struct.pack("<BBHH", 2, kind, sequence, len(payload)) + payload
    return b"\xaa\x55" + body + struct.pack("<I", zlib.crc32(body))


def test_checked_command_frame_layout():
    command = LUCommand((1.5, -2.0, 0.25, 20.0), (1, 0), 9, (0.5, 1.5), 250)
    payload = (
        struct.pack("<4f", 1.5, -2.0, 0.25, 15.0)
        + bytes([1, 0])
        + struct.pack("<2f", 0.5, 1.0)
        + bytes([9])
        + struct.pack("<H", 250)
    )
    assert encode_checked_command(command, 513, CLIP) == _expected_frame(1, 513, payload)


def test_checked_temperature_frame_layout():
    assert encode_checked_temperatures([45.5, 20.25], 7) == _expected_frame(
        2, 7, struct.pack("<2f", 45.5, 20.25)
    )


def test_checked_command_needs_a_finite_heater_duty():
    with pytest.raises(ProtocolError):
        encode_checked_command(LUCommand((0.0,) * 4, (0, 0), 1), 0, CLIP)
    with pytest.raises(ProtocolError):
        encode_checked_command(LUCommand((0.0,) * 4, (0, 0), 1, (float("nan"), 0.0), 200), 0, CLIP)
    with pytest.raises(ProtocolError):  # the watchdog timeout is part of every frame
        encode_checked_command(LUCommand((0.0,) * 4, (0, 0), 1, (0.0, 0.0)), 0, CLIP)


def test_checked_round_trip_both_directions_with_sequence_numbers():
    host, robot = CheckedFraming(), CheckedFraming()
    commands = [LUCommand((0.5 * i, -1.0, 2.0, 0.0), (i % 2, 1), 4, (0.25, 0.0)) for i in range(3)]
    stream = b"".join(host.encode_command(c, CLIP) for c in commands)
    decoded = CheckedCommandDecoder().feed(stream)
    assert [d.stiffness for d in decoded] == [c.stiffness for c in commands]
    for d, c in zip(decoded, commands):
        np.testing.assert_allclose(d.wheel_speeds_rad_s, c.wheel_speeds_rad_s, rtol=1e-6)
        np.testing.assert_allclose(d.heater_duty, c.heater_duty, rtol=1e-6)
        assert d.agent_id == 4
    frames = FrameDecoder().feed(stream)
    assert [f.sequence for f in frames] == [0, 1, 2]
    telemetry = CheckedTelemetryDecoder()
    readings = telemetry.feed(robot.encode_temperatures([61.5, 52.0]))
    assert readings == [TemperatureReading(1, 61.5), TemperatureReading(2, 52.0)]


def test_checked_decoder_rejects_a_bad_crc_and_keeps_the_next_frame():
    framing = CheckedFraming()
    good = framing.encode_temperatures([30.0, 31.0])
    corrupted = bytearray(framing.encode_temperatures([99.0, 99.0]))
    corrupted[10] ^= 0x40  # a payload bit flips on the radio
    after = framing.encode_temperatures([32.0, 33.0])
    decoder = CheckedTelemetryDecoder()
    readings = decoder.feed(good + bytes(corrupted) + after)
    assert [r.degC for r in readings] == [30.0, 31.0, 32.0, 33.0]
    assert decoder.stats.crc_errors == 1
    assert decoder.stats.sequence_gaps == 1  # the rejected frame is missing


def test_checked_decoder_resynchronizes_after_garbage_at_any_split():
    rng = random.Random(4)
    framing = CheckedFraming()
    garbage = bytes(rng.randrange(256) for _ in range(300)) + b"\xaa\x55\x01\x02\x00\x00\x08\x00"
    frames = [framing.encode_temperatures([20.0 + i, 40.0 - i]) for i in range(5)]
    stream = garbage + frames[0] + frames[1] + garbage[:50] + b"".join(frames[2:])
    expected = [t for i in range(5) for t in (20.0 + i, 40.0 - i)]
    for split in (1, 7, 64):
        decoder = CheckedTelemetryDecoder()
        readings = []
        for start in range(0, len(stream), split):
            readings += decoder.feed(stream[start : start + split])
        assert [r.degC for r in readings] == expected
        assert decoder.stats.bytes_discarded > 0


def test_checked_decoder_counts_an_unknown_version_and_a_wrong_kind():
    decoder = CheckedTelemetryDecoder()
    old = encode_frame(2, 0, struct.pack("<2f", 1.0, 2.0), version=1)
    future = encode_frame(2, 0, struct.pack("<2f", 1.0, 2.0), version=3)
    command = encode_frame(1, 1, bytes(29))
    assert decoder.feed(old + future + command) == []
    assert decoder.stats.version_errors == 2
    assert decoder.stats.malformed == 1


def test_make_framing_names():
    assert isinstance(make_framing("legacy"), LegacyFraming)
    assert isinstance(make_framing("checked"), CheckedFraming)
    with pytest.raises(ValueError):
        make_framing("json")


def _command_frame(wheels, stiffness, duty, agent=1, timeout_ms=200, sequence=0):
    payload = struct.pack("<4f2B2fBH", *wheels, *stiffness, *duty, agent, timeout_ms)
    return _expected_frame(1, sequence, payload)


@pytest.mark.parametrize(
    "wheels, stiffness, duty, timeout_ms",
    [
        ((float("nan"), 0.0, 0.0, 0.0), (0, 0), (0.0, 0.0), 200),
        ((0.0, float("inf"), 0.0, 0.0), (0, 0), (0.0, 0.0), 200),
        ((0.0, 0.0, 0.0, 0.0), (7, 0), (0.0, 0.0), 200),
        ((0.0, 0.0, 0.0, 0.0), (0, 0), (5.0, 0.0), 200),
        ((0.0, 0.0, 0.0, 0.0), (0, 0), (0.0, -0.1), 200),
        ((0.0, 0.0, 0.0, 0.0), (0, 0), (0.0, float("nan")), 200),
        ((0.0, 0.0, 0.0, 0.0), (0, 0), (0.0, 0.0), 0),
    ],
)
def test_robot_side_checked_decoder_rejects_out_of_range_values_under_a_valid_crc(
    wheels, stiffness, duty, timeout_ms
):
    good = _command_frame((1.0, 2.0, 3.0, 4.0), (1, 0), (0.5, 0.0), sequence=1)
    decoder = CheckedCommandDecoder()
    decoded = decoder.feed(_command_frame(wheels, stiffness, duty, timeout_ms=timeout_ms) + good)
    assert [d.wheel_speeds_rad_s for d in decoded] == [(1.0, 2.0, 3.0, 4.0)]
    assert decoder.stats.malformed == 1
    assert decoder.stats.crc_errors == 0


def test_arm_frame_round_trip_and_timeout_in_every_command():
    host = CheckedFraming(watchdog_timeout_ms=250)
    stream = host.encode_arm(3) + host.encode_command(
        LUCommand((1.0, 0.0, 0.0, 0.0), (0, 0), 3, (0.0, 0.0)), CLIP
    )
    arm, command = CheckedCommandDecoder().feed(stream)
    assert arm == ArmRequest(3, 250)
    assert command.watchdog_timeout_ms == 250
    frames = FrameDecoder().feed(stream)
    assert [(f.kind, f.sequence) for f in frames] == [(3, 0), (1, 1)]
    assert LegacyFraming().encode_arm(3) == b""  # the legacy firmware cannot be armed


@pytest.mark.parametrize(
    "make_decoder, encode",
    [
        (
            LegacyCommandDecoder,
            lambda i: encode_legacy_command(
                LUCommand((0.001 * i, -1.0, 2.0, 0.0), (i % 2, 0), 1), CLIP
            ),
        ),
        (
            CheckedCommandDecoder,
            lambda i: encode_checked_command(
                LUCommand((0.001 * i, -1.0, 2.0, 0.0), (i % 2, 0), 1, (0.0, 0.0), 200), i, CLIP
            ),
        ),
        (LegacyTelemetryDecoder, lambda i: encode_legacy_temperatures([20.0 + 0.01 * i, 30.0])),
    ],
)
def test_decoders_take_a_200_kB_read_with_garbage_in_one_feed(make_decoder, encode):
    # One read of ~200 kB (the case that took 177 s when every message re-split the buffer):
    # every message is found, in order, and the garbage between them is counted.
    rng = random.Random(11)
    messages, stream = [], bytearray()
    while len(stream) < 200_000:
        i = len(messages)
        messages.append(encode(i))
        garbage = bytes(rng.choice(b"xyz\x00\x7f") for _ in range(rng.randrange(8)))
        # Telemetry lines have no start byte: garbage there is a line of its own.
        stream += (
            messages[-1] + garbage + (b"\n" if make_decoder is LegacyTelemetryDecoder else b"")
        )
    decoder = make_decoder()
    decoded = decoder.feed(bytes(stream))
    if make_decoder is LegacyTelemetryDecoder:
        assert [r.degC for r in decoded[::2]] == pytest.approx(
            [20.0 + 0.01 * i for i in range(len(messages))]
        )
        assert decoder.stats.malformed > 0
    else:
        assert [d.wheel_speeds_rad_s[0] for d in decoded] == pytest.approx(
            [0.001 * i for i in range(len(messages))], abs=1e-6
        )
        assert decoder.stats.bytes_discarded > 0


def test_firmware_status_frames_reach_the_host_decoder_beside_the_temperatures():
    from twosr_drake.hardware_interface.protocol import FirmwareStatus

    robot = CheckedFraming()
    decoder = CheckedTelemetryDecoder()
    assert decoder.firmware_status is None
    stream = robot.encode_temperatures([40.0, 41.0]) + robot.encode_status(
        FirmwareStatus(True, False)
    )
    assert decoder.feed(stream) == [TemperatureReading(1, 40.0), TemperatureReading(2, 41.0)]
    assert decoder.firmware_status == FirmwareStatus(True, False)
    decoder.feed(robot.encode_status(FirmwareStatus(False, True)))
    assert decoder.firmware_status == FirmwareStatus(False, True)
    assert decoder.stats.malformed == 0 and decoder.stats.sequence_gaps == 0
