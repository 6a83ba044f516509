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
The stand-in for four camera drivers that ``silpose demo`` runs.

It publishes the rendered camera images (and the ground truth), and collects what camera_sync and
the estimator send back, for the demo's report and figure. It can record the graph's topics into a
bag, straight from DDS as raw CDR.
"""

from __future__ import annotations

import threading
import time

from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image, JointState
from silpose_ros.core import images
from silpose_ros.core.stamps import stamp_to_ns
from std_msgs.msg import Float64
from visualization_msgs.msg import MarkerArray


class CameraStandIn(Node):
    """The demo's four camera drivers: publishes rendered images, records what comes back."""

    def __init__(self, ctx, rig, model, estimator_name, record=None, record_images=False):
        super().__init__('demo_cameras', context=ctx)
        self.rig, self.model = rig, model
        self.estimator_name, self.record_images = estimator_name, record_images
        self.lock = threading.Lock()
        reliable = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)
        self.pubs = [self.create_publisher(Image, f'{c.name}/image_raw', reliable) for c in rig]
        self.truth_pub = self.create_publisher(JointState, '~/ground_truth', reliable)
        self.estimates, self.sils, self.resid = {}, {}, {}
        self.stamps: list[int] = []
        self.last_stamp = None
        self.bag, self.bag_lock = record, threading.Lock()
        self.create_subscription(JointState, 'joint_states', self._on_joint_state, 10)
        for i, c in enumerate(rig):
            self.create_subscription(
                Image, f'silhouettes/{c.name}', lambda m, i=i: self._on_silhouette(i, m), 10
            )
        self.create_subscription(
            Image, f'{estimator_name}/residual_image', self._on_residual_image, 2
        )
        if self.bag is not None:
            self._record_topics()

    # -- recording: raw CDR straight from DDS into the bag
    def _record_topics(self):
        estimator_name, rig = self.estimator_name, self.rig
        topics = [
            ('/joint_states', JointState, 'sensor_msgs/msg/JointState'),
            (f'{estimator_name}/residual', Float64, 'std_msgs/msg/Float64'),
            (f'{estimator_name}/keypoints', MarkerArray, 'visualization_msgs/msg/MarkerArray'),
            (
                f'{self.get_fully_qualified_name()}/ground_truth',
                JointState,
                'sensor_msgs/msg/JointState',
            ),
        ]
        topics += [(f'/silhouettes/{c.name}', Image, 'sensor_msgs/msg/Image') for c in rig]
        if self.record_images:
            topics += [(f'/{c.name}/image_raw', Image, 'sensor_msgs/msg/Image') for c in rig]
        for name, typ, typename in topics:
            self.bag.add_topic(name, typename)
            self.create_subscription(
                typ, name, lambda data, n=name: self._write(n, data), 10, raw=True
            )

    def _write(self, topic, data):
        with self.bag_lock:
            if self.bag is not None:
                self.bag.write_raw(topic, self.get_clock().now().nanoseconds, data)
                self.bag.maybe_flush()

    def close_bag(self):
        with self.bag_lock:
            if self.bag is not None:
                self.bag.close()
                self.bag = None

    # -- discovery
    def connected(self) -> bool:
        return (
            all(p.get_subscription_count() > 0 for p in self.pubs)
            and self.count_publishers('joint_states') > 0
            and all(self.count_publishers(f'silhouettes/{c.name}') > 0 for c in self.rig)
            and self.count_subscribers(f'silhouettes/{self.rig[0].name}') > 1
        )

    # -- publishing
    def prepare(self, imgs):
        out = []
        for cam, img in zip(self.rig, imgs):
            msg = images.fill_image_msg(Image(), images.encode_image(img, 'rgb8'))
            msg.header.frame_id = cam.frame_id
            out.append(msg)
        return out

    def publish_prepared(self, msgs, truth=None) -> int:
        now = self.get_clock().now()
        stamp = now.to_msg()
        for pub, msg in zip(self.pubs, msgs):
            msg.header.stamp = stamp
            pub.publish(msg)
        if truth is not None:
            js = JointState(name=self.model.joint_names, position=[float(v) for v in truth])
            js.header.stamp = stamp
            js.header.frame_id = 'world'
            self.truth_pub.publish(js)
        return now.nanoseconds

    def publish_set(self, imgs, truth) -> int:
        ns = self.publish_prepared(self.prepare(imgs), truth)
        if truth is not None:
            with self.lock:
                self.stamps.append(ns)
                self.last_stamp = ns
        return ns

    # -- results
    def _on_joint_state(self, msg):
        ns = stamp_to_ns(msg.header.stamp)
        with self.lock:
            self.estimates[ns] = {
                'position': list(msg.position),
                'received': time.perf_counter(),
                'names': list(msg.name),
            }

    def _on_silhouette(self, i, msg):
        if not msg.width or not msg.height:
            return  # a camera camera_sync left out of this set (0x0): the figure shows it empty
        ns = stamp_to_ns(msg.header.stamp)
        with self.lock:
            self.sils.setdefault(ns, [None] * len(self.rig))[i] = (
                images.image_msg_to_array(msg) != 0
            )
            for old in sorted(self.sils)[:-40]:
                del self.sils[old]

    def _on_residual_image(self, msg):
        ns = stamp_to_ns(msg.header.stamp)
        with self.lock:
            self.resid[ns] = images.image_msg_to_array(msg)
            for old in sorted(self.resid)[:-5]:
                del self.resid[old]

    def estimate_for(self, ns):
        with self.lock:
            return self.estimates.get(ns)

    def silhouettes_for(self, ns):
        with self.lock:
            return self.sils.get(ns)

    def residual_image_for(self, ns):
        with self.lock:
            return self.resid.get(ns)
