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
The avatar model.

22 DOF, limits, kinematics, keypoints, body size and the URDF made from the same file.
"""

import xml.etree.ElementTree as ET

import numpy as np
import pytest
from silpose_ros.core.avatar import AvatarError, AvatarModel, KEYPOINT_NAMES
from silpose_ros.core.poses import on_floor
import yaml


def test_22_dof_with_root_on_the_floor_and_heading(model):
    assert model.dof == 22
    assert model.joint_names[:4] == ['root_x', 'root_y', 'root_z', 'root_yaw']
    i = model.index
    assert (
        model.lower[i('root_x')] <= -4 + 1e-9 and model.upper[i('root_x')] >= 4 - 1e-9
    )  # 8 m room
    assert (
        model.lower[i('root_y')] <= -2 + 1e-9 and model.upper[i('root_y')] >= 2 - 1e-9
    )  # 4 m room
    assert model.upper[i('root_yaw')] - model.lower[i('root_yaw')] > 6.28
    assert np.all(model.lower < model.upper)
    assert np.all((model.default_pose >= model.lower) & (model.default_pose <= model.upper))


def test_default_pose_is_a_standing_person_of_the_nominal_height(model):
    q = on_floor(model, model.default_pose)
    kin = model.forward(q)
    top = (kin.centers[0, :, :, 2] + model.radii).max()
    bottom = (kin.centers[0, :, :, 2] - model.radii).min()
    assert bottom == pytest.approx(0.0, abs=1e-9)
    assert top == pytest.approx(1.75, abs=0.04)
    kp = dict(zip(KEYPOINT_NAMES, kin.keypoints[0]))
    assert (
        kp['head'][2]
        > kp['left_shoulder'][2]
        > kp['hip'][2]
        > kp['left_knee'][2]
        > kp['left_foot'][2]
    )
    assert (
        kp['left_shoulder'][1] > 0 > kp['right_shoulder'][1]
    )  # REP 103: y is the person's left at yaw 0


def test_joint_directions_are_anatomical(model):
    def kp(**v):
        return dict(zip(KEYPOINT_NAMES, model.forward(model.pose(**v)).keypoints[0]))

    base = kp()
    assert (
        kp(left_shoulder_pitch=1.5)['left_hand'][0] > base['left_hand'][0] + 0.4
    )  # flexion: arm forward
    assert (
        kp(left_shoulder_roll=1.5)['left_hand'][1] > base['left_hand'][1] + 0.4
    )  # abduction: outwards
    assert kp(right_shoulder_roll=1.5)['right_hand'][1] < base['right_hand'][1] - 0.4
    assert kp(left_elbow=1.5)['left_hand'][0] > base['left_hand'][0] + 0.2  # elbow flexes forward
    assert kp(left_hip_pitch=1.2)['left_knee'][0] > base['left_knee'][0] + 0.3
    assert kp(left_knee=1.2)['left_foot'][0] < base['left_foot'][0] - 0.2  # knee bends backwards
    assert kp(spine_pitch=0.8)['head'][0] > base['head'][0] + 0.3
    turned = kp(root_yaw=np.pi / 2)
    np.testing.assert_allclose(
        turned['left_shoulder'][:2],
        [-base['left_shoulder'][1], base['left_shoulder'][0]],
        atol=1e-9,
    )


def test_batched_kinematics_equals_one_by_one(model):
    rng = np.random.default_rng(1)
    poses = rng.uniform(model.lower, model.upper, (7, model.dof))
    batch = model.forward(poses)
    for k, q in enumerate(poses):
        one = model.forward(q)
        np.testing.assert_allclose(batch.centers[k], one.centers[0], atol=1e-12)
        np.testing.assert_allclose(batch.keypoints[k], one.keypoints[0], atol=1e-12)


def test_body_height_scales_the_body(model):
    small = AvatarModel.load(height=1.5)
    a = on_floor(model, model.default_pose)
    b = on_floor(small, small.default_pose)
    ka, kb = model.keypoints_of(a)[0], small.keypoints_of(b)[0]
    np.testing.assert_allclose(kb[:, 2], ka[:, 2] * 1.5 / 1.75, atol=1e-9)
    assert (
        small.lower[small.index('root_x')] == model.lower[model.index('root_x')]
    )  # the room does not shrink
    with pytest.raises(AvatarError, match='height'):
        AvatarModel.load(height=5.0)


def test_positional_residual_is_mean_keypoint_distance_in_cm(model):
    q = model.default_pose
    moved = model.pose(root_x=0.1)
    assert model.positional_residual_cm(moved, q)[0] == pytest.approx(10.0)
    assert model.positional_residual_cm(q, q)[0] == 0.0


def test_urdf_has_the_jointstate_names_and_limits(model):
    root = ET.fromstring(model.to_urdf())
    joints = root.findall('joint')
    assert [j.get('name') for j in joints] == model.joint_names
    for j, lo, hi in zip(joints, model.lower, model.upper):
        lim = j.find('limit')
        assert float(lim.get('lower')) == pytest.approx(lo, abs=1e-5)
        assert float(lim.get('upper')) == pytest.approx(hi, abs=1e-5)
    assert {lk.get('name') for lk in root.findall('link')} >= {'world', 'pelvis', 'head'}
    # no floating joint: robot_state_publisher skips those
    assert {j.get('type') for j in joints} <= {'prismatic', 'revolute'}


def test_committed_urdf_is_up_to_date(model):
    from pathlib import Path

    urdf = Path(__file__).resolve().parents[2] / 'urdf' / 'silpose_avatar.urdf'
    assert urdf.read_text() == model.to_urdf(), (
        'regenerate with: silpose urdf -o urdf/silpose_avatar.urdf'
    )


def test_turned_round_puts_every_part_where_it_was(model):
    """
    A pose within the limits both ways (no bent elbows or knees, which cannot bend backwards).

    Turned round, the person faces the other way, its right side is where the left side was, and
    each keypoint stays put (up to the head's and the feet's small front-back asymmetry).
    """
    rng = np.random.default_rng(5)
    names = KEYPOINT_NAMES
    swap = [
        names.index(
            n.replace('left_', 'right_') if n.startswith('left_') else n.replace('right_', 'left_')
        )
        for n in names
    ]
    for _ in range(20):
        q = model.pose(
            root_x=rng.uniform(-2, 2),
            root_y=rng.uniform(-1, 1),
            root_yaw=rng.uniform(-3, 3),
            **{
                n: rng.uniform(-0.3, 0.3)
                for n in model.joint_names[4:]
                if 'elbow' not in n and 'knee' not in n
            },
            left_elbow=0.0,
            right_elbow=0.0,
            left_knee=0.0,
            right_knee=0.0,
        )
        q = model.clip(q)
        g = model.turned_round(q)
        dyaw = (g[model.index('root_yaw')] - q[model.index('root_yaw')]) % (2 * np.pi)
        assert dyaw == pytest.approx(np.pi, abs=1e-9)
        np.testing.assert_array_equal(g[:3], q[:3])
        np.testing.assert_allclose(
            model.keypoints_of(g)[0][swap], model.keypoints_of(q)[0], atol=0.025
        )
        np.testing.assert_allclose(model.turned_round(g), q, atol=1e-12)  # twice: the same pose
    # batched, and joints that cannot follow are clipped to their limits
    bent = model.pose(left_knee=1.0, right_elbow=1.2)
    out = model.turned_round(np.stack([bent, bent]))
    assert out.shape == (2, model.dof)
    assert out[0, model.index('right_knee')] == 0.0 and out[0, model.index('left_elbow')] == 0.0


def test_turned_round_needs_mirror_joints(tmp_path):
    from importlib import resources

    spec = yaml.safe_load((resources.files('silpose_ros') / 'data' / 'avatar.yaml').read_text())
    j = next(j for j in spec['joints'] if j['name'] == 'right_shoulder_pitch')
    j['origin'] = [0.0, -0.2, 0.455]  # no longer the left shoulder's mirror image
    path = tmp_path / 'lopsided.yaml'
    path.write_text(yaml.safe_dump(spec))
    with pytest.raises(AvatarError, match="'left_shoulder_pitch' has no mirror image"):
        AvatarModel.load(path).turned_round(AvatarModel.load(path).default_pose)


@pytest.mark.parametrize(
    'edit,match',
    [
        (lambda s: s['joints'][4].update(parent='nowhere'), "parent link 'nowhere'"),
        (lambda s: s['joints'][5].update(limits=[1, 0]), 'lower < upper'),
        (lambda s: s['joints'][5].update(type='spherical'), 'type must be'),
        (lambda s: s['parts'][0].update(a=[0, 0, 0]), r'parts\[0\]: a'),
        (lambda s: s['keypoints'].pop(0), 'keypoints missing: head'),
        (lambda s: s.pop('joints'), "missing field 'joints'"),
    ],
)
def test_bad_model_file_names_the_field(tmp_path, edit, match):
    from importlib import resources

    spec = yaml.safe_load((resources.files('silpose_ros') / 'data' / 'avatar.yaml').read_text())
    edit(spec)
    path = tmp_path / 'avatar.yaml'
    path.write_text(yaml.safe_dump(spec))
    with pytest.raises(AvatarError, match=match) as exc:
        AvatarModel.load(path)
    assert str(path) in str(exc.value)
