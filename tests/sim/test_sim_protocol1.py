"""Protocol 1.0 (optional): a servo with Protocol Type 1 answers the SDK's PacketHandler(1.0)
and ignores 2.0 packets, and the other way round."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from simbus_fixtures import Retrying, WaitingPort, dxl

from sim import SimBus, SimServo
from sim.protocol1 import Parser1, checksum, encode1

pytestmark = pytest.mark.timeout(20)


def test_emanual_example_ping_1_0() -> None:
    # e-Manual Protocol 1.0: Ping ID 1 = FF FF 01 02 01 FB
    assert encode1(1, 0x01) == bytes.fromhex("FF FF 01 02 01 FB")


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 0xFD), st.integers(0, 0xFF), st.binary(max_size=40))
def test_checksum_and_round_trip_equal_the_sdk(pid: int, inst: int, params: bytes) -> None:
    sdk = dxl.PacketHandler(1.0)
    pkt = [0, 0, pid, len(params) + 2, inst, *params, 0]

    class Capture:
        is_using = False
        written = b""

        def clearPort(self) -> None:  # noqa: N802 - the SDK calls port.clearPort()
            pass

        def writePort(self, p: list[int]) -> int:  # noqa: N802 - the SDK calls port.writePort()
            self.written = bytes(p)
            return len(p)

    cap = Capture()
    assert sdk.txPacket(cap, pkt) == dxl.COMM_SUCCESS
    assert cap.written == encode1(pid, inst, params)
    (got,) = Parser1().feed(b"\x00\x12" + cap.written)
    assert (got.packet_id, got.inst, got.params, got.checksum_ok) == (pid, inst, params, True)
    assert checksum(cap.written[2:-1]) == cap.written[-1]


@pytest.fixture
def mixed() -> Iterator[tuple[SimBus, object]]:
    a, b = SimServo(1, "XL430-W250", position=1000), SimServo(2, "XM430-W350", position=2000)
    a.write_register("Protocol Type", 1)
    bus = SimBus([a, b])
    with bus.serve_pty() as path:
        port = WaitingPort(path)
        assert port.openPort()
        yield bus, port
        port.closePort()


def test_sdk_protocol_1_0_read_write_sync_write(mixed: tuple[SimBus, object]) -> None:
    bus, port = mixed
    ph1 = Retrying(dxl.PacketHandler(1.0))
    ph2 = Retrying(dxl.PacketHandler(2.0))
    assert ph1.ping(port, 1) == (1060, dxl.COMM_SUCCESS, 0)
    assert dxl.PacketHandler(1.0).ping(port, 2)[1] == dxl.COMM_RX_TIMEOUT  # speaks 2.0
    assert dxl.PacketHandler(2.0).ping(port, 1)[1] == dxl.COMM_RX_TIMEOUT  # speaks 1.0
    assert ph2.ping(port, 2) == (1020, dxl.COMM_SUCCESS, 0)
    assert ph1.read4ByteTxRx(port, 1, 132) == (1000, dxl.COMM_SUCCESS, 0)
    assert ph1.write1ByteTxRx(port, 1, 64, 1) == (dxl.COMM_SUCCESS, 0)
    assert ph1.write1ByteTxRx(port, 1, 11, 3) == (dxl.COMM_SUCCESS, 0x08)  # EEPROM: range bit
    sw = dxl.GroupSyncWrite(port, ph1, 116, 4)
    assert sw.addParam(1, list((1500).to_bytes(4, "little")))
    assert sw.txPacket() == dxl.COMM_SUCCESS
    assert ph1.ping(port, 1)[1] == dxl.COMM_SUCCESS  # barrier: the sync write is done
    assert bus.servo(1).read_register("Goal Position") == 1500
    assert [e.protocol for e in bus.log_entries() if e.name == "SYNC_WRITE"] == [1]


def test_protocol_1_0_error_bits(mixed: tuple[SimBus, object]) -> None:
    bus, port = mixed
    ph1 = Retrying(dxl.PacketHandler(1.0))
    assert ph1.write1ByteTxRx(port, 1, 0x99, 1) == (dxl.COMM_SUCCESS, 0x08)  # undefined
    assert ph1.write4ByteTxRx(port, 1, 116, 5000) == (dxl.COMM_SUCCESS, 0x02)  # angle limit
    bus.servo(1).set_temperature(90)  # over the 72 degC limit
    assert ph1.read1ByteTxRx(port, 1, 146) == (90, dxl.COMM_SUCCESS, 0x04)  # overheating bit


def test_protocol_1_0_bulk_read_through_the_packet_handler() -> None:
    a, b = SimServo(1, "XL430-W250", position=1111), SimServo(3, "XM430-W350", position=3333)
    for s in (a, b):
        s.write_register("Protocol Type", 1)
    bus = SimBus([a, b])
    port = bus.in_process_port()
    ph = dxl.PacketHandler(1.0)
    # GroupBulkRead cannot drive 1.0 in SDK 4.1.0 (TypeError); the handler's own calls work
    with pytest.raises(TypeError, match="bulkReadTx"):
        g = dxl.GroupBulkRead(port, ph)
        g.addParam(1, 132, 4)
        g.txRxPacket()
    port.is_using = False
    assert ph.bulkReadTx(port, [4, 1, 132, 2, 3, 146], 6) == dxl.COMM_SUCCESS
    assert ph.readRx(port, 1, 4) == (list((1111).to_bytes(4, "little")), dxl.COMM_SUCCESS, 0)
    assert ph.readRx(port, 3, 2) == ([28, 0], dxl.COMM_SUCCESS, 0)
