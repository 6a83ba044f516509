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

"""silpose silhouette-quality on two frames of the studio footage (skipped when it is absent)."""

import csv
import json
from pathlib import Path
import re

import cv2
import numpy as np
import pytest
from silpose_ros import cli
from silpose_ros.core.avatar import AvatarModel
from silpose_ros.offline.export import csv_columns, csv_values
from silpose_ros.tools import rig as rig_cmd


STUDIO = Path(__file__).resolve().parents[3] / 'shared' / 'data' / 'footage' / \
    'studio_4cam_background'


def _params(tmp_path):
    rig = tmp_path / 'studio_rig.yaml'
    files = sorted(str(p) for p in STUDIO.glob('cam*/config_lorenzobini.xml'))
    assert rig_cmd.main(['import', 'opencv', *files, '-o', str(rig)]) == 0
    params = tmp_path / 'studio.yaml'
    params.write_text(''.join(
        f'{node}:\n  ros__parameters:\n    rig_file: "{rig}"\n    cameras: [cam1, cam2, cam3, '
        f'cam4]\n' + ('    background_scale: 1.0\n' if node == 'camera_sync' else '')
        for node in ('camera_sync', 'estimator')))
    return params


def _poses_csv(path, stamp_ns):
    """Write a one-row process-video --csv: the default avatar standing near the chair."""
    model = AvatarModel.load(None)
    pose = np.zeros(model.dof)
    for name, v in (('root_x', 0.8), ('root_y', 0.3), ('root_z', 0.95)):
        pose[model.joint_names.index(name)] = v
    with path.open('w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(csv_columns(model))
        w.writerow(csv_values(stamp_ns, pose, model.keypoints_of(pose[None])[0]))


@pytest.mark.skipif(not STUDIO.is_dir(), reason=f'{STUDIO} is absent (real footage, not shipped)')
def test_scores_and_figure_on_two_studio_frames(tmp_path, capsys):
    params = _params(tmp_path)
    _poses_csv(tmp_path / 'poses.csv', 2_000_000_000)  # frame 100 at the files' 50 fps
    out, fig = tmp_path / 'sq.json', tmp_path / 'sq.png'
    rc = cli.main(['silhouette-quality', str(STUDIO), '--params', str(params), '--frames',
                   '100:102', '--voxel', '0.03', '--thresholds', '30,60', '--background-sets',
                   '5', '--json', str(out), '--figure', str(fig), '--figure-frames', '100',
                   '--poses', str(tmp_path / 'poses.csv')])
    text = capsys.readouterr()
    assert rc == 0, text.err
    report = json.loads(out.read_text())
    assert report['frames_scored'] == [100, 101] and report['voxel_m'] == 0.03
    assert set(report['methods']) == {'kde', 'median@30', 'median@60', 'median+clean@30',
                                      'median+clean@60'}
    assert report['best_median'] in ('median@30', 'median@60')
    kde = report['methods']['kde']
    for cam in ('cam1', 'cam2', 'cam3', 'cam4'):
        c = kde['cameras'][cam]
        assert 300 < c['silhouette_px'] < 3000  # a seated person at 160x120, not the room
        assert 0.3 < c['loo_iou'] < 1.0 and 0.5 < c['explained'] <= 1.0
    assert kde['mean_loo_iou'] > 0.5  # the views agree on one body
    assert 'leave-one-out IoU' in text.out and 'median+clean@' in text.out
    img = cv2.imread(str(fig))
    assert img.shape == (26 + 4 * 180, 5 * 240, 3)  # 4 cameras x 5 columns, one header
    image, avatar = (img[26:, k * 240:(k + 1) * 240].astype(int) for k in (0, 3))
    tinted = np.abs(avatar - image).max(axis=2) > 40  # the avatar is drawn over the image
    assert 2000 < tinted.sum() < 0.2 * tinted.size


def test_bad_input_is_one_line(tmp_path, capsys):
    rc = cli.main(['silhouette-quality', str(tmp_path), '--frames', '5:2'])
    err = capsys.readouterr().err
    assert rc == 1 and len(err.strip().splitlines()) == 1
    assert "--frames must be START:END[:STEP] with 0 <= START < END, got '5:2'" in err
    rc = cli.main(['silhouette-quality', str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 1 and len(err.strip().splitlines()) == 1
    assert 'no video file for camera(s)' in err and str(tmp_path) in err
    # silhouette-quality has no --video: the error names what it reads instead
    assert '--video' not in err and 'this command reads only the folder' in err
    # a bad --rig is named as --rig, not as the parameter files' rig_file
    rc = cli.main(['silhouette-quality', str(tmp_path), '--rig', str(tmp_path / 'nowhere.yaml')])
    err = capsys.readouterr().err
    assert rc == 1 and len(err.strip().splitlines()) == 1
    assert f'error: --rig: {tmp_path / "nowhere.yaml"}: cannot read rig file' in err, err
    assert 'rig_file' not in err


def _synthetic_recording(tmp_path):
    """Write a 4-camera rig (320x240) and videos of a red ball in a textured room."""
    from silpose_ros.core.cameras import load_rig
    from silpose_ros.core.raster import render_masks

    info = ('{image_width: 320, image_height: 240, camera_matrix: {rows: 3, cols: 3, data: '
            '[280, 0, 159.5, 0, 280, 119.5, 0, 0, 1]}, distortion_model: plumb_bob, '
            'distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}}')
    corners = ((3.9, 1.9), (3.9, -1.9), (-3.9, -1.9), (-3.9, 1.9))
    cams = ''.join(f'  - {{name: c{k}, camera_info: {info}, pose: {{position: [{x}, {y}, 2.6], '
                   'look_at: [0, 0, 0.9]}}\n' for k, (x, y) in enumerate(corners))
    rig_file = tmp_path / 'rig.yaml'
    rig_file.write_text('capture_volume: {lower: [-1, -1, 0.3], upper: [1, 1, 1.7]}\ncameras:\n'
                        + cams)
    rig = load_rig(rig_file)
    centre = np.array([0.1, -0.2, 1.0])
    balls = render_masks(rig, np.array([[centre, centre]]), np.array([[0.35, 0.35]]))
    rng = np.random.default_rng(3)
    for cam, ball in zip(rig, balls):
        coarse = rng.integers(40, 200, (12, 16, 3), dtype=np.uint8)
        room = cv2.resize(coarse, (320, 240), interpolation=cv2.INTER_CUBIC)
        d = tmp_path / 'rec' / cam.name
        d.mkdir(parents=True)
        for name, n, person in (('background', 12, False), ('video', 3, True)):
            w = cv2.VideoWriter(str(d / f'{name}.avi'), cv2.VideoWriter_fourcc(*'MJPG'), 25,
                                (320, 240))
            for _ in range(n):
                img = np.clip(room + rng.normal(0, 2, room.shape), 0, 255).astype(np.uint8)
                if person:
                    img[ball] = (30, 30, 220)  # BGR: red
                w.write(img)
            w.release()
    params = tmp_path / 'p.yaml'
    params.write_text(''.join(
        f'{node}:\n  ros__parameters:\n    rig_file: "{rig_file}"\n    resolution: "160x120"\n'
        for node in ('camera_sync', 'estimator')))
    return tmp_path / 'rec', params


def test_a_rendered_ball_agrees_in_every_view(tmp_path, capsys):
    rec, params = _synthetic_recording(tmp_path)
    rc = cli.main(['silhouette-quality', str(rec), '--params', str(params), '--frames', '0:3',
                   '--thresholds', '5,40,200', '--json', str(tmp_path / 'q.json')])
    out, err = capsys.readouterr()
    assert rc == 0, err
    # the table's columns line up: every row's numbers end where the header's names do
    table = out.splitlines()[-6:]
    ends = [[mo.end() for mo in re.finditer(r'\d\.\d{3}(?!;)', line)] for line in table[1:]]
    assert len({tuple(e) for e in ends}) == 1 and len(ends[0]) == 3, table
    report = json.loads((tmp_path / 'q.json').read_text())
    m = report['methods']
    assert report['frames_scored'] == [0, 1, 2] and report['best_median'] == 'median@40'
    for method in ('kde', 'median@40', 'median+clean@40'):
        for cam in m[method]['cameras'].values():
            assert 0.7 < cam['loo_iou'] < 1.0 and cam['explained'] > 0.95
    # a threshold below the noise finds the whole room, one above the ball's contrast nothing
    assert m['median@5']['mean_loo_iou'] < 0.5
    assert m['median@200']['cameras']['c0']['silhouette_px'] == 0


def test_the_figure_shows_each_frame_once_and_names_frames_without_a_pose(tmp_path, capsys):
    rec, params = _synthetic_recording(tmp_path)
    _poses_csv(tmp_path / 'poses.csv', 80_000_000)  # frame 2 at the videos' 25 fps
    base = ['silhouette-quality', str(rec), '--params', str(params), '--thresholds', '40',
            '--poses', str(tmp_path / 'poses.csv')]
    # one frame scored: it is the first and the last, drawn once
    assert cli.main(base + ['--frames', '2:3', '--figure', str(tmp_path / 'one.png')]) == 0
    assert 'warning' not in capsys.readouterr().err
    one = cv2.imread(str(tmp_path / 'one.png'))
    assert one.shape == (26 + 4 * 180, 5 * 240, 3)
    # frame 0 has no row: named, and its avatar and residual cells blank (no red residual)
    assert cli.main(base + ['--frames', '0:3', '--figure', str(tmp_path / 'two.png')]) == 0
    err = capsys.readouterr().err
    assert (f'warning: --poses {tmp_path / "poses.csv"} has no row for frame(s) 0 of the '
            'figure (its rows: frames 2..2); their avatar and residual cells are grey, labelled '
            "'no row in --poses'") in err, err
    two = cv2.cvtColor(cv2.imread(str(tmp_path / 'two.png')), cv2.COLOR_BGR2RGB)
    block = 26 + 4 * 180
    assert two.shape == (2 * block, 5 * 240, 3)
    red = (two[..., 0] > 150) & (two[..., 1] < 80) & (two[..., 2] < 80)
    assert not red[26:block, 3 * 240:].any()  # frame 0: nothing drawn against no avatar
    assert red[block + 26:, 4 * 240:].any()  # frame 2: the ball the avatar misses is red


def test_a_poses_csv_of_another_rate_is_refused_before_the_scoring(tmp_path, capsys):
    # the balancing footage's 60 Hz CSV over the studio's 50 fps frames drew the avatar at the
    # nearest row, somewhere else in the room, without a word
    rec, params = _synthetic_recording(tmp_path)
    base = ['silhouette-quality', str(rec), '--params', str(params), '--thresholds', '40',
            '--frames', '0:3', '--poses', str(tmp_path / 'poses.csv')]
    _poses_csv(tmp_path / 'poses.csv', 50_000_000)  # 1.25 frames at the videos' 25 fps
    assert cli.main(base + ['--figure', str(tmp_path / 'f.png')]) == 1
    out, err = capsys.readouterr()
    assert (f'--poses {tmp_path / "poses.csv"}: 1 of 1 fall between the 25 Hz frames of {rec} '
            '(frame k at k / fps s): a CSV of another recording, or made with another --fps '
            '(pass that --fps here)') in err, err
    assert out == '' and not (tmp_path / 'f.png').exists()  # nothing scored first
    assert cli.main(base + ['--figure', str(tmp_path / 'f.png'), '--fps', '20',
                            '--figure-frames', '1']) == 0  # on frame 1 of a 20 Hz clock
    assert 'warning' not in capsys.readouterr().err
    assert cli.main(base[:-1] + [str(tmp_path / 'none.csv'), '--figure', 'f.png']) == 1
    assert (f"--poses {tmp_path / 'none.csv'}: cannot read it (No such file or directory)"
            in capsys.readouterr().err)
    assert cli.main(base) == 1  # a --poses that nothing would draw
    assert '--poses draws the avatar in the figure: give --figure PNG too' in \
        capsys.readouterr().err


def test_a_folder_without_empty_room_videos_is_refused(tmp_path, capsys):
    # a flat folder of <camera>.<ext> (the balancing footage's layout): the recording itself was
    # taken for the empty room, and the run ended in a size error about the background frames
    rec, params = _synthetic_recording(tmp_path)
    flat = tmp_path / 'flat'
    flat.mkdir()
    for k in range(4):
        (flat / f'c{k}.avi').symlink_to(rec / f'c{k}' / 'video.avi')
    assert cli.main(['silhouette-quality', str(flat), '--params', str(params)]) == 1
    assert (f'{flat} has no empty-room video for camera(s) c0, c1, c2, c3: c0.avi is the '
            'recording; silhouette-quality needs <camera>/video.<ext> and '
            '<camera>/background.<ext> per camera') in capsys.readouterr().err
