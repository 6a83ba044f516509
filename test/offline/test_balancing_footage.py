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
The balancing footage of ../shared/data without an empty room (skipped when it is absent).

A plate from the median of 3 frames where the person moves (--background-median), bystanders
excluded (--roi), 2 frames estimated and compared with the reference TRC by compare-trc.
"""

from pathlib import Path

import pytest
from silpose_ros.cli import main
from silpose_ros.offline import process_video as pv

BALANCING = (Path(__file__).resolve().parents[3] / 'shared' / 'data' / 'footage'
             / 'pose2sim_balancing_4cam')
ROI = ('cam01:\n  exclude:\n    - rect: [0, 200, 180, 700]\n'
       'cam02:\n  exclude:\n    - rect: [780, 380, 1088, 900]\n')


@pytest.mark.skipif(not BALANCING.is_dir(), reason='real balancing footage (../shared/data) '
                    'not here')
def test_median_plate_roi_and_reference(tmp_path, capsys):
    rig = tmp_path / 'rig.yaml'
    assert main(['rig', 'import', 'qualisys', str(BALANCING / 'calibration' / 'Calib.qca.txt'),
                 '-o', str(rig), '--names', 'cam01', 'cam02', 'cam03', 'cam04']) == 0
    params = tmp_path / 'params.yaml'
    cams = (f'  ros__parameters:\n    rig_file: "{rig}"\n'
            '    cameras: [cam01, cam02, cam03, cam04]\n')
    params.write_text(f'camera_sync:\n{cams}    background_scale: 0.25\nestimator:\n{cams}'
                      '    mode: single\n    nover: 2\n    nlimit: 1\n    restarts: 2\n'
                      '    seed: 7\n')
    (tmp_path / 'roi.yaml').write_text(ROI)
    argv = [str(BALANCING / 'videos_balancing'), str(tmp_path / 'out'), '--params', str(params),
            '--fit-size', 'pad', '--background-median', '0:15:5', '--roi',
            str(tmp_path / 'roi.yaml'), '--frames', '2', '--csv', str(tmp_path / 'f.csv')]
    capsys.readouterr()
    rc = pv.main(argv + ['--force-background'])  # the guard would see what the person left
    err = capsys.readouterr().err
    assert rc == 0, err
    assert 'per-pixel median of sets 0..14 step 5' in err and '--roi' in err
    trc = BALANCING / 'reference_pose3d_trc' / 'S00_P00_T01_BalancingTrial_0-100.trc'
    assert main(['compare-trc', str(tmp_path / 'f.csv'), str(trc)]) == 0
    out = capsys.readouterr().out
    assert '2 frames matched (60 Hz' in out and '| pelvis | LHip + RHip |' in out
