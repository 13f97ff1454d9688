"""A minimal CDR codec written from the OMG CDR rules (XCDR1, little endian: the 4-byte
encapsulation header 00 01 00 00, then every primitive aligned to its size counted from the end
of that header; a string is a uint32 length including the NUL, the bytes and the NUL; a
sequence is a uint32 count then its elements). Independent of rosbags, so a test that decodes
armik's payloads with it checks the wire format, not rosbags against itself."""

from __future__ import annotations

import struct


class Reader:
    def __init__(self, data: bytes) -> None:
        if data[:4] != b"\x00\x01\x00\x00":
            raise ValueError(f"encapsulation {data[:4].hex()}, expected CDR_LE 00010000")
        self.b = data[4:]
        self.o = 0

    def _take(self, fmt: str, size: int):
        self.o += (-self.o) % size
        (v,) = struct.unpack_from(fmt, self.b, self.o)
        self.o += size
        return v

    def i32(self) -> int:
        return self._take("<i", 4)

    def u32(self) -> int:
        return self._take("<I", 4)

    def f64(self) -> float:
        return self._take("<d", 8)

    def string(self) -> str:
        n = self.u32()
        raw = self.b[self.o:self.o + n]
        if n < 1 or len(raw) != n or raw[-1] != 0:
            raise ValueError("string without its NUL")
        self.o += n
        return raw[:-1].decode("utf-8")

    def done(self) -> bool:
        return len(self.b) - self.o < 4  # at most the final padding is left


def joint_state(data: bytes) -> dict:
    """sensor_msgs/msg/JointState: header (stamp sec int32, nanosec uint32, frame_id), name[],
    position[], velocity[], effort[]."""
    r = Reader(data)
    sec, nanosec, frame = r.i32(), r.u32(), r.string()
    names = [r.string() for _ in range(r.u32())]
    seqs = []
    for _ in range(3):
        seqs.append([r.f64() for _ in range(r.u32())])
    if not r.done():
        raise ValueError(f"{len(r.b) - r.o} bytes left over")
    return {"sec": sec, "nanosec": nanosec, "frame_id": frame, "name": names,
            "position": seqs[0], "velocity": seqs[1], "effort": seqs[2]}


def string_msg(data: bytes) -> str:
    r = Reader(data)
    s = r.string()
    if not r.done():
        raise ValueError("bytes left over")
    return s


class Writer:
    def __init__(self) -> None:
        self.b = bytearray()

    def _put(self, fmt: str, size: int, v) -> None:
        self.b += bytes((-len(self.b)) % size)
        self.b += struct.pack(fmt, v)

    def string(self, s: str) -> None:
        raw = s.encode() + b"\x00"
        self._put("<I", 4, len(raw))
        self.b += raw

    def bytes(self) -> bytes:
        return b"\x00\x01\x00\x00" + bytes(self.b)


def encode_joint_state(names, positions, velocity=(), effort=(), sec=0, nanosec=0) -> bytes:
    w = Writer()
    w._put("<i", 4, sec)
    w._put("<I", 4, nanosec)
    w.string("")
    w._put("<I", 4, len(names))
    for n in names:
        w.string(n)
    for seq in (positions, velocity, effort):
        w._put("<I", 4, len(seq))
        for v in seq:
            w._put("<d", 8, float(v))
    return w.bytes()
