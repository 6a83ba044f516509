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

A thin rclpy shell around ROS-free pieces: :class:`silpose_ros.pipeline.sets.SetAssembler`
(silhouettes of one stamp), :class:`silpose_ros.pipeline.estimation.EstimationStage` (the per-set
step ``silpose process-bag`` runs too) and :class:`silpose_ros.pipeline.health.Health`
(diagnostics). The node translates messages and parameters.

Topics
  in   ``silhouettes/<camera>`` (pattern: parameter ``silhouette_topic``), sensor_msgs/Image mono8
  (non-zero =
       person) at the working ``resolution``, reliable by default (change it with the parameters
       ``qos_overrides.<topic>.subscription.reliability``, e.g. best_effort for sensor-data
       publishers). A set is the cameras' images with *identical* ``header.stamp``, as camera_sync
       publishes them.
  out  ``joint_states``, sensor_msgs/JointState: names = the avatar's URDF joints
  (urdf/silpose_avatar.urdf),
       positions in m / rad, velocity and effort empty, ``header.stamp`` = the set's stamp,
       ``frame_id`` = ``world_frame``.
  out  ``~/residual``, std_msgs/Float64: the silhouette residual (1 - IoU, pooled over the cameras)
  of the pose. out  ``~/keypoints``, visualization_msgs/MarkerArray in ``world_frame``: one sphere
  per keypoint (``ns`` = the
       keypoint's name) and a LINE_LIST skeleton (``ns`` = ``skeleton``).
  out  ``~/residual_image``, sensor_msgs/Image rgb8: per camera, observed vs rendered silhouette
  (the paper's
       Fig. 1(d): grey overlap, red observed only, blue avatar only), cameras tiled left to right;
       only computed while someone subscribes.
  out  ``/diagnostics``, diagnostic_msgs/DiagnosticArray: input rates, sets estimated / skipped /
  incomplete,
       bad input by kind, time per frame, evaluations per second, last residual; one entry per
       cause of failure, with its last example.
Service
  ``~/reset`` (std_srvs/Trigger): forget the tracking state; the next frame starts from the
  silhouettes alone.

Parameters: see ``config/estimator.yaml``. ``nover``, ``nlimit``, ``cooling``,
``start_temperature``, ``seed``, ``mode``, ``restarts``, ``tracking_start_temperature``,
``tracking_step_scale``, ``frame_policy`` and ``publish_residual_image`` change at run time
(``ros2 param set``) and apply from the next frame; the others are read-only. Bad values fail at
start-up with a message that names the parameter and the allowed range.

Time: every output carries the stamp of the set it was computed from, so ``use_sim_time`` with a
bag played with ``--clock`` works; diagnostics and the silent-camera watchdog run on a steady
clock, so they keep reporting when the (simulated) clock stands still.

Threads: subscription callbacks only check the header fields and match stamps; a complete set goes
into a drop-oldest queue (``frame_policy: latest`` keeps one, counting the sets it replaces as
skipped; ``all`` keeps every set in order, for replay) served by one worker thread, which runs the
estimation and publishes.
"""

from __future__ import annotations

import collections
import math
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos_overriding_options import QoSOverridingOptions
from sensor_msgs.msg import Image, JointState
from silpose_ros.core import images
from silpose_ros.core.avatar import AvatarError, AvatarModel
from silpose_ros.core.estimator import PoseEstimator
from silpose_ros.core.stamps import stamp_to_ns
from silpose_ros.pipeline import estimation, health, params
from silpose_ros.pipeline.params import ParameterError
from silpose_ros.pipeline.sets import DUPLICATE, OUT_OF_ORDER, SetAssembler
from silpose_ros.ros import messages, parameters
from silpose_ros.ros.common import (
    diagnostic_array,
    log_safely,
    reliable_qos,
    run_node,
    silent_topic_details,
    ThrottledWarnings,
)
from std_msgs.msg import Float64
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray


NODE_NAME = 'estimator'
FRAME_POLICIES = params.FRAME_POLICIES
# 'all' keeps every set for replay; this bound only stops a runaway producer from eating the
# memory.
ALL_POLICY_LIMIT = 1000
# A set whose stamp is this much older than the last one is a restart (a bag played again, a clock
# reset), not a late set: the node starts over instead of refusing every later set.
TIME_JUMP_BACK_S = 1.0
SILHOUETTE_ENCODINGS = ('mono8', '8UC1')


class EstimatorNode(ThrottledWarnings, Node):

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        try:
            self._declare_and_read_parameters()
            self._stage = estimation.EstimationStage(
                PoseEstimator(self._rig, self._model, self._config)
            )
        except Exception:
            super().destroy_node()  # do not leave a half-built node in the graph
            raise
        if self._stage.estimator.turned_round_problem:
            self.get_logger().warning(self._stage.estimator.turned_round_problem)
        n = len(self._cameras)
        self._lock = threading.Lock()
        self._cond = threading.Condition(self._lock)
        self._pending: dict = {}  # parameter changes for the worker, applied between frames
        self._reset_requested = False
        self._stop = False
        self._sets = SetAssembler(n, self._queue_size, TIME_JUMP_BACK_S)
        self._work: collections.deque = collections.deque()
        self._listeners = []
        self._warned: dict = {}
        self._health = health.Health(
            [c.name for c in self._cameras], self._silent_timeout, times_kept=100
        )
        self._bad = {'unsupported_encoding': [0] * n, 'wrong_size': [0] * n}
        self._evals_per_s: collections.deque = collections.deque(maxlen=100)
        self._last_residual = float('nan')
        self._last_latency = float('nan')
        self._last_error = ''

        self._subs = []
        for i, cam in enumerate(self._cameras):
            self._subs.append(
                self.create_subscription(
                    Image,
                    self._sil_pattern.format(camera=cam.name),
                    lambda msg, i=i: self._on_silhouette(i, msg),
                    reliable_qos(),
                    qos_overriding_options=QoSOverridingOptions.with_default_policies(),
                )
            )
        self._joint_pub = self.create_publisher(JointState, 'joint_states', reliable_qos())
        self._residual_pub = self.create_publisher(Float64, '~/residual', reliable_qos())
        self._marker_pub = self.create_publisher(MarkerArray, '~/keypoints', reliable_qos())
        self._image_pub = self.create_publisher(Image, '~/residual_image', reliable_qos(depth=2))
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._reset_srv = self.create_service(Trigger, '~/reset', self._on_reset)
        # Steady clock: with use_sim_time and a paused bag the ROS clock stands still, the node's
        # health does not.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._diag_timer = self.create_timer(self._diag_period, self._on_diagnostics, clock=steady)
        self._watch_timer = self.create_timer(
            min(1.0, self._silent_timeout / 2), self._on_watchdog, clock=steady
        )
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self._worker = threading.Thread(
            target=self._work_loop, name='estimator_worker', daemon=True
        )
        self._worker.start()
        parameters.warn_unknown_overrides(self, NODE_NAME)
        a = self._config.anneal
        self.get_logger().info(
            f"cameras {', '.join(c.name for c in self._cameras)} on '{self._sil_pattern}' at "
            f'{self._config.resolution[0]}x{self._config.resolution[1]}; mode '
            f'{self._config.mode}, nover {a.nover:g}, '
            f'nlimit {a.nlimit:g}, {self._model.dof} DOF; frame policy {self._frame_policy}; '
            f"publishing joint_states in '{self._world_frame}'"
        )

    # -----------------------------------------------------------------------------------
    # parameters
    def _declare_and_read_parameters(self):
        """
        Every parameter from the schema (silpose_ros.pipeline.params).

        a bad value names the parameter.
        """
        rig_file, names, self._rig = parameters.declare_rig(self, NODE_NAME)
        self._cameras = list(self._rig.cameras)
        values = parameters.declare_all(self, NODE_NAME, {'rig_file': rig_file, 'cameras': names})
        try:
            self._model = AvatarModel.load(
                values['avatar_file'] or None, height=values['body_height'] or None
            )
        except AvatarError as exc:
            raise ParameterError(f"parameter 'avatar_file': {exc}") from None
        self._values = values
        self._world_frame = values['world_frame']
        self._sil_pattern = values['silhouette_topic']
        self._queue_size = values['queue_size']
        self._silent_timeout = values['silent_timeout']
        self._diag_period = values['diagnostics_period']
        self._frame_policy = values['frame_policy']
        self._publish_image = values['publish_residual_image']
        self._config = params.estimator_config(values)

    def _validate_parameters(self, changed) -> SetParametersResult:
        reason = parameters.check_changes(NODE_NAME, changed)
        if not reason:
            # the changes together with the rest: e.g. restarts may not exceed heading_candidates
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
                self._pending.update(params.core_fields(NODE_NAME, updates, core_class))
            self._frame_policy = self._values['frame_policy']
            self._publish_image = bool(self._values['publish_residual_image'])
        changes = ', '.join(f'{p.name}={p.value}' for p in changed)
        self.get_logger().info(f'parameters changed ({changes}); effective from the next frame')

    # ----------------------------------------------------------------------------------- helpers
    def add_result_listener(self, fn) -> None:
        """
        Call ``fn(stamp_ns, estimate, frame_seconds)`` after each set, on the worker thread.

        ``estimate`` is None when the set held no person (used by ``silpose demo`` to report
        timing; the poses themselves it takes from joint_states).
        """
        self._listeners.append(fn)

    @property
    def estimator(self) -> PoseEstimator:
        return self._stage.estimator

    @property
    def joint_names(self) -> list[str]:
        return list(self._model.joint_names)

    def counters(self) -> dict:
        names = [c.name for c in self._cameras]
        t = self._health.totals
        times = self._health.times()
        with self._lock:
            return {
                'received': dict(zip(names, self._health.received_counts())),
                **{k: dict(zip(names, v)) for k, v in self._bad.items()},
                'out_of_order': dict(zip(names, self._sets.refused[OUT_OF_ORDER])),
                'duplicate': dict(
                    zip(
                        names,
                        [
                            a + b
                            for a, b in zip(self._sets.refused[DUPLICATE], self._sets.replaced)
                        ],
                    )
                ),
                'missing_from_incomplete_sets': dict(zip(names, self._sets.missing)),
                **{
                    k: t[k]
                    for k in (
                        'sets_complete',
                        'sets_incomplete',
                        'sets_skipped',
                        'sets_estimated',
                        'silhouette_missing',
                        'processing_errors',
                    )
                    if t[k]
                },
                'time_per_frame_ms': 1e3 * sum(times) / len(times) if times else float('nan'),
                'evaluations_per_second': (
                    sum(self._evals_per_s) / len(self._evals_per_s)
                    if self._evals_per_s
                    else float('nan')
                ),
                'last_residual': self._last_residual,
                'errors': self._health.errors(),
            }

    # ----------------------------------------------------------------------------------- input
    def _on_silhouette(self, i: int, msg: Image) -> None:
        topic = self._subs[i].topic_name
        w, h = self._config.resolution
        self._health.received(i)
        if msg.encoding not in SILHOUETTE_ENCODINGS:
            with self._lock:
                self._bad['unsupported_encoding'][i] += 1
            self._warn_every(
                ('encoding', topic, msg.encoding),
                10.0,
                f"{topic}: silhouettes must be mono8, got '{msg.encoding}'; skipping these images",
            )
            return
        if (msg.width, msg.height) != (w, h):
            with self._lock:
                self._bad['wrong_size'][i] += 1
            self._warn_every(
                ('size', topic),
                10.0,
                f"{topic}: silhouette is {msg.width}x{msg.height}, the parameter 'resolution' is "
                f'{w}x{h} (camera_sync and estimator must agree); skipping these images',
            )
            return
        ns = stamp_to_ns(msg.header.stamp)
        with self._cond:
            last = self._sets.last_ns
            out = self._sets.add(i, ns, msg)
            refused = self._sets.refused[out.refused][i] if out.refused else 0
            for lacking in out.incomplete:
                self._health.count('sets_incomplete')
                for k in lacking:
                    self._health.count(('missing', k))
            if out.complete is not None:
                self._queue(*out.complete)
        if out.refused:
            self._health.count('bad_stamp')
            self._warn_every(
                ('stamp', topic),
                10.0,
                f"{topic}: stamp {ns * 1e-9:.6f} s is not newer than the last set's "
                f'({last * 1e-9:.6f} s); {refused} such images so far, skipped',
            )

    def _queue(self, ns: int, msgs, restart: bool) -> None:
        """Queue a complete set for the worker (lock held); 'latest' keeps only the newest."""
        self._health.count('sets_complete')
        limit = 1 if self._frame_policy == 'latest' else ALL_POLICY_LIMIT
        while len(self._work) >= limit:
            self._work.popleft()
            self._health.count('sets_skipped')
        self._work.append((ns, msgs, restart))
        self._cond.notify()

    def _on_reset(self, request, response):
        with self._lock:
            self._reset_requested = True
        response.success = True
        response.message = (
            'tracking state dropped; the next frame starts from the silhouettes alone'
        )
        self.get_logger().info(response.message)
        return response

    # ----------------------------------------------------------------------------------- worker
    def _work_loop(self) -> None:
        try:
            from silpose_ros.core.estimator import warmup

            seconds = warmup()  # compile or load the kernels now rather than on the first frame
            if seconds > 2.0:  # a compile, not a cache load: say why the first pose was late
                self.get_logger().info(
                    f"compiled the estimator's kernels in {seconds:.0f} s (numba caches them on "
                    f'disk; later starts load them in well under a second)'
                )
        except Exception as exc:  # noqa: BLE001 - the first frame then pays for it, nothing worse
            log_safely(
                self.get_logger(),
                'warning',
                f'kernel warm-up failed, the first frame compiles them instead: {exc}',
            )
        while True:
            with self._cond:
                while not self._work and not self._stop:
                    self._cond.wait(0.5)
                if self._stop:
                    return
                ns, msgs, restart = self._work.popleft()
                pending, self._pending = self._pending, {}
                reset, self._reset_requested = self._reset_requested, False
            try:
                if pending:
                    self._stage.reconfigure(**pending)
                    self._config = self._stage.config
                if reset or restart:
                    self._stage.reset()
                    if restart:
                        self.get_logger().info(
                            f'stamps jumped back to {ns * 1e-9:.3f} s: starting over (tracking '
                            'state dropped)'
                        )
                self._process(ns, msgs)
            # the worker must survive anything a message or parameter causes
            except Exception as exc:  # noqa: BLE001
                self._failed(ns, type(exc).__name__, f'{type(exc).__name__}: {exc}')

    def _failed(self, ns: int, cause: str, detail: str) -> None:
        self._health.count('processing_errors')
        self._health.error(cause, detail)
        with self._lock:
            self._last_error = detail
        self._warn_every(
            ('worker', cause), 5.0, f'set at {ns * 1e-9:.3f} s failed: {detail}', level='error'
        )

    def _process(self, ns: int, msgs) -> None:
        t0 = time.perf_counter()
        masks = [images.image_msg_to_array(m) != 0 for m in msgs]
        want_image = self._publish_image and self._image_pub.get_subscription_count() > 0
        r = self._stage.estimate(masks, residual_image=want_image)
        if r.status == estimation.NO_PERSON:
            self._health.count('silhouette_missing')
            with self._lock:
                self._last_error = f'no person: {r.detail}'
            self._warn_every(
                'missing', 10.0, f'set at {ns * 1e-9:.3f} s: {r.detail}; no pose published'
            )
            for fn in list(self._listeners):
                fn(ns, None, 0.0)
            return
        if not r.ok:
            self._failed(ns, r.cause, r.detail)
            return
        stamp = msgs[0].header.stamp
        self._joint_pub.publish(
            messages.joint_state_msg(self._model.joint_names, r.pose, stamp, self._world_frame)
        )
        self._residual_pub.publish(Float64(data=r.residual))
        if self._marker_pub.get_subscription_count() > 0:
            self._marker_pub.publish(
                messages.keypoint_markers_msg(
                    self._model.keypoint_names, r.keypoints, stamp, self._world_frame
                )
            )
        if r.residual_image is not None:
            img = messages.array_to_image_msg(r.residual_image, 'rgb8')
            img.header.stamp = stamp
            img.header.frame_id = self._world_frame
            self._image_pub.publish(img)
        dt = time.perf_counter() - t0
        now_ns = self.get_clock().now().nanoseconds
        latency = (
            (now_ns - ns) * 1e-9 if now_ns > 0 else float('nan')
        )  # sim time before the first /clock: 0
        self._health.count('sets_estimated')
        self._health.took(dt)
        with self._lock:
            if r.seconds > 0:
                self._evals_per_s.append(r.evaluations / r.seconds)
            self._last_residual = r.residual
            self._last_latency = latency
            self._last_error = ''
        for fn in list(self._listeners):
            fn(ns, r, dt)

    # ----------------------------------------------------------------------------------- watchdog
    def _on_watchdog(self) -> None:
        silent = self._health.silent()
        if not silent:
            return
        details = [
            silent_topic_details(self, self._subs[i], 'sensor_msgs/msg/Image') for i in silent
        ]
        self._warn_every(
            'silent',
            10.0,
            f'no silhouettes for {self._silent_timeout:g} s on: '
            f'{", ".join(self._subs[i].topic_name for i in silent)} | ' + ' | '.join(details),
        )

    # -----------------------------------------------------------------------------------
    # diagnostics
    def diagnostic_statuses(self) -> list[health.Status]:
        w = self._health.take_window()
        with self._lock:
            latency = self._last_latency
            last_error = self._last_error
        c = self.counters()
        times = self._health.times()
        est_rate = w.rate('sets_estimated')
        values = [
            (f'input rate {cam.name} (Hz)', f'{r:.2f}')
            for cam, r in zip(self._cameras, w.stream_rates)
        ]
        values += [
            ('set rate (Hz)', f'{w.rate("sets_complete"):.2f}'),
            ('estimation rate (Hz)', f'{est_rate:.2f}'),
            ('sets complete', str(c.get('sets_complete', 0))),
            ('sets estimated', str(c.get('sets_estimated', 0))),
            ('sets skipped', str(c.get('sets_skipped', 0))),
            ('sets incomplete', str(c.get('sets_incomplete', 0))),
            ('sets without a person', str(c.get('silhouette_missing', 0))),
            ('processing errors', str(c.get('processing_errors', 0))),
            ('images with unsupported encoding', str(sum(c['unsupported_encoding'].values()))),
            ('images with wrong size', str(sum(c['wrong_size'].values()))),
            ('images out of order', str(sum(c['out_of_order'].values()))),
            ('images duplicated', str(sum(c['duplicate'].values()))),
            *self._health.time_values('frame'),
            ('evaluations per second', f'{c["evaluations_per_second"]:.0f}' if times else 'n/a'),
            ('last residual', f'{c["last_residual"]:.4f}' if times else 'n/a'),
            ('latency (s)', f'{latency:.3f}' if not math.isnan(latency) else 'n/a'),
            ('mode', self._config.mode),
            ('frame policy', self._frame_policy),
        ]
        silent = [self._cameras[i].name for i in self._health.silent()]
        bad_input = sum(c['unsupported_encoding'].values()) + sum(c['wrong_size'].values())
        if w.counts['processing_errors']:
            level, text = health.ERROR, f'estimation failed: {last_error}'
        elif len(silent) == len(self._cameras) and self._health.heard_from_any():
            level, text = health.ERROR, 'input stopped: no silhouettes from any camera'
        elif silent:
            level, text = health.WARN, f'no silhouettes from {", ".join(silent)}'
        elif w.counts['silhouette_missing'] and not w.counts['sets_estimated']:
            level, text = health.WARN, 'no person in view'
        elif bad_input and not w.counts['sets_complete']:
            level, text = health.WARN, 'unusable silhouettes (encoding or size), see the log'
        elif w.counts['bad_stamp'] or w.counts['sets_incomplete']:
            missing = [cam.name for k, cam in enumerate(self._cameras) if w.counts[('missing', k)]]
            level, text = (
                health.WARN,
                (
                    f'{w.counts["sets_incomplete"]} incomplete sets'
                    + (f' (missing {", ".join(missing)})' if missing else '')
                    + f', {w.counts["bad_stamp"]} images with old stamps'
                ),
            )
        else:
            level = health.OK
            text = (
                f'estimating at {est_rate:.1f} Hz, residual {c["last_residual"]:.3f}'
                if times
                else 'waiting for silhouettes'
            )
        status = health.Status(level, f'{self.get_name()}: pose estimation', text, values)
        return [status, *self._health.error_statuses(self.get_name(), w)]

    def _on_diagnostics(self) -> None:
        self._diag_pub.publish(
            diagnostic_array(self.diagnostic_statuses(), self.get_clock().now().to_msg())
        )

    # ----------------------------------------------------------------------------------- shutdown
    def destroy_node(self):
        with self._cond:
            self._stop = True
            self._cond.notify_all()
        if self._worker.is_alive():
            self._worker.join(timeout=10.0)
        return super().destroy_node()


def main(args=None):
    return run_node(EstimatorNode, NODE_NAME, args)


if __name__ == '__main__':
    raise SystemExit(main())
