"""builtin_interfaces/Time <-> integer nanoseconds."""

from __future__ import annotations

from builtin_interfaces.msg import Time


def stamp_to_ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_stamp(ns: int) -> Time:
    ns = int(ns)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def make_header(frame_id: str, stamp=None):
    from std_msgs.msg import Header
    h = Header(frame_id=frame_id)
    if stamp is not None:
        h.stamp = ns_to_stamp(stamp) if isinstance(stamp, int) else stamp
    return h
