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

"""``silpose bench --soak`` for a few seconds: the RSS samples, counters and exceptions in JSON."""

import json
import os
import subprocess

import pytest


pytest.importorskip('rclpy')

from ros_helpers import cli, graph_env  # noqa: E402


DOMAIN_ID = '97'


def test_soak_runs_briefly_and_writes_rss_counters_and_exceptions(tmp_path):
    out = tmp_path / 'soak.json'
    proc = subprocess.run(
        cli('bench', '--soak', '--minutes', '0.1', '--json', str(out)),
        cwd=tmp_path,
        env=dict(os.environ, **graph_env(DOMAIN_ID), PYTHONUNBUFFERED='1'),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert 'verdict:' in proc.stdout and 'RSS growth < 50 MB' in proc.stdout
    r = json.loads(out.read_text())
    assert r['command'] == 'silpose bench --soak' and r['source'] == 'rendered into memory'
    samples = r['samples']
    assert len(samples) >= 3 and samples[0]['label'] == 'start' and samples[-1]['label'] == 'end'
    assert all(s['rss_mb'] > 0 for s in samples)
    assert [s['t_s'] for s in samples] == sorted(s['t_s'] for s in samples)
    assert r['rss_growth_mb'] == pytest.approx(r['rss_end_mb'] - r['rss_start_mb'], abs=0.11)
    assert r['sets_sent'] > 30 and samples[-1]['sets_published'] > 0
    assert samples[-1]['sets_estimated'] > 0
    cs, est = r['counters']['camera_sync'], r['counters']['estimator']
    assert cs['sets_published'] == samples[-1]['sets_published'] and 'errors' in cs
    assert est.get('sets_estimated', 0) >= samples[-1]['sets_estimated'] and 'errors' in est
    assert set(r['sets_dropped']) == {'camera_sync', 'estimator'}
    assert r['exceptions'] == [] and isinstance(r['node_errors'], dict)
    assert r['target'] == {'rss_growth_mb_below': 50.0, 'exceptions': 0}
    assert isinstance(r['meets_target'], bool)
