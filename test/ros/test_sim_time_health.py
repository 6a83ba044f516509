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
Both nodes with ``use_sim_time`` and no ``/clock``: their health still reports.

The ROS clock stands at 0 until a ``/clock`` arrives; the diagnostics and silence-watchdog timers
run on a steady clock, so ``/diagnostics`` and the warning about a silent camera come all the same
(stamped with the node's clock: 0). Real rclpy and DDS on loopback.
"""

import threading

import pytest


rclpy = pytest.importorskip('rclpy')

# imported after importorskip, so the module skips without ROS: hence E402 (and I100 here)
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402, I100
from rcl_interfaces.msg import Log  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile  # noqa: E402
from ros_helpers import wait_for  # noqa: E402


DOMAIN_ID = '87'  # the conftest 'ros' fixture's graph


def test_diagnostics_and_watchdog_run_without_a_clock(ros):
    from silpose_ros.ros.camera_sync_node import CameraSyncNode

    ctx, exe = ros
    lock = threading.Lock()
    diags, logs = [], []

    def add(lst, m):
        with lock:
            lst.append(m)

    probe = Node('sim_time_probe', context=ctx)
    probe.create_subscription(DiagnosticArray, '/diagnostics', lambda m: add(diags, m), 10)
    probe.create_subscription(Log, '/rosout', lambda m: add(logs, m), QoSProfile(depth=1000))
    exe.add_node(probe)
    node = CameraSyncNode(
        context=ctx,
        namespace='simtime',
        parameter_overrides=[
            Parameter('use_sim_time', value=True),
            Parameter('cameras', value=['cam_front_left']),
            Parameter('diagnostics_period', value=0.2),
            Parameter('silent_timeout', value=0.3),
        ],
    )
    exe.add_node(node)
    try:
        assert node.get_clock().now().nanoseconds == 0  # sim time, and nobody publishes /clock

        def ours():
            with lock:
                # this domain has one camera_sync: this one
                return [d for d in diags if any('camera_sync' in s.name for s in d.status)]

        assert wait_for(lambda: len(ours()) >= 2, timeout=12.0), 'no /diagnostics on sim time'
        first = ours()[0]
        assert (first.header.stamp.sec, first.header.stamp.nanosec) == (0, 0)
        assert node.get_clock().now().nanoseconds == 0

        def silent_warning():
            with lock:
                return any('simtime' in m.name and 'no images' in m.msg for m in logs)

        assert wait_for(silent_warning, timeout=12.0), [m.msg for m in logs]
    finally:
        exe.remove_node(node)
        exe.remove_node(probe)
        node.destroy_node()
        probe.destroy_node()


def test_estimator_diagnostics_run_without_a_clock(ros):
    from silpose_ros.ros.estimator_node import EstimatorNode

    ctx, exe = ros
    lock = threading.Lock()
    diags = []

    def add(m):
        with lock:
            diags.append(m)

    probe = Node('sim_time_probe_est', context=ctx)
    probe.create_subscription(DiagnosticArray, '/diagnostics', add, 10)
    exe.add_node(probe)
    node = EstimatorNode(
        context=ctx,
        namespace='simtime_est',
        parameter_overrides=[
            Parameter('use_sim_time', value=True),
            Parameter('diagnostics_period', value=0.2),
        ],
    )
    exe.add_node(node)
    try:

        def ours():
            with lock:
                return [d for d in diags if any('estimator' in s.name for s in d.status)]

        assert wait_for(lambda: len(ours()) >= 2, timeout=12.0), 'no /diagnostics on sim time'
        assert node.get_clock().now().nanoseconds == 0
        assert (ours()[0].header.stamp.sec, ours()[0].header.stamp.nanosec) == (0, 0)
    finally:
        exe.remove_node(node)
        exe.remove_node(probe)
        node.destroy_node()
        probe.destroy_node()
