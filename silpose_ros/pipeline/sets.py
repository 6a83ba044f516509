"""Approximate-time synchronisation of N message streams (like message_filters' ApproximateTimeSynchronizer).
No ROS here: stamps are integer nanoseconds, items are anything.

Contract:
- Each stream keeps up to ``queue_size`` messages sorted by stamp; when full, the oldest is dropped.
- A set holds exactly one message per stream and is emitted as soon as the oldest queued message of every
  stream (the heads) lie within ``slop`` seconds of each other (max stamp - min stamp <= slop).
- A head that cannot belong to any future set is dropped: when the heads span more than ``slop``, the oldest head
  is too old for the stream with the newest head (whose later messages are newer still), so it goes.
- Before emitting, a head is dropped as *superseded* when the next message of its own stream, already queued,
  would make the set tighter. Matching is greedy otherwise (no waiting for future messages, hence no added
  latency); with free-running cameras this can pair a looser set than the optimum when ``slop`` exceeds half the
  frame period, but every emitted set still lies within ``slop``.
- **Set stamp**: the stamp of the first stream in the configured order (``SyncSet.stamp``). It is an actual
  input stamp, so downstream results can be matched to the images of that camera exactly.
- Out-of-order stamps: a message older than the newest queued one of its stream is inserted in order and counted
  (``out_of_order``). One not newer than the last message that left its queue is too late and is dropped
  (``late``); an equal stamp to a queued one is dropped (``duplicate``). A jump back by more than
  ``reset_on_jump_back`` seconds (a bag replayed in a loop, a simulator reset) clears every queue (``reset``)
  and starts afresh.

Dropped messages are counted per stream and per reason in :attr:`ApproximateTimeSynchronizer.stats`.
"""
from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from typing import Any, Hashable, Sequence

# (sec, nanosec) -> ns under the name camera_sync and the tests know it by here.
from silpose_ros.core.stamps import to_ns as stamp_to_ns  # noqa: F401

QUEUE_FULL = "queue_full"
UNMATCHED = "unmatched"
SUPERSEDED = "superseded"
LATE = "late"
DUPLICATE = "duplicate"
RESET = "reset"
DROP_REASONS = (QUEUE_FULL, UNMATCHED, SUPERSEDED, LATE, DUPLICATE, RESET)


@dataclass(frozen=True)
class SyncSet:
    stamp: int  # ns; the stamp of the first stream in the configured order
    stamps: tuple[int, ...]  # ns, one per stream, in the configured order
    items: tuple[Any, ...]

    @property
    def spread(self) -> float:
        """max - min stamp, seconds."""
        return (max(self.stamps) - min(self.stamps)) * 1e-9


@dataclass
class SyncStats:
    names: tuple[str, ...]
    received: list[int]
    out_of_order: list[int]
    dropped: dict[str, list[int]]  # reason -> per stream
    sets: int = 0
    resets: int = 0
    max_spread: float = 0.0  # seconds, over the emitted sets

    def dropped_total(self, reason: str | None = None) -> int:
        if reason is not None:
            return sum(self.dropped[reason])
        return sum(sum(v) for v in self.dropped.values())

    def dropped_by_stream(self) -> dict[str, int]:
        return {n: sum(self.dropped[r][i] for r in DROP_REASONS) for i, n in enumerate(self.names)}

    def as_dict(self) -> dict:
        return {
            "sets": self.sets, "resets": self.resets, "max_spread_s": self.max_spread,
            "received": dict(zip(self.names, self.received)),
            "out_of_order": dict(zip(self.names, self.out_of_order)),
            "dropped": {r: dict(zip(self.names, v)) for r, v in self.dropped.items()},
        }


@dataclass
class _Queue:
    stamps: list[int] = field(default_factory=list)
    items: list[Any] = field(default_factory=list)
    last_out: int | None = None  # stamp of the last message that left this queue

    def pop_head(self):
        self.last_out = self.stamps[0]
        self.stamps.pop(0)
        return self.items.pop(0)


class ApproximateTimeSynchronizer:
    """Group messages of ``len(names)`` streams whose stamps lie within ``slop`` seconds."""

    def __init__(self, names: Sequence[Hashable], queue_size: int = 10, slop: float = 0.02,
                 reset_on_jump_back: float = 1.0):
        if len(names) < 1:
            raise ValueError("at least one stream is needed")
        if len(set(names)) != len(names):
            raise ValueError(f"stream names must be unique, got {list(names)}")
        if int(queue_size) < 1:
            raise ValueError(f"queue_size must be >= 1, got {queue_size}")
        if not slop >= 0.0:
            raise ValueError(f"slop must be >= 0 seconds, got {slop}")
        self.names = tuple(names)
        self._index = {n: i for i, n in enumerate(self.names)}
        self.queue_size = int(queue_size)
        self.slop_ns = int(round(slop * 1e9))
        self.reset_ns = int(round(reset_on_jump_back * 1e9)) if reset_on_jump_back > 0 else None
        self._queues = [_Queue() for _ in self.names]
        n = len(self.names)
        self.stats = SyncStats(self.names, [0] * n, [0] * n, {r: [0] * n for r in DROP_REASONS})

    @property
    def slop(self) -> float:
        return self.slop_ns * 1e-9

    def index(self, stream: Hashable | int) -> int:
        if stream in self._index:
            return self._index[stream]
        if isinstance(stream, int) and 0 <= stream < len(self.names):
            return stream
        raise KeyError(f"unknown stream {stream!r}; streams: {list(self.names)}")

    def queued(self) -> list[int]:
        return [len(q.stamps) for q in self._queues]

    def clear(self) -> None:
        """Drop everything queued (counted as ``reset``) and forget the stamp history."""
        for i, q in enumerate(self._queues):
            self.stats.dropped[RESET][i] += len(q.stamps)
            q.stamps.clear()
            q.items.clear()
            q.last_out = None

    def add(self, stream: Hashable | int, stamp_ns: int, item: Any) -> list[SyncSet]:
        """Queue one message; returns the sets completed by it (usually zero or one)."""
        i = self.index(stream)
        stamp_ns = int(stamp_ns)
        st = self.stats
        st.received[i] += 1
        q = self._queues[i]
        newest = q.stamps[-1] if q.stamps else q.last_out
        if self.reset_ns is not None and newest is not None and stamp_ns < newest - self.reset_ns:
            self.clear()
            st.resets += 1
        if q.last_out is not None and stamp_ns <= q.last_out:
            st.dropped[DUPLICATE if stamp_ns == q.last_out else LATE][i] += 1
            return []
        pos = bisect.bisect_left(q.stamps, stamp_ns)
        if pos < len(q.stamps) and q.stamps[pos] == stamp_ns:
            st.dropped[DUPLICATE][i] += 1
            return []
        if pos < len(q.stamps):
            st.out_of_order[i] += 1
        q.stamps.insert(pos, stamp_ns)
        q.items.insert(pos, item)
        if len(q.stamps) > self.queue_size:
            q.pop_head()
            st.dropped[QUEUE_FULL][i] += 1
        return self._match()

    def _match(self) -> list[SyncSet]:
        out = []
        queues, st = self._queues, self.stats
        while all(q.stamps for q in queues):
            heads = [q.stamps[0] for q in queues]
            lo, hi = min(heads), max(heads)
            oldest = heads.index(lo)
            if hi - lo > self.slop_ns:
                queues[oldest].pop_head()
                st.dropped[UNMATCHED][oldest] += 1
                continue
            q = queues[oldest]
            if len(q.stamps) > 1 and len(heads) > 1:
                others = heads[:oldest] + heads[oldest + 1:]
                nxt = q.stamps[1]
                if max(max(others), nxt) - min(min(others), nxt) < hi - lo:
                    q.pop_head()
                    st.dropped[SUPERSEDED][oldest] += 1
                    continue
            items = tuple(q.pop_head() for q in queues)
            st.sets += 1
            st.max_spread = max(st.max_spread, (hi - lo) * 1e-9)
            out.append(SyncSet(heads[0], tuple(heads), items))
        return out
