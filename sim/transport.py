"""Transports: a pseudo-terminal served by a background thread, and an in-process port.

Both own the clock: bus time is ``time.monotonic()`` minus the moment serving started. The pty
reads the baud rate the client set (``tcgetattr`` on the slave) so a client at the wrong rate
gets silence, and sleeps until each reply is due when the bus emulates wire timing.
"""

from __future__ import annotations

import array
import contextlib
import fcntl
import math
import os
import pty
import select
import sys
import termios
import threading
import time
import tty
import weakref
from collections import deque
from collections.abc import Callable, Iterator
from typing import Protocol

from sim.wire import Reply


class Served(Protocol):
    """What a transport needs of the bus it serves (:class:`sim.bus.SimBus`)."""

    baud: int
    clock: Callable[[], float] | None
    seen_quiet: float

    @property
    def now(self) -> float:
        """The bus's present time [s]."""
        ...

    @property
    def wire_timing(self) -> bool:
        """True when replies are dated as on a real wire (transfer and return delay)."""
        ...

    def receive(self, data: bytes, t: float, client_baud: int | None = None
                ) -> list[Reply]:
        """Take ``data`` the host wrote at bus time ``t`` [s] (at ``client_baud``, None =
        the bus's own rate) and return the replies, each with the bus time it is due."""
        ...


_SPEEDS = {getattr(termios, n): int(n[1:]) for n in dir(termios)
           if n.startswith("B") and n[1:].isdigit()}
#: A select that returned later than this waited for the bytes it found (they came meanwhile);
#: one that returned sooner found them already waiting [s].
WAKE_S = 0.0005
MAX_LEAD_S = 20e-6  # a pty hop measured slower than this is the host stalling, not the pty
SPIN_S = 0.0003  # busy-wait the last part of a reply delay (sleep overshoots ~60-100 us)


def wait_until(deadline: float) -> None:
    """Sleep, then spin, until ``time.monotonic() >= deadline``."""
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            return
        if left > SPIN_S:
            time.sleep(left - SPIN_S)


def pty_transfer_s(samples: int = 30, budget_s: float = 0.02) -> tuple[float, float]:
    """The kernel's own time to pass one byte through a pty [s]: (slave -> master, master ->
    slave), each the fastest of ``samples`` transfers on a private pty read by a busy poll
    (so no wake-up is counted), within about ``budget_s`` after a first, uncounted one (a
    new pty's first transfer is slow). A real wire has no such hop."""
    master, slave = pty.openpty()
    try:
        tty.setraw(slave)
        for fd in (master, slave):
            os.set_blocking(fd, False)
        best = []
        for src, dst in ((slave, master), (master, slave)):
            fastest = math.inf
            end = math.inf
            for k in range(samples + 1):  # the first transfer on a new pty is slow: not counted
                mark = bytes([k & 0xFF])
                t0 = time.monotonic()
                os.write(src, mark)
                arrived = False
                while not arrived and time.monotonic() - t0 < 0.02:
                    try:  # wait for this very byte (a late one from before must not count)
                        arrived = os.read(dst, 64).endswith(mark)
                    except BlockingIOError:
                        pass
                if k == 0:
                    end = time.monotonic() + budget_s / 2
                elif arrived:
                    fastest = min(fastest, time.monotonic() - t0)
                if time.monotonic() > end:
                    break
            best.append(fastest if math.isfinite(fastest) else 0.0)
        return best[0], best[1]
    finally:
        os.close(master)
        os.close(slave)


#: How long bytes one end of a pty wrote may take to reach the other before they count as
#: dropped rather than in flight [s] (see PtyServer.owes_reply).
IN_FLIGHT_S = 2.0

#: The pty servers of this process, by slave path, while they serve (see :func:`serving`).
_SERVING: weakref.WeakValueDictionary[str, PtyServer] = weakref.WeakValueDictionary()


def serving(path: str) -> PtyServer | None:
    """The server of this process that serves the pty ``path``, or None (not served here)."""
    return _SERVING.get(path)


class PtyServer:
    """Serve ``bus`` on a new pty; ``start()`` returns the slave path the SDK opens.

    A client in the same process can ask :meth:`owes_reply` whether a reply it waits for is
    merely late because this thread was not scheduled (see :func:`serving`)."""

    def __init__(self, bus: Served, poll_s: float = 0.05,
                 switch_interval_s: float | None = None, spin_s: float = 0.0,
                 compensate: bool = True) -> None:
        self.bus = bus
        self.switch_interval_s = switch_interval_s
        self.poll_s = poll_s
        # After each exchange keep polling (without sleeping) for ``spin_s`` [s]: the next
        # instruction is then read within microseconds instead of after the scheduler wakes
        # this thread (tens of microseconds on a VM, a sizeable part of a 4 Mbps cycle). Costs
        # a core while the bus is busy; for a server in its own process (``python -m sim``).
        self.spin_s = spin_s
        # The pty itself takes ~8-10 us each way (the kernel hands the bytes over in a work
        # item); a wire has no such hop. With ``compensate`` the server measures it at start
        # (the fastest of 30 transfers each way) and takes it off: an instruction is dated
        # that much before it was read, a reply written that much before it is due.
        self.compensate = compensate
        self.lead_in_s = 0.0
        self.lead_out_s = 0.0
        self._spin_ok = True  # a core is free to spin on (checked once a second)
        self._spin_checked = -math.inf
        self.path = ""
        self._master = -1
        self._slave = -1
        self._wake_r = -1
        self._wake_w = -1
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._t0 = 0.0
        self.error: BaseException | None = None
        self._old_switch: float | None = None
        # time.monotonic() from which this server owes the client output: -inf while it has
        # read an instruction and not yet computed the replies, a reply's due time while it
        # waits to write it, +inf while idle (nothing read is unanswered)
        self._owed = math.inf
        # Bytes through the pty, both ends: this server's reads and writes on the master, and
        # what a client of this process says it wrote and took on the slave (client_wrote,
        # client_took, client_flushed). The kernel passes pty bytes on in a work item, which a
        # loaded host can run tens of ms late: bytes in flight are in neither end's queue.
        self.bytes_in = 0
        self.bytes_out = 0
        self._client_out = 0
        self._client_in = 0
        self._moved_at = -math.inf  # time.monotonic() of the last byte either end reported

    def client_baud(self) -> int:
        """The baud rate the client configured on the port (termios output speed)."""
        attrs = termios.tcgetattr(self._slave)
        return _SPEEDS.get(attrs[5], 0)

    def start(self) -> str:
        """Open the pty (raw, at the bus's baud rate), measure its hop when ``compensate``,
        point the bus's clock at this server and start the serving thread.

        Returns:
            The slave's path (e.g. ``/dev/pts/5``), for the SDK's PortHandler to open.
        """
        self._master, self._slave = pty.openpty()
        tty.setraw(self._slave)
        attrs = termios.tcgetattr(self._slave)
        speed = getattr(termios, f"B{self.bus.baud}", None)
        if speed is not None:
            attrs[4] = attrs[5] = speed
            termios.tcsetattr(self._slave, termios.TCSANOW, attrs)
        self.path = os.ttyname(self._slave)
        if self.compensate:
            # a hop measured slower than MAX_LEAD_S was the host stalling every sample: then
            # nothing is taken off (a reply must never land before it is due)
            self.lead_in_s, self.lead_out_s = (t if t <= MAX_LEAD_S else 0.0
                                               for t in pty_transfer_s())
        self._wake_r, self._wake_w = os.pipe()
        self._t0 = time.monotonic() - self.bus.now
        self.bus.clock = self.bus_time
        self._stop.clear()
        # Opt-in: the SDK busy-polls in the client's thread, holding the GIL except for
        # instants, so with CPython's 5 ms switch interval the server thread can wait up to 5 ms
        # per packet. A shorter interval (e.g. 0.0005) while serving gives sub-millisecond
        # replies to a lone SDK loop, but slows programs with more busy threads: off by default.
        if self.switch_interval_s is not None:
            self._old_switch = sys.getswitchinterval()
            sys.setswitchinterval(self.switch_interval_s)
        self._thread = threading.Thread(target=self._run, name="sim-pty", daemon=True)
        self._thread.start()
        _SERVING[self.path] = self
        return self.path

    def client_wrote(self, n: int) -> None:
        """A client of this process wrote ``n`` bytes to the slave (for :meth:`owes_reply`)."""
        self._client_out += n
        self._moved_at = time.monotonic()

    def client_took(self, n: int) -> None:
        """A client of this process read ``n`` bytes from the slave."""
        self._client_in += n

    def client_flushed(self) -> None:
        """A client of this process dropped its input (the SDK does before each packet):
        everything written so far counts as taken."""
        self._client_in = self.bytes_out

    def owes_reply(self) -> bool:
        """True while the exchange is held up by the host rather than by the bus: an
        instruction the client wrote has not reached this server (still in the kernel's pty
        queue, or unread), or a reply is due and not yet written, or written and not yet
        delivered. A client waiting then waits for a thread (this one, or the kernel's) to be
        scheduled, not for a servo that chose to stay silent or to answer late.

        For a client in the same process (a test) that reports its bytes (``client_wrote``,
        ``client_took``, ``client_flushed``), so that the SDK's fixed per-packet timeout counts
        only the time the simulated bus had to answer. False once stopped."""
        thread = self._thread
        if self._master < 0 or self._stop.is_set() or thread is None or not thread.is_alive():
            return False
        # bytes in flight: the kernel's queue is late by milliseconds, not seconds (bytes that a
        # client dropped without saying so would otherwise be owed for ever)
        if (self._client_out > self.bytes_in or self.bytes_out > self._client_in) \
                and time.monotonic() - self._moved_at < IN_FLIGHT_S:
            return True
        if time.monotonic() >= self._owed:
            return True
        waiting = array.array("i", [0])
        try:
            fcntl.ioctl(self._master, termios.FIONREAD, waiting)
        except OSError:
            return False
        return waiting[0] > 0

    def bus_time(self) -> float:
        """Bus time [s] now: monotonic time since serving started, plus the bus's time then."""
        return time.monotonic() - self._t0

    def unplug(self) -> None:
        """Pull the adapter: from now on the client's reads fail with EIO (and its writes go
        nowhere), however long the serving thread takes to be scheduled; serving stops. The
        pty's descriptors are closed by :meth:`stop`."""
        self._stop.set()
        if _SERVING.get(self.path) is self:
            del _SERVING[self.path]
        if self._master >= 0:
            # The master's last descriptor going is what hangs the slave up. Replacing it with
            # /dev/null (one dup2: the number stays valid for the serving thread's select until
            # it has stopped, so it can never read another file that reused the number) does it
            # now, without waiting for the serving thread.
            null = os.open(os.devnull, os.O_RDONLY)
            try:
                os.dup2(null, self._master)
            finally:
                os.close(null)

    def stop(self) -> None:
        """Unplug (:meth:`unplug`), then stop and join the serving thread (up to 5 s), hand the
        bus its own clock back, restore the switch interval and close the pty; safe to call
        twice."""
        self.unplug()
        if self._wake_w >= 0:
            os.write(self._wake_w, b"x")
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None
        self.bus.clock = None
        self.bus.seen_quiet = math.inf
        if self._old_switch is not None:
            sys.setswitchinterval(self._old_switch)
            self._old_switch = None
        for fd in (self._master, self._slave, self._wake_r, self._wake_w):
            if fd >= 0:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._slave = self._wake_r = self._wake_w = -1

    def __enter__(self) -> str:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _may_spin(self, now: float) -> bool:
        """Spin only while a core is free (1-minute load average below the cores minus one
        half): on a busy host a spinning server takes the CPU from the very client it
        answers (measured at load 7 on 2 cores: median cycle 24 ms spinning, 0.7 ms not)."""
        if now - self._spin_checked > 1.0:
            self._spin_checked = now
            try:
                self._spin_ok = os.getloadavg()[0] < (os.cpu_count() or 1) - 0.5
            except OSError:  # pragma: no cover - no load average on this platform
                self._spin_ok = True
        return self._spin_ok

    def _run(self) -> None:
        last = -math.inf
        quiet = self.bus_time()  # bus time the line was last seen empty
        try:
            while not self._stop.is_set():
                now = time.monotonic()
                spinning = now - last < self.spin_s and self._may_spin(now)
                looked = self.bus_time()
                ready, _, _ = select.select([self._master, self._wake_r], [], [],
                                            0.0 if spinning else self.poll_s)
                woke = self.bus_time()
                if self._wake_r in ready or self._master not in ready:
                    quiet = self.bus.seen_quiet = woke  # nothing came from ``looked`` to now
                    continue
                # The servos' Bus Watchdog counts only silence seen (SimServo.advance). Bytes
                # this thread waited for in select came after ``looked``; bytes found at once
                # may have waited since the line was last seen empty (a thread not scheduled
                # for 400 ms must not blame the host, which wrote every 10 ms meanwhile).
                if WAKE_S < woke - looked < self.poll_s:
                    quiet = looked
                self.bus.seen_quiet = quiet
                self._owed = -math.inf
                try:
                    data = os.read(self._master, 4096)
                    quiet = self.bus_time()  # the read took what was waiting
                    self.bytes_in += len(data)
                    self._moved_at = time.monotonic()
                except OSError:
                    self._owed = math.inf
                    time.sleep(0.001)
                    continue
                if self._stop.is_set():  # unplugged meanwhile (the read was /dev/null's)
                    break
                now = self.bus_time() - self.lead_in_s  # when the host wrote it
                baud = self.client_baud()
                self._send(self.bus.receive(data, now, baud))
                self._owed = math.inf
                last = time.monotonic()
        except BaseException as err:  # pragma: no cover - reported to the owner
            self.error = err
            raise

    def _send(self, replies: list[Reply]) -> None:
        """Write each reply when it is due (less the pty's hop); the replies already due by
        then leave together in one write: without wire timing a whole sync read's statuses
        are one write, not one per servo (every write lets the GIL go, and a thread of this
        process that polls the port may then hold it for a switch interval)."""
        i = 0
        while i < len(replies):
            due = replies[i].at + self._t0 - self.lead_out_s  # lands when due, after the hop
            self._owed = due
            if due > time.monotonic():
                wait_until(due)
            now = time.monotonic()
            j = i + 1
            while j < len(replies) and replies[j].at + self._t0 - self.lead_out_s <= now:
                j += 1
            self._write(b"".join(r.data for r in replies[i:j]))
            i = j

    def _write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            try:
                n = os.write(self._master, view)
            except BlockingIOError:  # pragma: no cover - pty buffer full
                time.sleep(0.0005)
                continue
            except OSError:
                if self._stop.is_set():  # unplugged while replying: the bytes are lost
                    return
                raise
            view = view[n:]
            self.bytes_out += n
            self._moved_at = time.monotonic()


LATENCY_TIMER = 16  # ms, as in the SDK's port_handler


class InProcessPort:
    """A port object with the SDK PortHandler's interface, wired straight to a SimBus.

    Pass it wherever the SDK expects a PortHandler (PacketHandler, GroupSyncRead, ...).
    ``clock``: None = bus time only moves when the test calls ``bus.advance``; a callable
    (e.g. ``time.monotonic``) = bus time follows it. Wire timing needs real time, so with a
    wire-timing bus and no clock the port follows ``time.monotonic``. Replies become readable
    when the bus scheduled them.
    """

    def __init__(self, bus: Served, clock: Callable[[], float] | None = None,
                 port_name: str = "sim://in-process", baudrate: int | None = None) -> None:
        self.bus = bus
        self.port_name = port_name
        self.baudrate = baudrate or bus.baud
        self.is_open = False
        self.is_using = False
        self.packet_start_time = 0.0
        self.packet_timeout = 0.0
        self.tx_time_per_byte = 0.0
        self._rx: deque[tuple[float, bytes]] = deque()
        self._buf = bytearray()
        if clock is None and bus.wire_timing:
            clock = time.monotonic
        self.clock = clock
        self._base = bus.now
        self._clock0 = clock() if clock is not None else 0.0
        if clock is not None and bus.clock is None:
            bus.clock = self.bus_time  # introspection sees the present state

    def bus_time(self) -> float:
        """Bus time [s] now (the port's clock, or the bus's own time with a manual clock)."""
        if self.clock is None:
            return self.bus.now
        return self._base + self.clock() - self._clock0

    # -- PortHandler interface
    def openPort(self) -> bool:  # noqa: N802 - PortHandler's name; the SDK calls it
        """Open the port at its baud rate (nothing to open: always True)."""
        return self.setBaudRate(self.baudrate)

    def closePort(self) -> None:  # noqa: N802 - PortHandler's name; the SDK calls it
        """Mark the port closed."""
        self.is_open = False

    def clearPort(self) -> None:  # noqa: N802 - PortHandler's name; the SDK calls it
        """Drop every reply byte already due and not yet read."""
        self._collect()
        self._buf.clear()

    def setPortName(self, port_name: str) -> None:  # noqa: N802 - PortHandler's name; the SDK calls it
        """Rename the port (a label only; the bus stays the same)."""
        self.port_name = port_name

    def getPortName(self) -> str:  # noqa: N802 - PortHandler's name; the SDK calls it
        """The port's name, ``sim://in-process`` unless given."""
        return self.port_name

    def setBaudRate(self, baudrate: int) -> bool:  # noqa: N802 - PortHandler's name; the SDK calls it
        """Set the client's rate [baud], which the bus checks against its own; opens the port
        and drops unread bytes. Always True."""
        self.baudrate = baudrate
        self.tx_time_per_byte = (1000.0 / baudrate) * 10.0
        self.is_open = True
        self._buf.clear()
        return True

    def getBaudRate(self) -> int:  # noqa: N802 - PortHandler's name; the SDK calls it
        """The client's rate [baud]."""
        return self.baudrate

    def getBytesAvailable(self) -> int:  # noqa: N802 - PortHandler's name; the SDK calls it
        """How many reply bytes are due and not yet read."""
        self._collect()
        return len(self._buf)

    def readPort(self, length: int) -> bytes:  # noqa: N802 - PortHandler's name; the SDK calls it
        """Read up to ``length`` reply bytes that are due (fewer, or none, if not)."""
        self._collect()
        out = bytes(self._buf[:length])
        del self._buf[:length]
        return out

    def writePort(self, packet: list[int] | bytes) -> int:  # noqa: N802 - PortHandler's name; the SDK calls it
        """Hand ``packet`` to the bus at the present bus time; its replies become readable
        when due. Returns the number of bytes written."""
        data = bytes(packet)
        t = self.bus_time()
        wall = time.monotonic()
        for reply in self.bus.receive(data, t, self.baudrate):
            self._rx.append((wall + (reply.at - t), reply.data))
        return len(data)

    def setPacketTimeout(self, packet_length: int) -> None:  # noqa: N802 - PortHandler's name; the SDK calls it
        """Start a reply timeout for a ``packet_length`` [bytes] packet, as the SDK computes it
        [ms]: transfer time plus twice the latency timer plus 2 ms."""
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = (self.tx_time_per_byte * packet_length) + (LATENCY_TIMER * 2.0) + 2.0

    def setPacketTimeoutMillis(self, msec: float) -> None:  # noqa: N802 - PortHandler's name; the SDK calls it
        """Start a reply timeout of ``msec`` [ms]."""
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = msec

    def isPacketTimeout(self) -> bool:  # noqa: N802 - PortHandler's name; the SDK calls it
        """True when the time since the timeout started is past it [ms]."""
        if self.getTimeSinceStart() > self.packet_timeout:
            self.packet_timeout = 0
            return True
        return False

    def getCurrentTime(self) -> float:  # noqa: N802 - PortHandler's name; the SDK calls it
        """Monotonic time [ms]."""
        return time.monotonic() * 1000.0

    def getTimeSinceStart(self) -> float:  # noqa: N802 - PortHandler's name; the SDK calls it
        """Time since the timeout started [ms] (restarted if the clock went back)."""
        since = self.getCurrentTime() - self.packet_start_time
        if since < 0.0:
            self.packet_start_time = self.getCurrentTime()
        return since

    def _collect(self) -> None:
        if not self._rx:
            return
        now = time.monotonic()
        while self._rx and self._rx[0][0] <= now:
            self._buf += self._rx.popleft()[1]


@contextlib.contextmanager
def serve_pty(bus: Served, switch_interval_s: float | None = None) -> Iterator[str]:
    """Serve ``bus`` on a new pty for the ``with`` block, yielding the slave's path; the
    server is stopped on leaving, also on an exception."""
    server = PtyServer(bus, switch_interval_s=switch_interval_s)
    path = server.start()
    try:
        yield path
    finally:
        server.stop()
