"""Wire-timing emulation: replies are scheduled at bytes*10/baud plus the Return Delay Time."""

from __future__ import annotations

import time

import pytest
from simbus_fixtures import IDS, WaitingPort, dxl, make_bus, ok

from sim import SimBus, SimServo
from sim.protocol import Instruction, encode

pytestmark = pytest.mark.timeout(20)


def test_reply_schedule_is_exact_for_a_sync_read() -> None:
    bus = make_bus(baud=1_000_000, wire_timing=True)
    rdt = [0, 10, 250, 0]  # units of 2 us
    for i, r in zip(IDS, rdt):
        bus.servo(i).write_register("Return Delay Time", r)
    req = encode(0xFE, Instruction.SYNC_READ, bytes([132, 0, 4, 0, *IDS]))
    assert len(req) == 14 + 4
    replies = bus.receive(req, 1.0)
    byte = 10 / 1_000_000
    t = 1.0 + len(req) * byte
    expected = []
    for r in rdt:
        t += r * 2e-6 + 15 * byte  # status = 11 + 4 bytes
        expected.append(t)
    assert [rep.at for rep in replies] == pytest.approx(expected, abs=1e-12)
    assert [len(rep.data) for rep in replies] == [15] * 4


def test_back_to_back_packets_queue_on_the_wire() -> None:
    bus = make_bus(baud=57600, wire_timing=True)
    for i in IDS:
        bus.servo(i).write_register("Return Delay Time", 0)
    sync_write = encode(0xFE, Instruction.SYNC_WRITE,
                        bytes([116, 0, 4, 0]) + b"".join(bytes([i, 0, 8, 0, 0]) for i in IDS))
    ping = encode(2, Instruction.PING)
    (reply,) = bus.receive(sync_write + ping, 0.0)
    byte = 10 / 57600
    assert reply.at == pytest.approx((len(sync_write) + len(ping) + 14) * byte)


def test_without_wire_timing_replies_are_immediate() -> None:
    bus = make_bus()
    replies = bus.receive(encode(0xFE, Instruction.PING), 2.5)
    assert [r.at for r in replies] == [2.5] * 4


@pytest.mark.parametrize("transport", ["in-process", "pty"])
def test_sdk_round_trip_takes_at_least_the_wire_time(transport: str) -> None:
    bus = SimBus([SimServo(1, "XM430-W350")], baud=57600, wire_timing=True)
    expected = (10 + 14) * 10 / 57600 + 250 * 2e-6  # ping + status + Return Delay Time
    ph = dxl.PacketHandler(2.0)

    def measure(port: object) -> list[float]:
        # 8 round trips, and more (up to a deadline) until one ran on an unloaded moment: host
        # load only ever adds delay, so the best of them shows the sim's own delay
        out: list[float] = []
        deadline = time.monotonic() + 10.0
        while len(out) < 8 or (min(out) >= expected + 0.010 and time.monotonic() < deadline):
            t0 = time.perf_counter()
            if ph.ping(port, 1)[1] == dxl.COMM_SUCCESS:
                out.append(time.perf_counter() - t0)
            else:  # a host-load timeout: let the reply land, so the next ping flushes it
                landed = time.monotonic() + 5.0
                while port.getBytesAvailable() < 14 and time.monotonic() < landed:
                    time.sleep(0.001)
            assert time.monotonic() < deadline + 5.0, f"only {len(out)} round trips in 10 s"
        return out

    if transport == "pty":
        with bus.serve_pty() as path:
            port = WaitingPort(path)
            assert port.openPort() and port.setBaudRate(57600)
            times = measure(port)
            port.closePort()
    else:
        port = bus.in_process_port()
        port.setBaudRate(57600)
        times = measure(port)
    # never faster than the wire (host load only adds delay, so this holds on any host)...
    assert min(times) >= expected
    # ...and the best round trip is the wire plus little: the delay is the emulated wire, not
    # a fixed slack (a loaded host slows many round trips, not every one for 10 s)
    assert min(times) < expected + 0.010


def test_in_process_port_with_a_clock_drives_motion_and_introspection() -> None:
    now = [10.0]
    bus = SimBus([SimServo(1, "XM430-W350", position=0.0)])
    port = bus.in_process_port(clock=lambda: now[0])
    ph = dxl.PacketHandler(2.0)
    assert ph.write1ByteTxRx(port, 1, 64, 1) == (dxl.COMM_SUCCESS, 0)
    assert ph.write4ByteTxRx(port, 1, 116, 3000) == (dxl.COMM_SUCCESS, 0)
    now[0] += 0.25
    # introspection follows the port's clock without any packet
    assert bus.servo(1).read_register("Present Position") == round(
        0.25 * 350 * 0.229 / 60 * 4096)
    now[0] += 1.0
    assert ph.read4ByteTxRx(port, 1, 132) == (3000, dxl.COMM_SUCCESS, 0)


def test_a_spinning_server_answers_while_busy_and_after_going_idle() -> None:
    from sim.transport import PtyServer

    bus = make_bus(baud=1_000_000, wire_timing=True)
    server = PtyServer(bus, spin_s=0.005)
    path = server.start()
    try:
        port = WaitingPort(path)
        assert port.openPort() and port.setBaudRate(1_000_000)
        ph = dxl.PacketHandler(2.0)
        got = [ok(ph.ping, port, i)[0] for i in IDS]  # back to back: read while spinning
        time.sleep(0.05)  # idle past spin_s: the server blocks in select again...
        got.append(ok(ph.read4ByteTxRx, port, IDS[0], 132)[0])  # ...and still wakes up
        port.closePort()
    finally:
        server.stop()
    assert got[:-1] == [bus.servo(i).read_register("Model Number") for i in IDS]
    assert got[-1] == bus.servo(IDS[0]).read_register("Present Position")
    assert server.error is None


def test_cli_spins_by_default_only_with_wire_timing(monkeypatch: pytest.MonkeyPatch) -> None:
    import sim.cli as cli

    seen: list[float] = []

    class Probe:
        def __init__(self, bus: SimBus, spin_s: float = 0.0) -> None:
            seen.append(spin_s)

        def start(self) -> str:
            raise KeyboardInterrupt  # stop before serving anything

        def stop(self) -> None:
            pass

    monkeypatch.setattr(cli, "PtyServer", Probe)
    for argv in (["--wire-timing"], [], ["--wire-timing", "--spin-ms", "0"], ["--spin-ms", "1.5"]):
        with pytest.raises(KeyboardInterrupt):
            cli.main(argv)
    assert seen == [0.002, 0.0, 0.0, 0.0015]


def test_the_pty_hop_taken_off_is_measured_and_bounded() -> None:
    from sim.transport import MAX_LEAD_S, PtyServer, pty_transfer_s

    hop_in, hop_out = pty_transfer_s()
    assert 0.0 < hop_in and 0.0 < hop_out  # the kernel takes some time each way
    bus = make_bus(baud=1_000_000, wire_timing=True)
    server = PtyServer(bus)
    server.start()
    try:
        assert 0.0 <= server.lead_in_s <= MAX_LEAD_S and 0.0 <= server.lead_out_s <= MAX_LEAD_S
    finally:
        server.stop()
    plain = PtyServer(bus, compensate=False)
    plain.start()
    try:
        assert (plain.lead_in_s, plain.lead_out_s) == (0.0, 0.0)
    finally:
        plain.stop()


def test_replies_already_due_leave_in_one_write_and_later_ones_when_due() -> None:
    from sim.transport import PtyServer
    from sim.wire import Reply

    server = PtyServer(make_bus(), compensate=False)
    writes: list[tuple[float, bytes]] = []
    server._write = lambda data: writes.append((time.monotonic(), data))  # type: ignore[method-assign]
    server._t0 = time.monotonic()  # bus time 0 = now
    now = server.bus_time()
    due = [Reply(now - 0.001, b"a", 1), Reply(now, b"bb", 2), Reply(now + 0.02, b"c", 3),
           Reply(now + 0.02, b"dd", 4)]
    server._send(due)
    # the two already due: one write; the two due 20 ms later: one write, not before then
    assert [d for _, d in writes] == [b"abb", b"cdd"]
    assert writes[1][0] >= server._t0 + now + 0.02
