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

"""silpose calibrate: intrinsics and extrinsics files that load; bad input is one line."""

import json
from pathlib import Path

from bag_fixtures import write_camera_bag
from board_fixtures import board_views, charuco_views, render_board, render_charuco
import cv2
import numpy as np
import pytest
import silpose_ros
from silpose_ros import cli
from silpose_ros.core.board import Board, CharucoBoard
from silpose_ros.core.calibration import load_camera_info
from silpose_ros.core.cameras import default_rig, load_rig


def test_calibrate_intrinsics_writes_camera_calibration_parsers_yaml(tmp_path, capsys):
    board = Board(8, 6, 0.05)
    K = np.array([[600.0, 0, 320], [0, 600.0, 240], [0, 0, 1]])
    src = tmp_path / 'cam_a'
    src.mkdir()
    for k, (R, t) in enumerate(board_views(board, K, (640, 480), n=8)):
        cv2.imwrite(str(src / f'{k:02d}.png'), render_board(board, K, R, t, (640, 480)))
    out = tmp_path / 'cam_a.yaml'
    rc = cli.main(['calibrate', 'intrinsics', str(src), '-o', str(out), '--board', '8x6',
                   '--square', '0.05', '--step', '1'])
    assert rc == 0, capsys.readouterr().err
    name, raw = load_camera_info(out)
    assert name == 'cam_a' and (raw.width, raw.height) == (640, 480)
    np.testing.assert_allclose(raw.K, K, atol=4.0)


def test_calibrate_extrinsics_writes_a_rig_in_the_prior_frame(tmp_path, capsys):
    rig = default_rig()
    sources = []
    for cam in rig:
        d = tmp_path / cam.name
        d.mkdir()
        cv2.imwrite(str(d / 'board.png'),
                    render_board(Board(8, 6, 0.115), cam.K, cam.R, cam.t, (640, 480)))
        sources.append(str(d))
    prior = Path(silpose_ros.__file__).parent / 'data' / 'default_rig.yaml'
    out = tmp_path / 'rig.yaml'
    rc = cli.main(['calibrate', 'extrinsics', *sources, '--intrinsics', str(prior), '-o',
                   str(out), '--board', '8x6', '--square', '0.115', '--compare', str(prior),
                   '--json', str(tmp_path / 'r.json')])
    assert rc == 0, capsys.readouterr().err
    got = load_rig(out)
    for a, b in zip(got, rig):
        assert np.linalg.norm(a.position - b.position) < 0.03
    report = json.loads((tmp_path / 'r.json').read_text())
    assert max(report['compare'][str(prior)]['centre_distance_m'].values()) < 0.03
    assert 'joint rms' in capsys.readouterr().out


def test_calibrate_bad_input_is_one_line(tmp_path, capsys):
    (tmp_path / 'board.avi').write_bytes(bytes(range(256)) * 8)
    rc = cli.main(['calibrate', 'intrinsics', str(tmp_path / 'board.avi'), '-o',
                   str(tmp_path / 'x.yaml'), '--board', '8x6', '--square', '0.05'])
    err = capsys.readouterr().err
    assert rc == 1 and len(err.strip().splitlines()) == 1 and 'Traceback' not in err
    assert 'board.avi: not a video OpenCV can decode' in err
    rc = cli.main(['calibrate', 'intrinsics', str(tmp_path / 'board.avi'), '-o',
                   str(tmp_path / 'x.yaml')])
    assert rc == 1 and '--board COLSxROWS --square M' in capsys.readouterr().err


def test_calibrate_refuses_an_existing_output_unless_overwrite(tmp_path, capsys):
    out = tmp_path / 'cam.yaml'
    out.write_text('old\n')
    for step in ('intrinsics', 'extrinsics'):
        extra = ['--intrinsics', str(out)] if step == 'extrinsics' else []
        rc = cli.main(['calibrate', step, str(tmp_path / 'missing.avi'), '-o', str(out),
                       '--board', '8x6', '--square', '0.05', *extra])
        err = capsys.readouterr().err
        assert rc == 1 and len(err.strip().splitlines()) == 1, err
        assert f'-o {out} exists already; pass --overwrite to replace it' in err
        assert out.read_text() == 'old\n'
    rc = cli.main(['calibrate', 'intrinsics', str(tmp_path / 'missing.avi'), '-o', str(out),
                   '--board', '8x6', '--square', '0.05', '--overwrite'])
    assert rc == 1 and 'exists already' not in capsys.readouterr().err


CHARUCO = ['--charuco', '7x5', '--square', '0.04', '--marker', '0.03', '--dictionary',
           'DICT_5X5_100']
K_TRUE = np.array([[600.0, 0, 320], [0, 600.0, 240], [0, 0, 1]])


def _charuco_frames(n=8):
    board = CharucoBoard.parse('7x5', 0.04, 0.03, 'DICT_5X5_100')
    return [render_charuco(board, K_TRUE, R, t, (640, 480)) for R, t in charuco_views(board, n)]


@pytest.mark.parametrize('compressed', [None, 'jpeg'])
def test_calibrate_intrinsics_from_a_bag_topic(tmp_path, capsys, compressed):
    imgs = _charuco_frames()
    frames = {'cam_b': [(1_000_000_000 + k * 33_000_000, img) for k, img in enumerate(imgs)],
              'cam_c': [(1_000_000_000, np.zeros((48, 64), np.uint8))]}
    bag = write_camera_bag(tmp_path / 'calib_bag', frames, compressed=compressed)
    out = tmp_path / 'cam_b.yaml'
    rc = cli.main(['calibrate', 'intrinsics', str(bag), '-o', str(out), '--topic',
                   '/cam_b/image_raw', '--step', '1', *CHARUCO])
    assert rc == 0, capsys.readouterr().err
    assert 'ChArUco board (DICT_5X5_100) found in 8 of 8' in capsys.readouterr().out
    name, raw = load_camera_info(out)
    assert name == 'cam_b' and (raw.width, raw.height) == (640, 480)
    np.testing.assert_allclose(raw.K, K_TRUE, atol=4.0)
    # two image topics and none named: the error lists them
    rc = cli.main(['calibrate', 'intrinsics', str(bag), '-o', str(tmp_path / 'x.yaml'),
                   *CHARUCO])
    err = capsys.readouterr().err
    assert rc == 1 and len(err.strip().splitlines()) == 1
    assert 'give the camera topic with --topic (image topics: /cam_b/image_raw' in err
    rc = cli.main(['calibrate', 'intrinsics', str(bag), '-o', str(tmp_path / 'x.yaml'),
                   '--topic', '/nope', *CHARUCO])
    assert rc == 1 and 'no image topic /nope (image topics:' in capsys.readouterr().err
    rc = cli.main(['calibrate', 'intrinsics', str(tmp_path), '-o', str(tmp_path / 'x.yaml'),
                   '--topic', '/cam_b/image_raw', *CHARUCO])
    assert rc == 1 and f'--topic is for a bag; {tmp_path} is not one' in capsys.readouterr().err


def test_calibrate_intrinsics_charuco_from_a_video(tmp_path, capsys):
    video = tmp_path / 'cam_v.avi'
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*'MJPG'), 10, (640, 480), False)
    for img in _charuco_frames():
        writer.write(img)
    writer.release()
    out = tmp_path / 'cam_v.yaml'
    rc = cli.main(['calibrate', 'intrinsics', str(video), '-o', str(out), '--step', '1',
                   *CHARUCO])
    assert rc == 0, capsys.readouterr().err
    name, raw = load_camera_info(out)
    assert name == 'cam_v'
    np.testing.assert_allclose(raw.K, K_TRUE, atol=4.0)
    rc = cli.main(['calibrate', 'intrinsics', str(video), '-o', str(out), '--overwrite',
                   '--board', '8x6', *CHARUCO])
    assert rc == 1 and 'give one board' in capsys.readouterr().err
