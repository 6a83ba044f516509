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
The edge maps' topics of both nodes (``edge_topic``, default ``edges/{camera}``).

:class:`EdgePublishers` (camera_sync): while anyone subscribes to a camera's edge topic, each
set's edge distance maps (``pipeline.edges.edge_images``) go out as sensor_msgs/Image mono8
with the silhouette's header, before the silhouettes; a camera missing from the set gets a 0x0
image, as its silhouette does. Nobody subscribed: nothing computed.

:class:`EdgeSubscriptions` (estimator): subscribed while ``edge_weight`` > 0 (at start or set at
run time; none at 0), the maps kept in a :class:`~silpose_ros.pipeline.edges.EdgeInbox`, paired
with each set by stamp and handed to the estimation; the /diagnostics entry ``<node>: edges``.
"""

from __future__ import annotations

import threading

from sensor_msgs.msg import Image
from silpose_ros.core import images
from silpose_ros.core.stamps import stamp_to_ns
from silpose_ros.pipeline.edges import edge_images, EdgeInbox, map_problem, MISSING
from silpose_ros.ros import messages
from silpose_ros.ros.common import log_safely, reliable_qos


class EdgePublishers:
    """camera_sync's edge topics, one per camera; :meth:`publish` a set while subscribed."""

    def __init__(self, node, pattern: str, names, hl):
        self._health = hl
        self.pubs = [node.create_publisher(Image, pattern.format(camera=n), reliable_qos())
                     for n in names]

    def wanted(self) -> bool:
        return any(p.get_subscription_count() > 0 for p in self.pubs)

    def publish(self, stage, frames, silhouettes, stamp) -> None:
        """Publish the set's maps (``stage``: the SilhouetteStage, its cameras and pool)."""
        if not self.wanted():
            return
        maps = edge_images(stage.cameras, frames, silhouettes, map_fn=stage.map)
        for pub, cam, m in zip(self.pubs, stage.cameras, maps):
            msg = (messages.mask_to_image_msg(None) if m is None
                   else messages.array_to_image_msg(m, 'mono8'))
            msg.header.stamp, msg.header.frame_id = stamp, cam.frame_id  # the silhouette's
            pub.publish(msg)
        self._health.count('edge_sets_published')


class EdgeSubscriptions:
    """The estimator's edge topics while ``edge_weight`` > 0, and the inbox they fill."""

    def __init__(self, node, values: dict, names, resolution):
        self._node, self._names = node, list(names)
        self.pattern = values['edge_topic']
        self._resolution = resolution  # callable: the working resolution in use
        topics = [node.resolve_topic_name(self.pattern.format(camera=n)) for n in self._names]
        self.inbox = EdgeInbox(self._names, topics)
        self._lock = threading.Lock()
        self.subs: list = []
        self.follow(values['edge_weight'])

    def follow(self, weight: float) -> None:
        """Subscribe while ``weight`` > 0, unsubscribe at 0 (a run-time change of edge_weight)."""
        with self._lock:
            if weight > 0 and not self.subs:
                self.subs = [self._node.create_subscription(
                    Image, self.pattern.format(camera=n),
                    lambda msg, i=i: self._on_map(i, msg), reliable_qos())
                    for i, n in enumerate(self._names)]
                log_safely(self._node.get_logger(), 'info', f'edge_weight {weight:g}: '
                           f'subscribed to the edge maps on {self.subs[0].topic_name} etc.')
            elif weight <= 0 and self.subs:
                for s in self.subs:
                    self._node.destroy_subscription(s)
                self.subs = []
                self.inbox.clear()

    def _on_map(self, i: int, msg: Image) -> None:
        topic = self.inbox.topics[i]
        problem = map_problem(topic, msg.encoding, msg.width, msg.height, self._resolution())
        if problem:
            self.inbox.refuse(problem)
            return
        item = MISSING if msg.width == 0 else images.image_msg_to_array(msg).copy()
        self.inbox.add(i, stamp_to_ns(msg.header.stamp), item)

    def estimate(self, stage, ns: int, masks, residual_image: bool):
        """
        Estimate one set as ``stage.estimate`` does, with its edge maps when edge_weight > 0.

        At 0 the call is the one without edges, bit for bit; a set without its maps is Eq. 1
        alone, counted for :meth:`statuses`.
        """
        weight = stage.config.edge_weight
        if not weight > 0:
            return stage.estimate(masks, residual_image=residual_image)
        edges = self.inbox.take(ns, [m is not None for m in masks])
        r = stage.estimate(masks, residual_image=residual_image, edges=edges)
        if edges is not None and r.ok:
            self.inbox.refined()
        return r

    def statuses(self, name: str, weight: float) -> list:
        """Return the ``<name>: edges`` entry while edge_weight > 0, else none."""
        if not weight > 0:
            return []
        return [self.inbox.status(name, weight, self.pattern)]

    def counters(self) -> dict:
        return self.inbox.counters() if self.subs or any(self.inbox.totals.values()) else {}
