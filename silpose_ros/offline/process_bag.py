"""``silpose process-bag``: estimate poses for a whole rosbag2 recording offline, without a ROS graph.

Pipeline per synchronised image set, the same steps the live nodes run:
  decode (``bag.image_to_array`` / ``compressed_to_array``, i.e. ``images.decode_image``) ->
  background subtraction, rectification, downscaling (``background.silhouettes_from_images``, what
  camera_sync's worker calls per set) -> ``PoseEstimator.estimate`` on the ``> 0`` masks.
Sets are formed by ``sync.ApproximateTimeSynchronizer`` with camera_sync's ``slop`` and ``queue_size``, fed in the
bag's log-time order (the order a live subscription sees). Raw images with an unsupported encoding or a size that
differs from the calibration are dropped before synchronisation, as camera_sync drops them.

Background: the first ``--background-sets`` synchronised sets (default: camera_sync's ``background_frames`` when a
parameter file sets it, else 10) are taken as the empty scene and not estimated; or the sets stamped within
``--background-range START:END`` (seconds after the bag's first message); or ``--background-dir`` (camera_sync's
``background_dir`` layouts). Estimation is deterministic: every set uses the configured seed, so results do not
depend on ``--jobs`` (single mode) and a resumed run writes what an uninterrupted one would (tracking continues
from the last pose in OUTPUT).

Parameters: ``--params`` takes the nodes' own files (``config/camera_sync.yaml``, ``config/estimator.yaml``, the
``config/preset_*.yaml`` presets); their ``camera_sync`` and ``estimator`` sections are read and live-only keys
(queues, timers, QoS) ignored. They are read, checked and turned into the core's configurations by the one
schema the nodes declare their parameters from (:mod:`silpose_ros.pipeline.params`), so a file gives the same
estimates here as in the nodes, and a key that is no parameter of its node is reported by name. Without a file
the nodes' defaults apply, including ``mode: tracking`` and ``restarts: 12``; options such as ``--mode`` and
``--nover`` override the files.

Output (a new rosbag2, Jazzy definitions and type hashes), every message with log time = the set's stamp and,
where the type has a header, header.stamp = the set's stamp:
  /joint_states                sensor_msgs/JointState (the avatar's joint names, rad / m; frame_id world_frame)
  /estimator/residual          std_msgs/Float64 (silhouette residual, 1 - IoU)
  /estimator/keypoints         visualization_msgs/MarkerArray, the estimator node's layout (a sphere per
                               keypoint, ns = its name; a LINE_LIST ns 'skeleton'), in world_frame
  /estimator/residual_image    sensor_msgs/Image rgb8, cameras side by side (--residual-images)
  /silhouettes/<camera>        sensor_msgs/Image mono8 0/255 at the working resolution, frame_id the camera's
                               optical frame (--silhouettes; also for sets without a person)
A set without a person (fewer than two cameras with a silhouette) is skipped; in tracking mode the next set then
starts from the silhouettes alone, as in the node.

Interruption: SIGINT/SIGTERM finish the frames already being computed, write them and close the bag (exit 130).
The writer flushes only between frames (every second), so a SIGKILL loses at most the last second; an MCAP
output then needs ``bag.repair`` (``--resume`` does it). ``--resume`` keeps every complete frame of OUTPUT,
recomputes the rest and swaps the finished bag in (see ``_Resume``).
"""
from __future__ import annotations

import argparse
import collections
import contextlib
import csv
import json
import math
import os
import shutil
import signal
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

PROG = "silpose process-bag"
DEFAULT_BACKGROUND_SETS = 10
JOINT_STATES = "/joint_states"
RESIDUAL = "/estimator/residual"
KEYPOINTS = "/estimator/keypoints"
RESIDUAL_IMAGE = "/estimator/residual_image"
SET_SKIP_REASONS = ("no_silhouette", "undecodable", "wrong_size", "error")
FLUSH_INTERVAL_S = 1.0


class ProcessBagError(RuntimeError):
    """A problem with the options, the parameter files, the input or the output; the message says which."""


# ================================================================================================ parameters
def read_param_files(paths):
    """The nodes' parameter files through the schema (silpose_ros.pipeline.params): later files win."""
    from silpose_ros.pipeline import params
    try:
        return params.read_param_files(paths)
    except params.ParamFileError as exc:
        raise ProcessBagError(f"--params {exc}") from None


@dataclass
class Settings:
    """Everything one run needs, after defaults < parameter files < command-line options."""
    sync: dict  # every camera_sync parameter (schema defaults filled in)
    est: dict  # every estimator parameter
    rig_file: str | None = None
    cameras: list[str] | None = None  # None: every camera of the rig
    resolution: tuple[int, int] = (160, 120)
    background_sets: int = DEFAULT_BACKGROUND_SETS
    background_range: tuple[float, float] | None = None
    background_dir: str | None = None

    # the nodes' parameters that the run reads, in the schema's types
    image_topic = property(lambda self: self.sync["image_topic"])
    silhouette_topic = property(lambda self: self.sync["silhouette_topic"])
    slop = property(lambda self: self.sync["slop"])
    queue_size = property(lambda self: self.sync["queue_size"])
    workers = property(lambda self: self.sync["workers"])
    background_scale = property(lambda self: self.sync["background_scale"])
    avatar_file = property(lambda self: self.est["avatar_file"] or None)
    body_height = property(lambda self: self.est["body_height"])
    world_frame = property(lambda self: self.est["world_frame"])
    mode = property(lambda self: self.est["mode"])

    def estimator_config(self):
        from silpose_ros.pipeline import params
        return params.estimator_config(self.est)

    def background_params(self):
        from silpose_ros.pipeline import params
        return params.background_params(self.sync)


def _parse_range(text: str) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in text.split(":"))
    except ValueError:
        raise ProcessBagError(f"--background-range must look like START:END in seconds, got {text!r}") from None
    if not (0 <= a < b):
        raise ProcessBagError(f"--background-range needs 0 <= START < END, got {text!r}")
    return a, b


def _agree(name: str, sync: dict, est: dict, cli, empty=("", None)):
    """One value for a parameter both nodes declare: the command line wins, else they must not contradict."""
    if cli is not None:
        return cli
    a, b = sync.get(name), est.get(name)
    if a in empty:
        return b
    if b in empty or b == a:
        return a
    raise ProcessBagError(f"camera_sync.{name} ({a!r}) and estimator.{name} ({b!r}) differ in the parameter "
                          f"files; make them agree or pass --{name.replace('_', '-')}")


def resolve_settings(args) -> tuple[Settings, list[str]]:
    from silpose_ros.core.cameras import parse_resolution
    from silpose_ros.pipeline import params

    files = read_param_files(args.params)
    notes = list(files.notes)
    if files.unknown:
        notes.append(f"unknown parameters (no parameter of the node), ignored: {', '.join(files.unknown)}")
    given_sync, given_est = files.given[params.CAMERA_SYNC], files.given[params.ESTIMATOR]
    shared = {}  # what both nodes declare must agree: one value for the whole run
    for name, cli in (("rig_file", None), ("cameras", args.cameras), ("resolution", args.resolution)):
        value = _agree(name, given_sync, given_est, cli, empty=("", None, []))
        if value not in ("", None, []):
            shared[name] = list(value) if name == "cameras" else value
    cli = {k: getattr(args, k) for k in ("mode", "nover", "nlimit", "seed", "restarts")
           if getattr(args, k) is not None}
    try:
        sync = params.resolve(params.CAMERA_SYNC, {**given_sync, **shared})
        est = params.resolve(params.ESTIMATOR, {**given_est, **shared, **cli})
        s = Settings(sync, est, rig_file=sync["rig_file"] or None, cameras=shared.get("cameras"),
                     resolution=parse_resolution(sync["resolution"]))
        s.background_params()
        s.estimator_config()
    except params.ParameterError as exc:
        raise ProcessBagError(str(exc)) from None
    chosen = [o for o in ("background_sets", "background_range", "background_dir") if getattr(args, o) is not None]
    if len(chosen) > 1:
        raise ProcessBagError("give only one of --background-sets, --background-range, --background-dir")
    # camera_sync's default (20) is for a live capture; offline the empty stretch at a bag's start is shorter
    s.background_sets = sync["background_frames"] if "background_frames" in given_sync else DEFAULT_BACKGROUND_SETS
    if args.background_sets is not None:
        s.background_sets = args.background_sets
    if args.background_range is not None:
        s.background_range = _parse_range(args.background_range)
    elif args.background_dir is not None:
        s.background_dir = args.background_dir
    elif args.background_sets is None and sync["background_dir"]:
        s.background_dir = sync["background_dir"]
    if s.background_sets < 2 and not (s.background_range or s.background_dir):
        raise ProcessBagError(f"--background-sets must be >= 2 (bandwidths come from consecutive frames), "
                              f"got {s.background_sets}")
    return s, notes


# ================================================================================================ per set
@dataclass
class SetTask:
    index: int
    stamp_ns: int
    # per camera: (msgtype, serialised CDR bytes or an already deserialised message)
    items: tuple


@dataclass
class FrameResult:
    index: int
    stamp_ns: int
    status: str  # 'ok' or one of SET_SKIP_REASONS
    detail: str = ""
    pose: np.ndarray | None = None
    residual: float = float("nan")
    keypoints: np.ndarray | None = None
    evaluations: int = 0
    seconds: float = 0.0  # the estimator's own time
    set_seconds: float = 0.0  # decode + silhouettes + estimate
    silhouettes: list | None = None
    residual_image: np.ndarray | None = None


@dataclass
class ProcessorSpec:
    """What a worker process needs to build its own processor (picklable)."""
    rig_file: str | None
    cameras: list[str]
    resolution: tuple[int, int]
    background_scale: float
    avatar_file: str | None
    body_height: float | None
    config: object  # EstimatorConfig
    backgrounds: list  # BackgroundModel per camera, learnt
    store: str  # rosbags typestore name of the input bag
    threads: int | None  # numba threads per process (None: numba's default, for a single process)
    camera_threads: int  # threads for the cameras of one set
    silhouettes: bool
    residual_image: bool
    previous: np.ndarray | None = None  # tracking: the pose to continue from (resume)


def load_cameras(rig_file: str | None, names: list[str] | None):
    from silpose_ros.core.cameras import CalibrationError, load_rig
    try:
        rig = load_rig(rig_file)
    except CalibrationError as exc:
        raise ProcessBagError(f"rig_file: {exc}") from None
    if not names:
        return rig
    by_name = {c.name: c for c in rig}
    unknown = [n for n in names if n not in by_name]
    if unknown or len(set(names)) != len(names):
        raise ProcessBagError(f"cameras must be distinct names from the rig ({', '.join(rig.names)}), got {names}")
    return replace(rig, cameras=tuple(by_name[n] for n in names))


class SetProcessor:
    """Decode -> silhouettes -> estimate for one synchronised set; one per process."""

    def __init__(self, spec: ProcessorSpec):
        from rosbags.typesys import Stores, get_typestore

        from silpose_ros.core.avatar import AvatarModel
        from silpose_ros.core.background import SilhouetteExtractor
        from silpose_ros.core.estimator import PoseEstimator
        from silpose_ros.core.evaluator import SilhouetteEvaluator

        self.spec = spec
        rig = load_cameras(spec.rig_file, spec.cameras)
        self.model = AvatarModel.load(spec.avatar_file, height=spec.body_height)
        w, h = spec.resolution
        self.extractors = [SilhouetteExtractor(c, w, h, model=bg, scale=spec.background_scale)
                           for c, bg in zip(rig, spec.backgrounds)]
        evaluator = SilhouetteEvaluator(rig.at_resolution(spec.resolution), self.model, threads=spec.threads)
        self.estimator = PoseEstimator(rig, self.model, spec.config, evaluator=evaluator)
        if self.estimator.turned_round_problem:
            print(f"{PROG}: warning: {self.estimator.turned_round_problem}", file=sys.stderr)
        if spec.previous is not None:
            self.estimator.previous = np.array(spec.previous, dtype=np.float64)
        self.typestore = get_typestore(Stores[spec.store])
        self._pool = ThreadPoolExecutor(spec.camera_threads) if spec.camera_threads > 1 else None

    def decode(self, msgtype: str, item) -> np.ndarray:
        return decode_item(self.typestore, msgtype, item)

    def process(self, task: SetTask) -> FrameResult:
        from silpose_ros.bag import ImageDecodeError
        from silpose_ros.core.background import BackgroundSizeError, silhouettes_from_images
        from silpose_ros.core.estimator import SilhouetteMissing

        t0 = time.perf_counter()
        r = FrameResult(task.index, task.stamp_ns, "ok")
        cams = [ex.camera for ex in self.extractors]
        try:
            images = []
            for cam, (msgtype, item) in zip(cams, task.items):
                try:
                    images.append(self.decode(msgtype, item))
                except ImageDecodeError as exc:
                    r.status, r.detail = "undecodable", f"{cam.name}: {exc}"
                    return r
            try:
                for ex, img in zip(self.extractors, images):
                    ex.check_size(img)
                sils = silhouettes_from_images(self.extractors, images, self._pool.map if self._pool else map)
            except BackgroundSizeError as exc:
                r.status, r.detail = "wrong_size", str(exc)
                return r
            if self.spec.silhouettes:
                r.silhouettes = sils
            masks = [s > 0 for s in sils]
            try:
                e = self.estimator.estimate(masks)
            except SilhouetteMissing as exc:
                # As the node does: tracking a person who left would start from a stale place.
                self.estimator.reset()
                r.status, r.detail = "no_silhouette", str(exc)
                return r
            r.pose, r.residual, r.keypoints = e.pose, float(e.residual), e.keypoints
            r.evaluations, r.seconds = int(e.evaluations), float(e.seconds)
            if self.spec.residual_image:
                from silpose_ros.core.residual import residual_image, tile
                rendered = self.estimator.evaluator.spans_masks(e.pose)
                r.residual_image = tile([residual_image(o, s) for o, s in zip(masks, rendered)])
            return r
        except Exception as exc:  # noqa: BLE001 - one bad set must not end a long batch
            r.status, r.detail = "error", f"{type(exc).__name__}: {exc}"
            return r
        finally:
            r.set_seconds = time.perf_counter() - t0


def decode_item(typestore, msgtype: str, item) -> np.ndarray:
    """An Image / CompressedImage (serialised or deserialised) -> array; raises bag.ImageDecodeError."""
    from silpose_ros.bag import COMPRESSED_TYPE, ImageDecodeError, compressed_to_array, image_to_array
    msg = item
    if isinstance(item, (bytes, bytearray, memoryview)):
        try:
            msg = typestore.deserialize_cdr(item, msgtype)
        except Exception as exc:  # noqa: BLE001 - any malformed CDR
            raise ImageDecodeError(f"cannot deserialise: {exc}") from exc
    if msgtype == COMPRESSED_TYPE:
        return compressed_to_array(msg)
    return image_to_array(msg)


_WORKER: SetProcessor | None = None


def _worker_init(spec: ProcessorSpec) -> None:
    global _WORKER
    # Ctrl-C reaches the whole process group; the parent decides what happens, workers just finish their frame.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # The processes share the cores: more threads each (numba's evaluator and chain kernels, OpenCV) would only
    # oversubscribe them.
    try:
        import cv2
        cv2.setNumThreads(1)
    except ImportError:  # pragma: no cover
        pass
    if spec.threads:
        import numba
        numba.set_num_threads(max(1, min(spec.threads, numba.config.NUMBA_NUM_THREADS)))
    _WORKER = SetProcessor(spec)


def _worker_run(task: SetTask) -> FrameResult:
    return _WORKER.process(task)


# ================================================================================================ input
@dataclass
class CameraTopic:
    camera: str
    topic: str
    msgtype: str
    count: int


def find_camera_topics(bag, cameras, pattern: str) -> list[CameraTopic]:
    """The image topic of each camera: ``<pattern>`` (Image) or ``<pattern>/compressed`` (CompressedImage)."""
    from silpose_ros.bag import COMPRESSED_TYPE, IMAGE_TYPE
    topics = bag.topics
    out, missing = [], []
    for cam in cameras:
        base = "/" + pattern.format(camera=cam).lstrip("/")
        wanted = ((base, IMAGE_TYPE), (base + "/compressed", COMPRESSED_TYPE))
        hit = next(((n, t) for n, t in wanted if n in topics and topics[n].msgtype == t), None)
        if hit is None:
            wrong = [f"{n} is {topics[n].msgtype}" for n, _ in wanted if n in topics]
            missing.append(f"{cam} (looked for {base} [Image] or {base}/compressed [CompressedImage]"
                           + (f"; {', '.join(wrong)}" if wrong else "") + ")")
            continue
        out.append(CameraTopic(cam, hit[0], hit[1], topics[hit[0]].count))
    if missing:
        have = "; ".join(f"{n} [{t.msgtype}, {t.count} msgs]" for n, t in topics.items()) or "none"
        raise ProcessBagError(f"{bag.path}: no image topic for camera(s) {'; '.join(missing)}. Topics in the bag: "
                              f"{have}")
    return out


class SetReader:
    """Image messages of the camera topics -> synchronised sets, with camera_sync's pre-sync checks."""

    def __init__(self, bag, ctopics: list[CameraTopic], rig, slop: float, queue_size: int, keep: str):
        from silpose_ros.pipeline.sets import ApproximateTimeSynchronizer
        self.bag, self.ctopics, self.rig = bag, ctopics, rig
        self.keep = keep  # 'bytes' (send to worker processes) or 'msg'
        self.by_topic = {ct.topic: i for i, ct in enumerate(ctopics)}
        self.sync = ApproximateTimeSynchronizer([ct.camera for ct in ctopics], queue_size, slop)
        n = len(ctopics)
        self.received = [0] * n
        self.undecodable = [0] * n
        self.wrong_size = [0] * n
        self.examples: dict[str, str] = {}
        self.read_error: str | None = None

    def sets(self, start_ns=None, stop_ns=None):
        from silpose_ros.bag import IMAGE_TYPE, BagError
        from silpose_ros.core import images
        from silpose_ros.core.stamps import stamp_to_ns
        it = self.bag.messages([ct.topic for ct in self.ctopics], start_ns=start_ns, stop_ns=stop_ns)
        while True:
            try:
                m = next(it)
            except StopIteration:
                return
            except BagError as exc:
                # Everything before the damage is good and has been handed out; say where reading stopped.
                self.read_error = str(exc)
                return
            i = self.by_topic[m.topic]
            cam = self.rig[i]
            self.received[i] += 1
            try:
                msg = self.bag.typestore.deserialize_cdr(m.data, m.msgtype)
            except Exception as exc:  # noqa: BLE001
                self.undecodable[i] += 1
                self.examples.setdefault("undecodable", f"{m.topic} at log time {m.log_time_ns}: cannot "
                                                        f"deserialise ({exc})")
                continue
            if m.msgtype == IMAGE_TYPE:
                if not images.is_supported(str(msg.encoding)):
                    self.undecodable[i] += 1
                    self.examples.setdefault("undecodable", f"{m.topic}: unsupported encoding {msg.encoding!r}")
                    continue
                if (msg.width, msg.height) != (cam.width, cam.height):
                    self.wrong_size[i] += 1
                    self.examples.setdefault("wrong_size", f"{m.topic}: image is {msg.width}x{msg.height}, the "
                                                           f"calibration of {cam.name} expects "
                                                           f"{cam.width}x{cam.height}")
                    continue
            stamp = stamp_to_ns(msg.header.stamp)
            item = (m.msgtype, m.data if self.keep == "bytes" else msg)
            yield from self.sync.add(i, stamp, item)

    def counters(self) -> dict:
        st = self.sync.stats
        names = [ct.camera for ct in self.ctopics]
        return {
            "images_read": dict(zip(names, self.received)),
            "images_undecodable": dict(zip(names, self.undecodable)),
            "images_wrong_size": dict(zip(names, self.wrong_size)),
            "images_unsynchronised": {r: sum(v) for r, v in st.dropped.items() if sum(v)}
            | ({"left_over": sum(self.sync.queued())} if sum(self.sync.queued()) else {}),
        }


# ================================================================================================ background
def learn_background(settings: Settings, bag, ctopics, rig, processor_for_decode) -> tuple[list, set, str]:
    """(BackgroundModel per camera, stamps of the sets used, description)."""
    from silpose_ros.core.background import BackgroundError, BackgroundModel, SilhouetteExtractor, load_camera_backgrounds
    params = settings.background_params()
    names = [c.name for c in rig]
    w, h = settings.resolution
    # Learnt through the extractors, as camera_sync does, so background_scale applies to learning too.
    extractors = [SilhouetteExtractor(c, w, h, BackgroundModel(c.name, params), settings.background_scale)
                  for c in rig]
    if settings.background_dir:
        shapes = {c.name: (c.height, c.width) for c in rig}
        try:
            stacks = load_camera_backgrounds(settings.background_dir, names, shapes)
            models = [ex.learn(stacks[ex.camera.name], params) for ex in extractors]
        except BackgroundError as exc:
            raise ProcessBagError(f"--background-dir: {exc}") from None
        return models, set(), f"loaded from {settings.background_dir}"
    reader = SetReader(bag, ctopics, rig, settings.slop, settings.queue_size, keep="msg")
    frames: list[list[np.ndarray]] = [[] for _ in names]
    used: set[int] = set()
    skipped = 0
    if settings.background_range:
        a, b = settings.background_range
        lo, hi = bag.start_ns + int(a * 1e9), bag.start_ns + int(b * 1e9)
        # Log times trail stamps by the transport delay; read a margin around the window and select by stamp.
        sets = reader.sets(start_ns=max(0, lo - 2_000_000_000), stop_ns=hi + 2_000_000_000)
        what = f"the sets stamped {a:g}..{b:g} s after the bag's start"
    else:
        lo, hi = None, None
        sets = reader.sets()
        what = f"the first {settings.background_sets} synchronised sets"
    for s in sets:
        if lo is not None:
            # A first image may be stamped a little before its log time, i.e. before the bag "starts".
            rel = max(0, s.stamp - bag.start_ns)
            if rel < lo - bag.start_ns:
                continue
            if rel > hi - bag.start_ns:
                break
        try:
            imgs = [processor_for_decode(mt, item) for mt, item in s.items]
        except ValueError:
            skipped += 1
            continue
        if any(img.shape[:2] != (c.height, c.width) for img, c in zip(imgs, rig)):
            skipped += 1
            continue
        for lst, img in zip(frames, imgs):
            lst.append(np.array(img, copy=True))
        used.add(s.stamp)
        if lo is None and len(used) >= settings.background_sets:
            break
    if reader.read_error and len(used) < 2:
        raise ProcessBagError(f"reading the background sets failed: {reader.read_error}")
    if len(used) < 2:
        c = reader.counters()
        raise ProcessBagError(f"the background needs at least 2 synchronised sets from {what}, found {len(used)} "
                              f"usable ({skipped} undecodable or of the wrong size); images read per camera: "
                              f"{c['images_read']}, dropped by the synchroniser: {c['images_unsynchronised']} "
                              f"(slop {settings.slop} s)")
    with ThreadPoolExecutor(settings.workers) as pool:
        models = list(pool.map(lambda a: a[0].learn(a[1], params), zip(extractors, frames)))
    note = f"learnt from {len(used)} sets ({what})" + (f"; {skipped} unusable sets skipped" if skipped else "")
    return models, used, note


# ================================================================================================ output
def output_topics(rig, settings: Settings, silhouettes: bool, residual_images: bool) -> dict[str, str]:
    from silpose_ros.bag import IMAGE_TYPE
    t = {JOINT_STATES: "sensor_msgs/msg/JointState", RESIDUAL: "std_msgs/msg/Float64",
         KEYPOINTS: "visualization_msgs/msg/MarkerArray"}
    if residual_images:
        t[RESIDUAL_IMAGE] = IMAGE_TYPE
    if silhouettes:
        for c in rig:
            t[silhouette_topic(settings, c.name)] = IMAGE_TYPE
    return t


def silhouette_topic(settings: Settings, camera: str) -> str:
    return "/" + settings.silhouette_topic.format(camera=camera).lstrip("/")


def write_frame(writer, r: FrameResult, model, rig, settings: Settings) -> None:
    """Estimated frames: joint_states first, silhouettes last (``_Resume`` relies on the order)."""
    from silpose_ros.bag import float64_msg, image_msg, joint_state_msg, keypoint_markers
    t = r.stamp_ns
    frame = settings.world_frame
    if r.status == "ok":
        writer.write(JOINT_STATES, t, joint_state_msg(model.joint_names, r.pose, t, frame))
        writer.write(RESIDUAL, t, float64_msg(r.residual))
        writer.write(KEYPOINTS, t, keypoint_markers(model.keypoint_names, r.keypoints, t, frame))
        if r.residual_image is not None:
            writer.write(RESIDUAL_IMAGE, t, image_msg(r.residual_image, t, frame))
    if r.silhouettes is not None:
        for cam, sil in zip(rig, r.silhouettes):
            writer.write(silhouette_topic(settings, cam.name), t, image_msg(sil, t, cam.frame_id))


def csv_columns(model) -> list[str]:
    cols = ["stamp", "stamp_ns"] + list(model.joint_names)
    for k in model.keypoint_names:
        cols += [f"{k}_x", f"{k}_y", f"{k}_z"]
    return cols + ["residual", "evaluations", "seconds"]


def csv_row(r: FrameResult) -> list[str]:
    row = [f"{r.stamp_ns * 1e-9:.9f}", str(r.stamp_ns)]
    row += [repr(float(v)) for v in r.pose]
    row += [f"{float(v):.6f}" for v in np.asarray(r.keypoints).reshape(-1)]
    return row + [repr(float(r.residual)), str(r.evaluations), f"{r.seconds:.6f}"]


class _Resume:
    """What an interrupted OUTPUT already holds.

    A frame is complete when every topic this run writes for it is there: estimated frames have joint_states,
    residual, keypoints (and the residual image and silhouettes when those were asked for); a frame without a
    person has only its silhouettes. Because joint_states is written first and silhouettes last, a frame cut
    off half-way can never pass for either kind. Complete frames are copied into a new bag next to OUTPUT,
    the rest is computed again, and the new bag replaces OUTPUT at the end (or on Ctrl-C): the old OUTPUT stays
    intact until then, so a kill during a resumed run loses only that run's progress.
    """

    def __init__(self, out: Path, expected_topics: dict[str, str], storage_opt: str | None):
        from silpose_ros.bag import BagError, open_reader, repair
        self.out = out
        self.tmp = out.with_name(out.name + ".resume-tmp")
        self.old = out.with_name(out.name + ".resume-old")
        self.notes: list[str] = []
        if not out.exists() and self.old.exists():
            os.replace(self.old, out)  # killed between the two renames of the swap
            self.notes.append(f"restored {out} from {self.old.name}")
        if self.tmp.exists():
            shutil.rmtree(self.tmp)
        self.repaired = False
        try:
            bag = open_reader(out)
            if bag.warnings:
                bag.close()
                raise BagError("; ".join(bag.warnings))
        except BagError as exc:
            try:
                repair(out)
            except BagError as exc2:
                raise ProcessBagError(f"--resume: {out} cannot be read ({exc}) nor repaired ({exc2})") from None
            self.repaired = True
            self.notes.append(f"repaired {out} (its writer was killed)")
            bag = open_reader(out)
        self.bag = bag
        self.storage = bag.storage
        if storage_opt and storage_opt != self.storage:
            bag.close()
            raise ProcessBagError(f"--resume: {out} is a {self.storage} bag, --storage asks for {storage_opt}")
        have = {n: t.msgtype for n, t in bag.topics.items()}
        if have != expected_topics:
            bag.close()
            extra = sorted(set(have) - set(expected_topics))
            lack = sorted(set(expected_topics) - set(have))
            raise ProcessBagError(
                f"--resume: {out} was written with other options (topics there and not asked for now: "
                f"{', '.join(extra) or 'none'}; asked for and not there: {', '.join(lack) or 'none'}); resume with "
                "the same --silhouettes / --residual-images / --cameras, or start again with --overwrite")
        self.qos = {n: list(t.qos) for n, t in bag.topics.items()}
        present: dict[int, set] = collections.defaultdict(set)
        last_pose = None
        for m in bag.messages():
            present[m.log_time_ns].add(m.topic)
        sil_topics = {t for t in expected_topics if t not in (JOINT_STATES, RESIDUAL, KEYPOINTS, RESIDUAL_IMAGE)}
        est_topics = set(expected_topics)
        self.done: set[int] = set()
        self.estimated: set[int] = set()
        for stamp, topics in present.items():
            if JOINT_STATES in topics:
                ok = est_topics <= topics
                if ok:
                    self.estimated.add(stamp)
            else:
                ok = bool(sil_topics) and topics == sil_topics
            if ok:
                self.done.add(stamp)
        self.dropped_partial = len(present) - len(self.done)
        if self.estimated:
            last = max(self.estimated)
            for m in bag.messages([JOINT_STATES], start_ns=last, stop_ns=last + 1, decode=True):
                last_pose = np.asarray(m.msg.position, dtype=np.float64)
        self.last_pose = last_pose

    def copy_into(self, writer) -> int:
        n = 0
        for m in self.bag.messages():
            if m.log_time_ns in self.done:
                writer.write_raw(m.topic, m.log_time_ns, m.data)
                n += 1
        return n

    def swap(self) -> None:
        self.bag.close()
        os.replace(self.out, self.old)
        os.replace(self.tmp, self.out)
        shutil.rmtree(self.old, ignore_errors=True)


# ================================================================================================ progress
def _hms(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "--:--"
    s = int(round(seconds))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60:02d}:{s % 60:02d}"


class Progress:
    """A bar with rate and ETA when stderr is a terminal; otherwise one log line every ``every`` sets."""

    def __init__(self, total: int, every: int, stream=None, enabled: bool = True):
        self.stream = stream or sys.stderr
        self.tty = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.enabled = enabled
        self.total = max(0, int(total))
        self.every = max(1, int(every))
        self.t0 = time.monotonic()
        self._last_draw = 0.0
        self._last_logged = 0

    def update(self, done: int, estimated: int, skipped: int, final: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        elapsed = max(now - self.t0, 1e-9)
        rate = done / elapsed
        total = max(self.total, done)
        eta = (total - done) / rate if rate > 0 else float("inf")
        if self.tty:
            if not final and now - self._last_draw < 0.1:
                return
            self._last_draw = now
            frac = done / total if total else 1.0
            width = 28
            bar = "#" * int(frac * width) + "-" * (width - int(frac * width))
            self.stream.write(f"\r[{bar}] {done}/{total} sets {100 * frac:3.0f}%  {rate:5.2f} sets/s  "
                              f"ETA {_hms(eta)}  estimated {estimated}, skipped {skipped} ")
            if final:
                self.stream.write("\n")
            self.stream.flush()
        elif final or done - self._last_logged >= self.every:
            self._last_logged = done
            self.stream.write(f"{PROG}: {done}/{total} sets, {estimated} estimated, {skipped} skipped, "
                              f"{rate:.2f} sets/s, elapsed {_hms(elapsed)}"
                              + ("" if final else f", ETA {_hms(eta)}") + "\n")
            self.stream.flush()


# ================================================================================================ command
def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", metavar="INPUT", help="rosbag2 directory, or a bare .db3 / .mcap file")
    parser.add_argument("output", metavar="OUTPUT", help="rosbag2 directory to write (must not exist; see "
                                                         "--overwrite, --resume)")
    parser.add_argument("--params", metavar="FILE", action="append", default=[],
                        help="ROS 2 parameter file with camera_sync: and/or estimator: sections (the nodes' "
                             "files, e.g. config/camera_sync.yaml); repeatable, later files win")
    parser.add_argument("--cameras", nargs="+", metavar="CAM", help="cameras to use, in order (default: the "
                        "parameter files' cameras, else all cameras of the rig)")
    parser.add_argument("--storage", choices=("sqlite3", "mcap"), help="output format (default: the input's)")
    bg = parser.add_argument_group("background (one of)")
    bg.add_argument("--background-sets", type=int, metavar="N",
                    help=f"learn from the first N synchronised sets, which must show the empty scene (default: "
                         f"camera_sync's background_frames from --params, else {DEFAULT_BACKGROUND_SETS}); these "
                         "sets are not estimated")
    bg.add_argument("--background-range", metavar="START:END",
                    help="learn from the sets stamped START..END seconds after the bag's first message")
    bg.add_argument("--background-dir", metavar="DIR", help="load backgrounds (camera_sync's background_dir "
                    "layouts: DIR/<camera>/*.png, DIR/<camera>.npz, or one .npz)")
    est = parser.add_argument_group("estimation (override the parameter files)")
    est.add_argument("--mode", choices=("single", "tracking"),
                     help="single: every set from the silhouettes alone (the paper; parallel with --jobs); "
                          "tracking: start from the previous estimate, in order (the estimator node's default)")
    est.add_argument("--resolution", help="working resolution, e.g. 160x120")
    est.add_argument("--nover", type=int, help="evaluations per temperature step / DOF (an integer, as in the "
                     "parameter files)")
    est.add_argument("--nlimit", type=int, help="accepted moves that end a step / DOF (an integer)")
    est.add_argument("--restarts", type=int, help="annealing chains per set (single mode)")
    est.add_argument("--seed", type=int, help="annealing seed (every set uses it: results are reproducible)")
    parser.add_argument("--jobs", type=int, default=1, metavar="N",
                        help="worker processes in single mode (0: one per CPU); tracking runs in order. One "
                             "process already runs its annealing chains on every core (numba threads), so more "
                             "processes pay off only with more cores than chains")
    out = parser.add_argument_group("output")
    out.add_argument("--silhouettes", action="store_true", help="also write /silhouettes/<camera>")
    out.add_argument("--residual-images", action="store_true", help="also write /estimator/residual_image")
    out.add_argument("--csv", metavar="FILE", help="one row per estimated set: stamp, joints, keypoints, "
                                                   "residual, evaluations, seconds")
    out.add_argument("--json", metavar="FILE", help="write the summary as JSON")
    out.add_argument("--overwrite", action="store_true", help="replace an existing OUTPUT bag")
    out.add_argument("--resume", action="store_true",
                     help="continue an interrupted OUTPUT: keep its complete frames, compute the rest")
    parser.add_argument("--log-every", type=int, default=50, metavar="N",
                        help="without a terminal, log progress every N sets (default 50)")
    parser.add_argument("--quiet", action="store_true", help="no progress output")


class _SignalGuard:
    """SIGINT and SIGTERM raise KeyboardInterrupt, except while a frame is being written (the signal then waits
    until the frame is complete, so a bag never ends in half a frame) or while the output is being closed (then
    it is ignored: a second Ctrl-C must not break the closing)."""

    def __init__(self):
        self.pending: str | None = None
        self.depth = 0
        self.closing = False
        self._old: dict = {}

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[sig] = signal.signal(sig, self._handle)
            except ValueError:  # not the main thread: leave signals to whoever owns them
                pass
        return self

    def __exit__(self, *exc):
        for sig, handler in self._old.items():
            signal.signal(sig, handler)
        return False

    def _handle(self, signum, frame):
        name = signal.Signals(signum).name
        if self.closing:
            return
        if self.depth:
            self.pending = self.pending or name
            return
        raise KeyboardInterrupt(name)

    @contextlib.contextmanager
    def critical(self):
        self.depth += 1
        try:
            yield
        finally:
            self.depth -= 1
        if not self.depth and self.pending and not self.closing:
            name, self.pending = self.pending, None
            raise KeyboardInterrupt(name)


def check_output_location(inp: Path, out: Path) -> None:
    """Refuse, before any work, an OUTPUT that is, holds or lies inside INPUT (whatever --overwrite says); the
    rule is silpose_ros.bag's (beside a bare .db3/.mcap is fine), on the paths with links resolved."""
    from silpose_ros.bag import overlaps_input
    if overlaps_input(out.resolve(), inp.resolve()):
        raise ProcessBagError(f"refusing to write {out}: it would overwrite or write into the input {inp}")


def _err(text: str) -> None:
    print(f"{PROG}: error: {text}", file=sys.stderr)


def run(args) -> int:
    with _SignalGuard() as guard:
        try:
            return _run(args, guard)
        except ProcessBagError as exc:
            _err(str(exc))
            return 1
        except KeyboardInterrupt as exc:
            print(f"{PROG}: interrupted ({exc or 'SIGINT'}) before any frame was written", file=sys.stderr)
            return 130


def _run(args, guard) -> int:
    from silpose_ros.bag import BagError, open_reader
    from silpose_ros.core.avatar import AvatarError, AvatarModel

    t_start = time.monotonic()
    settings, notes = resolve_settings(args)
    for n in notes:
        print(f"{PROG}: note: {n}", file=sys.stderr)
    inp, out = Path(args.input), Path(args.output)
    if args.overwrite and args.resume:
        raise ProcessBagError("--overwrite and --resume exclude each other")
    check_output_location(inp, out)
    if out.exists() and not (args.overwrite or args.resume):
        raise ProcessBagError(f"{out} exists already; pass --overwrite to replace it or --resume to continue it")
    jobs = args.jobs if args.jobs > 0 else (os.cpu_count() or 1)
    if settings.mode == "tracking" and jobs > 1:
        print(f"{PROG}: note: tracking mode runs the sets in order; --jobs {jobs} ignored", file=sys.stderr)
        jobs = 1
    rig = load_cameras(settings.rig_file, settings.cameras)
    try:
        model = AvatarModel.load(settings.avatar_file, height=settings.body_height)
    except AvatarError as exc:
        raise ProcessBagError(f"avatar: {exc}") from None
    try:
        bag = open_reader(inp)
    except FileNotFoundError as exc:
        raise ProcessBagError(str(exc)) from None
    except BagError as exc:
        hint = " (process-bag never modifies its input: repair a copy)" if "repair" in str(exc) else ""
        raise ProcessBagError(f"cannot read the input: {exc}{hint}") from None
    with bag:
        return _process(args, guard, settings, rig, model, bag, inp, out, jobs, t_start)


def _process(args, guard, settings, rig, model, bag, inp, out, jobs, t_start) -> int:
    from silpose_ros.bag import BagError, BagWriter

    for w in bag.warnings:
        print(f"{PROG}: warning: input: {w}", file=sys.stderr)
    ctopics = find_camera_topics(bag, rig.names, settings.image_topic)
    config = settings.estimator_config()
    spec = ProcessorSpec(settings.rig_file, rig.names, settings.resolution, settings.background_scale,
                         settings.avatar_file,
                         settings.body_height, config, [], bag.store_name.name,
                         None if jobs == 1 else max(1, (os.cpu_count() or 1) // jobs),
                         settings.workers if jobs == 1 else 1, args.silhouettes, args.residual_images)
    t_bg = time.monotonic()
    models, bg_stamps, bg_note = learn_background(
        settings, bag, ctopics, rig, lambda mt, item: decode_item(bag.typestore, mt, item))
    bg_seconds = time.monotonic() - t_bg
    print(f"{PROG}: background {bg_note} ({bg_seconds:.1f} s)", file=sys.stderr)
    spec.backgrounds = models

    topics = output_topics(rig, settings, args.silhouettes, args.residual_images)
    resume = None
    if args.resume and (out.exists() or out.with_name(out.name + ".resume-old").exists()):
        resume = _Resume(out, topics, args.storage)
        for n in resume.notes:
            print(f"{PROG}: note: {n}", file=sys.stderr)
        storage = resume.storage
        if settings.mode == "tracking" and resume.last_pose is not None:
            spec.previous = resume.last_pose
        print(f"{PROG}: resuming: {len(resume.done)} complete frames in {out}"
              + (f", {resume.dropped_partial} incomplete ones dropped" if resume.dropped_partial else ""),
              file=sys.stderr)
    else:
        if args.resume:
            print(f"{PROG}: note: {out} does not exist; starting afresh", file=sys.stderr)
        storage = args.storage or bag.storage
    target = resume.tmp if resume else out
    try:
        writer = BagWriter(target, storage, overwrite=args.overwrite, inputs=[inp], flush_interval_s=-1)
    except BagError as exc:
        if resume:
            resume.bag.close()
        raise ProcessBagError(str(exc)) from None

    counts = collections.Counter()
    residuals: list[float] = []
    examples: dict[str, str] = {}
    state = {"interrupted": None, "error": None}
    csv_file = None
    done_stamps = resume.done if resume else set()
    upper = min((ct.count for ct in ctopics), default=0)  # sets cannot outnumber the sparsest camera's images
    progress = Progress(max(0, upper - len(bg_stamps) - len(done_stamps)), args.log_every, enabled=not args.quiet)
    reader = SetReader(bag, ctopics, rig, settings.slop, settings.queue_size, keep="bytes" if jobs > 1 else "msg")
    pool = None
    t_main = time.monotonic()
    last_flush = time.monotonic()

    emitted: list[float] = []  # monotonic time of every frame written, for the start-up cost and steady rate

    def emit(r: FrameResult):
        nonlocal last_flush
        emitted.append(time.monotonic())
        with guard.critical():
            write_frame(writer, r, model, rig, settings)
            if r.status == "ok":
                counts["estimated"] += 1
                residuals.append(r.residual)
                if csv_file is not None:
                    csv_file[1].writerow(csv_row(r))
                    csv_file[0].flush()
            else:
                counts[r.status] += 1
                examples.setdefault(r.status, f"set stamped {r.stamp_ns}: {r.detail}")
            # Flushing only here keeps whole frames on disk whatever kills the process.
            if time.monotonic() - last_flush >= FLUSH_INTERVAL_S:
                writer.flush()
                last_flush = time.monotonic()
        progress.update(counts["estimated"] + sum(counts[k] for k in SET_SKIP_REASONS), counts["estimated"],
                        sum(counts[k] for k in SET_SKIP_REASONS))

    def tasks():
        for s in reader.sets():
            counts["sets"] += 1
            if s.stamp in bg_stamps:
                counts["background"] += 1
            elif s.stamp in done_stamps:
                counts["already_done"] += 1
            else:
                yield SetTask(counts["sets"] - 1, s.stamp, s.items)

    try:
        with guard.critical():
            for name, msgtype in topics.items():
                writer.add_topic(name, msgtype, qos=resume.qos.get(name) if resume else None)
            if resume:
                resume.copy_into(writer)
            writer.flush()
            if args.csv:
                csv_file = _open_csv(Path(args.csv), model, resume)
        if jobs == 1:
            proc = SetProcessor(spec)
            for task in tasks():
                emit(proc.process(task))
        else:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor
            # spawn: forking a parent that has started numba/OpenMP thread pools or GL contexts can hang.
            pool = ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn"),
                                       initializer=_worker_init, initargs=(spec,))
            inflight: collections.deque = collections.deque()
            try:
                # A future leaves the queue only once its result is in hand, so an interrupt while waiting
                # cannot lose it and the output stays an unbroken prefix of the recording.
                for task in tasks():
                    inflight.append(pool.submit(_worker_run, task))
                    while len(inflight) >= 2 * jobs:
                        r = inflight[0].result()
                        inflight.popleft()
                        emit(r)
                while inflight:
                    r = inflight[0].result()
                    inflight.popleft()
                    emit(r)
            except KeyboardInterrupt:
                # Frames already being computed are finished and kept (in order); nothing new starts.
                guard.closing = True
                for f in inflight:
                    f.cancel()
                for f in inflight:
                    if f.cancelled():
                        break
                    try:
                        emit(f.result())
                    except Exception:  # noqa: BLE001
                        break
                raise
    except KeyboardInterrupt as exc:
        state["interrupted"] = str(exc) or "SIGINT"
    except Exception as exc:  # noqa: BLE001 - keep what was written; report below
        state["error"] = f"{type(exc).__name__}: {exc}"
    finally:
        guard.closing = True
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
        writer.close()
        if csv_file is not None:
            csv_file[0].close()
        if resume:
            resume.swap()
        guard.closing = False
    progress.update(counts["estimated"] + sum(counts[k] for k in SET_SKIP_REASONS), counts["estimated"],
                    sum(counts[k] for k in SET_SKIP_REASONS), final=True)
    if reader.read_error:
        state["error"] = state["error"] or f"input: {reader.read_error}"
    summary = _summary(args, settings, bag, out, storage, jobs, counts, residuals, reader, examples, bg_note,
                       bg_seconds, len(bg_stamps), time.monotonic() - t_main, time.monotonic() - t_start, state,
                       resume, topics, [t - t_main for t in emitted])
    _print_summary(summary)
    if args.json:
        Path(args.json).write_text(json.dumps(summary, indent=2, default=str) + "\n")
    if state["interrupted"]:
        return 130
    return 1 if state["error"] else 0

def _open_csv(path: Path, model, resume):
    cols = csv_columns(model)
    kept = []
    if resume is not None and path.exists():
        with path.open(newline="") as fh:
            rows = list(csv.reader(fh))
        if rows and rows[0] == cols:
            kept = [r for r in rows[1:] if len(r) == len(cols) and r[1].isdigit() and int(r[1]) in resume.estimated]
        else:
            print(f"{PROG}: warning: {path} has other columns; its old rows are dropped", file=sys.stderr)
        if len(kept) < len(resume.estimated):
            print(f"{PROG}: warning: {path} lacks {len(resume.estimated) - len(kept)} of the frames already in "
                  "the bag (they are not estimated again)", file=sys.stderr)
    fh = path.open("w", newline="")
    w = csv.writer(fh)
    w.writerow(cols)
    w.writerows(kept)
    fh.flush()
    return fh, w


def _summary(args, settings, bag, out, storage, jobs, counts, residuals, reader, examples, bg_note, bg_seconds,
             n_bg, main_seconds, total_seconds, state, resume, topics, emitted) -> dict:
    c = reader.counters()
    est = counts["estimated"]
    # After the first frame, workers are started and kernels loaded: the rate a long recording sees.
    steady = (len(emitted) - 1) / (emitted[-1] - emitted[0]) if len(emitted) > 2 and emitted[-1] > emitted[0] \
        else None
    return {
        "input": str(bag.path), "output": str(out), "storage": storage,
        "status": "interrupted" if state["interrupted"] else ("error" if state["error"] else "ok"),
        "error": state["error"], "interrupted_by": state["interrupted"],
        "mode": settings.mode, "jobs": jobs, "resolution": list(settings.resolution),
        "anneal": asdict(settings.estimator_config().anneal),
        "restarts": settings.estimator_config().restarts,
        "background": bg_note, "background_sets": n_bg, "background_seconds": bg_seconds,
        "sets_synchronised": counts["sets"],
        "sets_estimated": est,
        "sets_already_done": counts["already_done"],
        # read and synchronised, but an interruption or error came first
        "sets_unprocessed": counts["sets"] - counts["background"] - counts["already_done"] - est
        - sum(counts[k] for k in SET_SKIP_REASONS),
        "sets_skipped": {k: counts[k] for k in SET_SKIP_REASONS if counts[k]},
        "skip_examples": {**reader.examples, **examples},
        **c,
        "mean_residual": float(np.mean(residuals)) if residuals else None,
        "seconds": main_seconds, "total_seconds": total_seconds,
        "sets_per_second": est / main_seconds if main_seconds > 0 else None,
        "first_frame_seconds": emitted[0] if emitted else None,
        "steady_sets_per_second": steady,
        "resume": ({"kept_frames": len(resume.done), "dropped_partial": resume.dropped_partial,
                    "repaired": resume.repaired} if resume else None),
        "topics": topics,
    }


def _print_summary(s: dict) -> None:
    lines = [f"{PROG}: {s['status']}" + (f" ({s['error']})" if s["error"] else "")
             + (f" by {s['interrupted_by']}; the output holds every frame finished so far" if s["interrupted_by"]
                else ""),
             f"  input     {s['input']}",
             f"  output    {s['output']} ({s['storage']})",
             f"  images    read {sum(s['images_read'].values())}, undecodable "
             f"{sum(s['images_undecodable'].values())}, wrong size {sum(s['images_wrong_size'].values())}, "
             f"unsynchronised {sum(s['images_unsynchronised'].values())}"
             + (" (" + ", ".join(f"{k} {v}" for k, v in s["images_unsynchronised"].items()) + ")"
                if s["images_unsynchronised"] else ""),
             f"  sets      {s['sets_synchronised']} synchronised: {s['background_sets']} background, "
             + (f"{s['sets_already_done']} already in the output, " if s["resume"] else "")
             + f"{s['sets_estimated']} estimated, {sum(s['sets_skipped'].values())} skipped"
             + (" (" + ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in s["sets_skipped"].items()) + ")"
                if s["sets_skipped"] else "")
             + (f", {s['sets_unprocessed']} not processed" if s["sets_unprocessed"] else "")]
    for k, v in s["skip_examples"].items():
        lines.append(f"            e.g. {k.replace('_', ' ')}: {v}")
    mr = s["mean_residual"]
    rate = s["sets_per_second"]
    lines.append(f"  residual  mean {mr:.4f}" if mr is not None else "  residual  n/a (nothing estimated)")
    lines.append(f"  time      {s['total_seconds']:.1f} s (background {s['background_seconds']:.1f} s, estimation "
                 f"{s['seconds']:.1f} s" + (f", {rate:.2f} sets/s with {s['jobs']} job(s))" if rate else ")"))
    if s["steady_sets_per_second"]:
        lines.append(f"            first set after {s['first_frame_seconds']:.1f} s, then "
                     f"{s['steady_sets_per_second']:.2f} sets/s")
    print("\n".join(lines))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="process_bag", description=__doc__.splitlines()[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
