"""Supervision of a control loop's inputs, ROS-free: stamp checks, rejection counts, watchdogs.

The controller node (and the plant's command timeout) keep their logic here so it can be
tested without ROS:

- :class:`StampGate` refuses samples that are stale (older than the last sample answered) or
  that go backwards on their own topic (older than the newest sample of that topic);
- :class:`Rejections` counts rejected messages per reason and knows whether any is recent;
- :class:`Watchdog` trips when nothing valid arrived for ``timeout_s`` of wall clock, and
  tells the caller once per outage.
"""
from __future__ import annotations

from dataclasses import dataclass, field

# Why a received state message was refused (the keys of the counts on /diagnostics).
REASONS = ('non_finite', 'length', 'names', 'stale', 'backwards')


class StampGate:
    """Stamp checks of the halves of a sample (links, motors), in integer nanoseconds.

    ``check(topic, ns)`` returns None (accept) or the reason: 'stale' when ns is older than
    the last answered sample (a re-sent copy of the answered sample itself is accepted: the
    node answers it with the same command), 'backwards' when ns is older than the newest
    stamp accepted on that topic. :meth:`reset` forgets every stamp (a new time base, e.g. a
    restarted plant whose clock starts again at zero).
    """

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.answered: int | None = None
        self.newest: dict[str, int] = {}

    def check(self, topic: str, ns: int) -> str | None:
        if self.answered is not None and ns < self.answered:
            return 'stale'
        newest = self.newest.get(topic)
        if newest is not None and ns < newest:
            return 'backwards'
        return None

    def accept(self, topic: str, ns: int) -> None:
        self.newest[topic] = max(ns, self.newest.get(topic, ns))

    def answer(self, ns: int) -> None:
        self.answered = ns if self.answered is None else max(ns, self.answered)


@dataclass
class Rejections:
    """Rejected messages per reason, and when the last one happened (monotonic seconds)."""

    counts: dict[str, int] = field(default_factory=lambda: dict.fromkeys(REASONS, 0))
    last_at: float | None = None

    def add(self, reason: str, now: float) -> int:
        self.counts[reason] = self.counts.get(reason, 0) + 1
        self.last_at = now
        return self.total

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def recent(self, now: float, window_s: float) -> bool:
        """True when a message was rejected within the last ``window_s``."""
        return self.last_at is not None and now - self.last_at <= window_s


class Watchdog:
    """Trips when no valid input came for ``timeout_s`` (wall clock, monotonic seconds).

    Disarmed until the first :meth:`feed`. :meth:`poll`, called periodically (at about a
    quarter of the timeout), returns True once per outage, when it trips. A poll that comes
    late (the process itself was not scheduled for more than ``2 * poll_period_s``) does not
    trip: input may be waiting in the queue, and it gets one more period to arrive.
    :meth:`feed` after a trip ends the outage (``tripped`` becomes False; ``trips`` counts).
    """

    def __init__(self, timeout_s: float, poll_period_s: float | None = None) -> None:
        self.timeout_s = float(timeout_s)
        self.poll_period_s = poll_period_s if poll_period_s else self.timeout_s / 4.0
        self.last_feed: float | None = None
        self.last_poll: float | None = None
        self.tripped = False
        self.trips = 0

    @property
    def armed(self) -> bool:
        return self.last_feed is not None

    def feed(self, now: float) -> bool:
        """Valid input at ``now``; returns True when it ends an outage."""
        self.last_feed = now
        if self.tripped:
            self.tripped = False
            return True
        return False

    def silent_for(self, now: float) -> float:
        return 0.0 if self.last_feed is None else now - self.last_feed

    def poll(self, now: float) -> bool:
        late = self.last_poll is not None and now - self.last_poll > 2.0 * self.poll_period_s
        self.last_poll = now
        if self.tripped or not self.armed or late:
            return False
        if now - self.last_feed > self.timeout_s:
            self.tripped = True
            self.trips += 1
            return True
        return False
