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
Stand-in cameras for the live graph tests of camera_sync and the estimator together.

:class:`Cameras` publishes four synthetic 640x480 colour streams at 10 Hz (an empty room, then a
rendered person in it), and :func:`live_graph` starts camera_sync and estimators beside them,
captures the background and puts the person in view.
"""

import contextlib
import threading
import time

import numpy as np
import pytest


rclpy = pytest.importorskip('rclpy')

# imported after importorskip, so the module skips without ROS: hence E402 (and I100 here)
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402, I100
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from ros_helpers import retire, wait_for  # noqa: E402
from sensor_msgs.msg import Image, JointState  # noqa: E402
from silpose_ros.core import images  # noqa: E402
from silpose_ros.core.poses import sample_poses  # noqa: E402
from silpose_ros.core.raster import render_pose  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402


class Cameras:
    """Four image publishers at 10 Hz with the node's clock as stamp; ``silent`` stops some."""

    def __init__(self, ctx, exe, model, rig):
        self.node = Node('degraded_test_cameras', context=ctx)
        reliable = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)
        self.names = rig.names
        self.pubs = [self.node.create_publisher(Image, f'{n}/image_raw', reliable)
                     for n in self.names]
        self.lock = threading.Lock()
        self.joints, self.contexts, self.diags = [], [], []
        self.node.create_subscription(JointState, 'joint_states', self._on(self.joints), reliable)
        self.node.create_subscription(DiagnosticArray, 'estimator/residual_context',
                                      self._on(self.contexts), 50)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on(self.diags), 50)
        self.client = self.node.create_client(Trigger, 'camera_sync/capture_background')
        exe.add_node(self.node)
        rng = np.random.default_rng(0)
        w, h = rig.width, rig.height
        yy, xx = np.mgrid[0:h, 0:w]
        base = np.stack([60 + 120 * xx / w, 80 + 80 * yy / h, 120 + 0 * xx], -1)
        base = base + rng.normal(0, 10, base.shape)
        pose = sample_poses(model, rig, 1, seed=5)[0]
        masks = render_pose(rig, model, pose)
        self.empty, self.person = [], []
        for k in range(4):  # a little sensor noise from frame to frame
            noisy = np.clip(base + rng.normal(0, 2.5, base.shape), 0, 255).astype(np.uint8)
            self.empty.append(images.encode_image(noisy, 'rgb8'))
            self.person.append([])
            for m in masks:
                seen = noisy.copy()
                seen[m] = (245, 240, 235)
                self.person[k].append(images.encode_image(seen, 'rgb8'))
        self.with_person = False
        self.silent: set = set()
        self.stop = False
        self.k = 0
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _on(self, lst):
        def add(msg):
            with self.lock:
                lst.append(msg)
        return add

    def _run(self):
        while not self.stop:
            self.k += 1
            stamp = self.node.get_clock().now().to_msg()
            for i, pub in enumerate(self.pubs):
                if i in self.silent:
                    continue
                fields = (self.person[self.k % 4][i] if self.with_person
                          else self.empty[self.k % 4])
                msg = images.fill_image_msg(Image(), fields)
                msg.header.stamp, msg.header.frame_id = stamp, f'{self.names[i]}_optical_frame'
                pub.publish(msg)
            time.sleep(0.1)

    def statuses(self, name):
        with self.lock:
            return [s for d in self.diags for s in d.status if s.name == name]

    def count(self, lst):
        with self.lock:
            return len(lst)

    def contexts_since(self, start):
        with self.lock:
            return [d.status[0] for d in self.contexts[start:]]


def overrides(values: dict) -> list:
    """Return a node's parameter_overrides from a dict."""
    return [Parameter(k, value=v) for k, v in values.items()]


@contextlib.contextmanager
def live_graph(ros, model, rig, sync_params: dict, estimators: dict):
    """
    Yield (camera_sync, {key: estimator}, cameras) with the background captured, a person in view.

    ``estimators``: key -> keyword arguments of an EstimatorNode (``parameter_overrides``,
    ``namespace``, ``cli_args``); the first one's joint_states are the cameras' ``joints``.
    """
    from silpose_ros.ros.camera_sync_node import CameraSyncNode
    from silpose_ros.ros.estimator_node import EstimatorNode

    ctx, exe = ros
    sync = CameraSyncNode(context=ctx, parameter_overrides=overrides(sync_params))
    nodes = {k: EstimatorNode(context=ctx, **kw) for k, kw in estimators.items()}
    for n in (sync, *nodes.values()):
        exe.add_node(n)
    cams = Cameras(ctx, exe, model, rig)
    try:
        assert wait_for(lambda: all(p.get_subscription_count() >= 1 for p in cams.pubs)), 'images'
        assert wait_for(lambda: all(p.get_subscription_count() >= len(nodes) for p in sync._pubs))
        assert wait_for(lambda: all(e._joint_pub.get_subscription_count() >= 1
                                    for e in list(nodes.values())[:1]))
        cams.thread.start()
        assert cams.client.wait_for_service(timeout_sec=10.0)
        future = cams.client.call_async(Trigger.Request())
        assert wait_for(future.done, timeout=10.0) and future.result().success
        assert wait_for(lambda: sync.background_state == 'ready', timeout=30.0), 'background'
        cams.with_person = True
        yield sync, nodes, cams
    finally:
        cams.stop = True
        if cams.thread.is_alive():
            cams.thread.join(timeout=5.0)
        retire(exe, cams.node, *nodes.values(), sync)
