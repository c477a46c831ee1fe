"""Encoders raise only ProtocolError; agent ids are integers in range; decoders drop what no
host of this project sends (issue 19, item 6)."""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from twosr_drake.bounds import MAX_AGENT_ID, MAX_WHEEL_SPEED_RAD_S
from twosr_drake.hardware_interface.protocol import (
    ArmRequest,
    CheckedCommandDecoder,
    CheckedFraming,
    FirmwareStatus,
    LegacyCommandDecoder,
    LUCommand,
    ProtocolError,
    clip_wheel_speeds,
    encode_checked_arm,
    encode_checked_command,
    encode_checked_status,
    encode_checked_temperatures,
    encode_frame,
    encode_legacy_command,
    encode_legacy_temperatures,
)

CLIP_RAD_S = 15.0
GOOD = LUCommand((1.0, -1.0, 0.5, 0.0), (1, 0), 7, (0.5, 0.0), 200)


@pytest.mark.parametrize("agent_id", [1.7, -1, MAX_AGENT_ID + 1, True, "1", None, math.nan])
def test_an_agent_id_that_is_not_an_integer_in_range_is_refused_not_truncated(agent_id):
    command = LUCommand(GOOD.wheel_speeds_rad_s, GOOD.stiffness, agent_id, GOOD.heater_duty, 200)
    for encode in (
        lambda: encode_legacy_command(command, CLIP_RAD_S),
        lambda: encode_checked_command(command, 0, CLIP_RAD_S),
        lambda: encode_checked_arm(ArmRequest(agent_id, 200), 0),
        lambda: CheckedFraming().encode_arm(agent_id),
    ):
        with pytest.raises(ProtocolError, match="agent id must be an integer"):
            encode()


HOSTILE = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True),
    st.text(max_size=3),
    st.lists(st.floats(), max_size=5),
    st.just(object()),
)


@settings(max_examples=100, deadline=None, database=None, derandomize=True)
@given(
    wheels=HOSTILE,
    stiffness=HOSTILE,
    agent=HOSTILE,
    duty=HOSTILE,
    timeout=HOSTILE,
    sequence=HOSTILE,
    temperatures=HOSTILE,
    kind=HOSTILE,
    payload=st.one_of(st.binary(max_size=80), HOSTILE),
)
def test_every_encoder_raises_only_protocol_error(
    wheels, stiffness, agent, duty, timeout, sequence, temperatures, kind, payload
):
    command = LUCommand(wheels, stiffness, agent, duty, timeout)
    encoders = (
        lambda: encode_legacy_command(command, CLIP_RAD_S),
        lambda: encode_checked_command(command, sequence, CLIP_RAD_S),
        lambda: encode_checked_arm(ArmRequest(agent, timeout), sequence),
        lambda: encode_checked_status(FirmwareStatus(stiffness, duty), sequence),
        lambda: encode_checked_temperatures(temperatures, sequence),
        lambda: encode_legacy_temperatures(temperatures),
        lambda: encode_frame(kind, sequence, payload),
        lambda: clip_wheel_speeds(wheels, CLIP_RAD_S),
        lambda: CheckedFraming(timeout).encode_command(command, CLIP_RAD_S),
        lambda: encode_legacy_command(None, CLIP_RAD_S),
    )
    for encode in encoders:
        try:
            encode()
        except ProtocolError:
            pass


def test_what_struct_float_and_numpy_raise_arrives_as_protocol_error():
    for encode, fragment in (
        (lambda: encode_checked_temperatures([1e300, 20.0], 0), "float too large"),
        (lambda: encode_checked_temperatures([1.0, 2.0, 3.0], 0), "expected 2 items"),
        (lambda: encode_legacy_temperatures(["abc", 20.0]), "could not convert"),
        (lambda: encode_frame(300, 0, b""), "ubyte format"),
        (lambda: encode_frame(1, 0.5, b""), "not an integer"),
        (lambda: encode_checked_status(None, 0), "armed"),
    ):
        with pytest.raises(ProtocolError, match=fragment) as error:
            encode()
        assert not isinstance(error.value, struct.error)


def _legacy(wheels, stiffness, agent) -> bytes:
    return b"s" + b"".join(f"{v}\n".encode() for v in (*wheels, *stiffness, agent))


def test_the_legacy_decoder_drops_out_of_range_agent_ids_and_wheel_speeds():
    decoder = LegacyCommandDecoder()
    assert decoder.feed(_legacy((0, 0, 0, 0), (0, 0), -5)) == []
    assert decoder.feed(_legacy((1e300, 0, 0, 0), (0, 0), 1)) == []
    assert decoder.feed(_legacy((0, 0, 0, -(MAX_WHEEL_SPEED_RAD_S + 1)), (0, 0), 1)) == []
    assert decoder.feed(_legacy((0, 0, 0, 0), (0, 0), MAX_AGENT_ID + 1)) == []
    assert decoder.stats.malformed == 4
    (command,) = decoder.feed(_legacy((MAX_WHEEL_SPEED_RAD_S, 0, 0, 0), (1, 0), MAX_AGENT_ID))
    assert (
        command.agent_id == MAX_AGENT_ID and command.wheel_speeds_rad_s[0] == MAX_WHEEL_SPEED_RAD_S
    )
    # Whatever a host encodes within the largest clip decodes to itself.
    (command,) = decoder.feed(encode_legacy_command(GOOD, MAX_WHEEL_SPEED_RAD_S))
    assert (
        command.agent_id == GOOD.agent_id and command.wheel_speeds_rad_s == GOOD.wheel_speeds_rad_s
    )


def test_the_checked_decoder_drops_wheel_speeds_past_the_bound():
    from twosr_drake.hardware_interface import protocol

    # A CRC-valid frame a buggy host could send: 1e30 rad/s fits an f32.
    payload = protocol._COMMAND_PAYLOAD.pack(1e30, 0.0, 0.0, 0.0, 0, 0, 0.0, 0.0, 1, 200)
    frame = encode_frame(protocol.KIND_COMMAND, 0, payload)
    decoder = CheckedCommandDecoder()
    assert (
        decoder.feed(frame) == [] and decoder.stats.malformed == 1 and decoder.stats.crc_errors == 0
    )
    (command,) = decoder.feed(encode_checked_command(GOOD, 1, CLIP_RAD_S))
    assert command.agent_id == GOOD.agent_id
