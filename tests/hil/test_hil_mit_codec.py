"""MIT mini-cheetah codec: exact frames, firmware rounding, clamping, DBC/cantools cross-check."""

import math

import cantools
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from numpy.testing import assert_allclose

from cosim.hil.protocols.mit.dbc import MIT_AK80_9_DBC, mit_dbc_text
from cosim.hil.protocols import ProtocolError, get_protocol, known_protocols, register_protocol
from cosim.hil.protocols.mit.codec import (
    ENTER_MOTOR_MODE,
    EXIT_MOTOR_MODE,
    MIT_MODELS,
    SET_ZERO,
    MitCodecError,
    MitCommand,
    MitModel,
    decode_command,
    decode_reply,
    encode_command,
    encode_reply,
    float_to_uint,
    get_mit_model,
    special_frame_kind,
    uint_to_float,
    unpack_command_fields,
)
from cosim.hil.protocols.mit.protocol import MitProtocol

MODELS = sorted(MIT_MODELS)
AK80_9 = MIT_MODELS["AK80-9"]
SETTINGS = settings(max_examples=150, deadline=None)


# -- an independent reference of the firmware arithmetic, in numpy float32 ---------------
def ref_float_to_uint(x, lo, hi, bits):
    f = np.float32
    lo, hi = f(lo), f(hi)
    with np.errstate(over="ignore", invalid="ignore"):
        v = f(x)
    v = np.fmin(np.fmax(lo, v), hi)  # C fminf/fmaxf: NaN loses
    span = f(hi - lo)
    return int(f(f(f(v - lo) * f((1 << bits) - 1)) / span))


def ref_uint_to_float(u, lo, hi, bits):
    f = np.float32
    span = f(f(hi) - f(lo))
    return float(f(f(f(u) * span) / f((1 << bits) - 1)) + f(lo))


def lsb(lo, hi, bits):
    return (hi - lo) / ((1 << bits) - 1)


FIELDS = [  # (name, bits, min attr)
    ("position", 16, "position"),
    ("velocity", 12, "velocity"),
    ("kp", 12, "kp"),
    ("kd", 12, "kd"),
    ("torque", 12, "torque"),
]


def rng_of(model, attr):
    return getattr(model, f"{attr}_min"), getattr(model, f"{attr}_max")


# ------------------------------------------------------------------------ exact frames
def test_zero_torque_command_frame_is_exact():
    # p = v = 0 at mid-range, kp = kd = 0, tau = 0: the frame of the CubeMars manual
    assert encode_command(AK80_9, MitCommand()).hex().upper() == "7FFF7FF0000007FF"


@pytest.mark.parametrize("name", MODELS)
def test_zero_command_same_for_every_symmetric_model(name):
    assert encode_command(MIT_MODELS[name], MitCommand()) == bytes.fromhex("7FFF7FF0000007FF")


def test_special_frames_are_exact():
    assert ENTER_MOTOR_MODE == bytes.fromhex("FFFFFFFFFFFFFFFC")
    assert EXIT_MOTOR_MODE == bytes.fromhex("FFFFFFFFFFFFFFFD")
    assert SET_ZERO == bytes.fromhex("FFFFFFFFFFFFFFFE")
    assert [special_frame_kind(f) for f in (ENTER_MOTOR_MODE, EXIT_MOTOR_MODE, SET_ZERO)] == ["enter", "exit", "zero"]
    assert special_frame_kind(bytes.fromhex("7FFF7FF0000007FF")) is None
    proto = MitProtocol(motor_ids=(3, 4))
    assert proto.enter_frames() == [(3, ENTER_MOTOR_MODE), (4, ENTER_MOTOR_MODE)]
    assert proto.exit_frames() == [(3, EXIT_MOTOR_MODE), (4, EXIT_MOTOR_MODE)]
    assert proto.zero_frames() == [(3, SET_ZERO), (4, SET_ZERO)]


def test_special_frame_is_not_a_command():
    with pytest.raises(MitCodecError, match="enter special frame"):
        decode_command(AK80_9, ENTER_MOTOR_MODE)


def test_field_limits_map_to_the_ends_and_beyond_is_clamped():
    for name, bits, attr in FIELDS:
        lo, hi = rng_of(AK80_9, attr)
        top = (1 << bits) - 1
        assert float_to_uint(lo, lo, hi, bits) == 0
        assert float_to_uint(hi, lo, hi, bits) == top
        assert float_to_uint(hi + 100.0, lo, hi, bits) == top
        assert float_to_uint(lo - 100.0, lo, hi, bits) == 0
        assert float_to_uint(math.inf, lo, hi, bits) == top
        assert float_to_uint(-math.inf, lo, hi, bits) == 0
        assert float_to_uint(1e300, lo, hi, bits) == top
        assert float_to_uint(math.nan, lo, hi, bits) == 0
        assert uint_to_float(0, lo, hi, bits) == pytest.approx(lo, abs=1e-6)
        assert uint_to_float(top, lo, hi, bits) == pytest.approx(hi, abs=1e-5)


def test_command_beyond_range_decodes_to_the_limits():
    c = decode_command(AK80_9, encode_command(AK80_9, MitCommand(100.0, -900.0, 1e4, -3.0, 1e9)))
    assert_allclose([c.position, c.velocity, c.kp, c.kd, c.torque], [12.5, -50.0, 500.0, 0.0, 18.0], atol=1e-5)


def test_reply_lengths_and_fields():
    six = encode_reply(AK80_9, 7, 1.0, -2.0, 3.0)
    eight = encode_reply(AK80_9, 7, 1.0, -2.0, 3.0, temperature=41.0, error_code=2)
    assert len(six) == 6 and eight[:6] == six and eight[6:] == bytes((41, 2))
    fb = decode_reply(AK80_9, eight)
    assert (fb.motor_id, fb.temperature, fb.error_code) == (7, 41.0, 2)
    assert_allclose(fb.position, 1.0, atol=lsb(-12.5, 12.5, 16))
    assert_allclose(fb.velocity, -2.0, atol=lsb(-50, 50, 12))
    assert_allclose(fb.torque, 3.0, atol=lsb(-18, 18, 12))
    fb6 = decode_reply(AK80_9, six)
    assert fb6.temperature is None and fb6.error_code is None
    with pytest.raises(MitCodecError, match="7 bytes"):
        decode_reply(AK80_9, bytes(7))
    with pytest.raises(MitCodecError, match="both"):
        encode_reply(AK80_9, 1, 0, 0, 0, temperature=20.0)


# ------------------------------------------------------------ firmware rounding, hypothesis
wide = st.floats(allow_nan=True, allow_infinity=True, width=64)


@SETTINGS
@given(x=wide, field=st.sampled_from(FIELDS), name=st.sampled_from(MODELS))
def test_float_to_uint_is_bit_exact_with_float32_firmware(x, field, name):
    _, bits, attr = field
    lo, hi = rng_of(MIT_MODELS[name], attr)
    assert float_to_uint(x, lo, hi, bits) == ref_float_to_uint(x, lo, hi, bits)


@SETTINGS
@given(u=st.integers(0, 65535), field=st.sampled_from(FIELDS), name=st.sampled_from(MODELS))
def test_uint_to_float_is_bit_exact_and_round_trip_loses_at_most_one_lsb(u, field, name):
    _, bits, attr = field
    u &= (1 << bits) - 1
    lo, hi = rng_of(MIT_MODELS[name], attr)
    x = uint_to_float(u, lo, hi, bits)
    assert x == ref_uint_to_float(u, lo, hi, bits)
    # truncation in float32: the firmware's raw -> value -> raw is u or u-1, never more
    assert u - float_to_uint(x, lo, hi, bits) in (0, 1)


@SETTINGS
@given(
    name=st.sampled_from(MODELS),
    k=st.lists(st.floats(-2.0, 2.0), min_size=5, max_size=5),
)
def test_command_round_trip_within_one_lsb_and_clamped(name, k):
    m = MIT_MODELS[name]
    values = []
    for (fname, bits, attr), s in zip(FIELDS, k):
        lo, hi = rng_of(m, attr)
        values.append(lo + (s + 1.0) / 2.0 * (hi - lo) * 1.0)  # spans [lo - span/2, hi + span/2]
    values = [v * 1.0 for v in values]
    cmd = MitCommand(*values)
    data = encode_command(m, cmd)
    assert special_frame_kind(data) is None
    back = decode_command(m, data)
    # the one exception to one LSB: a torque code that would make the payload a special frame
    # is stepped down to FFB (test_command_never_encodes_a_special_frame)
    collided = unpack_command_fields(data) == (0xFFFF, 0xFFF, 0xFFF, 0xFFF, 0xFFB)
    for (fname, bits, attr), v in zip(FIELDS, values):
        lo, hi = rng_of(m, attr)
        expected = min(max(v, lo), hi)
        got = getattr(back, fname)
        assert lo - 1e-5 <= got <= hi + 1e-5
        # truncation: never above the clamped value by more than float32 noise, below by < 1 LSB
        n_lsb = 4.0001 if (collided and fname == "torque") else 1.0001
        assert_allclose(got, expected, atol=n_lsb * lsb(lo, hi, bits) + 1e-5 * max(abs(lo), abs(hi)))


@pytest.mark.parametrize("code", [0xFFC, 0xFFD, 0xFFE])
@pytest.mark.parametrize("name", MODELS)
def test_command_never_encodes_a_special_frame(name, code):
    # p, v, kp, kd at their maxima and torque code FFC..FFE would be the enter / exit / zero
    # frame (hypothesis found FFE); the encoder steps the torque down to FFB instead
    m = MIT_MODELS[name]
    lo, hi = m.torque_min, m.torque_max
    torque = uint_to_float(code, lo, hi, 12)
    data = encode_command(m, MitCommand(m.position_max, m.velocity_max, m.kp_max, m.kd_max, torque))
    assert special_frame_kind(data) is None
    assert unpack_command_fields(data) == (0xFFFF, 0xFFF, 0xFFF, 0xFFF, 0xFFB)
    back = decode_command(m, data)
    assert back.torque <= torque
    assert_allclose(back.torque, torque, atol=4.0001 * lsb(lo, hi, 12))


@SETTINGS
@given(data=st.binary(min_size=8, max_size=8), name=st.sampled_from(MODELS))
def test_random_command_frames_decode_in_range_and_reencode_within_one_lsb(data, name):
    m = MIT_MODELS[name]
    if special_frame_kind(data):
        return
    c = decode_command(m, data)
    again = encode_command(m, c)
    for (fname, bits, attr), a, b in zip(FIELDS, unpack_command_fields(data), unpack_command_fields(again)):
        lo, hi = rng_of(m, attr)
        assert lo - 1e-5 <= getattr(c, fname) <= hi + 1e-5
        assert a - b in (0, 1)


@SETTINGS
@given(data=st.binary(min_size=8, max_size=8), name=st.sampled_from(MODELS))
def test_random_reply_frames_decode_in_range(data, name):
    m = MIT_MODELS[name]
    fb = decode_reply(m, data)
    assert m.position_min - 1e-5 <= fb.position <= m.position_max + 1e-5
    assert m.velocity_min - 1e-5 <= fb.velocity <= m.velocity_max + 1e-5
    assert m.torque_min - 1e-5 <= fb.torque <= m.torque_max + 1e-5
    assert (fb.motor_id, fb.error_code) == (data[0], data[7])


# ----------------------------------------------------------------------- DBC / cantools
def test_shipped_dbc_is_the_generated_one():
    assert MIT_AK80_9_DBC.read_text() == mit_dbc_text("AK80-9", motor_id=1, master_id=0)


def _db(name):
    return cantools.database.load_string(mit_dbc_text(name, motor_id=1, master_id=0), database_format="dbc")


_DBS = {name: _db(name) for name in MODELS}


def _raw(msg, data):
    return msg.decode(data, scaling=False)


@SETTINGS
@given(name=st.sampled_from(MODELS), k=st.lists(st.floats(0.0, 1.0), min_size=5, max_size=5))
def test_hand_encoder_agrees_with_cantools_to_one_lsb(name, k):
    m = MIT_MODELS[name]
    msg = _DBS[name].get_message_by_name("MIT_COMMAND")
    values = {}
    for (fname, bits, attr), s in zip(FIELDS, k):
        lo, hi = rng_of(m, attr)
        values[fname] = lo + s * (hi - lo)
    hand = _raw(msg, encode_command(m, MitCommand(**values)))
    ref = _raw(msg, msg.encode(values, strict=False))
    for fname, _, _ in FIELDS:
        assert abs(hand[fname] - ref[fname]) <= 1, (fname, hand[fname], ref[fname])


@SETTINGS
@given(name=st.sampled_from(MODELS), data=st.binary(min_size=8, max_size=8))
def test_hand_decoders_agree_with_cantools(name, data):
    m = MIT_MODELS[name]
    cmd_msg = _DBS[name].get_message_by_name("MIT_COMMAND")
    rep_msg = _DBS[name].get_message_by_name("MIT_REPLY")
    ref = cmd_msg.decode(data)
    if not special_frame_kind(data):
        c = decode_command(m, data)
        for fname, bits, attr in FIELDS:
            lo, hi = rng_of(m, attr)
            assert_allclose(getattr(c, fname), ref[fname], rtol=1e-6, atol=1e-6 * (hi - lo))
    r = rep_msg.decode(data)
    fb = decode_reply(m, data)
    assert_allclose([fb.position, fb.velocity, fb.torque], [r["position"], r["velocity"], r["torque"]], rtol=1e-6, atol=1e-4)
    assert (fb.motor_id, fb.temperature, fb.error_code) == (r["motor_id"], r["temperature"], r["error_code"])
    # the 6-byte reply is the 8-byte one truncated
    r6 = rep_msg.decode(data[:6], allow_truncated=True)
    fb6 = decode_reply(m, data[:6])
    assert_allclose([fb6.position, fb6.velocity, fb6.torque], [r6["position"], r6["velocity"], r6["torque"]], rtol=1e-6, atol=1e-4)


# ------------------------------------------------------------------ models and registry
def test_at_least_three_models_with_source_and_ranges():
    assert {"AK10-9", "AK60-6", "AK70-10", "AK80-9"} <= set(MIT_MODELS)
    assert_allclose(
        [MIT_MODELS[n].torque_max for n in ("AK10-9", "AK60-6", "AK70-10", "AK80-9")], [65.0, 15.0, 25.0, 18.0]
    )
    assert all("TMotorCANControl" in m.source for m in MIT_MODELS.values())


def test_unknown_model_lists_known():
    with pytest.raises(MitCodecError, match="AK80-9"):
        get_mit_model("AK99-1")


def test_bad_model_range_rejected():
    with pytest.raises(MitCodecError, match="torque range"):
        MitModel("bad", torque_min=5.0, torque_max=-5.0)


def test_protocol_registry_by_name():
    proto = get_protocol("mit", model="AK70-10", motor_ids=(1, 2))
    assert isinstance(proto, MitProtocol) and proto.models[0].name == "AK70-10"
    assert "mit" in known_protocols()
    with pytest.raises(ProtocolError, match="known: .*mit"):
        get_protocol("canopen-xyz")
    register_protocol("test-mit-alias", MitProtocol)
    assert isinstance(get_protocol("test-mit-alias"), MitProtocol)


def test_protocol_validation():
    with pytest.raises(ProtocolError, match="not unique"):
        MitProtocol(motor_ids=(1, 1))
    with pytest.raises(ProtocolError, match="master id"):
        MitProtocol(motor_ids=(0,))
    with pytest.raises(ProtocolError, match="reply_bytes"):
        MitProtocol(reply_bytes=7)
    with pytest.raises(ProtocolError, match="2 models for 1"):
        MitProtocol(model=("AK80-9", "AK10-9"), motor_ids=(1,))


def test_protocol_parse_reply_rejects_malformed():
    proto = MitProtocol(motor_ids=(1, 2))
    ok = encode_reply(AK80_9, 2, 0.5, 0.0, 0.0, 30.0, 0)
    j, q, qd, tau, err = proto.parse_reply(0, ok)
    assert j == 1 and err == 0
    assert_allclose(q, 0.5, atol=lsb(-12.5, 12.5, 16))
    assert proto.parse_reply(5, ok) is None  # not on the reply id
    with pytest.raises(MitCodecError, match="unknown motor id 9"):
        proto.parse_reply(0, encode_reply(AK80_9, 9, 0, 0, 0, 30.0, 0))
    with pytest.raises(MitCodecError, match="expected 8"):
        proto.parse_reply(0, ok[:6])
    assert proto.node_of(0, ok) == 2 and proto.node_of(1, bytes(8)) == 1
