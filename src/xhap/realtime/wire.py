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

Version 2, a perceptually coded stream (:mod:`xhap.codec`): packets are sent only when the
coder decides, so the sample index and the packet's own number travel apart:

    offset  size  field
    0       2     magic 0x4858
    2       1     version (2)
    3       1     flags: bit 0, a keep-alive
    4       4     sample index (tick) of the force, uint32
    8       4     packet number, uint32 (consecutive: a gap is a lost packet)
    12      4     sender timestamp, uint32 microseconds (monotonic, wraps after 71 min)
    16      12    force x, y, z, float32 (N)
    28      4     CRC-32 of bytes 0..27, uint32
"""

from __future__ import annotations

import struct
import zlib

MAGIC, VERSION, VERSION_CODED = 0x4858, 1, 2
KEEPALIVE = 0x01
_HEAD = struct.Struct(">HBBIQfff")
_CODED = struct.Struct(">HBBIIIfff")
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


def encode_coded(tick: int, packet: int, keepalive: bool, timestamp_us: int, force) -> bytes:
    body = _CODED.pack(MAGIC, VERSION_CODED, KEEPALIVE if keepalive else 0, tick & 0xFFFFFFFF,
                       packet & 0xFFFFFFFF, timestamp_us & 0xFFFFFFFF, float(force[0]),
                       float(force[1]), float(force[2]))
    return body + struct.pack(">I", zlib.crc32(body))


def decode_coded(data: bytes) -> tuple[int, int, bool, tuple[float, float, float]]:
    """(tick, packet number, keep-alive, force) of a version-2 packet; BadPacket otherwise."""
    if len(data) != SIZE:
        raise BadPacket(f"size {len(data)} != {SIZE}")
    body, (crc,) = data[:-4], struct.unpack(">I", data[-4:])
    if zlib.crc32(body) != crc:
        raise BadPacket("checksum")
    magic, version, flags, tick, packet, _ts, fx, fy, fz = _CODED.unpack(body)
    if magic != MAGIC or version != VERSION_CODED:
        raise BadPacket("magic/version")
    return tick, packet, bool(flags & KEEPALIVE), (fx, fy, fz)


def physical(force, limit: float) -> bool:
    """Whether a received force is finite and within ``limit`` N on every axis (a packet with
    a valid checksum can still carry NaN or 1e38): what the operators render."""
    return all(abs(f) <= limit for f in force)             # NaN compares false


def tick_of(data: bytes) -> int:
    """The sample index of a packet of either version (-1 for anything else): what the loss
    emulator drops by."""
    try:
        return decode(data)[0]
    except BadPacket:
        pass
    try:
        return decode_coded(data)[0]
    except BadPacket:
        return -1
