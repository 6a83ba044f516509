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
One parameter file, one recording: the estimator node and process-bag give the same estimates.

process-bag runs on a camera bag (empty room, then a person) with ``--params FILE --silhouettes``;
the silhouettes it wrote go, set by set, to an EstimatorNode started with ``--params-file FILE``.
Both read the file through the one schema, so the node's joint_states must equal process-bag's to
the last bit. The file sets keys that once only process-bag honoured (heading_candidates,
random_move_probability), so a node that ignored them would differ.
"""

import threading

import numpy as np
import pytest


rclpy = pytest.importorskip('rclpy')

# imported after importorskip, so the module skips without ROS: hence E402 (and I100 here)
import bag_fixtures  # noqa: E402, I100
from rclpy.executors import MultiThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from ros_helpers import environment, graph_env, wait_for  # noqa: E402
from sensor_msgs.msg import Image, JointState  # noqa: E402
from silpose_ros import bag as b  # noqa: E402
from silpose_ros.core.poses import sample_poses  # noqa: E402
from silpose_ros.offline import process_bag as pb  # noqa: E402
from silpose_ros.ros import messages  # noqa: E402


DOMAIN_ID = '79'
T0 = 1_700_000_000_000_000_000
PERIOD = 40_000_000
N_EMPTY = 5
PARAMS = f"""\
camera_sync:
  ros__parameters:
    resolution: "160x120"
    background_frames: {N_EMPTY}
estimator:
  ros__parameters:
    resolution: "160x120"
    mode: "single"
    frame_policy: "all"
    nover: 2
    nlimit: 1
    restarts: 2
    seed: 5
    heading_candidates: 8
    random_move_probability: 0.3
"""


@pytest.fixture(scope='module')
def offline(model, rig, tmp_path_factory):
    """
    Return the results of a process-bag run.

    (parameter file, {stamp: silhouettes}, {stamp: positions}, settings).
    """
    from silpose_ros.sim.scene import room_images

    root = tmp_path_factory.mktemp('live_offline')
    poses = sample_poses(model, rig, 2, seed=3)
    rng = np.random.default_rng(0)
    frames = {c.name: [] for c in rig}
    for i in range(N_EMPTY + len(poses)):
        for c, img in zip(
            rig, room_images(rig, None if i < N_EMPTY else poses[i - N_EMPTY], rng, model=model)
        ):
            frames[c.name].append((T0 + i * PERIOD, img))
    bag = bag_fixtures.write_camera_bag(root / 'in', frames, storage='sqlite3')
    params = root / 'params.yaml'
    params.write_text(PARAMS)
    out = root / 'out'
    assert pb.main([str(bag), str(out), '--params', str(params), '--silhouettes', '--quiet']) == 0
    sils, joints = {}, {}
    with b.open_reader(out) as r:
        for m in r.messages([f'/silhouettes/{c.name}' for c in rig], decode=True):
            img = np.frombuffer(bytes(m.msg.data), np.uint8).reshape(m.msg.height, m.msg.width)
            sils.setdefault(m.log_time_ns, {})[m.topic.rsplit('/', 1)[1]] = img
        for m in r.messages(['/joint_states'], decode=True):
            joints[m.log_time_ns] = np.array(m.msg.position)
    assert len(joints) == len(poses) and set(joints) <= set(sils)
    parser = pb.argparse.ArgumentParser()
    pb.add_arguments(parser)
    settings, notes = pb.resolve_settings(
        parser.parse_args([str(bag), str(out), '--params', str(params)])
    )
    assert notes == []
    return params, sils, joints, settings


def test_the_node_and_process_bag_estimate_the_same_from_one_file(offline, rig):
    from silpose_ros.ros.estimator_node import EstimatorNode

    params, sils, joints, settings = offline
    ctx = rclpy.context.Context()
    with environment(graph_env(DOMAIN_ID)):
        rclpy.init(context=ctx, args=['test', '--ros-args', '--params-file', str(params)])
        node = EstimatorNode(context=ctx)
        assert (
            node.estimator.config == settings.estimator_config()
        )  # one schema, one configuration
        assert node.estimator.config.heading_candidates == 8
        assert node.estimator.config.anneal.random_move_probability == 0.3
        h = Node('live_offline_harness', context=ctx)
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        pubs = {c.name: h.create_publisher(Image, f'silhouettes/{c.name}', reliable) for c in rig}
        got, lock = {}, threading.Lock()

        def on_joints(msg):
            with lock:
                got[msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec] = np.array(
                    msg.position
                )

        h.create_subscription(JointState, 'joint_states', on_joints, reliable)
        exe = MultiThreadedExecutor(num_threads=3, context=ctx)
        exe.add_node(node)
        exe.add_node(h)
        spin = threading.Thread(target=exe.spin, daemon=True)
        spin.start()
        try:
            assert wait_for(
                lambda: (
                    all(p.get_subscription_count() >= 1 for p in pubs.values())
                    and node._joint_pub.get_subscription_count() >= 1
                )
            ), 'discovery'
            for stamp in sorted(joints):
                for cam, pub in pubs.items():
                    msg = messages.mask_to_image_msg(sils[stamp][cam] > 0)
                    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
                    pub.publish(msg)
                assert wait_for(lambda: stamp in got, timeout=60.0), f'no joint_states for {stamp}'
        finally:
            exe.shutdown(timeout_sec=5.0)
            h.destroy_node()
            node.destroy_node()
            ctx.try_shutdown()
    for stamp, offline_pose in joints.items():
        np.testing.assert_allclose(got[stamp], offline_pose, rtol=0, atol=1e-9)


def test_a_typo_in_a_parameter_file_is_named_by_both_nodes(tmp_path):
    from silpose_ros.ros import parameters
    from silpose_ros.ros.camera_sync_node import CameraSyncNode
    from silpose_ros.ros.estimator_node import EstimatorNode

    path = tmp_path / 'typo.yaml'
    path.write_text(
        'estimator:\n  ros__parameters:\n    nvoer: 3\n'
        'camera_sync:\n  ros__parameters:\n    slopp: 0.1\n    '
        'qos_overrides./x.subscription.depth: 2\n'
    )
    ctx = rclpy.context.Context()
    with environment(graph_env(DOMAIN_ID)):
        rclpy.init(context=ctx, args=['test', '--ros-args', '--params-file', str(path)])
        nodes = []
        try:
            nodes.append(
                EstimatorNode(context=ctx, start_parameter_services=False, enable_rosout=False)
            )
            nodes.append(
                CameraSyncNode(context=ctx, start_parameter_services=False, enable_rosout=False)
            )
            assert parameters.warn_unknown_overrides(nodes[0], 'estimator') == [
                'nvoer (did you mean nover?)'
            ]
            assert parameters.warn_unknown_overrides(nodes[1], 'camera_sync') == [
                'slopp (did you mean slop?)',
                'qos_overrides./x.subscription.depth',
            ]
        finally:
            for n in nodes:
                n.destroy_node()
            ctx.try_shutdown()
