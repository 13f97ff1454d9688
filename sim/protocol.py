"""Dynamixel Protocol 2.0 codec: CRC-16, byte stuffing, packet encoding and an incremental parser.

Pure: no I/O, no clock. Written from the ROBOTIS e-Manual ("Protocol 2.0"); the SDK's
``updateCRC`` table is the reference the tests compare against.

Wire format (instruction and status alike)::

    FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAM... | CRC_L CRC_H

``LEN`` counts INST + params + CRC *after* stuffing. A status packet has INST 0x55 and its first
parameter is the error byte.
"""

from __future__ import annotations

import enum
from typing import NamedTuple

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE
MAX_ID = 0xFC
STATUS = 0x55
ALERT_BIT = 0x80
MAX_PACKET_LENGTH = 1024  # the SDK's RXPACKET_MAX_LEN / TXPACKET_MAX_LEN


class Instruction(enum.IntEnum):
    """Protocol 2.0 instruction bytes (the INST field); STATUS marks a servo's reply."""

    PING = 0x01
    READ = 0x02
    WRITE = 0x03
    REG_WRITE = 0x04
    ACTION = 0x05
    FACTORY_RESET = 0x06
    REBOOT = 0x08
    CLEAR = 0x10
    CONTROL_TABLE_BACKUP = 0x20
    STATUS = 0x55
    SYNC_READ = 0x82
    SYNC_WRITE = 0x83
    FAST_SYNC_READ = 0x8A
    BULK_READ = 0x92
    BULK_WRITE = 0x93
    FAST_BULK_READ = 0x9A


class ErrorCode(enum.IntEnum):
    """Low 7 bits of a status packet's error byte."""

    NONE = 0
    RESULT_FAIL = 1
    INSTRUCTION = 2
    CRC = 3
    DATA_RANGE = 4
    DATA_LENGTH = 5
    DATA_LIMIT = 6
    ACCESS = 7


def _make_table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


CRC_TABLE = _make_table()
# Two bytes per step: the CRC is linear and a 16-bit register is shifted out completely by two
# bytes, so from register c the bytes b0 b1 give HIGH[(c >> 8) ^ b0] ^ CRC_TABLE[(c & 0xFF) ^ b1]
# (HIGH[h]: the register after h then 0 from 0; CRC_TABLE[l]: after 0 then l).
_HIGH = tuple(((t << 8) ^ CRC_TABLE[t >> 8]) & 0xFFFF for t in CRC_TABLE)


def crc16(data: bytes | bytearray | memoryview, crc: int = 0) -> int:
    """CRC-16/BUYPASS (poly 0x8005, init 0, not reflected), continuing from ``crc``."""
    table, high = CRC_TABLE, _HIGH
    view = bytes(data)
    odd = len(view) & 1
    for k in range(0, len(view) - odd, 2):
        crc = high[(crc >> 8) ^ view[k]] ^ table[(crc & 0xFF) ^ view[k + 1]]
    if odd:
        crc = ((crc << 8) ^ table[((crc >> 8) ^ view[-1]) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    """Insert one 0xFD after every ``FF FF FD`` in ``body`` (INST..last param).

    The two bytes before ``body`` on the wire are LEN_L LEN_H, so a match can only start inside
    ``body`` itself -- the same rule as the SDK's ``addStuffing``.
    """
    if b"\xff\xff\xfd" not in body:
        return bytes(body)
    out = bytearray()
    for i, b in enumerate(body):
        out.append(b)
        if b == 0xFD and i >= 2 and body[i - 1] == 0xFF and body[i - 2] == 0xFF:
            out.append(0xFD)
    return bytes(out)


def unstuff(body: bytes) -> bytes:
    """Remove the 0xFD inserted by :func:`stuff` (``FF FF FD FD`` -> ``FF FF FD``)."""
    if b"\xff\xff\xfd\xfd" not in body:
        return bytes(body)
    out = bytearray()
    i = 0
    n = len(body)
    while i < n:
        b = body[i]
        out.append(b)
        if b == 0xFD and len(out) >= 3 and out[-2] == 0xFF and out[-3] == 0xFF and (
            i + 1 < n and body[i + 1] == 0xFD
        ):
            i += 1  # skip the stuffed byte
        i += 1
    return bytes(out)


def encode(packet_id: int, inst: int, params: bytes = b"") -> bytes:
    """A complete packet: header, ID, length, INST, stuffed params, CRC."""
    body = stuff(bytes([inst]) + bytes(params))
    length = len(body) + 2
    packet = HEADER + bytes([packet_id & 0xFF, length & 0xFF, length >> 8]) + body
    crc = crc16(packet)  # one pass over header and body (the CRC runs on from one to the other)
    return packet + bytes([crc & 0xFF, crc >> 8])


def encode_status(servo_id: int, error: int, params: bytes = b"") -> bytes:
    """A status packet (INST 0x55) with the error byte first."""
    return encode(servo_id, STATUS, bytes([error & 0xFF]) + bytes(params))


class Packet(NamedTuple):
    """One decoded packet; ``params`` are unstuffed. ``crc_ok`` False: CRC mismatch.

    (A NamedTuple: the parser makes one per packet, a frozen dataclass costs ~4x more.)"""

    packet_id: int
    inst: int
    params: bytes
    crc_ok: bool = True
    raw_length: int = 0  # bytes on the wire

    @property
    def error(self) -> int:
        """Status packets: the error byte."""
        return self.params[0] if self.params else 0

    @property
    def data(self) -> bytes:
        """Status packets: the parameters after the error byte."""
        return self.params[1:]


def decode(raw: bytes) -> Packet:
    """Decode exactly one complete packet (raises ValueError if it is not one)."""
    parser = Parser()
    packets = parser.feed(raw)
    if len(packets) != 1 or parser.pending:
        raise ValueError(f"not exactly one packet: {raw.hex(' ')}")
    return packets[0]


class Parser:
    """Incremental packet parser: feed bytes as they arrive, get complete packets.

    Garbage before a header is skipped; a header whose length is impossible is skipped one byte
    at a time (resync); a packet with a bad CRC is returned with ``crc_ok=False`` so a servo can
    answer with a CRC error. Partial packets wait for more bytes.
    """

    def __init__(self, max_length: int = MAX_PACKET_LENGTH) -> None:
        self._buf = bytearray()
        self._max = max_length

    @property
    def pending(self) -> int:
        """Bytes held back waiting for the rest of a packet."""
        return len(self._buf)

    def reset(self) -> None:
        """Drop the bytes held back (a partial packet), e.g. when no servo speaks this protocol."""
        self._buf.clear()

    def feed(self, data: bytes) -> list[Packet]:
        """Add ``data`` as it arrived and return the packets it completes, in order; a
        trailing partial packet is kept for the next call."""
        buf = self._buf
        buf.extend(data)
        out: list[Packet] = []
        while True:
            start = buf.find(b"\xff\xff\xfd")
            if start < 0:
                # keep a possible header prefix at the end
                keep = 2 if buf[-2:] == b"\xff\xff" else (1 if buf[-1:] == b"\xff" else 0)
                del buf[: len(buf) - keep]
                return out
            if start:
                del buf[:start]
            if len(buf) < 7:
                return out
            length = buf[5] | (buf[6] << 8)
            if buf[3] != 0x00 or length < 3 or length + 7 > self._max:
                del buf[0]  # not a real header: resync
                continue
            total = length + 7
            if len(buf) < total:
                return out
            raw = bytes(buf[:total])
            del buf[:total]
            crc_rx = raw[-2] | (raw[-1] << 8)
            crc_ok = crc16(raw[:-2]) == crc_rx
            body = unstuff(raw[7:-2])
            out.append(Packet(raw[4], body[0], body[1:], crc_ok, total))
