"""Supervision of a control loop's inputs, ROS-free: stamp checks, rejection counts, watchdogs.

The controller node (and the plant's command timeout) keep their logic here so it can be
tested without ROS:

- :class:`StampGate` refuses samples that are stale (older than the last sample answered) or
  that go backwards on their own topic (older than the newest sample of that topic);
- :class:`Rejections` counts rejected messages per reason and knows whether any is recent;
- :class:`Watchdog` trips when nothing valid arrived for ``timeout_s`` of wall clock, and
  tells the caller once per outage;
- :class:`LatencyHistogram` collects loop latencies in constant memory (a soak of hours at
  1 kHz must not grow) and gives their percentiles.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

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


class LatencyHistogram:
    """Latencies [s] in fixed bins of ``bin_s`` up to ``max_s`` (one overflow bin above).

    Constant memory whatever the number of samples; a percentile is the upper edge of the bin
    that holds it (so it errs high by at most ``bin_s``; in the overflow bin it is the
    maximum), the maximum and mean are exact.
    """

    def __init__(self, bin_s: float = 1e-5, max_s: float = 0.1) -> None:
        self.bin_s = float(bin_s)
        self.counts = np.zeros(int(round(max_s / bin_s)) + 1, dtype=np.int64)
        self.count = 0
        self.total_s = 0.0
        self.max_s = 0.0

    def add(self, latency_s: float) -> None:
        self.counts[min(int(latency_s / self.bin_s), self.counts.size - 1)] += 1
        self.count += 1
        self.total_s += latency_s
        self.max_s = max(self.max_s, latency_s)

    def percentile(self, p: float) -> float:
        """The p-th percentile [s] (0 < p <= 100); nan without samples."""
        if self.count == 0:
            return float('nan')
        k = int(np.searchsorted(np.cumsum(self.counts), p / 100.0 * self.count))
        if k >= self.counts.size - 1:
            return self.max_s
        return min((k + 1) * self.bin_s, self.max_s)

    @property
    def mean_s(self) -> float:
        return self.total_s / self.count if self.count else float('nan')

    def summary_ms(self) -> dict[str, float]:
        """p50, p99, max and mean in milliseconds, and the number of samples."""
        return {'p50_ms': self.percentile(50) * 1e3, 'p99_ms': self.percentile(99) * 1e3,
                'max_ms': self.max_s * 1e3, 'mean_ms': self.mean_s * 1e3, 'n': self.count}
