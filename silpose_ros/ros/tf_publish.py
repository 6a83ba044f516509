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
Putting :mod:`silpose_ros.core.tf_frames` transforms on ``/tf`` and ``/tf_static``.

``tf2_msgs`` is not on PyPI, and rclpy needs a message package's compiled type support to publish
it. A ROS install has it (``ros-jazzy-tf2-msgs``, part of ros-base); on a pip install
``python -m silpose_ros.tools.build_tf2_msgs`` builds it from the rosidl generators the ROS wheels
bring (about 2 s, needs gcc / g++). ``tf2_msgs`` is imported when a publisher is made; where it is
absent the node says so once in its log and goes on without TF.

QoS as tf2_ros' broadcasters: ``/tf`` reliable, keep last 100; ``/tf_static`` reliable, transient
local, keep last 1 (one message holding every static transform, as StaticTransformBroadcaster).
"""

from __future__ import annotations

from typing import Callable, Sequence

from geometry_msgs.msg import TransformStamped
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.time import Time
from silpose_ros.core.tf_frames import camera_transforms, FrameTransform, link_transforms


TF_QOS = QoSProfile(depth=100)
TF_STATIC_QOS = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
NO_TF2_MSGS = (
    'tf2_msgs is not installed (not on PyPI: python -m silpose_ros.tools.build_tf2_msgs builds it '
    'here; a ROS install has it), so {what} is not published on {topic}'
)


def tf_message_class():
    """Return ``tf2_msgs.msg.TFMessage``, or None where tf2_msgs is not installed."""
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError:
        return None
    return TFMessage


def transform_msg(t: FrameTransform, stamp) -> TransformStamped:
    msg = TransformStamped()
    msg.header.stamp, msg.header.frame_id, msg.child_frame_id = stamp, t.parent, t.child
    tr, q = msg.transform.translation, msg.transform.rotation
    tr.x, tr.y, tr.z = (float(v) for v in t.translation)
    q.x, q.y, q.z, q.w = (float(v) for v in t.rotation)
    return msg


class TfPublisher:
    """
    A publisher of TFMessage on ``/tf`` or ``/tf_static``; without tf2_msgs, one of nothing.

    ``available`` says which. ``what`` names the transforms in the one log line.
    """

    def __init__(self, node, static: bool, what: str, message_class=None):
        topic = '/tf_static' if static else '/tf'
        self._cls = message_class or tf_message_class()
        self.available = self._cls is not None
        self._pub = None
        if self.available:
            qos = TF_STATIC_QOS if static else TF_QOS
            self._pub = node.create_publisher(self._cls, topic, qos)
        else:
            node.get_logger().info(NO_TF2_MSGS.format(what=what, topic=topic))

    def publish(self, transforms: Sequence[FrameTransform], stamp) -> bool:
        """Publish one TFMessage of all the transforms, stamped ``stamp``; False: not published."""
        if self._pub is None:
            return False
        self._pub.publish(self._cls(transforms=[transform_msg(t, stamp) for t in transforms]))
        return True


def publish_camera_frames(node, cameras, world_frame: str, message_class=None) -> TfPublisher:
    """camera_sync: the rig's ``world_frame -> <camera>_optical_frame`` once, on /tf_static."""
    pub = TfPublisher(node, True, 'world -> <camera>_optical_frame', message_class)
    pub.publish(camera_transforms(cameras, world_frame), node.get_clock().now().to_msg())
    return pub


def link_tf_listener(node, model: Callable, world_frame: str, message_class=None):
    """
    Return an estimator result listener that publishes the avatar's links on /tf.

    ``model()`` gives the body in use (it changes after a fit); each transform carries the set's
    stamp. Where tf2_msgs is absent (logged once) the listener does nothing.
    """
    pub = TfPublisher(node, False, "the avatar's links", message_class)

    def on_result(stamp_ns: int, estimate, _seconds: float) -> None:
        if pub.available and getattr(estimate, 'pose', None) is not None:
            pub.publish(link_transforms(model(), estimate.pose, world_frame),
                        Time(nanoseconds=int(stamp_ns)).to_msg())

    return on_result
