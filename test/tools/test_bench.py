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

"""silpose bench runs the Table 1 protocol end to end and writes every figure it prints."""

import json
import subprocess
import sys

import pytest
from silpose_ros.tools.bench import _parse_rows, format_table, PAPER_TABLE1, run_rows


def test_paper_table_has_the_16_rows_with_22_dof_test_counts():
    assert len(PAPER_TABLE1) == 16
    for w, h, nover, nlimit, tests, *_ in PAPER_TABLE1:
        assert tests == nover * 22 and w / h == 4 / 3


def test_row_selection_and_errors():
    assert _parse_rows('all', quick=False) == list(range(1, 17))
    assert _parse_rows('1,5', quick=False) == [1, 5]
    with pytest.raises(SystemExit, match='within 1..16'):
        _parse_rows('0,17', quick=False)
    with pytest.raises(SystemExit, match='numbers'):
        _parse_rows('a', quick=False)


def test_rows_estimate_from_silhouettes_and_score_against_truth():
    rows, fig2, renderer = run_rows([4], frames=2, seed=5, truth_renderer='exact')
    (r,) = rows
    assert renderer == 'exact-cpu' and fig2 is None
    assert (r['width'], r['height'], r['nover'], r['nlimit']) == (80, 60, 2, 1)
    assert r['frames'] == 2 and r['max_tests_per_step'] == 44
    assert 0 < r['silhouette_residual'] < 1 and r['positional_residual_cm'] > 0
    assert r['evaluations'] > 44 and r['evaluations_per_s'] > 0 and r['seconds'] > 0
    assert r['paper']['positional_residual_cm'] == 16.15
    assert '80x60' in format_table(rows)


def test_bench_command_writes_json_and_figure(tmp_path):
    out, fig = tmp_path / 'b.json', tmp_path / 'fig2.png'
    proc = subprocess.run(
        [
            sys.executable,
            '-m',
            'silpose_ros.cli',
            'bench',
            '--rows',
            '9',
            '--frames',
            '1',
            '--json',
            str(out),
            '--figure',
            str(fig),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    assert '640x480' in proc.stdout and '(69.17)' in proc.stdout
    doc = json.loads(out.read_text())
    row = doc['rows'][0]
    for key in (
        'width',
        'height',
        'nover',
        'nlimit',
        'seconds',
        'temperature_steps',
        'silhouette_residual',
        'positional_residual_cm',
        'evaluations',
        'evaluations_per_s',
    ):
        assert key in row
    assert fig.stat().st_size > 10_000
