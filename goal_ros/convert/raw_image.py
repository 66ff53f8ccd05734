"""A sensor_msgs/Image read straight from its serialized (CDR) bytes.

A subscription with ``raw=True`` hands over the serialized message; ``RawImage`` parses
the few header fields and keeps ``data`` as a zero-copy view into those bytes, so a 21 MB
semantic map is one buffer in the receiving node instead of two (the CPU cost of taking it
is the middleware's and the same either way: msgs_doc/transport.md). ``RawImage`` has the
attributes the converters read (``header.stamp``, ``header.frame_id``, ``height``,
``width``, ``encoding``, ``is_bigendian``, ``step``, ``data``), so ``image_to_array`` and
friends take it as they take an ``Image``.

Layout (XCDR1, as rmw_fastrtps writes it): a 4-byte encapsulation header (0x00 0x01 =
little endian, 0x00 0x00 = big endian), then the fields in order, each primitive aligned
to its size counted from the end of that header; strings are a uint32 length (with the
terminating NUL) and the bytes; ``data`` is a uint32 count and the bytes.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from goal_ros.convert.errors import ImageError

_BODY = 4          # alignment is counted from the end of the encapsulation header


@dataclass(frozen=True)
class RawStamp:
    sec: int
    nanosec: int


@dataclass(frozen=True)
class RawHeader:
    stamp: RawStamp
    frame_id: str


@dataclass(frozen=True)
class RawImage:
    """An Image's fields; ``data`` is a memoryview into the serialized bytes."""

    header: RawHeader
    height: int
    width: int
    encoding: str
    is_bigendian: int
    step: int
    data: memoryview


class _Reader:
    def __init__(self, buf, little: bool):
        self.buf, self.pos, self.end = buf, _BODY, '<' if little else '>'

    def _align(self, n: int) -> None:
        self.pos = _BODY + -(-(self.pos - _BODY) // n) * n

    def _take(self, fmt: str, size: int):
        self._align(size)
        if self.pos + size > len(self.buf):
            raise ImageError('serialized Image is truncated')
        (value,) = struct.unpack_from(self.end + fmt, self.buf, self.pos)
        self.pos += size
        return value

    def u32(self) -> int:
        return self._take('I', 4)

    def i32(self) -> int:
        return self._take('i', 4)

    def u8(self) -> int:
        return self._take('B', 1)

    def string(self) -> str:
        n = self.u32()
        if n == 0 or self.pos + n > len(self.buf) or self.buf[self.pos + n - 1] != 0:
            raise ImageError('serialized Image has a malformed string field')
        text = bytes(self.buf[self.pos:self.pos + n - 1]).decode('utf-8', errors='replace')
        self.pos += n
        return text

    def octets(self) -> memoryview:
        n = self.u32()
        if self.pos + n > len(self.buf):
            raise ImageError(f'serialized Image data of {n} bytes is truncated')
        view = memoryview(self.buf)[self.pos:self.pos + n]
        self.pos += n
        return view


def parse_raw_image(buf) -> RawImage:
    """``RawImage`` of the serialized bytes of a sensor_msgs/Image; ``ImageError`` if they
    are not one."""
    if not isinstance(buf, (bytes, bytearray, memoryview)):
        raise ImageError(f'expected serialized bytes, got {type(buf).__name__}')
    if len(buf) < _BODY or buf[0] != 0 or buf[1] not in (0, 1):
        raise ImageError('not a CDR-serialized message (bad encapsulation header)')
    r = _Reader(buf, little=buf[1] == 1)
    stamp = RawStamp(r.i32(), r.u32())
    frame_id = r.string()
    height, width = r.u32(), r.u32()
    encoding = r.string()
    is_bigendian = r.u8()
    step = r.u32()
    data = r.octets()
    return RawImage(RawHeader(stamp, frame_id), height, width, encoding, is_bigendian, step,
                    data)


def as_image(msg):
    """An Image-like message from a ``raw=True`` subscription (bytes) or an ``Image``."""
    if isinstance(msg, (bytes, bytearray, memoryview)):
        return parse_raw_image(msg)
    return msg
