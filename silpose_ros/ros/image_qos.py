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
camera_sync's image subscriptions, with the QoS that loses fewest frames (``image_qos``).

Measured with ``silpose bench --qos`` (README, "Image QoS"): four 640x480 streams into a busy
subscriber lose most frames on a best-effort subscription (62-94 %) and about one in thirty on a
reliable one of depth 10, over shared memory and UDP alike; a reliable subscription of depth 1
loses 40-50 % (its one slot is overwritten). But a reliable subscription receives nothing from a
best-effort publisher (DDS calls the pair incompatible), and drivers publish either way. So with
``image_qos: auto`` each camera's subscription starts best effort, which reaches every publisher,
and becomes reliable (depth 10) while every publisher of its topic offers reliable, back to best
effort when one offers best effort, as rosbag2's recorder adapts to what is offered. A user's
``qos_overrides.<topic>.subscription.reliability`` fixes the choice for that topic.
"""

from __future__ import annotations

import collections

from rclpy.clock import Clock, ClockType
from rclpy.qos import ReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions
from silpose_ros.ros.common import log_safely, reliable_qos, sensor_qos

RELIABLE_DEPTH = 10
CHECK_PERIOD_S = 1.0
# rclpy's experimental EventsExecutor fails on callbacks that take the MessageInfo (SystemError:
# null argument to internal routine); whoever runs the nodes on it sets this False first, and the
# clock offsets then fall back to the callback's clock.
MESSAGE_INFO = True


def _profile(reliability: str):
    return reliable_qos(RELIABLE_DEPTH) if reliability == 'reliable' else sensor_qos()


class ImageSubscriptions:
    """One image subscription per camera; ``subs`` is kept current when one is made anew."""

    def __init__(self, node, kind, topics, callback, mode: str, intake=None):
        self.node, self.kind, self.callback, self.mode = node, kind, callback, mode
        self.intake = intake
        start = 'reliable' if mode == 'reliable' else 'best_effort'
        self.subs = [
            node.create_subscription(kind, t, self._taking(i), _profile(start),
                                     qos_overriding_options=QoSOverridingOptions
                                     .with_default_policies())
            for i, t in enumerate(topics)
        ]
        overrides = getattr(node, '_parameter_overrides', {})
        self.fixed = [f'qos_overrides.{s.topic_name}.subscription.reliability' in overrides
                      for s in self.subs]
        self.reliability = [self._reliability_of(s) for s in self.subs]
        # per camera: the subscription being replaced, kept one check period so that no image is
        # lost while the new one is matched, and the stamps delivered meanwhile (both get them)
        self._retiring: dict[int, tuple] = {}
        self._publish_state()
        self.timer = (node.create_timer(CHECK_PERIOD_S, self.adapt,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))
                      if mode == 'auto' else None)

    def _taking(self, i: int):
        # Two arguments: rclpy then hands over the MessageInfo, whose received_timestamp is when
        # DDS got the image. A reliable subscription queues images while the executor is busy, so
        # the callback's own clock would read that wait as the camera's clock running late.
        if not MESSAGE_INFO:
            return lambda msg: self._deliver(i, msg, None)
        return lambda msg, info: self._deliver(i, msg, info)

    def _deliver(self, i: int, msg, info) -> None:
        overlap = self._retiring.get(i)
        if overlap is not None:  # two subscriptions: each image once
            stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
            if stamp in overlap[1]:
                return
            overlap[1].append(stamp)
        self.callback(i, msg, info)

    @staticmethod
    def _reliability_of(sub) -> str:
        return ('reliable' if sub.qos_profile.reliability == ReliabilityPolicy.RELIABLE
                else 'best_effort')

    def _publish_state(self) -> None:
        if self.intake is not None:
            self.intake.reliability[:] = self.reliability

    def wanted(self, i: int) -> str:
        """Return the reliability camera ``i`` should have now, from its publishers' offers."""
        offers = [p.qos_profile.reliability
                  for p in self.node.get_publishers_info_by_topic(self.subs[i].topic_name)]
        if not offers:
            return self.reliability[i]  # nobody to match yet: keep what reaches anyone
        return ('reliable' if all(r == ReliabilityPolicy.RELIABLE for r in offers)
                else 'best_effort')

    def adapt(self) -> None:
        """Make each subscription whose publishers changed their offer anew (auto mode)."""
        for i, (old, _) in list(self._retiring.items()):  # the new one has had a period to match
            del self._retiring[i]
            self.node.destroy_subscription(old)
        for i, sub in enumerate(self.subs):
            if self.fixed[i]:
                continue
            want = self.wanted(i)
            if want == self.reliability[i]:
                continue
            # The qos_overrides parameters were declared with the first profile: the new one is
            # made without them (the user set none for reliability on this topic).
            topic = sub.topic_name
            self._retiring[i] = (sub, collections.deque(maxlen=64))
            new = self.node.create_subscription(self.kind, topic, self._taking(i),
                                                _profile(want))
            self.subs[i] = new
            self.reliability[i] = want
            self._publish_state()
            log_safely(self.node.get_logger(), 'info',
                       f'{topic}: every publisher offers reliable; subscribing reliable '
                       f'(depth {RELIABLE_DEPTH}), which loses fewest frames'
                       if want == 'reliable' else
                       f'{topic}: a publisher offers best effort; subscribing best '
                       'effort, the only way to receive it')
