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
Rig import from other tools' files, on fixtures written here from the default rig.

Every format round-trips to the default rig's cameras; bad files name the file, camera and field.
The real calibrations of ../shared/data are in test_rig_import_footage.
"""

from dataclasses import replace
import math
import warnings

import cv2
import numpy as np
import pytest
from rig_fixtures import opencv_files, qca_text, RIG, toml_text, write_filestorage
from silpose_ros.core.calibration import CalibrationError
from silpose_ros.core.cameras import load_rig, look_at_rotation
from silpose_ros.core.rig_formats import ForeignCamera
from silpose_ros.core.rig_import import axes_transform, import_rig, units_hint, up_transform


K = RIG[0].K


def assert_same_cameras(imported, rig=RIG, tol=1e-6):
    assert len(imported.cameras) == len(rig)
    for got, want in zip(imported.cameras, rig):
        np.testing.assert_allclose(got.position, want.position, atol=tol)
        np.testing.assert_allclose(got.R, want.R, atol=tol)
        np.testing.assert_allclose(got.K, want.K, atol=tol)


@pytest.mark.parametrize('suffix', ['.xml', '.yaml', '.json'])
def test_opencv_filestorage_round_trips_to_the_rig(tmp_path, suffix):
    imported = import_rig('opencv', opencv_files(tmp_path, suffix))
    assert_same_cameras(imported, tol=1e-5)
    assert [c.name for c in imported.cameras] == ['cam1', 'cam2', 'cam3', 'cam4']
    out = tmp_path / 'rig.yaml'
    out.write_text(imported.to_yaml())
    loaded = load_rig(out)
    for got, want in zip(loaded, RIG):
        np.testing.assert_allclose(got.position, want.position, atol=1e-6)
        np.testing.assert_allclose(got.R, want.R, atol=1e-8)
    text = out.read_text()
    assert '#   X_rig = A @ (0.001 * X_file)   (file lengths in mm)' in text
    assert '#   A = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]' in text


def test_the_other_node_names_and_a_world_upside_down(tmp_path):
    flip = up_transform(np.array([0.0, 0.0, -1.0]))  # the file's world has z down
    files = opencv_files(
        tmp_path, names=('CameraMatrix', 'DistortionCoeffs', 'RotationValues',
                         'TranslationValues'), flip=flip.T,
    )
    imported = import_rig('opencv', files)
    assert_same_cameras(imported, tol=1e-5)
    np.testing.assert_allclose(imported.A, flip)
    assert 'file axis -z' in ' '.join(imported.how)


def test_world_axes_and_names_and_units(tmp_path):
    A = axes_transform('y,x,-z')
    files = opencv_files(tmp_path, scale=1.0, flip=A)
    imported = import_rig('opencv', files, world_axes='y,x,-z', units='m',
                          names=['a', 'b', 'c', 'd'])
    assert_same_cameras(imported, tol=1e-5)
    assert [c.name for c in imported.cameras] == ['a', 'b', 'c', 'd']
    with pytest.raises(CalibrationError, match='not a rotation'):
        axes_transform('x,y,-z')
    with pytest.raises(CalibrationError, match='--names gives 2 names for 4 cameras'):
        import_rig('opencv', files, names=['a', 'b'])


def test_size_from_a_video_next_to_the_file_or_the_option(tmp_path):
    files = opencv_files(tmp_path, size=False)
    with pytest.raises(CalibrationError, match=r"camera 'cam1': field 'image size' is missing"):
        import_rig('opencv', files)
    assert import_rig('opencv', files, size=(640, 480)).cameras[0].width == 640
    video = cv2.VideoWriter(str(tmp_path / 'cam1' / 'video.avi'),
                            cv2.VideoWriter_fourcc(*'MJPG'), 25, (640, 480))
    video.write(np.zeros((480, 640, 3), np.uint8))
    video.release()
    imported = import_rig('opencv', files[:1])
    assert (imported.cameras[0].width, imported.cameras[0].height) == (640, 480)
    assert 'video.avi' in imported.cameras[0].size_from


def test_opencv_bad_files_name_file_camera_and_field(tmp_path):
    files = opencv_files(tmp_path)
    fs = cv2.FileStorage(str(files[1]), cv2.FILE_STORAGE_WRITE)
    fs.write('CameraMatrix', K)
    fs.write('TranslationVector', np.zeros((3, 1)))
    fs.release()
    with pytest.raises(CalibrationError) as exc:
        import_rig('opencv', files)
    assert str(exc.value) == (
        f"{files[1]}: camera 'cam2': node RotationVector or RotationValues or rvec is missing"
    )
    fs = cv2.FileStorage(str(files[1]), cv2.FILE_STORAGE_WRITE)
    fs.write('CameraMatrix', K)
    fs.write('RotationVector', np.zeros((2, 1)))
    fs.write('TranslationVector', np.zeros((3, 1)))
    fs.release()
    with pytest.raises(CalibrationError, match=r"camera 'cam2': field 'RotationVector' must have "
                                               r'3 or 9 values, got shape 2x1'):
        import_rig('opencv', files)
    files[1].write_bytes(bytes(range(256)) * 4)
    with pytest.raises(CalibrationError, match=r'config.xml: not an OpenCV FileStorage file'):
        import_rig('opencv', files)
    files[1].write_text('<opencv_storage><CameraMatrix>1 2</opencv_storage>')
    with pytest.raises(CalibrationError, match=r'cam2.config.xml: not an OpenCV FileStorage file'):
        import_rig('opencv', files)


def test_a_camera_facing_away_is_named(tmp_path):
    files = opencv_files(tmp_path)
    cam = RIG[2]
    R = look_at_rotation(cam.position, [-6.0, -3.0, 2.6]).T
    turned = replace(cam, R=R, t=-R @ cam.position)
    write_filestorage(files[2], turned)
    vol = ([-1, -1, 0], [1, 1, 2])
    with pytest.raises(CalibrationError) as exc:
        import_rig('opencv', files, volume=vol)
    msg = str(exc.value)
    assert msg.startswith(f"{files[2]}: camera 'cam3': fields 'RotationVector'/"
                          "'TranslationVector': the camera faces away from the capture volume")


def test_toml_round_trips_and_fisheye_is_equidistant(tmp_path):
    path = tmp_path / 'Calib.toml'
    path.write_text(toml_text(RIG))
    imported = import_rig('pose2sim', [path])
    assert_same_cameras(imported)
    assert imported.cameras[0].model == 'plumb_bob'
    np.testing.assert_allclose(imported.cameras[0].D, [-0.05, 0.1, 0, 0, 0])
    path.write_text(toml_text(RIG, fisheye=True))
    cam = import_rig('anipose', [path]).cameras[0]
    assert cam.model == 'equidistant' and cam.D.size == 4


def test_toml_bad_input(tmp_path):
    path = tmp_path / 'Calib.toml'
    path.write_text(toml_text(RIG).replace('size = [ 640.0, 480.0]', 'size = [ 640.0]', 1))
    with pytest.raises(CalibrationError, match=r"Calib.toml: camera 'cam_01': field 'size' must "
                                               r'have 2 values'):
        import_rig('toml', [path])
    path.write_text(toml_text(RIG).replace('translation', 'tr', 1))
    with pytest.raises(CalibrationError, match=r"camera 'cam_01': field 'translation' is missing"):
        import_rig('toml', [path])
    path.write_bytes(b'\xff\xfe\x00' * 50)
    with pytest.raises(CalibrationError, match=r'Calib.toml: not a text TOML file'):
        import_rig('toml', [path])


def test_qualisys_round_trips(tmp_path):
    path = tmp_path / 'Calib.qca.txt'
    path.write_text(qca_text(RIG, left=8))
    imported = import_rig('qca', [path])
    assert_same_cameras(imported)
    np.testing.assert_allclose(imported.cameras[0].D, [-0.05, 0.1, 0.001, -0.002, 0.0])
    assert imported.cameras[0].width == 640


def test_qualisys_bad_input(tmp_path):
    path = tmp_path / 'Calib.qca.txt'
    path.write_text(qca_text(RIG).replace('focalLengthV=', 'focalLengthW=', 1))
    with pytest.raises(CalibrationError, match=r"Calib.qca.txt: camera 'cam_01': field "
                                               r"'intrinsic.focalLengthV' is missing"):
        import_rig('qualisys', [path])
    path.write_text(qca_text(RIG)[:200])
    with pytest.raises(CalibrationError, match=r'Calib.qca.txt: not a Qualisys .qca.txt file'):
        import_rig('qualisys', [path])


def test_unknown_format_and_missing_file(tmp_path):
    with pytest.raises(CalibrationError, match="unknown calibration format 'vicon'"):
        import_rig('vicon', [tmp_path / 'x'])
    with pytest.raises(CalibrationError, match='x.xml: no such file'):
        import_rig('opencv', [tmp_path / 'x.xml'])


def test_automatic_capture_volume_is_around_the_cameras_focus(tmp_path):
    imported = import_rig('opencv', opencv_files(tmp_path))
    # the default rig's cameras all look at (0, 0, 0.9)
    np.testing.assert_allclose(imported.center, [0.0, 0.0, 1.0], atol=1e-3)
    assert math.isclose(imported.upper[2], 2.0) and imported.lower[2] == 0.0


def test_a_file_read_in_the_wrong_unit_is_refused_naming_the_right_one(tmp_path):
    # the default rig (cameras 8.7 m apart at most) written in mm, cm and m
    mm = opencv_files(tmp_path / 'mm')
    with pytest.raises(CalibrationError) as exc:
        import_rig('opencv', mm, units='m')
    msg = str(exc.value)
    assert msg.startswith(f'{mm[0]} (and 3 more): with --units m the cameras are up to 8.7 km '
                          'apart'), msg
    assert 'probably in mm: --units mm gives cameras 8.68 m apart' in msg
    # a cm file read as m: cm gives the room, not mm (0.9 m apart, also under the limits)
    cm = opencv_files(tmp_path / 'cm', scale=100.0)
    with pytest.raises(CalibrationError, match='probably in cm: --units cm gives cameras 8.68 m'):
        import_rig('opencv', cm, units='m')
    # metres read as the OpenCV default mm: cameras 8.7 mm apart inside the capture volume
    m = opencv_files(tmp_path / 'm', scale=1.0)
    with pytest.raises(CalibrationError, match=r'with --units mm the cameras are up to 8\.7 mm '
                                               r'apart.*probably in m: --units m gives'):
        import_rig('opencv', m)
    # read right, each is the default rig
    for files, unit in ((mm, 'mm'), (cm, 'cm'), (m, 'm')):
        assert_same_cameras(import_rig('opencv', files, units=unit), tol=1e-5)


def test_a_rig_too_small_to_refuse_on_size_still_names_the_unit_when_a_check_fails(tmp_path):
    # metres read as cm: cameras 8.7 cm apart, inside the 2 m volume, so they cannot all face it
    m = opencv_files(tmp_path, scale=1.0)
    with pytest.raises(CalibrationError, match=r'the camera faces away .*; or the file is not in '
                                               r'cm: --units m gives cameras 8\.68 m apart'):
        import_rig('opencv', m, units='cm')


def test_a_rig_far_from_a_given_capture_volume_is_refused_naming_the_volume(tmp_path):
    # the rig is room-sized where its cameras look: the volume given is what is wrong
    with pytest.raises(CalibrationError, match=r'from the capture volume centre: not a mocap '
                                               r'rig .*plausible size around the point they look '
                                               r'at, \[0\.0, 0\.0, 1\.0\]: check '
                                               r'--capture-volume'):
        import_rig('opencv', opencv_files(tmp_path), volume=([99, 99, 0], [101, 101, 2]))


def test_a_rig_too_big_in_every_unit_names_the_limit(tmp_path):
    # 86.8 km apart read as m, still 86.8 m as mm: no unit makes a room of it
    files = opencv_files(tmp_path, scale=1e4)
    with pytest.raises(CalibrationError) as exc:
        import_rig('opencv', files, units='m')
    msg = str(exc.value)
    assert msg.endswith('no --units gives a rig of that size: check the translations (a rig '
                        'over 50 m cannot be imported: no option lifts the limit)'), msg
    with pytest.raises(CalibrationError, match=r'check the translations and --capture-volume '
                                               r'\(a rig over 50 m'):
        import_rig('opencv', files, units='m', volume=([-1, -1, 0], [1, 1, 2]))


def test_units_hint_of_cameras_all_at_the_volume_centre_is_none():
    centre = np.array([0.0, 0.0, 1.0])
    cam = ForeignCamera('c', 'f', 640, 480, K, np.zeros(5), 'plumb_bob', np.eye(3), -centre)
    with warnings.catch_warnings():
        warnings.simplefilter('error')  # no log(0)
        assert units_hint([cam, replace(cam, name='d')], 'm', ([-1, -1, 0], [1, 1, 2])) is None


def _typo(files, i, t):
    """Rewrite camera ``i``'s file with the translation ``t`` (m), its rotation kept."""
    write_filestorage(files[i], replace(RIG[i], t=np.asarray(t, float)))


def test_one_camera_far_out_and_looking_away_is_refused_naming_it(tmp_path):
    """A typo in one translation: the wrong-unit check passes it (the rig is under 50 m)."""
    files = opencv_files(tmp_path)
    _typo(files, 1, RIG[1].t + [20.0, 0.0, 0.0])  # 20 m sideways, still aimed as before
    with pytest.raises(CalibrationError) as exc:
        import_rig('opencv', files)
    msg = str(exc.value)
    assert msg.startswith(f"{files[1]}: camera 'cam2': the camera is 20.5 m from the point the "
                          'other cameras look at (0.00, 0.00, 0.90), 4.4 times their typical '
                          '4.7 m (a camera more than 3 times as far is suspect): check its '
                          'position'), msg
    assert msg.endswith('and it does not look at that point (77 degrees off its optical axis, '
                        'outside its 640x480 image)'), msg


def test_one_camera_far_out_that_looks_at_the_scene_is_a_warning(tmp_path):
    files = opencv_files(tmp_path)
    _typo(files, 0, [RIG[0].t[0], RIG[0].t[1], 39.88])  # 4.988 typed 39.88: 35 m back
    rig = import_rig('opencv', files)  # a long lens placed far on purpose looks like this
    assert [w.split(': the camera is ')[0] for w in rig.warnings] == [f"{files[0]}: camera 'cam1'"]
    assert ('39.6 m from the point the other cameras look at (0.00, 0.00, 0.90), 8.5 times their '
            'typical 4.7 m') in rig.warnings[0], rig.warnings
    assert rig.warnings[0].endswith('; it does look at that point, so it is used')
    assert import_rig('opencv', opencv_files(tmp_path / 'good')).warnings == []
