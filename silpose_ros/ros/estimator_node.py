"""estimator: synchronised silhouettes -> avatar pose by simulated annealing -> sensor_msgs/JointState.

A thin rclpy shell around :class:`silpose_ros.core.estimator.PoseEstimator`: the node translates messages and
parameters, the core does the work (and runs without ROS in ``silpose process-bag`` and ``silpose bench``).

Topics
  in   ``silhouettes/<camera>`` (pattern: parameter ``silhouette_topic``), sensor_msgs/Image mono8 (non-zero =
       person) at the working ``resolution``, reliable by default (change it with the parameters
       ``qos_overrides.<topic>.subscription.reliability``, e.g. best_effort for sensor-data publishers). A set is
       the cameras' images with *identical* ``header.stamp``, as camera_sync publishes them.
  out  ``joint_states``, sensor_msgs/JointState: names = the avatar's URDF joints (urdf/silpose_avatar.urdf),
       positions in m / rad, velocity and effort empty, ``header.stamp`` = the set's stamp, ``frame_id`` =
       ``world_frame``.
  out  ``~/residual``, std_msgs/Float64: the silhouette residual (1 - IoU, pooled over the cameras) of the pose.
  out  ``~/keypoints``, visualization_msgs/MarkerArray in ``world_frame``: one sphere per keypoint (``ns`` = the
       keypoint's name) and a LINE_LIST skeleton (``ns`` = ``skeleton``).
  out  ``~/residual_image``, sensor_msgs/Image rgb8: per camera, observed vs rendered silhouette (the paper's
       Fig. 1(d): grey overlap, red observed only, blue avatar only), cameras tiled left to right; only computed
       while someone subscribes.
  out  ``/diagnostics``, diagnostic_msgs/DiagnosticArray: input rates, sets estimated / skipped / incomplete,
       bad input by kind, time per frame, evaluations per second, last residual.
Service
  ``~/reset`` (std_srvs/Trigger): forget the tracking state; the next frame starts from the silhouettes alone.

Parameters: see ``config/estimator.yaml``. ``nover``, ``nlimit``, ``cooling``, ``start_temperature``, ``seed``,
``mode``, ``restarts``, ``tracking_start_temperature``, ``tracking_step_scale``, ``frame_policy`` and
``publish_residual_image`` change at run time (``ros2 param set``) and apply from the next frame; the others
are read-only. Bad values fail at start-up with a message that names the parameter and the allowed range.

Time: every output carries the stamp of the set it was computed from, so ``use_sim_time`` with a bag played
with ``--clock`` works; diagnostics and the silent-camera watchdog run on a steady clock, so they keep
reporting when the (simulated) clock stands still.

Threads: subscription callbacks only check the header fields and match stamps; a complete set goes into a
drop-oldest queue (``frame_policy: latest`` keeps one, counting the sets it replaces as skipped; ``all`` keeps
every set in order, for replay) served by one worker thread, which runs the estimation and publishes.
"""
from __future__ import annotations

import collections
import math
import threading
import time
from dataclasses import replace

import numpy as np
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Point
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import ReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import ColorRGBA, Float64
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from silpose_ros.core import images
from silpose_ros.ros import messages
from silpose_ros.core.avatar import AvatarError, AvatarModel
from silpose_ros.core.cameras import CalibrationError, load_rig
from silpose_ros.core.estimator import PoseEstimator, SilhouetteMissing
from silpose_ros.core.markers import keypoint_marker_specs
from silpose_ros.pipeline import params
from silpose_ros.pipeline.params import ParameterError
from silpose_ros.ros import parameters
from silpose_ros.ros.common import (ThrottledWarnings, diagnostic_array, diagnostic_status, policy_name,
                          reliable_qos, run_node)
from silpose_ros.core.residual import residual_image, tile
from silpose_ros.core.stamps import stamp_to_ns

NODE_NAME = "estimator"
FRAME_POLICIES = params.FRAME_POLICIES
# 'all' keeps every set for replay; this bound only stops a runaway producer from eating the memory.
ALL_POLICY_LIMIT = 1000
# A set whose stamp is this much older than the last one is a restart (a bag played again, a clock reset),
# not a late set: the node starts over instead of refusing every later set.
TIME_JUMP_BACK_S = 1.0


class EstimatorNode(ThrottledWarnings, Node):
    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        try:
            self._declare_and_read_parameters()
            self._estimator = PoseEstimator(self._rig, self._model, self._config)
        except Exception:
            super().destroy_node()  # do not leave a half-built node in the graph
            raise
        if self._estimator.turned_round_problem:
            self.get_logger().warning(self._estimator.turned_round_problem)
        n = len(self._cameras)
        self._lock = threading.Lock()
        self._cond = threading.Condition(self._lock)
        self._pending: dict = {}  # parameter changes for the worker, applied between frames
        self._reset_requested = False
        self._stop = False
        self._buffer: collections.OrderedDict[int, list] = collections.OrderedDict()  # stamp -> msgs per camera
        self._work: collections.deque = collections.deque()
        self._last_set_ns: int | None = None  # stamp of the newest set handed to the worker
        self._listeners = []
        self._warned: dict = {}
        # counters (totals) and per-diagnostics-window counts
        self._received = [0] * n
        self._rx_window = [0] * n
        self._last_rx = [None] * n  # monotonic time of the last message per camera
        self._bad = {"unsupported_encoding": [0] * n, "wrong_size": [0] * n, "out_of_order": [0] * n,
                     "duplicate": [0] * n}
        self._missing_in_incomplete = [0] * n
        self._counts = collections.Counter()  # sets_complete, sets_incomplete, sets_skipped, sets_estimated, ...
        self._window = collections.Counter()
        self._times: collections.deque = collections.deque(maxlen=100)
        self._evals_per_s: collections.deque = collections.deque(maxlen=100)
        self._last_residual = float("nan")
        self._last_latency = float("nan")
        self._last_error = ""
        self._start = time.monotonic()
        self._last_diag = self._start

        self._subs = []
        for i, cam in enumerate(self._cameras):
            self._subs.append(self.create_subscription(
                Image, self._sil_pattern.format(camera=cam.name), lambda msg, i=i: self._on_silhouette(i, msg),
                reliable_qos(), qos_overriding_options=QoSOverridingOptions.with_default_policies()))
        self._joint_pub = self.create_publisher(JointState, "joint_states", reliable_qos())
        self._residual_pub = self.create_publisher(Float64, "~/residual", reliable_qos())
        self._marker_pub = self.create_publisher(MarkerArray, "~/keypoints", reliable_qos())
        self._image_pub = self.create_publisher(Image, "~/residual_image", reliable_qos(depth=2))
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._reset_srv = self.create_service(Trigger, "~/reset", self._on_reset)
        # Steady clock: with use_sim_time and a paused bag the ROS clock stands still, the node's health does not.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._diag_timer = self.create_timer(self._diag_period, self._on_diagnostics, clock=steady)
        self._watch_timer = self.create_timer(min(1.0, self._silent_timeout / 2), self._on_watchdog, clock=steady)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self._worker = threading.Thread(target=self._work_loop, name="estimator_worker", daemon=True)
        self._worker.start()
        parameters.warn_unknown_overrides(self, NODE_NAME)
        a = self._config.anneal
        self.get_logger().info(
            f"cameras {', '.join(c.name for c in self._cameras)} on '{self._sil_pattern}' at "
            f"{self._config.resolution[0]}x{self._config.resolution[1]}; mode {self._config.mode}, nover {a.nover:g}, "
            f"nlimit {a.nlimit:g}, {self._model.dof} DOF; frame policy {self._frame_policy}; "
            f"publishing joint_states in '{self._world_frame}'")

    # ----------------------------------------------------------------------------------- parameters
    def _declare_and_read_parameters(self):
        """Every parameter from the schema (silpose_ros.pipeline.params); a bad value names the parameter."""
        rig_file = parameters.declare(self, NODE_NAME, "rig_file")
        try:
            rig = load_rig(rig_file or None)
        except CalibrationError as exc:
            raise ParameterError(f"parameter 'rig_file': {exc}") from None
        names = parameters.declare(self, NODE_NAME, "cameras", default=list(rig.names),
                                   extra=f"; rig cameras: {', '.join(rig.names)}")
        if not names or any(c not in rig.names for c in names) or len(set(names)) != len(names):
            raise ParameterError(f"parameter 'cameras' must be distinct names from the rig ({', '.join(rig.names)})"
                                 f", got {names}")
        by_name = {c.name: c for c in rig}
        self._rig = replace(rig, cameras=tuple(by_name[c] for c in names))
        self._cameras = list(self._rig.cameras)
        values = parameters.declare_all(self, NODE_NAME, {"rig_file": rig_file, "cameras": names})
        try:
            self._model = AvatarModel.load(values["avatar_file"] or None, height=values["body_height"])
        except AvatarError as exc:
            raise ParameterError(f"parameter 'avatar_file': {exc}") from None
        self._values = values
        self._world_frame = values["world_frame"]
        self._sil_pattern = values["silhouette_topic"]
        self._queue_size = values["queue_size"]
        self._silent_timeout = values["silent_timeout"]
        self._diag_period = values["diagnostics_period"]
        self._frame_policy = values["frame_policy"]
        self._publish_image = values["publish_residual_image"]
        self._config = params.estimator_config(values)

    def _validate_parameters(self, changed) -> SetParametersResult:
        reason = parameters.check_changes(NODE_NAME, changed)
        if not reason:
            try:  # the changes together with the rest: e.g. restarts may not exceed heading_candidates
                params.estimator_config({**self._values, **{p.name: p.value for p in changed}})
            except ParameterError as exc:
                reason = str(exc)
        return SetParametersResult(successful=not reason, reason=reason)

    def _apply_parameters(self, changed) -> None:
        known = params.for_node(NODE_NAME)
        updates = {p.name: p.value for p in changed if p.name in known}
        with self._lock:
            self._values.update(updates)
            for core_class in ("AnnealConfig", "EstimatorConfig"):
                self._pending.update(params.core_fields(NODE_NAME, updates, core_class))
            self._frame_policy = self._values["frame_policy"]
            self._publish_image = bool(self._values["publish_residual_image"])
        changes = ", ".join(f"{p.name}={p.value}" for p in changed)
        self.get_logger().info(f"parameters changed ({changes}); effective from the next frame")

    # ----------------------------------------------------------------------------------- helpers
    def add_result_listener(self, fn) -> None:
        """Call ``fn(stamp_ns, estimate, frame_seconds)`` after each set, on the worker thread; ``estimate`` is None
        when the set held no person (used by ``silpose demo`` to report timing; the poses themselves it takes from
        joint_states)."""
        self._listeners.append(fn)

    @property
    def estimator(self) -> PoseEstimator:
        return self._estimator

    @property
    def joint_names(self) -> list[str]:
        return list(self._model.joint_names)

    def counters(self) -> dict:
        with self._lock:
            names = [c.name for c in self._cameras]
            return {
                "received": dict(zip(names, self._received)),
                **{k: dict(zip(names, v)) for k, v in self._bad.items()},
                "missing_from_incomplete_sets": dict(zip(names, self._missing_in_incomplete)),
                **dict(self._counts),
                "time_per_frame_ms": 1e3 * float(np.mean(self._times)) if self._times else float("nan"),
                "evaluations_per_second": float(np.mean(self._evals_per_s)) if self._evals_per_s else float("nan"),
                "last_residual": self._last_residual,
            }

    # ----------------------------------------------------------------------------------- input
    def _on_silhouette(self, i: int, msg: Image) -> None:
        cam = self._cameras[i]
        topic = self._subs[i].topic_name
        w, h = self._config.resolution
        with self._lock:
            self._received[i] += 1
            self._rx_window[i] += 1
            self._last_rx[i] = time.monotonic()
        if msg.encoding not in ("mono8", "8UC1"):
            with self._lock:
                self._bad["unsupported_encoding"][i] += 1
            self._warn_every(("encoding", topic, msg.encoding), 10.0,
                             f"{topic}: silhouettes must be mono8, got '{msg.encoding}'; skipping these images")
            return
        if (msg.width, msg.height) != (w, h):
            with self._lock:
                self._bad["wrong_size"][i] += 1
            self._warn_every(("size", topic), 10.0,
                             f"{topic}: silhouette is {msg.width}x{msg.height}, the parameter 'resolution' is "
                             f"{w}x{h} (camera_sync and estimator must agree); skipping these images")
            return
        ns = stamp_to_ns(msg.header.stamp)
        with self._cond:
            last = self._last_set_ns
            if last is not None and ns <= last and last - ns < TIME_JUMP_BACK_S * 1e9:
                kind = "duplicate" if ns == last else "out_of_order"
                self._bad[kind][i] += 1
                self._window["bad_stamp"] += 1
                bad = self._bad[kind][i]
                ooo = True
            else:
                ooo = False
                entry = self._buffer.get(ns)
                if entry is None:
                    entry = self._buffer[ns] = [None] * len(self._cameras)
                    while len(self._buffer) > self._queue_size:
                        _, old = self._buffer.popitem(last=False)
                        self._drop_incomplete(old)
                if entry[i] is not None:
                    self._bad["duplicate"][i] += 1
                entry[i] = msg
                if all(m is not None for m in entry):
                    self._complete(ns)
        if ooo:
            self._warn_every(("stamp", topic), 10.0,
                             f"{topic}: stamp {ns * 1e-9:.6f} s is not newer than the last set's "
                             f"({last * 1e-9:.6f} s); {bad} such images so far, skipped")

    def _drop_incomplete(self, entry) -> None:
        self._counts["sets_incomplete"] += 1
        self._window["sets_incomplete"] += 1
        for k, m in enumerate(entry):
            if m is None:
                self._missing_in_incomplete[k] += 1
                self._window[("missing", k)] += 1

    def _complete(self, ns: int) -> None:
        """A set is complete (lock held): drop what can no longer complete in order, queue it for the worker."""
        entry = self._buffer.pop(ns)
        for old in [k for k in self._buffer if k < ns]:
            self._drop_incomplete(self._buffer.pop(old))
        restart = self._last_set_ns is not None and ns < self._last_set_ns
        self._last_set_ns = ns
        self._counts["sets_complete"] += 1
        self._window["sets_complete"] += 1
        limit = 1 if self._frame_policy == "latest" else ALL_POLICY_LIMIT
        while len(self._work) >= limit:
            self._work.popleft()
            self._counts["sets_skipped"] += 1
            self._window["sets_skipped"] += 1
        self._work.append((ns, entry, restart))
        self._cond.notify()

    def _on_reset(self, request, response):
        with self._lock:
            self._reset_requested = True
        response.success = True
        response.message = "tracking state dropped; the next frame starts from the silhouettes alone"
        self.get_logger().info(response.message)
        return response

    # ----------------------------------------------------------------------------------- worker
    def _work_loop(self) -> None:
        try:
            from silpose_ros.core.estimator import warmup
            seconds = warmup()  # compile or load the kernels now rather than on the first frame
            if seconds > 2.0:  # a compile, not a cache load: say why the first pose was late
                self.get_logger().info(f"compiled the estimator's kernels in {seconds:.0f} s (numba caches them on "
                                       f"disk; later starts load them in well under a second)")
        except Exception as exc:  # noqa: BLE001 - the first frame then pays for it, nothing worse
            self.get_logger().warning(f"kernel warm-up failed, the first frame compiles them instead: {exc}")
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
                    self._estimator.reconfigure(**pending)
                    self._config = self._estimator.config
                if reset or restart:
                    self._estimator.reset()
                    if restart:
                        self.get_logger().info(f"stamps jumped back to {ns * 1e-9:.3f} s: starting over (tracking "
                                               "state dropped)")
                self._process(ns, msgs)
            except SilhouetteMissing as exc:
                # Tracking a person who left would start from a stale place: begin afresh when they return.
                self._estimator.reset()
                with self._lock:
                    self._counts["silhouette_missing"] += 1
                    self._window["silhouette_missing"] += 1
                    self._last_error = f"no person: {exc}"
                self._warn_every("missing", 10.0, f"set at {ns * 1e-9:.3f} s: {exc}; no pose published")
                for fn in list(self._listeners):
                    fn(ns, None, 0.0)
            except Exception as exc:  # the worker must survive anything a bad message or parameter can cause
                with self._lock:
                    self._counts["processing_errors"] += 1
                    self._window["processing_errors"] += 1
                    self._last_error = f"{type(exc).__name__}: {exc}"
                self._warn_every(("worker", type(exc).__name__), 5.0, f"set at {ns * 1e-9:.3f} s failed: {exc}",
                                 level="error")

    def _process(self, ns: int, msgs) -> None:
        t0 = time.perf_counter()
        masks = [images.image_msg_to_array(m) != 0 for m in msgs]
        estimate = self._estimator.estimate(masks)
        stamp = TimeMsg(sec=msgs[0].header.stamp.sec, nanosec=msgs[0].header.stamp.nanosec)
        js = JointState()
        js.header.stamp = stamp
        js.header.frame_id = self._world_frame
        js.name = self._model.joint_names
        js.position = [float(v) for v in estimate.pose]
        self._joint_pub.publish(js)
        self._residual_pub.publish(Float64(data=float(estimate.residual)))
        if self._marker_pub.get_subscription_count() > 0:
            self._marker_pub.publish(self._markers(estimate.keypoints, stamp))
        if self._publish_image and self._image_pub.get_subscription_count() > 0:
            rendered = self._estimator.evaluator.spans_masks(estimate.pose)
            strip = tile([residual_image(o, r) for o, r in zip(masks, rendered)])
            img = messages.array_to_image_msg(strip, "rgb8")
            img.header.stamp = stamp
            img.header.frame_id = self._world_frame
            self._image_pub.publish(img)
        dt = time.perf_counter() - t0
        now_ns = self.get_clock().now().nanoseconds
        latency = (now_ns - ns) * 1e-9 if now_ns > 0 else float("nan")  # sim time before the first /clock: 0
        with self._lock:
            self._counts["sets_estimated"] += 1
            self._window["sets_estimated"] += 1
            self._times.append(dt)
            if estimate.seconds > 0:
                self._evals_per_s.append(estimate.evaluations / estimate.seconds)
            self._last_residual = float(estimate.residual)
            self._last_latency = latency
            self._last_error = ""
        for fn in list(self._listeners):
            fn(ns, estimate, dt)

    def _markers(self, keypoints: np.ndarray, stamp) -> MarkerArray:
        arr = MarkerArray()
        for spec in keypoint_marker_specs(self._model.keypoint_names, keypoints):
            m = Marker(ns=spec.ns, id=spec.id, type=getattr(Marker, spec.type.upper()), action=Marker.ADD)
            m.header.stamp = stamp
            m.header.frame_id = self._world_frame
            m.pose.position = Point(x=spec.position[0], y=spec.position[1], z=spec.position[2])
            m.pose.orientation.w = 1.0
            m.scale.x, m.scale.y, m.scale.z = spec.scale
            m.color = ColorRGBA(r=spec.color[0], g=spec.color[1], b=spec.color[2], a=spec.color[3])
            m.points = [Point(x=x, y=y, z=z) for x, y, z in spec.points]
            arr.markers.append(m)
        return arr

    # ----------------------------------------------------------------------------------- watchdog
    def _on_watchdog(self) -> None:
        now = time.monotonic()
        with self._lock:
            last = list(self._last_rx)
        silent = [i for i, t in enumerate(last) if (t is None and now - self._start > self._silent_timeout)
                  or (t is not None and now - t > self._silent_timeout)]
        if not silent:
            return
        details = []
        for i in silent:
            sub = self._subs[i]
            infos = self.get_publishers_info_by_topic(sub.topic_name)
            if not infos:
                details.append(f"{sub.topic_name}: no publishers")
                continue
            offers = []
            for info in infos:
                q = info.qos_profile
                why = ""
                if (sub.qos_profile.reliability == ReliabilityPolicy.RELIABLE
                        and q.reliability == ReliabilityPolicy.BEST_EFFORT):
                    why = ("the publisher offers BEST_EFFORT but this subscription asks RELIABLE (set "
                           f"qos_overrides.{sub.topic_name}.subscription.reliability: best_effort)")
                if info.topic_type != "sensor_msgs/msg/Image":
                    why = (why + "; " if why else "") + f"its type is {info.topic_type}"
                offers.append(f"{info.node_name or '?'} offers reliability={policy_name(q.reliability)}"
                              + (f" -> incompatible: {why}" if why else " (compatible; nothing published yet)"))
            details.append(f"{sub.topic_name}: {'; '.join(offers)}")
        self._warn_every("silent", 10.0, f"no silhouettes for {self._silent_timeout:g} s on: "
                                         f"{', '.join(self._subs[i].topic_name for i in silent)} | "
                                         + " | ".join(details))

    # ----------------------------------------------------------------------------------- diagnostics
    def diagnostic_status(self) -> DiagnosticStatus:
        now = time.monotonic()
        with self._lock:
            elapsed = max(now - self._last_diag, 1e-9)
            self._last_diag = now
            rates = [c / elapsed for c in self._rx_window]
            self._rx_window = [0] * len(self._rx_window)
            window, self._window = self._window, collections.Counter()
            last_rx = list(self._last_rx)
            latency = self._last_latency
            last_error = self._last_error
        c = self.counters()
        times = list(self._times)
        silent = [cam.name for cam, t in zip(self._cameras, last_rx)
                  if (t is None and now - self._start > self._silent_timeout)
                  or (t is not None and now - t > self._silent_timeout)]
        values = [(f"input rate {cam.name} (Hz)", f"{r:.2f}") for cam, r in zip(self._cameras, rates)]
        values += [
            ("set rate (Hz)", f"{window['sets_complete'] / elapsed:.2f}"),
            ("estimation rate (Hz)", f"{window['sets_estimated'] / elapsed:.2f}"),
            ("sets complete", str(c.get("sets_complete", 0))),
            ("sets estimated", str(c.get("sets_estimated", 0))),
            ("sets skipped", str(c.get("sets_skipped", 0))),
            ("sets incomplete", str(c.get("sets_incomplete", 0))),
            ("sets without a person", str(c.get("silhouette_missing", 0))),
            ("processing errors", str(c.get("processing_errors", 0))),
            ("images with unsupported encoding", str(sum(c["unsupported_encoding"].values()))),
            ("images with wrong size", str(sum(c["wrong_size"].values()))),
            ("images out of order", str(sum(c["out_of_order"].values()))),
            ("images duplicated", str(sum(c["duplicate"].values()))),
            ("time per frame mean (ms)", f"{c['time_per_frame_ms']:.1f}" if times else "n/a"),
            ("time per frame max (ms)", f"{1e3 * max(times):.1f}" if times else "n/a"),
            ("evaluations per second", f"{c['evaluations_per_second']:.0f}" if times else "n/a"),
            ("last residual", f"{c['last_residual']:.4f}" if times else "n/a"),
            ("latency (s)", f"{latency:.3f}" if not math.isnan(latency) else "n/a"),
            ("mode", self._config.mode),
            ("frame policy", self._frame_policy),
        ]
        bad_input = (sum(c["unsupported_encoding"].values()) + sum(c["wrong_size"].values()))
        if window["processing_errors"]:
            level, text = DiagnosticStatus.ERROR, f"estimation failed: {last_error}"
        elif len(silent) == len(self._cameras) and any(t is not None for t in last_rx):
            level, text = DiagnosticStatus.ERROR, "input stopped: no silhouettes from any camera"
        elif silent:
            level, text = DiagnosticStatus.WARN, f"no silhouettes from {', '.join(silent)}"
        elif window["silhouette_missing"] and not window["sets_estimated"]:
            level, text = DiagnosticStatus.WARN, "no person in view"
        elif bad_input and (window["sets_complete"] == 0):
            level, text = DiagnosticStatus.WARN, "unusable silhouettes (encoding or size), see the log"
        elif window["bad_stamp"] or window["sets_incomplete"]:
            missing = [cam.name for k, cam in enumerate(self._cameras) if window[("missing", k)]]
            level, text = DiagnosticStatus.WARN, (
                f"{window['sets_incomplete']} incomplete sets"
                + (f" (missing {', '.join(missing)})" if missing else "")
                + f", {window['bad_stamp']} images with old stamps")
        else:
            level = DiagnosticStatus.OK
            text = (f"estimating at {window['sets_estimated'] / elapsed:.1f} Hz, residual "
                    f"{c['last_residual']:.3f}" if times else "waiting for silhouettes")
        return diagnostic_status(level, f"{self.get_name()}: pose estimation", text, values)

    def _on_diagnostics(self) -> None:
        self._diag_pub.publish(diagnostic_array([self.diagnostic_status()], self.get_clock().now().to_msg()))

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


if __name__ == "__main__":
    raise SystemExit(main())
