"""The cross-process virtual CAN bus: a socketcand-compatible hub on 127.0.0.1, stock python-can clients."""

import logging
import multiprocessing
import socket
import time

import can
import pytest

from cosim.errors import HILError
from cosim.hil.hub import SocketcandHub, start_hub_process

CTX = multiprocessing.get_context("spawn")


def echo_process(port, ready, stop):
    """Child: a stock socketcand client that answers every frame with id + 1 and the same data."""
    logging.getLogger("can.interfaces.socketcand.socketcand").setLevel(logging.ERROR)
    bus = can.Bus(interface="socketcand", host="127.0.0.1", port=port, channel="vcan0", ignore_config=True)
    try:
        time.sleep(0.05)
        ready.set()
        while not stop.is_set():
            msg = bus.recv(0.05)
            if msg is not None:
                bus.send(
                    can.Message(arbitration_id=msg.arbitration_id + 1, data=msg.data, is_extended_id=msg.is_extended_id)
                )
    finally:
        bus.shutdown()


def _client(port, channel="vcan0"):
    return can.Bus(interface="socketcand", host="127.0.0.1", port=port, channel=channel, ignore_config=True, tcp_tune=True)


def test_two_processes_exchange_frames_over_the_hub():
    hub_proc, hub_stop, port = start_hub_process(CTX)
    ready, stop = CTX.Event(), CTX.Event()
    child = CTX.Process(target=echo_process, args=(port, ready, stop), daemon=True)
    child.start()
    bus = other = None
    try:
        assert ready.wait(30.0)
        bus = _client(port)
        other = _client(port, channel="vcan1")  # another channel is another bus
        time.sleep(0.05)
        sent = []
        for i in range(40):
            data = bytes(range(i % 9))
            ext = i % 2 == 1
            arb = (0x1ABCDE0 + i) if ext else (0x100 + i)
            bus.send(can.Message(arbitration_id=arb, data=data, is_extended_id=ext))
            sent.append((arb + 1, ext, data))
        got = []
        deadline = time.monotonic() + 10.0
        while len(got) < len(sent) and time.monotonic() < deadline:
            m = bus.recv(0.5)
            if m is not None:
                got.append((m.arbitration_id, m.is_extended_id, bytes(m.data)))
        assert got == sent
        assert other.recv(0.1) is None
    finally:
        for b in (bus, other):
            if b is not None:
                b.shutdown()
        stop.set()
        child.join(10)
        hub_stop.set()
        hub_proc.join(10)
    assert child.exitcode == 0 and hub_proc.exitcode == 0


def test_every_frame_goes_to_all_other_clients_not_back():
    with SocketcandHub() as hub:
        a, b, c = _client(hub.port), _client(hub.port), _client(hub.port)
        try:
            time.sleep(0.05)
            a.send(can.Message(arbitration_id=0x42, data=b"\xde\xad", is_extended_id=False))
            for bus in (b, c):
                m = bus.recv(2.0)
                assert (m.arbitration_id, bytes(m.data), m.is_extended_id) == (0x42, b"\xde\xad", False)
            assert a.recv(0.1) is None
            assert hub.n_clients == 3 and hub.frames_forwarded == 1
        finally:
            for bus in (a, b, c):
                bus.shutdown()


def test_local_bus_inside_the_hub_talks_to_tcp_clients():
    with SocketcandHub() as hub:
        local = hub.attach_local("vcan0")
        a = _client(hub.port)
        try:
            time.sleep(0.05)
            a.send(can.Message(arbitration_id=0x7, data=b"\x01", is_extended_id=False))
            m = local.recv(2.0)
            assert m is not None and m.arbitration_id == 0x7
            local.send(can.Message(arbitration_id=0x8, data=b"\x02\x03", is_extended_id=False))
            m = a.recv(2.0)
            assert m is not None and (m.arbitration_id, bytes(m.data)) == (0x8, b"\x02\x03")
        finally:
            a.shutdown()
            local.shutdown()


def test_hub_binds_to_loopback_only():
    with pytest.raises(HILError, match="127.0.0.1 only"):
        SocketcandHub(host="0.0.0.0")
    with SocketcandHub() as hub:
        assert hub._listen.getsockname()[0] == "127.0.0.1"


def test_protocol_errors_answered_not_fatal():
    with SocketcandHub() as hub:
        s = socket.create_connection(("127.0.0.1", hub.port), timeout=2.0)
        try:
            assert s.recv(64) == b"< hi >"
            s.sendall(b"< send 123 1 aa >")  # before open: out of order
            assert s.recv(128).startswith(b"< error")
            s.sendall(b"< open vcan0 >")
            assert s.recv(64) == b"< ok >"
            s.sendall(b"< rawmode >")
            assert s.recv(64) == b"< ok >"
            assert hub.protocol_errors == 1
        finally:
            s.close()
