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

"""silpose bench --qos: one pairing measured end to end, and the pairing DDS refuses."""

import argparse

import pytest
from ros_helpers import graph_env

pytest.importorskip('rclpy')


def test_a_pairing_counts_what_arrives_and_an_incompatible_one_gets_nothing(monkeypatch):
    from silpose_ros.tools import bench_qos

    for k, v in graph_env('64').items():
        monkeypatch.setenv(k, v)
    args = argparse.Namespace(qos_rate=10.0, qos_seconds=1.5, qos_load=0)
    ok = bench_qos._pairing('reliable', ('reliable/10', 'reliable', 10), 'default', args)
    assert ok['error'] is None and ok['sent_per_camera'] >= 10
    assert set(ok['received']) == set(bench_qos.CAMERAS) and 0 < sum(ok['received'].values())
    assert 0.0 <= ok['loss'] < 1.0 and not ok['incompatible']
    refused = bench_qos._pairing('best_effort', ('reliable/1', 'reliable', 1), 'default', args)
    assert refused['incompatible'] and sum(refused['received'].values()) == 0
