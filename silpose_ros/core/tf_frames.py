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
The transforms that TF carries, computed without ROS.

A :class:`FrameTransform` is what one ``geometry_msgs/TransformStamped`` holds: the pose of
``child`` in ``parent`` (``translation`` in metres, ``rotation`` as a unit quaternion x, y, z, w),
so that ``p_parent = R(rotation) @ p_child + translation``, as tf2 reads it.

- :func:`camera_transforms`: ``world -> <camera>_optical_frame`` for every camera of a rig (static:
  what camera_sync puts on ``/tf_static``).
- :func:`link_transforms`: ``parent link -> child link`` for every joint of the avatar at a pose,
  from the avatar's own forward kinematics (what robot_state_publisher would put on ``/tf`` from
  the URDF and the JointState; the estimator's ``publish_tf``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np


@dataclass(frozen=True)
class FrameTransform:
    parent: str
    child: str
    translation: np.ndarray  # (3,) m, the child's origin in the parent frame
    rotation: np.ndarray  # (4,) x, y, z, w: the child's axes in the parent frame

    def matrix(self) -> np.ndarray:
        """Return the 4x4 homogeneous transform from child to parent coordinates."""
        out = np.eye(4)
        out[:3, :3] = quaternion_to_rotation(self.rotation)
        out[:3, 3] = self.translation
        return out


def rotation_to_quaternion(R: np.ndarray) -> np.ndarray:
    """Return the unit quaternion (x, y, z, w), w >= 0, of a 3x3 rotation matrix."""
    R = np.asarray(R, dtype=float)
    m00, m11, m22 = R[0, 0], R[1, 1], R[2, 2]
    trace = m00 + m11 + m22
    if trace > 0.0:
        s = 2.0 * np.sqrt(trace + 1.0)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s]
    elif m00 > m11 and m00 > m22:
        s = 2.0 * np.sqrt(1.0 + m00 - m11 - m22)
        q = [0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s, (R[2, 1] - R[1, 2]) / s]
    elif m11 > m22:
        s = 2.0 * np.sqrt(1.0 + m11 - m00 - m22)
        q = [(R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s, (R[0, 2] - R[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + m22 - m00 - m11)
        q = [(R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s, (R[1, 0] - R[0, 1]) / s]
    q = np.asarray(q, dtype=float)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0.0 else q


def quaternion_to_rotation(q: Sequence[float]) -> np.ndarray:
    """Return the 3x3 rotation matrix of a quaternion (x, y, z, w)."""
    x, y, z, w = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def _transform(parent: str, child: str, R: np.ndarray, p: np.ndarray) -> FrameTransform:
    return FrameTransform(parent, child, np.asarray(p, dtype=float).copy(),
                          rotation_to_quaternion(R))


def camera_transforms(cameras: Iterable, world_frame: str = 'world') -> list[FrameTransform]:
    """
    Return ``world_frame -> <camera>_optical_frame`` for each camera.

    A camera's ``R``/``t`` map world points into its optical frame (z forward, x right, y down),
    so the optical frame's pose in the world is ``R^T`` at the camera centre ``-R^T t``.
    """
    out = []
    for cam in cameras:
        R = np.asarray(cam.R, dtype=float)
        out.append(_transform(world_frame, cam.frame_id, R.T, -R.T @ np.asarray(cam.t, float)))
    return out


def link_transforms(model, pose: Sequence[float], world_frame: str | None = None
                    ) -> list[FrameTransform]:
    """
    Return ``parent -> child`` of every joint of ``model`` at ``pose``, from its kinematics.

    The links are the URDF's (``model.to_urdf()``); a ``world_frame`` other than the model's root
    link comes first as an identity transform ``world_frame -> root``, so that the avatar hangs
    below the frame its JointState names.
    """
    kin = model.forward(np.asarray(pose, dtype=float))
    rot, pos = kin.link_rotations, kin.link_positions
    out = []
    if world_frame and world_frame != model.world_frame:
        out.append(FrameTransform(world_frame, model.world_frame, np.zeros(3),
                                  np.array([0.0, 0.0, 0.0, 1.0])))
    for j in model.joints:
        Rp, pp = rot[j.parent][0], pos[j.parent][0]
        Rc, pc = rot[j.child][0], pos[j.child][0]
        out.append(_transform(j.parent, j.child, Rp.T @ Rc, Rp.T @ (pc - pp)))
    return out


def chain(transforms: Sequence[FrameTransform], root: str) -> dict[str, np.ndarray]:
    """Return every frame's 4x4 pose in ``root``, composing the transforms as tf2 does."""
    poses = {root: np.eye(4)}
    pending = list(transforms)
    while pending:
        left = [t for t in pending if t.parent not in poses]
        for t in pending:
            if t.parent in poses:
                poses[t.child] = poses[t.parent] @ t.matrix()
        if len(left) == len(pending):
            raise ValueError(f'frames not connected to {root}: {sorted(t.child for t in left)}')
        pending = left
    return poses
