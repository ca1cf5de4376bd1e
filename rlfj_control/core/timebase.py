"""Simulated time <-> message stamps, one conversion for every node and the offline run.

Stamps carry integer nanoseconds; every consumer turns them back into seconds with
:func:`from_ns`, and the offline simulator passes its time through the same round trip, so a
lockstep ROS run and an offline run feed the law identical times.
"""
from __future__ import annotations


def to_ns(t: float) -> int:
    """Seconds to integer nanoseconds (rounded to nearest)."""
    return int(round(t * 1e9))


def from_ns(ns: int) -> float:
    """Integer nanoseconds to seconds."""
    return ns / 1e9


def stamp_ns(stamp) -> int:
    """builtin_interfaces/Time (sec, nanosec) to integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def set_stamp(stamp, ns: int) -> None:
    """Write integer nanoseconds into a builtin_interfaces/Time."""
    stamp.sec, stamp.nanosec = divmod(ns, 1_000_000_000)
