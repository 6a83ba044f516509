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

"""The BVH reader: hierarchy, offsets, channel orders, end sites, units and z-up, by hand."""
from pathlib import Path

import numpy as np
import pytest

from silpose_ros.core.bvh import BvhError, load_bvh, parse_bvh

DATA = Path(__file__).resolve().parents[2].parent / 'shared' / 'data' / 'mocap'

TINY = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Knee
  {
    OFFSET 0 -40 0
    CHANNELS 3 Xrotation Yrotation Zrotation
    End Site
    {
      OFFSET 0 -50 0
    }
  }
  JOINT Arm
  {
    OFFSET 10 0 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    End Site
    {
      OFFSET 20 0 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.04
1 90 3 0 0 0 0 0 0 0 0 0
0 100 0 90 0 0 90 0 0 0 90 0
"""


def test_hierarchy_channels_and_frames():
    bvh = parse_bvh(TINY, 'tiny')
    assert bvh.names == ['Hips', 'Knee', 'Knee_end', 'Arm', 'Arm_end']
    assert [j.parent for j in bvh.joints] == [-1, 0, 1, 0, 3]
    assert [j.first_channel for j in bvh.joints if j.channels] == [0, 6, 9]
    assert bvh.joints[2].end_site and not bvh.joints[2].channels
    assert bvh.frames == 2 and bvh.fps == pytest.approx(25.0)
    np.testing.assert_allclose(bvh.joints[1].offset, [0, -40, 0])


def test_forward_kinematics_by_hand():
    bvh = parse_bvh(TINY, 'tiny')
    # Frame 0, no rotation, y-up as in the file: offsets add up from the root's position.
    pos, _ = bvh.forward(0, scale=1.0, z_up=False)
    np.testing.assert_allclose(pos[0, bvh.index('Knee_end')], [1, 0, 3])
    np.testing.assert_allclose(pos[0, bvh.index('Arm_end')], [31, 90, 3])
    # Frame 1: the root turns +90 deg about z (Zrotation first), so its x axis points along +y; the
    # knee then turns 90 deg about x, taking the shin (0, -50, 0) to (0, 0, -50) in the hips'
    # frame.
    pos, rot = bvh.forward(1, scale=0.01, z_up=False)
    np.testing.assert_allclose(pos[0, bvh.index('Hips')], [0, 1.0, 0])
    np.testing.assert_allclose(pos[0, bvh.index('Knee')], [0.40, 1.0, 0], atol=1e-12)
    np.testing.assert_allclose(pos[0, bvh.index('Knee_end')], [0.40, 1.0, -0.5], atol=1e-12)
    # The arm's channels are Z Y X: Ry(90) after the root's Rz(90); the arm end (20, 0, 0) -> (0,
    # 0, -20) in the arm's parent frame, which the root turns about z (no effect on z).
    np.testing.assert_allclose(pos[0, bvh.index('Arm')], [0, 1.1, 0], atol=1e-12)
    np.testing.assert_allclose(pos[0, bvh.index('Arm_end')], [0, 1.1, -0.2], atol=1e-12)
    assert np.allclose(rot[0, 0] @ rot[0, 0].T, np.eye(3))


def test_channel_order_matters():
    # The same three angles in another order give another rotation: Rz Rx Ry != Rx Ry Rz.
    a = TINY.replace('CHANNELS 3 Xrotation Yrotation Zrotation',
                     'CHANNELS 3 Zrotation Xrotation Yrotation')
    a = a.replace('0 100 0 90 0 0 90 0 0 0 90 0', '0 0 0 0 0 0 30 60 0 0 0 0')
    b = a.replace('CHANNELS 3 Zrotation Xrotation Yrotation',
                  'CHANNELS 3 Xrotation Yrotation Zrotation')
    pa, _ = parse_bvh(a).forward(1, z_up=False)
    pb, _ = parse_bvh(b).forward(1, z_up=False)
    assert np.linalg.norm(pa[0, 2] - pb[0, 2]) > 1.0


def test_z_up_maps_forward_left_up():
    bvh = parse_bvh(TINY, 'tiny')
    y_up, _ = bvh.forward(0, z_up=False)
    z_up, _ = bvh.forward(0, z_up=True)
    # BVH (x, y, z) = (left, up, forward) -> REP 103 (forward, left, up).
    np.testing.assert_allclose(z_up[0], y_up[0][:, [2, 0, 1]])


def test_position_channels_replace_the_offset():
    text = TINY.replace('CHANNELS 3 Xrotation Yrotation Zrotation',
                        'CHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation')
    text = text.replace('1 90 3 0 0 0 0 0 0 0 0 0', '0 0 0 0 0 0 0 -7 0 0 0 0 0 0 0')
    text = text.replace('0 100 0 90 0 0 90 0 0 0 90 0', '0 0 0 0 0 0 0 -7 0 0 0 0 0 0 0')
    bvh = parse_bvh(text)
    pos, _ = bvh.forward(0, z_up=False)
    np.testing.assert_allclose(pos[0, bvh.index('Knee')], [0, -7, 0])


@pytest.mark.parametrize('bad, match', [
    ('JOINT Knee\n', 'outside the ROOT'),
    ('HIERARCHY\nROOT Hips\n{\n OFFSET 0 0\n}\nMOTION\nFrames: 0\nFrame Time: 0.1\n',
     'OFFSET needs 3'),
    (TINY.replace('Frames: 2', 'Frames: 3'), 'but 2 frames follow'),
    (TINY.replace('CHANNELS 3 Zrotation', 'CHANNELS 3 Wrotation'), 'unknown channel'),
])
def test_errors_name_the_problem(bad, match):
    with pytest.raises(BvhError, match=match):
        parse_bvh(bad, 'bad')


def test_real_clips_when_present():
    cmu = DATA / 'cmu' / 'bvh_cgspeed' / 'scaled_131_03.bvh'
    bandai = DATA / 'bandai_namco' / 'dataset-1_kick_normal_001.bvh'
    if not (cmu.is_file() and bandai.is_file()):
        pytest.skip(f'the mocap data folder {DATA} is absent')
    cases = ((cmu, 1.0, 'LeftHip', 'RightHip', 'LeftToe', 'LeftAnkle'),
             (bandai, 0.01, 'UpperLeg_L', 'UpperLeg_R', 'Toes_L', 'Foot_L'))
    for path, scale, left, right, toe, ankle in cases:
        bvh = load_bvh(path)
        pos, _ = bvh.forward(slice(0, None, 10), scale=scale)
        hips = pos[:, bvh.index(left)]
        assert 0.6 < np.median(hips[:, 2]) < 1.1  # metres above the floor, z up
        # Left is left: facing along the toes, the left hip lies to the left (REP 103: y = z x
        # forward).
        lateral = hips - pos[:, bvh.index(right)]
        forward = pos[:, bvh.index(toe)] - pos[:, bvh.index(ankle)]
        assert np.median(np.cross(forward, lateral)[:, 2]) > 0
