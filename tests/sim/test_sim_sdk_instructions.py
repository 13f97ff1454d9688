"""Every instruction through the real dynamixel-sdk over the pty, with the error replies."""

from __future__ import annotations

import time

import pytest
from simbus_fixtures import IDS, Sdk, WaitingPort, dxl, ok

from sim import HardwareFault, SimBus, SimServo
from sim.protocol import Instruction, encode

pytestmark = pytest.mark.timeout(20)

GOAL, PRESENT, TORQUE, LED, RDT = 116, 132, 64, 65, 9


def barrier(sdk: Sdk) -> None:
    """The pty server handles packets in order: once a ping is answered, every broadcast sent
    before it has been executed."""
    assert sdk.ph.ping(sdk.port, 4)[1] == dxl.COMM_SUCCESS


def test_reg_write_waits_for_action(pty_sdk: Sdk) -> None:
    ph, port, bus = pty_sdk.ph, pty_sdk.port, pty_sdk.bus
    assert ph.regWriteTxRx(port, 1, LED, 1, [1]) == (dxl.COMM_SUCCESS, 0)
    assert ph.regWriteTxRx(port, 2, LED, 1, [1]) == (dxl.COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 1, 69) == (1, dxl.COMM_SUCCESS, 0)  # Registered Instruction
    assert bus.servo(1).read_register("LED") == 0
    assert ph.action(port, dxl.BROADCAST_ID) == dxl.COMM_SUCCESS
    barrier(pty_sdk)
    assert ph.read1ByteTxRx(port, 1, LED) == (1, dxl.COMM_SUCCESS, 0)
    assert [bus.servo(i).read_register("LED") for i in IDS] == [1, 1, 0, 0]
    assert bus.servo(1).read_register("Registered Instruction") == 0


def test_action_without_reg_write_is_an_instruction_error(bus: SimBus) -> None:
    port = bus.in_process_port()
    ph = dxl.PacketHandler(2.0)
    # the SDK's action() does not read the status; read it ourselves
    ph.txPacket(port, [0xFF, 0xFF, 0xFD, 0, 3, 3, 0, Instruction.ACTION, 0, 0])
    port.is_using = False
    port.setPacketTimeout(11)
    rx, result = ph.rxPacket(port, False)
    assert result == dxl.COMM_SUCCESS and rx[8] == 2  # Instruction Error


def test_sync_read_fails_as_a_whole_on_a_missing_servo(pty_sdk: Sdk) -> None:
    sr = dxl.GroupSyncRead(pty_sdk.port, pty_sdk.raw, PRESENT, 4)
    for i in (*IDS, 9):
        sr.addParam(i)
    assert sr.txRxPacket() == dxl.COMM_RX_TIMEOUT
    assert not sr.isAvailable(1, PRESENT, 4)


def test_fast_sync_read(pty_sdk: Sdk) -> None:
    sr = dxl.GroupSyncRead(pty_sdk.port, pty_sdk.ph, PRESENT, 4)
    for i in IDS:
        sr.addParam(i)
    assert ok(sr.fastSyncRead) == dxl.COMM_SUCCESS
    assert [sr.getData(i, PRESENT, 4) for i in IDS] == [1100, 1200, 1300, 1400]
    # a longer span: Present Velocity + Present Position (8 bytes)
    sr2 = dxl.GroupSyncRead(pty_sdk.port, pty_sdk.ph, 128, 8)
    for i in IDS:
        sr2.addParam(i)
    assert ok(sr2.fastSyncRead) == dxl.COMM_SUCCESS
    assert [sr2.getData(i, PRESENT, 4) for i in IDS] == [1100, 1200, 1300, 1400]
    assert [sr2.getData(i, 128, 4) for i in IDS] == [0, 0, 0, 0]


def test_fast_sync_read_times_out_when_the_first_servo_is_gone(pty_sdk: Sdk) -> None:
    pty_sdk.bus.unplug(1)
    sr = dxl.GroupSyncRead(pty_sdk.port, pty_sdk.raw, PRESENT, 4)
    for i in IDS:
        sr.addParam(i)
    assert sr.fastSyncRead() == dxl.COMM_RX_TIMEOUT


def test_bulk_read_and_bulk_write(pty_sdk: Sdk) -> None:
    ph, port, bus = pty_sdk.ph, pty_sdk.port, pty_sdk.bus
    bw = dxl.GroupBulkWrite(port, ph)
    assert bw.addParam(1, LED, 1, [1])
    assert bw.addParam(2, RDT, 1, [7])
    assert bw.addParam(3, 108, 8, list((10).to_bytes(4, "little") + (99).to_bytes(4, "little")))
    assert bw.txPacket() == dxl.COMM_SUCCESS
    barrier(pty_sdk)
    assert bus.servo(1).read_register("LED") == 1
    assert bus.servo(2).read_register("Return Delay Time") == 7
    assert bus.servo(3).read_register("Profile Acceleration") == 10
    assert bus.servo(3).read_register("Profile Velocity") == 99
    br = dxl.GroupBulkRead(port, ph)
    assert br.addParam(1, PRESENT, 4)
    assert br.addParam(2, 146, 1)  # Present Temperature
    assert br.addParam(3, 144, 2)  # Present Input Voltage
    assert ok(br.txRxPacket) == dxl.COMM_SUCCESS
    assert br.getData(1, PRESENT, 4) == 1100
    assert br.getData(2, 146, 1) == 28
    assert br.getData(3, 144, 2) == 50  # XL330: 5.0 V
    assert ok(br.fastBulkRead) == dxl.COMM_SUCCESS
    assert (br.getData(1, PRESENT, 4), br.getData(2, 146, 1), br.getData(3, 144, 2)) == (
        1100, 28, 50)


def test_reboot_resets_ram_keeps_eeprom_and_clears_hardware_error(pty_sdk: Sdk) -> None:
    ph, port, bus = pty_sdk.ph, pty_sdk.port, pty_sdk.bus
    assert ph.write1ByteTxRx(port, 1, RDT, 3) == (dxl.COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 1, LED, 1) == (dxl.COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (dxl.COMM_SUCCESS, 0)
    bus.inject(1, HardwareFault(0x20))
    data, result, error = ph.read1ByteTxRx(port, 1, 70)
    assert (data, result, error) == (0x20, dxl.COMM_SUCCESS, 0x80)  # alert bit
    assert bus.servo(1).read_register("Torque Enable") == 0  # overload is in Shutdown (52)
    assert ph.reboot(port, 1) == (dxl.COMM_SUCCESS, 0x80)  # answered before rebooting
    assert ok(ph.read1ByteTxRx, port, 1, 70) == (0, dxl.COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 1, LED) == (0, dxl.COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 1, RDT) == (3, dxl.COMM_SUCCESS, 0)


def test_factory_reset_options() -> None:
    bus = SimBus([SimServo(5, "XM430-W350"), SimServo(6, "XL430-W250")], baud=57600)
    with bus.serve_pty() as path:
        port = WaitingPort(path)
        assert port.openPort() and port.setBaudRate(57600)
        ph = dxl.PacketHandler(2.0)
        for i in (5, 6):
            assert ok(ph.write1ByteTxRx, port, i, RDT, 0) == (dxl.COMM_SUCCESS, 0)
        # 0x02: all but ID and baud
        assert ok(ph.factoryReset, port, 5, 0x02) == (dxl.COMM_SUCCESS, 0)
        assert ok(ph.read1ByteTxRx, port, 5, RDT) == (250, dxl.COMM_SUCCESS, 0)
        # 0xFF: everything, ID back to 1 (baud index 1 = 57600, so it still answers)
        assert ok(ph.factoryReset, port, 6, 0xFF) == (dxl.COMM_SUCCESS, 0)
        assert ok(ph.ping, port, 1) == (1060, dxl.COMM_SUCCESS, 0)
        assert dxl.PacketHandler(2.0).ping(port, 6)[1] == dxl.COMM_RX_TIMEOUT
        # bad option: Data Range Error; torque on: refused (Access Error)
        assert ok(ph.factoryReset, port, 5, 0x07) == (dxl.COMM_SUCCESS, 4)
        assert ok(ph.write1ByteTxRx, port, 5, TORQUE, 1) == (dxl.COMM_SUCCESS, 0)
        assert ok(ph.factoryReset, port, 5, 0xFF) == (dxl.COMM_SUCCESS, 7)
        port.closePort()


def test_factory_reset_0x01_resets_baud_so_the_servo_goes_deaf(pty_sdk: Sdk) -> None:
    ph, port = pty_sdk.ph, pty_sdk.port
    assert ph.factoryReset(port, 2, 0x01) == (dxl.COMM_SUCCESS, 0)
    assert pty_sdk.raw.ping(port, 2)[1] == dxl.COMM_RX_TIMEOUT  # now at 57600
    assert port.setBaudRate(57600)
    assert ok(ph.ping, port, 2) == (1060, dxl.COMM_SUCCESS, 0)


def test_clear_multi_turn(pty_sdk: Sdk) -> None:
    ph, port = pty_sdk.ph, pty_sdk.port
    assert ph.write4ByteTxRx(port, 1, 44, 1023) == (dxl.COMM_SUCCESS, 0)  # Velocity Limit
    assert ph.write1ByteTxRx(port, 1, 11, 4) == (dxl.COMM_SUCCESS, 0)  # extended position
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (dxl.COMM_SUCCESS, 0)
    assert ph.write4ByteTxRx(port, 1, GOAL, 5000) == (dxl.COMM_SUCCESS, 0)
    assert ph.clearMultiTurn(port, 1) == (dxl.COMM_SUCCESS, 1)  # still moving: Result Fail
    deadline = time.monotonic() + 3.0
    while ph.read1ByteTxRx(port, 1, 122)[0] != 0 and time.monotonic() < deadline:
        time.sleep(0.02)
    assert ph.read4ByteTxRx(port, 1, PRESENT) == (5000, dxl.COMM_SUCCESS, 0)
    assert ph.clearMultiTurn(port, 1) == (dxl.COMM_SUCCESS, 0)
    assert ph.read4ByteTxRx(port, 1, PRESENT) == (5000 - 4096, dxl.COMM_SUCCESS, 0)


@pytest.mark.parametrize(
    ("address", "length", "value", "error", "why"),
    [
        (11, 1, 2, 4, "Operating Mode 2 does not exist: Data Range"),
        (7, 1, 253, 4, "ID 253: Data Range"),
        (GOAL, 2, 100, 5, "2 bytes of a 4-byte item: Data Length"),
        (GOAL, 4, 4500, 6, "goal beyond Max Position Limit 4095: Data Limit"),
        (PRESENT, 4, 0, 7, "Present Position is read-only: Access"),
        (14, 1, 0, 7, "undefined address: Access"),
    ],
)
def test_error_replies(pty_sdk: Sdk, address: int, length: int, value: int, error: int,
                       why: str) -> None:
    ph, port = pty_sdk.ph, pty_sdk.port
    before = bytes(pty_sdk.bus.servo(1).mem)
    data = list((value & 0xFFFFFFFF).to_bytes(4, "little")[:length])
    assert ph.writeTxRx(port, 1, address, length, data) == (dxl.COMM_SUCCESS, error), why
    after = bytes(pty_sdk.bus.servo(1).mem)
    assert after[address : address + length] == before[address : address + length]


def test_unknown_instruction_and_bad_crc_get_error_replies(pty_sdk: Sdk) -> None:
    port, ph = pty_sdk.port, pty_sdk.raw
    for raw, err in (
        (encode(3, 0x33), 2),  # undefined instruction: Instruction Error
        (encode(3, Instruction.PING)[:-1] + b"\x00", 3),  # bad CRC: CRC Error
    ):
        for _ in range(3):
            port.clearPort()
            port.writePort(raw)
            port.setPacketTimeout(11)
            rx, result = ph.rxPacket(port, False)
            if result == dxl.COMM_SUCCESS:
                break
        assert result == dxl.COMM_SUCCESS and rx[4] == 3 and rx[8] == err


def test_status_return_level(pty_sdk: Sdk) -> None:
    ph, raw, port, bus = pty_sdk.ph, pty_sdk.raw, pty_sdk.port, pty_sdk.bus
    # the new level already governs the reply to its own write (unverified on hardware)
    assert raw.write1ByteTxRx(port, 1, 68, 1)[0] == dxl.COMM_RX_TIMEOUT  # reads only
    assert bus.servo(1).read_register("Status Return Level") == 1
    assert raw.write1ByteTxRx(port, 1, LED, 1)[0] == dxl.COMM_RX_TIMEOUT
    assert bus.servo(1).read_register("LED") == 1  # executed, just not answered
    assert ph.read1ByteTxRx(port, 1, LED) == (1, dxl.COMM_SUCCESS, 0)
    assert raw.write1ByteTxRx(port, 1, 68, 0)[0] == dxl.COMM_RX_TIMEOUT  # ping only
    assert raw.read1ByteTxRx(port, 1, LED)[1] == dxl.COMM_RX_TIMEOUT
    assert ph.ping(port, 1) == (1020, dxl.COMM_SUCCESS, 0)


def test_broadcast_write_is_executed_by_all_and_answered_by_none(pty_sdk: Sdk) -> None:
    ph, port, bus = pty_sdk.ph, pty_sdk.port, pty_sdk.bus
    assert ph.write1ByteTxOnly(port, dxl.BROADCAST_ID, LED, 1) == dxl.COMM_SUCCESS
    time.sleep(0.02)
    assert port.getBytesAvailable() == 0
    barrier(pty_sdk)
    assert [bus.servo(i).read_register("LED") for i in IDS] == [1, 1, 1, 1]


def test_client_at_another_baud_gets_silence(pty_sdk: Sdk) -> None:
    port = pty_sdk.port
    assert port.setBaudRate(57600)
    assert pty_sdk.raw.ping(port, 1)[1] == dxl.COMM_RX_TIMEOUT
    assert port.setBaudRate(1_000_000)
    assert pty_sdk.ph.ping(port, 1) == (1020, dxl.COMM_SUCCESS, 0)
    assert pty_sdk.bus.log[-1].name == "PING"


def test_indirect_addresses_map_present_and_goal(pty_sdk: Sdk) -> None:
    ph, port = pty_sdk.ph, pty_sdk.port
    # Indirect Address 1..4 -> Present Position, 5..8 -> Goal Position (XM430: 168.., data 224..)
    for k in range(4):
        assert ph.write2ByteTxRx(port, 1, 168 + 2 * k, PRESENT + k) == (dxl.COMM_SUCCESS, 0)
        assert ph.write2ByteTxRx(port, 1, 176 + 2 * k, GOAL + k) == (dxl.COMM_SUCCESS, 0)
    assert ph.read4ByteTxRx(port, 1, 224) == (1100, dxl.COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (dxl.COMM_SUCCESS, 0)
    assert ph.write4ByteTxRx(port, 1, 228, 1500) == (dxl.COMM_SUCCESS, 0)  # via Indirect Data 5
    assert pty_sdk.bus.servo(1).read_register("Goal Position") == 1500
    # a partial write through the indirect window is still a Data Length Error
    assert ph.write2ByteTxRx(port, 1, 228, 7) == (dxl.COMM_SUCCESS, 5)
    # pointers must stay inside RAM
    assert ph.write2ByteTxRx(port, 1, 168, 10) == (dxl.COMM_SUCCESS, 4)
