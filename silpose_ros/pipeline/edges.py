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
The edge cue between the live nodes: camera_sync's edge maps and the estimator's pairing. ROS-free.

camera_sync turns each set's colour images and silhouettes into edge distance maps
(:func:`edge_images`, mono8, ``core.edge_cue``) and publishes them beside the silhouettes, with
the same header. The estimator, while ``edge_weight`` > 0, keeps them by stamp
(:class:`EdgeInbox`) and pairs each silhouette set with the maps of *exactly* its stamp. A set
whose maps do not come (nobody publishes them, a lost message, a map refused for its encoding or
size) is estimated from Eq. 1 alone, and :meth:`EdgeInbox.status` says so on /diagnostics: never
silently.

camera_sync publishes a set's maps before its silhouettes, so they are normally there when the
set is complete. A set whose maps are not there yet waits up to ``wait_s`` for them, but only
while maps have been coming: without a publisher no set waits.
"""

from __future__ import annotations

import collections
import threading
import time
from typing import Callable, Sequence

from silpose_ros.core.edge_cue import edge_maps, to_mono8
from silpose_ros.pipeline import health


EDGE_ENCODINGS = ('mono8', '8UC1')
MISSING = 'missing'  # a 0x0 map: the camera is missing from camera_sync's set, as its silhouette
WAIT_S = 0.1  # how long a set waits for maps that are on their way (they are published first)
KEEP = 30  # stamps whose maps wait for their silhouette set; older ones are given up
WINDOW = 30  # the sets the diagnostics judge


def edge_images(cameras, frames, silhouettes, map_fn=map) -> list:
    """
    Return one set's edge maps as mono8 images, in camera order; None where there is no silhouette.

    ``frames``: the decoded camera images, ``silhouettes`` camera_sync's working-resolution masks
    (None: the camera is missing from the set); ``map_fn`` may be a thread pool's map.
    """
    return [None if m is None else to_mono8(m)
            for m in edge_maps(cameras, frames, silhouettes, map_fn=map_fn)]


def map_problem(topic: str, encoding: str, width: int, height: int, resolution) -> str:
    """Return why an edge map cannot be used ('' when it can; 0x0 is a missing camera)."""
    w, h = resolution
    if encoding not in EDGE_ENCODINGS:
        return f"{topic}: edge maps must be mono8, got '{encoding}'"
    if (width, height) not in ((w, h), (0, 0)):
        return (f"{topic}: edge map is {width}x{height}, the parameter 'resolution' is {w}x{h} "
                '(camera_sync and estimator must agree)')
    return ''


class EdgeInbox:
    """
    Edge maps by stamp and camera, paired with silhouette sets by exact stamp; thread-safe.

    ``cameras``: the names; ``topics`` the edge topic of each (for the diagnostics' text).
    """

    def __init__(self, cameras: Sequence[str], topics: Sequence[str], keep: int = KEEP,
                 window: int = WINDOW, wait_s: float = WAIT_S, jump_back_s: float = 1.0,
                 clock: Callable[[], float] = time.monotonic):
        self.cameras, self.topics = list(cameras), list(topics)
        self.keep, self.wait_s, self._clock = int(keep), float(wait_s), clock
        # a stamp this far behind the last set is a restart (a bag played again), as the
        # estimator's SetAssembler judges it, not a late map
        self.jump_back_ns = int(jump_back_s * 1e9)
        self._cond = threading.Condition()
        self._maps: dict[int, list] = {}  # stamp -> map per camera (None: not received)
        self._last_taken: int | None = None
        self._expect = True  # maps have been coming: a set may wait for its own
        self._window: collections.deque = collections.deque(maxlen=int(window))
        self.received = [0] * len(self.cameras)
        # with_edges, without_edges, refined, late, refused, waits
        self.totals = collections.Counter()
        self.last_refusal = ''

    def add(self, i: int, ns: int, item) -> None:
        """Keep camera ``i``'s map of stamp ``ns``: an (H, W) uint8 array, or MISSING for 0x0."""
        with self._cond:
            self.received[i] += 1
            last = self._last_taken
            if last is not None and ns <= last and last - ns < self.jump_back_ns:
                self.totals['late'] += 1  # its set is estimated already (or was given up)
                return
            maps = self._maps.get(ns)
            if maps is None:
                maps = self._maps[ns] = [None] * len(self.cameras)
                while len(self._maps) > self.keep:  # the first to come, also after a restart
                    del self._maps[next(iter(self._maps))]
            maps[i] = item
            self._expect = True
            self._cond.notify_all()

    def refuse(self, reason: str) -> None:
        """Count a map that could not be used (its encoding or size, ``map_problem``)."""
        with self._cond:
            self.totals['refused'] += 1
            self.last_refusal = reason

    def clear(self) -> None:
        """Forget every map waiting (edge_weight set to 0: the subscriptions are gone)."""
        with self._cond:
            self._maps.clear()
            self._window.clear()
            self._expect = True

    def _lacking(self, ns: int, present: Sequence[bool]) -> list[int]:
        maps = self._maps.get(ns) or [None] * len(self.cameras)
        return [k for k, p in enumerate(present) if p and (maps[k] is None or maps[k] is MISSING)]

    def take(self, ns: int, present: Sequence[bool]) -> list | None:
        """
        Return the maps of the set at ``ns`` (None for a camera not ``present``), or None.

        None when a present camera's map did not come within ``wait_s`` (at once while none have
        been coming); the outcome is counted for :meth:`status`. Maps of older stamps are given
        up.
        """
        present = [bool(p) for p in present]
        with self._cond:
            if self._lacking(ns, present) and self._expect:
                self.totals['waits'] += 1
                deadline = self._clock() + self.wait_s
                while self._lacking(ns, present) and self._clock() < deadline:
                    self._cond.wait(max(0.0, deadline - self._clock()))
            lacking = self._lacking(ns, present)
            maps = self._maps.pop(ns, None) or [None] * len(self.cameras)
            for old in [k for k in self._maps if k < ns]:
                del self._maps[old]
            self._last_taken = ns  # sets come in stamp order, or start over
            self._expect = not lacking
            self._window.append(tuple(lacking))
            self.totals['without_edges' if lacking else 'with_edges'] += 1
        if lacking:
            return None
        return [m if p else None for m, p in zip(maps, present)]

    def refined(self) -> None:
        """Count a set whose estimate was refined with its maps."""
        with self._cond:
            self.totals['refined'] += 1

    def counters(self) -> dict:
        with self._cond:
            t = self.totals
            return {'edge_maps_received': dict(zip(self.cameras, self.received)),
                    'sets_with_edges': t['with_edges'], 'sets_without_edges': t['without_edges'],
                    'sets_refined_with_edges': t['refined'], 'edge_maps_late': t['late'],
                    'edge_maps_refused': t['refused']}

    def status(self, name: str, weight: float, pattern: str) -> health.Status:
        """
        Return the diagnostics entry of the edge cue, over the last sets.

        WARN while sets lack their maps (estimated with Eq. 1 alone), naming the topics and the
        fix; OK while every set has them. ``pattern``: the ``edge_topic`` parameter.
        """
        with self._cond:
            window = list(self._window)
            refusal = self.last_refusal
        c = self.counters()
        values = [('edge_weight', f'{weight:g}'), ('edge_topic', pattern),
                  ('sets refined with edges', str(c['sets_refined_with_edges'])),
                  ('sets without edges', str(c['sets_without_edges'])),
                  ('edge maps late', str(c['edge_maps_late'])),
                  ('edge maps refused', str(c['edge_maps_refused']))]
        values += [(f'edge maps received {cam}', str(n))
                   for cam, n in c['edge_maps_received'].items()]
        if refusal:
            values.append(('last edge map refused', refusal))
        key = f'{name}: edges'
        without = [lacking for lacking in window if lacking]
        if not window:
            return health.Status(health.OK, key, f'edge_weight {weight:g}: waiting for sets',
                                 values)
        if not without:
            return health.Status(health.OK, key, f'refining with edge maps: {len(window)} of the '
                                 f'last {len(window)} sets', values)
        cams = sorted({k for lacking in without for k in lacking})
        topics = (', '.join(self.topics[k] for k in cams) if len(cams) < max(3, len(self.topics))
                  else f'{self.topics[0]} (nor the other {len(cams) - 1} edge topics)')
        text = (f'edge_weight {weight:g} but no {topics} for '
                f'{len(without)} of the last {len(window)} sets (those estimated with Eq. 1 '
                'alone): camera_sync publishes them while subscribed; are the silhouettes '
                f"camera_sync's, with edge_topic '{pattern}'?")
        if refusal:
            text += f' Last refused: {refusal}'
        return health.Status(health.WARN, key, text, values)
