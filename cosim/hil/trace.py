"""CAN traces in formats common CAN tools read: ASC (Vector ASCII) or BLF (Vector binary).

:class:`TraceRecorder` keeps the frames of a run in memory (cheap in the
800 Hz loop: one list append per frame) and writes them at :meth:`close`
with python-can's ``can.ASCWriter`` or ``can.BLFWriter``, chosen by the file
suffix. :func:`read_trace` reads one back (``can.ASCReader`` / ``can.BLFReader``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterator

import can

from ..errors import HILError

__all__ = ["TraceRecorder", "write_trace", "read_trace"]

_WRITERS = {".asc": can.ASCWriter, ".blf": can.BLFWriter}
_READERS = {".asc": can.ASCReader, ".blf": can.BLFReader}


def _kind(path: Path, table: dict) -> type:
    try:
        return table[path.suffix.lower()]
    except KeyError:
        raise HILError(f"CAN trace {path}: suffix {path.suffix!r} not supported; use .asc or .blf") from None


def write_trace(path: str | Path, messages: list[can.Message]) -> Path:
    """Write ``messages`` to ``path`` (``.asc`` or ``.blf``) and return the path."""
    p = Path(path)
    writer_cls = _kind(p, _WRITERS)
    writer = writer_cls(str(p))
    try:
        for m in messages:
            writer.on_message_received(m)
    finally:
        writer.stop()
    return p


def read_trace(path: str | Path) -> list[can.Message]:
    """All frames of an ``.asc`` or ``.blf`` trace."""
    p = Path(path)
    reader = _kind(p, _READERS)(str(p))
    try:
        return list(iter(reader))
    finally:
        reader.stop()


class TraceRecorder:
    """Collects frames during a run and writes them to ``path`` at :meth:`close`.

    Parameters
    ----------
    path : str or Path
        Trace file, ``.asc`` or ``.blf``.
    channel : int
        Channel number written for every frame (trace tools number channels from 1... ASC from 0).
    """

    def __init__(self, path: str | Path, channel: int = 0):
        self.path = Path(path)
        _kind(self.path, _WRITERS)
        self.channel = channel
        self.messages: list[can.Message] = []
        self.closed = False

    def on_message(self, msg: can.Message) -> None:
        """Record one frame (sent frames have ``is_rx=False``)."""
        self.messages.append(
            can.Message(
                timestamp=msg.timestamp,
                arbitration_id=msg.arbitration_id,
                is_extended_id=msg.is_extended_id,
                is_error_frame=msg.is_error_frame,
                data=bytes(msg.data),
                is_rx=msg.is_rx,
                channel=self.channel,
            )
        )

    def __iter__(self) -> Iterator[can.Message]:
        return iter(self.messages)

    def close(self) -> Path:
        """Write the trace (once) and return its path."""
        if not self.closed:
            self.closed = True
            write_trace(self.path, self.messages)
        return self.path
