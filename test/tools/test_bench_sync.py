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

"""``silpose bench-sync``: the per-stage numbers are there, and the quality scores add up."""

from silpose_ros.tools import bench_sync


def test_bench_sync_reports_stages_cpu_and_the_camera_resolution_baseline():
    r = bench_sync.run_bench(n_sets=2, n_frames=4)
    assert r['model_size'] == '160x120' and r['background_scale'] == 0.0
    for k in ('area_downscale_ms_per_image', 'kde_ms_per_image', 'rectify_downscale_ms_per_image',
              'cpu_ms_per_set', 'cpu_ms_per_set_camera_resolution', 'cpu_ms_per_set_edge_maps',
              'model_mb_per_camera', 'model_pickle_mb_per_camera', 'learn_ms_per_camera'):
        assert r[k] > 0, k
    # the two paths see the same person in the same place (the scene is distorted and remapped)
    assert 0.9 < r['iou_vs_camera_resolution'] <= 1.0
    assert 'core-ms' in bench_sync.format_table(r)


def test_quality_scores_each_path_against_exact_masks():
    q = bench_sync.run_quality(n_frames=2)  # renders, as the sim tests do (EGL)
    assert set(q['paths']) == set(bench_sync.QUALITY_PATHS) and q['frames'] == 2
    for v in q['paths'].values():
        assert 0.5 < v['iou_min'] <= v['iou_mean'] <= 1.0 and 0.5 < v['size_vs_truth'] < 1.5
    assert 'IoU mean' in bench_sync.format_quality(q)
