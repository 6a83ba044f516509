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
The TF transforms without ROS: the cameras' optical frames and the avatar's links.

The link transforms are checked against what robot_state_publisher computes from the URDF the
estimator publishes (``origin * motion(axis, q)`` per joint), and, chained, against the avatar's
forward kinematics.
"""

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from silpose_ros.core.tf_frames import (
    camera_transforms,
    chain,
    FrameTransform,
    link_transforms,
    quaternion_to_rotation,
    rotation_to_quaternion,
)


def _axis_angle(axis, angle) -> np.ndarray:
    x, y, z = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


@pytest.mark.parametrize('seed', range(5))
def test_quaternion_round_trip(seed):
    rng = np.random.default_rng(seed)
    rotations = [_axis_angle(rng.normal(size=3), a) for a in (0.0, 0.3, 2.0, math.pi)]
    rotations += [np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]), np.diag([-1.0, -1, 1])]
    for R in rotations:
        q = rotation_to_quaternion(R)
        assert abs(np.linalg.norm(q) - 1.0) < 1e-12 and q[3] >= 0.0
        assert np.allclose(quaternion_to_rotation(q), R, atol=1e-12)


def test_known_quaternion():
    # 90 degrees about z: (0, 0, sin 45, cos 45), as tf2 writes it
    q = rotation_to_quaternion(_axis_angle([0, 0, 1], math.pi / 2))
    assert np.allclose(q, [0, 0, math.sqrt(0.5), math.sqrt(0.5)])


def test_camera_optical_frames_in_the_world(rig):
    transforms = camera_transforms(rig.cameras, 'world')
    assert [t.child for t in transforms] == [f'{c.name}_optical_frame' for c in rig.cameras]
    assert all(t.parent == 'world' for t in transforms)
    rng = np.random.default_rng(1)
    world = rng.uniform(-2, 2, (20, 3))
    for cam, t in zip(rig.cameras, transforms):
        assert np.allclose(t.translation, cam.position)
        M = t.matrix()
        optical = cam.world_to_camera(world)
        # p_world = R p_optical + t: tf2's reading of world -> <cam>_optical_frame
        back = optical @ M[:3, :3].T + M[:3, 3]
        assert np.allclose(back, world, atol=1e-9)
        # the optical axis (z) looks at the points the camera sees in front of it
        _, depth = cam.project(np.array([cam.position + M[:3, 2]]))
        assert depth[0] > 0


def _urdf_joint_matrix(joint: ET.Element, q: float) -> np.ndarray:
    """Return what robot_state_publisher computes for a joint: origin(xyz, rpy) * motion(q)."""
    origin = joint.find('origin')
    xyz = [float(v) for v in origin.get('xyz').split()]
    roll, pitch, yaw = [float(v) for v in origin.get('rpy', '0 0 0').split()]
    axis = np.array([float(v) for v in joint.find('axis').get('xyz').split()])
    T = np.eye(4)
    T[:3, :3] = (_axis_angle([0, 0, 1], yaw) @ _axis_angle([0, 1, 0], pitch)
                 @ _axis_angle([1, 0, 0], roll))
    T[:3, 3] = xyz
    motion = np.eye(4)
    if joint.get('type') in ('revolute', 'continuous'):
        motion[:3, :3] = _axis_angle(axis, q)
    elif joint.get('type') == 'prismatic':
        motion[:3, 3] = axis / np.linalg.norm(axis) * q
    return T @ motion


def _some_pose(model, seed):
    rng = np.random.default_rng(seed)
    lo = np.array([j.lower for j in model.joints])
    hi = np.array([j.upper for j in model.joints])
    return lo + rng.uniform(0.1, 0.9, lo.shape) * (hi - lo)


@pytest.mark.parametrize('seed', range(3))
def test_link_transforms_are_what_robot_state_publisher_computes(model, seed):
    pose = _some_pose(model, seed)
    transforms = link_transforms(model, pose)
    joints = {j.get('name'): j for j in ET.fromstring(model.to_urdf()).findall('joint')}
    assert len(transforms) == len(model.joints) == len(joints)
    for i, (j, t) in enumerate(zip(model.joints, transforms)):
        urdf = joints[j.name]
        assert (t.parent, t.child) == (urdf.find('parent').get('link'),
                                       urdf.find('child').get('link'))
        assert np.allclose(t.matrix(), _urdf_joint_matrix(urdf, pose[i]), atol=1e-9), j.name


def test_chained_links_give_the_forward_kinematics(model):
    pose = _some_pose(model, 7)
    kin = model.forward(pose)
    poses = chain(link_transforms(model, pose, 'map'), 'map')
    assert model.world_frame in poses
    for link, p in kin.link_positions.items():
        assert np.allclose(poses[link][:3, 3], p[0], atol=1e-9), link
        assert np.allclose(poses[link][:3, :3], kin.link_rotations[link][0], atol=1e-9), link
    for k, kp in enumerate(model.keypoints):
        M = poses[kp.link]
        assert np.allclose(M[:3, :3] @ kp.point + M[:3, 3], kin.keypoints[0, k], atol=1e-9)


def test_the_model_root_needs_no_extra_frame(model):
    transforms = link_transforms(model, _some_pose(model, 0), model.world_frame)
    assert transforms[0].parent == model.world_frame and len(transforms) == len(model.joints)


def test_chain_refuses_frames_not_connected():
    lone = FrameTransform('elsewhere', 'x', np.zeros(3), np.array([0.0, 0, 0, 1]))
    with pytest.raises(ValueError, match='not connected'):
        chain([lone], 'world')
