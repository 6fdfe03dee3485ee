"""The MIT "mini-cheetah" actuator protocol (CubeMars AK series and others).

A pure codec: frames (arbitration id, payload bytes) <-> commands and
feedback. No bus, no clock.

Frames
------
Command, controller -> drive, arbitration id = motor id, 8 bytes, big-endian
bit packing (Katz 2018, mini-cheetah motor controller firmware, ``pack_cmd`` /
``unpack_cmd``)::

    byte 0..1   position       16 bit   [P_MIN, P_MAX] rad
    byte 2,3hi  velocity       12 bit   [V_MIN, V_MAX] rad/s
    byte 3lo,4  kp             12 bit   [KP_MIN, KP_MAX] N.m/rad
    byte 5,6hi  kd             12 bit   [KD_MIN, KD_MAX] N.m.s/rad
    byte 6lo,7  torque (ff)    12 bit   [T_MIN, T_MAX] N.m

Reply, drive -> controller, arbitration id = master id (0 by default), the
motor id in byte 0. Six bytes on the original firmware, eight on the CubeMars
firmware (temperature and error code appended)::

    byte 0      motor id
    byte 1..2   position       16 bit
    byte 3,4hi  velocity       12 bit
    byte 4lo,5  torque         12 bit   (the drive's torque estimate from the q-axis current)
    byte 6      temperature    8 bit    [degC], raw byte + ``temperature_offset_c``
    byte 7      error code     8 bit    (0 = no error)

Special frames (arbitration id = motor id, 8 bytes): enter motor mode
``FF FF FF FF FF FF FF FC``, exit motor mode ``... FD``, set zero ``... FE``.

Rounding
--------
The firmware converts with single-precision arithmetic and truncation
(``math_ops.c``)::

    float_to_uint: (int)((x - x_min) * (float)((1 << bits) - 1) / span)
    uint_to_float: (float)x_int * span / (float)((1 << bits) - 1) + x_min

and the master clamps each value to its range before packing (``fminf(fmaxf
(..))``). :func:`float_to_uint` and :func:`uint_to_float` reproduce both
bit-for-bit in numpy float32. The hand codec is kept (rather than cantools)
for this exact rounding and for speed; ``data/mit_ak80_9.dbc`` describes the
same frames and the tests check the two against each other to one LSB
(cantools rounds to nearest, the firmware truncates).

Value ranges
------------
Per model in :data:`MIT_MODELS`. Source: the CubeMars AK-series datasheets,
MIT-mode limits as tabulated by the TMotorCANControl library
(neurobionics/TMotorCANControl, ``mit_can.py``, ``MIT_Params``): position
+/-12.5 rad, kp 0..500 N.m/rad, kd 0..5 N.m.s/rad for every model; velocity
and torque per model. Ranges are data: a drive flashed with other limits is a
new :class:`MitModel`.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ..base import ProtocolError

__all__ = [
    "MitModel",
    "MIT_MODELS",
    "MitCommand",
    "MitFeedback",
    "MitCodecError",
    "float_to_uint",
    "uint_to_float",
    "encode_command",
    "decode_command",
    "encode_reply",
    "decode_reply",
    "ENTER_MOTOR_MODE",
    "EXIT_MOTOR_MODE",
    "SET_ZERO",
    "special_frame_kind",
    "get_mit_model",
]

ENTER_MOTOR_MODE = bytes((0xFF,) * 7 + (0xFC,))
EXIT_MOTOR_MODE = bytes((0xFF,) * 7 + (0xFD,))
SET_ZERO = bytes((0xFF,) * 7 + (0xFE,))
_SPECIAL = {ENTER_MOTOR_MODE: "enter", EXIT_MOTOR_MODE: "exit", SET_ZERO: "zero"}


class MitCodecError(ProtocolError):
    """A frame cannot be encoded or decoded under the MIT protocol."""


@dataclass(frozen=True)
class MitModel:
    """Value ranges of one actuator model in MIT mode.

    Parameters
    ----------
    name : str
        Model name, e.g. ``AK80-9``.
    position_min, position_max : float
        Position range of the 16-bit field [rad].
    velocity_min, velocity_max : float
        Velocity range of the 12-bit fields [rad/s].
    torque_min, torque_max : float
        Torque range of the 12-bit fields [N.m].
    kp_min, kp_max : float
        Stiffness gain range [N.m/rad].
    kd_min, kd_max : float
        Damping gain range [N.m.s/rad].
    temperature_offset_c : float
        Added to the raw temperature byte of the 8-byte reply [degC].
    source : str
        Where the numbers come from.
    """

    name: str
    position_min: float = -12.5
    position_max: float = 12.5
    velocity_min: float = -50.0
    velocity_max: float = 50.0
    torque_min: float = -18.0
    torque_max: float = 18.0
    kp_min: float = 0.0
    kp_max: float = 500.0
    kd_min: float = 0.0
    kd_max: float = 5.0
    temperature_offset_c: float = 0.0
    source: str = "CubeMars AK datasheet via TMotorCANControl mit_can.py MIT_Params"

    def __post_init__(self) -> None:
        for field in ("position", "velocity", "torque", "kp", "kd"):
            lo, hi = getattr(self, f"{field}_min"), getattr(self, f"{field}_max")
            if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
                raise MitCodecError(
                    f"MIT model {self.name}: {field} range [{lo}, {hi}] must be finite with max > min"
                )

    # float32 (lo, hi, span, 2**bits - 1) of each field, computed once (the codec's hot path).
    def _ranges32(self) -> tuple[tuple[float, float, float, float], ...]:
        out = []
        for field, bits in (("position", 16), ("velocity", 12), ("kp", 12), ("kd", 12), ("torque", 12)):
            lo, hi = _f32(getattr(self, f"{field}_min")), _f32(getattr(self, f"{field}_max"))
            out.append((lo, hi, _f32(hi - lo), float((1 << bits) - 1)))
        return tuple(out)


def _ak(name: str, velocity: float, torque: float) -> MitModel:
    return MitModel(name=name, velocity_min=-velocity, velocity_max=velocity, torque_min=-torque, torque_max=torque)


#: Models by name. Numbers: CubeMars AK datasheets (MIT-mode limits), as
#: tabulated in TMotorCANControl ``mit_can.py`` ``MIT_Params``.
MIT_MODELS: Mapping[str, MitModel] = {
    m.name: m
    for m in (
        _ak("AK10-9", 50.0, 65.0),
        _ak("AK60-6", 50.0, 15.0),
        _ak("AK70-10", 50.0, 25.0),
        _ak("AK80-6", 76.0, 12.0),
        _ak("AK80-9", 50.0, 18.0),
        _ak("AK80-64", 8.0, 144.0),
    )
}


def get_mit_model(model: str | MitModel) -> MitModel:
    """The :class:`MitModel` called ``model``; an unknown name lists the known ones."""
    if isinstance(model, MitModel):
        return model
    try:
        return MIT_MODELS[model]
    except KeyError:
        raise MitCodecError(f"unknown MIT actuator model {model!r}; known: {', '.join(sorted(MIT_MODELS))}") from None


_PACK_F32 = struct.Struct("<f")


def _f32(x: float, _pack=_PACK_F32.pack, _unpack=_PACK_F32.unpack) -> float:
    """``x`` rounded to the nearest float32 (as a Python float)."""
    return _unpack(_pack(x))[0]


def _f2u(x: float, lo: float, hi: float, span: float, maxu: float, _f32=_f32) -> int:
    """float_to_uint with float32 ``lo``, ``hi``, ``span`` already rounded (the hot path)."""
    try:
        v = _f32(x)
    except OverflowError:  # beyond the float32 range: clamp like an infinity
        v = hi if x > 0 else lo
    # fminf(fmaxf(lo, v), hi): fmaxf returns lo for a NaN v
    v = lo if not v >= lo else (hi if v > hi else v)
    return int(_f32(_f32(_f32(v - lo) * maxu) / span))


def _u2f(u: int, lo: float, span: float, maxu: float, _f32=_f32) -> float:
    return _f32(_f32(_f32(u * span) / maxu) + lo)


# Single-precision arithmetic done in double and rounded once to float32 is
# exactly the float32 result for +, -, *, / (double has more than 2*24+2
# significand bits, so the double rounding is innocuous: Figueroa 1995, "When
# is double rounding innocuous?"). The tests also check against numpy.float32.
_MAXU = {bits: float((1 << bits) - 1) for bits in (8, 12, 16)}


def float_to_uint(x: float, x_min: float, x_max: float, bits: int) -> int:
    """Firmware ``float_to_uint`` with the master's clamping, bit-exact.

    Parameters
    ----------
    x : float
        Value [field unit]; NaN maps to ``x_min`` (fail low: the minimum of
        a gain is 0, of a signed field its lower limit).
    x_min, x_max : float
        Field range [field unit].
    bits : int
        Field width [bit].

    Returns
    -------
    int
        The unsigned field value in ``[0, 2**bits - 1]``.
    """
    lo, hi = _f32(x_min), _f32(x_max)
    # (int)((x-offset)*((float)((1<<bits)-1))/span), all single precision
    return _f2u(x, lo, hi, _f32(hi - lo), _MAXU[bits])


def uint_to_float(x_int: int, x_min: float, x_max: float, bits: int) -> float:
    """Firmware ``uint_to_float``, bit-exact in single precision.

    Parameters
    ----------
    x_int : int
        Unsigned field value.
    x_min, x_max : float
        Field range [field unit].
    bits : int
        Field width [bit].

    Returns
    -------
    float
        The value [field unit] (a float32 widened to float).
    """
    lo, hi = _f32(x_min), _f32(x_max)
    return _u2f(float(x_int), lo, _f32(hi - lo), _MAXU[bits])


@dataclass(frozen=True)
class MitCommand:
    """One MIT command: an impedance set point plus feed-forward torque.

    The drive applies ``kp (position - q) + kd (velocity - qd) + torque``.

    Parameters
    ----------
    position : float
        Position set point [rad].
    velocity : float
        Velocity set point [rad/s].
    kp : float
        Stiffness [N.m/rad].
    kd : float
        Damping [N.m.s/rad].
    torque : float
        Feed-forward torque [N.m].
    """

    position: float = 0.0
    velocity: float = 0.0
    kp: float = 0.0
    kd: float = 0.0
    torque: float = 0.0


@dataclass(frozen=True)
class MitFeedback:
    """One MIT reply.

    Parameters
    ----------
    motor_id : int
        Motor id from byte 0.
    position : float
        Joint position [rad].
    velocity : float
        Joint velocity [rad/s].
    torque : float
        Torque estimate [N.m].
    temperature : float or None
        Drive temperature [degC] (8-byte reply only).
    error_code : int or None
        Drive error code, 0 = none (8-byte reply only).
    """

    motor_id: int
    position: float
    velocity: float
    torque: float
    temperature: float | None = None
    error_code: int | None = None


def encode_command_raw(model: MitModel, position: float, velocity: float, kp: float, kd: float, torque: float) -> bytes:
    """Pack one command into 8 bytes (clamped to the model's ranges); see :func:`encode_command`."""
    rp, rv, rkp, rkd, rt = _ranges_of(model)
    p = _f2u(position, *rp)
    v = _f2u(velocity, *rv)
    a = _f2u(kp, *rkp)
    d = _f2u(kd, *rkd)
    t = _f2u(torque, *rt)
    if t >= 0xFFC and t != 0xFFF and p == 0xFFFF and v == 0xFFF and a == 0xFFF and d == 0xFFF:
        # every other field at its maximum and torque code FFC..FFE: the payload would be the
        # enter / exit / set-zero frame, which the drive executes instead of the command.
        # Step the torque down to FFB (at most 3 LSB, never more torque than asked).
        t = 0xFFB
    # Katz 2018 firmware, pack_cmd
    return bytes(
        (
            p >> 8,
            p & 0xFF,
            v >> 4,
            ((v & 0xF) << 4) | (a >> 8),
            a & 0xFF,
            d >> 4,
            ((d & 0xF) << 4) | (t >> 8),
            t & 0xFF,
        )
    )


_RANGE_CACHE: dict[MitModel, tuple] = {}


def _ranges_of(model: MitModel) -> tuple:
    r = _RANGE_CACHE.get(model)
    if r is None:
        r = _RANGE_CACHE[model] = model._ranges32()
    return r


def encode_command(model: MitModel, command: MitCommand) -> bytes:
    """The 8-byte payload of ``command`` for ``model``, each field clamped to its range.

    Parameters
    ----------
    model : MitModel
        Actuator ranges.
    command : MitCommand
        Set point [rad, rad/s, N.m/rad, N.m.s/rad, N.m].

    Returns
    -------
    bytes
        Eight bytes; the arbitration id is the motor id.
    """
    c = command
    return encode_command_raw(model, c.position, c.velocity, c.kp, c.kd, c.torque)


def unpack_command_fields(data: bytes) -> tuple[int, int, int, int, int]:
    """The five raw field values of a command payload (firmware ``unpack_cmd``)."""
    if len(data) != 8:
        raise MitCodecError(f"MIT command: payload of {len(data)} bytes, expected 8")
    p = (data[0] << 8) | data[1]
    v = (data[2] << 4) | (data[3] >> 4)
    a = ((data[3] & 0xF) << 8) | data[4]
    d = (data[5] << 4) | (data[6] >> 4)
    t = ((data[6] & 0xF) << 8) | data[7]
    return p, v, a, d, t


def decode_command(model: MitModel, data: bytes) -> MitCommand:
    """The command in an 8-byte payload (what the drive sees). Special frames are not commands.

    Raises
    ------
    MitCodecError
        If the payload is not 8 bytes or is a special frame.
    """
    if bytes(data) in _SPECIAL:
        raise MitCodecError(f"MIT command: payload {bytes(data).hex()} is the {_SPECIAL[bytes(data)]} special frame")
    p, v, a, d, t = unpack_command_fields(data)
    rp, rv, rkp, rkd, rt = _ranges_of(model)
    return MitCommand(
        position=_u2f(p, rp[0], rp[2], rp[3]),
        velocity=_u2f(v, rv[0], rv[2], rv[3]),
        kp=_u2f(a, rkp[0], rkp[2], rkp[3]),
        kd=_u2f(d, rkd[0], rkd[2], rkd[3]),
        torque=_u2f(t, rt[0], rt[2], rt[3]),
    )


def encode_reply(
    model: MitModel,
    motor_id: int,
    position: float,
    velocity: float,
    torque: float,
    temperature: float | None = None,
    error_code: int | None = None,
) -> bytes:
    """A reply payload: 6 bytes, or 8 when ``temperature`` and ``error_code`` are given.

    Values beyond the ranges are clamped (the original firmware would wrap).

    Parameters
    ----------
    model : MitModel
        Actuator ranges.
    motor_id : int
        Motor id (0..255) written to byte 0.
    position, velocity, torque : float
        State [rad, rad/s, N.m].
    temperature : float, optional
        Drive temperature [degC]; with ``error_code`` selects the 8-byte reply.
    error_code : int, optional
        Drive error code (0..255).
    """
    if not 0 <= motor_id <= 0xFF:
        raise MitCodecError(f"MIT reply: motor id {motor_id} is not in 0..255")
    rp, rv, _, _, rt = _ranges_of(model)
    p = _f2u(position, *rp)
    v = _f2u(velocity, *rv)
    t = _f2u(torque, *rt)
    # Katz 2018 firmware, pack_reply
    head = (motor_id, p >> 8, p & 0xFF, v >> 4, ((v & 0xF) << 4) | (t >> 8), t & 0xFF)
    if temperature is None and error_code is None:
        return bytes(head)
    if temperature is None or error_code is None:
        raise MitCodecError("MIT reply: give both temperature and error_code for the 8-byte reply, or neither")
    raw_t = int(round(float(temperature) - model.temperature_offset_c))
    raw_t = min(max(raw_t, 0), 255)
    if not 0 <= int(error_code) <= 0xFF:
        raise MitCodecError(f"MIT reply: error code {error_code} is not in 0..255")
    return bytes(head + (raw_t, int(error_code)))


def decode_reply(model: MitModel, data: bytes) -> MitFeedback:
    """The feedback in a 6- or 8-byte reply payload.

    Raises
    ------
    MitCodecError
        If the payload is neither 6 nor 8 bytes.
    """
    n = len(data)
    if n != 6 and n != 8:
        raise MitCodecError(f"MIT reply: payload of {n} bytes, expected 6 or 8")
    rp, rv, _, _, rt = _ranges_of(model)
    p = (data[1] << 8) | data[2]
    v = (data[3] << 4) | (data[4] >> 4)
    t = ((data[4] & 0xF) << 8) | data[5]
    temperature = error = None
    if n == 8:
        temperature = float(data[6]) + model.temperature_offset_c
        error = int(data[7])
    return MitFeedback(
        motor_id=data[0],
        position=_u2f(p, rp[0], rp[2], rp[3]),
        velocity=_u2f(v, rv[0], rv[2], rv[3]),
        torque=_u2f(t, rt[0], rt[2], rt[3]),
        temperature=temperature,
        error_code=error,
    )


def special_frame_kind(data: bytes) -> str | None:
    """``"enter"``, ``"exit"`` or ``"zero"`` for a special frame, else ``None``."""
    return _SPECIAL.get(bytes(data))
