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

"""The estimator node's outputs under sim time, and best-effort input through QoS overrides."""


import pytest


rclpy = pytest.importorskip('rclpy')

# imported after importorskip, so the module skips without ROS: hence E402 (and I100 here)
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import ReliabilityPolicy  # noqa: E402
from ros_helpers import wait_for  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Image  # noqa: E402
from silpose_ros.core.cameras import default_rig  # noqa: E402
from silpose_ros.tools.demo_motion import demo_motion  # noqa: E402
from estimator_harness import Harness, next_stamp, RES  # noqa: E402, I100


DOMAIN_ID = '82'  # the conftest 'ros' fixture's graph


@pytest.fixture(scope='module')
def scene(make_scene, model, rig):
    """
    Return conftest's make_scene with two walking poses of the demo at RES.

    The graph is conftest's 'ros'.
    """
    return make_scene(demo_motion(model, rig, 13, seed=3)[[0, 12]], RES)


def test_use_sim_time_outputs_carry_the_simulated_stamps(ros, scene):
    from silpose_ros.ros.estimator_node import EstimatorNode

    ctx, exe = ros
    model, rig, poses, sils = scene
    node = EstimatorNode(
        context=ctx,
        namespace='/sim',
        parameter_overrides=[
            Parameter('use_sim_time', value=True),
            Parameter('nover', value=2),
            Parameter('nlimit', value=1),
            Parameter('mode', value='single'),
            Parameter('restarts', value=1),
            Parameter('diagnostics_period', value=0.2),
        ],
    )
    exe.add_node(node)
    h = Harness(ctx, exe, default_rig().names, ns='/sim', name='sim_harness')
    clock_pub = h.node.create_publisher(Clock, '/clock', 10)
    try:
        assert wait_for(lambda: all(p.get_subscription_count() >= 1 for p in h.pubs))
        assert wait_for(lambda: node._joint_pub.get_subscription_count() >= 1)
        sim = (5000, 500_000_000)
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = sim[0], sim[1] + 100_000_000
        assert wait_for(
            lambda: (clock_pub.publish(clock), node.get_clock().now().nanoseconds > 0)[1],
            timeout=10.0,
        )
        assert abs(node.get_clock().now().nanoseconds * 1e-9 - 5000.6) < 1.0
        h.publish(sils[0], sim)
        assert wait_for(lambda: h.joint_state(sim) is not None, timeout=30.0)
        js = h.joint_state(sim)
        assert (js.header.stamp.sec, js.header.stamp.nanosec) == sim
        # diagnostics run on a steady timer but are stamped with the node's (simulated) clock
        assert wait_for(
            lambda: any(
                abs(d.header.stamp.sec - 5000) <= 1
                for d in h.diags
                if any('/sim' in s.name or 'estimator' in s.name for s in d.status)
            ),
            timeout=5.0,
        )
    finally:
        exe.remove_node(h.node)
        exe.remove_node(node)
        h.node.destroy_node()
        node.destroy_node()


def test_best_effort_input_through_qos_overrides(ros, scene):
    """
    Reliable by default.

    a best-effort source (sensor-data publishers) is reached with the standard qos_overrides
    parameters, no code change.
    """
    from rclpy.qos import qos_profile_sensor_data
    from silpose_ros.ros.estimator_node import EstimatorNode

    ctx, exe = ros
    names = default_rig().names
    overrides = [
        Parameter(
            f'qos_overrides./qos/silhouettes/{n}.subscription.reliability', value='best_effort'
        )
        for n in names
    ]
    node = EstimatorNode(
        context=ctx,
        namespace='/qos',
        parameter_overrides=overrides
        + [
            Parameter('nover', value=2),
            Parameter('nlimit', value=1),
            Parameter('mode', value='single'),
            Parameter('restarts', value=1),
        ],
    )
    exe.add_node(node)
    h = Harness(ctx, exe, names, ns='/qos', name='qos_harness')
    h.pubs = [
        h.node.create_publisher(Image, f'silhouettes/{n}', qos_profile_sensor_data) for n in names
    ]
    try:
        assert all(s.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for s in node._subs)
        assert wait_for(lambda: all(p.get_subscription_count() >= 1 for p in h.pubs))
        assert wait_for(lambda: node._joint_pub.get_subscription_count() >= 1)
        stamps = []

        def delivered():
            stamps.append(
                next_stamp()
            )  # best effort may lose an image: send sets until one is estimated
            h.publish(scene[3][0], stamps[-1])
            return wait_for(lambda: any(h.joint_state(s) for s in stamps), timeout=3.0)

        assert wait_for(delivered, timeout=30.0, period=0.0)
    finally:
        exe.remove_node(h.node)
        exe.remove_node(node)
        h.node.destroy_node()
        node.destroy_node()
