"""The port adapter: dynamixel-sdk's ``PortHandler`` with the methods the SDK calls to move
bytes (``readPort``, ``writePort``, ``clearPort``, ``setupPort``, ``setPacketTimeout``)
replaced, and a staging port that only collects packets.

This is the one module that relies on how dynamixel-sdk's packet handler uses its port (which
methods it calls, the ``ser``, ``is_using``, ``baudrate`` and ``tx_time_per_byte``
attributes): checked against dynamixel-sdk 4.0 and 4.1, and pinned to them in pyproject.toml
(``tests/hardware/test_port_adapter.py`` fails if a new SDK stops calling what this overrides).

* :class:`ExclusivePort`: the port is locked (flock) so two programs cannot share it, reads are
  one non-blocking ``os.read`` that spins briefly then sleeps in ``select`` (the SDK busy-polls
  while it waits for a reply), a scan can tighten the SDK's fixed per-packet timeout, and every
  byte can be kept (``overheard``), including late replies the SDK throws away.
* :class:`StagingPort`: stands in for the port while the SDK builds packets, so several leave
  in one write (see :mod:`armik.hardware.syncio`).
"""

from __future__ import annotations

import errno
import os
import select
import time
from collections.abc import Callable
from typing import Any

import serial
from dynamixel_sdk import PortHandler
from serial.tools import list_ports

from armik.errors import PortError

#: How long a read keeps polling after the last traffic before it sleeps until data arrives [s].
SPIN_S = 0.0003
#: How long past its timeout a reply whose bytes have arrived is still read [ms].
LATE_READ_MS = 1000.0
#: The shortest reply timeout on a pseudo-terminal [ms] (see :func:`is_pty`).
PTY_TIMEOUT_MS = 250.0
#: Linux's major device numbers of pseudo-terminal slaves (Unix98 ptys).
_PTY_MAJORS = range(136, 144)


def is_pty(fd: int) -> bool:
    """Whether ``fd`` is a pseudo-terminal: never a wire to a servo, but a simulated bus
    (``armik sim``, ``python3 -m sim``) or a serial port forwarded by a program (socat,
    ser2net). Its replies get at least :data:`PTY_TIMEOUT_MS`: the program at the other end is
    a process like any other, which a busy computer can leave unscheduled for longer than the
    SDK's ~34 ms, and a servo it would have answered for was then reported silent (``armik
    demo`` beside two CPU hogs: "servo 12 did not answer (writing Profile Acceleration)"). A
    USB adapter keeps the SDK's timeout."""
    try:
        return os.major(os.fstat(fd).st_rdev) in _PTY_MAJORS and os.isatty(fd)
    except OSError:
        return False


class ExclusivePort(PortHandler):  # type: ignore[misc]
    """The SDK's PortHandler, but the port is locked (flock) so two programs cannot share it,
    a scan can tighten the SDK's fixed per-packet timeout (``timeout_override_ms``), and it can
    keep every byte that arrives (``overheard``), including the ones the SDK throws away: a
    reply that comes after its timeout is dropped by the next transaction (``clearPort`` before
    sending, or the ID check while waiting), and a scan wants to know that the servo exists."""

    timeout_override_ms: float | None = None
    ser: Any  # set by the SDK's PortHandler: None, then the serial.Serial setupPort opens
    is_open: bool
    packet_timeout: float  # set by the SDK's PortHandler: the reply timeout [ms]
    pty = False  # the open port is a pseudo-terminal (see is_pty)
    overheard: bytearray | None = None
    discarded = 0  # bytes that were waiting when a packet was sent: replies nobody waited for
    _empty_reads = 0
    _active = 0.0  # time.monotonic() of the last byte read or written
    expect_until = 0.0  # replies are due until then (wire time): keep polling, do not sleep

    def readPort(self, length: int) -> bytes:  # noqa: N802 - PortHandler's name; the SDK calls it
        """Up to ``length`` bytes that have arrived, or ``b""`` if none yet; raises OSError (EIO)
        if the device is gone.

        The SDK polls this in a tight loop while it waits for a reply. pyserial's read costs a
        select() and a Timeout object per call; one non-blocking os.read (pyserial opened the
        descriptor O_NONBLOCK) answers the same question several times faster. Bytes read are
        also kept in ``overheard`` when a scan set it."""
        fd = self.ser.fd
        try:
            data = os.read(fd, length)
        except BlockingIOError:
            data = b""
        if not data:
            # VMIN = 0: an empty read is the normal "nothing yet". Spin (the reply is usually a
            # few bytes away) for SPIN_S after the last traffic, then sleep in select() until a
            # byte arrives (at most 1 ms, so the SDK still checks its timeout): a 100 Hz stream
            # no longer burns a core polling. Readable yet empty means the device is gone
            # (pyserial's test).
            now = time.monotonic()
            if now - self._active < SPIN_S or now < self.expect_until:
                self._empty_reads += 1
                if self._empty_reads % 64:
                    return b""
                timeout = 0.0
            else:
                timeout = 0.001
            if not select.select([fd], [], [], timeout)[0]:
                return b""
            try:
                data = os.read(fd, length)
            except BlockingIOError:
                data = b""
            if not data:
                raise OSError(errno.EIO, "the port returned no data: device disconnected?")
        self._active = time.monotonic()
        if self.overheard is not None:
            self.overheard += data
        return data

    def writePort(self, packet: Any) -> int:  # noqa: N802 - PortHandler's name; the SDK calls it
        """Write all of ``packet`` (retrying while the descriptor is full, for at most 1 s) and
        return the number of bytes written; fewer than ``len(packet)`` is the SDK's
        COMM_TX_FAIL."""
        data = memoryview(bytes(packet))
        deadline = time.monotonic() + 1.0
        while data:
            try:
                n = os.write(self.ser.fd, data)
            except BlockingIOError:
                if time.monotonic() > deadline:
                    break  # the caller sees a short write (COMM_TX_FAIL)
                select.select([], [self.ser.fd], [], 0.01)
                continue
            data = data[n:]
        self._active = time.monotonic()
        return len(packet) - len(data)

    def clearPort(self) -> None:  # noqa: N802 - PortHandler's name; the SDK calls it
        """Flush the input before a packet is sent, as the SDK's does, but first count the bytes
        that were waiting in ``discarded`` (late replies nobody asked for) and keep them in
        ``overheard`` when a scan set it."""
        if self.ser is not None:
            waiting = self.ser.in_waiting
            if waiting:
                self.discarded += waiting
                if self.overheard is not None:
                    self.overheard += self.ser.read(waiting)
        super().clearPort()

    def isPacketTimeout(self) -> bool:  # noqa: N802 - PortHandler's name; the SDK calls it
        """The SDK's test (has the reply's time run out?), except that it is never out while
        bytes are waiting to be read (for at most :data:`LATE_READ_MS` more): the SDK asks
        right after a read found the reply incomplete, and on a busy host this process can be
        descheduled between the two for longer than the whole timeout, while the rest of the
        reply arrives in time. Reported as a silent servo, that was a false fault."""
        waited = self.getTimeSinceStart()
        if waited <= self.packet_timeout:
            return False
        if waited < self.packet_timeout + LATE_READ_MS and self.ser is not None:
            try:
                if self.ser.in_waiting:
                    return False
            except OSError:  # the device is gone: the next read says so
                pass
        return bool(super().isPacketTimeout())

    def setPacketTimeout(self, packet_length: int) -> None:  # noqa: N802 - PortHandler's name; the SDK calls it
        """Start the reply timeout for a packet of ``packet_length`` bytes: the SDK's own
        length-based timeout (at least :data:`PTY_TIMEOUT_MS` on a pseudo-terminal: see
        :func:`is_pty`), or ``timeout_override_ms`` [ms] when a scan set one."""
        if self.timeout_override_ms is None:
            super().setPacketTimeout(packet_length)
            if self.pty:
                self.packet_timeout = max(float(self.packet_timeout), PTY_TIMEOUT_MS)
        else:
            self.setPacketTimeoutMillis(self.timeout_override_ms)

    def setupPort(self, cflag_baud: int) -> bool:  # noqa: N802 - PortHandler's name; the SDK calls it
        """(Re)open the port at ``self.baudrate`` [bit/s], non-blocking and exclusive (flock: a
        second program is refused), with the input flushed; ``cflag_baud`` is the SDK's and
        unused. Raises serial.SerialException (an OSError) if it cannot be opened."""
        if self.is_open:
            self.closePort()
        self.ser = serial.Serial(
            port=self.port_name,
            baudrate=self.baudrate,
            bytesize=serial.EIGHTBITS,
            timeout=0,
            exclusive=True,
        )
        self.is_open = True
        self.pty = is_pty(self.ser.fd)
        self.ser.reset_input_buffer()
        self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
        return True


class StagingPort:
    """Stands in for the port while the SDK builds packets (CRC, stuffing, layout): keeps what
    it would write, so several packets leave in one write later, and never touches the real
    port, whose replies may still be arriving (the SDK's ``clearPort`` would drop them)."""

    def __init__(self) -> None:
        self.data = bytearray()
        self.is_using = False
        self.timeout_length: int | None = None

    def clearPort(self) -> None:  # noqa: N802 - PortHandler's name; the SDK calls it
        """Nothing: the real port's input, where replies may be arriving, is left alone."""

    def writePort(self, packet: Any) -> int:  # noqa: N802 - PortHandler's name; the SDK calls it
        """Append ``packet`` to ``data`` instead of sending it; returns its length [bytes]."""
        self.data += bytes(packet)
        return len(packet)

    def setPacketTimeout(self, packet_length: int) -> None:  # noqa: N802 - PortHandler's name; the SDK calls it
        """Record ``packet_length`` [bytes] in ``timeout_length`` instead of starting a timer."""
        self.timeout_length = packet_length


def status_packet_ids(data: bytes, crc: Callable[[int, Any, int], int]) -> set[int]:
    """IDs of the Protocol 2.0 status packets (instruction 0x55) with a valid CRC in ``data``,
    which may hold garbage, partial packets and several replies back to back. ``crc`` is the
    SDK's ``updateCRC``."""
    ids: set[int] = set()
    i = data.find(b"\xff\xff\xfd\x00")
    while 0 <= i and i + 7 <= len(data):
        length = data[i + 5] | data[i + 6] << 8
        end = i + 7 + length
        if 4 <= length <= 1024 and end <= len(data) and data[i + 7] == 0x55:
            if crc(0, data[i:end - 2], end - 2 - i) == (data[end - 2] | data[end - 1] << 8):
                ids.add(data[i + 4])
        i = data.find(b"\xff\xff\xfd\x00", i + 1)
    return ids


def existing_ports() -> list[str]:
    """The serial ports the system lists now (device paths such as /dev/ttyUSB0), sorted."""
    return sorted(p.device for p in list_ports.comports())


def port_open_error(name: str, err: OSError) -> PortError:
    """The one-line reason a port could not be opened, with what to do."""
    code = err.errno
    if code == errno.ENOENT or (code is None and "No such file" in str(err)):
        found = ", ".join(existing_ports()) or "none"
        return PortError(
            f"port {name} does not exist (ports found: {found}); plug in the adapter or pick "
            "one from 'armik ports'"
        )
    if code in (errno.EACCES, errno.EPERM):
        return PortError(
            f"permission denied opening {name}; add your user to the dialout group "
            "('sudo usermod -aG dialout $USER', then log out and in)"
        )
    if code in (errno.EBUSY, errno.EAGAIN, errno.EWOULDBLOCK):
        return PortError(
            f"port {name} is busy: another program holds it (another armik, Dynamixel Wizard, "
            "ModemManager); close it and retry"
        )
    return PortError(f"cannot open port {name}: {err}")
