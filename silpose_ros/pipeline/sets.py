# Copyright 2026 silpose_ros developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Approximate-time synchronisation of N message streams.

(like message_filters' ApproximateTimeSynchronizer). No ROS here: stamps are integer nanoseconds,
items are anything.

Contract:
- Each stream keeps up to ``queue_size`` messages sorted by stamp; when full, the oldest is
  dropped.
- A set holds exactly one message per stream and is emitted as soon as the oldest queued message of
  every stream (the heads) lie within ``slop`` seconds of each other (max stamp - min stamp <=
  slop).
- A head that cannot belong to any future set is dropped: when the heads span more than ``slop``,
  the oldest head is too old for the stream with the newest head (whose later messages are newer
  still), so it goes.
- Before emitting, a head is dropped as *superseded* when the next message of its own stream,
  already queued, would make the set tighter. Matching is greedy otherwise (no waiting for future
  messages, hence no added latency); with free-running cameras this can pair a looser set than the
  optimum when ``slop`` exceeds half the frame period, but every emitted set still lies within
  ``slop``.
- **Set stamp**: the stamp of the first stream in the configured order (``SyncSet.stamp``). It is
  an actual input stamp, so downstream results can be matched to the images of that camera exactly.
- Out-of-order stamps: a message older than the newest queued one of its stream is inserted in
  order and counted (``out_of_order``). One not newer than the last message that left its queue is
  too late and is dropped (``late``); an equal stamp to a queued one is dropped (``duplicate``). A
  jump back by more than ``reset_on_jump_back`` seconds (a bag replayed in a loop, a simulator
  reset) clears every queue (``reset``) and starts afresh.
- **Missing streams** (``missing_after`` > 0): a stream with nothing queued whose newest stamp lags
  the newest stamp of the others by more than ``missing_after`` seconds (a silent camera, or one
  whose images are refused) is left out: sets are then matched among the other streams, with
  None as its item and stamp, as long as at least ``min_streams`` are present; the set stamp is
  then the first *present* stream's. It is back in the next set once its images arrive again.
  The lag is measured in stamps, not wall time, so a bag replayed at any rate behaves alike.
- **Passed streams** (``leave_out_passed``, for a whole recording read in order): when the heads
  span more than ``slop``, a stream whose head is newer than the oldest head + ``slop`` has no
  message of that instant (its queue is sorted, so its later ones are newer still). The streams
  whose heads lie within the window then make a set without it, as long as there are
  ``min_streams`` of them; else the oldest head is dropped as usual. :meth:`flush` at the end of
  the input matches what is still queued, leaving out the streams with nothing queued.
- ``refuse(stream, reason)`` counts an image the caller would not pair (e.g. ``clock_offset``).

Dropped messages are counted per stream and per reason in
:attr:`ApproximateTimeSynchronizer.stats`.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from typing import Any, Hashable, Sequence


QUEUE_FULL = 'queue_full'
UNMATCHED = 'unmatched'
SUPERSEDED = 'superseded'
LATE = 'late'
DUPLICATE = 'duplicate'
RESET = 'reset'
CLOCK_OFFSET = 'clock_offset'  # refused by the caller: the camera's clock is off by over the slop
DROP_REASONS = (QUEUE_FULL, UNMATCHED, SUPERSEDED, LATE, DUPLICATE, RESET, CLOCK_OFFSET)


@dataclass(frozen=True)
class SyncSet:
    stamp: int  # ns; the stamp of the first present stream in the configured order
    stamps: tuple[int | None, ...]  # ns, one per stream, in the configured order; None: missing
    items: tuple[Any, ...]  # None for a missing stream

    @property
    def spread(self) -> float:
        """Return max - min stamp, seconds."""
        present = [t for t in self.stamps if t is not None]
        return (max(present) - min(present)) * 1e-9

    @property
    def missing(self) -> tuple[int, ...]:
        """Return the indices of the streams left out of this set."""
        return tuple(i for i, t in enumerate(self.stamps) if t is None)


@dataclass
class SyncStats:
    names: tuple[str, ...]
    received: list[int]
    out_of_order: list[int]
    dropped: dict[str, list[int]]  # reason -> per stream
    sets: int = 0
    degraded_sets: int = 0  # sets with a missing stream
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
            'sets': self.sets,
            'degraded_sets': self.degraded_sets,
            'resets': self.resets,
            'max_spread_s': self.max_spread,
            'received': dict(zip(self.names, self.received)),
            'out_of_order': dict(zip(self.names, self.out_of_order)),
            'dropped': {r: dict(zip(self.names, v)) for r, v in self.dropped.items()},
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

    def __init__(
        self,
        names: Sequence[Hashable],
        queue_size: int = 10,
        slop: float = 0.02,
        reset_on_jump_back: float = 1.0,
        missing_after: float = 0.0,
        min_streams: int | None = None,
        leave_out_passed: bool = False,
    ):
        if len(names) < 1:
            raise ValueError('at least one stream is needed')
        if len(set(names)) != len(names):
            raise ValueError(f'stream names must be unique, got {list(names)}')
        if int(queue_size) < 1:
            raise ValueError(f'queue_size must be >= 1, got {queue_size}')
        if not slop >= 0.0:
            raise ValueError(f'slop must be >= 0 seconds, got {slop}')
        self.names = tuple(names)
        self._index = {n: i for i, n in enumerate(self.names)}
        self.queue_size = int(queue_size)
        self.slop_ns = int(round(slop * 1e9))
        self.reset_ns = int(round(reset_on_jump_back * 1e9)) if reset_on_jump_back > 0 else None
        self._queues = [_Queue() for _ in self.names]
        n = len(self.names)
        self.missing_ns = int(round(missing_after * 1e9)) if missing_after > 0 else None
        self.min_streams = n if min_streams is None else max(1, min(int(min_streams), n))
        self.leave_out_passed = bool(leave_out_passed)
        self._flushing = False
        self._newest: list[int | None] = [None] * n  # newest stamp taken per stream
        self._first: int | None = None  # the first stamp taken from any stream
        # per stream, on the caller's clock: when another stream first sent a message newer than
        # this stream's newest (None: nothing is waiting for it, or no arrival times are given)
        self._pending: list[int | None] = [None] * n
        self.stats = SyncStats(self.names, [0] * n, [0] * n, {r: [0] * n for r in DROP_REASONS})

    @property
    def slop(self) -> float:
        return self.slop_ns * 1e-9

    def index(self, stream: Hashable | int) -> int:
        if stream in self._index:
            return self._index[stream]
        if isinstance(stream, int) and 0 <= stream < len(self.names):
            return stream
        raise KeyError(f'unknown stream {stream!r}; streams: {list(self.names)}')

    def queued(self) -> list[int]:
        return [len(q.stamps) for q in self._queues]

    def clear(self) -> None:
        """Drop everything queued (counted as ``reset``) and forget the stamp history."""
        for i, q in enumerate(self._queues):
            self.stats.dropped[RESET][i] += len(q.stamps)
            q.stamps.clear()
            q.items.clear()
            q.last_out = None
        self._newest = [None] * len(self.names)
        self._pending = [None] * len(self.names)
        self._first = None

    def refuse(self, stream: Hashable | int, reason: str) -> None:
        """Count an image of ``stream`` that the caller does not pair, under ``reason``."""
        i = self.index(stream)
        self.stats.received[i] += 1
        self.stats.dropped[reason][i] += 1

    def absent(self, now_ns: int | None = None) -> list[int]:
        """
        Return the streams left out of the next sets.

        Nothing queued, the newest stamp ``missing_after`` behind the others' newest, and (when
        the caller gives arrival times) ``missing_after`` has passed on the caller's clock since
        another stream first sent a message newer than this stream's newest. At a low frame rate
        the stamps of consecutive frames lie far apart, and a stream whose image of this frame is
        merely on its way is not missing.
        """
        if self.missing_ns is None or self._first is None:
            return []
        newest = max(t for t in self._newest if t is not None)
        return [
            i for i, (q, t, since) in enumerate(zip(self._queues, self._newest, self._pending))
            if not q.stamps and newest - (self._first if t is None else t) > self.missing_ns
            and (now_ns is None or since is None or now_ns - since > self.missing_ns)
        ]

    def add(self, stream: Hashable | int, stamp_ns: int, item: Any,
            now_ns: int | None = None) -> list[SyncSet]:
        """
        Queue one message; returns the sets completed by it (usually zero or one).

        ``now_ns``: its arrival on the caller's clock (None or 0: unknown), for :meth:`absent`.
        """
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
        if self._newest[i] is None or stamp_ns > self._newest[i]:
            self._newest[i] = stamp_ns
        self._pending[i] = None
        if now_ns:
            for k, t in enumerate(self._newest):
                if k != i and self._pending[k] is None and (t is None
                                                            or stamp_ns > t + self.slop_ns):
                    self._pending[k] = int(now_ns)
        if self._first is None:
            self._first = stamp_ns
        if len(q.stamps) > self.queue_size:
            q.pop_head()
            st.dropped[QUEUE_FULL][i] += 1
        return self._match(int(now_ns) if now_ns else None)

    def flush(self) -> list[SyncSet]:
        """
        At the end of the input: the sets still queued, without the streams that have nothing.

        Only with ``leave_out_passed`` (else nothing: a live stream's image may still come).
        """
        if not self.leave_out_passed:
            return []
        self._flushing = True
        try:
            return self._match()
        finally:
            self._flushing = False

    def _match(self, now_ns: int | None = None) -> list[SyncSet]:
        out = []
        st = self.stats
        while True:
            absent = self.absent(now_ns)
            if self._flushing:
                absent = [k for k, q in enumerate(self._queues) if not q.stamps]
            used = [k for k in range(len(self._queues)) if k not in absent]
            queues = [self._queues[k] for k in used]
            if len(used) < self.min_streams or not all(q.stamps for q in queues):
                return out
            heads = [q.stamps[0] for q in queues]
            lo, hi = min(heads), max(heads)
            oldest = heads.index(lo)
            if hi - lo > self.slop_ns:
                window = [k for k, h in enumerate(heads) if h - lo <= self.slop_ns]
                if not self.leave_out_passed or len(window) < self.min_streams:
                    queues[oldest].pop_head()
                    st.dropped[UNMATCHED][used[oldest]] += 1
                    continue
                # the others have passed this instant: a set of the window's streams without them
                used = [used[k] for k in window]
                queues = [queues[k] for k in window]
                heads = [heads[k] for k in window]
                hi = max(heads)
                oldest = heads.index(lo)
            q = queues[oldest]
            if len(q.stamps) > 1 and len(heads) > 1:
                others = heads[:oldest] + heads[oldest + 1:]
                nxt = q.stamps[1]
                if max(max(others), nxt) - min(min(others), nxt) < hi - lo:
                    q.pop_head()
                    st.dropped[SUPERSEDED][used[oldest]] += 1
                    continue
            stamps: list = [None] * len(self._queues)
            items: list = [None] * len(self._queues)
            for k, q in zip(used, queues):
                stamps[k], items[k] = q.stamps[0], q.pop_head()
            st.sets += 1
            st.degraded_sets += len(used) < len(self._queues)
            st.max_spread = max(st.max_spread, (hi - lo) * 1e-9)
            out.append(SyncSet(heads[0], tuple(stamps), tuple(items)))


@dataclass
class Assembled:
    """What one item did to a :class:`SetAssembler`."""

    complete: tuple | None = (
        None  # (stamp ns, items in stream order, restart) when it completed a set
    )
    refused: str = ''  # OUT_OF_ORDER or DUPLICATE when the item was not taken
    incomplete: list = field(
        default_factory=list
    )  # per set given up: the stream indices it lacked


OUT_OF_ORDER = 'out_of_order'


class SetAssembler:
    """
    Sets of one item per stream with *identical* stamps, as camera_sync publishes its silhouettes.

    In stamp order. ROS-free: the estimator node feeds it, and any other consumer of silhouette
    sets can.

    - Up to ``queue_size`` stamps wait for their missing items; beyond that the oldest is given up
      (incomplete).
    - A set completes when every stream has delivered; stamps older than it can no longer complete
      in order and are given up too.
    - An item not newer than the last completed set is refused (``duplicate`` when equal, else
      ``out_of_order``), unless it lies more than ``jump_back_s`` behind: a bag played again or a
      clock reset, which starts over, and the set that completes then says ``restart``.
    """

    def __init__(self, n_streams: int, queue_size: int = 10, jump_back_s: float = 1.0):
        self.n = int(n_streams)
        self.queue_size = int(queue_size)
        self.jump_back_ns = int(jump_back_s * 1e9)
        self.last_ns: int | None = None  # stamp of the newest complete set
        self._buffer: dict[
            int, list
        ] = {}  # stamp -> items per stream, in arrival order of the stamps
        self.refused = {OUT_OF_ORDER: [0] * self.n, DUPLICATE: [0] * self.n}
        self.replaced = [
            0
        ] * self.n  # a stream sent a second item for a waiting stamp: the later one is kept
        self.missing = [0] * self.n  # per stream: sets given up that lacked it
        self.incomplete = 0

    def _give_up(self, items, out: Assembled) -> None:
        lacking = [k for k, m in enumerate(items) if m is None]
        self.incomplete += 1
        for k in lacking:
            self.missing[k] += 1
        out.incomplete.append(lacking)

    def add(self, i: int, stamp_ns: int, item) -> Assembled:
        out = Assembled()
        last = self.last_ns
        if last is not None and stamp_ns <= last and last - stamp_ns < self.jump_back_ns:
            out.refused = DUPLICATE if stamp_ns == last else OUT_OF_ORDER
            self.refused[out.refused][i] += 1
            return out
        items = self._buffer.get(stamp_ns)
        if items is None:
            items = self._buffer[stamp_ns] = [None] * self.n
            while len(self._buffer) > self.queue_size:
                oldest = next(iter(self._buffer))
                self._give_up(self._buffer.pop(oldest), out)
        if items[i] is not None:
            self.replaced[i] += 1
        items[i] = item
        if all(m is not None for m in items):
            del self._buffer[stamp_ns]
            for old in [k for k in self._buffer if k < stamp_ns]:
                self._give_up(self._buffer.pop(old), out)
            restart = last is not None and stamp_ns < last
            self.last_ns = stamp_ns
            out.complete = (stamp_ns, items, restart)
        return out
