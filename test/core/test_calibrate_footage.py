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
Extrinsics from the board on the floor of ../shared/data's studio footage (skipped when absent).

Intrinsics from the lorenzobini calibration; the camera centres found are compared with both
shipped calibrations.
"""

from pathlib import Path

import numpy as np
import pytest
from silpose_ros.core.board import Board, detect_corners, median_frame
from silpose_ros.core.calibrate import BoardView, calibrate_extrinsics
from silpose_ros.core.rig_import import import_rig


FOOTAGE = Path(__file__).resolve().parents[3] / 'shared' / 'data' / 'footage'
STUDIO = FOOTAGE / 'studio_4cam_background'
pytestmark = pytest.mark.skipif(
    not STUDIO.is_dir(), reason='real studio footage (../shared/data) not available here'
)


def test_extrinsics_from_the_studio_board_agree_with_both_shipped_calibrations():
    board = Board.from_file(STUDIO / 'checkerboard.xml')
    assert board == Board(8, 6, 0.115)
    lorenzo = import_rig('opencv', sorted(STUDIO.glob('cam*/config_lorenzobini.xml')))
    christos = import_rig('opencv', sorted(STUDIO.glob('cam*/config_ChristosP1.xml')),
                          world_axes='y,x,-z')
    views = []
    for cam in lorenzo.cameras:
        gray = median_frame(STUDIO / cam.name / 'checkerboard.avi', step=8, max_frames=10)
        corners = detect_corners(gray, board)
        assert corners is not None, cam.name
        views.append(BoardView(cam.name, corners, cam.K, cam.D, 644, 486, cam.position))
    res = calibrate_extrinsics(views, board)
    for pose, a, b in zip(res.cameras, lorenzo.cameras, christos.cameras):
        # measured: 1-11 cm from lorenzobini (whose intrinsics these are), 7-17 cm from ChristosP1
        assert np.linalg.norm(pose.position - a.position) < 0.15, pose.name
        assert np.linalg.norm(pose.position - b.position) < 0.25, pose.name
        assert pose.rms < 2.0, (pose.name, pose.rms)
    assert res.board_shift_mm < 5.0
