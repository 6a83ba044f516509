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
camera_info and compressed input over DDS on loopback.

camera_sync on a rig that gives only poses, JPEG input on ``<cam>/image_raw/compressed`` and the
intrinsics from ``<cam>/camera_info``: it waits (diagnostic naming the cameras), then publishes
silhouettes with their camera_info; a corrupt JPEG is a counted drop. The estimator reports a
camera_info that disagrees with the rig file once.
"""

import threading

import cv2
import numpy as np
import pytest


rclpy = pytest.importorskip('rclpy')

# imported after importorskip, so the module skips without ROS: hence E402 (and I100 here)
from rcl_interfaces.msg import Log  # noqa: E402, I100
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rig_fixtures import pose_only_rig  # noqa: E402
from ros_helpers import retire, wait_for  # noqa: E402
from sensor_msgs.msg import CameraInfo, CompressedImage, Image  # noqa: E402
from silpose_ros.core.cameras import default_rig  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402


DOMAIN_ID = '91'
W, H = 640, 480
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def camera_info(f=560.0, width=W, height=H):
    k = [f, 0.0, 319.5, 0.0, f, 239.5, 0.0, 0.0, 1.0]
    return CameraInfo(width=width, height=height, distortion_model='plumb_bob', d=[0.0] * 5, k=k,
                      r=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                      p=k[:3] + [0.0] + k[3:6] + [0.0] + k[6:] + [0.0])


class Harness:
    """JPEG and camera_info publishers; silhouette, their camera_info and rosout subscribers."""

    def __init__(self, ctx, exe, names):
        self.node = Node('camera_info_test_harness', context=ctx)
        self.names, self.lock, self.k = names, threading.Lock(), 0
        self.sils, self.infos, self.logs = {n: [] for n in names}, {n: [] for n in names}, []
        self.jpegs = [self.node.create_publisher(CompressedImage, f'{n}/image_raw/compressed',
                                                 RELIABLE) for n in names]
        self.info_pubs = [self.node.create_publisher(CameraInfo, f'{n}/camera_info', RELIABLE)
                          for n in names]
        for n in names:
            self.node.create_subscription(Image, f'silhouettes/{n}',
                                          lambda m, n=n: self._add(self.sils[n], m), RELIABLE)
            self.node.create_subscription(CameraInfo, f'silhouettes/{n}/camera_info',
                                          lambda m, n=n: self._add(self.infos[n], m), RELIABLE)
        self.node.create_subscription(Log, '/rosout', lambda m: self._add(self.logs, m),
                                      QoSProfile(depth=1000))
        exe.add_node(self.node)
        rng = np.random.default_rng(0)
        base = np.clip(90 + rng.normal(0, 10, (H, W, 3)), 0, 255).astype(np.uint8)
        person = base.copy()
        person[160:320, 280:360] = (245, 240, 235)
        self.frames = {False: base, True: person}

    def _add(self, lst, m):
        with self.lock:
            lst.append(m)

    def publish_set(self, person=False, corrupt=()):
        self.k += 1
        ns = 1_000_000_000_000 + self.k * 33_333_333
        ok, jpg = cv2.imencode('.jpg', self.frames[person][:, :, ::-1],
                               [cv2.IMWRITE_JPEG_QUALITY, 95])
        for i, pub in enumerate(self.jpegs):
            data = jpg.reshape(-1)[:300] if i in corrupt else jpg.reshape(-1)
            msg = CompressedImage(format='rgb8; jpeg compressed bgr8', data=data.tobytes())
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
            pub.publish(msg)
        return divmod(ns, 1_000_000_000)

    def publish_infos(self, **kw):
        for pub in self.info_pubs:
            pub.publish(camera_info(**kw))

    def stamped(self, lists, stamp):
        with self.lock:
            return {n: [m for m in v if (m.header.stamp.sec, m.header.stamp.nanosec) == stamp]
                    for n, v in lists.items()}


def intrinsics_status(node):
    return next(s for s in node.diagnostic_statuses() if s.name.endswith('intrinsics'))


def test_compressed_input_with_intrinsics_from_camera_info(ros, tmp_path):
    from silpose_ros.ros.camera_sync_node import CameraSyncNode

    ctx, exe = ros
    names = default_rig().names
    params = {'rig_file': str(pose_only_rig(tmp_path)), 'image_transport': 'compressed',
              'background_frames': 3, 'resolution': '160x120', 'diagnostics_period': 0.3}
    node = CameraSyncNode(context=ctx,
                          parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    exe.add_node(node)
    h = Harness(ctx, exe, names)
    try:
        assert wait_for(lambda: all(p.get_subscription_count() >= 1
                                    for p in h.jpegs + h.info_pubs), timeout=20.0)
        assert all(s.topic_name.endswith('/image_raw/compressed') for s in node._subs)
        for _ in range(3):
            h.publish_set()
        st = intrinsics_status(node)
        assert st.level == 1 and all(n in st.message for n in names), st.message
        assert wait_for(lambda: node._health.totals['waiting_for_intrinsics'] > 0, timeout=5.0)
        assert wait_for(lambda: (h.publish_infos(), node._info.gate.ready)[1], timeout=10.0)
        client = h.node.create_client(Trigger, 'camera_sync/capture_background')
        assert client.wait_for_service(timeout_sec=10.0)
        assert client.call_async(Trigger.Request()) is not None
        assert wait_for(lambda: (h.publish_set(), node.background_state == 'ready')[1],
                        timeout=30.0, period=0.1), node.counters()
        for _ in range(20):
            stamp = h.publish_set(person=True)
            if wait_for(lambda: all(h.stamped(h.infos, stamp).values())
                        and all(h.stamped(h.sils, stamp).values()), timeout=3.0):
                break
        else:
            raise AssertionError(f'no silhouettes: {node.counters()}')
        sil = h.stamped(h.sils, stamp)[names[0]][0]
        info = h.stamped(h.infos, stamp)[names[0]][0]
        assert (sil.width, sil.height) == (info.width, info.height) == (160, 120)
        assert info.k[0] == pytest.approx(140.0) and info.header.frame_id == sil.header.frame_id
        assert np.frombuffer(bytes(sil.data), np.uint8).max() == 255  # the person
        for _ in range(5):
            h.publish_set(person=True, corrupt=(1,))
        assert wait_for(lambda: node.counters()['sets_dropped'].get('corrupt_image', 0) >= 1,
                        timeout=10.0), node.counters()
        assert 'CorruptImage' in node.counters()['errors']
        stamp = h.publish_set(person=True)  # the worker lives on
        assert wait_for(lambda: all(h.stamped(h.sils, stamp).values()), timeout=10.0)
    finally:
        retire(exe, h.node, node)


def test_estimator_reports_a_camera_info_that_disagrees_once(ros):
    from silpose_ros.ros.estimator_node import EstimatorNode

    ctx, exe = ros
    names = default_rig().names
    node = EstimatorNode(context=ctx, parameter_overrides=[
        Parameter('intrinsics_source', value='topic'), Parameter('resolution', value='160x120')])
    exe.add_node(node)
    h = Harness(ctx, exe, names)
    try:
        st = intrinsics_status(node)
        assert st.level == 1 and all(n in st.message for n in names)
        assert wait_for(lambda: all(p.get_subscription_count() >= 1 for p in h.info_pubs))
        for _ in range(5):
            h.publish_infos(f=600.0)
        assert wait_for(lambda: node._info.gate.ready, timeout=10.0)
        st = intrinsics_status(node)
        assert st.level == 1 and 'disagrees' in st.message and names[0] in st.message
        assert wait_for(lambda: len([m for m in h.logs if 'K fx 600' in m.msg]) >= 4)
        with h.lock:
            assert len([m for m in h.logs if names[0] in m.msg and 'K fx' in m.msg]) == 1
    finally:
        retire(exe, h.node, node)
