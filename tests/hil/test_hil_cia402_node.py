"""The virtual node speaking CiA 402: per joint the simulated drive's state machine, SDO, NMT and
SYNC-driven PDOs, hosting one plant; and `cosim hil` with protocol cia402 against it, compared with
co-simulation."""

import struct
import threading
from pathlib import Path

import can
import numpy as np
import pytest
from numpy.testing import assert_allclose

from cosim.errors import HILError
from cosim.hil.protocols.cia402.node import VirtualCia402Node
from cosim.hil.virtual_node import DampedJointPlant
from cosim.hil.protocols.cia402.codec import SdoAbortError
from cosim.hil.protocols.cia402.protocol import Cia402Protocol
from cosim.hil.trace import read_trace
from hil_compare import hil_matching_cosimulation

ROOT = Path(__file__).resolve().parents[2]
SCN = ROOT / "scenarios" / "hil-llrr2-pd.toml"
# the PD's 60 N.m limit fits the drives: rated 20 N.m, max torque 3000 per mille (resolution 0.02 N.m)
CIA402 = {
    "hil.protocol": "cia402", "hil.protocol_options": {"rated_torque": 20.0, "max_torque_per_mille": 3000},
    "hil.feedback_timeout": 0.25, "scenario.stop_time": 2.0,
}


class _Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def _configured_node(name, clock, node_rated=10.0, proto_rated=10.0):
    """A virtual CiA 402 node for two joints on a python-can virtual bus, configured by the loop's protocol."""
    master = can.Bus(interface="virtual", channel=name, ignore_config=True)
    bus = can.Bus(interface="virtual", channel=name, ignore_config=True)
    plant = DampedJointPlant(n_joints=2, inertia=0.05, damping=0.5)
    node = VirtualCia402Node(bus, Cia402Protocol(node_ids=(1, 2), rated_torque=node_rated), plant, clock=clock, command_timeout_s=0.05)
    proto = Cia402Protocol(node_ids=(1, 2), rated_torque=proto_rated, sdo_timeout_s=0.5)
    stop = threading.Event()
    th = threading.Thread(target=node.run, args=(stop.is_set,), kwargs={"poll_s": 0.001}, daemon=True)
    th.start()
    try:
        proto.configure(master)
    except Exception:
        stop.set()
        th.join(5.0)
        master.shutdown()
        bus.shutdown()
        raise
    stop.set()
    th.join(5.0)
    return master, bus, node, proto


def _round(master, node, frames):
    """Send frames to the node (handled at once); return {node id: (statusword, torque pm, position inc, velocity inc)}."""
    node.handle([can.Message(arbitration_id=i, data=d, is_extended_id=False) for i, d in frames])
    out: dict[int, list] = {}
    while (m := master.recv(timeout=0.0)) is not None:
        nid = m.arbitration_id & 0x7F
        if m.arbitration_id - nid == 0x180:
            out.setdefault(nid, [None] * 4)[0:2] = struct.unpack("<Hh", bytes(m.data))
        elif m.arbitration_id - nid == 0x280:
            out.setdefault(nid, [None] * 4)[2:4] = struct.unpack("<ii", bytes(m.data))
    return {k: tuple(v) for k, v in out.items()}


def test_virtual_cia402_node_state_machine_torque_and_timeout():
    clock = _Clock()
    master, bus, node, proto = _configured_node("cia402-node-unit", clock)
    try:
        z = np.zeros(2)
        assert [d.state for d in node.drives] == ["OPERATION ENABLED"] * 2
        ref = DampedJointPlant(n_joints=2, inertia=0.05, damping=0.5)
        # at a SYNC: TPDOs with the plant at that instant and the torque applied from it on
        r = _round(master, node, proto.command_frames(z, z, z, z, np.array([2.0, -1.0])))
        assert r == {1: (0x27, 200, 0, 0), 2: (0x27, -100, 0, 0)}
        clock.t = 0.01
        r = _round(master, node, proto.command_frames(z, z, z, z, np.array([2.0, -1.0])))
        for _ in range(10):  # the node's 1 ms substeps under the torque of the previous SYNC
            ref.step(np.array([2.0, -1.0]), 0.001)
        assert_allclose([r[1][2], r[2][2]], np.round(ref.q * 1e4), atol=1.0)
        assert_allclose([r[1][3], r[2][3]], np.round(ref.qd * 1e4), atol=1.0)
        # shutdown (controlword 0x06) in the RPDO: READY TO SWITCH ON, torque off at once
        proto.controlword = 0x06
        r = _round(master, node, proto.command_frames(z, z, z, z, np.array([2.0, -1.0])))
        assert [r[1][:2], r[2][:2]] == [(0x21, 0), (0x21, 0)]
        assert_allclose(node._torque(), [0.0, 0.0], atol=0.0)
        # switch on, enable operation: the target torque acts again
        for cw in (0x07, 0x0F):
            proto.controlword = cw
            r = _round(master, node, proto.command_frames(z, z, z, z, np.array([3.0, 0.5])))
        assert r[1][:2] == (0x27, 300) and r[2][:2] == (0x27, 50)
        # no RPDO for longer than the command timeout: zero torque until the next RPDO
        clock.t = 0.07
        r = _round(master, node, [(0x080, b"")])
        assert [r[1][1], r[2][1]] == [0, 0] and node.stats.timeouts == 2
        r = _round(master, node, proto.command_frames(z, z, z, z, np.array([-1.0, 1.0])))
        assert [r[1][1], r[2][1]] == [-100, 100]
        # quick stop (the loop's emergency stop) turns the torque off without a SYNC
        node.handle([can.Message(arbitration_id=i, data=d, is_extended_id=False) for i, d in proto.exit_frames()])
        assert [d.state for d in node.drives] == ["QUICK STOP ACTIVE"] * 2
        assert_allclose(node._torque(), [0.0, 0.0], atol=0.0)
        stats = node.extra_stats()
        assert [d["sync_count"] for d in stats["drives"]] == [stats["syncs"]] * 2 and stats["syncs"] == 7
    finally:
        master.shutdown()
        bus.shutdown()


def test_virtual_cia402_node_discards_a_short_rpdo_and_keeps_running():
    """An RPDO shorter than its mapping (CiA 301: "PDO not processed due to length error") changes
    nothing: the drive keeps the previous target torque; a longer one is taken by its mapped bytes."""
    clock = _Clock()
    master, bus, node, proto = _configured_node("cia402-node-short-rpdo", clock)
    try:
        z = np.zeros(2)
        r = _round(master, node, proto.command_frames(z, z, z, z, np.array([2.0, -1.0])))
        assert [r[1][1], r[2][1]] == [200, -100]
        clock.t = 0.001
        frames = proto.command_frames(z, z, z, z, np.array([3.0, -1.5]))
        short = [(i, d[:1]) if i == 0x201 else (i, d) for i, d in frames]
        r = _round(master, node, short)
        assert node.stats.malformed == 1
        assert [r[1][1], r[2][1]] == [200, -150]  # drive 1 as before, drive 2 takes its command
        assert [d.state for d in node.drives] == ["OPERATION ENABLED"] * 2
        clock.t = 0.002
        frames = proto.command_frames(z, z, z, z, np.array([4.0, -1.5]))
        longer = [(i, d + b"\x00\x00") if i == 0x201 else (i, d) for i, d in frames]
        r = _round(master, node, longer)
        assert node.stats.malformed == 1
        assert [r[1][1], r[2][1]] == [400, -150]
    finally:
        master.shutdown()
        bus.shutdown()


def test_virtual_cia402_node_bad_configuration():
    clock = _Clock()
    with pytest.raises(SdoAbortError, match=r"CiA 402 drive 1: motor rated torque 0x6076 is 10000 mN.m, but protocol_options rated_torque is 20 N.m"):
        _configured_node("cia402-node-rated", clock, node_rated=10.0, proto_rated=20.0)
    bus = can.Bus(interface="virtual", channel="cia402-node-enc", ignore_config=True)
    try:
        with pytest.raises(HILError, match=r"protocol increments_per_rad 1000.0 is not the simulated drive's encoder \(10000 increments/rad\)"):
            VirtualCia402Node(bus, Cia402Protocol(node_ids=(1,), increments_per_rad=1000.0), DampedJointPlant())
    finally:
        bus.shutdown()


def test_hil_cia402_against_the_virtual_node_matches_cosimulation(tmp_path):
    # the MIT test's tolerances (one period of loop delay, jittered feedback ages); the CiA 402
    # quantisation is finer (1e-4 rad, 0.02 N.m): measured here 0.12 deg RMS, 0.24 deg peak
    m = hil_matching_cosimulation(SCN, tmp_path, CIA402)
    loop = m["loop"]
    counts = {k: loop.get(k) for k in ("cycles", "skipped_cycles", "replies_on_time", "replies_late", "replies_missing")}
    ran = loop["cycles"] - loop["skipped_cycles"]  # a cycle the loop had to skip (late) sends no SYNC
    drives = m["node"]["drives"]
    info = (counts, [(d["sync_count"], d["emcy_sent"], d["state"]) for d in drives])
    # every reply arrived, in its cycle's receive window or the next one; how many made the window is
    # a wall-clock measure of this machine (bench_hil.py --protocols reports it), not a test verdict
    assert loop["replies_on_time"] + loop["replies_late"] >= 2 * ran - 4, info
    # the drives: one SYNC per cycle the loop ran, no EMCY, quick stop at the end
    drives = m["node"]["drives"]
    assert [d["state"] for d in drives] == ["QUICK STOP ACTIVE"] * 2
    assert all(d["sync_count"] >= ran and d["emcy_sent"] == 0 for d in drives), info
    ids = {f.arbitration_id for f in read_trace(tmp_path / "hil" / "trace.asc")}
    assert ids >= {0x080, 0x181, 0x182, 0x201, 0x202, 0x281, 0x282}
