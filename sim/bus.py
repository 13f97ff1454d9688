"""SimBus: servos on one half-duplex wire; executes instructions and schedules status replies.

``receive(data, t, client_baud)`` takes bytes as the host sent them at bus time ``t`` [s] and
returns the replies with the bus time each one is complete on the wire. The transports own
the clock and deliver the bytes at those times; the bus never reads a clock itself, except
through ``clock`` when a transport attached one (so introspection sees the present state).
"""

from __future__ import annotations

import contextlib
import functools
import math
import threading
from collections.abc import Callable, Iterable, Iterator

from sim import faults as F
from sim.bus1 import Protocol1Executor
from sim.bus2 import Protocol2Executor
from sim.log import BusLog, LogEntry
from sim.protocol import Parser
from sim.protocol1 import Parser1
from sim.servo import SimServo
from sim.transport import InProcessPort, serve_pty
from sim.wire import BAUD_RATES, BITS_PER_BYTE, Outgoing, Reply, Slot, Wire, baud_index
from sim.wire import byte_time as wire_byte_time

__all__ = ["BAUD_RATES", "BITS_PER_BYTE", "LogEntry", "Reply", "SimBus", "baud_index"]


class SimBus:
    """Simulated servos sharing one wire.

    ``baud``: the rate every servo's Baud Rate register is set to (a client at another rate gets
    no answer). ``wire_timing``: replies take bytes*10/baud plus the Return Delay Time.
    ``boot_time_s``: how long a servo stays deaf after Reboot / Factory Reset / replug.
    ``log_sink``: called with every LogEntry (the CLI streams them to a file).
    """

    def __init__(
        self,
        servos: Iterable[SimServo],
        baud: int = 1_000_000,
        wire_timing: bool = False,
        *,
        boot_time_s: float = 0.0,
        log_limit: int = 100_000,
        log_sink: Callable[[LogEntry], None] | None = None,
    ) -> None:
        self._slots = [Slot(s) for s in servos]
        ids = [s.servo.servo_id for s in self._slots]
        if len(set(ids)) != len(ids):
            raise ValueError(f"duplicate servo IDs on one bus: {sorted(ids)}")
        self.baud = baud
        index = baud_index(baud)
        for slot in self._slots:
            slot.servo.set("Baud Rate", index)
            slot.servo.share_lock(self._locked)
        self._wire = Wire(wire_timing, boot_time_s)
        self._lock = threading.RLock()
        self._log = BusLog(log_limit, log_sink, self._lock)
        self.log = self._log.entries
        self.clock: Callable[[], float] | None = None
        # Bus time up to which a transport saw the line quiet (no byte waiting to be read):
        # the Bus Watchdog fires only for silence seen (see SimServo.advance). +inf: every
        # moment counts as seen (in-process ports, a test's manual clock).
        self.seen_quiet = math.inf
        self._now = 0.0
        self._parser = Parser()
        self._parser1 = Parser1()
        self._v1 = Protocol1Executor(self._log.record, self._wire.restart)
        self._v2 = Protocol2Executor(self._log.record, self._wire.restart)

    @property
    def wire_timing(self) -> bool:
        """Replies take bytes x 10 / baud plus the Return Delay Time."""
        return self._wire.timing

    @property
    def boot_time_s(self) -> float:
        """How long a servo stays deaf after Reboot / Factory Reset / replug [s]."""
        return self._wire.boot_time_s

    @boot_time_s.setter
    def boot_time_s(self, value: float) -> None:
        self._wire.boot_time_s = value

    @property
    def log_sink(self) -> Callable[[LogEntry], None] | None:
        """Called with every LogEntry as it is logged (None = keep them in ``log`` only)."""
        return self._log.sink

    @log_sink.setter
    def log_sink(self, sink: Callable[[LogEntry], None] | None) -> None:
        self._log.sink = sink

    # ------------------------------------------------------------------ time and access
    @contextlib.contextmanager
    def _locked(self) -> Iterator[None]:
        with self._lock:
            self.sync()
            yield

    def sync(self) -> None:
        """Advance to the attached clock's time, if a transport attached one."""
        if self.clock is not None:
            self.advance_to(self.clock())

    @property
    def now(self) -> float:
        """Bus time [s]."""
        return self._now

    def advance_to(self, t: float) -> None:
        """Move simulated time forward to ``t`` [s] (never backwards)."""
        with self._lock:
            if t <= self._now:
                return
            self._now = t
            for slot in self._slots:
                slot.servo.advance(t, self.seen_quiet)

    def advance(self, dt: float) -> None:
        """Move simulated time forward by ``dt`` [s] (in-process tests)."""
        self.advance_to(self._now + dt)

    @property
    def servos(self) -> tuple[SimServo, ...]:
        """Every servo on the bus, plugged in or not, in the order given."""
        return tuple(s.servo for s in self._slots)

    def servo(self, servo_id: int) -> SimServo:
        """The servo whose ID register is ``servo_id`` (KeyError lists the IDs present)."""
        return self._slot(servo_id).servo

    def _slot(self, servo_id: int) -> Slot:
        for slot in self._slots:
            if slot.servo.servo_id == servo_id:
                return slot
        ids = sorted(s.servo.servo_id for s in self._slots)
        raise KeyError(f"no servo with ID {servo_id} on the bus (IDs: {ids})")

    # ------------------------------------------------------------------ faults
    def inject(self, servo_id: int, *faults: F.Fault) -> None:
        """Apply faults to one servo (see :mod:`sim.faults`)."""
        with self._locked():
            slot = self._slot(servo_id)
            for f in faults:
                self._apply_fault(slot, f)

    def _apply_fault(self, slot: Slot, f: F.Fault) -> None:
        if isinstance(f, F.Silent):
            slot.silent = True
        elif isinstance(f, F.DropReplies):
            slot.drop += f.count
        elif isinstance(f, F.LateReplies):
            slot.late_s, slot.late_count = f.delay_s, f.count
        elif isinstance(f, F.CorruptCrc):
            slot.corrupt += f.count
        elif isinstance(f, F.HardwareFault):
            slot.servo.raise_hardware_error(f.bits)
        elif isinstance(f, F.Unplug):
            slot.unplugged = True
            slot.servo.lose_power()
        elif isinstance(f, F.Replug):
            if slot.unplugged:
                slot.unplugged = False
                slot.servo.reboot()
                self._wire.restart(slot, self._now)
        elif isinstance(f, F.ClearFaults):
            slot.clear_faults()
        elif isinstance(f, F.MoveByHand):
            slot.servo.move_by_hand(f.ticks)
        elif isinstance(f, F.Temperature):
            slot.servo.set_temperature(f.celsius)
        elif isinstance(f, F.Voltage):
            slot.servo.set_input_voltage(f.volts)
        else:  # pragma: no cover
            raise TypeError(f"not a fault: {f!r}")

    def log_entries(self) -> list[LogEntry]:
        """A copy of the log, safe while a transport thread appends to it."""
        return self._log.copy()

    @property
    def log_count(self) -> int:
        """Entries logged since the bus was made (keeps counting when ``log`` drops old ones)."""
        return self._log.count

    def log_since(self, count: int) -> list[LogEntry]:
        """Entries logged after the first ``count`` (a ``log_count`` taken earlier); raises
        LookupError if some of them were already dropped (raise ``log_limit``)."""
        return self._log.since(count)

    def unplug(self, servo_id: int) -> None:
        """Take the servo off the bus: no power, no replies, until :meth:`replug`."""
        self.inject(servo_id, F.Unplug())

    def replug(self, servo_id: int) -> None:
        """Plug an unplugged servo back in, freshly powered (RAM at defaults, EEPROM kept,
        torque off) and deaf for ``boot_time_s``; a servo still plugged in is left alone."""
        self.inject(servo_id, F.Replug())

    # ------------------------------------------------------------------ transports
    def serve_pty(self, switch_interval_s: float | None = None
                  ) -> contextlib.AbstractContextManager[str]:
        """Context manager: serve this bus on a new pty (background thread); yields its path.

        ``switch_interval_s``: optionally lower ``sys.setswitchinterval`` while serving (see
        :class:`sim.transport.PtyServer`)."""
        return serve_pty(self, switch_interval_s)

    def in_process_port(self, clock: Callable[[], float] | None = None) -> InProcessPort:
        """A PortHandler-compatible object talking to this bus without a pty."""
        return InProcessPort(self, clock)

    @property
    def wire_free(self) -> float:
        """Bus time [s] when the wire last fell quiet."""
        return self._wire.free_at

    # ------------------------------------------------------------------ the wire
    def byte_time(self, baud: int) -> float:
        """Time one byte (start, 8 data, stop bits) takes on the wire at ``baud`` [s]."""
        return wire_byte_time(baud)

    def receive(self, data: bytes, t: float, client_baud: int | None = None) -> list[Reply]:
        """Bytes from the host at bus time ``t`` -> replies, in wire order."""
        baud = client_baud or self.baud
        with self._lock:
            out: list[Reply] = []
            work: list[tuple[int, Callable[[list[Slot], float], list[Outgoing]]]] = []
            for pkt in self._parser.feed(data):
                work.append((pkt.raw_length, functools.partial(
                    self._v2.execute, pkt.packet_id, pkt.inst, pkt.params, pkt.crc_ok)))
            if any(s.servo.protocol == 1 for s in self._slots):
                for p1 in self._parser1.feed(data):
                    work.append((p1.raw_length, functools.partial(
                        self._v1.execute, p1.packet_id, p1.inst, p1.params, p1.checksum_ok)))
            else:
                self._parser1.reset()
            if not work:  # no complete packet yet: time still moves on (each packet below
                self.advance_to(t)  # advances to its own arrival, which is never before t)
            wire = self._wire
            for raw_length, execute in work:
                t_in = wire.arrival(t, raw_length, baud)
                self.advance_to(t_in)
                now = self._now
                listeners = [s for s in self._slots if s.hears(now, baud)]
                out += wire.schedule(t_in, execute(listeners, t_in), baud)
            return out
