"""CANopen CiA 402 frames for drives in cyclic synchronous torque (CST) mode: a pure codec.

COB-IDs, payload layouts and values of the frames :class:`~cosim.hil.protocols.cia402.protocol.Cia402Protocol`
sends and reads and the simulated drive of :mod:`cosim.hil.protocols.cia402.node` answers
(CiA 301 for the communication objects, CiA 402 for the drive profile). No bus, no clock.

==========  ============  ===========================================  =======
frame       COB-ID        payload (little-endian)                      bytes
==========  ============  ===========================================  =======
RPDO1       0x200 + id    controlword 0x6040 (u16), target torque       4
                          0x6071 (i16, per mille of rated torque 0x6076)
SYNC        0x080         (empty)                                       0
TPDO1       0x180 + id    statusword 0x6041 (u16), torque actual        4
                          value 0x6077 (i16, per mille)
TPDO2       0x280 + id    position actual value 0x6064 (i32,            8
                          increments), velocity actual value 0x606C
                          (i32, increments/s)
SDO         0x600 + id    expedited request: command, index (u16),      8
                          sub-index (u8), 4 data bytes; the answer
                          on 0x580 + id
NMT         0x000         command, node id                              2
==========  ============  ===========================================  =======
"""

from __future__ import annotations

import struct

from ..base import ProtocolError

__all__ = [
    "Cia402FrameError", "SdoAbortError", "INCREMENTS_PER_RAD", "MODE_CST", "STATUS",
    "CW_SHUTDOWN", "CW_SWITCH_ON", "CW_ENABLE", "CW_QUICK_STOP", "NMT_ID", "SYNC_ID",
    "RPDO1_BASE", "TPDO1_BASE", "TPDO2_BASE", "SDO_REQUEST_BASE", "SDO_ANSWER_BASE",
    "RPDO1", "TPDO1", "TPDO2", "encode_sdo_download", "encode_sdo_upload",
]

INCREMENTS_PER_RAD = 10_000.0  # position encoder of the simulated drive [increments/rad]
MODE_CST = 10  # modes of operation 0x6060: cyclic synchronous torque
CW_SHUTDOWN, CW_SWITCH_ON, CW_ENABLE, CW_QUICK_STOP = 0x06, 0x07, 0x0F, 0x02  # controlword 0x6040

NMT_ID = 0x000
SYNC_ID = 0x080
TPDO1_BASE, RPDO1_BASE, TPDO2_BASE = 0x180, 0x200, 0x280
SDO_ANSWER_BASE, SDO_REQUEST_BASE = 0x580, 0x600

RPDO1 = struct.Struct("<Hh")  # controlword, target torque [per mille]
TPDO1 = struct.Struct("<Hh")  # statusword, torque actual value [per mille]
TPDO2 = struct.Struct("<ii")  # position actual value [increments], velocity actual value [increments/s]

# statusword values (CiA 402, table of device states; canopen State402.SW_MASK)
STATUS = {
    "NOT READY TO SWITCH ON": 0x00,
    "SWITCH ON DISABLED": 0x40,
    "READY TO SWITCH ON": 0x21,
    "SWITCHED ON": 0x23,
    "OPERATION ENABLED": 0x27,
    "QUICK STOP ACTIVE": 0x07,
    "FAULT REACTION ACTIVE": 0x0F,
    "FAULT": 0x08,
}


class Cia402FrameError(ProtocolError):
    """A frame on a PDO id of the configured drives that cannot be decoded."""


class SdoAbortError(ProtocolError):
    """A drive refused or did not answer an SDO transfer during the set-up."""


def encode_sdo_download(index: int, sub: int, value: int, size: int = 4) -> bytes:
    """Expedited SDO download request (write ``value`` of ``size`` bytes to ``index:sub``)."""
    cmd = {1: 0x2F, 2: 0x2B, 4: 0x23}[size]
    return bytes([cmd]) + struct.pack("<HB", index, sub) + int(value).to_bytes(4, "little", signed=value < 0)


def encode_sdo_upload(index: int, sub: int) -> bytes:
    """SDO upload request (read ``index:sub``)."""
    return bytes([0x40]) + struct.pack("<HB", index, sub) + bytes(4)
