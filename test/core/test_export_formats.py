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

"""BVH, TRC and C3D export: read back with our readers and, where installed, independent ones."""

import numpy as np
import pytest

from silpose_ros.core import export_bvh as eb
from silpose_ros.core.bvh import load_bvh, parse_bvh
from silpose_ros.core.export_c3d import read_c3d, write_c3d
from silpose_ros.core.export_motion import ExportError, held, Motion, to_grid
from silpose_ros.core.export_trc import parse_trc, REP_TO_OPENSIM, trc_text

T0 = 1_700_000_000_000_000_000


def _poses(model, n, seed=1):
    rng = np.random.default_rng(seed)
    return model.lower + rng.random((n, model.dof)) * (model.upper - model.lower)


@pytest.fixture(scope='module')
def fitted(model):
    """Return a body with other lengths than the built-in one, as silpose fit-body makes."""
    return model.with_shape(height=1.62, thigh=1.2, upper_arm=0.85, shoulder_width=1.1)


@pytest.mark.parametrize('body', ['built-in', 'fitted'])
def test_bvh_joint_positions_are_the_avatars_forward_kinematics(body, model, fitted, tmp_path):
    m = model if body == 'built-in' else fitted
    q = _poses(m, 6)
    text = eb.bvh_text(m, q, 1 / 25)
    bvh = parse_bvh(text)
    assert bvh.frames == 6 and bvh.frame_time == pytest.approx(0.04)
    segs = eb.skeleton(m)
    assert [s.name for s in segs] == [
        'pelvis', 'torso', 'head', 'left_upper_arm', 'left_forearm', 'right_upper_arm',
        'right_forearm', 'left_thigh', 'left_shin', 'right_thigh', 'right_shin']
    # every avatar joint is exactly one channel; 6 on the root, 3 on every other joint
    driven = sorted(j for s in segs for _, j, _ in s.channels if j >= 0)
    assert driven == list(range(m.dof))
    assert [len(j.channels) for j in bvh.joints if not j.end_site] == [6] + [3] * 10
    pos, rot = bvh.forward(scale=0.01)  # cm -> m, y-up -> z-up
    kin = m.forward(q)
    for s in segs:
        k = bvh.index(s.name)
        np.testing.assert_allclose(pos[:, k], kin.link_positions[s.link], atol=1e-6)
        np.testing.assert_allclose(rot[:, k], kin.link_rotations[s.link], atol=1e-6)
    # the offsets are the body's own: the thigh of the fitted body is longer
    shin = bvh.joints[bvh.index('left_shin')]
    assert shin.offset[1] == pytest.approx(100 * m.joints[m.index('left_knee')].origin[2])
    if body == 'fitted':
        assert shin.offset[1] < 100 * model.joints[model.index('left_knee')].origin[2] - 1.0
    # an independent parser (bvhio, as Blender reads BVH: y up, channel order = rotation order)
    bvhio = pytest.importorskip('bvhio')
    path = tmp_path / 'm.bvh'
    path.write_text(text)
    root = bvhio.readAsHierarchy(str(path))
    for f in range(len(q)):
        root.loadPose(f)
        for joint, _, _ in root.layout():
            if joint.Name in bvh.names:
                x, y, z = joint.PositionWorld
                np.testing.assert_allclose(
                    np.array([z, x, y]) * 0.01, pos[f, bvh.index(joint.Name)], atol=1e-5)
    assert load_bvh(path).names == bvh.names


def test_bvh_refuses_what_it_cannot_say(model):
    spec = dict(model._spec)
    spec['joints'] = [dict(j) for j in spec['joints']]
    spec['joints'][7]['axis'] = [0, 0.6, 0.8]
    from silpose_ros.core.avatar import AvatarModel

    odd = AvatarModel(spec)
    with pytest.raises(ExportError, match="'neck_pitch'.*x, y or z"):
        eb.skeleton(odd)
    q = _poses(model, 2)
    q[1, 0] = np.nan
    with pytest.raises(ExportError, match='fill the empty ones'):
        eb.bvh_text(model, q, 0.04)


def test_grid_rate_gaps_and_held_frames():
    period = 40_000_000
    stamps = T0 + period * np.array([0, 1, 2, 4, 5, 6])  # one set lost (3)
    poses = np.arange(6.0)[:, None] * np.ones((6, 2))
    poses[1] = np.nan  # an estimate that failed
    grid = to_grid(Motion(stamps, poses))
    assert grid.rate_hz == pytest.approx(25.0) and grid.frames == 7
    assert grid.source.tolist() == [0, 1, 2, -1, 3, 4, 5]
    assert grid.empty.tolist() == [False, True, False, True, False, False, False]
    assert any('1 frames' in n for n in grid.notes)
    filled, n = held(grid.poses)
    assert n == 2 and filled[:, 0].tolist() == [0, 0, 2, 2, 3, 4, 5]
    # empty frames before the first estimate take the first one
    assert held(np.array([[np.nan], [7.0]]))[0].ravel().tolist() == [7.0, 7.0]
    # jittered stamps still give the camera rate, and one frame gets a default rate
    jitter = T0 + np.array([0, 33_400_000, 66_600_000, 100_100_000])
    assert to_grid(Motion(jitter, np.zeros((4, 1)))).rate_hz == pytest.approx(30, rel=0.01)
    one = to_grid(Motion(stamps[:1], poses[:1]))
    assert one.frames == 1 and 'one frame' in one.notes[0]
    with pytest.raises(ExportError, match='no estimated frame'):
        to_grid(Motion(stamps[:2], np.full((2, 2), np.nan)))


def test_a_lower_rate_keeps_the_set_nearest_each_frame():
    # silpose export --rate 25 of a 50 Hz recording: frame 2 (80 ms) took the 60 ms set (the
    # first to round onto it) and the note blamed irregular stamps
    stamps = T0 + 20_000_000 * np.arange(24)
    grid = to_grid(Motion(stamps, np.arange(24.0)[:, None]), 25.0)
    assert grid.source.tolist()[:12] == list(range(0, 24, 2))
    assert grid.notes[0] == ('11 stamps fell on a frame already taken at 25 Hz (the stamps run at '
                             '50 Hz); the estimate nearest each frame is kept')
    twice = T0 + 1_000_000 * np.array([0, 40, 80, 81, 120])  # one frame's set twice
    assert '(irregular stamps)' in to_grid(Motion(twice, np.zeros((5, 1)))).notes[0]


def test_motion_from_frames_sorts_and_marks_missing():
    m = Motion.from_frames(2, [(T0 + 2, [1, 2]), (T0, None), (T0 + 1, [3, 4])])
    assert m.stamps_ns.tolist() == [T0, T0 + 1, T0 + 2]
    assert m.valid.tolist() == [False, True, True]


@pytest.mark.parametrize('units', ['m', 'mm'])
def test_trc_header_axes_units_and_blank_frames(units, model):
    q = _poses(model, 3)
    q[:, 2] = 0.93  # standing height, so y up is visible
    q[:, 4:] = 0.0
    pts = model.keypoints_of(q)
    pts[1] = np.nan
    text = trc_text(model.keypoint_names, pts, 25.0, units=units, file_name='walk.trc')
    lines = text.splitlines()
    assert lines[0].split('\t') == ['PathFileType', '4', '(X/Y/Z)', 'walk.trc']
    assert lines[1].split('\t') == ['DataRate', 'CameraRate', 'NumFrames', 'NumMarkers', 'Units',
                                    'OrigDataRate', 'OrigDataStartFrame', 'OrigNumFrames']
    assert lines[2].split('\t') == ['25', '25', '3', '12', units, '25', '1', '3']
    assert lines[3].split('\t')[:6] == ['Frame#', 'Time', 'head', '', '', 'left_shoulder']
    assert lines[4].split('\t')[2:5] == ['X1', 'Y1', 'Z1'] and lines[5] == ''
    assert lines[7].split('\t')[:2] == ['2', '0.040000'] and set(lines[7].split('\t')[2:]) == {''}
    trc = parse_trc(text)
    assert trc.names == model.keypoint_names and trc.rate_hz == 25.0 and trc.units == units
    scale = 1000.0 if units == 'mm' else 1.0
    back = trc.points / scale @ REP_TO_OPENSIM  # OpenSim's axes -> REP 103
    np.testing.assert_allclose(back[[0, 2]], pts[[0, 2]], atol=2e-6 if units == 'm' else 1e-3)
    assert np.isnan(trc.points[1]).all()
    head, foot = model.keypoint_names.index('head'), model.keypoint_names.index('left_foot')
    assert trc.points[0, head, 1] > trc.points[0, foot, 1] + 1.0 * scale  # Y is up
    with pytest.raises(ExportError, match='units'):
        trc_text(model.keypoint_names, pts, 25.0, units='cm')


def test_c3d_points_parameters_and_invalid_frames(model, tmp_path):
    pytest.importorskip('c3d')
    pts = model.keypoints_of(_poses(model, 4))
    pts[2] = np.nan
    path = tmp_path / 'm.c3d'
    write_c3d(path, model.keypoint_names, pts, 25.0)
    labels, rate, units, back = read_c3d(path)
    assert labels == model.keypoint_names and rate == 25.0 and units == 'mm'
    np.testing.assert_allclose(back[[0, 1, 3]], 1000 * pts[[0, 1, 3]], atol=1e-3)
    assert np.isnan(back[2]).all()
    ezc3d = pytest.importorskip('ezc3d')  # an independent reader (C++)
    c = ezc3d.c3d(str(path))
    point = c['parameters']['POINT']
    assert point['LABELS']['value'] == model.keypoint_names
    assert point['RATE']['value'][0] == 25.0 and point['UNITS']['value'] == ['mm']
    xyz = c['data']['points'][:3].transpose(2, 1, 0)
    np.testing.assert_allclose(xyz[[0, 1, 3]], 1000 * pts[[0, 1, 3]], atol=1e-3)
    assert np.isnan(xyz[2]).all()
    residuals = c['data']['meta_points']['residuals'][0].T
    assert (residuals[2] == -1).all() and (residuals[[0, 1, 3]] >= 0).all()
