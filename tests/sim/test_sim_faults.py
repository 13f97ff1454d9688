"""Fault injection and health registers through the real SDK: the paths a bridge must survive."""

from __future__ import annotations

import threading
import time

import pytest
from simbus_fixtures import IDS, Sdk, dxl, make_bus, ok, settle

from sim import (
    ClearFaults,
    CorruptCrc,
    DropReplies,
    HardwareFault,
    LateReplies,
    Silent,
    SimBus,
    SimServo,
    parse_fault,
)

pytestmark = pytest.mark.timeout(20)

GOAL, PRESENT, TORQUE, LED = 116, 132, 64, 65


def test_silent_servo_executes_but_never_answers(pty_sdk: Sdk) -> None:
    pty_sdk.bus.inject(2, Silent())
    assert pty_sdk.raw.ping(pty_sdk.port, 2)[1] == dxl.COMM_RX_TIMEOUT
    assert pty_sdk.raw.write1ByteTxRx(pty_sdk.port, 2, LED, 1)[0] == dxl.COMM_RX_TIMEOUT
    # executed, though never answered: the SDK gives up after ~34 ms whether or not the server
    # thread has taken the packet yet (a loaded host may starve it longer), so wait for the sim
    deadline = time.monotonic() + 10.0
    while pty_sdk.bus.servo(2).read_register("LED") != 1 and time.monotonic() < deadline:
        time.sleep(0.005)
    assert pty_sdk.bus.servo(2).read_register("LED") == 1
    pty_sdk.bus.inject(2, ClearFaults())
    assert pty_sdk.ph.ping(pty_sdk.port, 2)[1] == dxl.COMM_SUCCESS


def test_drop_next_n_replies(pty_sdk: Sdk) -> None:
    pty_sdk.bus.inject(1, DropReplies(2))
    results = [pty_sdk.raw.ping(pty_sdk.port, 1)[1] for _ in range(2)]
    assert results == [dxl.COMM_RX_TIMEOUT] * 2
    assert pty_sdk.ph.ping(pty_sdk.port, 1) == (1020, dxl.COMM_SUCCESS, 0)


def test_late_reply_within_and_beyond_the_sdk_timeout(pty_sdk: Sdk) -> None:
    port, raw, bus = pty_sdk.port, pty_sdk.raw, pty_sdk.bus
    # the SDK's own wait for a ping's status: 11 bytes at 10 us + 2 x 16 ms latency + 2 ms
    sdk_timeout = (11 * 10 / 1_000_000 + 0.034)
    bus.inject(1, LateReplies(0.010))  # every reply 10 ms late: still inside the ~34 ms
    t0 = time.monotonic()
    assert ok(raw.ping, port, 1, attempts=10) == (1020, dxl.COMM_SUCCESS, 0)
    assert time.monotonic() - t0 >= 0.010
    settle(port)  # a try that timed out under host load leaves a reply in flight
    late = 30 * sdk_timeout  # far later than the SDK waits, even on a starved host
    bus.inject(1, LateReplies(late, count=1))
    t0 = time.monotonic()
    assert raw.ping(port, 1)[1] == dxl.COMM_RX_TIMEOUT  # the SDK gives up after ~34 ms
    assert time.monotonic() - t0 < late  # ...before the late status arrives
    assert port.packet_timeout == 0  # it gave up on its timeout (the SDK zeroes it then)
    # the late status does arrive, and the next transaction flushes it (a stale ping status
    # would otherwise be taken as the read's answer: wrong data)
    deadline = time.monotonic() + late + 5.0
    while port.getBytesAvailable() < 14 and time.monotonic() < deadline:
        time.sleep(0.005)
    assert port.getBytesAvailable() == 14  # the whole ping status, arrived late
    bus.inject(1, ClearFaults())
    assert pty_sdk.ph.read4ByteTxRx(port, 1, PRESENT) == (1100, dxl.COMM_SUCCESS, 0)


# CRC detection is protocol behaviour, not wall-clock timing: over the in-process port the
# reply is readable at once (no server thread the host may starve), and "at once" is checked
# as "the SDK never reached its timeout", which the SDK records by zeroing packet_timeout.
def test_corrupt_crc_is_reported_at_once_and_the_port_stays_usable(inproc_sdk: Sdk) -> None:
    inproc_sdk.bus.inject(3, CorruptCrc(1))
    _, result, _ = inproc_sdk.raw.read4ByteTxRx(inproc_sdk.port, 3, PRESENT)
    assert result == dxl.COMM_RX_CORRUPT
    assert inproc_sdk.port.packet_timeout > 0  # found at once, not at the SDK's ~34 ms timeout
    assert inproc_sdk.raw.read4ByteTxRx(inproc_sdk.port, 3, PRESENT) == (
        1300, dxl.COMM_SUCCESS, 0)


def test_corrupt_crc_fails_a_sync_read(inproc_sdk: Sdk) -> None:
    sr = dxl.GroupSyncRead(inproc_sdk.port, inproc_sdk.raw, PRESENT, 4)
    for i in IDS:
        sr.addParam(i)
    inproc_sdk.bus.inject(4, CorruptCrc(1))
    assert sr.txRxPacket() == dxl.COMM_RX_CORRUPT
    assert inproc_sdk.port.packet_timeout > 0  # the corrupt packet, not a timeout
    assert sr.txRxPacket() == dxl.COMM_SUCCESS
    assert [sr.getData(i, PRESENT, 4) for i in IDS] == [1100, 1200, 1300, 1400]


def test_overload_shuts_down_and_only_reboot_clears_it(pty_sdk: Sdk) -> None:
    ph, port, bus = pty_sdk.ph, pty_sdk.port, pty_sdk.bus
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (dxl.COMM_SUCCESS, 0)
    bus.inject(1, HardwareFault(0x20))
    assert ph.ping(port, 1) == (1020, dxl.COMM_SUCCESS, 0x80)
    assert ph.read1ByteTxRx(port, 1, TORQUE) == (0, dxl.COMM_SUCCESS, 0x80)
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (dxl.COMM_SUCCESS, 0x80)
    assert ph.read1ByteTxRx(port, 1, TORQUE) == (0, dxl.COMM_SUCCESS, 0x80)  # stays off
    assert ph.write1ByteTxRx(port, 1, LED, 0) == (dxl.COMM_SUCCESS, 0x80)
    assert ph.reboot(port, 1)[0] == dxl.COMM_SUCCESS
    assert ph.read1ByteTxRx(port, 1, 70) == (0, dxl.COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (dxl.COMM_SUCCESS, 0)


def test_overheating_and_undervoltage(bus: SimBus) -> None:
    s = bus.servo(1)  # XM430: Temperature Limit 80, Shutdown 52 (overheat, shock, overload)
    s.write_register("Torque Enable", 1)
    s.set_input_voltage(8.0)  # below Min Voltage Limit 9.5 V: alert, but not in Shutdown
    assert s.read_register("Hardware Error Status") == 0x01
    assert s.read_register("Present Input Voltage") == 80
    assert s.read_register("Torque Enable") == 1
    s.set_temperature(85)
    assert s.read_register("Present Temperature") == 85
    assert s.read_register("Hardware Error Status") == 0x05
    assert s.read_register("Torque Enable") == 0


def test_unplug_mid_stream_and_replug(pty_sdk: Sdk) -> None:
    ph, port, bus = pty_sdk.ph, pty_sdk.port, pty_sdk.bus
    assert ph.write1ByteTxRx(port, 3, TORQUE, 1) == (dxl.COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 3, LED, 1) == (dxl.COMM_SUCCESS, 0)
    sr = dxl.GroupSyncRead(port, pty_sdk.raw, PRESENT, 4)
    for i in IDS:
        sr.addParam(i)
    assert ok(sr.txRxPacket) == dxl.COMM_SUCCESS
    bus.unplug(3)
    assert sr.txRxPacket() == dxl.COMM_RX_TIMEOUT
    assert pty_sdk.raw.ping(port, 3)[1] == dxl.COMM_RX_TIMEOUT
    bus.replug(3)
    assert ok(sr.txRxPacket) == dxl.COMM_SUCCESS
    assert sr.getData(3, PRESENT, 4) == 1300
    # power cycle: RAM back to defaults
    assert ph.read1ByteTxRx(port, 3, TORQUE) == (0, dxl.COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 3, LED) == (0, dxl.COMM_SUCCESS, 0)


def test_boot_time_keeps_a_rebooted_servo_deaf() -> None:
    bus = SimBus([SimServo(1)], boot_time_s=0.5)
    port = bus.in_process_port()
    ph = dxl.PacketHandler(2.0)
    assert ph.reboot(port, 1) == (dxl.COMM_SUCCESS, 0)
    assert ph.ping(port, 1)[1] == dxl.COMM_RX_TIMEOUT
    bus.advance(0.5)
    assert ph.ping(port, 1)[1] == dxl.COMM_SUCCESS


def test_bus_watchdog_stops_the_servo_and_blocks_goals_until_cleared() -> None:
    bus = make_bus()
    port = bus.in_process_port()
    ph = dxl.PacketHandler(2.0)
    assert ph.write1ByteTxRx(port, 1, 98, 5) == (dxl.COMM_SUCCESS, 0)  # 5 x 20 ms
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (dxl.COMM_SUCCESS, 0)
    assert ph.write4ByteTxRx(port, 1, GOAL, 4000) == (dxl.COMM_SUCCESS, 0)
    bus.advance(0.09)  # packets within 100 ms keep it alive
    pos_alive = ph.read4ByteTxRx(port, 1, PRESENT)[0]
    assert 1100 < pos_alive < 4000
    bus.advance(0.15)  # silence > 100 ms: stop at the moment it fired
    pos1 = ph.read4ByteTxRx(port, 1, PRESENT)[0]
    bus.advance(0.5)
    assert ph.read4ByteTxRx(port, 1, PRESENT)[0] == pos1 < 4000
    assert ph.read1ByteTxRx(port, 1, 98) == (0xFF, dxl.COMM_SUCCESS, 0)  # reads -1
    assert ph.write4ByteTxRx(port, 1, GOAL, 3000) == (dxl.COMM_SUCCESS, 4)  # Data Range
    assert ph.write1ByteTxRx(port, 1, 98, 0) == (dxl.COMM_SUCCESS, 0)
    assert ph.write4ByteTxRx(port, 1, GOAL, 3000) == (dxl.COMM_SUCCESS, 0)
    bus.advance(2.0)
    assert ph.read4ByteTxRx(port, 1, PRESENT)[0] == 3000


def test_the_watchdog_counts_silence_the_sim_saw_not_a_stall_of_its_own(pty_sdk: Sdk) -> None:
    """A real servo hears every byte when it is sent. A pty sim that is not scheduled for a
    while reads a queue of packets late: the host was not silent, so its Bus Watchdog must not
    fire; a silence the running sim sees still fires it."""
    port, ph, bus = pty_sdk.port, pty_sdk.ph, pty_sdk.bus
    assert ok(ph.write1ByteTxRx, port, 1, 98, 15) == (dxl.COMM_SUCCESS, 0)  # 15 x 20 = 300 ms
    assert ok(ph.write1ByteTxRx, port, 1, TORQUE, 1) == (dxl.COMM_SUCCESS, 0)
    stall, real = threading.Event(), bus.receive

    def receive(data: bytes, t: float, client_baud: int | None = None) -> list:  # type: ignore[type-arg]
        if stall.is_set():  # the serving thread not scheduled for 0.6 s
            stall.clear()
            time.sleep(0.6)
        return real(data, t, client_baud)

    bus.receive = receive  # type: ignore[method-assign]
    stall.set()
    t0 = time.monotonic()
    while time.monotonic() - t0 < 0.9:  # the host writes every 20 ms, stall or not
        ph.write1ByteTxOnly(port, 1, LED, 1)
        time.sleep(0.02)
    settle(port)
    assert not stall.is_set()
    servo = bus.servo(1)
    assert servo.read_register("Bus Watchdog") == 15 and servo.torque_on
    time.sleep(0.6)  # now a silence, seen: fired
    deadline = time.monotonic() + 10.0
    while servo.read_register("Bus Watchdog") != 0xFF and time.monotonic() < deadline:
        time.sleep(0.01)
    assert servo.read_register("Bus Watchdog") == 0xFF


def test_parse_fault_cli_forms() -> None:
    assert parse_fault("2:drop:5") == (2, DropReplies(5))
    assert parse_fault("1:late:0.05") == (1, LateReplies(0.05))
    assert parse_fault("3:hwerror:0x24") == (3, HardwareFault(0x24))
    with pytest.raises(ValueError, match=r"bad fault '2:explode': expected ID:KIND\[:ARG\]"):
        parse_fault("2:explode")
    with pytest.raises(ValueError, match="bad fault 'x:drop'"):
        parse_fault("x:drop")


def test_log_records_every_instruction_per_servo(bus: SimBus) -> None:
    port = bus.in_process_port()
    ph = dxl.PacketHandler(2.0)
    sw = dxl.GroupSyncWrite(port, ph, GOAL, 4)
    for i in IDS:
        sw.addParam(i, list((1500 + i).to_bytes(4, "little")))
    assert sw.txPacket() == dxl.COMM_SUCCESS
    bus.advance(0.25)
    assert ph.read1ByteTxRx(port, 2, LED) == (0, dxl.COMM_SUCCESS, 0)
    entries = bus.log_entries()
    sync = [e for e in entries if e.name == "SYNC_WRITE"]
    assert [(e.servo_id, e.address, e.length, e.value) for e in sync] == [
        (i, GOAL, 4, 1500 + i) for i in IDS]
    read = entries[-1]
    assert (read.time, read.instruction, read.servo_id, read.address, read.length) == (
        0.25, 2, 2, LED, 1)
    assert tuple(sync[0].data) == (1501 & 0xFF, 1501 >> 8, 0, 0)


def test_log_since_counts_past_the_limit() -> None:
    bus = SimBus([SimServo(1)], log_limit=5)
    port = bus.in_process_port()
    ph = dxl.PacketHandler(2.0)
    for _ in range(4):
        ph.ping(port, 1)
    mark = bus.log_count
    assert mark == 4
    for k in range(3):
        ph.write1ByteTxRx(port, 1, LED, k % 2)
    assert [e.value for e in bus.log_since(mark)] == [0, 1, 0]
    assert len(bus.log) == 5 and bus.log_count == 7
    with pytest.raises(LookupError, match="2 log entries after #0 were dropped"):
        bus.log_since(0)


def test_a_hot_servo_is_still_hot_after_reboot() -> None:
    s = SimServo(1, "XM430-W350")
    s.set_temperature(85)
    s.reboot()
    assert s.read_register("Present Temperature") == 85
    assert s.read_register("Hardware Error Status") == 0x04  # raised again at once
    s.set_temperature(40)
    s.reboot()
    assert s.read_register("Hardware Error Status") == 0
    assert s.read_register("Present Input Voltage") == 120
