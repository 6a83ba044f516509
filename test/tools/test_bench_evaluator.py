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

"""``silpose bench-evaluator --chains`` and ``--table1``: rows, both ways, the same results."""

from silpose_ros.core import anneal_kernel
from silpose_ros.tools import bench_evaluator


def test_chain_rows_time_both_ways_and_find_them_identical(model):
    rows = bench_evaluator.measure_chains(['80x60'], rounds=1, chains=2, nover=1, nlimit=1)
    (r,) = rows
    assert (r['width'], r['height'], r['chains']) == (80, 60, 2)
    assert r['proposals'] > 100
    assert r['full_per_s'] > 0 and r['incremental_per_s'] > 0
    assert r['ratio'] == r['incremental_per_s'] / r['full_per_s']
    assert r['identical'] is True
    assert 'incremental/s' in bench_evaluator.format_chain_rows(rows)


def test_table1_rows_run_both_ways_and_restore_the_default(monkeypatch):
    seen = []
    evaluations = {False: 1000.0, True: 1000.0}

    def fake_run_rows(rows, frames, seed):
        way = anneal_kernel.INCREMENTAL
        seen.append((rows, frames, way))
        secs = 0.5 if way else 1.0
        row = {
            'row': rows[0],
            'width': 160,
            'height': 120,
            'frames': frames,
            'seconds': secs,
            'speedup_vs_paper': 10 / secs,
            'silhouette_residual': 0.1,
            'positional_residual_cm': 2.0,
            'evaluations': evaluations[way],
        }
        return [row], None, 'numpy'

    monkeypatch.setattr('silpose_ros.tools.bench.run_rows', fake_run_rows)
    before = anneal_kernel.INCREMENTAL
    rows = bench_evaluator.measure_table1([11, 3], frames=2)
    assert anneal_kernel.INCREMENTAL == before
    assert seen == [([11], 2, False), ([11], 2, True), ([3], 2, False), ([3], 2, True)]
    assert [r['ratio'] for r in rows] == [2.0, 2.0] and all(r['identical'] for r in rows)
    assert rows[0]['speedup_vs_paper_incremental'] == 20.0
    assert 'vs paper incr' in bench_evaluator.format_table1_rows(rows)
    evaluations[True] = 1001.0  # a different chain would be reported, not hidden
    assert not bench_evaluator.measure_table1([11], frames=2)[0]['identical']
