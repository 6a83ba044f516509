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

"""Rig files, camera_calibration_parsers intrinsics, projection and rectification."""

from pathlib import Path

import cv2
import numpy as np
import pytest
from silpose_ros.core.calibration import CalibrationError, load_camera_info
from silpose_ros.core.cameras import (
    default_rig,
    downscale_mask,
    load_rig,
    look_at_rotation,
    matrix_to_quaternion,
    parse_resolution,
    quaternion_to_matrix,
    working_resolution,
)
import yaml


DATA = Path(__file__).resolve().parents[2] / '..' / 'shared' / 'data' / 'camera_info'
needs_data = pytest.mark.skipif(
    not DATA.is_dir(), reason=f'real camera_info files not found at {DATA}'
)


def test_default_rig_is_the_papers_room():
    rig = default_rig()
    assert len(rig) == 4 and (rig.width, rig.height) == (640, 480)
    pos = np.array([c.position for c in rig])
    np.testing.assert_allclose(
        np.abs(pos[:, :2]), [[3.9, 1.9]] * 4
    )  # the corners of an 8 m x 4 m room
    for cam in rig:
        assert cam.sees(np.array([[0.0, 0.0, 0.9]]))[0]
        uv, _ = cam.project(np.array([0.0, 0.0, 0.9]))
        np.testing.assert_allclose(uv, [319.5, 239.5], atol=1e-6)  # looks at the centre
        assert cam.frame_id == f'{cam.name}_optical_frame'


@pytest.mark.parametrize('res', [(640, 480), (320, 240), (160, 120), (80, 60)])
def test_projection_agrees_with_cv2_projectPoints(res):
    rng = np.random.default_rng(0)
    pts = rng.uniform([-2, -1, 0], [2, 1, 2], (50, 3))
    for cam in default_rig(res):
        rvec, tvec = cam.rvec_tvec()
        ref, _ = cv2.projectPoints(pts, rvec, tvec, cam.K, None)
        uv, z = cam.project(pts)
        assert np.all(z > 0)
        np.testing.assert_allclose(uv, ref.reshape(-1, 2), atol=1e-6)


def test_working_resolutions_are_4_to_3_from_80_to_640_wide():
    """What `silpose params` and the README say; a rig or a map may have any size."""
    for ok in ('80x60', '160x120', '320x240', '640x480', '100x75', (400, 300)):
        assert working_resolution(ok) == parse_resolution(ok)
    for bad in ('100x100', '1000x750', '60x45', '7x5000', '1280x720', (644, 486)):
        with pytest.raises(ValueError, match=r'4:3, width 80\.\.640.*got \d+x\d+'):
            working_resolution(bad)
    with pytest.raises(ValueError, match="look like '160x120'"):
        working_resolution('big')
    assert parse_resolution('1088x1920') == (1088, 1920)  # a camera's size is no working one


def test_scaling_matches_image_downscaling():
    full, small = default_rig()[0], default_rig((160, 120))[0]
    pts = np.array([[0.3, 0.2, 1.2], [-1.0, 0.5, 0.1]])
    uv_full, _ = full.project(pts)
    uv_small, _ = small.project(pts)
    # INTER_AREA by 4: small pixel u covers full pixels 4u-0.5 .. 4u+3.5, centre 4u + 1.5.
    np.testing.assert_allclose(uv_small, (uv_full + 0.5) / 4 - 0.5, atol=1e-9)
    mask = np.zeros((480, 640), bool)
    mask[100:180, 200:240] = True
    small_mask = downscale_mask(mask, 160, 120)
    assert small_mask.sum() == 20 * 10


def test_quaternion_round_trip_and_look_at_frame():
    R = look_at_rotation([3.9, 1.9, 2.6], [0, 0, 0.9])
    np.testing.assert_allclose(quaternion_to_matrix(matrix_to_quaternion(R)), R, atol=1e-12)
    # optical frame: z forward (towards the target), y down (world z component negative)
    assert R[:, 2] @ (np.array([0, 0, 0.9]) - [3.9, 1.9, 2.6]) > 0 and R[2, 1] < 0


def _rig_with(tmp_path, info=None, pose=None, name='cam_a'):
    info = info if info is not None else _simple_info()
    spec = {
        'cameras': [
            {
                'name': name,
                'camera_info': info,
                'pose': pose or {'position': [3.9, 1.9, 2.6], 'look_at': [0, 0, 0.9]},
            }
        ]
    }
    p = tmp_path / 'rig.yaml'
    p.write_text(yaml.safe_dump(spec))
    return p


def _simple_info():
    return {
        'image_width': 640,
        'image_height': 480,
        'camera_name': 'cam_a',
        'camera_matrix': {'rows': 3, 'cols': 3, 'data': [400, 0, 319.5, 0, 400, 239.5, 0, 0, 1]},
        'distortion_model': 'plumb_bob',
        'distortion_coefficients': {'rows': 1, 'cols': 5, 'data': [0, 0, 0, 0, 0]},
    }


@pytest.mark.parametrize(
    'mutate,field',
    [
        (lambda i: i.pop('camera_matrix'), 'camera_matrix'),
        (
            lambda i: i.update(camera_matrix={'rows': 2, 'cols': 3, 'data': [1, 0, 0, 0, 1, 0]}),
            'camera_matrix',
        ),
        (
            lambda i: i.update(
                camera_matrix={
                    'rows': 3,
                    'cols': 3,
                    'data': [400, 0, 319.5, 0, float('nan'), 239.5, 0, 0, 1],
                }
            ),
            'camera_matrix',
        ),
        (lambda i: i.update(distortion_model='kannala_brandt_wide'), 'distortion_model'),
        (
            lambda i: i.update(distortion_coefficients={'rows': 1, 'cols': 3, 'data': [0, 0, 0]}),
            'distortion_coefficients',
        ),
        (lambda i: i.pop('image_width'), 'image_width'),
    ],
)
def test_bad_calibration_names_file_camera_and_field(tmp_path, mutate, field):
    info = _simple_info()
    mutate(info)
    path = _rig_with(tmp_path, info)
    with pytest.raises(CalibrationError) as exc:
        load_rig(path)
    msg = str(exc.value)
    assert str(path) in msg and 'cam_a' in msg and field in msg


def test_camera_that_cannot_see_the_capture_volume_is_refused(tmp_path):
    path = _rig_with(
        tmp_path, _simple_info(), pose={'position': [3.9, 1.9, 2.6], 'look_at': [8, 4, 3]}
    )
    with pytest.raises(CalibrationError, match=r'cam_a.*cannot see'):
        load_rig(path)


def test_bad_pose_fields(tmp_path):
    with pytest.raises(CalibrationError, match='pose.orientation'):
        load_rig(
            _rig_with(
                tmp_path,
                _simple_info(),
                pose={'position': [3.9, 1.9, 2.6], 'orientation': [0, 0, 1]},
            )
        )
    with pytest.raises(CalibrationError, match='pose.position'):
        load_rig(_rig_with(tmp_path, _simple_info(), pose={'look_at': [0, 0, 1]}))


def test_rig_pose_as_quaternion_and_as_rvec_tvec_agree(tmp_path):
    R = look_at_rotation([3.9, 1.9, 2.6], [0, 0, 0.9])
    q = matrix_to_quaternion(R)
    a = load_rig(
        _rig_with(
            tmp_path, _simple_info(), pose={'position': [3.9, 1.9, 2.6], 'orientation': q.tolist()}
        )
    )[0]
    rvec, _ = cv2.Rodrigues(R.T)
    tvec = -R.T @ np.array([3.9, 1.9, 2.6])
    b = load_rig(
        _rig_with(
            tmp_path, _simple_info(), pose={'rvec': rvec.ravel().tolist(), 'tvec': tvec.tolist()}
        )
    )[0]
    np.testing.assert_allclose(a.R, b.R, atol=1e-9)
    np.testing.assert_allclose(a.t, b.t, atol=1e-9)


def test_calibration_file_path_is_relative_to_the_rig(tmp_path):
    (tmp_path / 'cams').mkdir()
    (tmp_path / 'cams' / 'a.yaml').write_text(yaml.safe_dump(_simple_info()))
    spec = {
        'cameras': [
            {
                'name': 'a',
                'calibration': 'cams/a.yaml',
                'pose': {'position': [3.9, 1.9, 2.6], 'look_at': [0, 0, 0.9]},
            }
        ]
    }
    (tmp_path / 'rig.yaml').write_text(yaml.safe_dump(spec))
    rig = load_rig(tmp_path / 'rig.yaml')
    assert rig.names == ['a']
    (tmp_path / 'cams' / 'a.yaml').unlink()
    with pytest.raises(CalibrationError, match=r"camera 'a'.*a\.yaml"):
        load_rig(tmp_path / 'rig.yaml')


def test_a_relative_rig_file_not_in_the_folder_you_run_in_says_where_it_looked(
        tmp_path, monkeypatch):
    """The error gives the absolute path tried: a relative path is from the folder you run in."""
    (tmp_path / 'elsewhere').mkdir()
    monkeypatch.chdir(tmp_path / 'elsewhere')
    with pytest.raises(CalibrationError) as exc:
        load_rig('studio_rig.yaml')
    assert str(exc.value) == (
        f'studio_rig.yaml: no such rig file: {Path.cwd() / "studio_rig.yaml"} (a relative path '
        'is taken from the folder you run in)')
    with pytest.raises(CalibrationError, match=r'no_rig\.yaml: cannot read rig file \(No such'):
        load_rig(tmp_path / 'no_rig.yaml')  # an absolute path is its own answer


@needs_data
def test_real_camera_info_files_load():
    files = sorted(DATA.rglob('*.yaml'))
    assert len(files) >= 8
    for f in files:
        name, raw = load_camera_info(f)
        assert raw.K.shape == (3, 3) and raw.width > 0
        assert raw.model == 'plumb_bob'  # including the old 'camera_model:' key


@needs_data
def test_distorted_real_calibration_rectifies_to_the_pinhole_model(tmp_path):
    # usb_cam: strong barrel distortion and a non-identity rectification. Draw a dot where the
    # *raw* camera sees a world point, rectify, and the dot must land where Camera.project
    # (rectified pinhole) puts it.
    spec = {
        'cameras': [
            {
                'name': 'usb',
                'calibration': str(DATA / 'usb_cam' / 'camera_info.yaml'),
                'pose': {'position': [3.9, 1.9, 2.6], 'look_at': [0, 0, 0.9]},
            }
        ]
    }
    (tmp_path / 'rig.yaml').write_text(yaml.safe_dump(spec))
    cam = load_rig(tmp_path / 'rig.yaml')[0]
    raw = cam.raw
    np.testing.assert_allclose(cam.K, raw.P[:, :3])
    world = np.array([[0.8, -0.6, 0.4], [-1.0, 0.5, 1.5], [0.0, 0.0, 0.9]])
    R_opt = raw.R_rect.T @ cam.R  # the unrectified optical frame
    t_opt = raw.R_rect.T @ cam.t
    rvec, _ = cv2.Rodrigues(R_opt)
    raw_uv, _ = cv2.projectPoints(world, rvec, t_opt, raw.K, raw.D)
    img = np.zeros((480, 640), np.uint8)
    for u, v in raw_uv.reshape(-1, 2):
        cv2.circle(img, (int(round(u)), int(round(v))), 4, 255, -1)
    rect = cam.rectify(img, interpolation=cv2.INTER_LINEAR)
    uv, _ = cam.project(world)
    n, labels, stats, cents = cv2.connectedComponentsWithStats((rect > 60).astype(np.uint8))
    for p in uv:
        d = np.linalg.norm(cents[1:] - p, axis=1)
        assert d.min() < 1.5, (p, cents[1:])


DEFAULT_RIG_TEXT = (Path(__file__).resolve().parents[2] / 'silpose_ros' / 'data'
                    / 'default_rig.yaml').read_text()
FRONT_LEFT = 'pose: {position: [3.9, 1.9, 2.6], look_at: [0.0, 0.0, 0.9]}'


def _default_rig_but(tmp_path, pose, volume=None):
    """Return the default rig file with cam_front_left's pose (and the capture volume) replaced."""
    text = DEFAULT_RIG_TEXT.replace(FRONT_LEFT, f'pose: {pose}', 1)
    if volume:
        text = text.replace('capture_volume: {lower: [-2.5, -1.2, 0.0], upper: [2.5, 1.2, 2.0]}',
                            f'capture_volume: {volume}')
    path = tmp_path / 'rig.yaml'
    path.write_text(text)
    return path


def test_one_camera_far_out_that_looks_at_the_scene_is_a_warning(tmp_path):
    """3.9 typed 39: the other three within 5 m of where they look, this one 39 m off."""
    path = _default_rig_but(tmp_path, '{position: [39, 1.9, 2.6], look_at: [0.0, 0.0, 0.9]}')
    rig = load_rig(path)
    assert rig.warnings == [
        f"{path}: camera 'cam_front_left': the camera is 39.1 m from the point the other cameras "
        'look at (0.00, 0.00, 0.90), 8.4 times their typical 4.7 m (a camera more than 3 times as '
        'far is suspect): check its position, a typo in one translation lands a camera there; it '
        'does look at that point, so it is used']
    assert rig.select(['cam_front_right', 'cam_back_right', 'cam_back_left']).warnings == []


def test_one_camera_far_out_and_looking_away_is_refused(tmp_path):
    # it sees a corner of the (long) capture volume, so only the far-out check can tell
    path = _default_rig_but(tmp_path, '{position: [39, 5, 2.6], look_at: [36, -2, 1]}',
                            volume='{lower: [-40, -2, 0], upper: [40, 2, 2]}')
    with pytest.raises(CalibrationError) as exc:
        load_rig(path)
    msg = str(exc.value)
    assert msg.startswith(f"{path}: camera 'cam_front_left': the camera is 39.4 m from the point "
                          'the other cameras look at'), msg
    assert 'and it does not look at that point (' in msg and 'outside its 640x480 image' in msg


def test_shipped_and_real_rigs_have_no_camera_far_out():
    """The studio and Pose2Sim calibrations: test_rig_import_footage (their farthest: 1.3x)."""
    data = Path(__file__).resolve().parents[2] / 'silpose_ros' / 'data'
    for path in [None, *sorted(data.glob('*rig*.yaml'))]:
        assert load_rig(path).warnings == [], path


def test_two_cameras_at_one_position_make_no_third_camera_far_out(tmp_path):
    """Of three, two at one spot meet there: no typical distance to judge the third by."""
    text = DEFAULT_RIG_TEXT[:DEFAULT_RIG_TEXT.index('  - name: cam_back_left')]
    text = text.replace('pose: {position: [3.9, -1.9, 2.6], look_at: [0.0, 0.0, 0.9]}',
                        'pose: {position: [3.9, 1.9, 2.6], look_at: [0.0, -1.0, 0.9]}')
    path = tmp_path / 'rig.yaml'
    path.write_text(text)
    rig = load_rig(path)
    assert list(rig.names) == ['cam_front_left', 'cam_front_right', 'cam_back_right']
    assert rig.warnings == []  # it said 'cam_back_right ... 165963751751107.3 times ... 0.0 m'
