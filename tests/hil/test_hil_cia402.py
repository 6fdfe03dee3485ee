"""CiA 402: the unmodified canopen master configures, enables and drives a simulated drive in CST mode."""

import multiprocessing
import time

import can
import canopen
from canopen.objectdictionary import import_od
from canopen.profiles.p402 import BaseNode402
from numpy.testing import assert_allclose

from cosim.hil.bus import BusConfig, open_bus
from cosim.hil.cia402 import CIA402_EDS, INCREMENTS_PER_RAD, SimulatedCia402Drive, build_drive_od, run_cia402_drive
from cosim.hil.hub import start_hub_process


def _configure_and_enable(master, node_id=1):
    """What an application does with a real drive: SDO configuration, PDO mapping, heartbeat, NMT, 402."""
    node = BaseNode402(node_id, str(CIA402_EDS))
    master.add_node(node)
    node.nmt.state = "PRE-OPERATIONAL"
    assert node.sdo[0x1000].raw == 0x00020192  # a CiA 402 drive
    node.tpdo.read()
    node.rpdo.read()
    node.tpdo[1].clear()
    node.tpdo[1].add_variable(0x6041)  # statusword
    node.tpdo[1].add_variable(0x6064)  # position actual value
    node.tpdo[1].trans_type = 1  # every SYNC
    node.tpdo[1].enabled = True
    node.tpdo[2].clear()
    node.tpdo[2].add_variable(0x6061)  # modes of operation display
    node.tpdo[2].add_variable(0x6077)  # torque actual value
    node.tpdo[2].cob_id = 0x280 + node_id
    node.tpdo[2].trans_type = 1
    node.tpdo[2].enabled = True
    node.rpdo[1].clear()
    node.rpdo[1].add_variable(0x6040)  # controlword
    node.rpdo[1].add_variable(0x6071)  # target torque
    node.rpdo[1].add_variable(0x6060)  # modes of operation
    node.rpdo[1].trans_type = 255
    node.rpdo[1].enabled = True
    node.tpdo.save()
    node.rpdo.save()
    node.sdo[0x1017].raw = 50  # heartbeat every 50 ms
    node.nmt.wait_for_heartbeat(timeout=2.0)
    node.setup_402_state_machine(read_pdos=False)
    node.nmt.state = "OPERATIONAL"
    master.sync.start(0.005)
    time.sleep(0.05)
    node.op_mode = "CYCLIC SYNCHRONOUS TORQUE"
    node.state = "OPERATION ENABLED"
    return node


def _cyclic_torque(node, per_mille=200, duration=0.3):
    node.rpdo[1]["Target torque"].raw = per_mille
    node.rpdo[1].transmit()
    time.sleep(duration)
    node.tpdo[1].wait_for_reception(1.0)
    node.tpdo[2].wait_for_reception(1.0)
    return node.tpdo[1]["Position actual value"].raw / INCREMENTS_PER_RAD, node.tpdo[2]["Torque actual value"].raw


def test_eds_is_the_drive_dictionary():
    d = import_od(str(CIA402_EDS), node_id=1)
    ref = build_drive_od(1)
    assert sorted(d.indices) == sorted(ref.indices)
    assert d[0x6502].default == 0x0200 and d[0x1800][1].default == 0x181


def test_master_configures_enables_and_runs_cyclic_torque():
    drive_net = canopen.Network(can.Bus(interface="virtual", channel="hil-cia402", ignore_config=True)).connect()
    master = canopen.Network(can.Bus(interface="virtual", channel="hil-cia402", ignore_config=True)).connect()
    try:
        drive = SimulatedCia402Drive(drive_net, 1)
        node = _configure_and_enable(master)
        assert node.state == "OPERATION ENABLED" and drive.state == "OPERATION ENABLED"
        assert node.op_mode == "CYCLIC SYNCHRONOUS TORQUE"
        assert node.nmt.state == "OPERATIONAL"
        q, torque = _cyclic_torque(node)
        assert torque == 200 and q > 0.05  # 2 N.m on the damped joint: it turns
        assert_allclose(q, drive.q, atol=0.05)
        # too much torque: EMCY and FAULT; a fault reset brings it back
        node.rpdo[1]["Target torque"].raw = 2000
        node.rpdo[1].transmit()
        emcy = node.emcy.wait(0x8611, timeout=1.0)
        assert emcy is not None and emcy.code == 0x8611
        node.check_statusword(1.0)
        assert node.state == "FAULT"
        node.rpdo[1]["Target torque"].raw = 0
        node.rpdo[1].transmit()
        node.controlword = 0x80  # fault reset (rising edge of bit 7)
        node.check_statusword(1.0)
        node.check_statusword(1.0)
        assert node.state == "SWITCH ON DISABLED"
        node.state = "OPERATION ENABLED"
        assert drive.state == "OPERATION ENABLED"
        node.state = "SWITCH ON DISABLED"
        assert drive.state == "SWITCH ON DISABLED"
        master.sync.stop()
    finally:
        master.disconnect()
        drive_net.disconnect()


def test_drive_in_its_own_process_over_the_virtual_bus():
    ctx = multiprocessing.get_context("spawn")
    hub_proc, hub_stop, port = start_hub_process(ctx)
    cfg = BusConfig.socketcand(port)
    stop, ready, stats = ctx.Event(), ctx.Event(), ctx.Queue()
    proc = ctx.Process(target=run_cia402_drive, args=(cfg, stop, ready, 1, stats), daemon=True)
    proc.start()
    master = None
    try:
        assert ready.wait(30.0)
        master = canopen.Network(open_bus(cfg)).connect()
        time.sleep(0.05)
        node = _configure_and_enable(master)
        q, torque = _cyclic_torque(node, per_mille=-300)
        assert torque == -300 and q < -0.05
        node.state = "SWITCH ON DISABLED"
        master.sync.stop()
    finally:
        if master is not None:
            master.disconnect()
        stop.set()
        result = stats.get(timeout=20)
        proc.join(10)
        hub_stop.set()
        hub_proc.join(10)
    assert result["state"] == "SWITCH ON DISABLED" and result["sync_count"] > 20
