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

"""Approximate-time synchroniser, without ROS."""

import pytest
from silpose_ros.core.stamps import from_ns, stamp_to_ns, to_ns
from silpose_ros.pipeline.sets import (
    ApproximateTimeSynchronizer,
    DUPLICATE,
    LATE,
    OUT_OF_ORDER,
    QUEUE_FULL,
    RESET,
    SetAssembler,
    SUPERSEDED,
    UNMATCHED,
)


MS = 1_000_000


def _feed(sync, events):
    out = []
    for stream, t_ms, item in events:
        out += sync.add(stream, int(t_ms * MS), item)
    return out


def test_groups_within_slop_and_stamp_is_first_camera():
    s = ApproximateTimeSynchronizer(['a', 'b', 'c'], queue_size=5, slop=0.01)
    sets = _feed(s, [('b', 101, 'b0'), ('c', 99, 'c0'), ('a', 100, 'a0')])
    assert len(sets) == 1
    (st,) = sets
    assert st.items == ('a0', 'b0', 'c0')  # configured order, not arrival order
    assert st.stamp == 100 * MS and st.stamps == (100 * MS, 101 * MS, 99 * MS)
    assert st.spread == pytest.approx(0.002)
    assert s.stats.sets == 1 and s.stats.dropped_total() == 0


def test_interleaved_streams_at_30hz_with_jitter():
    s = ApproximateTimeSynchronizer(['a', 'b', 'c', 'd'], queue_size=10, slop=0.01)
    events = []
    for k in range(30):
        for j, n in enumerate('abcd'):
            events.append((n, k * 33.3 + (j - 1.5) * 1.5, (n, k)))
    sets = _feed(s, events)
    assert len(sets) == 30
    assert all(st.spread <= 0.01 for st in sets)
    assert [st.items[0][1] for st in sets] == list(range(30))
    assert all(len({it[1] for it in st.items}) == 1 for st in sets)


def test_outside_slop_is_not_grouped_and_old_heads_are_dropped():
    s = ApproximateTimeSynchronizer(['a', 'b'], queue_size=5, slop=0.005)
    assert _feed(s, [('a', 0, 0), ('b', 20, 0)]) == []
    assert s.stats.dropped[UNMATCHED] == [1, 0]  # a@0 can never match b's stream any more
    sets = _feed(s, [('a', 21, 1)])
    assert len(sets) == 1 and sets[0].stamps == (21 * MS, 20 * MS)


def test_missing_stream_fills_queues_and_drops_oldest():
    s = ApproximateTimeSynchronizer(['a', 'b'], queue_size=3, slop=0.01)
    assert _feed(s, [('a', t, t) for t in range(0, 100, 10)]) == []
    assert s.queued() == [3, 0]
    assert s.stats.dropped[QUEUE_FULL] == [7, 0]
    assert s.stats.received == [10, 0]
    assert s.stats.dropped_by_stream() == {'a': 7, 'b': 0}


def test_superseded_head_gives_tighter_set():
    s = ApproximateTimeSynchronizer(['a', 'b'], queue_size=5, slop=0.02)
    # a has two candidates queued before b arrives; the second is closer to b
    sets = _feed(s, [('a', 0, 'a0'), ('a', 15, 'a1'), ('b', 14, 'b0')])
    assert len(sets) == 1 and sets[0].items == ('a1', 'b0')
    assert s.stats.dropped[SUPERSEDED] == [1, 0] and s.stats.dropped[UNMATCHED] == [0, 0]


def test_out_of_order_inserted_late_and_duplicates_dropped():
    s = ApproximateTimeSynchronizer(['a', 'b'], queue_size=5, slop=0.005)
    _feed(s, [('a', 40, 'a40'), ('a', 20, 'a20')])  # out of order, but still useful
    assert s.stats.out_of_order == [1, 0]
    sets = _feed(s, [('b', 21, 'b21')])
    assert [st.items for st in sets] == [('a20', 'b21')]
    # older than what already left the queue: too late
    _feed(s, [('a', 10, 'a10'), ('b', 21, 'again')])
    assert s.stats.dropped[LATE] == [1, 0]
    assert s.stats.dropped[DUPLICATE] == [0, 1]
    _feed(s, [('a', 40, 'dup')])
    assert s.stats.dropped[DUPLICATE] == [1, 1]
    sets = _feed(s, [('b', 41, 'b41')])
    assert [st.items for st in sets] == [('a40', 'b41')]


def test_jump_back_resets_queues():
    s = ApproximateTimeSynchronizer(['a', 'b'], queue_size=5, slop=0.005, reset_on_jump_back=1.0)
    _feed(s, [('a', 5000, 0), ('b', 5001, 0), ('a', 5033, 1)])
    assert s.stats.sets == 1
    sets = _feed(s, [('a', 0, 'a0'), ('b', 1, 'b0')])  # a bag replayed from the start
    assert s.stats.resets == 1 and s.stats.dropped[RESET] == [1, 0]
    assert [st.items for st in sets] == [('a0', 'b0')]


def test_single_stream_and_validation():
    s = ApproximateTimeSynchronizer(['only'], queue_size=1, slop=0.0)
    assert len(s.add('only', 1, 'x')) == 1
    assert len(s.add(0, 2, 'y')) == 1
    with pytest.raises(KeyError, match='unknown stream'):
        s.add('nope', 3, None)
    with pytest.raises(ValueError, match='unique'):
        ApproximateTimeSynchronizer(['a', 'a'])
    with pytest.raises(ValueError, match='queue_size'):
        ApproximateTimeSynchronizer(['a'], queue_size=0)
    with pytest.raises(ValueError, match='slop'):
        ApproximateTimeSynchronizer(['a'], slop=-1)


def test_stamp_to_ns_and_stats_dict():
    class Stamp:
        sec, nanosec = 3, 5

    assert to_ns(3, 5) == stamp_to_ns(Stamp) == 3_000_000_005
    assert from_ns(3_000_000_005) == (3, 5) and from_ns(-1) == (-1, 999_999_999)
    s = ApproximateTimeSynchronizer(['a', 'b'])
    d = s.stats.as_dict()
    assert d['received'] == {'a': 0, 'b': 0} and set(d['dropped']) >= {QUEUE_FULL, UNMATCHED, LATE}


# ------------------------------------------------------------------------------------------------
# SetAssembler
def test_assembler_completes_sets_of_identical_stamps_in_order():
    a = SetAssembler(3, queue_size=4)
    assert a.add(0, 10 * MS, 'a0').complete is None
    assert a.add(1, 10 * MS, 'b0').complete is None
    out = a.add(2, 10 * MS, 'c0')
    assert out.complete == (10 * MS, ['a0', 'b0', 'c0'], False) and a.last_ns == 10 * MS
    # a stamp not newer than the last set is refused: equal is a duplicate, older is out of order
    assert a.add(0, 10 * MS, 'late').refused == DUPLICATE
    assert a.add(1, 5 * MS, 'older').refused == OUT_OF_ORDER
    assert a.refused[DUPLICATE] == [1, 0, 0] and a.refused[OUT_OF_ORDER] == [0, 1, 0]


def test_assembler_gives_up_what_can_no_longer_complete():
    a = SetAssembler(2, queue_size=2)
    a.add(0, 20 * MS, 'a1')  # camera 1 never sends 20 ms
    a.add(0, 30 * MS, 'a2')
    out = a.add(0, 40 * MS, 'a3')  # a third waiting stamp: the oldest is given up
    assert out.incomplete == [[1]] and a.incomplete == 1 and a.missing == [0, 1]
    a.add(1, 40 * MS, 'b3')  # completes 40 ms: 30 ms, older, can no longer complete in order
    assert a.incomplete == 2 and a.missing == [0, 2] and a.last_ns == 40 * MS
    # a second item for a waiting stamp replaces the first, and is counted
    a.add(0, 50 * MS, 'x')
    a.add(0, 50 * MS, 'y')
    assert a.add(1, 50 * MS, 'b').complete[1] == ['y', 'b'] and a.replaced == [1, 0]


def test_assembler_starts_over_when_stamps_jump_back():
    a = SetAssembler(1, queue_size=2, jump_back_s=1.0)
    a.add(0, 5_000 * MS, 'a')
    out = a.add(0, 1_000 * MS, 'b')  # 4 s back: a bag played again, not a late image
    assert out.complete == (1_000 * MS, ['b'], True) and not out.refused
