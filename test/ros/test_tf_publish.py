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
TF from the nodes: the rig's optical frames on /tf_static, the avatar's links on /tf.

``tf2_msgs`` is not on PyPI: where it is absent (the pip install) the nodes say so once and run on;
where a ROS install provides it, the live tests below read the transforms back over DDS. The
message building runs everywhere against a stand-in TFMessage class.
"""

import os
import threading
import types

import numpy as np
import pytest


rclpy = pytest.importorskip('rclpy')

# imported after importorskip, so the module skips without ROS: hence E402 (and I100 here)
from rclpy.node import Node  # noqa: E402, I100
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile  # noqa: E402
from ros_helpers import wait_for  # noqa: E402
from silpose_ros.core.cameras import default_rig  # noqa: E402
from silpose_ros.core.tf_frames import camera_transforms, link_transforms  # noqa: E402
from silpose_ros.ros import tf_publish  # noqa: E402


DOMAIN_ID = '88'  # the conftest 'ros' fixture's graph
HAVE_TF2_MSGS = tf_publish.tf_message_class() is not None
JAZZY_TF_HASH = 'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087'


def test_tf2_msgs_is_there_where_expected():
    # test_tf2_msgs_build.py runs this module with a tf2_msgs built from the rosidl generators
    assert HAVE_TF2_MSGS or not os.environ.get('SILPOSE_EXPECT_TF2_MSGS')


class FakeNode:
    """What TfPublisher needs of a node, recording what it is given."""

    def __init__(self):
        self.published, self.logged, self.created = [], [], []
        self._clock = types.SimpleNamespace(
            now=lambda: types.SimpleNamespace(to_msg=lambda: 'now'))

    def create_publisher(self, cls, topic, qos):
        self.created.append((cls, topic, qos))
        return types.SimpleNamespace(publish=self.published.append)

    def get_logger(self):
        return types.SimpleNamespace(info=self.logged.append)

    def get_clock(self):
        return self._clock


def stand_in(transforms):
    return types.SimpleNamespace(transforms=transforms)


def test_static_camera_frames_message():
    rig = default_rig()
    node = FakeNode()
    pub = tf_publish.publish_camera_frames(node, rig.cameras, 'world', message_class=stand_in)
    assert pub.available and node.logged == []
    ((cls, topic, qos),) = node.created
    assert topic == '/tf_static' and qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert qos.depth == 1
    (msg,) = node.published
    expected = camera_transforms(rig.cameras, 'world')
    assert [m.child_frame_id for m in msg.transforms] == [t.child for t in expected]
    for m, t in zip(msg.transforms, expected):
        assert m.header.frame_id == 'world' and m.header.stamp == 'now'
        tr, q = m.transform.translation, m.transform.rotation
        assert np.allclose([tr.x, tr.y, tr.z], t.translation)
        assert np.allclose([q.x, q.y, q.z, q.w], t.rotation)


def test_link_listener_publishes_the_links_with_the_set_stamp(model):
    node = FakeNode()
    listener = tf_publish.link_tf_listener(node, lambda: model, 'world', message_class=stand_in)
    ((_, topic, qos),) = node.created
    assert topic == '/tf' and qos.durability == DurabilityPolicy.VOLATILE and qos.depth == 100
    pose = np.array([j.default for j in model.joints])
    listener(5_000_000_123, None, 0.0)  # no person: nothing
    assert node.published == []
    listener(5_000_000_123, types.SimpleNamespace(pose=pose), 0.1)
    (msg,) = node.published
    expected = link_transforms(model, pose, 'world')
    assert [(m.header.frame_id, m.child_frame_id) for m in msg.transforms] == [
        (t.parent, t.child) for t in expected
    ]
    stamp = msg.transforms[0].header.stamp
    assert (stamp.sec, stamp.nanosec) == (5, 123)


def test_without_tf2_msgs_it_says_so_once_and_publishes_nothing(monkeypatch):
    monkeypatch.setattr(tf_publish, 'tf_message_class', lambda: None)
    node = FakeNode()
    pub = tf_publish.publish_camera_frames(node, default_rig().cameras, 'world')
    assert not pub.available and node.created == [] and node.published == []
    assert len(node.logged) == 1 and 'tf2_msgs is not installed' in node.logged[0]
    assert '/tf_static' in node.logged[0]
    listener = tf_publish.link_tf_listener(node, lambda: None, 'world')
    listener(1, types.SimpleNamespace(pose=[0.0]), 0.0)  # does nothing, raises nothing
    assert len(node.logged) == 2 and '/tf' in node.logged[1]


def _probe(ctx, exe):
    lock, tfs = threading.Lock(), []
    probe = Node('tf_probe', context=ctx)

    def add(lst, m):
        with lock:
            lst.append(m)

    if HAVE_TF2_MSGS:
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        probe.create_subscription(
            tf_publish.tf_message_class(), '/tf_static', lambda m: add(tfs, m), latched)
    exe.add_node(probe)
    return probe, tfs


def test_camera_sync_static_frames_live(ros):
    from silpose_ros.ros.camera_sync_node import CameraSyncNode

    ctx, exe = ros
    node = CameraSyncNode(context=ctx, namespace='tf_test',
                          parameter_overrides=[Parameter('world_frame', value='studio')])
    exe.add_node(node)
    probe, tfs = _probe(ctx, exe)  # joins late: /tf_static is transient local
    try:
        assert node._tf is not None and node._tf.available == HAVE_TF2_MSGS
        if not HAVE_TF2_MSGS:  # said once in the log (see the test above); the node runs on
            assert node.count_publishers('/tf_static') == 0 and node.counters() is not None
            return
        assert wait_for(lambda: tfs, timeout=10.0)
        (info,) = probe.get_publishers_info_by_topic('/tf_static')
        assert str(info.topic_type_hash) == JAZZY_TF_HASH  # what ROS's own tf2_msgs advertises
        got = {t.child_frame_id: t for t in tfs[0].transforms}
        for t in camera_transforms(node._cameras, 'studio'):
            m = got[t.child]
            assert m.header.frame_id == 'studio'
            tr = m.transform.translation
            assert np.allclose([tr.x, tr.y, tr.z], t.translation)
    finally:
        exe.remove_node(probe)
        exe.remove_node(node)
        probe.destroy_node()
        node.destroy_node()


def test_estimator_publish_tf_without_tf2_msgs_runs_on(ros):
    from silpose_ros.ros.estimator_node import EstimatorNode

    ctx, exe = ros
    node = EstimatorNode(context=ctx, namespace='tf_test',
                         parameter_overrides=[Parameter('publish_tf', value=True)])
    try:
        assert len(node._listeners) == 1
        node._listeners[0](1, None, 0.0)
        if not HAVE_TF2_MSGS:
            assert node.count_publishers('/tf') == 0
        else:
            assert wait_for(lambda: node.count_publishers('/tf') >= 1, timeout=10.0)
    finally:
        node.destroy_node()
