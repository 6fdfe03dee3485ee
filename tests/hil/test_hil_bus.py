"""Bus configuration is explicit (no can.conf, no CAN_* variables) and the bus-load check."""

import can
import pytest
from numpy.testing import assert_allclose

from cosim.hil.bus import (
    BusConfig,
    BusConfigError,
    BusLayout,
    BusLoadError,
    bus_load,
    check_bus_load,
    frame_bits_worst_case,
    open_bus,
)
from cosim.hil.protocols.mit.protocol import MitProtocol


def _poison_environment(monkeypatch, tmp_path):
    """Every config source python-can reads, pointing somewhere else."""
    monkeypatch.setenv("CAN_INTERFACE", "socketcan")
    monkeypatch.setenv("CAN_CHANNEL", "can9")
    monkeypatch.setenv("CAN_BITRATE", "125000")
    monkeypatch.setenv("CAN_CONFIG", '{"receive_own_messages": true}')
    monkeypatch.setenv("HOME", str(tmp_path))
    (tmp_path / ".canrc").write_text("[default]\ninterface = socketcan\nchannel = can9\nreceive_own_messages = True\n")


def test_environment_does_not_change_the_bus(monkeypatch, tmp_path):
    _poison_environment(monkeypatch, tmp_path)
    cfg = BusConfig("virtual", "hil-bus-env", 1_000_000)
    a, b = open_bus(cfg), open_bus(cfg)
    try:
        assert type(a).__name__ == "VirtualBus" and a.channel_info.endswith("hil-bus-env")
        a.send(can.Message(arbitration_id=0x10, data=b"\x01", is_extended_id=False))
        got = b.recv(1.0)
        assert got is not None and got.arbitration_id == 0x10
        assert a.recv(0.05) is None  # CAN_CONFIG's receive_own_messages was not applied
    finally:
        a.shutdown()
        b.shutdown()


def test_without_ignore_config_python_can_would_read_the_environment(monkeypatch, tmp_path):
    # the contrast that makes the test above meaningful
    _poison_environment(monkeypatch, tmp_path)
    bus = can.Bus(interface="virtual", channel="hil-bus-env2")
    try:
        bus.send(can.Message(arbitration_id=0x11, data=b"", is_extended_id=False))
        assert bus.recv(0.5) is not None  # receive_own_messages came from CAN_CONFIG
    finally:
        bus.shutdown()


def test_config_from_dict_rejects_unknown_and_missing_keys():
    cfg = BusConfig.from_dict({"interface": "virtual", "channel": "x", "bitrate": 500_000})
    assert cfg == BusConfig("virtual", "x", 500_000)
    with pytest.raises(BusConfigError, match="unknown keys \\['bustype'\\]"):
        BusConfig.from_dict({"interface": "virtual", "channel": "x", "bustype": "virtual"})
    with pytest.raises(BusConfigError, match="missing 'channel'.*can.conf"):
        BusConfig.from_dict({"interface": "virtual"})
    with pytest.raises(BusConfigError, match="unknown interface 'vitual'.*virtual"):
        BusConfig("vitual", "x")
    with pytest.raises(BusConfigError, match="bitrate"):
        BusConfig("virtual", "x", bitrate=2_000_000)
    with pytest.raises(BusConfigError, match="needs option 'port'"):
        BusConfig("socketcand", "vcan0", options=(("host", "127.0.0.1"),))


def test_socketcand_only_on_loopback():
    with pytest.raises(BusConfigError, match="not loopback"):
        open_bus(BusConfig.socketcand(29536, host="10.1.2.3"))


def test_bus_layout_per_leg():
    layout = BusLayout.from_dict(
        {
            "left": {"interface": "socketcan", "channel": "can0", "bitrate": 1_000_000},
            "right": {"interface": "socketcan", "channel": "can1", "bitrate": 1_000_000},
        }
    )
    assert layout.names() == ["left", "right"]
    assert layout["right"].channel == "can1"
    with pytest.raises(BusConfigError, match="known: left, right"):
        layout["middle"]


def test_worst_case_frame_lengths():
    # Davis et al. 2007: 135 bits for 8 bytes with an 11-bit id, 160 with a 29-bit id
    assert frame_bits_worst_case(8) == 135
    assert frame_bits_worst_case(6) == 115
    assert frame_bits_worst_case(0) == 55
    assert frame_bits_worst_case(8, extended_id=True) == 160
    with pytest.raises(BusConfigError):
        frame_bits_worst_case(9)


def test_four_mit_joints_at_800_hz_refused_two_accepted():
    four = MitProtocol(motor_ids=(1, 2, 3, 4))
    with pytest.raises(BusLoadError, match="86.4% for 4 mit joints at 800 Hz.*one bus per leg"):
        check_bus_load(four, 800.0, 1_000_000)
    two = MitProtocol(motor_ids=(1, 2))
    assert_allclose(check_bus_load(two, 800.0, 1_000_000), 2 * (135 + 135) * 800 / 1e6)
    six_byte = MitProtocol(motor_ids=(1, 2, 3, 4), reply_bytes=6)
    assert_allclose(bus_load(six_byte.frames_per_cycle(), 800.0, 1_000_000), 0.8)
    with pytest.raises(BusLoadError):
        check_bus_load(two, 800.0, 500_000)  # 86.4 % on a 500 kbit/s bus
