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

"""The estimator's ``shard`` parameter without ROS: parsing, the owner of a stamp, the counts."""

import collections

import pytest
from silpose_ros.pipeline import params, shard
from silpose_ros.pipeline.params import ParameterError


T0 = 1_700_000_000_000_000_000


@pytest.mark.parametrize('text', ['', '1', '2/2', '-1/2', '0/0', 'a/b', '1/2/3', 0])
def test_bad_shards_are_refused_naming_the_form(text):
    with pytest.raises(ValueError, match=r"must be 'i/n' with 0 <= i < n"):
        shard.parse(text)
    with pytest.raises(ParameterError, match="parameter 'shard'"):
        params.resolve('estimator', {'shard': text})


def test_shards_other_than_one_need_single_mode():
    ok = params.resolve('estimator', {'shard': '1/2', 'mode': 'single'})
    params.estimator_config(ok)
    with pytest.raises(ParameterError, match=r"'shard' = '1/2'.*needs mode 'single'.*tracking"):
        params.estimator_config(params.resolve('estimator', {'shard': '1/2'}))  # tracking default
    params.estimator_config(params.resolve('estimator', {'shard': '0/1'}))  # tracking: fine


def test_the_owner_is_fixed_by_the_stamp_alone():
    # Shards of different runs, machines and versions must agree: these values never change.
    assert [shard.owner(T0 + k * 33_000_000, 2) for k in range(12)] == [
        0, 0, 1, 0, 1, 0, 1, 1, 0, 1, 1, 0]
    assert [shard.owner(s, 3) for s in (0, 1, 2, 10**18, T0 + 250_000_000)] == [1, 2, 1, 0, 0]


@pytest.mark.parametrize('period', [33_000_000, 33_333_333, 40_000_000])
@pytest.mark.parametrize('n', [2, 3, 4])
def test_regular_stamps_are_spread_evenly(period, n):
    # every stamp of a 25 Hz clock is even: stamp % 2 would give shard 1 nothing
    counts = collections.Counter(shard.owner(T0 + k * period, n) for k in range(3000))
    assert sorted(counts) == list(range(n))
    assert all(abs(c - 3000 / n) < 0.1 * 3000 / n for c in counts.values()), counts


def test_each_stamp_taken_by_exactly_one_of_n_shards():
    shards = [shard.Shard(f'{i}/3') for i in range(3)]
    stamps = [T0 + k * 40_000_000 for k in range(300)]
    for s in stamps:
        assert sum(sh.owns(s) for sh in shards) == 1
    assert sum(sh.taken for sh in shards) == 300
    assert all(sh.taken + sh.skipped == 300 and sh.taken > 0 for sh in shards)
    status = shards[1].status('estimator')
    assert status.name == 'estimator: shard'
    assert status.message == (f'shard 1/3: {shards[1].taken} sets taken, {shards[1].skipped} '
                              'left to the other 2 shard(s)')
    assert dict(status.values)['sets of other shards'] == str(shards[1].skipped)
    alone = shard.Shard()
    assert all(alone.owns(s) for s in stamps) and alone.skipped == 0
    assert alone.status('estimator').message == 'shard 0/1: every set estimated here'
