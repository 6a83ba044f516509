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

"""The estimator graph tests' side: silhouette publishers, output subscribers, stamps."""

import threading

import pytest


rclpy = pytest.importorskip('rclpy')

# imported after importorskip, so the module skips without ROS: hence E402 (and I100 here)
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402, I100
from rcl_interfaces.msg import Log  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from ros_helpers import wait_for  # noqa: E402
from sensor_msgs.msg import Image, JointState  # noqa: E402
from silpose_ros.ros import messages  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402


RES = (160, 120)


class Harness:
    """The test's side of the graph, in namespace ``ns`` ('' = root)."""

    def __init__(self, ctx, exe, names, ns='', name='estimator_test_harness'):
        self.node = Node(name, context=ctx, namespace=ns or None)
        self.names = names
        self.prefix = f'{ns}/' if ns else ''
        self.lock = threading.Lock()
        self.joints, self.residuals, self.markers, self.images, self.diags, self.logs = (
            {},
            [],
            [],
            [],
            [],
            [],
        )
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.pubs = [
            self.node.create_publisher(Image, f'silhouettes/{n}', reliable) for n in names
        ]
        self.node.create_subscription(JointState, 'joint_states', self._on_joints, reliable)
        self.node.create_subscription(
            Float64, f'{self._est()}/residual', lambda m: self._add(self.residuals, m), reliable
        )
        self.node.create_subscription(
            MarkerArray, f'{self._est()}/keypoints', lambda m: self._add(self.markers, m), reliable
        )
        self.node.create_subscription(
            Image, f'{self._est()}/residual_image', lambda m: self._add(self.images, m), reliable
        )
        self.node.create_subscription(
            DiagnosticArray, '/diagnostics', lambda m: self._add(self.diags, m), 50
        )
        self.node.create_subscription(
            Log, '/rosout', lambda m: self._add(self.logs, m), QoSProfile(depth=1000)
        )
        exe.add_node(self.node)

    def _est(self):
        return f'/{self.prefix}estimator'.replace('//', '/')

    def _add(self, lst, m):
        with self.lock:
            lst.append(m)

    def _on_joints(self, m):
        with self.lock:
            self.joints[(m.header.stamp.sec, m.header.stamp.nanosec)] = m

    def publish(self, masks, stamp, cameras=None, override=None):
        sec, nsec = stamp
        for i, (pub, mask) in enumerate(zip(self.pubs, masks)):
            if cameras is not None and i not in cameras:
                continue
            msg = messages.mask_to_image_msg(mask)
            if override and i in override:
                msg = override[i]
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nsec
            msg.header.frame_id = f'{self.names[i]}_optical_frame'
            pub.publish(msg)

    def joint_state(self, stamp):
        with self.lock:
            return self.joints.get(stamp)

    def statuses(self, name_part):
        with self.lock:
            return [s for d in self.diags for s in d.status if name_part in s.name]

    def log_matching(self, *words, level=None):
        with self.lock:
            return [
                m
                for m in self.logs
                if all(w in m.msg for w in words) and (level is None or m.level == level)
            ]


_stamp_counter = [1000]


def next_stamp():
    _stamp_counter[0] += 1
    return (_stamp_counter[0], 250_000_000)


def estimate(h, masks, timeout=30.0):
    stamp = next_stamp()
    h.publish(masks, stamp)
    assert wait_for(lambda: h.joint_state(stamp) is not None, timeout=timeout), (
        f'no joint_states for {stamp}'
    )
    return stamp, h.joint_state(stamp)
