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

"""Anatomical keypoints and bodies: one definition for truth and avatar; retargeting."""
import numpy as np
import pytest

from silpose_ros.core import anatomy
from silpose_ros.core.avatar import AvatarModel
from silpose_ros.core.cameras import default_rig
from silpose_ros.core.poses import sample_poses


@pytest.mark.parametrize('height', [None, 1.6, 1.95])
def test_truth_built_from_the_avatar_has_the_avatar_keypoints(height):
    model = AvatarModel.load(height=height)
    poses = sample_poses(model, default_rig(), 12, seed=4)
    posed = anatomy.pose_body(anatomy.avatar_body(model), anatomy.source_from_avatar(model, poses))
    truth = posed.keypoints()
    est = anatomy.avatar_keypoints(model, poses)
    assert np.abs(truth - est).max() < 1e-6
    # and a different pose is far from them, so the comparison can fail
    assert np.abs(anatomy.avatar_keypoints(model, poses[::-1]) - truth).max() > 0.1


def test_avatar_keypoints_are_anatomical_points_of_the_file():
    model = AvatarModel.load()
    q = model.default_pose
    kp = dict(zip(anatomy.KEYPOINTS, anatomy.avatar_keypoints(model, q)[0]))
    own = dict(zip(model.keypoint_names, model.keypoints_of(q)[0]))
    # pelvis centre, shoulders, elbows, knees and ankles are where the avatar's own keypoints are
    # ...
    for a, b in (('pelvis', 'hip'), ('left_shoulder', 'left_shoulder'),
                 ('right_elbow', 'right_elbow'),
                 ('left_knee', 'left_knee'), ('right_ankle', 'right_foot')):
        np.testing.assert_allclose(kp[a], own[b], atol=1e-12)
    # ... the wrist is not the hand keypoint (which lies in the palm): 0.255 m from the elbow, not
    # 0.33
    assert np.linalg.norm(kp['left_wrist'] - kp['left_elbow']) == pytest.approx(0.255)
    assert np.linalg.norm(own['left_hand'] - kp['left_wrist']) == pytest.approx(0.075)
    # the pelvis centre is the midpoint of the hip joints
    kin = model.forward(q[None])
    mid = 0.5 * (kin.link_positions['left_thigh'][0] + kin.link_positions['right_thigh'][0])
    np.testing.assert_allclose(kp['pelvis'], mid)


def test_avatar_segments():
    seg = anatomy.avatar_segments(AvatarModel.load())
    assert seg['thigh'] == pytest.approx(0.43) and seg['shin'] == pytest.approx(0.43)
    assert seg['upper_arm'] == pytest.approx(0.325) and seg['forearm'] == pytest.approx(0.255)
    assert seg['shoulder_width'] == pytest.approx(0.35) and seg['hip_width'] == pytest.approx(0.18)
    assert seg['trunk'] == pytest.approx(0.505)


def test_make_body_hits_its_stature_and_factors():
    base = anatomy.make_body('a', 1.80)
    long_legs = anatomy.make_body('b', 1.80, {'leg': 1.15, 'upper_arm': 0.9})
    assert base.stature == pytest.approx(1.80) and long_legs.stature == pytest.approx(1.80)
    rel = long_legs.segments()['thigh'] / long_legs.segments()['trunk']
    assert rel == pytest.approx(1.15 * base.segments()['thigh'] / base.segments()['trunk'])
    ua = long_legs.segments()['upper_arm'] / base.segments()['upper_arm']
    assert ua == pytest.approx(0.9 * long_legs.scale / base.scale)
    with pytest.raises(anatomy.AnatomyError, match='unknown body factors'):
        anatomy.make_body('c', 1.7, {'legs': 1.1})


def test_retarget_keeps_bone_directions_and_body_lengths():
    model = AvatarModel.load()
    poses = sample_poses(model, default_rig(), 6, seed=1)
    src = anatomy.source_from_avatar(model, poses)
    body = anatomy.make_body('t', 1.9, {'leg': 1.1, 'forearm': 0.9})
    posed = anatomy.retarget(body, src)
    p = posed.points
    thigh = np.linalg.norm(p['left_knee'] - p['left_hip'], axis=-1)
    np.testing.assert_allclose(thigh, body.length('thigh'))
    fore = np.linalg.norm(p['right_wrist'] - p['right_elbow'], axis=-1)
    np.testing.assert_allclose(fore, body.length('forearm'))
    d_src = src['left_ankle'] - src['left_knee']
    d_body = p['left_ankle'] - p['left_knee']
    cos = np.sum(d_src * d_body, axis=-1) / np.linalg.norm(d_src,
                                                           axis=-1) / np.linalg.norm(d_body,
                                                                                     axis=-1)
    np.testing.assert_allclose(cos, 1.0)
    # feet on the floor: the lowest ankle over the frames stands at the body's own ankle height
    low = np.minimum(p['left_ankle'][:, 2], p['right_ankle'][:, 2])
    assert low.min() == pytest.approx(body.length('ankle_height'))
    # the pelvis travel is centred in the room
    np.testing.assert_allclose(p['pelvis'][:, :2].mean(axis=0), 0.0, atol=1e-9)


def test_pose_fitted_to_keypoints_finds_the_pose_and_is_never_further_off():
    model = AvatarModel.load()
    rng = np.random.default_rng(5)
    for q in sample_poses(model, default_rig(), 4, seed=5):
        kp = anatomy.avatar_keypoints(model, q[None])[0]
        start = model.clip(q + rng.normal(0.0, 0.15, model.dof))
        fitted = anatomy.fit_pose_to_keypoints(model, start, kp)
        assert np.all(fitted >= model.lower) and np.all(fitted <= model.upper)
        off = np.linalg.norm(anatomy.avatar_keypoints(model, fitted[None])[0] - kp, axis=-1)
        assert off.max() < 1e-3  # m
    # keypoints no pose reaches (a wrist 1 m from its elbow): as near as the limits allow, and
    # never further off than the start
    kp = anatomy.avatar_keypoints(model, start[None])[0].copy()
    kp[anatomy.KEYPOINTS.index('left_wrist')] += [0.0, 1.0, 0.0]
    fitted = anatomy.fit_pose_to_keypoints(model, start, kp)

    def off(pose):
        return np.linalg.norm(anatomy.avatar_keypoints(model, pose[None])[0] - kp)

    assert off(fitted) < off(start) and np.all(fitted <= model.upper)
