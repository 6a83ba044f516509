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

"""ros.common.spin: past rclpy's race with a subscription destroyed while the executor waits."""

import time

import pytest

rclpy = pytest.importorskip('rclpy')
# imported after importorskip, so the module skips without ROS: hence E402 (and I100 here)
from rclpy.exceptions import InvalidHandle  # noqa: E402, I100
from ros_helpers import environment, graph_env  # noqa: E402
from silpose_ros.ros.common import spin, spin_once  # noqa: E402
from std_msgs.msg import String  # noqa: E402

DOMAIN_ID = '99'


class _Context:

    def __init__(self):
        self.up = True

    def ok(self):
        return self.up


class _Executor:
    """Raises what it is given from a frame of the given name, then shuts its context down."""

    def __init__(self, raises: list, frame: str):
        self.context, self.raises, self.frame, self.calls = _Context(), list(raises), frame, 0

    def spin_once(self, timeout_sec=None):
        self.calls += 1

        def walk():
            if self.raises:
                raise self.raises.pop(0)
            self.context.up = False

        walk.__code__ = walk.__code__.replace(co_name=self.frame)
        walk()


def test_spin_carries_on_past_the_executors_race_and_counts_it():
    exe = _Executor([InvalidHandle('destruction was requested')] * 2, '_wait_for_ready_callbacks')
    assert spin(exe) == 2
    assert exe.calls == 3 and not exe.context.up


def test_an_invalid_handle_from_a_callback_is_raised():
    exe = _Executor([InvalidHandle('a publisher destroyed under a callback')], 'on_image')
    with pytest.raises(InvalidHandle, match='publisher destroyed'):
        spin_once(exe)
    exe = _Executor([ValueError('bad')], '_wait_for_ready_callbacks')
    with pytest.raises(ValueError):
        spin(exe)


def test_subscriptions_replaced_under_a_multithreaded_executor_stop_nothing():
    # image_qos auto replaces a subscription from a timer on one of the executor's threads; here
    # one is replaced every 2 ms for 3 s (rclpy's own spin() raised InvalidHandle 39 times in 10 s
    # of this): the spin goes on, and the messages keep coming through the new subscriptions.
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.node import Node

    with environment(graph_env(DOMAIN_ID)):
        ctx = rclpy.context.Context()
        rclpy.init(context=ctx)
        try:
            node, pub_node = Node('replacing', context=ctx), Node('talker', context=ctx)
            pub = pub_node.create_publisher(String, 'chatter', 10)
            got, stop = [], []
            subs = [node.create_subscription(String, 'chatter', got.append, 10)]

            def replace():
                if stop:
                    return
                old = subs.pop()
                subs.append(node.create_subscription(String, 'chatter', got.append, 10))
                node.destroy_subscription(old)

            node.create_timer(0.002, replace)
            pub_node.create_timer(0.001, lambda: pub.publish(String(data='x')))
            exe = MultiThreadedExecutor(num_threads=4, context=ctx)
            exe.add_node(node)
            exe.add_node(pub_node)
            t0 = time.monotonic()
            spin(exe, running=lambda: time.monotonic() - t0 < 3.0)
            stop.append(True)
            before = len(got)
            t1 = time.monotonic()
            spin(exe, running=lambda: time.monotonic() - t1 < 1.0)
            assert before > 0 and len(got) > before  # the last subscription is served
            exe.shutdown(timeout_sec=5.0)
            node.destroy_node()
            pub_node.destroy_node()
        finally:
            ctx.try_shutdown()
