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

"""silpose bench --motion: its clips and bodies, and a tiny end-to-end run with every field."""
import json
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from silpose_ros.core import anatomy
from silpose_ros.core.avatar import AvatarModel
from silpose_ros.tools.bench_motion import BODIES, CLIPS, DATA_DIR, DEV, HELD_OUT, load_clip

CHEAP = """camera_sync:
  ros__parameters:
    background_frames: 4
estimator:
  ros__parameters:
    nover: 1
    nlimit: 1
    restarts: 2
    heading_candidates: 4
    prune_after_steps: 0
    survivors: 1
    max_temperature_steps: 4
"""


def _need_data(*clips):
    missing = [c for c in clips if not (DATA_DIR / CLIPS[c].path).is_file()]
    if missing:
        pytest.skip(f'the mocap data folder {DATA_DIR} is absent (clips {", ".join(missing)})')


def _cheap_run(tmp_path, *args):
    """Run ``silpose bench --motion`` on the cheap schedule; return (process, JSON document)."""
    _need_data('walk')
    params = tmp_path / 'cheap.yaml'
    params.write_text(CHEAP)
    out = tmp_path / 'm.json'
    proc = subprocess.run([sys.executable, '-m', 'silpose_ros.cli', 'bench', '--motion',
                           '--clips', 'walk', '--bodies', 'broad', '--clip-frames', '2', *args,
                           '--params', str(params), '--json', str(out)],
                          capture_output=True, text=True, timeout=300,
                          cwd=Path(__file__).resolve().parents[2])
    assert proc.returncode == 0, proc.stderr
    return proc, json.loads(out.read_text())


def test_splits_are_fixed_and_cover_the_motions():
    dev = {n for n, c in CLIPS.items() if c.split == DEV}
    held = {n for n, c in CLIPS.items() if c.split == HELD_OUT}
    assert dev and held and not dev & held
    assert {'walk', 'kick'} <= dev | held and {'hop', 'run'} & (dev | held) and {'dance',
                                                                                 'bow'} & held
    assert {s for s, _ in BODIES.values()} == {DEV, HELD_OUT}


def test_benchmark_bodies_span_statures_and_proportions():
    bodies = [b for _, b in BODIES.values()]
    assert len(bodies) >= 5
    statures = [b.stature for b in bodies]
    assert min(statures) <= 1.60 and max(statures) >= 1.90
    avatar = anatomy.avatar_segments(AvatarModel.load())
    # per segment, relative to the avatar scaled to the same stature: the bodies spread over at
    # least 15 %, none beyond 17 % off
    for seg in ('thigh', 'upper_arm', 'forearm', 'trunk', 'shoulder_width', 'hip_width'):
        rel = [b.segments()[seg] / (avatar[seg] * b.stature / 1.745) for b in bodies]
        assert max(rel) - min(rel) > 0.15, (seg, rel)
        assert 0.83 < min(rel) and max(rel) < 1.17, (seg, rel)


def test_a_missing_clip_is_skipped_with_its_reason(tmp_path):
    got, reason = load_clip(CLIPS['walk'], tmp_path, 5, None)
    assert got is None and 'absent' in reason


def test_clip_window_is_where_the_joints_move():
    _need_data('kick')
    (window, info), _ = load_clip(CLIPS['kick'], DATA_DIR, 10, None)
    assert info['stride'] == 2 and info['frames'] == 10 and len(window['left_ankle']) == 10
    (whole, _), _ = load_clip(CLIPS['kick'], DATA_DIR, 10_000, None)
    speed = np.linalg.norm(np.diff(whole['right_ankle'], axis=0), axis=-1)
    start = info['start_frame'] // info['stride']
    assert speed[start:start + 9].mean() > np.median(speed)


def test_tiny_run_writes_every_field(tmp_path):
    proc, doc = _cheap_run(tmp_path, '--rigs', 'mixed')
    assert doc['command'] == 'silpose bench --motion' and doc['resolution'] == '160x120'
    assert doc['estimator']['nover'] == 1 and doc['clips']['walk']['frames'] == 2
    assert set(doc['bodies']) == {'broad'}
    assert doc['rigs']['mixed']['cameras'][0] == 'cam_wall_wide'
    rows = doc['results']
    assert [r['mode'] for r in rows] == ['single', 'tracking']
    for r in rows:
        assert (r['clip'], r['body'], r['rig'], r['split'], r['frames']) == ('walk', 'broad',
                                                                             'mixed', 'dev', 2)
        assert 0 < r['median_cm'] <= r['max_cm'] and r['mean_cm'] > 0
        assert r['worst_keypoint_cm'] >= r['max_cm']
        assert set(r['per_keypoint_cm']) == set(anatomy.KEYPOINTS) and len(r['per_frame_cm']) == 2
        assert 0.5 < r['silhouette_iou'] <= 1.0 and 0 < r['silhouette_residual'] < 1
        assert r['seconds_per_frame'] > 0 and r['image_seconds'] > 0
        assert set(r['segment_error_cm']) == set(anatomy.SEGMENTS)
        assert r['segment_error_mean_abs_cm'] == pytest.approx(
            np.mean(np.abs(list(r['segment_error_cm'].values()))))
    # the avatar's segment error is against this body's own lengths
    broad = BODIES['broad'][1].segments()
    avatar = anatomy.avatar_segments(AvatarModel.load())
    assert rows[0]['segment_error_cm']['shoulder_width'] == pytest.approx(
        100 * (avatar['shoulder_width'] - broad['shoulder_width']))
    assert {s['mode'] for s in doc['summary']} == {'single', 'tracking'}
    assert '| dev | walk | broad | mixed |' in proc.stdout and doc['total_seconds'] > 0


def test_fit_body_fits_each_body_first_and_reports_before_and_after(tmp_path):
    proc, doc = _cheap_run(tmp_path, '--rigs', 'default', '--modes', 'single', '--fit-body',
                           '--fit-sets', '5', '--fit-rounds', '1')
    [fit] = doc['fits']
    assert (fit['body'], fit['rig'], fit['clip'], fit['sets']) == ('broad', 'default', 'walk', 5)
    assert fit['residual'] < fit['start_residual'] and fit['seconds'] > 0
    rows = {r['avatar']: r for r in doc['results']}
    assert set(rows) == {'default', 'fitted'}
    # before: the avatar's own segment error; after: the fitted model's, the same as the fit says
    assert rows['default']['segment_error_mean_abs_cm'] == pytest.approx(
        fit['segment_error_before_mean_abs_cm'])
    assert rows['fitted']['segment_error_mean_abs_cm'] == pytest.approx(
        fit['segment_error_after_mean_abs_cm'])
    fitted = AvatarModel.load().with_shape(fit['shape'])
    seg = anatomy.avatar_segments(fitted)
    truth = BODIES['broad'][1].segments()
    assert rows['fitted']['segment_error_cm']['thigh'] == pytest.approx(
        100 * (seg['thigh'] - truth['thigh']))
    assert {s['avatar'] for s in doc['summary']} == {'default', 'fitted'}
    assert '| dev | walk | broad | default | fitted |' in proc.stdout
    assert '| dev | broad | default |' in proc.stdout and '→' in proc.stdout


def test_seeds_run_each_estimate_with_several_annealing_seeds(tmp_path):
    proc, doc = _cheap_run(tmp_path, '--rigs', 'default', '--seeds', '2')
    for r in doc['results']:
        assert r['seeds'] == 2 and len(r['seed_means_cm']) == 2 and len(r['per_frame_cm']) == 4
        assert r['mean_cm'] == pytest.approx(np.mean(r['seed_means_cm']))
    single = next(r for r in doc['results'] if r['mode'] == 'single')
    assert single['seed_means_cm'][0] != single['seed_means_cm'][1]  # the seed reaches the chains
    [vs] = doc['tracking_against_single']
    assert vs['runs'] == 1 and len(vs['seed_differences_cm']) == 2
    tracking = next(r for r in doc['results'] if r['mode'] == 'tracking')
    assert vs['differences_cm'][0] == pytest.approx(tracking['mean_cm'] - single['mean_cm'])
    assert 'run-seeds' in proc.stdout


def test_seeds_below_one_are_refused():
    proc = subprocess.run([sys.executable, '-m', 'silpose_ros.cli', 'bench', '--motion',
                           '--seeds', '0'], capture_output=True, text=True, timeout=120,
                          cwd=Path(__file__).resolve().parents[2])
    assert proc.returncode != 0 and '--seeds must be >= 1, got 0' in proc.stderr


def test_search_check_tells_search_failures_from_model_failures(tmp_path):
    proc, doc = _cheap_run(tmp_path, '--rigs', 'default', '--modes', 'single,tracking',
                           '--search-check')
    assert 'Where the error comes from' in proc.stdout and '| walk | broad | default |' in (
        proc.stdout)
    for r in doc['results']:
        s = r['search_check']
        assert s['frames'] == 2 and 0 <= s['search_failures'] <= 2
        # the pose nearest the truth is fitted from the estimate and never further off than it;
        # the search from it keeps its best, so never ends above the fitted pose's residual
        assert s['truth_fit_cm'] <= s['estimate_cm'] + 1e-9
        assert s['from_truth_residual'] <= s['truth_fit_residual'] + 1e-9
        assert s['estimate_cm'] == pytest.approx(r['mean_cm'])
        assert s['estimate_residual'] == pytest.approx(r['silhouette_residual'])
        assert set(s['per_keypoint_cm']['from_truth_cm']) == set(anatomy.KEYPOINTS)
        assert (s['estimate_cm_on_failures'] is None) == (s['search_failures'] == 0)
    # the table's columns say what the JSON's fields hold
    assert '| estimate | search from truth | truth fit | search failures |' in proc.stdout


def test_search_check_with_several_seeds_checks_the_first(tmp_path):
    proc, doc = _cheap_run(tmp_path, '--rigs', 'default', '--modes', 'tracking', '--seeds', '2',
                           '--search-check')
    [r] = doc['results']
    s = r['search_check']
    assert r['seeds'] == 2 and s['frames'] == 2
    assert s['estimate_cm'] == pytest.approx(r['seed_means_cm'][0])
    assert 'Where the error comes from (--search-check, first seed)' in proc.stdout
