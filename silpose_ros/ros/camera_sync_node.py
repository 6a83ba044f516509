"""camera_sync: N camera image streams -> synchronised, background-subtracted, rectified, downscaled silhouettes.

A thin rclpy shell around ROS-free pieces: :mod:`silpose_ros.core.images` (decoding), :mod:`silpose_ros.pipeline.sets`
(approximate-time grouping), :mod:`silpose_ros.core.background` (kernel density background model and the per-camera
silhouette path).

Topics
  in   ``<image_topic with {camera}>`` (default ``<camera>/image_raw``), sensor_msgs/Image, sensor-data QoS
       (best effort: both reliable drivers and best-effort bag replay reach it; change it with the parameters
       ``qos_overrides.<topic>.subscription.*``).
  out  ``silhouettes/<camera>``, sensor_msgs/Image mono8 0/255, step = width, reliable. All cameras of a set carry
       the same ``header.stamp``: the stamp of the set's image from the first camera in ``cameras`` (see
       :mod:`silpose_ros.pipeline.sets`); ``frame_id`` is the camera's optical frame ``<camera>_optical_frame``.
  out  ``/diagnostics``, diagnostic_msgs/DiagnosticArray: input rates, sets published and dropped (by reason),
       time per set, background state.
Service
  ``~/capture_background`` (std_srvs/Trigger): learn the background from the next ``background_frames``
  synchronised sets. It answers at once ("capturing ... started") rather than blocking, so a caller on a single
  threaded executor does not deadlock and the answer never times out on a slow rig; the state shows on
  /diagnostics and an info log says when the background is ready. Until a background exists no silhouettes are
  published (a throttled warning says how to get one); while a new one is captured, the old one stays in use.

Threads: image callbacks only check the header fields (encoding, size) and feed the synchroniser; complete sets go
to a drop-oldest queue served by one worker thread, which decodes, subtracts the background, rectifies and
downscales the cameras of a set in parallel on a small thread pool (numba, numpy and OpenCV release the GIL).
"""
from __future__ import annotations

import collections
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import ParameterType, SetParametersResult
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions
from sensor_msgs.msg import Image
from std_srvs.srv import Trigger

from silpose_ros.core import images
from silpose_ros.ros import messages
from silpose_ros.core.background import (BackgroundError, BackgroundModel, BackgroundParams, SilhouetteExtractor,
                         load_camera_backgrounds, silhouettes_from_images, warm_up)
from silpose_ros.core.cameras import CalibrationError, load_rig, parse_resolution
from silpose_ros.ros.common import (ThrottledWarnings, descriptor, diagnostic_array, diagnostic_status, policy_name,
                          reliable_qos, run_node, sensor_qos)
from silpose_ros.pipeline.sets import DROP_REASONS, ApproximateTimeSynchronizer, stamp_to_ns

NODE_NAME = "camera_sync"

# Parameters handed to BackgroundParams; ranges mirror BackgroundParams.validated().
_BG_PARAMS = {
    "threshold": (2e-3, "per-channel kernel density threshold (8-bit units^-1): a pixel is foreground when its "
                        "density is below threshold**channels", (1e-30, 1.0)),
    "min_sigma": (2.0, "smallest kernel bandwidth, 8-bit intensity units", (0.01, 255.0)),
    "max_sigma": (40.0, "largest kernel bandwidth, 8-bit intensity units", (0.01, 1000.0)),
    "max_samples": (0, "evaluate at most this many of the learnt frames per pixel (0: all); faster", (0, 1000)),
    "shadow_suppression": (True, "relabel shadows and mild highlights as background (chromaticity model, colour "
                                 "cameras only)", None),
    "shadow_threshold": (2e-3, "per-channel density threshold of the chromaticity (shadow) model", (1e-30, 1.0)),
    "shadow_min_ratio": (0.5, "darkest brightness ratio image/background still taken for a shadow", (0.0, 1.0)),
    "shadow_max_ratio": (1.1, "brightest ratio still taken for a mild highlight", (1.0, 10.0)),
    "min_chroma_sigma": (1.0, "smallest chromaticity bandwidth (chromaticity * 255)", (0.01, 255.0)),
    "open_size": (3, "morphological opening, pixels at camera resolution (0/1: off)", (0, 101)),
    "close_size": (7, "morphological closing, pixels at camera resolution (0/1: off)", (0, 101)),
    "min_blob_fraction": (5e-4, "drop foreground blobs smaller than this fraction of the image", (0.0, 1.0)),
    "max_components": (3, "keep at most this many largest blobs (0: all)", (0, 1000)),
    "max_hole_fraction": (2e-3, "fill holes smaller than this fraction of the image (0: off)", (0.0, 1.0)),
}


def _qos_text(qos, with_history: bool = True) -> str:
    # Discovery does not carry a remote endpoint's history and depth, so they are left out for publishers.
    text = f"reliability={policy_name(qos.reliability)}, durability={policy_name(qos.durability)}"
    return text + (f", history={policy_name(qos.history)}, depth={qos.depth}" if with_history else "")


def _qos_mismatch(offered, requested) -> str:
    """Why a publisher's offered QoS cannot reach a subscription ('' if the usual policies are compatible)."""
    why = []
    if (requested.reliability == ReliabilityPolicy.RELIABLE
            and offered.reliability == ReliabilityPolicy.BEST_EFFORT):
        why.append("the subscription asks RELIABLE but the publisher offers BEST_EFFORT")
    if (requested.durability == DurabilityPolicy.TRANSIENT_LOCAL
            and offered.durability == DurabilityPolicy.VOLATILE):
        why.append("the subscription asks TRANSIENT_LOCAL but the publisher offers VOLATILE")
    return "; ".join(why)


class CameraSyncNode(ThrottledWarnings, Node):
    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        try:
            self._declare_and_read_parameters()
        except Exception:
            super().destroy_node()  # do not leave a half-built node in the graph
            raise
        n = len(self._cameras)
        self._lock = threading.Lock()  # synchroniser, counters, background state
        self._cond = threading.Condition(self._lock)
        self._sync = ApproximateTimeSynchronizer([c.name for c in self._cameras], self._queue_size, self._slop)
        self._work: collections.deque = collections.deque()
        self._stop = False
        self._pool = ThreadPoolExecutor(max_workers=self._workers, thread_name_prefix="camera_sync")
        self._extractors = [SilhouetteExtractor(c, self._width, self._height, BackgroundModel(c.name, self._bg_params),
                                                self._bg_scale) for c in self._cameras]
        self._pending_bg_params: BackgroundParams | None = None
        # background state: 'missing' | 'capturing' | 'ready'
        self._bg_state = "missing"
        self._bg_source = ""
        self._have_background = False
        self._capture: list[list[np.ndarray]] | None = None
        self._capture_target = self._bg_frames
        # counters
        self._received = [0] * n
        self._rx_window = [0] * n
        self._last_rx_ns: list[int | None] = [None] * n
        self._bad_encoding = [0] * n
        self._bad_size = [0] * n
        self._sets_in = 0
        self._sets_published = 0
        self._set_drops = collections.Counter()  # worker_busy, no_background, processing_error
        self._times: collections.deque = collections.deque(maxlen=300)
        self._last_ooo = [0] * n
        self._last_busy = 0
        self._last_unmatched = 0
        self._warned: dict = {}
        self._start_ns = self.get_clock().now().nanoseconds
        self._last_diag_ns = self._start_ns
        self._sets_window = 0
        if self._background_dir:
            try:
                self._load_backgrounds(self._background_dir)
            except Exception:
                self._pool.shutdown(wait=False)
                super().destroy_node()
                raise

        self._pubs = []
        self._subs = []
        for i, cam in enumerate(self._cameras):
            self._pubs.append(self.create_publisher(
                Image, self._sil_pattern.format(camera=cam.name), reliable_qos(),
                qos_overriding_options=QoSOverridingOptions.with_default_policies()))
            self._subs.append(self.create_subscription(
                Image, self._image_pattern.format(camera=cam.name), lambda msg, i=i: self._on_image(i, msg),
                sensor_qos(), qos_overriding_options=QoSOverridingOptions.with_default_policies()))
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._srv = self.create_service(Trigger, "~/capture_background", self._on_capture_background)
        self._diag_timer = self.create_timer(self._diag_period, self._on_diagnostics)
        self._watch_timer = self.create_timer(min(1.0, self._silent_timeout / 2), self._on_watchdog)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        if self._learn_on_start:
            self._start_capture()
        self._worker = threading.Thread(target=self._work_loop, name="camera_sync_worker", daemon=True)
        self._worker.start()
        self.get_logger().info(
            f"cameras {', '.join(c.name for c in self._cameras)}; input '{self._image_pattern}', output "
            f"'{self._sil_pattern}' at {self._width}x{self._height}; slop {self._slop} s, queue {self._queue_size}; "
            f"background: {self._bg_state}{' (' + self._bg_source + ')' if self._bg_source else ''}; "
            f"{self._extractors[0].model.backend} backend")

    # ----------------------------------------------------------------------------------- parameters
    def _declare_and_read_parameters(self):
        ro = dict(read_only=True)
        rig_file = self.declare_parameter(
            "rig_file", "", descriptor("rig YAML file ('' = the built-in default rig)", **ro)).value
        try:
            self._rig = load_rig(rig_file or None)
        except CalibrationError as exc:
            raise ValueError(f"parameter 'rig_file': {exc}") from None
        names = self.declare_parameter(
            "cameras", self._rig.names,
            descriptor(f"cameras to use, in order (the first gives the set stamp); rig cameras: "
                        f"{', '.join(self._rig.names)}", type_=ParameterType.PARAMETER_STRING_ARRAY, **ro)).value
        names = list(names)
        unknown = [n for n in names if n not in self._rig.names]
        if not names or unknown or len(set(names)) != len(names):
            raise ValueError(f"parameter 'cameras' must be distinct names from the rig ({', '.join(self._rig.names)})"
                             f", got {names}")
        by_name = {c.name: c for c in self._rig}
        self._cameras = [by_name[n] for n in names]
        res = self.declare_parameter("resolution", "160x120",
                                     descriptor("working resolution of the silhouettes, WIDTHxHEIGHT", **ro)).value
        try:
            self._width, self._height = parse_resolution(res)
        except ValueError as exc:
            raise ValueError(f"parameter 'resolution': {exc}") from None
        self._image_pattern = self.declare_parameter(
            "image_topic", "{camera}/image_raw",
            descriptor("input topic pattern; {camera} is replaced by the camera name", **ro)).value
        self._sil_pattern = self.declare_parameter(
            "silhouette_topic", "silhouettes/{camera}",
            descriptor("output topic pattern; {camera} is replaced by the camera name", **ro)).value
        for pname, pat in (("image_topic", self._image_pattern), ("silhouette_topic", self._sil_pattern)):
            if "{camera}" not in pat:
                raise ValueError(f"parameter '{pname}' must contain '{{camera}}', got {pat!r}")
        self._slop = self.declare_parameter(
            "slop", 0.02, descriptor("largest stamp difference within a set, s", (0.0, 1.0), **ro)).value
        self._queue_size = self.declare_parameter(
            "queue_size", 10, descriptor("messages kept per camera while waiting for a set", (1, 1000), **ro)).value
        self._bg_frames = self.declare_parameter(
            "background_frames", 20,
            descriptor("synchronised sets to learn the background from", (2, 1000))).value
        self._learn_on_start = self.declare_parameter(
            "learn_background_on_start", False,
            descriptor("capture the background from the first sets after start (the scene must be empty)",
                        **ro)).value
        self._background_dir = self.declare_parameter(
            "background_dir", "",
            descriptor("load backgrounds at start: <dir>/<camera>/*.png|jpg, <dir>/<camera>.npz, or one .npz "
                        "with an array per camera ('' = none)", **ro)).value
        self._workers = self.declare_parameter(
            "workers", 2, descriptor("threads processing the cameras of a set", (1, 64), **ro)).value
        self._worker_queue = self.declare_parameter(
            "worker_queue", 2,
            descriptor("complete sets waiting for processing; older ones are dropped", (1, 100), **ro)).value
        self._silent_timeout = self.declare_parameter(
            "silent_timeout", 3.0,
            descriptor("warn about cameras without images for this long, s", (0.1, 3600.0), **ro)).value
        self._diag_period = self.declare_parameter(
            "diagnostics_period", 1.0, descriptor("period of /diagnostics, s", (0.05, 60.0), **ro)).value
        self._bg_scale = self.declare_parameter(
            "background_scale", 1.0,
            descriptor("run the background model on images scaled by this factor (1 = camera resolution; 0.5 is "
                        "about 4x cheaper, clean-up sizes then count pixels of the smaller image)", (0.05, 1.0),
                        **ro)).value
        values = {}
        for pname, (default, desc, rng) in _BG_PARAMS.items():
            values[pname] = self.declare_parameter(pname, default, descriptor(desc, rng)).value
        try:
            self._bg_params = BackgroundParams(**values).validated()
        except BackgroundError as exc:
            raise ValueError(str(exc)) from None

    def _validate_parameters(self, params) -> SetParametersResult:
        updates = {p.name: p.value for p in params if p.name in _BG_PARAMS}
        if updates:
            try:
                BackgroundParams(**{**self._bg_params.__dict__, **updates}).validated()
            except (BackgroundError, TypeError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params) -> None:
        updates = {p.name: p.value for p in params if p.name in _BG_PARAMS}
        with self._lock:
            if updates:
                self._bg_params = BackgroundParams(**{**self._bg_params.__dict__, **updates})
                # applied by the worker between sets, so a set never sees half-updated models
                self._pending_bg_params = self._bg_params
            for p in params:
                if p.name == "background_frames":
                    self._bg_frames = p.value

    # ----------------------------------------------------------------------------------- input
    def _on_image(self, i: int, msg: Image) -> None:
        cam = self._cameras[i]
        topic = self._subs[i].topic_name
        now_ns = self.get_clock().now().nanoseconds
        with self._lock:
            self._received[i] += 1
            self._rx_window[i] += 1
            self._last_rx_ns[i] = now_ns
        if not images.is_supported(msg.encoding):
            with self._lock:
                self._bad_encoding[i] += 1
            self._warn_every(("encoding", topic, msg.encoding), 30.0,
                             f"{topic}: unsupported image encoding '{msg.encoding}' (supported: "
                             f"{', '.join(images.SUPPORTED_ENCODINGS)}); skipping these images")
            return
        if (msg.width, msg.height) != (cam.width, cam.height):
            with self._lock:
                self._bad_size[i] += 1
            self._warn_every(("size", cam.name), 10.0,
                             f"camera {cam.name} ({topic}): image is {msg.width}x{msg.height}, the calibration "
                             f"expects {cam.width}x{cam.height}; skipping these images")
            return
        with self._cond:
            sets = self._sync.add(i, stamp_to_ns(msg.header.stamp.sec, msg.header.stamp.nanosec), msg)
            for s in sets:
                self._sets_in += 1
                if len(self._work) >= self._worker_queue:
                    self._work.popleft()
                    self._set_drops["worker_busy"] += 1
                self._work.append(s)
            if sets:
                self._cond.notify()

    # ----------------------------------------------------------------------------------- service
    def _on_capture_background(self, request, response):
        with self._lock:
            if self._capture is not None:
                response.success = False
                response.message = (f"already capturing the background: {len(self._capture[0])}/"
                                    f"{self._capture_target} sets")
                return response
        n = self._start_capture()
        response.success = True
        response.message = (f"capturing the background from the next {n} synchronised sets; keep the scene empty "
                            f"(progress on /diagnostics)")
        return response

    def _start_capture(self) -> int:
        with self._lock:
            self._capture = [[] for _ in self._cameras]
            self._capture_target = int(self._bg_frames)
            self._bg_state = "capturing"
        self.get_logger().info(f"capturing the background from the next {self._capture_target} synchronised sets")
        return self._capture_target

    def _load_backgrounds(self, path: str) -> None:
        shapes = {c.name: (c.height, c.width) for c in self._cameras}
        try:
            stacks = load_camera_backgrounds(path, [c.name for c in self._cameras], shapes)
            for ex in self._extractors:
                ex.learn(stacks[ex.camera.name], self._bg_params)
        except BackgroundError as exc:
            raise ValueError(f"parameter 'background_dir': {exc}") from None
        self._have_background = True
        self._bg_state = "ready"
        self._bg_source = f"loaded from {path}"

    # ----------------------------------------------------------------------------------- worker
    def _work_loop(self) -> None:
        try:
            warm_up()
        except Exception as exc:  # only a slower first set if this fails
            self.get_logger().warning(f"background kernel warm-up failed: {exc}")
        while True:
            with self._cond:
                while not self._work and not self._stop:
                    self._cond.wait(0.5)
                if self._stop:
                    return
                s = self._work.popleft()
                pending, self._pending_bg_params = self._pending_bg_params, None
            try:
                if pending is not None:
                    for ex in self._extractors:
                        ex.model.set_params(pending)
                self._process(s)
            except Exception as exc:  # the worker must survive anything a bad message or parameter can cause
                with self._lock:
                    self._set_drops["processing_error"] += 1
                self._warn_every(("worker", type(exc).__name__), 5.0, f"dropped a set: {exc}", level="error")

    def _decode(self, msg: Image) -> np.ndarray:
        return images.image_msg_to_array(msg)

    def _process(self, s) -> None:
        t0 = time.perf_counter()
        frames = list(self._pool.map(self._decode, s.items))
        with self._lock:
            capture = self._capture
        first_background = False
        if capture is not None:
            for lst, f in zip(capture, frames):
                # decoded arrays may view the message buffer; the copy lets the message go
                lst.append(np.array(f, copy=True))
            if len(capture[0]) >= self._capture_target:
                first_background = not self._have_background
                self._finish_capture(capture)
        # The set that completes a first capture is an empty scene like the others before it: publishing it would
        # only give the estimator an empty silhouette. (A re-capture keeps publishing with the old background.)
        if not self._have_background or first_background:
            with self._lock:
                self._set_drops["no_background"] += 1
            if capture is None:
                self._warn_every("no_background", 10.0,
                                 "no background yet, so no silhouettes: call the service "
                                 f"{self.get_fully_qualified_name()}/capture_background (std_srvs/Trigger) with the "
                                 "scene empty, or set background_dir or learn_background_on_start")
            return
        sils = silhouettes_from_images(self._extractors, frames, self._pool.map)
        stamp = s.items[0].header.stamp
        for pub, cam, sil in zip(self._pubs, self._cameras, sils):
            msg = messages.mask_to_image_msg(sil)
            msg.header.stamp = stamp
            msg.header.frame_id = cam.frame_id
            pub.publish(msg)
        dt = time.perf_counter() - t0
        with self._lock:
            self._sets_published += 1
            self._sets_window += 1
            self._times.append(dt)

    def _finish_capture(self, capture) -> None:
        list(self._pool.map(lambda a: a[0].learn(a[1], self._bg_params), zip(self._extractors, capture)))
        with self._lock:
            self._capture = None
            self._have_background = True
            self._bg_state = "ready"
            self._bg_source = f"captured {len(capture[0])} sets"
        self.get_logger().info(f"background ready: learnt from {len(capture[0])} synchronised sets")

    # ----------------------------------------------------------------------------------- watchdog
    def _on_watchdog(self) -> None:
        now = self.get_clock().now().nanoseconds
        limit = int(self._silent_timeout * 1e9)
        silent, never = [], []
        with self._lock:
            last = list(self._last_rx_ns)
            ooo = list(self._sync.stats.out_of_order)
            late = list(self._sync.stats.dropped["late"])
            unmatched = {r: sum(self._sync.stats.dropped[r]) for r in ("unmatched", "queue_full")}
            busy = self._set_drops["worker_busy"]
            times = list(self._times)[-30:]
        if busy > self._last_busy:
            mean = f"{1e3 * float(np.mean(times)):.1f} ms per set" if times else "no set finished yet"
            self._warn_every("busy", 10.0, f"processing does not keep up: {busy} synchronised sets dropped so far "
                                           f"({mean}); lower the camera rate or the resolution, raise 'workers', or "
                                           f"set 'max_samples'")
            self._last_busy = busy
        n_unmatched = unmatched["unmatched"] + unmatched["queue_full"]
        if n_unmatched > self._last_unmatched:
            self._warn_every("unmatched", 10.0,
                             f"{n_unmatched} images dropped without a set so far ({unmatched['unmatched']} with no "
                             f"partner within slop {self._slop:g} s, {unmatched['queue_full']} waiting too long); "
                             f"per camera: {self._sync.stats.dropped_by_stream()}")
            self._last_unmatched = n_unmatched
        for i, cam in enumerate(self._cameras):
            topic = self._subs[i].topic_name
            if last[i] is None:
                if now - self._start_ns > limit:
                    silent.append(topic)
                    never.append(i)
            elif now - last[i] > limit:
                silent.append(topic)
            bad = ooo[i] + late[i]
            if bad > self._last_ooo[i]:
                self._warn_every(("ooo", cam.name), 10.0,
                                 f"{topic}: {bad} images with out-of-order stamps so far ({late[i]} too late to "
                                 f"use)")
                self._last_ooo[i] = bad
        if not silent:
            return
        details = []
        for i in never:
            sub = self._subs[i]
            infos = self.get_publishers_info_by_topic(sub.topic_name)
            if not infos:
                details.append(f"{sub.topic_name}: no publishers")
                continue
            offers = []
            for info in infos:
                who = (info.node_namespace.rstrip("/") + "/" + info.node_name) if info.node_name else "?"
                why = _qos_mismatch(info.qos_profile, sub.qos_profile)
                if info.topic_type != "sensor_msgs/msg/Image":
                    why = (why + "; " if why else "") + f"its type is {info.topic_type}"
                offers.append(f"{who} offers {_qos_text(info.qos_profile, False)}"
                              + (f" -> incompatible: {why}" if why else " (compatible, not publishing yet?)"))
            details.append(f"{sub.topic_name}: {len(infos)} publisher(s), nothing arrived: {'; '.join(offers)}; "
                           f"this subscription asks {_qos_text(sub.qos_profile)}")
        text = (f"no images for {self._silent_timeout:g} s on: {', '.join(silent)}"
                + (". " + " | ".join(details) if details else ""))
        self._warn_every("silent", 10.0, text)

    # ----------------------------------------------------------------------------------- diagnostics
    @property
    def background_state(self) -> str:
        return self._bg_state

    def counters(self) -> dict:
        with self._lock:
            st = self._sync.stats
            times = list(self._times)
            return {
                "received": dict(zip(st.names, self._received)),
                "unsupported_encoding": dict(zip(st.names, self._bad_encoding)),
                "wrong_size": dict(zip(st.names, self._bad_size)),
                "sets_synchronised": self._sets_in,
                "sets_published": self._sets_published,
                "sets_dropped": dict(self._set_drops),
                "messages_dropped": {r: sum(st.dropped[r]) for r in DROP_REASONS},
                "out_of_order": dict(zip(st.names, st.out_of_order)),
                "time_per_set_ms": 1e3 * float(np.mean(times)) if times else float("nan"),
                "background": self._bg_state,
                "capture_progress": (len(self._capture[0]) if self._capture is not None else None),
            }

    def _on_diagnostics(self) -> None:
        now = self.get_clock().now()
        with self._lock:
            elapsed = max((now.nanoseconds - self._last_diag_ns) * 1e-9, 1e-9)
            self._last_diag_ns = now.nanoseconds
            rates = [c / elapsed for c in self._rx_window]
            self._rx_window = [0] * len(self._rx_window)
            set_rate = self._sets_window / elapsed
            self._sets_window = 0
        c = self.counters()
        times = list(self._times)
        values = [("background", c["background"] + (f" ({self._bg_source})" if self._bg_source else ""))]
        if c["capture_progress"] is not None:
            values.append(("background capture", f"{c['capture_progress']}/{self._capture_target} sets"))
        for cam, r in zip(self._cameras, rates):
            values.append((f"input rate {cam.name} (Hz)", f"{r:.2f}"))
        values += [
            ("set rate (Hz)", f"{set_rate:.2f}"),
            ("sets synchronised", str(c["sets_synchronised"])),
            ("sets published", str(c["sets_published"])),
            ("sets dropped", str(sum(c["sets_dropped"].values()))),
        ]
        values += [(f"sets dropped: {k}", str(v)) for k, v in sorted(c["sets_dropped"].items())]
        values += [(f"images dropped: {k}", str(v)) for k, v in c["messages_dropped"].items() if v]
        values += [
            ("images with unsupported encoding", str(sum(c["unsupported_encoding"].values()))),
            ("images with wrong size", str(sum(c["wrong_size"].values()))),
            ("images out of order", str(sum(c["out_of_order"].values()))),
            ("time per set mean (ms)", f"{c['time_per_set_ms']:.2f}" if times else "n/a"),
            ("time per set max (ms)", f"{1e3 * max(times):.2f}" if times else "n/a"),
        ]
        silent = [cam.name for cam, r in zip(self._cameras, rates) if r == 0.0]
        if self._bg_state == "missing":
            level, text = DiagnosticStatus.WARN, "no background: call ~/capture_background"
        elif silent:
            level, text = DiagnosticStatus.WARN, f"no images from {', '.join(silent)}"
        elif self._bg_state == "capturing":
            level, text = DiagnosticStatus.OK, "capturing the background"
        else:
            level, text = DiagnosticStatus.OK, f"publishing silhouettes at {set_rate:.1f} Hz"
        status = diagnostic_status(level, f"{self.get_name()}: synchronisation", text, values)
        self._diag_pub.publish(diagnostic_array(status, now.to_msg()))

    # ----------------------------------------------------------------------------------- shutdown
    def destroy_node(self):
        with self._cond:
            self._stop = True
            self._cond.notify_all()
        if self._worker.is_alive():
            self._worker.join(timeout=5.0)
        self._pool.shutdown(wait=True, cancel_futures=True)
        return super().destroy_node()


def main(args=None):
    return run_node(CameraSyncNode, NODE_NAME, args)


if __name__ == "__main__":
    raise SystemExit(main())
