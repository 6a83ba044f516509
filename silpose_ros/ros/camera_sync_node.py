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
camera_sync: N camera image streams -> synchronised silhouettes.

Background-subtracted, rectified, downscaled. A thin rclpy shell around ROS-free pieces of
``pipeline``: sets, silhouettes (the step process-bag runs too), intrinsics, health, sync_report.

Topics (README "ROS interfaces" has them all)
  in   ``<image_topic with {camera}>`` (default ``<camera>/image_raw``), sensor_msgs/Image, or
       ``<image_topic>/compressed`` (CompressedImage, ``image_transport: compressed``); QoS by
       ``image_qos`` (best effort; auto: reliable while every publisher is; ``ros/image_qos.py``).
  in   ``<camera>/camera_info`` (``intrinsics_source``); silhouettes wait for every camera's.
  out  ``silhouettes/<camera>``, Image mono8 0/255, reliable; a set's cameras share its stamp,
       ``frame_id`` ``<camera>_optical_frame``; a camera left out of a set gets a 0x0 image.
  out  ``silhouettes/<camera>/camera_info``: the rectified, downscaled intrinsics, same stamp.
  out  ``edges/<camera>`` (``edge_topic``): mono8 edge maps while subscribed; silhouette's header.
  out  ``/tf_static`` (transient local): ``world_frame -> <camera>_optical_frame``; needs tf2_msgs.
  out  ``/diagnostics``: rates, sets published and dropped by reason, time per set, background
       and intrinsics state; one entry per cause of failure (:mod:`...pipeline.sync_report`).
Service ``~/capture_background`` (Trigger): learn the background from the next
``background_frames`` sets (answers at once; no silhouettes until one exists, an old one stays).

Threads: image callbacks check headers and feed the synchroniser; a drop-oldest queue of sets
for one worker, which decodes, etc. the cameras on a small thread pool.
"""

from __future__ import annotations

import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos_overriding_options import QoSOverridingOptions
from sensor_msgs.msg import CompressedImage, Image
from silpose_ros.core import images
from silpose_ros.core.background import BackgroundError, warm_up
from silpose_ros.core.cameras import parse_resolution
from silpose_ros.core.stamps import stamp_to_ns
from silpose_ros.pipeline import health, params, sync_report
from silpose_ros.pipeline.params import ParameterError
from silpose_ros.pipeline.silhouettes import decode_message, SilhouetteStage
from silpose_ros.pipeline.sync_input import SetIntake
from silpose_ros.ros import messages, parameters
from silpose_ros.ros.camera_info import CameraInfoInput, info_msg, info_publishers
from silpose_ros.ros.common import (
    diagnostic_array, health_timers, log_safely, reliable_qos, run_node, silent_topic_details,
    ThrottledWarnings,
)
from silpose_ros.ros.edge_topics import EdgePublishers
from silpose_ros.ros.image_qos import ImageSubscriptions
from silpose_ros.ros.tf_publish import publish_camera_frames
from std_srvs.srv import Trigger


NODE_NAME = 'camera_sync'


class CameraSyncNode(ThrottledWarnings, Node):

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        try:
            self._declare_and_read_parameters()
        except Exception:
            super().destroy_node()  # do not leave a half-built node in the graph
            raise
        v, names = self._values, [c.name for c in self._cameras]
        self._lock = threading.Lock()  # synchroniser, work queue, counters
        self._cond = threading.Condition(self._lock)
        self._health = health.Health(names, v['silent_timeout'])
        self._intake = SetIntake(names, v['queue_size'], v['slop'], v['missing_timeout'],
                                 v['min_cameras'], v['worker_queue'], self._health,
                                 v['max_clock_offset'])
        self._sync, self._work = self._intake.sync, self._intake.work  # the work is drop-oldest
        self._stop = False
        self._stage = SilhouetteStage(self._cameras, (self._width, self._height), self._bg_params,
                                      v['background_scale'], threads=v['workers'])
        self._bad = {cause: [0] * len(names) for cause in ('unsupported_encoding', 'wrong_size')}
        self._warned: dict = {}
        self._info = CameraInfoInput(self, self._rig, v)  # intrinsics from camera_info
        if v['background_dir'] and self._info.gate.ready:
            try:
                self._stage.load(v['background_dir'])
            except BackgroundError as exc:
                self._stage.close()
                super().destroy_node()
                raise ValueError(f"parameter 'background_dir': {exc}") from None
        qos = QoSOverridingOptions.with_default_policies  # the qos_overrides.<topic>.* parameters
        self._pubs = [self.create_publisher(Image, v['silhouette_topic'].format(camera=n),
                                            reliable_qos(), qos_overriding_options=qos())
                      for n in names]
        self._info_pubs = info_publishers(self, v['silhouette_topic'], names)
        self._edges = EdgePublishers(self, v['edge_topic'], names, self._health)
        self._compressed = v['image_transport'] == 'compressed'
        kind, tail = (CompressedImage, '/compressed') if self._compressed else (Image, '')
        self._images = ImageSubscriptions(self, kind, [v['image_topic'].format(camera=n) + tail
                                                       for n in names], self._on_image,
                                          v['image_qos'], self._intake)
        self._subs = self._images.subs
        self._watchdog = sync_report.Watchdog([s.topic_name for s in self._subs], v['slop'])
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._srv = self.create_service(Trigger, '~/capture_background',
                                        self._on_capture_background)
        self._health_timers = health_timers(self, v, self._on_diagnostics, self._on_watchdog)
        self._tf = (publish_camera_frames(self, self._cameras, v['world_frame'])
                    if v['publish_camera_tf'] else None)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self._stage.force_background = bool(v['background_force'])
        if v['learn_background_on_start']:
            self._start_capture()
        self._worker = threading.Thread(target=self._work_loop, name='camera_sync_worker',
                                        daemon=True)
        self._worker.start()
        parameters.warn_unknown_overrides(self, NODE_NAME)
        self.get_logger().info(sync_report.startup_text(v, self._stage, names))

    # ----------------------------------------------------------------------------------- params
    def _declare_and_read_parameters(self):
        """
        Declare every parameter from the schema (silpose_ros.pipeline.params) and read it.

        ``self._values`` holds them all (live changes update it); a bad value names the parameter.
        """
        rig_file, names, self._rig = parameters.declare_rig(self, NODE_NAME)
        self._cameras = list(self._rig.cameras)
        self._values = parameters.declare_all(self, NODE_NAME,
                                              {'rig_file': rig_file, 'cameras': names})
        self._width, self._height = parse_resolution(self._values['resolution'])
        self._bg_params = params.background_params(self._values)

    def _validate_parameters(self, changed) -> SetParametersResult:
        reason = parameters.check_changes(NODE_NAME, changed)
        if not reason:
            try:  # the changes together with the rest: e.g. max_sigma may not fall below min_sigma
                params.background_params({**self._values, **{p.name: p.value for p in changed}})
            except ParameterError as exc:
                reason = str(exc)
        return SetParametersResult(successful=not reason, reason=reason)

    def _apply_parameters(self, changed) -> None:
        known = params.for_node(NODE_NAME)
        updates = {p.name: p.value for p in changed if p.name in known}
        with self._lock:
            self._values.update(updates)
            if params.core_fields(NODE_NAME, updates, 'BackgroundParams'):
                self._bg_params = params.background_params(self._values)
                # the stage applies them between sets, so a set never sees half-updated models
                self._stage.set_params(self._bg_params)
            self._stage.force_background = bool(self._values['background_force'])

    # ----------------------------------------------------------------------------------- input
    def _on_image(self, i: int, msg, info=None) -> None:
        self._health.received(i)
        if not self._info.admit(self._health):  # silhouettes wait for every camera's intrinsics
            return
        rig = self._info.gate.new_rig()  # once: the intrinsics camera_info gave
        if rig is not None:
            with self._lock:
                self._cameras = list(rig.cameras)
                self._stage.set_cameras(self._cameras, self._values['background_dir'])
        problem = None if self._compressed else self._stage.check_header(  # compressed: decoded
            i, msg.width, msg.height, msg.encoding)
        if problem is not None:
            cause, text = problem
            with self._lock:
                self._bad[cause][i] += 1
            self._warn_every((cause, i, msg.encoding), 30.0, f'{self._subs[i].topic_name}: {text}')
            return
        arrival_ns = self.get_clock().now().nanoseconds  # against the stamp: the clock offset
        with self._cond:
            if self._intake.add(i, stamp_to_ns(msg.header.stamp), msg, arrival_ns,
                                received_ns=(info or {}).get('received_timestamp')):
                self._cond.notify()

    # ----------------------------------------------------------------------------------- service
    def _on_capture_background(self, request, response):
        response.success, response.message = sync_report.capture_answer(
            self._start_capture(), self._stage.capture_progress())
        return response

    def _start_capture(self) -> int | None:
        n = int(self._values['background_frames'])
        if not self._stage.start_capture(n):
            return None
        self.get_logger().info(f'capturing the background from the next {n} synchronised sets')
        return n

    # ----------------------------------------------------------------------------------- worker
    def _work_loop(self) -> None:
        try:
            warm_up()
        except Exception as exc:  # noqa: BLE001 - only a slower first set if this fails
            log_safely(self.get_logger(), 'warning', f'background kernel warm-up failed: {exc}')
        while True:
            with self._cond:
                while not self._work and not self._stop:
                    self._cond.wait(0.5)
                if self._stop:
                    return
                s = self._work.popleft()
            try:
                self._process(s)
            except Exception as exc:  # noqa: BLE001 - the worker survives anything a set causes
                cause = type(exc).__name__
                corrupt = isinstance(exc, images.CorruptImage)  # a bad jpeg/png: drop the set
                self._health.count('corrupt_image' if corrupt else 'processing_error')
                self._health.error(cause, str(exc))
                self._warn_every(('worker', cause), 5.0, f'dropped a set: {exc}', level='error')

    def _process(self, s) -> None:
        t0, log = time.perf_counter(), self.get_logger()
        decode = lambda a: decode_message(*a, self._compressed)  # noqa: E731 - None: missing
        frames = self._stage.map(decode, zip(self._cameras, s.items))
        out = self._stage.process(frames)
        if out.captured:
            log.info(f'background ready: learnt from {out.captured} synchronised sets')
        if out.refused:
            self._health.count('background_refused')
            text = sync_report.refused_text(out.refused, self._stage.has_background)
            log_safely(log, 'warning', text)
        if out.silhouettes is None:
            self._health.count(out.reason)
            if self._stage.capture_progress() is None and not out.captured:
                text = sync_report.no_background_text(self.get_fully_qualified_name(), self._stage)
                self._warn_every('no_background', 10.0, text)
            return
        stamp = next(m for m in s.items if m is not None).header.stamp
        self._edges.publish(self._stage, frames, out.silhouettes, stamp)  # before the silhouettes
        for pub, ip, cam, sil in zip(self._pubs, self._info_pubs, self._cameras, out.silhouettes):
            msg = messages.mask_to_image_msg(sil)  # None: 0x0, the camera is missing from the set
            msg.header.stamp, msg.header.frame_id = stamp, cam.frame_id
            pub.publish(msg)
            ip.publish(info_msg(cam, self._width, self._height, stamp, cam.frame_id))
        self._health.count('sets_published')
        self._health.took(time.perf_counter() - t0)

    # ----------------------------------------------------------------------------------- watchdog
    def _on_watchdog(self) -> None:
        with self._lock:  # busy worker, images without a set, out-of-order stamps
            warnings = self._watchdog.check(self._health, self._sync.stats, self._intake)
        warnings += self._watchdog.silent(  # with what the graph knows of a silent topic
            self._health, lambda i: silent_topic_details(self, self._subs[i],
                                                         'sensor_msgs/msg/Image'))
        for key, text in warnings:
            self._warn_every(key, 10.0, text)

    # ----------------------------------------------------------------------------------- report
    @property
    def background_state(self) -> str:
        return self._stage.state

    def counters(self) -> dict:
        """Return the counters by name, as :func:`silpose_ros.pipeline.sync_report.counters`."""
        with self._lock:
            return sync_report.counters(self._stage, self._health, self._sync.stats, self._bad,
                                        self._intake)

    def diagnostic_statuses(self) -> list[health.Status]:
        """Return the /diagnostics entries of this report and start the next window."""
        w = self._health.take_window()
        return [*sync_report.statuses(self.get_name(), self._stage, self._health, w,
                                      self.counters()), self._info.status(self.get_name())]

    def _on_diagnostics(self) -> None:
        self._diag_pub.publish(diagnostic_array(self.diagnostic_statuses(),
                                                self.get_clock().now().to_msg()))

    # ----------------------------------------------------------------------------------- shutdown
    def destroy_node(self):
        with self._cond:
            self._stop = True
            self._cond.notify_all()
        if self._worker.is_alive():
            self._worker.join(timeout=5.0)
        self._stage.close()
        return super().destroy_node()


def main(args=None):
    return run_node(CameraSyncNode, NODE_NAME, args)


if __name__ == '__main__':
    raise SystemExit(main())
