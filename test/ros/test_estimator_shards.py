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
Live scale-out: two estimators, ``shard`` 0/2 and 1/2, share one stream of silhouette sets.

Over real DDS on loopback: a listener on joint_states sees every set's stamp answered exactly once,
none twice and none lost; each shard's diagnostics say which it is and how many sets it left to
the other. A shard other than 0/1 refuses tracking, at start-up and as a run-time change.
"""

import collections
import threading
import time

import pytest


rclpy = pytest.importorskip('rclpy')

# imported after importorskip, so the module skips without ROS: hence E402 (and I100 here)
from rclpy.parameter import Parameter  # noqa: E402, I100
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from ros_helpers import wait_for  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from silpose_ros.core.cameras import default_rig  # noqa: E402
from silpose_ros.core.poses import sample_poses  # noqa: E402
from silpose_ros.core.stamps import stamp_to_ns  # noqa: E402
from silpose_ros.pipeline import shard  # noqa: E402
from silpose_ros.pipeline.params import ParameterError  # noqa: E402
from estimator_harness import Harness, RES  # noqa: E402, I100


DOMAIN_ID = '69'
N_SETS = 16
T0_S = 5000


def _shard_node(ctx, i, n=2, **over):
    from silpose_ros.ros.estimator_node import EstimatorNode

    values = {'nover': 2, 'nlimit': 1, 'restarts': 2, 'mode': 'single', 'frame_policy': 'all',
              'shard': f'{i}/{n}', 'diagnostics_period': 0.5, **over}
    return EstimatorNode(
        context=ctx, cli_args=['--ros-args', '-r', f'__node:=estimator_shard{i}'],
        parameter_overrides=[Parameter(k, value=v) for k, v in values.items()])


@pytest.fixture(scope='module')
def shards(ros):
    ctx, exe = ros
    nodes = [_shard_node(ctx, i) for i in range(2)]
    for node in nodes:
        exe.add_node(node)
    h = Harness(ctx, exe, default_rig().names, name='shard_test_harness')
    answers = []  # every joint_states stamp received, duplicates kept
    lock = threading.Lock()

    def on_joints(msg):
        with lock:
            answers.append(stamp_to_ns(msg.header.stamp))

    h.node.create_subscription(JointState, 'joint_states', on_joints,
                               QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    assert wait_for(lambda: all(p.get_subscription_count() >= 2 for p in h.pubs), timeout=60.0,
                    what='both shards subscribed to every camera')
    assert wait_for(lambda: all(n._joint_pub.get_subscription_count() >= 1 for n in nodes),
                    timeout=60.0, what='the listener subscribed to joint_states')
    yield nodes, h, answers, lock
    exe.remove_node(h.node)
    h.node.destroy_node()
    for node in nodes:
        exe.remove_node(node)
        node.destroy_node()


def test_every_set_is_answered_once_by_one_of_two_shards(shards, make_scene, model, rig):
    nodes, h, answers, lock = shards
    _, _, _, sils = make_scene(sample_poses(model, rig, 2, seed=5), RES)
    stamps = [(T0_S + k, 125_000_000) for k in range(N_SETS)]
    expect = [s * 1_000_000_000 + ns for s, ns in stamps]
    owners = collections.Counter(shard.owner(ns, 2) for ns in expect)
    assert owners[0] > 0 and owners[1] > 0  # the test means something: both shards have sets
    for k, stamp in enumerate(stamps):
        h.publish(sils[k % len(sils)], stamp)
        time.sleep(0.05)  # paced as a camera would be, without starving the estimators

    def settled():
        done = sum(n._shard.taken + n._shard.skipped for n in nodes) == 2 * N_SETS
        with lock:
            return done and len(answers) >= N_SETS

    assert wait_for(settled, timeout=240.0, period=0.2, what='every set answered')
    # a duplicate would come from the second shard; give its messages time to arrive
    time.sleep(2.0)
    with lock:
        got = collections.Counter(answers)
    assert sorted(got) == expect, f'lost: {sorted(set(expect) - set(got))}'
    assert set(got.values()) == {1}, f'twice: {[s for s, c in got.items() if c > 1]}'
    for i, node in enumerate(nodes):
        assert node._shard.taken == owners[i] and node._shard.skipped == owners[1 - i]
        assert node.counters()['sets_estimated'] == owners[i]
        (status,) = [s for s in node.diagnostic_statuses() if s.name.endswith(': shard')]
        assert status.message == (f'shard {i}/2: {owners[i]} sets taken, {owners[1 - i]} left '
                                  'to the other 1 shard(s)')
    # and on /diagnostics, under each node's own name
    assert wait_for(lambda: {s.name for s in h.statuses(': shard')} >= {
        'estimator_shard0: shard', 'estimator_shard1: shard'}, timeout=30.0)


def test_a_shard_refuses_tracking_naming_the_parameter(ros, shards):
    ctx, _ = ros
    with pytest.raises(ParameterError, match=r"'shard' = '1/2'.*needs mode 'single'"):
        _shard_node(ctx, 1, mode='tracking')
    node = shards[0][0]
    (result,) = node.set_parameters([Parameter('mode', value='tracking')])
    assert not result.successful and "'shard'" in result.reason, result.reason
    assert node.get_parameter('mode').value == 'single'
