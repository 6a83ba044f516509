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
Rig import on the real calibrations of ../shared/data/footage (skipped when it is absent).

- studio_4cam_background: two independent OpenCV calibrations of one rig (different node names,
  board axes swapped and z down in one of them) agree once both are in REP 103.
- pose2sim_balancing_4cam: the Pose2Sim TOML and the Qualisys .qca.txt it was converted from give
  the same rig, except the TOML's distortions, which are the .qca.txt's divided by 64.
"""

from pathlib import Path

import cv2
import numpy as np
import pytest
from silpose_ros.core.calibration import CalibrationError
from silpose_ros.core.cameras import load_rig
from silpose_ros.core.rig_import import import_rig


FOOTAGE = Path(__file__).resolve().parents[3] / 'shared' / 'data' / 'footage'
STUDIO = FOOTAGE / 'studio_4cam_background'
BALANCING = FOOTAGE / 'pose2sim_balancing_4cam'
needs_studio = pytest.mark.skipif(
    not STUDIO.is_dir(), reason='real studio footage (../shared/data) not available here'
)
needs_balancing = pytest.mark.skipif(
    not BALANCING.is_dir(), reason='real balancing footage (../shared/data) not available here'
)


def project(cam, points):
    return cv2.projectPoints(points, cv2.Rodrigues(cam.R)[0], cam.t, cam.K, cam.D)[0].reshape(
        -1, 2)


def studio_rigs():
    lorenzo = import_rig('opencv', sorted(STUDIO.glob('cam*/config_lorenzobini.xml')))
    # ChristosP1 put the board's x and y the other way round, and its z points into the floor
    christos = import_rig('opencv', sorted(STUDIO.glob('cam*/config_ChristosP1.xml')),
                          world_axes='y,x,-z')
    return lorenzo, christos


@needs_studio
def test_the_two_studio_calibrations_agree():
    lorenzo, christos = studio_rigs()
    assert 'file axis +z' in ' '.join(lorenzo.how)
    board = np.array([[0.115 * i, 0.115 * j, 0.0] for j in range(6) for i in range(8)])
    for a, b in zip(lorenzo.cameras, christos.cameras):
        assert (a.width, a.height) == (b.width, b.height) == (644, 486)
        # Measured: centres 8..28 cm apart, 2..8 cm across the line of sight (a one-board PnP
        # trades distance for focal length and distortion); the board's corners agree.
        gap = np.linalg.norm(a.position - b.position)
        assert gap < 0.30, (a.name, gap)
        d = a.position - b.position
        sight = a.position - board.mean(axis=0)
        sight /= np.linalg.norm(sight)
        across = np.linalg.norm(d - sight * (d @ sight))
        assert across < 0.10, (a.name, across)
        err = np.linalg.norm(project(a, board) - project(b, board), axis=1)
        assert err.mean() < 2.5 and err.max() < 5.0, (a.name, err.mean(), err.max())
        # the capture volume (2 x 2 x 2 m where the cameras look): a few pixels more
        vol = np.stack(np.meshgrid(*[np.linspace(lo, hi, 4) for lo, hi in
                                     zip(lorenzo.lower, lorenzo.upper)]), -1).reshape(-1, 3)
        err = np.linalg.norm(project(a, vol) - project(b, vol), axis=1)
        assert err.mean() < 10.0, (a.name, err.mean())


@needs_studio
def test_studio_rig_file_loads_back(tmp_path):
    lorenzo, _ = studio_rigs()
    out = tmp_path / 'rig.yaml'
    out.write_text(lorenzo.to_yaml(tmp_path / 'cams', tmp_path))
    rig = load_rig(out)
    assert rig.names == ['cam1', 'cam2', 'cam3', 'cam4']
    assert (tmp_path / 'cams' / 'cam1.yaml').is_file()
    for cam in rig:
        uv, z = cam.project(lorenzo.center)
        assert z > 2.0 and 0 <= uv[0] < 644 and 0 <= uv[1] < 486
    assert rig.warnings == []  # no camera far out (the farthest: 1.3 times the others)


@needs_studio
@needs_balancing
def test_the_real_calibrations_in_a_wrong_unit_are_refused_naming_the_right_one():
    # the studio XMLs and the .qca.txt are in mm, the TOML in m (imported right above and below)
    studio = sorted(STUDIO.glob('cam*/config_lorenzobini.xml'))
    with pytest.raises(CalibrationError, match=r'with --units m the cameras are up to 6\.3 km '
                                               r'.*probably in mm: --units mm gives cameras '
                                               r'6\.27 m apart, 3\.68 m from'):
        import_rig('opencv', studio, units='m')
    with pytest.raises(CalibrationError, match=r'probably in mm: --units mm gives cameras 6\.27'):
        import_rig('opencv', studio, units='cm')
    calib = BALANCING / 'calibration'
    with pytest.raises(CalibrationError, match=r'probably in mm: --units mm gives cameras 6\.69'):
        import_rig('qualisys', [calib / 'Calib.qca.txt'], units='m')
    with pytest.raises(CalibrationError, match=r'with --units mm the cameras are up to 6\.7 mm '
                                               r'.*probably in m: --units m gives cameras 6\.69'):
        import_rig('toml', [calib / 'Calib_qualisys.toml'], units='mm')


@needs_balancing
def test_the_balancing_toml_and_qca_agree():
    calib = BALANCING / 'calibration'
    toml = import_rig('toml', [calib / 'Calib_qualisys.toml'])
    qca = import_rig('qualisys', [calib / 'Calib.qca.txt'])
    assert 'divided by 64' in ' '.join(toml.how)
    assert [c.name for c in toml.cameras] == [c.name for c in qca.cameras] == [
        'cam_01', 'cam_02', 'cam_03', 'cam_04']
    for a, b in zip(toml.cameras, qca.cameras):
        assert (a.width, a.height) == (b.width, b.height) == (1088, 1920)
        np.testing.assert_allclose(a.position, b.position, atol=1e-6)
        np.testing.assert_allclose(a.R, b.R, atol=1e-6)
        np.testing.assert_allclose(a.K, b.K, atol=1e-4)
        np.testing.assert_allclose(64 * a.D[:4], b.D[:4], atol=1e-6)
    np.testing.assert_allclose(toml.center, qca.center, atol=1e-3)
    for rig in (toml, qca, *studio_rigs()):  # no camera far out: the farthest 1.1-1.3 times
        assert rig.warnings == [], rig.warnings


@needs_balancing
def test_the_reference_keypoints_fall_in_the_balancing_volume_and_images():
    qca = import_rig('qualisys', [BALANCING / 'calibration' / 'Calib.qca.txt'])
    trc = BALANCING / 'reference_pose3d_trc' / 'S00_P00_T01_BalancingTrial_0-100.trc'
    rows = np.loadtxt(trc, skiprows=5, max_rows=10)
    xyz = rows[:, 2:].reshape(-1, 3)
    xyz = xyz[np.all(np.isfinite(xyz), axis=1)]
    world = xyz[:, [2, 0, 1]]  # the TRC is Y-up: world = (Z, X, Y)
    assert np.all(world >= qca.lower - 0.05) and np.all(world <= qca.upper + 0.05)
    for cam in qca.cameras:
        uv = project(cam, world)
        assert np.all((uv > 0) & (uv < [cam.width, cam.height])), cam.name
