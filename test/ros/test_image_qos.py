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

"""image_qos auto, live: reliable subscriptions to reliable publishers, else best effort."""

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

# imported after importorskip, so the module skips without ROS: hence E402 (and I100 here)
from rclpy.node import Node  # noqa: E402, I100
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import qos_profile_sensor_data, QoSProfile, ReliabilityPolicy  # noqa: E402
from ros_helpers import wait_for  # noqa: E402
from sensor_msgs.msg import Image  # noqa: E402

DOMAIN_ID = '93'  # the conftest 'ros' fixture's graph
CAMS = ['cam_front_left', 'cam_back_left']


def _image(k: int) -> Image:
    msg = Image(height=480, width=640, encoding='bgr8', step=640 * 3,
                data=np.full((480, 640, 3), 90, np.uint8).tobytes())
    msg.header.stamp.sec, msg.header.stamp.nanosec = 100 + k, 0
    return msg


def test_auto_follows_what_the_publishers_offer(ros):
    from silpose_ros.ros.camera_sync_node import CameraSyncNode

    ctx, exe = ros
    node = CameraSyncNode(context=ctx, namespace='qos_auto', parameter_overrides=[
        Parameter('cameras', value=CAMS), Parameter('image_qos', value='auto')])
    drivers = Node('qos_test_drivers', context=ctx, namespace='qos_auto')
    exe.add_node(node)
    exe.add_node(drivers)
    try:
        # before any publisher: best effort, which reaches every publisher
        assert node._images.reliability == ['best_effort', 'best_effort']
        reliable = drivers.create_publisher(
            Image, f'{CAMS[0]}/image_raw', QoSProfile(depth=10,
                                                      reliability=ReliabilityPolicy.RELIABLE))
        drivers.create_publisher(Image, f'{CAMS[1]}/image_raw', qos_profile_sensor_data)
        assert wait_for(lambda: node._images.reliability == ['reliable', 'best_effort'],
                        timeout=20.0), node._images.reliability
        assert node._subs[0].qos_profile.reliability == ReliabilityPolicy.RELIABLE
        assert node._intake.reliability == ['reliable', 'best_effort']
        # the new reliable subscription really receives
        received = node._health.received_counts()[0]
        k = 0

        def more():
            nonlocal k
            k += 1
            reliable.publish(_image(k))
            return node._health.received_counts()[0] > received + 2

        assert wait_for(more, timeout=20.0, period=0.1)
        # a best-effort publisher joins that topic: back to best effort, the only way to hear it
        drivers.create_publisher(Image, f'{CAMS[0]}/image_raw', qos_profile_sensor_data)
        assert wait_for(lambda: node._images.reliability[0] == 'best_effort', timeout=20.0)
    finally:
        exe.remove_node(drivers)
        exe.remove_node(node)
        drivers.destroy_node()
        node.destroy_node()


def test_fixed_modes_do_not_adapt(ros):
    from silpose_ros.ros.camera_sync_node import CameraSyncNode

    ctx, _ = ros
    for mode, want in (('reliable', ReliabilityPolicy.RELIABLE),
                       ('best_effort', ReliabilityPolicy.BEST_EFFORT)):
        node = CameraSyncNode(context=ctx, namespace=f'qos_{mode}', parameter_overrides=[
            Parameter('cameras', value=CAMS), Parameter('image_qos', value=mode)])
        try:
            assert [s.qos_profile.reliability for s in node._subs] == [want, want]
            assert node._images.timer is None
        finally:
            node.destroy_node()
