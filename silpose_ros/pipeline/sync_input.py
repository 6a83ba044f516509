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
What camera_sync does with each image before its set is processed.

The camera's measured clock offset (:class:`ClockOffsets`), the refusal of an image whose camera is
off by more than the slop, approximate-time grouping with cameras left out after a timeout
(:class:`~silpose_ros.pipeline.sets.ApproximateTimeSynchronizer`) and the drop-oldest queue of
sets for the worker (:class:`SetIntake`). ROS-free; the caller holds its own lock.

**Clock offset.** Images of one instant reach one host together. So for each recent image of a
camera and the image of another camera that arrived nearest to it, (difference of stamps) -
(difference of arrival times) is the two clocks' offset, whatever the stamps' own pace (a bag
replayed at another rate, stamps that stand still) and however the images were paired. A pair's
offset is the median over the camera's recent images, and a camera's the median of its pairs'
(with 0 for itself), so one camera off leaves the others at 0: one whose clock runs 200 ms ahead
shows +0.2 s. The arrival time is the caller's clock (the node's ROS clock); a camera is judged
once it and another have ``min_samples`` images.
"""

from __future__ import annotations

import collections
from typing import Sequence

import numpy as np
from silpose_ros.pipeline import health
from silpose_ros.pipeline.sets import ApproximateTimeSynchronizer, CLOCK_OFFSET


class ClockOffsets:
    """Per camera: (arrival, stamp) of the last ``window`` images, ns; offsets every ``every``."""

    def __init__(self, n: int, window: int = 30, min_samples: int = 10, every: int = 8):
        self._seen = [collections.deque(maxlen=int(window)) for _ in range(int(n))]
        self.min_samples = int(min_samples)
        self._every, self._added = int(every), 0
        self._cached: list | None = None

    def add(self, i: int, stamp_ns: int, arrival_ns: int) -> None:
        if arrival_ns > 0:  # 0: a ROS clock on sim time before the first /clock
            self._seen[i].append((int(arrival_ns), int(stamp_ns)))
            self._added += 1
            if self._added >= self._every:
                self._cached, self._added = None, 0

    def offsets(self) -> list[float | None]:
        """
        Return each camera's offset from the rig's clock, seconds (None: not measured yet).

        Positive: its stamps run ahead of the other cameras'.
        """
        if self._cached is None:
            self._cached = self._compute()
        return self._cached

    def _compute(self) -> list[float | None]:
        seen = []
        for q in self._seen:
            a = np.array(q, dtype=np.int64).reshape(-1, 2)
            seen.append(a[np.argsort(a[:, 0], kind='stable')] if len(a) >= self.min_samples
                        else None)
        out: list[float | None] = []
        for i, mine in enumerate(seen):
            pairs = []
            for j, other in enumerate(seen):
                if mine is None or other is None or j == i:
                    continue
                k = np.clip(np.searchsorted(other[:, 0], mine[:, 0]), 1, len(other) - 1)
                before = np.abs(other[k - 1, 0] - mine[:, 0]) <= np.abs(other[k, 0] - mine[:, 0])
                near = other[np.where(before, k - 1, k)]
                pairs.append(float(np.median((mine[:, 1] - near[:, 1])
                                             - (mine[:, 0] - near[:, 0]))))
            out.append(float(np.median([0.0, *pairs])) * 1e-9 if pairs else None)
        return out


TOLERANCE = 0.25  # a step counts as k periods when within a quarter period of k
# A step of more periods than PAUSE is the publisher pausing (the demo waiting for its first
# pose, a driver restarted), not frames lost on the way, and is left out: that long a step is a
# whole number of periods by chance. A best-effort subscription under load (silpose bench
# --qos' driver and subscriber on a busy 2-core host: 60-88 % lost at 30 Hz) lost mostly 1-4
# frames in a row, now and then 10-25, once 42.
PAUSE = 30
# Frames lost on the way leave gaps again and again: with fewer than MIN_GAPS gaps among its
# recent steps, a camera lost nothing that the stamps can show (a stream that stopped once,
# or a stand-in that sends when it is ready and was steady for a while).
MIN_GAPS = 5


def _missing(step_ns: int, period_ns: int) -> int:
    """Return the frames missing in one step of a steady stream (0: irregular, or a pause)."""
    k = step_ns / period_ns
    n = int(round(k))
    return n - 1 if 2 <= n <= PAUSE and abs(k - n) <= TOLERANCE else 0


class StampGaps:
    """
    Per camera: frames that never arrived, told by the gaps in its stamps.

    The rig's frame period is the shortest of the cameras' typical steps between their last
    ``window`` stamps (a camera that loses every other frame steps by two periods); a step of k
    periods (rounded, 2 <= k <= PAUSE) means k - 1 frames lost on the way (transport, a
    best-effort subscription under load) or never sent. That is judged over the last ``window``
    steps, so it follows the present: at least ``min_steps`` of them besides the pauses, 90 % of
    them and of their gaps whole numbers of periods (a steady stream), and MIN_GAPS gaps among
    them (loss, not a stream that stopped once). ``lost`` keeps the totals.
    """

    def __init__(self, n: int, window: int = 60, min_steps: int = 10):
        self._last: list[int | None] = [None] * int(n)
        self._steps = [collections.deque(maxlen=int(window)) for _ in range(int(n))]
        self.min_steps = int(min_steps)
        self.lost = [0] * int(n)
        self.seen = [0] * int(n)
        # the rig's period, measured again every REFRESH steps: add() runs for every image
        self._period: int | None = None
        self._since = 0

    REFRESH = 8

    def add(self, i: int, stamp_ns: int) -> None:
        last, self._last[i] = self._last[i], int(stamp_ns)
        self.seen[i] += 1
        if last is not None and stamp_ns > last:
            step = int(stamp_ns) - last
            self._steps[i].append(step)
            self._since += 1
            if self._period is None or self._since >= self.REFRESH:
                self._period, self._since = self.period_ns(), 0
            period = self._period
            # only a step of at least 1.75 periods can hold a lost frame (see _missing)
            if period and step > 1.5 * period:
                missing = self._missing_per_step(i, period)
                if missing is not None and missing.any():
                    self.lost[i] += _missing(step, period)

    def _own_period(self, i: int) -> int | None:
        q = self._steps[i]
        # the lower quartile: a run of lost frames must not stretch the period
        return (int(np.percentile(np.fromiter(q, np.int64, len(q)), 25))
                if len(q) >= self.min_steps else None)

    def _missing_per_step(self, i: int, period: int) -> np.ndarray | None:
        """Return the frames missing in each recent step but the pauses (None: not steady)."""
        q = self._steps[i]
        k = np.fromiter(q, np.int64, len(q)) / period
        k = k[k < PAUSE + 0.5]
        if len(k) < self.min_steps:
            return None
        n = np.rint(k)
        whole = np.abs(k - n) <= TOLERANCE
        gap = n >= 2
        if np.mean(whole) < 0.9 or (gap.any() and np.mean(whole[gap]) < 0.9):
            return None  # no steady frame rate (the demo, a triggered camera): gaps tell nothing
        if np.count_nonzero(gap) < MIN_GAPS:
            return np.zeros(len(k))
        return np.where(gap & whole, n - 1, 0)

    def period_ns(self) -> int | None:
        """Return the rig's frame period, ns (None until a camera has enough stamps)."""
        own = [p for p in (self._own_period(i) for i in range(len(self._steps))) if p]
        return min(own) if own else None

    def recent_loss(self, i: int) -> float | None:
        """Return the fraction of camera ``i``'s frames missing over the window (None: too few)."""
        period = self.period_ns()
        missing = self._missing_per_step(i, period) if period else None
        if missing is None:
            return None
        lost = float(missing.sum())
        return lost / (len(missing) + lost)


class SetIntake:
    """
    Images in, synchronised sets out into a drop-oldest work queue.

    An image of a camera whose clock offset exceeds ``max_offset`` is refused (counted as
    ``clock_offset``), so that camera is left out of the sets like a silent one once
    ``missing_after`` has passed; a set needs at least ``min_cameras`` cameras. The offset is
    measured against arrival times, which also hold each image's transport delay (a 640x480
    image over DDS on a busy host: tens of ms), so ``max_offset`` is wider than the slop; a
    camera off by more than half the slop is warned about. Counts ``sets_synchronised``,
    ``sets_degraded`` and ``worker_busy`` on ``hl``.
    """

    def __init__(self, names: Sequence[str], queue_size: int, slop: float, missing_after: float,
                 min_cameras: int, worker_queue: int, hl: health.Health,
                 max_offset: float = 0.1):
        self.sync = ApproximateTimeSynchronizer(names, queue_size, slop,
                                                missing_after=missing_after,
                                                min_streams=min_cameras)
        self.offsets = ClockOffsets(len(names))
        self.gaps = StampGaps(len(names))
        self.reliability = ['?'] * len(names)  # of each image subscription, for the advice
        self.work: collections.deque = collections.deque(maxlen=int(worker_queue))
        self.health = hl
        self.slop = float(slop)
        self.max_offset = float(max_offset)
        self.last_missing: tuple = ()  # the cameras left out of the newest set

    def add(self, i: int, stamp_ns: int, item, arrival_ns: int,
            received_ns: int | None = None) -> bool:
        """
        Take camera ``i``'s image; return whether a set went into ``work``.

        ``received_ns``: when the transport received it (DDS's received_timestamp), which the
        clock offsets use where given: ``arrival_ns`` (the node's clock in the callback) also holds
        the time the image waited in a reliable subscription's queue.
        """
        self.offsets.add(i, stamp_ns, received_ns if received_ns else arrival_ns)
        self.gaps.add(i, stamp_ns)
        offset = self.offsets.offsets()[i]
        if offset is not None and abs(offset) > self.max_offset:
            self.sync.refuse(i, CLOCK_OFFSET)
            sets = []
        else:
            sets = self.sync.add(i, stamp_ns, item, arrival_ns)
        for s in sets:
            self.health.count('sets_synchronised')
            if s.missing:
                self.health.count('sets_degraded')
            self.last_missing = s.missing
            if len(self.work) == self.work.maxlen:
                self.health.count('worker_busy')
            self.work.append(s)
        return bool(sets)

    def offset_texts(self) -> list[str]:
        """Return the per-camera offsets as the diagnostics show them, ms."""
        return ['n/a' if o is None else f'{1e3 * o:+.1f}' for o in self.offsets.offsets()]

    def loss_warnings(self, limit: float = 0.1) -> list[str]:
        """Return a text per camera that lost more than ``limit`` of its frames of late."""
        out = []
        for i, name in enumerate(self.sync.names):
            loss = self.gaps.recent_loss(i)
            if loss is None or loss <= limit:
                continue
            fix = ('its subscription is best effort: make the driver publish reliable, with '
                   'image_qos auto (the default) or reliable'
                   if self.reliability[i] == 'best_effort' else
                   'lower the camera rate or image size, or free CPU on this host')
            out.append(f'{name} lost {100 * loss:.0f}% of its frames on the way (gaps in its '
                       f'stamps); {fix}')
        return out

    def offset_warnings(self) -> list[str]:
        """Return a text per camera whose offset exceeds half the slop."""
        out = []
        for name, o in zip(self.sync.names, self.offsets.offsets()):
            if o is not None and abs(o) > 0.5 * self.slop:
                what = ('its images are refused' if abs(o) > self.max_offset
                        else f'refused beyond {1e3 * self.max_offset:.0f} ms')
                out.append(f'{name} clock {1e3 * o:+.0f} ms off the rig ({what})')
        return out
