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
camera_info for both nodes: the drivers' ``<camera>/camera_info`` in, the silhouettes' out.

:class:`CameraInfoInput` subscribes to ``camera_info_topic`` of every camera (best effort, so both
reliable drivers and bag replay reach it) and feeds :class:`silpose_ros.pipeline.intrinsics.
IntrinsicsGate`, which decides (``intrinsics_source``) whose intrinsics are used and what is
reported; each report is logged once. :func:`info_msg` builds the rectified, downscaled
sensor_msgs/CameraInfo camera_sync publishes beside each silhouette.
"""

from __future__ import annotations

from sensor_msgs.msg import CameraInfo
from silpose_ros.pipeline.intrinsics import IntrinsicsGate, rectified_info
from silpose_ros.ros.common import log_safely, reliable_qos, sensor_qos


WAITING = 'waiting_for_intrinsics'  # the counter of input dropped until every camera is known


class CameraInfoInput:
    """The camera_info subscriptions of one node and the gate they feed."""

    def __init__(self, node, rig, values: dict):
        self.gate = IntrinsicsGate(rig, values['intrinsics_source'],
                                   values['intrinsics_tolerance'])
        self._log = node.get_logger()
        names = rig.names
        self.subs = [
            node.create_subscription(
                CameraInfo, values['camera_info_topic'].format(camera=n),
                lambda msg, i=i: self._on_info(i, msg), sensor_qos())
            for i, n in enumerate(names)
        ]
        missing = self.gate.missing()
        if missing:
            log_safely(self._log, 'info', 'waiting for camera_info (intrinsics) of: '
                       + ', '.join(f'{n} on {self.subs[names.index(n)].topic_name}'
                                   for n in missing))

    def _on_info(self, i: int, msg: CameraInfo) -> None:
        was_ready = self.gate.ready
        for text in self.gate.offer(i, msg):
            log_safely(self._log, 'warning', text)
        if not was_ready and self.gate.ready:
            log_safely(self._log, 'info', 'every camera has its intrinsics; starting')

    def admit(self, hl) -> bool:
        """Whether input may go on: False (counted in ``hl``) while a camera has no intrinsics."""
        if self.gate.ready:
            return True
        hl.count(WAITING)
        return False

    def status(self, node_name: str):
        return self.gate.status(node_name)


def info_publishers(node, silhouette_topic: str, names) -> list:
    """Return the ``<silhouette topic>/camera_info`` publishers, one per camera (reliable)."""
    return [node.create_publisher(CameraInfo, silhouette_topic.format(camera=n) + '/camera_info',
                                  reliable_qos()) for n in names]


def info_msg(cam, width: int, height: int, stamp, frame_id: str) -> CameraInfo:
    """Return the CameraInfo of ``cam``'s rectified silhouettes at ``width`` x ``height``."""
    f = rectified_info(cam, width, height)
    msg = CameraInfo(width=f['width'], height=f['height'], distortion_model=f['distortion_model'],
                     d=f['d'], k=f['k'], r=f['r'], p=f['p'])
    msg.header.stamp, msg.header.frame_id = stamp, frame_id
    return msg
