"""CAN traces: ASC and BLF through python-can's writers, read back with its readers."""

import functools

import can
import numpy as np
import pytest

from cosim.errors import HILError
from cosim.hil.bus import BusConfig, open_bus
from cosim.hil.virtual_node import DampedJointPlant, start_hub_with_node
from cosim.hil.protocols.mit.protocol import MitProtocol
from cosim.hil.realtime import LoopConfig, RealTimeLoop, WatchdogConfig
from cosim.hil.trace import TraceRecorder, read_trace, write_trace


def _frames():
    return [
        can.Message(timestamp=100.0 + i * 0.00125, arbitration_id=arb, is_extended_id=ext, data=bytes(range(n)), is_rx=rx)
        for i, (arb, ext, n, rx) in enumerate(
            [(0x001, False, 8, False), (0x000, False, 8, True), (0x1ABCDE, True, 3, True), (0x7FF, False, 0, False)]
        )
    ]


@pytest.mark.parametrize("suffix", [".asc", ".blf"])
def test_trace_round_trip(tmp_path, suffix):
    rec = TraceRecorder(tmp_path / f"run{suffix}")
    for m in _frames():
        rec.on_message(m)
    path = rec.close()
    back = read_trace(path)
    assert [(m.arbitration_id, m.is_extended_id, bytes(m.data), m.is_rx) for m in back] == [
        (m.arbitration_id, m.is_extended_id, bytes(m.data), m.is_rx) for m in _frames()
    ]
    # readers give times relative to the first frame
    t_back = np.array([m.timestamp for m in back])
    t_orig = np.array([m.timestamp for m in _frames()])
    np.testing.assert_allclose(t_back - t_back[0], t_orig - t_orig[0], atol=1e-5)


def test_unknown_trace_format_refused(tmp_path):
    with pytest.raises(HILError, match="use .asc or .blf"):
        write_trace(tmp_path / "run.trc", [])


def test_loop_trace_holds_every_frame_sent_and_received(tmp_path):
    opts = {"model": "AK80-9", "motor_ids": (1, 2)}
    proc, stop, port, stats = start_hub_with_node("mit", opts, functools.partial(DampedJointPlant, n_joints=2))
    bus = open_bus(BusConfig.socketcand(port))
    rec = TraceRecorder(tmp_path / "hil.blf")
    try:
        loop = RealTimeLoop(
            bus, MitProtocol(**opts), lambda t, fb: np.zeros(2),
            LoopConfig(realtime_priority=None, watchdog=WatchdogConfig(feedback_timeout_s=0.05)), trace=rec,
        )
        r = loop.run(0.1)
    finally:
        bus.shutdown()
        stop.set()
        stats.get(timeout=20)
        proc.join(10)
    back = read_trace(rec.close())
    tx = [m for m in back if not m.is_rx]
    rx = [m for m in back if m.is_rx]
    assert len(tx) == r.counters["frames_sent"]
    c = r.counters
    assert len(rx) >= c["replies_on_time"] + c["replies_late"]
    assert {m.arbitration_id for m in tx} == {1, 2} and {m.arbitration_id for m in rx} == {0}
