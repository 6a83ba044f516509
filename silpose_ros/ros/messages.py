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

"""rclpy messages built from the core's arrays: one home per message type the nodes publish."""

from __future__ import annotations

from geometry_msgs.msg import Point
import numpy as np
from sensor_msgs.msg import Image, JointState
from silpose_ros.core.images import encode_image, encode_mask, fill_image_msg
from silpose_ros.core.markers import keypoint_marker_specs
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray


def array_to_image_msg(image: np.ndarray, encoding: str, header=None):
    msg = Image()
    if header is not None:
        msg.header = header
    return fill_image_msg(msg, encode_image(image, encoding))


def mask_to_image_msg(mask: np.ndarray, header=None):
    """
    Return a mask -> sensor_msgs/Image mono8 0/255, step = width, with the given header.

    None (a camera missing from its set) gives a 0x0 image: "no view", unlike an all-zero mask.
    """
    msg = Image()
    if header is not None:
        msg.header = header
    return fill_image_msg(msg, encode_mask(np.zeros((0, 0), bool) if mask is None else mask))


def joint_state_msg(names, positions, stamp, frame_id: str) -> JointState:
    """
    Positions in m / rad, velocity and effort empty.

    (REP: JointState of the avatar's URDF joints).
    """
    js = JointState()
    js.header.stamp = stamp
    js.header.frame_id = frame_id
    js.name = list(names)
    js.position = [float(v) for v in positions]
    return js


def keypoint_markers_msg(names, keypoints, stamp, frame_id: str) -> MarkerArray:
    """Return the keypoints and skeleton of one pose as core.markers lays them out."""
    arr = MarkerArray()
    for spec in keypoint_marker_specs(names, keypoints):
        m = Marker(
            ns=spec.ns, id=spec.id, type=getattr(Marker, spec.type.upper()), action=Marker.ADD
        )
        m.header.stamp = stamp
        m.header.frame_id = frame_id
        m.pose.position = Point(x=spec.position[0], y=spec.position[1], z=spec.position[2])
        m.pose.orientation.w = 1.0
        m.scale.x, m.scale.y, m.scale.z = spec.scale
        m.color = ColorRGBA(r=spec.color[0], g=spec.color[1], b=spec.color[2], a=spec.color[3])
        m.points = [Point(x=x, y=y, z=z) for x, y, z in spec.points]
        arr.markers.append(m)
    return arr
