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
estimator: synchronised silhouettes -> avatar pose by annealing -> sensor_msgs/JointState.

A thin rclpy shell around ROS-free pieces of ``pipeline``: SetAssembler, EstimationStage (the step
process-bag runs too), Health, EstimationReport, BodyFitJob, IntrinsicsGate.

Topics
  in   ``silhouettes/<camera>`` (parameter ``silhouette_topic``), sensor_msgs/Image mono8 (non-zero
       = person) at the working ``resolution``, reliable by default (``qos_overrides.<topic>.
       subscription.reliability``). A set is the cameras' images with *identical* stamps.
  in   ``<camera>/camera_info`` (``intrinsics_source``); estimation waits for every camera's.
  in   ``edges/<camera>`` (``edge_topic``) while ``edge_weight`` > 0: mono8 edge maps, by stamp.
  out  ``joint_states`` (JointState): the avatar's URDF joints, m / rad, ``world_frame``.
  out  ``~/residual`` (Float64): 1 - IoU, pooled; ``~/residual_context``: the cameras it pools.
  out  ``~/keypoints``, visualization_msgs/MarkerArray: keypoint spheres and a skeleton line list.
  out  ``~/residual_image``, rgb8: observed vs rendered silhouettes, tiled; only while subscribed.
  out  ``robot_description`` (String, transient local): the URDF of the body in use.
  out  ``/tf`` (``publish_tf``, default false): the avatar's links from its forward kinematics.
  out  ``/diagnostics``: rates, sets by outcome, bad input, time per frame, residual, causes of
       failure, the intrinsics, the body fit and the shard (``shard``: one of n estimators).
Services (std_srvs/Trigger)
  ``~/reset``: forget the tracking state; the next frame starts from the silhouettes alone.
  ``~/fit_body``: fit the body on the next sets, beside the estimation; it answers at once.

Parameters: ``config/estimator.yaml`` (which change at run time); a bad value fails at start-up
naming it and its range. Outputs carry their set's stamp. Threads: callbacks check and match;
one worker serves a drop-oldest queue of sets (``frame_policy``); a body fit has its own thread.
"""

from __future__ import annotations

import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.qos_overriding_options import QoSOverridingOptions
from sensor_msgs.msg import Image, JointState
from silpose_ros.core import images
from silpose_ros.core.avatar import AvatarError, AvatarModel
from silpose_ros.core.estimator import PoseEstimator
from silpose_ros.core.stamps import stamp_to_ns
from silpose_ros.pipeline import estimation, health, params, shard
from silpose_ros.pipeline.body_fit_job import BodyFitJob, FitSettings
from silpose_ros.pipeline.estimation_report import EstimationReport, SetWorker, startup_text
from silpose_ros.pipeline.params import ParameterError
from silpose_ros.pipeline.sets import SetAssembler
from silpose_ros.ros import messages, parameters
from silpose_ros.ros.camera_info import CameraInfoInput
from silpose_ros.ros.common import (
    diagnostic_array, health_timers, log_safely, reliable_qos, run_node, silent_topic_details,
    ThrottledWarnings,
)
from silpose_ros.ros.edge_topics import EdgeSubscriptions
from silpose_ros.ros.tf_publish import link_tf_listener
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray


NODE_NAME = 'estimator'
# A set whose stamp is this much older than the last one is a restart (a bag played again, a clock
# reset), not a late set: the node starts over instead of refusing every later set.
TIME_JUMP_BACK_S = 1.0
RESET_TEXT = 'tracking state dropped; the next frame starts from the silhouettes alone'


class EstimatorNode(ThrottledWarnings, Node):

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        try:
            self._declare_and_read_parameters()
            self._stage = estimation.EstimationStage(
                PoseEstimator(self._rig, self._model, self._config), self._values['min_cameras'])
        except Exception:
            super().destroy_node()  # do not leave a half-built node in the graph
            raise
        if self._stage.estimator.turned_round_problem:
            self.get_logger().warning(self._stage.estimator.turned_round_problem)
        v, names = self._values, [c.name for c in self._cameras]
        self._shard = shard.Shard(v['shard'])  # which sets are this estimator's (scale-out)
        self._lock = threading.Lock()
        self._cond = threading.Condition(self._lock)
        self._listeners, self._warned = [], {}
        self._report = EstimationReport(
            names, health.Health(names, v['silent_timeout'], times_kept=100),
            SetAssembler(len(names), v['queue_size'], TIME_JUMP_BACK_S), self._lock)
        self._health = self._report.health
        log = lambda level, text: log_safely(self.get_logger(), level, text)  # noqa: E731
        self._worker = SetWorker(self._stage, self._cond, self._health, self._process,
                                 self._failed, log, self._work_loop)
        self._fit = BodyFitJob(self._rig, log, self._publish_urdf)
        self._info = CameraInfoInput(self, self._rig, v)  # intrinsics from camera_info
        self._subs = [self.create_subscription(
            Image, v['silhouette_topic'].format(camera=name),
            lambda msg, i=i: self._on_silhouette(i, msg), reliable_qos(),
            qos_overriding_options=QoSOverridingOptions.with_default_policies())
            for i, name in enumerate(names)]
        self._edges = EdgeSubscriptions(self, v, names, lambda: self._stage.config.resolution)
        self._joint_pub = self.create_publisher(JointState, 'joint_states', reliable_qos())
        self._residual_pub = self.create_publisher(Float64, '~/residual', reliable_qos())
        self._context_pub = self.create_publisher(DiagnosticArray, '~/residual_context', 10)
        self._marker_pub = self.create_publisher(MarkerArray, '~/keypoints', reliable_qos())
        self._image_pub = self.create_publisher(Image, '~/residual_image', reliable_qos(depth=2))
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._reset_srv = self.create_service(Trigger, '~/reset', self._on_reset)
        self._fit_srv = self.create_service(Trigger, '~/fit_body', self._on_fit_body)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._urdf_pub = (self.create_publisher(String, 'robot_description', latched)
                          if v['publish_robot_description'] else None)
        self._publish_urdf(self._model)
        self._health_timers = health_timers(self, v, self._on_diagnostics, self._on_watchdog)
        if v['publish_tf']:  # installs without robot_state_publisher
            self._listeners.append(link_tf_listener(self, lambda: self._model, v['world_frame']))
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self._worker.start()
        parameters.warn_unknown_overrides(self, NODE_NAME)
        self.get_logger().info(startup_text(names, v, self._stage.config, self._model.dof))

    # ------------------------------------------------------------------------ parameters
    def _declare_and_read_parameters(self):
        """Declare and read every parameter of the schema (pipeline.params); a bad one is named."""
        rig_file, names, self._rig = parameters.declare_rig(self, NODE_NAME)
        self._cameras = list(self._rig.cameras)
        values = parameters.declare_all(self, NODE_NAME, {'rig_file': rig_file, 'cameras': names})
        try:
            self._model = AvatarModel.load(
                values['avatar_file'] or None, height=values['body_height'] or None)
        except AvatarError as exc:
            raise ParameterError(f"parameter 'avatar_file': {exc}") from None
        self._values = values  # frame_policy and publish_residual_image follow run-time changes
        self._config = params.estimator_config(values)

    def _validate_parameters(self, changed) -> SetParametersResult:
        reason = parameters.check_changes(NODE_NAME, changed)
        if not reason:  # the changes with the rest: e.g. restarts <= heading_candidates
            try:
                params.estimator_config({**self._values, **{p.name: p.value for p in changed}})
            except ParameterError as exc:
                reason = str(exc)
        return SetParametersResult(successful=not reason, reason=reason)

    def _apply_parameters(self, changed) -> None:
        known = params.for_node(NODE_NAME)
        updates = {p.name: p.value for p in changed if p.name in known}
        with self._lock:
            self._values.update(updates)
            for core_class in ('AnnealConfig', 'EstimatorConfig'):
                self._worker.pending.update(params.core_fields(NODE_NAME, updates, core_class))
        self._edges.follow(self._values['edge_weight'])  # edge maps subscribed while > 0
        changes = ', '.join(f'{p.name}={p.value}' for p in changed)
        self.get_logger().info(f'parameters changed ({changes}); effective from the next frame')

    def add_result_listener(self, fn) -> None:
        """Call ``fn(stamp_ns, estimate or None for no person, frame_seconds)`` after each set."""
        self._listeners.append(fn)

    @property
    def estimator(self) -> PoseEstimator:
        return self._stage.estimator

    @property
    def joint_names(self) -> list[str]:
        return list(self._model.joint_names)

    def counters(self) -> dict:
        return {**self._report.counters(), **self._edges.counters()}

    # ----------------------------------------------------------------------------------- input
    def _on_silhouette(self, i: int, msg: Image) -> None:
        if not self._info.admit(self._health):  # estimation waits for every camera's intrinsics
            return
        topic = self._subs[i].topic_name
        bad = self._report.check_silhouette(
            i, topic, msg.encoding, msg.width, msg.height, self._stage.config.resolution)
        if bad:
            self._warn_every(bad[0], 10.0, bad[1])
            return
        ns = stamp_to_ns(msg.header.stamp)
        with self._cond:
            complete, stale = self._report.assemble(i, ns, msg, topic)
            if complete is not None and self._shard.owns(ns):  # else another shard's
                self._worker.put(*complete, self._values['frame_policy'])
        if stale:
            self._warn_every(('stamp', topic), 10.0, stale)

    def _on_reset(self, request, response):
        self._worker.request_reset()
        response.success, response.message = True, RESET_TEXT
        self.get_logger().info(RESET_TEXT)
        return response

    def _on_fit_body(self, request, response):
        response.success, response.message = self._fit.start(
            self._model, self._stage.config, FitSettings.from_values(self._values))
        return response

    def _publish_urdf(self, model) -> None:
        if self._urdf_pub is not None:
            self._urdf_pub.publish(String(data=model.to_urdf()))

    # ----------------------------------------------------------------------------------- worker
    def _work_loop(self) -> None:
        self._worker.serve()

    def _failed(self, ns: int, cause: str, detail: str) -> None:
        self._report.failed(cause, detail)
        self._warn_every(
            ('worker', cause), 5.0, f'set at {ns * 1e-9:.3f} s failed: {detail}', level='error')

    def _process(self, ns: int, msgs) -> None:
        t0, rig = time.perf_counter(), self._info.gate.new_rig()  # once: camera_info's intrinsics
        if rig is not None:
            self._rig = self._fit.rig = rig
            self._stage.estimator = PoseEstimator(rig, self._model, self._stage.config)
        masks = [None if m.width == 0 else images.image_msg_to_array(m) != 0 for m in msgs]
        self._model = self._fit.on_set(self._stage, ns, masks) or self._model  # a fitted body
        want_image = (self._values['publish_residual_image']
                      and self._image_pub.get_subscription_count() > 0)
        r = self._edges.estimate(self._stage, ns, masks, want_image)  # with its edge maps, if any
        if r.status == estimation.NO_PERSON:
            self._report.no_person(r.detail)
            self._warn_every(
                'missing', 10.0, f'set at {ns * 1e-9:.3f} s: {r.detail}; no pose published')
            for fn in list(self._listeners):
                fn(ns, None, 0.0)
            return
        if not r.ok:
            self._failed(ns, r.cause, r.detail)
            return
        stamp, frame = msgs[0].header.stamp, self._values['world_frame']
        self._joint_pub.publish(
            messages.joint_state_msg(self._model.joint_names, r.pose, stamp, frame))
        self._residual_pub.publish(Float64(data=r.residual))
        self._context_pub.publish(  # what the residual pools: all cameras, or degraded
            diagnostic_array([estimation.residual_context(r, self._report.cameras)], stamp))
        if self._marker_pub.get_subscription_count() > 0:
            self._marker_pub.publish(messages.keypoint_markers_msg(
                self._model.keypoint_names, r.keypoints, stamp, frame))
        if r.residual_image is not None:
            img = messages.array_to_image_msg(r.residual_image, 'rgb8')
            img.header.stamp, img.header.frame_id = stamp, frame
            self._image_pub.publish(img)
        dt = time.perf_counter() - t0
        now_ns = self.get_clock().now().nanoseconds  # sim time before the first /clock: 0
        latency = (now_ns - ns) * 1e-9 if now_ns > 0 else float('nan')
        self._report.estimated(dt, r.residual, latency, r.evaluations, r.seconds, r.missing,
                               r.fresh_search)
        for fn in list(self._listeners):
            fn(ns, r, dt)

    def _on_watchdog(self) -> None:
        silent = self._health.silent()
        if not silent:
            return
        details = [silent_topic_details(self, self._subs[i], 'sensor_msgs/msg/Image')
                   for i in silent]
        self._warn_every(
            'silent', 10.0, f"no silhouettes for {self._values['silent_timeout']:g} s on: "
            f'{", ".join(self._subs[i].topic_name for i in silent)} | ' + ' | '.join(details))

    def diagnostic_statuses(self) -> list[health.Status]:
        n, mode = self.get_name(), self._stage.config.mode
        return [*self._report.statuses(n, mode, self._values['frame_policy']),
                self._fit.status(n), self._info.status(n), self._shard.status(n),
                *self._edges.statuses(n, self._stage.config.edge_weight)]

    def _on_diagnostics(self) -> None:
        self._diag_pub.publish(
            diagnostic_array(self.diagnostic_statuses(), self.get_clock().now().to_msg()))

    def destroy_node(self):
        self._worker.stop(timeout=10.0)
        self._fit.stop()
        return super().destroy_node()


def main(args=None):
    return run_node(EstimatorNode, NODE_NAME, args)


if __name__ == '__main__':
    raise SystemExit(main())
