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
Calibrating a rig: the board, its corners, intrinsics and extrinsics on rendered views.

The board is rendered exactly (a homography) through the default rig's cameras and through a
camera with known intrinsics; the real footage is in test_calibrate_footage.
"""

from board_fixtures import (
    board_views,
    charuco_views,
    render_board,
    render_charuco,
    true_corners,
)
import cv2
import numpy as np
import pytest
from silpose_ros.core.board import Board, CharucoBoard, detect_corners, read_frames
from silpose_ros.core.calibrate import (
    board_frames,
    BoardView,
    calibrate_extrinsics,
    calibrate_intrinsics,
    match_board_frame,
)
from silpose_ros.core.calibration import CalibrationError
from silpose_ros.core.cameras import default_rig


BOARD = Board(8, 6, 0.115)
RIG = default_rig()


def test_board_geometry_and_files(tmp_path):
    pts = BOARD.object_points()
    assert pts.shape == (48, 3)
    np.testing.assert_allclose(pts[1], [0.115, 0, 0])
    np.testing.assert_allclose(pts[8], [0, 0.115, 0])
    path = tmp_path / 'checkerboard.xml'
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write('CheckerBoardWidth', 8)
    fs.write('CheckerBoardHeight', 6)
    fs.write('CheckerBoardSquareSize', 115)
    fs.release()
    assert Board.from_file(path) == BOARD
    with pytest.raises(CalibrationError, match="--board must be inner corners like '8x6'"):
        Board.parse('8', 0.1)
    path.write_text('<?xml version="1.0"?>\n<opencv_storage><CheckerBoardWidth>8'
                    '</CheckerBoardWidth></opencv_storage>\n')
    with pytest.raises(CalibrationError, match="checkerboard.xml: field 'CheckerBoardHeight'"):
        Board.from_file(path)


def test_corners_are_found_on_the_floor_in_every_camera():
    for cam in RIG:
        img = render_board(BOARD, cam.K, cam.R, cam.t, (640, 480))
        found = detect_corners(img, BOARD)
        assert found is not None, cam.name
        truth = true_corners(BOARD, cam.K, cam.R, cam.t).reshape(6, 8, 2)
        err = min(np.abs(found - truth[::a, ::b].reshape(-1, 2)).max()
                  for a in (1, -1) for b in (1, -1))
        assert err < 0.6, (cam.name, err)
    assert detect_corners(np.full((480, 640), 110, np.uint8), BOARD) is None


def floor_views(prior=True):
    views = []
    for cam in RIG:
        img = render_board(BOARD, cam.K, cam.R, cam.t, (640, 480))
        views.append(BoardView(cam.name, detect_corners(img, BOARD), cam.K, np.zeros(5), 640,
                               480, cam.position if prior else None))
    return views


def test_extrinsics_from_a_board_on_the_floor_with_a_prior():
    res = calibrate_extrinsics(floor_views(), BOARD)
    for pose, cam in zip(res.cameras, RIG):
        assert np.linalg.norm(pose.position - cam.position) < 0.02, pose.name
        assert pose.rms < 0.5 and pose.pnp_rms < 0.5
        assert np.degrees(np.arccos((np.trace(pose.R @ cam.R.T) - 1) / 2)) < 0.3
    assert res.board_shift_mm < 5.0
    assert 'prior' in res.notes[0]


def test_without_a_prior_the_board_frame_is_one_of_its_symmetries():
    res = calibrate_extrinsics(floor_views(prior=False), BOARD)
    assert all(p.position[2] > 2.0 for p in res.cameras)  # above the floor
    _, _, dists = match_board_frame(BOARD, [p.position for p in res.cameras],
                                    [c.position for c in RIG])
    # each camera is right up to the board's 180-degree turn: flip the ones that are not
    wrong = [p.name for p, d in zip(res.cameras, dists) if d > 0.05]
    fixed = calibrate_extrinsics(floor_views(prior=False), BOARD, flips=set(wrong))
    _, _, dists = match_board_frame(BOARD, [p.position for p in fixed.cameras],
                                    [c.position for c in RIG])
    assert max(dists) < 0.02


def test_the_board_frames_are_rotations_onto_the_board():
    frames = board_frames(BOARD)
    assert len(frames) == 8
    corners = BOARD.object_points()
    for _, A, b in frames:
        assert np.isclose(np.linalg.det(A), 1.0)
        mapped = corners @ A.T + b
        assert np.allclose(mapped[:, 2], 0.0)
        assert np.isclose(np.abs(mapped).sum(axis=1).min(), 0.0)  # a corner is the origin
        assert np.all(mapped[:, :2] >= -1e-9)  # the board lies in the first quadrant


def test_intrinsics_from_a_folder_of_views(tmp_path):
    board = Board(8, 6, 0.05)
    K = np.array([[600.0, 0, 320], [0, 600.0, 240], [0, 0, 1]])
    for k, (R, t) in enumerate(board_views(board, K, (640, 480))):
        cv2.imwrite(str(tmp_path / f'{k:02d}.png'), render_board(board, K, R, t, (640, 480)))
    res = calibrate_intrinsics(tmp_path, board)
    assert res.views == 12 and (res.width, res.height) == (640, 480)
    np.testing.assert_allclose(res.K, K, atol=3.0)
    assert res.rms < 0.3


def test_intrinsics_need_views(tmp_path):
    cv2.imwrite(str(tmp_path / 'a.png'), np.zeros((48, 64), np.uint8))
    with pytest.raises(CalibrationError, match=r'the 8x6 board was found in 0 of 1 frames'):
        calibrate_intrinsics(tmp_path, BOARD)
    with pytest.raises(CalibrationError, match='nothing.avi: no such video file or image folder'):
        list(read_frames(tmp_path / 'nothing.avi'))
    (tmp_path / 'bad.avi').write_bytes(b'\0' * 100)
    with pytest.raises(CalibrationError, match='bad.avi: not a video OpenCV can decode'):
        list(read_frames(tmp_path / 'bad.avi'))


def test_intrinsics_from_charuco_views():
    board = CharucoBoard.parse('7x5', 0.04, 0.03, '5x5_100')
    assert board.dictionary == 'DICT_5X5_100' and board.object_points().shape == (24, 3)
    K = np.array([[610.0, 0, 331], [0, 595.0, 236], [0, 0, 1]])
    frames = [(k, render_charuco(board, K, R, t, (640, 480)))
              for k, (R, t) in enumerate(charuco_views(board))]
    obj, uv = board.detect(frames[0][1])
    R, t = charuco_views(board)[0]
    truth = cv2.projectPoints(obj, cv2.Rodrigues(R)[0], t, K, None)[0].reshape(-1, 2)
    assert np.abs(uv - truth).max() < 0.5  # corners where the pose puts them, ids matched
    res = calibrate_intrinsics('rendered', board, frames=frames)
    assert res.views == 12 and (res.width, res.height) == (640, 480)
    np.testing.assert_allclose(res.K[[0, 1, 0, 1], [0, 1, 2, 2]], [610, 595, 331, 236], atol=3.0)
    assert res.rms < 0.3
    # a partly seen board still counts: crop away a third of one view
    part = frames[0][1].copy()
    part[:, :220] = 110
    seen = board.detect(part)
    assert seen is not None and 6 <= len(seen[0]) < 24


def test_charuco_board_errors(monkeypatch):
    with pytest.raises(CalibrationError, match="--charuco must be squares like '7x5'"):
        CharucoBoard.parse('7', 0.04, 0.03, 'DICT_5X5_100')
    with pytest.raises(CalibrationError, match='0 < marker < square, got square 0.04 and marker'):
        CharucoBoard.parse('7x5', 0.04, 0.05, 'DICT_5X5_100')
    with pytest.raises(CalibrationError, match='--dictionary must be an OpenCV ArUco dictionary'):
        CharucoBoard.parse('7x5', 0.04, 0.03, 'DICT_9X9_1')
    with pytest.raises(CalibrationError, match='DICT_4X4_50 holds 50 markers; a 12x12 board'):
        CharucoBoard.parse('12x12', 0.04, 0.03, '4x4_50')
    with pytest.raises(CalibrationError, match='the 7x5 ChArUco board .* was found in 0 of 1'):
        calibrate_intrinsics('blank', CharucoBoard.parse('7x5', 0.04, 0.03, '5x5_100'),
                             frames=[(0, np.full((48, 64), 128, np.uint8))])
    monkeypatch.delattr(cv2.aruco, 'CharucoDetector')  # OpenCV 4.6 (Ubuntu 24.04's python3-opencv)
    with pytest.raises(CalibrationError, match=r'ChArUco boards need OpenCV >= 4.7'):
        CharucoBoard.parse('7x5', 0.04, 0.03, 'DICT_5X5_100')
