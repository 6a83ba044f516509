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

"""``silpose bench --live`` for a few seconds: the report's fields are there and add up."""

import json
import os
import subprocess

import pytest


pytest.importorskip('rclpy')

from ros_helpers import cli, graph_env  # noqa: E402


DOMAIN_ID = '98'


@pytest.mark.parametrize('executor', ['multi', 'events'])
def test_live_runs_briefly_and_reports_rate_drops_latency_and_cpu(tmp_path, executor):
    out = tmp_path / 'live.json'
    proc = subprocess.run(
        cli('bench', '--live', '--seconds', '5', '--executor', executor, '--json', str(out)),
        cwd=tmp_path,
        env=dict(os.environ, **graph_env(DOMAIN_ID), PYTHONUNBUFFERED='1'),
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert 'verdict:' in proc.stdout and 'median latency < 100 ms' in proc.stdout
    assert 'core-ms/set' in proc.stdout
    r = json.loads(out.read_text())
    assert r['command'] == 'silpose bench --live' and r['params'] == ['live']
    assert r['rate_hz'] == 30.0 and r['frame_policy'] == 'all' and r['settle_s'] == 1.0
    assert r['executor'] == executor
    assert 4.0 < r['seconds'] < 8.0
    s = r['after_settle']
    assert s['sets_sent'] > 10 and s['sets_sent'] == s['joint_states'] + s['sets_unanswered']
    assert s['joint_states'] > 0 and s['sets_estimated'] >= 0
    assert s['answered_rate_hz'] == pytest.approx(s['joint_states'] / s['seconds'], rel=0.01)
    lat = s['latency_ms']
    assert 0 < lat['p50'] <= lat['p90'] <= lat['p99'] <= lat['max']
    stages = {'camera_sync', 'estimator', 'executor', 'dds', 'replay', 'other'}
    assert set(s['cpu_s']) == stages and all(v >= 0 for v in s['cpu_s'].values())
    assert s['cpu_s']['camera_sync'] > 0 and s['cpu_s']['estimator'] > 0
    assert sum(s['cpu_s'].values()) <= s['process_cpu_s'] + 0.5
    assert set(s['dropped_by_cause']) == {'camera_sync', 'estimator'}
    assert r['target'] == {'rate_hz': 30.0, 'sets_dropped': 0, 'median_latency_ms_below': 100.0}
    assert isinstance(r['meets_target'], bool) and r['exceptions'] == []


def test_live_refuses_a_run_too_short_to_settle(tmp_path):
    proc = subprocess.run(cli('bench', '--live', '--seconds', '0.5'), cwd=tmp_path,
                          env=dict(os.environ, **graph_env(DOMAIN_ID)), capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2 and 'longer than 1 s' in proc.stderr
