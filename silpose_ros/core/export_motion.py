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
Estimated motion on the uniform frame grid that BVH, TRC and C3D files need.

No ROS here. An estimate exists for some image sets and not for others (nobody in view, a failed
set, a set the synchroniser dropped). The file formats have one frame rate and no time column of
their own (TRC's is informative only), so the sets are put on a grid: the frame time is the median
interval between consecutive stamps (gaps left out), and each set goes to the grid frame nearest
its stamp. A grid frame without an estimate stays empty (NaN); each format then says what it does
with empty frames (:func:`held`, blank TRC cells, invalid C3D points).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from silpose_ros.core.stamps import NS_PER_S


DEFAULT_RATE_HZ = 30.0  # for a single frame, which has no interval to measure


class ExportError(ValueError):
    """Motion that cannot be exported; the message names the file, joint or value."""


@dataclass
class Motion:
    """
    Joint values per stamp, in the avatar's joint order.

    ``poses`` rows are NaN for a stamp without an estimate.
    """

    stamps_ns: np.ndarray  # (N,) int64, increasing
    poses: np.ndarray  # (N, D) rad / m

    @property
    def valid(self) -> np.ndarray:
        return np.isfinite(self.poses).all(axis=1)

    @classmethod
    def from_frames(cls, dof: int, frames) -> 'Motion':
        """Build from (stamp_ns, pose or None) pairs in any order; a later duplicate stamp wins."""
        by_stamp = {}
        for stamp, pose in frames:
            by_stamp[int(stamp)] = pose
        stamps = np.array(sorted(by_stamp), dtype=np.int64)
        poses = np.full((len(stamps), dof), np.nan)
        for i, s in enumerate(stamps):
            if by_stamp[int(s)] is not None:
                poses[i] = np.asarray(by_stamp[int(s)], dtype=np.float64).reshape(dof)
        return cls(stamps, poses)


@dataclass
class Grid:
    """Motion on a uniform grid of frames."""

    rate_hz: float
    start_ns: int
    poses: np.ndarray  # (F, D), NaN rows where no estimate falls
    source: np.ndarray  # (F,) index into Motion's rows, -1 for an empty frame
    notes: list

    @property
    def frames(self) -> int:
        return int(self.poses.shape[0])

    @property
    def frame_time(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def times_s(self) -> np.ndarray:
        """Return each frame's time in seconds after the first frame."""
        return np.arange(self.frames) / self.rate_hz

    @property
    def empty(self) -> np.ndarray:
        return ~np.isfinite(self.poses).all(axis=1)


def to_grid(motion: Motion, rate_hz: float | None = None) -> Grid:
    """
    Put ``motion`` on a uniform grid of ``rate_hz`` (default: from the median stamp interval).

    Raises :class:`ExportError` when there is no estimate at all.
    """
    stamps = np.asarray(motion.stamps_ns, dtype=np.int64)
    if not motion.valid.any():
        raise ExportError('no estimated frame to export')
    notes = []
    steps = np.diff(stamps)
    steps = steps[steps > 0]
    own = None  # the stamps' own rate
    if steps.size:
        # The typical interval between consecutive sets: gaps (lost or failed sets) are
        # longer, so only intervals near the shortest quarter count.
        typical = steps[steps <= 1.5 * np.percentile(steps, 25)]
        own = NS_PER_S / float(np.median(typical))
    if rate_hz is None:
        rate_hz = own or DEFAULT_RATE_HZ
        if own is None:
            notes.append(f'one frame only: frame rate set to {DEFAULT_RATE_HZ:g} Hz')
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise ExportError(f'the frame rate must be positive, got {rate_hz}')
    step_ns = NS_PER_S / rate_hz
    start = int(stamps[0])
    slots = np.rint((stamps - start) / step_ns).astype(np.int64)
    n = int(slots[-1]) + 1
    poses = np.full((n, motion.poses.shape[1]), np.nan)
    source = np.full(n, -1, dtype=np.int64)
    off = np.abs(stamps - start - slots * step_ns)  # ns from the frame's time
    clash = 0
    for i, slot in enumerate(slots):
        j = source[slot]
        if j >= 0:
            clash += 1
            # an estimate beats none, then the nearer wins: at a --rate of half the stamps'
            # the first on each frame was often the set half a frame early
            if not motion.valid[i] or (motion.valid[j] and off[i] >= off[j]):
                continue
        source[slot] = i
        poses[slot] = motion.poses[i]
    if clash:
        why = (f'the stamps run at {own:.6g} Hz' if own and own > 1.01 * rate_hz
               else 'irregular stamps')
        notes.append(f'{clash} stamps fell on a frame already taken at {rate_hz:.6g} Hz '
                     f'({why}); the estimate nearest each frame is kept')
    gaps = n - len(stamps) + clash
    if gaps:
        notes.append(f'{gaps} frames of the {rate_hz:.6g} Hz grid have no image set (gaps in '
                     'the stamps)')
    return Grid(float(rate_hz), start, poses, source, notes)


def held(poses: np.ndarray) -> tuple[np.ndarray, int]:
    """
    Return (poses with every empty row filled, how many rows were filled).

    An empty frame holds the last estimated pose before it; empty frames before the first estimate
    take the first one.
    """
    out = np.array(poses, dtype=np.float64, copy=True)
    ok = np.isfinite(out).all(axis=1)
    if not ok.any():
        raise ExportError('no estimated frame to export')
    last = out[np.argmax(ok)]
    for i in range(len(out)):
        if ok[i]:
            last = out[i]
        else:
            out[i] = last
    return out, int((~ok).sum())
