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
Tracking in overlapping segments (``--segment-length``, ``--segment-overlap``), stitched, checked.

The estimated sets (background sets left out) are numbered 0, 1, ... in recording order. Segment k
owns the sets ``k·L .. (k+1)·L − 1`` and starts O sets earlier, with a fresh search (no tracking
state), so it has found the person again by the time its own sets begin. The O sets where segments
k−1 and k overlap are estimated by both: that is the stitch, and it is checked. The two segments
agree when, at the last overlap set that both estimated, their keypoints lie within
``--stitch-tolerance`` cm of each other on average; the earlier segment's estimates are then kept
there. Where they disagree, the overlap takes the estimates of the segment whose mean residual over
it is lower, and the summary lists the stitch (stamp, distance, both residuals, which was kept).

The segmentation depends on L and O only, never on the number of workers, and every segment is
estimated from its sets and the configured seed alone: the result is the same in this process, over
``--jobs`` or on any cluster. A resumed run computes again the segments that hold a set not yet in
OUTPUT (their overlaps included), so it writes exactly what an uninterrupted run would.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass

import numpy as np


DEFAULT_LENGTH = 300  # sets: 10 s at 30 Hz; a fresh search every 10 s costs little
DEFAULT_OVERLAP = 30
DEFAULT_TOLERANCE_CM = 5.0


@dataclass(frozen=True)
class Plan:
    length: int
    overlap: int
    tolerance_cm: float


@dataclass
class Segment:
    index: int  # k
    start: int  # the number of its first set (k·L − O, or 0)
    tasks: list  # SetTask per set, in order


def plan_of(args, mode: str) -> Plan | None:
    """Return the segments the options ask for; None: no segments (single mode, or one track)."""
    length = getattr(args, 'segment_length', None)
    if mode != 'tracking' or not (length or getattr(args, 'cluster', None)):
        return None
    length = length or DEFAULT_LENGTH
    overlap = args.segment_overlap
    if overlap is None:
        overlap = min(DEFAULT_OVERLAP, length // 2)
    return Plan(length, overlap, args.stitch_tolerance)


def check_options(args) -> str:
    """Why the segment options are not allowed ('' if they are), naming the option."""
    length, overlap = getattr(args, 'segment_length', None), getattr(args, 'segment_overlap', None)
    if length is not None and length < 2:
        return f'--segment-length must be >= 2 sets, got {length}'
    if overlap is not None and not 0 <= overlap < (length or DEFAULT_LENGTH):
        return (f'--segment-overlap must be within 0 .. {(length or DEFAULT_LENGTH) - 1} (less '
                f'than --segment-length), got {overlap}')
    if not getattr(args, 'stitch_tolerance', 1.0) > 0:
        return f'--stitch-tolerance must be > 0 cm, got {args.stitch_tolerance}'
    return ''


def cut(plan: Plan, tasks, done):
    """
    Yield the segments of ``tasks`` (every estimated set, done ones included), as soon as complete.

    Segments whose sets are all in ``done`` (stamps already in OUTPUT) are left out.
    """
    length, overlap = plan.length, plan.overlap
    k, n, buf = 0, 0, []
    for task in tasks:
        buf.append(task)
        n += 1
        if n == (k + 1) * length:
            segment = Segment(k, max(0, k * length - overlap), buf)
            if any(t.stamp_ns not in done for t in buf):
                yield segment
            buf = buf[len(buf) - overlap:] if overlap else []
            k += 1
    if n > k * length:
        segment = Segment(k, max(0, k * length - overlap), buf)
        if any(t.stamp_ns not in done for t in buf):
            yield segment


def stitch(plan: Plan, earlier: Segment, a: list, later: Segment, b: list):
    """
    Return (the results for the overlap of two consecutive segments, the stitch's record).

    ``a`` and ``b`` are the segments' results; the overlap is ``later.start .. later.index·L − 1``.
    """
    end = later.index * plan.length
    span = range(later.start, end)
    ra = [a[p - earlier.start] for p in span]
    rb = [b[p - later.start] for p in span]
    both = [(x, y) for x, y in zip(ra, rb) if x.status == 'ok' and y.status == 'ok']
    record = {'segment': later.index, 'set': end, 'overlap_sets': len(span)}
    if not both:
        record.update(checked=False, agree=None, kept='earlier')
        return ra, record
    x, y = both[-1]
    dist = float(np.mean(np.linalg.norm(np.asarray(x.keypoints) - np.asarray(y.keypoints),
                                        axis=-1))) * 100.0
    res_a = float(np.mean([p.residual for p, _ in both]))
    res_b = float(np.mean([q.residual for _, q in both]))
    agree = dist <= plan.tolerance_cm
    kept = 'earlier' if agree or res_a <= res_b else 'later'
    record.update(checked=True, agree=agree, stamp_ns=x.stamp_ns, distance_cm=round(dist, 3),
                  residual_earlier=round(res_a, 6), residual_later=round(res_b, 6), kept=kept)
    return (ra if kept == 'earlier' else rb), record


def run_segments(executor, plan: Plan, tasks, done, emit, guard, say) -> dict:
    """Estimate the segments on ``executor``, emit the stitched results in order; the report."""
    from silpose_ros.offline.dispatch import run_in_order

    submitted: collections.deque = collections.deque()
    held = {}  # the last segment back, waiting for the next one to settle its overlap
    stitches: list[dict] = []

    def write(results):
        for r in results:
            if r.stamp_ns not in done:
                emit(r)

    def own(segment, results, upto=None):
        """Return the results of the segment's own sets (before ``upto``: the next one's)."""
        first = segment.index * plan.length - segment.start
        last = len(results) if upto is None else upto - segment.start
        return results[first:last]

    def arrived(results):
        segment = submitted.popleft()
        if held:
            prev, prev_results = held.pop('segment')
            if prev.index == segment.index - 1:
                tail, record = stitch(plan, prev, prev_results, segment, results)
                stitches.append(record)
                write(own(prev, prev_results, segment.start) + tail)
            else:
                write(own(prev, prev_results))
        held['segment'] = (segment, results)

    def submit(segment):
        submitted.append(segment)
        return executor.submit_segment(segment)

    run_in_order(executor.slots + 1, cut(plan, tasks, done), submit, arrived, guard)
    if held:
        prev, prev_results = held.pop('segment')
        write(own(prev, prev_results))
    bad = [s for s in stitches if s['checked'] and not s['agree']]
    for s in bad:
        say(f'warning: segments {s["segment"] - 1} and {s["segment"]} disagree at the stitch '
            f'before set {s["set"]} (stamp {s["stamp_ns"]}): keypoints {s["distance_cm"]:.1f} cm '
            f'apart (tolerance {plan.tolerance_cm:g}), residual {s["residual_earlier"]:.4f} vs '
            f'{s["residual_later"]:.4f}; kept the {s["kept"]} segment there')
    distances = [s['distance_cm'] for s in stitches if s['checked']]
    agreed = sum(1 for s in stitches if s['agree'])
    unchecked = sum(1 for s in stitches if not s['checked'])
    say(f'note: tracking in segments of {plan.length} sets overlapping by {plan.overlap}: '
        f'{len(stitches)} stitches, {agreed} agree, {len(bad)} disagree'
        + (f', {unchecked} unchecked (no set both estimated)' if unchecked else '')
        + (f'; keypoints at most {max(distances):.1f} cm apart' if distances else ''))
    return {
        'length': plan.length,
        'overlap': plan.overlap,
        'tolerance_cm': plan.tolerance_cm,
        'stitches': len(stitches),
        'agreed': agreed,
        'disagreed': bad,
        'unchecked': unchecked,
        'max_distance_cm': max(distances) if distances else None,
    }
