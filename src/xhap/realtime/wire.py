"""The force packet on the wire: 32 bytes = 256 bits (the paper's packet size).

    offset  size  field
    0       2     magic 0x4858 ("HX"), big-endian
    2       1     version (1)
    3       1     flags (0)
    4       4     sequence number, uint32 (= sample index)
    8       8     sender timestamp, uint64 microseconds (monotonic clock)
    16      12    force x, y, z, float32 (N)
    28      4     CRC-32 of bytes 0..27, uint32

All fields big-endian (network order).
"""

from __future__ import annotations

import struct
import zlib

MAGIC, VERSION = 0x4858, 1
_HEAD = struct.Struct(">HBBIQfff")
SIZE = _HEAD.size + 4          # 32


class BadPacket(ValueError):
    pass


def encode(seq: int, timestamp_us: int, force) -> bytes:
    body = _HEAD.pack(MAGIC, VERSION, 0, seq & 0xFFFFFFFF, timestamp_us & (2 ** 64 - 1),
                      float(force[0]), float(force[1]), float(force[2]))
    return body + struct.pack(">I", zlib.crc32(body))


def decode(data: bytes) -> tuple[int, int, tuple[float, float, float]]:
    """(seq, timestamp_us, force); raises BadPacket for anything that is not a valid packet."""
    if len(data) != SIZE:
        raise BadPacket(f"size {len(data)} != {SIZE}")
    body, (crc,) = data[:-4], struct.unpack(">I", data[-4:])
    if zlib.crc32(body) != crc:
        raise BadPacket("checksum")
    magic, version, _flags, seq, ts, fx, fy, fz = _HEAD.unpack(body)
    if magic != MAGIC or version != VERSION:
        raise BadPacket("magic/version")
    return seq, ts, (fx, fy, fz)
