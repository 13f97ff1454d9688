"""ROBOTIS's own Protocol 2.0 examples (DynamixelSDK python/tests/protocol2_0 and the
e-Manual's "Sample Code" pages) run with the real dynamixel-sdk against the sim over a pty.

Each test follows its example's sequence of calls, with the example's addresses and values
for an X-series servo at the factory settings (ID 1, 57600 baud), the keyboard replaced by
the condition the user waits for. Where the example only prints a result, the test asserts
what a real servo answers. Reads that poll a moving servo tolerate a timed-out try, as the
examples do (they print the error and read again); every final state is asserted exactly.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import pytest
from simbus_fixtures import WaitingPort, dxl, ok, settle

from sim import SimBus, SimServo
from sim import faults as F

pytestmark = pytest.mark.timeout(40)

BAUDRATE = 57600  # factory default (Baud Rate register 1)
ADDR_OPERATING_MODE, ADDR_TORQUE_ENABLE, ADDR_LED = 11, 64, 65
ADDR_GOAL_POSITION, ADDR_MOVING, ADDR_PRESENT_POSITION = 116, 122, 132
ADDR_BAUD_RATE = 8
ADDR_INDIRECT_ADDRESS_FOR_WRITE, ADDR_INDIRECT_ADDRESS_FOR_READ = 168, 178
ADDR_INDIRECT_DATA_FOR_WRITE, ADDR_INDIRECT_DATA_FOR_READ = 224, 229
DXL_MINIMUM_POSITION_VALUE, DXL_MAXIMUM_POSITION_VALUE = 0, 4095
DXL_MOVING_STATUS_THRESHOLD = 20
EXT_POSITION_CONTROL_MODE = 4
MAX_POSITION_VALUE = 1048575  # clear_multi_turn's far goal
OK = (dxl.COMM_SUCCESS, 0)
DEADLINE_S = 15.0  # generous: the moves take < 1 s; only a stalled host gets near it


class Example:
    """Port and packet handler opened the way every example opens them."""

    def __init__(self, bus: SimBus, path: str) -> None:
        self.bus = bus
        self.port = WaitingPort(path)
        assert self.port.openPort()
        assert self.port.setBaudRate(BAUDRATE)
        self.ph = dxl.PacketHandler(2.0)

    def write(self, size: int, sid: int, address: int, value: int) -> tuple[int, int]:
        """A ``write{size}ByteTxRx``, tried again after a timeout (the host may stall)."""
        fn = getattr(self.ph, f"write{size}ByteTxRx")
        for _ in range(3):
            out = fn(self.port, sid, address, value)
            if out[0] == dxl.COMM_SUCCESS:
                return out
            settle(self.port)
        return out

    def read(self, size: int, sid: int, address: int) -> tuple[int, int, int]:
        fn = getattr(self.ph, f"read{size}ByteTxRx")
        for _ in range(3):
            out = fn(self.port, sid, address)
            if out[1] == dxl.COMM_SUCCESS:
                return out
            settle(self.port)
        return out

    def again(self, name: str, *args: int) -> tuple[int, int]:
        """``ph.<name>(port, *args)`` for an instruction that is safe to repeat (Clear on a
        cleared servo, Reboot), tried again after a timeout."""
        fn = getattr(self.ph, name)
        for _ in range(3):
            out = fn(self.port, *args)
            if out[0] == dxl.COMM_SUCCESS:
                return out
            settle(self.port)
        return out

    def present(self, sid: int = 1) -> int:
        value, result, error = self.read(4, sid, ADDR_PRESENT_POSITION)
        assert (result, error) == OK
        return signed(value)


def signed(value: int) -> int:
    return value - (1 << 32) if value & 0x80000000 else value


@pytest.fixture
def example() -> Iterator[Example]:
    bus = SimBus([SimServo(1, "XM430-W350"), SimServo(2, "XL430-W250", position=1000.0)],
                 baud=BAUDRATE)
    with bus.serve_pty() as path:
        ex = Example(bus, path)
        try:
            yield ex
        finally:
            ex.port.closePort()


def wait_until_reached(ex: Example, goal: int, sid: int = 1) -> list[int]:
    """read_write's inner loop: read Present Position until within the threshold of goal."""
    seen: list[int] = []
    deadline = time.monotonic() + DEADLINE_S
    while time.monotonic() < deadline:
        value, result, error = ex.ph.read4ByteTxRx(ex.port, sid, ADDR_PRESENT_POSITION)
        if result != dxl.COMM_SUCCESS:
            settle(ex.port)
            continue
        assert error == 0
        seen.append(signed(value))
        if abs(goal - seen[-1]) <= DXL_MOVING_STATUS_THRESHOLD:
            return seen
    raise AssertionError(f"servo {sid} never reached {goal}: last readings {seen[-5:]}")


def test_ping_example(example: Example) -> None:
    assert ok(example.ph.ping, example.port, 1) == (1020, *OK)  # XM430-W350 model number
    assert ok(example.ph.ping, example.port, 2) == (1060, *OK)  # XL430-W250


def test_broadcast_ping_example(example: Example) -> None:
    found, result = example.ph.broadcastPing(example.port)
    assert result == dxl.COMM_SUCCESS
    assert found == {1: [1020, 48], 2: [1060, 48]}  # [model number, firmware version]


def test_read_write_example(example: Example) -> None:
    ex = example
    assert ex.write(1, 1, ADDR_TORQUE_ENABLE, 1) == OK
    for goal in (DXL_MINIMUM_POSITION_VALUE, DXL_MAXIMUM_POSITION_VALUE):
        start = ex.present()
        assert ex.write(4, 1, ADDR_GOAL_POSITION, goal) == OK
        seen = wait_until_reached(ex, goal)
        # "reached" is within the example's threshold (20 ticks), where the servo may still be
        # braking from the last move: it may first coast on a few ticks, as a real servo's
        # profile does; from then on it travels toward the goal, never away from it
        toward = [(b - a) * (goal - start) for a, b in zip([start, *seen], seen)]
        first = next((k for k, s in enumerate(toward) if s > 0), len(toward))
        coast = max((abs(p - start) for p in seen[:first]), default=0)
        assert coast <= DXL_MOVING_STATUS_THRESHOLD, seen
        assert all(s >= 0 for s in toward[first:]), seen
    time.sleep(0.05)
    assert ex.present() == DXL_MAXIMUM_POSITION_VALUE  # settles on the goal itself
    assert ex.write(1, 1, ADDR_TORQUE_ENABLE, 0) == OK
    assert ex.bus.servo(1).torque_on is False


def test_sync_read_write_example(example: Example) -> None:
    ex = example
    ids = (1, 2)
    for sid in ids:
        assert ex.write(1, sid, ADDR_TORQUE_ENABLE, 1) == OK
    sync_write = dxl.GroupSyncWrite(ex.port, ex.ph, ADDR_GOAL_POSITION, 4)
    sync_read = dxl.GroupSyncRead(ex.port, ex.ph, ADDR_PRESENT_POSITION, 4)
    for sid in ids:
        assert sync_read.addParam(sid)
    for goal in (DXL_MINIMUM_POSITION_VALUE, DXL_MAXIMUM_POSITION_VALUE):
        for sid in ids:
            assert sync_write.addParam(sid, list(goal.to_bytes(4, "little")))
        assert sync_write.txPacket() == dxl.COMM_SUCCESS
        sync_write.clearParam()
        deadline = time.monotonic() + DEADLINE_S
        present: dict[int, int] = {}
        while time.monotonic() < deadline:
            if sync_read.txRxPacket() != dxl.COMM_SUCCESS:
                settle(ex.port)
                continue
            assert all(sync_read.isAvailable(sid, ADDR_PRESENT_POSITION, 4) for sid in ids)
            present = {sid: signed(sync_read.getData(sid, ADDR_PRESENT_POSITION, 4))
                       for sid in ids}
            if all(abs(goal - p) <= DXL_MOVING_STATUS_THRESHOLD for p in present.values()):
                break
        else:
            raise AssertionError(f"goal {goal} not reached: {present}")
        assert [ex.bus.servo(sid).read_register("Goal Position") for sid in ids] == [goal] * 2


def test_bulk_read_write_example(example: Example) -> None:
    ex = example
    for sid in (1, 2):
        assert ex.write(1, sid, ADDR_TORQUE_ENABLE, 1) == OK
    bulk_write = dxl.GroupBulkWrite(ex.port, ex.ph)
    bulk_read = dxl.GroupBulkRead(ex.port, ex.ph)
    assert bulk_read.addParam(1, ADDR_PRESENT_POSITION, 4)
    assert bulk_read.addParam(2, ADDR_LED, 1)
    for goal, led in ((DXL_MINIMUM_POSITION_VALUE, 0), (DXL_MAXIMUM_POSITION_VALUE, 1)):
        assert bulk_write.addParam(1, ADDR_GOAL_POSITION, 4, list(goal.to_bytes(4, "little")))
        assert bulk_write.addParam(2, ADDR_LED, 1, [led])
        assert bulk_write.txPacket() == dxl.COMM_SUCCESS
        bulk_write.clearParam()
        deadline = time.monotonic() + DEADLINE_S
        position = led_read = None
        while time.monotonic() < deadline:
            if bulk_read.txRxPacket() != dxl.COMM_SUCCESS:
                settle(ex.port)
                continue
            assert bulk_read.isAvailable(1, ADDR_PRESENT_POSITION, 4)
            assert bulk_read.isAvailable(2, ADDR_LED, 1)
            position = signed(bulk_read.getData(1, ADDR_PRESENT_POSITION, 4))
            led_read = bulk_read.getData(2, ADDR_LED, 1)
            assert led_read == led  # written in the same packet as the goal
            if abs(goal - position) <= DXL_MOVING_STATUS_THRESHOLD:
                break
        else:
            raise AssertionError(f"goal {goal} not reached: {position}")
    assert ex.bus.servo(2).read_register("Goal Position") == 1000  # servo 2 was not told to move


@pytest.fixture
def example_1m() -> Iterator[Example]:
    """The DynamixelSDK's own tests/protocol2_0 (fast sync/bulk read) run at 1 Mbps."""
    bus = SimBus([SimServo(1, "XM430-W350"), SimServo(2, "XL430-W250", position=1000.0)],
                 baud=1_000_000)
    with bus.serve_pty() as path:
        ex = Example(bus, path)
        assert ex.port.setBaudRate(1_000_000)
        try:
            yield ex
        finally:
            ex.port.closePort()


def test_fast_sync_read_example(example_1m: Example) -> None:
    ex = example_1m
    for sid in (1, 2):
        assert ex.write(1, sid, ADDR_TORQUE_ENABLE, 1) == OK
    sync_write = dxl.GroupSyncWrite(ex.port, ex.ph, ADDR_GOAL_POSITION, 4)
    sync_read = dxl.GroupSyncRead(ex.port, ex.ph, ADDR_PRESENT_POSITION, 4)
    assert sync_read.addParam(1) and sync_read.addParam(2)
    for goal in (DXL_MINIMUM_POSITION_VALUE, DXL_MAXIMUM_POSITION_VALUE):
        for sid in (1, 2):
            assert sync_write.addParam(sid, list(goal.to_bytes(4, "little")))
        assert sync_write.txPacket() == dxl.COMM_SUCCESS
        sync_write.clearParam()
        deadline = time.monotonic() + DEADLINE_S
        present: dict[int, int] = {}
        while time.monotonic() < deadline:
            if sync_read.fastSyncRead() != dxl.COMM_SUCCESS:
                settle(ex.port)
                continue
            assert all(sync_read.isAvailable(sid, ADDR_PRESENT_POSITION, 4) for sid in (1, 2))
            present = {sid: signed(sync_read.getData(sid, ADDR_PRESENT_POSITION, 4))
                       for sid in (1, 2)}
            # the example stops once either servo is within the threshold; the test waits
            # for both, which is where either would end up
            if all(abs(goal - p) <= DXL_MOVING_STATUS_THRESHOLD for p in present.values()):
                break
        else:
            raise AssertionError(f"goal {goal} not reached: {present}")
    names = {e.name for e in ex.bus.log_entries()}
    assert "FAST_SYNC_READ" in names and "SYNC_READ" not in names


def test_fast_bulk_read_example(example_1m: Example) -> None:
    ex = example_1m
    for sid in (1, 2):
        assert ex.write(1, sid, ADDR_TORQUE_ENABLE, 1) == OK
    bulk_write = dxl.GroupBulkWrite(ex.port, ex.ph)
    bulk_read = dxl.GroupBulkRead(ex.port, ex.ph)
    assert bulk_read.addParam(1, ADDR_PRESENT_POSITION, 4)
    assert bulk_read.addParam(2, ADDR_LED, 1)
    for goal, led in ((DXL_MINIMUM_POSITION_VALUE, 0), (DXL_MAXIMUM_POSITION_VALUE, 1)):
        assert bulk_write.addParam(1, ADDR_GOAL_POSITION, 4, list(goal.to_bytes(4, "little")))
        assert bulk_write.addParam(2, ADDR_LED, 1, [led])
        assert bulk_write.txPacket() == dxl.COMM_SUCCESS
        bulk_write.clearParam()
        deadline = time.monotonic() + DEADLINE_S
        position = None
        while time.monotonic() < deadline:
            if bulk_read.fastBulkRead() != dxl.COMM_SUCCESS:
                settle(ex.port)
                continue
            assert bulk_read.isAvailable(1, ADDR_PRESENT_POSITION, 4)
            assert bulk_read.isAvailable(2, ADDR_LED, 1)
            position = signed(bulk_read.getData(1, ADDR_PRESENT_POSITION, 4))
            assert bulk_read.getData(2, ADDR_LED, 1) == led
            if abs(goal - position) <= DXL_MOVING_STATUS_THRESHOLD:
                break
        else:
            raise AssertionError(f"goal {goal} not reached: {position}")
    assert "FAST_BULK_READ" in {e.name for e in ex.bus.log_entries()}


def test_indirect_address_example(example: Example) -> None:
    ex = example
    assert ex.write(1, 1, ADDR_TORQUE_ENABLE, 0) == OK
    # Indirect Data 1..5 <- Goal Position (4 bytes) and LED; 6..10 -> Present Position, Moving
    for k, target in enumerate([ADDR_GOAL_POSITION + i for i in range(4)] + [ADDR_LED]):
        assert ex.write(2, 1, ADDR_INDIRECT_ADDRESS_FOR_WRITE + 2 * k, target) == OK
    for k, target in enumerate([ADDR_PRESENT_POSITION + i for i in range(4)] + [ADDR_MOVING]):
        assert ex.write(2, 1, ADDR_INDIRECT_ADDRESS_FOR_READ + 2 * k, target) == OK
    assert ex.write(1, 1, ADDR_TORQUE_ENABLE, 1) == OK
    sync_write = dxl.GroupSyncWrite(ex.port, ex.ph, ADDR_INDIRECT_DATA_FOR_WRITE, 5)
    sync_read = dxl.GroupSyncRead(ex.port, ex.ph, ADDR_INDIRECT_DATA_FOR_READ, 5)
    assert sync_read.addParam(1)
    servo = ex.bus.servo(1)
    for goal, led in ((DXL_MINIMUM_POSITION_VALUE, 0), (DXL_MAXIMUM_POSITION_VALUE, 1)):
        assert sync_write.addParam(1, [*goal.to_bytes(4, "little"), led])
        assert sync_write.txPacket() == dxl.COMM_SUCCESS
        sync_write.clearParam()
        saw_moving = False
        deadline = time.monotonic() + DEADLINE_S
        position = None
        while time.monotonic() < deadline:
            if sync_read.txRxPacket() != dxl.COMM_SUCCESS:
                settle(ex.port)
                continue
            assert sync_read.isAvailable(1, ADDR_INDIRECT_DATA_FOR_READ, 4)
            assert sync_read.isAvailable(1, ADDR_INDIRECT_DATA_FOR_READ + 4, 1)
            position = signed(sync_read.getData(1, ADDR_INDIRECT_DATA_FOR_READ, 4))
            moving = sync_read.getData(1, ADDR_INDIRECT_DATA_FOR_READ + 4, 1)
            saw_moving |= moving == 1
            if abs(goal - position) <= DXL_MOVING_STATUS_THRESHOLD:
                break
        else:
            raise AssertionError(f"goal {goal} not reached: {position}")
        assert saw_moving  # Moving, read through the indirect window, was 1 on the way
        assert (servo.read_register("Goal Position"), servo.read_register("LED")) == (goal, led)


def test_reboot_example(example: Example) -> None:
    ex = example
    assert ex.write(1, 1, ADDR_LED, 1) == OK
    assert ex.write(1, 1, ADDR_TORQUE_ENABLE, 1) == OK
    assert ex.again("reboot", 1) == OK
    # RAM back to its defaults: torque off, LED off
    assert ex.read(1, 1, ADDR_TORQUE_ENABLE) == (0, *OK)
    assert ex.read(1, 1, ADDR_LED) == (0, *OK)


@pytest.mark.parametrize("lost", [None, "reset", "baud"])
def test_factory_reset_example(lost: str | None) -> None:
    # lost: the status of the Factory Reset or of the Baud Rate write never arrives (what a
    # starved host sees as a timeout), so the look-before-resending path below runs for real.
    # the example starts from a servo at 1 Mbps (Baud Rate 3) whose ID is 1, resets all but the
    # ID (0x01), waits, finds it at the factory 57600, and writes the old baud rate back
    servo = SimServo(1, "XM430-W350")
    bus = SimBus([servo], baud=1_000_000, boot_time_s=0.2)
    servo.write_register("Return Delay Time", 0)  # an EEPROM setting the reset restores
    with bus.serve_pty() as path:
        port = WaitingPort(path)
        assert port.openPort() and port.setBaudRate(1_000_000)
        ex = Example.__new__(Example)
        ex.bus, ex.port, ex.ph = bus, port, dxl.PacketHandler(2.0)
        try:
            assert ex.read(1, 1, ADDR_BAUD_RATE) == (3, *OK)
            # Factory Reset and a Baud Rate write are not safe to repeat blindly: each moves the
            # servo to another rate, so a retry at the old rate is never heard. When the status
            # timed out (a starved host), the test does what a user does: look for the servo at
            # the new rate, and only send again if it is still at the old one.
            if lost == "reset":
                bus.inject(1, F.DropReplies(1))
            for _ in range(3):
                assert port.setBaudRate(1_000_000)
                if ex.ph.factoryReset(port, 1, 0x01) == OK:
                    time.sleep(0.5)  # the example waits for the reset (the servo reboots)
                    break
                time.sleep(0.5)
                assert port.setBaudRate(57600)
                if ex.read(1, 1, ADDR_BAUD_RATE) == (1, *OK):
                    break  # the reset happened; only its status was late
            assert port.setBaudRate(57600)  # FACTORYRST_DEFAULTBAUDRATE
            assert ex.read(1, 1, ADDR_BAUD_RATE) == (1, *OK)
            assert ex.read(1, 1, 9) == (250, *OK)  # Return Delay Time back to the factory 250
            if lost == "baud":
                bus.inject(1, F.DropReplies(1))
            for _ in range(3):
                assert port.setBaudRate(57600)
                result, error = ex.ph.write1ByteTxRx(port, 1, ADDR_BAUD_RATE, 3)  # NEW_BAUDNUM
                assert port.setBaudRate(1_000_000)  # back to 1 Mbps
                if (result, error) == OK:
                    break
                settle(port)
                if ex.read(1, 1, ADDR_BAUD_RATE) == (3, *OK):
                    break  # the write took; only its status was late
            assert ex.read(1, 1, ADDR_BAUD_RATE) == (3, *OK)
        finally:
            port.closePort()


def test_clear_multi_turn_example(example: Example) -> None:
    ex = example
    assert ex.write(1, 1, ADDR_OPERATING_MODE, EXT_POSITION_CONTROL_MODE) == OK
    assert ex.write(1, 1, ADDR_TORQUE_ENABLE, 1) == OK
    assert ex.write(4, 1, ADDR_GOAL_POSITION, MAX_POSITION_VALUE) == OK
    # the user presses SPACE once the servo has turned past a full turn
    deadline = time.monotonic() + DEADLINE_S
    present = ex.present()
    while present < 2048 + 4096 + 500 and time.monotonic() < deadline:
        present = ex.present()
    assert present > 4096
    # "Write the present position to the goal position to stop moving", wait, then Clear
    assert ex.write(4, 1, ADDR_GOAL_POSITION, present) == OK
    time.sleep(0.3)
    assert ex.again("clearMultiTurn", 1) == OK
    assert ex.present() == present % 4096  # "Present Position has been reset"
    assert ex.bus.servo(1).read_register("Goal Position") == present % 4096
    time.sleep(0.1)
    assert ex.present() == present % 4096  # and it stays there: nothing turns a full turn back
    assert ex.write(1, 1, ADDR_TORQUE_ENABLE, 0) == OK


def test_clear_multi_turn_right_after_the_stop_goal_in_process() -> None:
    # with the in-process port time moves only when told: the goal written is exactly where the
    # servo is, so it is stopped at once and the Clear applies (Result Fail before the fix)
    bus = SimBus([SimServo(1, "XM430-W350")], baud=BAUDRATE)
    port = bus.in_process_port()
    assert port.openPort()
    ph = dxl.PacketHandler(2.0)
    assert ph.write1ByteTxRx(port, 1, ADDR_OPERATING_MODE, EXT_POSITION_CONTROL_MODE) == OK
    assert ph.write1ByteTxRx(port, 1, ADDR_TORQUE_ENABLE, 1) == OK
    assert ph.write4ByteTxRx(port, 1, ADDR_GOAL_POSITION, MAX_POSITION_VALUE) == OK
    bus.advance(1.0)  # 350 x 0.229 rpm = 5471.6 ticks/s: 2048 -> 7519.6
    present, result, error = ph.read4ByteTxRx(port, 1, ADDR_PRESENT_POSITION)
    assert (present, result, error) == (7520, *OK)
    assert ph.clearMultiTurn(port, 1) == (dxl.COMM_SUCCESS, 1)  # in motion: Result Fail
    assert ph.read4ByteTxRx(port, 1, ADDR_PRESENT_POSITION) == (7520, *OK)  # not cleared
    assert ph.write4ByteTxRx(port, 1, ADDR_GOAL_POSITION, present) == OK
    assert ph.read1ByteTxRx(port, 1, ADDR_MOVING) == (0, *OK)
    assert ph.clearMultiTurn(port, 1) == OK
    assert ph.read4ByteTxRx(port, 1, ADDR_PRESENT_POSITION) == (7520 - 4096, *OK)
    bus.advance(1.0)
    assert ph.read4ByteTxRx(port, 1, ADDR_PRESENT_POSITION) == (7520 - 4096, *OK)


def test_clear_multi_turn_keeps_a_slow_profile_tail_on_course() -> None:
    # stopped by the e-Manual's measure (Moving = 0: |Present Velocity| <= Moving Threshold)
    # while a trapezoid still creeps to its goal: Clear folds the goal with the position
    servo = SimServo(1, "XM430-W350", position=808.0)
    bus = SimBus([servo], baud=BAUDRATE)
    servo.write_register("Operating Mode", EXT_POSITION_CONTROL_MODE)
    servo.move_by_hand(8192)  # two turns on: 9000
    servo.write_register("Profile Acceleration", 1)  # 214.6 rev/min^2: a long, slow tail
    servo.write_register("Profile Velocity", 5)  # 1.145 rpm, below the Moving Threshold 10
    servo.write_register("Torque Enable", 1)
    servo.write_register("Goal Position", 9100)
    bus.advance(0.5)
    assert servo.read_register("Moving") == 0 and servo.read_register("Moving Status") & 0x02
    before = servo.position
    assert 9000 < before < 9100
    port = bus.in_process_port()
    assert port.openPort()
    assert dxl.PacketHandler(2.0).clearMultiTurn(port, 1) == OK
    assert servo.position == pytest.approx(before - 8192)
    assert servo.read_register("Goal Position") == 9100 - 8192
    bus.advance(30.0)
    assert servo.read_register("Present Position") == 9100 - 8192
