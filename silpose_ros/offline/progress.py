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

"""``silpose process-bag``'s progress: a bar on a terminal, log lines otherwise."""

from __future__ import annotations

import math
import sys
import time

from silpose_ros.offline.settings import PROG


def _hms(seconds: float) -> str:
    if not math.isfinite(seconds):
        return '--:--'
    s = int(round(seconds))
    return (
        f'{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}'
        if s >= 3600
        else f'{s // 60:02d}:{s % 60:02d}'
    )


class Progress:
    """
    A bar with rate and ETA when stderr is a terminal.

    Otherwise one log line every ``every`` sets.
    """

    def __init__(self, total: int, every: int, stream=None, enabled: bool = True, prog=PROG):
        self.stream = stream or sys.stderr
        self.prog = prog
        self.tty = enabled and hasattr(self.stream, 'isatty') and self.stream.isatty()
        self.enabled = enabled
        self.total = max(0, int(total))
        self.every = max(1, int(every))
        self.t0 = time.monotonic()
        self._last_draw = 0.0
        self._last_logged = 0

    def update(self, done: int, estimated: int, skipped: int, final: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        elapsed = max(now - self.t0, 1e-9)
        rate = done / elapsed
        total = max(self.total, done)
        eta = (total - done) / rate if rate > 0 else float('inf')
        if self.tty:
            if not final and now - self._last_draw < 0.1:
                return
            self._last_draw = now
            frac = done / total if total else 1.0
            width = 28
            bar = '#' * int(frac * width) + '-' * (width - int(frac * width))
            self.stream.write(
                f'\r[{bar}] {done}/{total} sets {100 * frac:3.0f}%  {rate:5.2f} sets/s  '
                f'ETA {_hms(eta)}  estimated {estimated}, skipped {skipped} '
            )
            if final:
                self.stream.write('\n')
            self.stream.flush()
        elif final or done - self._last_logged >= self.every:
            self._last_logged = done
            self.stream.write(
                f'{self.prog}: {done}/{total} sets, {estimated} estimated, {skipped} skipped, '
                f'{rate:.2f} sets/s, elapsed {_hms(elapsed)}'
                + ('' if final else f', ETA {_hms(eta)}')
                + '\n'
            )
            self.stream.flush()
