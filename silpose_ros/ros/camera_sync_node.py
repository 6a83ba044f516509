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

The silhouettes are background-subtracted, rectified and downscaled.

A thin rclpy shell around ROS-free pieces: :mod:`silpose_ros.pipeline.sets` (approximate-time
grouping), :class:`silpose_ros.pipeline.silhouettes.SilhouetteStage` (header checks, background,
per-set silhouettes: the same step ``silpose process-bag`` runs) and
:class:`silpose_ros.pipeline.health.Health` (diagnostics).

Topics
  in   ``<image_topic with {camera}>`` (default ``<camera>/image_raw``), sensor_msgs/Image,
  sensor-data QoS
       (best effort: both reliable drivers and best-effort bag replay reach it; change it with the
       parameters ``qos_overrides.<topic>.subscription.*``).
  out  ``silhouettes/<camera>``, sensor_msgs/Image mono8 0/255, step = width, reliable. All cameras
  of a set carry
       the same ``header.stamp``: the stamp of the set's image from the first camera in ``cameras``
       (see :mod:`silpose_ros.pipeline.sets`); ``frame_id`` is the camera's optical frame
       ``<camera>_optical_frame``.
  out  ``/diagnostics``, diagnostic_msgs/DiagnosticArray: input rates, sets published and dropped
  (by reason),
       time per set, background state; WARN when a camera is silent or the output falls under half
       the input, ERROR when images arrive and nothing is published; one entry per cause of
       failure, with its last example.
Service
  ``~/capture_background`` (std_srvs/Trigger): learn the background from the next
  ``background_frames`` synchronised sets. It answers at once ("capturing ... started") rather than
  blocking, so a caller on a single threaded executor does not deadlock and the answer never times
  out on a slow rig; the state shows on /diagnostics and an info log says when the background is
  ready. Until a background exists no silhouettes are published (a throttled warning says how to
  get one); while a new one is captured, the old one stays in use.

Threads: image callbacks only check the header fields (encoding, size) and feed the synchroniser;
complete sets go to a drop-oldest queue served by one worker thread, which decodes, subtracts the
background, rectifies and downscales the cameras of a set in parallel on a small thread pool
(numba, numpy and OpenCV release the GIL).
"""

from __future__ import annotations

import collections
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos_overriding_options import QoSOverridingOptions
from sensor_msgs.msg import Image
from silpose_ros.core import images
from silpose_ros.core.background import BackgroundError, warm_up
from silpose_ros.core.cameras import parse_resolution
from silpose_ros.core.stamps import stamp_to_ns
from silpose_ros.pipeline import health, params
from silpose_ros.pipeline.params import ParameterError
from silpose_ros.pipeline.sets import ApproximateTimeSynchronizer, DROP_REASONS
from silpose_ros.pipeline.silhouettes import CAPTURING, MISSING, SilhouetteStage
from silpose_ros.ros import messages, parameters
from silpose_ros.ros.common import (
    diagnostic_array,
    log_safely,
    reliable_qos,
    run_node,
    sensor_qos,
    silent_topic_details,
    ThrottledWarnings,
)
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
        self._lock = threading.Lock()  # synchroniser, work queue, counters
        self._cond = threading.Condition(self._lock)
        self._sync = ApproximateTimeSynchronizer(
            [c.name for c in self._cameras], self._queue_size, self._slop
        )
        self._work: collections.deque = collections.deque()
        self._stop = False
        self._stage = SilhouetteStage(
            self._cameras,
            (self._width, self._height),
            self._bg_params,
            self._bg_scale,
            threads=self._workers,
        )
        self._health = health.Health([c.name for c in self._cameras], self._silent_timeout)
        self._bad = {
            'unsupported_encoding': [0] * len(self._cameras),
            'wrong_size': [0] * len(self._cameras),
        }
        self._last_ooo = [0] * len(self._cameras)
        self._last_busy = 0
        self._last_unmatched = 0
        self._warned: dict = {}
        if self._background_dir:
            try:
                self._stage.load(self._background_dir)
            except BackgroundError as exc:
                self._stage.close()
                super().destroy_node()
                raise ValueError(f"parameter 'background_dir': {exc}") from None

        self._pubs = []
        self._subs = []
        for i, cam in enumerate(self._cameras):
            self._pubs.append(
                self.create_publisher(
                    Image,
                    self._sil_pattern.format(camera=cam.name),
                    reliable_qos(),
                    qos_overriding_options=QoSOverridingOptions.with_default_policies(),
                )
            )
            self._subs.append(
                self.create_subscription(
                    Image,
                    self._image_pattern.format(camera=cam.name),
                    lambda msg, i=i: self._on_image(i, msg),
                    sensor_qos(),
                    qos_overriding_options=QoSOverridingOptions.with_default_policies(),
                )
            )
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._srv = self.create_service(
            Trigger, '~/capture_background', self._on_capture_background
        )
        # Steady clock: with use_sim_time and no /clock yet the ROS clock stands still, the node's
        # health does not.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._diag_timer = self.create_timer(self._diag_period, self._on_diagnostics, clock=steady)
        self._watch_timer = self.create_timer(
            min(1.0, self._silent_timeout / 2), self._on_watchdog, clock=steady
        )
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        self._stage.force_background = bool(self._values['background_force'])
        if self._learn_on_start:
            self._start_capture()
        self._worker = threading.Thread(
            target=self._work_loop, name='camera_sync_worker', daemon=True
        )
        self._worker.start()
        parameters.warn_unknown_overrides(self, NODE_NAME)
        self.get_logger().info(
            f"cameras {', '.join(c.name for c in self._cameras)}; input '{self._image_pattern}', "
            'output '
            f"'{self._sil_pattern}' at {self._width}x{self._height}; slop {self._slop} s, queue "
            f'{self._queue_size}; '
            'background: '
            f'{self._stage.state}{" (" + self._stage.source + ")" if self._stage.source else ""}; '
            f'{self._stage.extractors[0].model.backend} backend'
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
        self._values = values
        self._width, self._height = parse_resolution(values['resolution'])
        self._image_pattern = values['image_topic']
        self._sil_pattern = values['silhouette_topic']
        self._slop = values['slop']
        self._queue_size = values['queue_size']
        self._bg_frames = values['background_frames']
        self._learn_on_start = values['learn_background_on_start']
        self._background_dir = values['background_dir']
        self._workers = values['workers']
        self._worker_queue = values['worker_queue']
        self._silent_timeout = values['silent_timeout']
        self._diag_period = values['diagnostics_period']
        self._bg_scale = values['background_scale']
        self._bg_params = params.background_params(values)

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
            self._bg_frames = self._values['background_frames']
            self._stage.force_background = bool(self._values['background_force'])

    # ----------------------------------------------------------------------------------- input
    def _on_image(self, i: int, msg: Image) -> None:
        self._health.received(i)
        problem = self._stage.check_header(i, msg.width, msg.height, msg.encoding)
        if problem is not None:
            cause, text = problem
            with self._lock:
                self._bad[cause][i] += 1
            self._warn_every((cause, i, msg.encoding), 30.0, f'{self._subs[i].topic_name}: {text}')
            return
        with self._cond:
            sets = self._sync.add(i, stamp_to_ns(msg.header.stamp), msg)
            for s in sets:
                self._health.count('sets_synchronised')
                if len(self._work) >= self._worker_queue:
                    self._work.popleft()
                    self._health.count('worker_busy')
                self._work.append(s)
            if sets:
                self._cond.notify()

    # ----------------------------------------------------------------------------------- service
    def _on_capture_background(self, request, response):
        n = self._start_capture()
        if n is None:
            done, target = self._stage.capture_progress() or (0, 0)
            response.success = False
            response.message = f'already capturing the background: {done}/{target} sets'
            return response
        response.success = True
        response.message = (
            f'capturing the background from the next {n} synchronised sets; keep the scene empty '
            f'(progress on /diagnostics)'
        )
        return response

    def _start_capture(self) -> int | None:
        n = int(self._bg_frames)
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
            # the worker must survive anything a message or parameter causes
            except Exception as exc:  # noqa: BLE001
                cause = type(exc).__name__
                self._health.count('processing_error')
                self._health.error(cause, str(exc))
                self._warn_every(('worker', cause), 5.0, f'dropped a set: {exc}', level='error')

    def _process(self, s) -> None:
        t0 = time.perf_counter()
        frames = self._stage.map(images.image_msg_to_array, s.items)
        out = self._stage.process(frames)
        if out.captured:
            self.get_logger().info(
                f'background ready: learnt from {out.captured} synchronised sets'
            )
        if out.refused:
            self._health.count('background_refused')
            kept = 'the old background stays in use' if self._stage.has_background else 'none yet'
            log_safely(
                self.get_logger(),
                'warning',
                f'background capture refused, the scene is not empty: {out.refused} ({kept}); '
                'clear the scene and call ~/capture_background again, or set background_force: '
                'true to learn it anyway',
            )
        if out.silhouettes is None:
            self._health.count(out.reason)
            if self._stage.capture_progress() is None and not out.captured:
                self._warn_every(
                    'no_background',
                    10.0,
                    'no background yet, so no silhouettes: call the service '
                    f'{self.get_fully_qualified_name()}/capture_background (std_srvs/Trigger) '
                    'with the '
                    'scene empty, or set background_dir or learn_background_on_start',
                )
            return
        stamp = s.items[0].header.stamp
        for pub, cam, sil in zip(self._pubs, self._cameras, out.silhouettes):
            msg = messages.mask_to_image_msg(sil)
            msg.header.stamp = stamp
            msg.header.frame_id = cam.frame_id
            pub.publish(msg)
        self._health.count('sets_published')
        self._health.took(time.perf_counter() - t0)

    # ----------------------------------------------------------------------------------- watchdog
    def _on_watchdog(self) -> None:
        with self._lock:
            ooo = list(self._sync.stats.out_of_order)
            late = list(self._sync.stats.dropped['late'])
            unmatched = {r: sum(self._sync.stats.dropped[r]) for r in ('unmatched', 'queue_full')}
        busy = self._health.totals['worker_busy']
        if busy > self._last_busy:
            times = self._health.times()[-30:]
            mean = (
                f'{1e3 * sum(times) / len(times):.1f} ms per set'
                if times
                else 'no set finished yet'
            )
            self._warn_every(
                'busy',
                10.0,
                f'processing does not keep up: {busy} synchronised sets dropped so far '
                f"({mean}); lower the camera rate or the resolution, raise 'workers', or "
                f"set 'max_samples'",
            )
            self._last_busy = busy
        n_unmatched = unmatched['unmatched'] + unmatched['queue_full']
        if n_unmatched > self._last_unmatched:
            self._warn_every(
                'unmatched',
                10.0,
                f'{n_unmatched} images dropped without a set so far ({unmatched["unmatched"]} '
                'with no '
                f'partner within slop {self._slop:g} s, {unmatched["queue_full"]} waiting too '
                'long); '
                f'per camera: {self._sync.stats.dropped_by_stream()}',
            )
            self._last_unmatched = n_unmatched
        for i, cam in enumerate(self._cameras):
            bad = ooo[i] + late[i]
            if bad > self._last_ooo[i]:
                self._warn_every(
                    ('ooo', cam.name),
                    10.0,
                    f'{self._subs[i].topic_name}: {bad} images with out-of-order stamps so far '
                    f'({late[i]} too late to use)',
                )
                self._last_ooo[i] = bad
        silent = self._health.silent()
        if not silent:
            return
        received = self._health.received_counts()
        details = [
            silent_topic_details(self, self._subs[i], 'sensor_msgs/msg/Image')
            for i in silent
            if received[i] == 0
        ]
        text = (
            f'no images for {self._silent_timeout:g} s on: '
            f'{", ".join(self._subs[i].topic_name for i in silent)}'
            + ('. ' + ' | '.join(details) if details else '')
        )
        self._warn_every('silent', 10.0, text)

    # -----------------------------------------------------------------------------------
    # diagnostics
    @property
    def background_state(self) -> str:
        return self._stage.state

    def counters(self) -> dict:
        t = self._health.totals
        times = self._health.times()
        with self._lock:
            st = self._sync.stats
            return {
                'received': dict(zip(st.names, self._health.received_counts())),
                'unsupported_encoding': dict(zip(st.names, self._bad['unsupported_encoding'])),
                'wrong_size': dict(zip(st.names, self._bad['wrong_size'])),
                'sets_synchronised': t['sets_synchronised'],
                'sets_published': t['sets_published'],
                'sets_dropped': {
                    k: t[k] for k in ('worker_busy', 'no_background', 'processing_error') if t[k]
                },
                'messages_dropped': {r: sum(st.dropped[r]) for r in DROP_REASONS},
                'out_of_order': dict(zip(st.names, st.out_of_order)),
                'time_per_set_ms': 1e3 * sum(times) / len(times) if times else float('nan'),
                'background': self._stage.state,
                'capture_progress': (self._stage.capture_progress() or (None,))[0],
                'errors': self._health.errors(),
            }

    def diagnostic_statuses(self) -> list[health.Status]:
        w = self._health.take_window()
        c = self.counters()
        stage = self._stage
        values = [('background', c['background'] + (f' ({stage.source})' if stage.source else ''))]
        if stage.last_refusal:
            values.append(('last background capture refused', stage.last_refusal))
        progress = stage.capture_progress()
        if progress is not None:
            values.append(('background capture', f'{progress[0]}/{progress[1]} sets'))
        for cam, r in zip(self._cameras, w.stream_rates):
            values.append((f'input rate {cam.name} (Hz)', f'{r:.2f}'))
        set_rate = w.rate('sets_published')
        values += [
            ('set rate (Hz)', f'{set_rate:.2f}'),
            ('sets synchronised', str(c['sets_synchronised'])),
            ('sets published', str(c['sets_published'])),
            ('sets dropped', str(sum(c['sets_dropped'].values()))),
        ]
        values += [(f'sets dropped: {k}', str(v)) for k, v in sorted(c['sets_dropped'].items())]
        values += [(f'images dropped: {k}', str(v)) for k, v in c['messages_dropped'].items() if v]
        values += [
            ('images with unsupported encoding', str(sum(c['unsupported_encoding'].values()))),
            ('images with wrong size', str(sum(c['wrong_size'].values()))),
            ('images out of order', str(sum(c['out_of_order'].values()))),
            *self._health.time_values('set'),
        ]
        silent = [self._cameras[i].name for i in self._health.silent()]
        input_rate = max(w.stream_rates, default=0.0)
        flow = health.flow_status(input_rate, set_rate, 'images', 'silhouette sets')
        if stage.state == MISSING:
            level, text = health.WARN, 'no background: call ~/capture_background'
        elif silent:
            level, text = health.WARN, f'no images from {", ".join(silent)}'
        elif stage.state == CAPTURING and not stage.has_background:
            level, text = health.OK, 'capturing the background'
        elif w.errors:
            level, text = (
                health.ERROR,
                f'{sum(w.errors.values())} sets failed, see the entries by cause',
            )
        elif flow is not None:
            level, text = flow
        else:
            level, text = health.OK, f'publishing silhouettes at {set_rate:.1f} Hz'
        name = f'{self.get_name()}: synchronisation'
        return [
            health.Status(level, name, text, values),
            *self._health.error_statuses(self.get_name(), w),
        ]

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
            self._worker.join(timeout=5.0)
        self._stage.close()
        return super().destroy_node()


def main(args=None):
    return run_node(CameraSyncNode, NODE_NAME, args)


if __name__ == '__main__':
    raise SystemExit(main())
