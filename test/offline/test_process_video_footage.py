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
silpose process-video on the real footage of ../shared/data (skipped when it is absent).

A few frames per camera: the studio's seated person with the rig from ``silpose rig import`` and
the background from background.avi; the balancing footage's 1080-wide videos against a 1088-wide
calibration, refused by default and padded on request.
"""

from pathlib import Path

from process_bag_scene import read_csv
import pytest
from silpose_ros.offline import process_video as pv
from silpose_ros.tools import rig as rig_cmd


FOOTAGE = Path(__file__).resolve().parents[3] / 'shared' / 'data' / 'footage'
STUDIO = FOOTAGE / 'studio_4cam_background'
BALANCING = FOOTAGE / 'pose2sim_balancing_4cam'
CHEAP = 'mode: single\n    nover: 2\n    nlimit: 1\n    restarts: 2\n    seed: 7\n'


def _params(tmp_path, rig, cameras):
    text = ''.join(
        f'{node}:\n  ros__parameters:\n    rig_file: "{rig}"\n    cameras: {cameras}\n'
        + (f'    {CHEAP}' if node == 'estimator' else '')
        for node in ('camera_sync', 'estimator')
    )
    p = tmp_path / 'params.yaml'
    p.write_text(text)
    return p


@pytest.mark.skipif(not STUDIO.is_dir(), reason='real studio footage (../shared/data) not here')
def test_studio_seated_person(tmp_path, capsys):
    rig = tmp_path / 'rig.yaml'
    files = sorted(str(p) for p in STUDIO.glob('cam*/config_lorenzobini.xml'))
    assert rig_cmd.main(['import', 'opencv', *files, '-o', str(rig)]) == 0
    params = _params(tmp_path, rig, '[cam1, cam2, cam3, cam4]')
    rc = pv.main([str(STUDIO), str(tmp_path / 'out'), '--params', str(params), '--frames', '3',
                  '--csv', str(tmp_path / 'f.csv')])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    assert 'the first 10 frames of the background videos' in cap.err
    assert '3 estimated' in cap.out
    rows = read_csv(tmp_path / 'f.csv')
    assert [int(r['stamp_ns']) for r in rows] == [0, 20_000_000, 40_000_000]  # 50 fps files
    for r in rows:
        # the chair is foreground (not in background.avi): about half of the silhouette is left
        assert 0.3 < float(r['residual']) < 0.65
        assert 0.3 < float(r['hip_z_m']) < 0.8  # seated, not standing (about 0.95 m)


@pytest.mark.skipif(not BALANCING.is_dir(), reason='real balancing footage (../shared/data) '
                    'not here')
def test_balancing_sizes_unlike_the_calibration(tmp_path, capsys):
    rig = tmp_path / 'rig.yaml'
    assert rig_cmd.main(['import', 'qualisys', str(BALANCING / 'calibration' / 'Calib.qca.txt'),
                         '-o', str(rig), '--names', 'cam01', 'cam02', 'cam03', 'cam04']) == 0
    params = _params(tmp_path, rig, '[cam01, cam02, cam03, cam04]')
    argv = [str(BALANCING / 'videos_balancing'), str(tmp_path / 'out'), '--params', str(params),
            '--frames', '3']
    capsys.readouterr()
    assert pv.main(argv) == 1
    err = capsys.readouterr().err
    assert 'camera cam01: ' in err and 'cam01.mp4 is 1080x1920, its calibration 1088x1920' in err
    # padded, the run goes on to the background, where the person in every frame is refused
    assert pv.main(argv + ['--fit-size', 'pad']) == 1
    err = capsys.readouterr().err
    assert 'cam01.mp4 is 1080x1920, its calibration 1088x1920: padded 8 px at the right' in err
    assert 'cam02.mp4' in err and 'cam03.mp4 is' not in err  # cam03/cam04 are 1088 wide
    assert 'do not show an empty scene' in err
