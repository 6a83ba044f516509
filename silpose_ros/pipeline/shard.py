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
Live scale-out: n estimator processes share the sets of one camera_sync (parameter ``shard``).

``shard: "i/n"`` makes an estimator estimate only the sets that :func:`owner` gives to shard i; the
others skip them, counted. The owner is a stable hash of the set's stamp (its nanoseconds), modulo
n. Every estimator sees the same stamp for a set, so each set is estimated by exactly one of them,
with no coordination: that survives dropped sets, a restarted camera_sync or estimator, and
shards on different machines. A frame counter would not (camera_sync does not number its sets,
and a count restarts with the process). The hash (splitmix64) spreads regular stamps evenly; the
stamp itself modulo n would not (at 30 Hz from a clock of whole milliseconds, or at 25 Hz, every
stamp can be even).

Only single mode shares sets: tracking needs every frame in one process.
"""

from __future__ import annotations

import re

from silpose_ros.pipeline import health


_FORM = re.compile(r'^(\d+)/(\d+)$')
_MASK = (1 << 64) - 1


def parse(text: str) -> tuple[int, int]:
    """Return (i, n) of ``"i/n"``; ValueError saying what is expected."""
    m = _FORM.match(text.strip()) if isinstance(text, str) else None
    if m is None or not 0 <= int(m.group(1)) < int(m.group(2)):
        raise ValueError(f"must be 'i/n' with 0 <= i < n (e.g. '0/2' and '1/2' for two "
                         f'estimators), got {text!r}')
    return int(m.group(1)), int(m.group(2))


def owner(stamp_ns: int, count: int) -> int:
    """Return the shard (0 .. count − 1) that estimates the set stamped ``stamp_ns``."""
    x = (int(stamp_ns) + 0x9E3779B97F4A7C15) & _MASK
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & _MASK
    return (x ^ (x >> 31)) % count


def conflict(values: dict) -> str:
    """Why ``shard`` and ``mode`` of an estimator's parameter values exclude each other, or ''."""
    text = values.get('shard', '0/1')
    try:
        _, n = parse(text)
    except ValueError as exc:
        return f"parameter 'shard': {exc}"
    if n > 1 and values.get('mode') != 'single':
        return (f"parameter 'shard' = {text!r} shares the sets among {n} estimators, which needs "
                f"mode 'single' (got {values.get('mode')!r}): tracking needs every frame in one "
                "estimator; use shard '0/1' for tracking")
    return ''


class Shard:
    """Which sets this estimator takes, and how many it left to the other shards."""

    def __init__(self, text: str = '0/1'):
        self.text = text
        self.index, self.count = parse(text)
        self.taken = self.skipped = 0

    def owns(self, stamp_ns: int) -> bool:
        """Return whether this shard estimates the set ``stamp_ns``; count it either way."""
        mine = self.count == 1 or owner(stamp_ns, self.count) == self.index
        if mine:
            self.taken += 1
        else:
            self.skipped += 1
        return mine

    def status(self, name: str) -> health.Status:
        if self.count == 1:
            text = 'shard 0/1: every set estimated here'
        else:
            text = (f'shard {self.index}/{self.count}: {self.taken} sets taken, {self.skipped} '
                    f'left to the other {self.count - 1} shard(s)')
        values = [('shard', f'{self.index}/{self.count}'), ('sets taken', str(self.taken)),
                  ('sets of other shards', str(self.skipped))]
        return health.Status(health.OK, f'{name}: shard', text, values)
