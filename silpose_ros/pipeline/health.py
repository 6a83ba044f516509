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
How a stage is doing, on one steady clock.

counters, per-report windows, per-stream activity, and failures by cause with their last example.
ROS-free; the nodes turn a :class:`Status` into a ``diagnostic_msgs`` one.

In the manner of diagnostic_updater's FrequencyStatus and TimeStampStatus: callbacks and workers
``tick`` (``received``, ``count``, ``error``, ``took``), and a report takes a :class:`Window` (what
happened since the last report) to judge. The clock is steady (``time.monotonic``): with
``use_sim_time`` and a paused bag the ROS clock stands still, a node's health does not.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass, field
import threading
import time
from typing import Callable, Sequence


# The levels of diagnostic_msgs/DiagnosticStatus.
OK, WARN, ERROR = 0, 1, 2


@dataclass
class Status:
    """
    A diagnostics entry without message classes.

    Level (OK/WARN/ERROR), name, message, (key, text) pairs.
    """

    level: int
    name: str
    message: str
    values: list = field(default_factory=list)


@dataclass
class Window:
    """What happened between two reports."""

    seconds: float
    counts: collections.Counter
    stream_rates: list  # messages/s per stream
    errors: dict  # cause -> count in this window

    def rate(self, key: str) -> float:
        return self.counts[key] / self.seconds


@dataclass
class _Cause:
    count: int = 0
    example: str = ''
    at: float = 0.0


class Health:
    """
    Counters of one stage, thread-safe.

    ``streams`` names the inputs (cameras) whose silence is watched.
    """

    def __init__(
        self,
        streams: Sequence[str],
        silent_after: float,
        clock: Callable[[], float] = time.monotonic,
        times_kept: int = 300,
    ):
        self.streams = list(streams)
        self.silent_after = float(silent_after)
        self._clock = clock
        self._lock = threading.Lock()
        self._start = self._last_report = clock()
        self.totals: collections.Counter = collections.Counter()
        self._window: collections.Counter = collections.Counter()
        n = len(self.streams)
        self._rx = [0] * n
        self._rx_window = [0] * n
        self._last_rx: list = [None] * n
        self._causes: dict[str, _Cause] = {}
        self._error_window: collections.Counter = collections.Counter()
        self._times: collections.deque = collections.deque(maxlen=times_kept)

    def now(self) -> float:
        """Return the time on this health's steady clock, seconds."""
        return self._clock()

    # ------------------------------------------------------------------------------- ticks
    def received(self, i: int) -> None:
        """Stream ``i`` delivered a message."""
        with self._lock:
            self._rx[i] += 1
            self._rx_window[i] += 1
            self._last_rx[i] = self._clock()

    def count(self, key, n: int = 1) -> None:
        with self._lock:
            self.totals[key] += n
            self._window[key] += n

    def error(self, cause: str, example: str) -> int:
        """
        Return a failure of kind ``cause`` (e.g. the exception's type).

        Returns how many of that kind so far.
        """
        with self._lock:
            c = self._causes.setdefault(cause, _Cause())
            c.count += 1
            c.example = example
            c.at = self._clock()
            self._error_window[cause] += 1
            self.totals['errors'] += 1
            self._window['errors'] += 1
            return c.count

    def took(self, seconds: float) -> None:
        with self._lock:
            self._times.append(float(seconds))

    # ------------------------------------------------------------------------------- reads
    def received_counts(self) -> list[int]:
        with self._lock:
            return list(self._rx)

    def times(self) -> list[float]:
        with self._lock:
            return list(self._times)

    def errors(self) -> dict[str, tuple[int, str]]:
        """Return cause -> (count, last example)."""
        with self._lock:
            return {k: (c.count, c.example) for k, c in self._causes.items()}

    def silent(self) -> list[int]:
        """
        Streams without a message for ``silent_after`` s.

        (never heard of: counted from the start).
        """
        now = self._clock()
        with self._lock:
            last = list(self._last_rx)
        return [
            i
            for i, t in enumerate(last)
            if (t is None and now - self._start > self.silent_after)
            or (t is not None and now - t > self.silent_after)
        ]

    def heard_from_any(self) -> bool:
        with self._lock:
            return any(t is not None for t in self._last_rx)

    def take_window(self) -> Window:
        """Return what happened since the previous call; start the next window."""
        now = self._clock()
        with self._lock:
            seconds = max(now - self._last_report, 1e-9)
            self._last_report = now
            w = Window(
                seconds,
                self._window,
                [c / seconds for c in self._rx_window],
                dict(self._error_window),
            )
            self._window = collections.Counter()
            self._rx_window = [0] * len(self._rx_window)
            self._error_window = collections.Counter()
        return w

    # ------------------------------------------------------------------------------- reports
    def time_values(self, what: str = 'set') -> list[tuple[str, str]]:
        times = self.times()
        if not times:
            return [(f'time per {what} mean (ms)', 'n/a'), (f'time per {what} max (ms)', 'n/a')]
        return [
            (f'time per {what} mean (ms)', f'{1e3 * sum(times) / len(times):.2f}'),
            (f'time per {what} max (ms)', f'{1e3 * max(times):.2f}'),
        ]

    def error_statuses(self, name: str, window: Window) -> list[Status]:
        """
        One entry per cause of failure.

        ERROR while it happened in ``window``, else OK with its history.
        """
        now = self._clock()
        out = []
        with self._lock:
            causes = sorted(self._causes.items())
        for cause, c in causes:
            recent = window.errors.get(cause, 0)
            level = ERROR if recent else OK
            text = (
                f'{recent} in the last {window.seconds:.1f} s: {c.example}'
                if recent
                else f'none for {now - c.at:.0f} s'
            )
            out.append(
                Status(
                    level,
                    f'{name}: {cause}',
                    text,
                    [
                        ('count', str(c.count)),
                        ('last example', c.example),
                        ('seconds since the last', f'{now - c.at:.1f}'),
                    ],
                )
            )
        return out


def flow_status(
    input_rate: float, output_rate: float, what_in: str, what_out: str
) -> tuple[int, str] | None:
    """
    Return the level of a stage whose output should follow its input.

    ERROR when input arrives and nothing comes out, WARN when the output falls under half the
    input; None when the flow is fine.
    """
    if input_rate <= 0.0:
        return None
    if output_rate <= 0.0:
        return ERROR, f'{what_in} arrive at {input_rate:.1f} Hz but no {what_out} come out'
    if output_rate < 0.5 * input_rate:
        return (
            WARN,
            f'{what_out} at {output_rate:.1f} Hz, under half the {what_in} ({input_rate:.1f} Hz)',
        )
    return None
