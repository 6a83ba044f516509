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
silpose process-video: --fit-body, --background-median and --roi on synthetic videos.

The body fit reads its sets from the videos through the fit of process-bag and fit-body; a plate
from the median of frames in which the person moves stands in for an empty room; a region of
interest hides what lies outside it.
"""

import json

from process_bag_scene import N_EMPTY, params_file, read_csv, render
import pytest
from silpose_ros.core.avatar import AvatarModel
from silpose_ros.core.poses import sample_poses
from silpose_ros.offline import process_video as pv
from test_process_video import write_video


@pytest.fixture(scope='module')
def folder(world, tmp_path_factory):
    """INPUT/<camera>.avi: N_EMPTY empty frames, then 6 poses."""
    model, rig = world
    frames = render(world, sample_poses(model, rig, 6, seed=5))
    root = tmp_path_factory.mktemp('videos')
    for cam, seq in frames.items():
        write_video(root / f'{cam}.avi', [img for _, img in seq])
    return root


def _run(argv, capsys):
    rc = pv.main([str(a) for a in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_fit_body_on_videos(folder, tmp_path, capsys):
    out = tmp_path / 'out'
    rc, printed, err = _run([folder, out, '--params', params_file(tmp_path), '--fit-body',
                             '--fit-sets', '5', '--fit-rounds', '1', '--json',
                             tmp_path / 's.json'], capsys)
    assert rc == 0, err
    assert 'fitting the body on 5 sets' in err and 'fitted body on 5 sets' in err
    assert '6 estimated' in printed
    fitted = AvatarModel.load(tmp_path / 'out.avatar.yaml')
    assert (tmp_path / 'out.avatar.urdf').exists()
    s = json.loads((tmp_path / 's.json').read_text())
    assert s['body_fit']['sets'] == 5 and s['body_fit']['height_m'] == fitted.height
    rc, _, err = _run([folder, tmp_path / 'out2', '--params', params_file(tmp_path),
                       '--fit-sets', '5'], capsys)
    assert rc == 1 and '--fit-sets needs --fit-body' in err


def test_background_median_and_roi(folder, world, tmp_path, capsys):
    _, rig = world
    roi = tmp_path / 'roi.yaml'
    cam = rig[0]
    roi.write_text(f'{cam.name}:\n  exclude:\n    - rect: [0, 0, {cam.width // 8}, {cam.height}]\n'
                   f'{rig[1].name}:\n  keep:\n    - polygon: [[0, 0], [{cam.width}, 0], '
                   f'[{cam.width}, {cam.height}], [0, {cam.height}]]\n')
    rc, printed, err = _run([folder, tmp_path / 'out', '--params', params_file(tmp_path),
                             '--background-median', f'{N_EMPTY}:{N_EMPTY + 6}:1', '--roi', roi,
                             '--csv', tmp_path / 'f.csv'], capsys)
    assert rc == 0, err
    assert 'per-pixel median of sets 5..10 step 1' in err and 'estimated too' in err
    assert '--roi' in err and '0 background' in printed
    rows = read_csv(tmp_path / 'f.csv')
    stamps = {int(r['stamp_ns']) for r in rows}
    assert {k * 40_000_000 for k in range(N_EMPTY, N_EMPTY + 6)} <= stamps  # the six people
    rc, _, err = _run([folder, tmp_path / 'o3', '--params', params_file(tmp_path),
                       '--background-median', '0:2'], capsys)
    assert rc == 1 and 'at least 3 sets' in err
    roi.write_text('nocam:\n  keep: []\n')
    rc, _, err = _run([folder, tmp_path / 'o4', '--params', params_file(tmp_path), '--roi', roi],
                      capsys)
    assert rc == 1 and 'nocam' in err and 'not in the rig' in err
