"""The INNFOS / MINTASCA SCA actuator CAN protocol (QDD, QDD Pro, QDD Lite actuators).

A pure codec: frames (arbitration id, payload bytes) <-> commands and
feedback. No bus, no clock. The HTDA paper's actuators are MINTASCA
QDD Pro-PR60-100-80 (:data:`SCA_MODELS` ``"PR60-100-80"``).

Sources
-------
[SDK]  mintasca/INNFOS_CAN_SDK_STM32 (INNFOS CAN SDK for STM32, V1.5.3),
       ``SCA/SCA_Protocol.h`` (command codes, ``Velocity_Max``, ``IQ8``,
       ``IQ10``, ``IQ24``, ``IQ30``), ``SCA/SCA_Protocol.c``
       (``SCA_Write_1/2/3/4``, ``SCA_Read``, ``R1..R5dataProcess``,
       ``canDispatch``, ``warnBitAnaly``), ``SCA/SCA_API.c``
       (``enableActuator``, ``activateActuatorMode``, ``setCurrent``) and
       ``SCA/SCA_API.h`` (mode values).
[PC]   mintasca/innfos-cpp-sdk, ``sdk/include/actuatordefine.h``: the same
       command codes (``D_SET_CURRENT = 0x08``, ``D_READ_ACTUAL_CVP = 0x94``,
       ``D_READ_CURRENT_SCALE = 0x53`` ...) and modes (``Mode_Cur = 1`` ...).
[WIKI] innfos/wiki, ``en/pages/CAN_Communication_Protocol.md`` (frame
       format, IQ formats, set-point ranges, "no return data" of 0x08 / 0x09
       / 0x0A, CVP layout, modes, alarm bits), ``cn/pages/question.md``
       (position in revolutions *of the motor*, i.e. the gearbox input;
       velocity in motor RPM), and the model pages
       ``cn/pages/QDDPro-PR60-100-80_v2_2.md`` etc. (:data:`SCA_MODELS`).

Frames
------
CAN 2.0A, 1 Mbit/s. The arbitration id is the actuator id (1..0xFF, 0 is
broadcast) both ways: the drive answers on its own id ([SDK]
``canDispatch`` looks the actuator up by ``RxMsg->StdId``). Byte 0 is the
command code, the parameter follows big-endian ([WIKI] "the high byte
located at front")::

    class     request                     reply
    read 1    [cmd]                       [cmd, u8]          state / mode / heartbeat
    read 2    [cmd]                       [cmd, i16 IQ8]     (voltage 0x45: u16 IQ10)
    read 3    [cmd]                       [cmd, i32 IQ24]
    read 4    [0x94]                      [0x94, i24 position IQ16, i16 velocity IQ14, i16 current IQ14]
    write 1   [cmd, u8]                   [cmd, 1 = ok / 0 = failed]
    write 2   [cmd, i16 IQ8]              [cmd, ok]
    write 3   [cmd, i32 IQ24]             [cmd, ok]; none for 0x08, 0x09, 0x0A ([WIKI] A.2.3)
    write 4   [cmd]                       [cmd, ok]

Command codes implemented (names after [SDK] ``SCA_Protocol.h``; the same
values in [PC] ``actuatordefine.h``):

========================  =====  ===============================================================
``HEARTBEAT``             0x00   read 1: online state (R1_Heartbeat / D_HANDSHAKE)
``READ_POWER_STATE``      0x2B   read 1: 1 = enabled (R1_PowerState)
``READ_MODE``             0x55   read 1: mode (R1_Mode / D_READ_MOTOR_MODE)
``READ_LAST_STATE``       0xB0   read 1: last shutdown normal (R1_LastState)
``READ_VOLTAGE``          0x45   read 2, u16 IQ10 [V] (R2_Voltage; unsigned, see Scaling)
``READ_CURRENT_SCALE``    0x53   read 2, IQ8 [A]: phase-current full scale (R2_Current_Max)
``READ_MOTOR_TEMP``       0x5F   read 2, IQ8 [degC] (R2_MotorTemp)
``READ_INVERTER_TEMP``    0x60   read 2, IQ8 [degC] (R2_InverterTemp)
``READ_ERROR``            0xFF   read 2: alarm bits (R2_Error, see below)
``READ_CURRENT``          0x04   read 3, IQ24 of current / full scale (R3_Current)
``READ_VELOCITY``         0x05   read 3, IQ24 of velocity / 6000 RPM (R3_Velocity)
``READ_POSITION``         0x06   read 3, IQ24 [motor revolutions] (R3_Position)
``READ_CURRENT_LIMIT``    0x59   read 3, as 0x04 (R3_CurrentLimit)
``READ_VELOCITY_LIMIT``   0x5B   read 3, as 0x05 (R3_VelocityLimit)
``READ_CVP``              0x94   read 4: current, velocity, position in one frame (R4_CVP)
``WRITE_POWER_STATE``     0x2A   write 1: 1 = enable (power on), 0 = disable (W1_PowerState)
``WRITE_MODE``            0x07   write 1: mode, ``MODE_CURRENT = 1`` ... (W1_Mode)
``WRITE_CURRENT``         0x08   write 3: current set point, IQ24 of I / full scale (W3_Current)
``WRITE_VELOCITY``        0x09   write 3: velocity set point, IQ24 of v / 6000 RPM (W3_Velocity)
``WRITE_POSITION``        0x0A   write 3: position set point, IQ24 [motor rev] (W3_Position)
``WRITE_CURRENT_LIMIT``   0x58   write 3, as 0x08 (W3_CurrentLimit)
``WRITE_VELOCITY_LIMIT``  0x5A   write 3, as 0x09 (W3_VelocityLimit)
``CLEAR_ERROR``           0xFE   write 4 (W4_ClearError)
``SAVE_PARAMS``           0x0D   write 4 (W4_Save)
========================  =====  ===============================================================

Other read-3 / write-3 codes of [SDK] (loop gains, filter limits, position
limits ...) are plain IQ24 and go through :func:`encode_write3` /
:func:`decode_reply` as such; the stall energy 0x7E / 0x7F (scale 75.225)
and the read-5 / write-5 serial-number frames are not implemented.

Modes ([SDK] ``SCA_API.h``, [PC] ``ActuatorMode``, [WIKI] appendix B):
current 1, velocity 2, position 3, profile position 6, profile velocity 7,
homing 8.

Scaling
-------
* Position: IQ24 in motor revolutions (``R``), i.e. ``raw / 2**24``, range
  [-128, 128) R ([SDK] ``SCA_Write_3``/``R3dataProcess`` "else" branch,
  [WIKI] "_IQ(60.0) is the actual position 60R"). One R is one turn of the
  motor, the gearbox input ([WIKI] question.md: "位置里面的单位（R）是里面的
  电机转一圈的意思吗? 是", "is the unit R one turn of the motor inside? Yes").
* Velocity: IQ24 of ``v / 6000 RPM`` ([SDK] ``Velocity_Max 6000.0f``,
  "fixed at 6000 RPM, for conversion only"; [WIKI] "full scale is 6000
  RPM"), motor RPM. Set points are limited to [-1, 1] of full scale ([WIKI]
  "the speed loop sets the speed value range from _IQ(-1.0)~_IQ(1.0)").
* Current: IQ24 of ``I / I_fs``, ``I_fs`` the model's phase-current full
  scale ([SDK] ``temp = TxData / pSCA->Current_Max * IQ24``; ``Current_Max``
  is read from the drive with 0x53 in ``enableActuator``, "different for
  each SCA model"; [WIKI] "QDD-PR60 ... full-scale current value is 33A").
  Set points limited to [-1, 1] of full scale ([WIKI] same section).
* Read 4 (CVP, 0x94): bytes 1..3 position as a signed 24-bit IQ16 [R];
  bytes 4..5 velocity and 6..7 current as signed 16-bit IQ14 of the same
  normalised values ([WIKI] A.1.4; [SDK] ``R4dataProcess`` shifts the
  fields to the top of an int32 and divides by ``IQ24`` / ``IQ30``, the
  same numbers). Field ranges: position [-128, 128 - 2**-16] R, velocity
  and current [-2, 2 - 2**-14] of full scale.
* Read 2: ``int16 / 2**8`` ([SDK] ``R2dataProcess``), the voltage 0x45
  ``/ 2**10`` (unsigned, below). The alarm word of 0xFF goes through the same IQ8
  division in [SDK] (``Error_Code = (uint16_t)RxData``), so the code is
  ``raw >> 8`` there; [WIKI] calls it a "special command" without a format.
  *Chosen:* :func:`decode_reply` follows [SDK] (code = ``int16 / 256``
  truncated); the raw word is kept too. The voltage 0x45 is read as an
  *unsigned* 16-bit IQ10 here (0..64 V): the [SDK]'s ``int16_t`` would make
  the drives' 24..45 V supply ([WIKI] model pages) negative, so the field
  cannot be signed.

Rounding (chosen, and why)
--------------------------
*Commands* (controller -> drive) reproduce the [SDK] master bit-for-bit:
single-precision arithmetic (``TxData / Current_Max * IQ24`` in float32)
and C's float -> int32 conversion, which truncates toward zero; beyond
int32 the Cortex-M ``VCVT.S32.F32`` saturates and gives 0 for NaN, and so
does :func:`float_to_iq24`. The [SDK] does not clamp; this codec clamps the
normalised current and velocity set points to [-1, 1] of full scale (the
[WIKI] range) before scaling, and every other IQ24 value to the int32
range.

*Replies* are decoded exactly (``raw / 2**q * full_scale`` in double). The
[SDK] converts the int32 to float32 first (``(float)temp / IQ24``), which
loses up to 7 bits of a large position; the tests check the two agree to
float32 precision.

*Drive-side encoders* (:func:`encode_cvp_reply`, :func:`encode_r3_reply`,
:func:`encode_r2_reply`, for simulated drives and tests) round to nearest
(ties up) and saturate at the field limits, so that decoding a reply and
encoding it again gives the same bytes. The firmware source is not public:
how the drive rounds (its CVP fields may well be its IQ24 values shifted
right, i.e. floored) is not known; it changes a reply by at most one LSB.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Mapping

from ..base import ProtocolError

__all__ = [
    "ScaModel",
    "SCA_MODELS",
    "get_sca_model",
    "ScaCodecError",
    "ScaReply",
    "ScaRequest",
    "ScaFeedback",
    "VELOCITY_FULL_SCALE_RPM",
    "float_to_iq24",
    "float_to_iq24_normalised",
    "iq_to_float",
    "encode_read",
    "encode_write1",
    "encode_write3",
    "encode_write4",
    "encode_set_current",
    "encode_power",
    "encode_mode",
    "decode_request",
    "encode_ack",
    "encode_r1_reply",
    "encode_r2_reply",
    "encode_r3_reply",
    "encode_cvp_reply",
    "decode_cvp_reply",
    "decode_reply",
    "ERROR_BITS",
]

# --------------------------------------------------------------- command codes ([SDK] SCA_Protocol.h)
HEARTBEAT = 0x00
READ_POWER_STATE = 0x2B
READ_MODE = 0x55
READ_LAST_STATE = 0xB0
READ_CURRENT_FILTER_STATE, READ_VELOCITY_FILTER_STATE, READ_POSITION_FILTER_STATE = 0x71, 0x75, 0x79
READ_POSITION_LIMIT_STATE = 0x8B
READ_VOLTAGE = 0x45
READ_CURRENT_SCALE = 0x53
READ_MOTOR_TEMP = 0x5F
READ_INVERTER_TEMP = 0x60
READ_ERROR = 0xFF
READ_CURRENT = 0x04
READ_VELOCITY = 0x05
READ_POSITION = 0x06
READ_CURRENT_LIMIT = 0x59
READ_VELOCITY_LIMIT = 0x5B
READ_CVP = 0x94
WRITE_MODE = 0x07
WRITE_POWER_STATE = 0x2A
WRITE_CURRENT = 0x08
WRITE_VELOCITY = 0x09
WRITE_POSITION = 0x0A
WRITE_CURRENT_LIMIT = 0x58
WRITE_VELOCITY_LIMIT = 0x5A
CLEAR_ERROR = 0xFE
CLEAR_HOMING = 0x88
SAVE_PARAMS = 0x0D

# modes ([SDK] SCA_API.h, [PC] ActuatorMode)
MODE_CURRENT, MODE_VELOCITY, MODE_POSITION = 0x01, 0x02, 0x03
MODE_PROFILE_POSITION, MODE_PROFILE_VELOCITY, MODE_HOMING = 0x06, 0x07, 0x08

#: [SDK] ``Velocity_Max``: velocity full scale, the same for every model [RPM].
VELOCITY_FULL_SCALE_RPM = 6000.0

#: Alarm bits of the 0xFF word ([SDK] ``warnBitAnaly``, [WIKI] appendix C).
ERROR_BITS: Mapping[int, str] = {
    0x0001: "over-voltage",
    0x0002: "under-voltage",
    0x0004: "locked rotor",
    0x0008: "over-temperature",
    0x0010: "parameter read/write",
    0x0020: "multi-turn count",
    0x0040: "inverter temperature sensor",
    0x0080: "CAN communication",
    0x0100: "motor temperature sensor",
    0x0200: "step too large",
    0x0400: "DRV protection",
    0xF800: "device",
}

_READ1 = frozenset(
    (HEARTBEAT, READ_MODE, READ_LAST_STATE, READ_CURRENT_FILTER_STATE, READ_VELOCITY_FILTER_STATE,
     READ_POSITION_FILTER_STATE, READ_POSITION_LIMIT_STATE, READ_POWER_STATE)
)
# [SDK] canDispatch: the read-2 codes (IQ8; 0x45 IQ10)
_READ2 = frozenset((0x45, 0x53, 0x73, 0x77, 0x7B, 0x5F, 0x60, 0x62, 0x64, 0x6C, 0x6E, READ_ERROR))
# [SDK] canDispatch: the read-3 codes (IQ24), without the stall energy 0x7F
_READ3 = frozenset(
    (0x04, 0x05, 0x06, 0x15, 0x16, 0x17, 0x18, 0x19, 0x1A, 0x1B, 0x1C, 0x1D, 0x1E, 0x22, 0x23, 0x24, 0x34, 0x35,
     0x36, 0x37, 0x38, 0x39, 0x59, 0x5B, 0x7D, 0x85, 0x86, 0x8A, 0x92, 0x93)
)
_WRITE1 = frozenset((WRITE_MODE, 0x70, 0x74, 0x78, 0x8C, WRITE_POWER_STATE))
_WRITE2 = frozenset((0x72, 0x76, 0x7A, 0x61, 0x63, 0x6B, 0x6D))
_WRITE3 = frozenset(
    (0x08, 0x09, 0x0A, 0x0E, 0x0F, 0x10, 0x11, 0x12, 0x13, 0x14, 0x1F, 0x20, 0x21, 0x25, 0x26, 0x27, 0x2E, 0x2F,
     0x30, 0x31, 0x32, 0x33, 0x58, 0x5A, 0x83, 0x84, 0x87, 0x89, 0x90, 0x91)
)
_WRITE4 = frozenset((CLEAR_ERROR, CLEAR_HOMING, SAVE_PARAMS))
#: write-3 set points without a reply ([WIKI] A.2.3)
NO_REPLY = frozenset((WRITE_CURRENT, WRITE_VELOCITY, WRITE_POSITION))
# which IQ24 values are normalised, and by what ([SDK] SCA_Write_3 / R3dataProcess)
_VELOCITY_CODES = frozenset((READ_VELOCITY, READ_VELOCITY_LIMIT, WRITE_VELOCITY, WRITE_VELOCITY_LIMIT))
_CURRENT_CODES = frozenset((READ_CURRENT, READ_CURRENT_LIMIT, WRITE_CURRENT, WRITE_CURRENT_LIMIT))

IQ8, IQ10, IQ14, IQ16, IQ24 = 2.0**8, 2.0**10, 2.0**14, 2.0**16, 2.0**24
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1


class ScaCodecError(ProtocolError):
    """A frame cannot be encoded or decoded under the SCA protocol."""


# --------------------------------------------------------------------------------- models
@dataclass(frozen=True)
class ScaModel:
    """One SCA actuator model: the full scales and the gearbox.

    Parameters
    ----------
    name : str
        Model name, e.g. ``PR60-100-80`` (QDD Pro-PR60-100-80).
    current_full_scale : float
        Phase-current full scale ``I_fs`` [A]: the unit of the current
        fields; the drive reports it with 0x53.
    gear_ratio : float
        Motor revolutions per output revolution (the unit R is a motor turn).
    torque_constant : float
        Output torque per phase current [N.m/A] (motor constant x gear
        ratio, as on the datasheets).
    peak_torque : float
        Peak output torque [N.m]: the command limit.
    rated_torque : float
        Rated (continuous) output torque [N.m], for information.
    velocity_full_scale_rpm : float
        Velocity full scale [motor RPM] (6000 for every model, [SDK]).
    source : str
        Where the numbers come from.
    """

    name: str
    current_full_scale: float
    gear_ratio: float
    torque_constant: float
    peak_torque: float
    rated_torque: float
    velocity_full_scale_rpm: float = VELOCITY_FULL_SCALE_RPM
    source: str = ""

    def __post_init__(self) -> None:
        for field in ("current_full_scale", "gear_ratio", "torque_constant", "peak_torque", "velocity_full_scale_rpm"):
            v = getattr(self, field)
            if not (math.isfinite(v) and v > 0):
                raise ScaCodecError(f"SCA model {self.name}: {field} = {v} must be finite and > 0")

    @property
    def peak_current(self) -> float:
        """Largest current command [A]: the peak torque's, at most the full scale."""
        return min(self.current_full_scale, self.peak_torque / self.torque_constant)

    @property
    def rad_per_rev(self) -> float:
        """Output angle per motor revolution [rad/R]."""
        return 2.0 * math.pi / self.gear_ratio

    @property
    def rad_s_per_rpm(self) -> float:
        """Output angular velocity per motor RPM [rad/s per RPM]."""
        return 2.0 * math.pi / 60.0 / self.gear_ratio


def _wiki(page: str) -> str:
    return f"innfos/wiki cn/pages/{page}.md (phase-current full scale, reduction, torque constant, rated/peak torque)"


#: Models by name. Numbers from the INNFOS/MINTASCA datasheet pages of
#: innfos/wiki (``cn/pages/<page>.md``). The PR60-100-80 page gives the
#: torque constant as 0.0606 N.m/A, the motor's: its siblings list the
#: output value (PR60-100-90: 6.1206 = 0.0606 x 101; PR60-80-80: 4.9086 =
#: 0.0606 x 81; PR60-50-80: 3.0906 = 0.0606 x 51), so 0.0606 x 101 = 6.1206
#: N.m/A at the output is used (gearbox efficiency not included).
SCA_MODELS: Mapping[str, ScaModel] = {
    m.name: m
    for m in (
        ScaModel("PR60-100-80", 33.0, 101.0, 0.0606 * 101.0, 108.0, 38.0,
                 source=_wiki("QDDPro-PR60-100-80_v2_2") + "; output constant 0.0606 N.m/A x 101"),
        ScaModel("PR60-100-90", 33.0, 101.0, 6.1206, 117.0, 39.0, source=_wiki("QDDPro-PR60-100-90_v2_2")),
        ScaModel("PR60-80-80", 33.0, 81.0, 4.9086, 83.0, 26.0, source=_wiki("QDDPro-PR60-80-80_v2_2")),
        ScaModel("PR60-50-80", 33.0, 51.0, 3.0906, 66.0, 25.0, source=_wiki("QDDPro-PR60-50-80_v2_2")),
        ScaModel("PR60-36", 33.0, 36.0, 2.1816, 43.0, 13.7, source=_wiki("QDD-PR60-36_v2_3")),
        ScaModel("NE30-36", 16.5, 36.0, 1.2545, 17.0, 5.6, source=_wiki("QDD-NE30-36_v2_3")),
    )
}


def get_sca_model(model: str | ScaModel) -> ScaModel:
    """The :class:`ScaModel` called ``model``; an unknown name lists the known ones."""
    if isinstance(model, ScaModel):
        return model
    try:
        return SCA_MODELS[model]
    except KeyError:
        raise ScaCodecError(f"unknown SCA actuator model {model!r}; known: {', '.join(sorted(SCA_MODELS))}") from None


# ------------------------------------------------------------------------ fixed point
_PACK_F32 = struct.Struct("<f")


def _f32(x: float, _pack=_PACK_F32.pack, _unpack=_PACK_F32.unpack) -> float:
    """``x`` rounded to the nearest float32 (as a Python float); +-inf beyond the float32 range."""
    try:
        return _unpack(_pack(x))[0]
    except OverflowError:
        return math.copysign(math.inf, x)


def _vcvt_s32(v: float) -> int:
    """Cortex-M ``VCVT.S32.F32``: truncate toward zero, saturate to int32, NaN -> 0."""
    if v != v:
        return 0
    if v >= 2147483648.0:
        return INT32_MAX
    if v < -2147483648.0:
        return INT32_MIN
    return int(v)  # int() truncates toward zero


def float_to_iq24(value: float) -> int:
    """An un-normalised IQ24 set point (position [R], gains) as [SDK] ``SCA_Write_3`` sends it.

    ``(int32_t)(TxData * IQ24)`` in float32, truncated toward zero and
    saturated to int32 (beyond +-128); NaN gives 0.
    """
    # the product by 2**24 is exact in float32 (or overflows to inf): one rounding, of value
    return _vcvt_s32(_f32(value) * IQ24)


def float_to_iq24_normalised(value: float, full_scale: float) -> int:
    """A current [A] or velocity [RPM] set point as IQ24 of ``value / full_scale``, bit-exact with [SDK].

    ``(int32_t)(TxData / full_scale * IQ24)`` in float32 (truncation toward
    zero), with the normalised value clamped to [-1, 1] first (the [WIKI]
    set-point range; the [SDK] does not clamp). NaN gives 0.
    """
    n = _f32(_f32(value) / _f32(full_scale))  # inf / I_fs = inf: clamped below
    if n != n:
        return 0
    n = -1.0 if n < -1.0 else (1.0 if n > 1.0 else n)
    return int(n * IQ24)  # exact: n is a float32 in [-1, 1]


def iq_to_float(raw: int, q_bits: int, full_scale: float = 1.0) -> float:
    """``raw / 2**q_bits * full_scale``, exact in double (see the module docstring)."""
    return raw / (1 << q_bits) * full_scale


def _nearest_sat(x: float, scale: float, lo: int, hi: int) -> int:
    """x * scale rounded to nearest (ties up), saturated to [lo, hi]; NaN gives 0 (drive-side encoders)."""
    if x != x:
        return 0
    v = x * scale
    if v >= hi:
        return hi
    if v <= lo:
        return lo
    return math.floor(v + 0.5)


# ---------------------------------------------------------------- requests (controller -> drive)
def _check_id_code(cmd: int) -> None:
    if not 0 <= cmd <= 0xFF:
        raise ScaCodecError(f"SCA: command code {cmd} is not in 0..0xFF")


def encode_read(cmd: int) -> bytes:
    """A read request: the code alone ([SDK] ``SCA_Read``)."""
    if cmd not in _READ1 and cmd not in _READ2 and cmd not in _READ3 and cmd != READ_CVP:
        raise ScaCodecError(f"SCA: {cmd:#04x} is not a read command")
    return bytes((cmd,))


def encode_write1(cmd: int, value: int) -> bytes:
    """A write-1 frame ``[cmd, u8]`` (enable/disable, mode; [SDK] ``SCA_Write_1``)."""
    if cmd not in _WRITE1:
        raise ScaCodecError(f"SCA: {cmd:#04x} is not a write-1 command")
    if not 0 <= int(value) <= 0xFF:
        raise ScaCodecError(f"SCA: write-1 value {value} is not in 0..255")
    return bytes((cmd, int(value)))


def encode_power(on: bool) -> bytes:
    """Enable (power on, ``2A 01``) or disable (``2A 00``) ([SDK] ``enableActuator`` / ``disableActuator``)."""
    return encode_write1(WRITE_POWER_STATE, 1 if on else 0)


def encode_mode(mode: int) -> bytes:
    """Select the mode, e.g. ``07 01`` current mode ([SDK] ``activateActuatorMode``)."""
    if mode not in (MODE_CURRENT, MODE_VELOCITY, MODE_POSITION, MODE_PROFILE_POSITION, MODE_PROFILE_VELOCITY, MODE_HOMING):
        raise ScaCodecError(f"SCA: mode {mode} is not one of 1, 2, 3, 6, 7, 8")
    return encode_write1(WRITE_MODE, mode)


def encode_write4(cmd: int) -> bytes:
    """A write-4 frame, the code alone (clear error, clear homing, save; [SDK] ``SCA_Write_4``)."""
    if cmd not in _WRITE4:
        raise ScaCodecError(f"SCA: {cmd:#04x} is not a write-4 command")
    return bytes((cmd,))


def encode_write3(cmd: int, value: float, current_full_scale: float | None = None) -> bytes:
    """A write-3 frame ``[cmd, i32 IQ24]``, bit-exact with [SDK] ``SCA_Write_3``.

    Parameters
    ----------
    cmd : int
        A write-3 code (0x08 current, 0x09 velocity, 0x0A position, ...).
    value : float
        Current [A], velocity [motor RPM], position [R], or the plain value.
    current_full_scale : float, optional
        ``I_fs`` [A]; required for the current codes 0x08 and 0x58.
    """
    if cmd not in _WRITE3:
        raise ScaCodecError(f"SCA: {cmd:#04x} is not a write-3 command")
    if cmd in _CURRENT_CODES:
        if current_full_scale is None:
            raise ScaCodecError(f"SCA: write {cmd:#04x} (current) needs current_full_scale")
        raw = float_to_iq24_normalised(value, current_full_scale)
    elif cmd in _VELOCITY_CODES:
        raw = float_to_iq24_normalised(value, VELOCITY_FULL_SCALE_RPM)
    else:
        raw = float_to_iq24(value)
    return bytes((cmd,)) + raw.to_bytes(4, "big", signed=True)


def encode_set_current(current: float, current_full_scale: float) -> bytes:
    """The current set point frame ``08 xx xx xx xx`` [A] (no reply; [SDK] ``setCurrent``)."""
    return encode_write3(WRITE_CURRENT, current, current_full_scale)


@dataclass(frozen=True)
class ScaRequest:
    """A controller -> drive frame as the drive sees it.

    ``kind`` is ``"read"``, ``"write1"``, ``"write3"`` or ``"write4"``;
    ``raw`` the parameter as sent (u8 or the IQ24 int32); ``value`` the
    write-3 parameter in its unit [A, motor RPM, R, or plain] (``None``
    otherwise).
    """

    cmd: int
    kind: str
    raw: int | None = None
    value: float | None = None



def _iq24_value(cmd: int, raw: int, current_full_scale: float | None, what: str) -> float:
    """The value of a 4-byte IQ24 field of ``cmd``: current and velocity in their full scales."""
    if cmd in _CURRENT_CODES:
        if current_full_scale is None:
            raise ScaCodecError(f"SCA {what} {cmd:#04x} (current): needs current_full_scale")
        return iq_to_float(raw, 24, current_full_scale)
    if cmd in _VELOCITY_CODES:
        return iq_to_float(raw, 24, VELOCITY_FULL_SCALE_RPM)
    return iq_to_float(raw, 24)

def decode_request(data: bytes, current_full_scale: float | None = None) -> ScaRequest:
    """A request payload, as a drive decodes it (for simulated drives and tests).

    Raises
    ------
    ScaCodecError
        An empty payload, an unknown code or a length that does not fit the code.
    """
    if not data:
        raise ScaCodecError("SCA request: empty payload")
    cmd, n = data[0], len(data)
    if n == 1 and (cmd in _READ1 or cmd in _READ2 or cmd in _READ3 or cmd == READ_CVP):
        return ScaRequest(cmd, "read")
    if n == 1 and cmd in _WRITE4:
        return ScaRequest(cmd, "write4")
    if n == 2 and cmd in _WRITE1:
        return ScaRequest(cmd, "write1", data[1])
    if n == 5 and cmd in _WRITE3:
        raw = int.from_bytes(data[1:5], "big", signed=True)
        return ScaRequest(cmd, "write3", raw, _iq24_value(cmd, raw, current_full_scale, "request"))
    raise ScaCodecError(f"SCA request: code {cmd:#04x} with {n} bytes is not a request of this codec")


# ------------------------------------------------------------------ replies (drive -> controller)
def encode_ack(cmd: int, ok: bool = True) -> bytes:
    """The reply to a write: ``[cmd, 1]`` success, ``[cmd, 0]`` failure ([SDK] ``WriteDataProcess``)."""
    _check_id_code(cmd)
    return bytes((cmd, 1 if ok else 0))


def encode_r1_reply(cmd: int, value: int) -> bytes:
    """A read-1 reply ``[cmd, u8]`` (mode, power state, heartbeat ...)."""
    if cmd not in _READ1:
        raise ScaCodecError(f"SCA: {cmd:#04x} is not a read-1 command")
    return bytes((cmd, int(value) & 0xFF))


def encode_r2_reply(cmd: int, value: float) -> bytes:
    """A read-2 reply ``[cmd, i16]``: IQ8 (u16 IQ10 for the voltage 0x45); nearest, saturated.

    For the alarm word 0xFF give the code: it is sent as ``code << 8`` (the
    [SDK] divides by 256, see the module docstring), at most 0x7F.
    """
    if cmd not in _READ2:
        raise ScaCodecError(f"SCA: {cmd:#04x} is not a read-2 command")
    if cmd == READ_VOLTAGE:  # unsigned IQ10, see the module docstring
        return bytes((cmd,)) + _nearest_sat(float(value), IQ10, 0, 0xFFFF).to_bytes(2, "big")
    raw = _nearest_sat(float(value), IQ8, -0x8000, 0x7FFF)
    return bytes((cmd,)) + raw.to_bytes(2, "big", signed=True)


def encode_r3_reply(cmd: int, value: float, current_full_scale: float | None = None) -> bytes:
    """A read-3 reply ``[cmd, i32 IQ24]`` (drive side: nearest, saturated; current/velocity normalised)."""
    if cmd not in _READ3:
        raise ScaCodecError(f"SCA: {cmd:#04x} is not a read-3 command")
    if cmd in _CURRENT_CODES:
        if current_full_scale is None:
            raise ScaCodecError(f"SCA: read {cmd:#04x} (current) needs current_full_scale")
        x = value / current_full_scale
    elif cmd in _VELOCITY_CODES:
        x = value / VELOCITY_FULL_SCALE_RPM
    else:
        x = value
    raw = _nearest_sat(x, IQ24, INT32_MIN, INT32_MAX)
    return bytes((cmd,)) + raw.to_bytes(4, "big", signed=True)


# CVP field limits (raw)
_P24_LO, _P24_HI = -(2**23), 2**23 - 1
_I16_LO, _I16_HI = -(2**15), 2**15 - 1
#: CVP field ranges in their units: position [R], normalised velocity and current [1]
CVP_POSITION_RANGE = (_P24_LO / IQ16, _P24_HI / IQ16)
CVP_NORMALISED_RANGE = (_I16_LO / IQ14, _I16_HI / IQ14)


def encode_cvp_reply(position: float, velocity: float, current: float, current_full_scale: float) -> bytes:
    """The 8-byte reply to 0x94 (drive side; nearest, each field saturated at its limits).

    Parameters
    ----------
    position : float
        Motor position [R].
    velocity : float
        Motor velocity [RPM].
    current : float
        Phase current [A].
    current_full_scale : float
        ``I_fs`` [A].
    """
    p = _nearest_sat(float(position), IQ16, _P24_LO, _P24_HI)
    v = _nearest_sat(float(velocity) / VELOCITY_FULL_SCALE_RPM, IQ14, _I16_LO, _I16_HI)
    c = _nearest_sat(float(current) / current_full_scale, IQ14, _I16_LO, _I16_HI)
    return (
        bytes((READ_CVP,))
        + p.to_bytes(3, "big", signed=True)
        + v.to_bytes(2, "big", signed=True)
        + c.to_bytes(2, "big", signed=True)
    )


@dataclass(frozen=True)
class ScaFeedback:
    """The state in a CVP reply (motor side).

    Parameters
    ----------
    position : float
        Motor position [R].
    velocity : float
        Motor velocity [RPM].
    current : float
        Phase (q-axis) current [A].
    """

    position: float
    velocity: float
    current: float


def decode_cvp_reply(data: bytes, current_full_scale: float) -> ScaFeedback:
    """The state in an 8-byte 0x94 reply ([SDK] ``R4dataProcess``, exact).

    Raises
    ------
    ScaCodecError
        If the payload is not 8 bytes starting with 0x94.
    """
    if len(data) != 8 or data[0] != READ_CVP:
        raise ScaCodecError(f"SCA CVP reply: payload {bytes(data).hex()} is not 8 bytes starting with 94")
    p = int.from_bytes(data[1:4], "big", signed=True)
    v = int.from_bytes(data[4:6], "big", signed=True)
    c = int.from_bytes(data[6:8], "big", signed=True)
    return ScaFeedback(
        position=p / IQ16,
        velocity=v / IQ14 * VELOCITY_FULL_SCALE_RPM,
        current=c / IQ14 * current_full_scale,
    )


@dataclass(frozen=True)
class ScaReply:
    """A drive -> controller frame.

    ``kind``: ``"cvp"`` (``value`` a :class:`ScaFeedback`), ``"read1"``
    (u8), ``"read2"`` (float; for 0xFF the alarm code, an int), ``"read3"``
    (float in A, motor RPM, R or plain), ``"ack"`` (``value`` True for
    success). ``raw`` is the parameter as sent.
    """

    cmd: int
    kind: str
    value: object
    raw: int


def decode_reply(data: bytes, current_full_scale: float | None = None) -> ScaReply:
    """A reply payload, dispatched on the code and length as [SDK] ``canDispatch`` does.

    Write-1 codes share 2-byte replies with read-1 ones only by length: a
    2-byte reply with a read-1 code is ``read1``, with any other code an
    ``ack`` ([SDK] ``WriteDataProcess``: ``Data[1] == 1`` is success).

    Raises
    ------
    ScaCodecError
        A payload whose length does not fit its code, or a current value
        without ``current_full_scale``.
    """
    n = len(data)
    if n == 0:
        raise ScaCodecError("SCA reply: empty payload")
    cmd = data[0]
    if cmd == READ_CVP:
        if current_full_scale is None:
            raise ScaCodecError("SCA CVP reply: needs current_full_scale")
        return ScaReply(cmd, "cvp", decode_cvp_reply(data, current_full_scale), int.from_bytes(data[1:8], "big"))
    if cmd in _READ2 and n == 3:
        raw = int.from_bytes(data[1:3], "big", signed=cmd != READ_VOLTAGE)
        if cmd == READ_ERROR:
            return ScaReply(cmd, "read2", int(raw / IQ8) & 0xFFFF, raw)  # [SDK]: (uint16_t)(raw / IQ8)
        return ScaReply(cmd, "read2", raw / (IQ10 if cmd == READ_VOLTAGE else IQ8), raw)
    if cmd in _READ3 and n == 5:
        raw = int.from_bytes(data[1:5], "big", signed=True)
        return ScaReply(cmd, "read3", _iq24_value(cmd, raw, current_full_scale, "reply"), raw)
    if n == 2:
        if cmd in _READ1:
            return ScaReply(cmd, "read1", data[1], data[1])
        return ScaReply(cmd, "ack", data[1] == 1, data[1])
    raise ScaCodecError(f"SCA reply: code {cmd:#04x} with {n} bytes is not a reply of this codec")
