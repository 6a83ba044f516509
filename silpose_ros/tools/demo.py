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
``silpose demo``.

The whole pipeline on a simulated room, through a real ROS 2 graph, in one process.

    silpose demo [--frames 20] [--mode tracking] [--resolution 160x120] [--nover 10 --nlimit 5]
    [--seed 0]
                 [--figure silpose_demo.png] [--json FILE] [--record BAG] [--bench]

Three nodes share one MultiThreadedExecutor and talk over DDS on loopback:

- ``demo_cameras``, a stand-in for four camera drivers: 640x480 rgb8 images of the textured room
  (:func:`silpose_ros.sim.scene.room_images`) on ``<camera>/image_raw`` for the default rig's
  cameras, one stamp per set, ``frame_id`` = the camera's optical frame. First empty-room frames,
  from which camera_sync learns its background (``learn_background_on_start``), then the avatar
  moving through a built-in seeded motion (:func:`demo_motion`: walking along a loop, turning with
  the path, swinging and now and then waving the arms, feet on the floor). It publishes the ground
  truth on ``demo_cameras/ground_truth`` (JointState, same stamps).
- ``camera_sync`` and ``estimator``, the package's nodes, configured by parameter overrides.

By default the stand-in publishes the next set once the estimate of the last one has arrived
(``--rate 0``), so every frame is estimated and scored; ``--rate HZ`` runs it free, as real cameras
do, and the estimator takes the newest set (frame policy ``latest``). The ground truth is only used
for scoring: the estimator sees nothing but the silhouettes camera_sync extracts from the colour
images, and the scores come from the joint_states it publishes. Output: one line per frame, a
summary, a figure like the paper's Fig. 1 (rows: cameras; columns: colour image, silhouette,
estimated avatar over the image, residual image) and optionally JSON and a rosbag2.

``--bench`` adds a second phase: the stand-in publishes the recorded sets at 30 Hz and
camera_sync's time per set (four 640x480 cameras) says whether it keeps up; the table reports it
with the estimator's tracking-mode frame rate and error from the first phase.

Discovery stays on this machine: unless set, ``ROS_AUTOMATIC_DISCOVERY_RANGE`` becomes
``LOCALHOST`` and ``ROS_DOMAIN_ID`` becomes ``DEFAULT_DOMAIN_ID`` (the command says so on stderr).
"""

from __future__ import annotations

import json
import math
import os
import platform
import sys
import threading
import time

import numpy as np


DEFAULT_DOMAIN_ID = '61'
FRAME_INTERVAL_S = (
    1.0 / 15.0
)  # simulated time between two sets of the motion (stamps advance by wall time)
CELL = (320, 240)  # figure cell size


# -----------------------------------------------------------------------------------------------
# motion
def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def demo_motion(
    model, rig, n_frames: int, seed: int = 0, dt: float = FRAME_INTERVAL_S
) -> np.ndarray:
    """
    Return a smooth, seeded walk.

    (n_frames, D) poses, each fully visible in every camera, feet on the floor.

    The person walks along an ellipse around the capture volume's centre (heading = direction of
    travel, so they turn continuously), with a gait whose phase follows the distance walked: hips
    swing in antiphase, knees flex in the swing, arms swing against the legs, the spine
    counter-rotates. One arm waves now and then (raised sideways, elbow oscillating), blended in
    and out smoothly.
    """
    from silpose_ros.core.poses import fully_visible, on_floor

    rng = np.random.default_rng(seed)
    cx, cy = rig.volume.center[:2]
    ax, ay = rng.uniform(0.9, 1.3), rng.uniform(0.45, 0.65)
    speed = rng.uniform(0.6, 0.8)  # m/s
    stride = rng.uniform(1.1, 1.3)  # m per gait cycle
    s = rng.uniform(0, 2 * np.pi)  # position on the ellipse
    direction = 1.0 if rng.random() < 0.5 else -1.0
    hip_amp, knee_amp, arm_amp = (
        rng.uniform(0.3, 0.45),
        rng.uniform(0.5, 0.8),
        rng.uniform(0.25, 0.45),
    )
    wave_side = 'left' if rng.random() < 0.5 else 'right'
    wave_period = rng.uniform(3.0, 4.0)  # s between waves
    wave_start = rng.uniform(0.0, 0.5)
    phase = rng.uniform(0, 2 * np.pi)
    for shrink in (1.0, 0.8, 0.6, 0.4):
        poses = []
        s_k, phase_k = s, phase
        for k in range(n_frames):
            t = k * dt
            x, y = cx + shrink * ax * np.cos(s_k), cy + shrink * ay * np.sin(s_k)
            dx, dy = -shrink * ax * np.sin(s_k) * direction, shrink * ay * np.cos(s_k) * direction
            heading = math.atan2(dy, dx)
            sin_g, cos_g = math.sin(phase_k), math.cos(phase_k)
            q = {
                'root_x': x,
                'root_y': y,
                'root_yaw': heading,
                'left_hip_pitch': 0.1 + hip_amp * sin_g,
                'right_hip_pitch': 0.1 - hip_amp * sin_g,
                'left_knee': 0.15 + knee_amp * max(0.0, -cos_g),
                'right_knee': 0.15 + knee_amp * max(0.0, cos_g),
                'left_hip_roll': 0.05,
                'right_hip_roll': 0.05,
                'left_shoulder_pitch': -arm_amp * sin_g,
                'right_shoulder_pitch': arm_amp * sin_g,
                'left_shoulder_roll': 0.15,
                'right_shoulder_roll': 0.15,
                'left_elbow': 0.35 + 0.15 * max(0.0, -sin_g),
                'right_elbow': 0.35 + 0.15 * max(0.0, sin_g),
                'spine_yaw': -0.12 * sin_g,
                'spine_pitch': 0.05,
                'neck_pitch': 0.05 + 0.05 * math.sin(0.7 * t),
            }
            # waving: up within 0.5 s, 1.5 s of waving, down within 0.5 s, once per wave period
            u = (t - wave_start) % wave_period
            w = float(_smoothstep(u / 0.5) * (1.0 - _smoothstep((u - 2.0) / 0.5)))
            if w > 0:
                q[f'{wave_side}_shoulder_roll'] = (1 - w) * 0.15 + w * 2.3
                q[f'{wave_side}_shoulder_pitch'] = (1 - w) * q[
                    f'{wave_side}_shoulder_pitch'
                ] + w * 0.3
                q[f'{wave_side}_elbow'] = (1 - w) * q[f'{wave_side}_elbow'] + w * (
                    0.9 + 0.6 * math.sin(2 * np.pi * 1.5 * t)
                )
            poses.append(model.pose(**q))
            # advance along the path by speed * dt (arc length), and the gait by the distance
            # walked
            ds = speed * dt / max(math.hypot(dx, dy), 1e-6)
            s_k += direction * ds
            phase_k += 2 * np.pi * speed * dt / stride
        q = model.clip(on_floor(model, np.array(poses)))
        if fully_visible(model, rig, q).all():
            return q
    raise RuntimeError(f'the demo motion does not fit into the views of {rig.source}')


# -----------------------------------------------------------------------------------------------
# CLI
def add_arguments(parser):
    parser.add_argument(
        '--frames', type=int, default=20, help='frames of motion to estimate (default 20)'
    )
    # the defaults are the nodes' (silpose_ros.pipeline.params); None: from --params, else that
    # default
    parser.add_argument(
        '--params',
        action='append',
        default=[],
        metavar='FILE',
        help='parameter files for the nodes (camera_sync and estimator sections; later files '
        'win); the options below override them',
    )
    parser.add_argument(
        '--mode',
        choices=('single', 'tracking'),
        default=None,
        help='estimator mode (default tracking: each frame starts from the last estimate)',
    )
    parser.add_argument('--resolution', default=None, help='working resolution (default 160x120)')
    parser.add_argument(
        '--nover', type=int, default=None, help='annealing: tests per step = nover * DOF (10)'
    )
    parser.add_argument(
        '--nlimit',
        type=int,
        default=None,
        help='annealing: accepted moves per step = nlimit * DOF (5)',
    )
    parser.add_argument(
        '--seed', type=int, default=0, help='seed of the motion, the noise and the annealing'
    )
    parser.add_argument(
        '--background-frames',
        type=int,
        default=10,
        help='empty-room sets camera_sync learns its background from (default 10)',
    )
    parser.add_argument(
        '--rate',
        type=float,
        default=0.0,
        help='publish sets at this rate, Hz, like real cameras (default 0: the next set once the '
        'last one is estimated, so every frame is scored)',
    )
    parser.add_argument(
        '--figure',
        default='silpose_demo.png',
        help="write the Fig. 1 style figure here (default silpose_demo.png; '' = none)",
    )
    parser.add_argument(
        '--json', default=None, metavar='FILE', help='per-frame records and the summary as JSON'
    )
    parser.add_argument(
        '--record',
        default=None,
        metavar='BAG',
        help='record ground truth, silhouettes, joint_states, residuals and keypoints to a '
        'rosbag2',
    )
    parser.add_argument(
        '--record-images', action='store_true', help='with --record: the colour images too'
    )
    parser.add_argument(
        '--storage', choices=('sqlite3', 'mcap'), default='sqlite3', help='rosbag2 storage'
    )
    parser.add_argument(
        '--bench',
        action='store_true',
        help='also time camera_sync at 30 Hz and print a benchmark table',
    )
    parser.add_argument(
        '--bench-seconds', type=float, default=4.0, help='length of the 30 Hz phase (default 4 s)'
    )
    parser.add_argument(
        '--timeout', type=float, default=60.0, help='give up on a frame after this long, s'
    )
    parser.add_argument('--verbose', action='store_true', help="show the nodes' info logs")


def _node_parameters(a) -> dict:
    """
    Return the nodes' parameters from ``--params``, read through the schema.

    Fills in ``a.mode``, ``a.resolution``, ``a.nover`` and ``a.nlimit`` (option > file > the nodes'
    default). Unknown keys are named on stderr.
    """
    from silpose_ros.pipeline import params

    files = params.read_param_files(a.params)
    for text in files.notes + [f'unknown parameter {k}, ignored' for k in files.unknown]:
        _err(f'silpose demo: {text}')
    chosen = {
        k: getattr(a, k)
        for k in ('mode', 'resolution', 'nover', 'nlimit')
        if getattr(a, k) is not None
    }
    est = files.values(params.ESTIMATOR, chosen)  # checked: a bad value names the parameter
    for k in ('mode', 'resolution', 'nover', 'nlimit'):
        setattr(a, k, est[k])
    files.values(params.CAMERA_SYNC, {'resolution': a.resolution})
    return {
        node: {k: v for k, v in files.given[node].items() if k in params.for_node(node)}
        for node in params.NODES
    }


def _err(text: str) -> None:
    sys.stderr.write(text + '\n')
    sys.stderr.flush()


def _local_discovery() -> list[str]:
    """Keep discovery on this machine unless the user chose otherwise; say what was set."""
    notes = []
    if not os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') and not os.environ.get(
        'ROS_LOCALHOST_ONLY'
    ):
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        notes.append('ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST')
    if not os.environ.get('ROS_DOMAIN_ID'):
        os.environ['ROS_DOMAIN_ID'] = DEFAULT_DOMAIN_ID
        notes.append(f'ROS_DOMAIN_ID={DEFAULT_DOMAIN_ID}')
    return notes


def run(args) -> int:
    if args.frames < 1:
        _err('silpose demo: --frames must be >= 1')
        return 2
    notes = _local_discovery()
    if notes:
        _err(
            f'silpose demo: set {" and ".join(notes)} (discovery stays on this machine; export '
            'them to override)'
        )
    try:
        args.node_params = _node_parameters(args)
    except (
        ValueError
    ) as exc:  # a parameter file that cannot be read, or a bad value: named in the message
        _err(f'silpose demo: {exc}')
        return 2
    try:
        return _Demo(args).run()
    except KeyboardInterrupt:
        _err('silpose demo: interrupted')
        return 130


class _Demo:

    def __init__(self, args):
        self.args = args

    # ------------------------------------------------------------------------------------- graph
    def _build(self):
        import rclpy
        from rclpy.executors import MultiThreadedExecutor
        from rclpy.logging import LoggingSeverity
        from rclpy.parameter import Parameter
        from silpose_ros.core.avatar import AvatarModel
        from silpose_ros.core.cameras import default_rig, parse_resolution
        from silpose_ros.ros.camera_sync_node import CameraSyncNode
        from silpose_ros.ros.estimator_node import EstimatorNode

        a = self.args
        node_params = a.node_params
        self.resolution = parse_resolution(a.resolution)
        res = f'{self.resolution[0]}x{self.resolution[1]}'
        self.model = AvatarModel.load()
        self.rig = default_rig()
        self.ctx = rclpy.context.Context()
        # rcl skips argv[0]; only what follows --ros-args is for ROS
        rclpy.init(args=['silpose', *a.ros_args], context=self.ctx)
        if not a.verbose:
            for name in ('camera_sync', 'estimator', 'demo_cameras'):
                rclpy.logging.set_logger_level(name, LoggingSeverity.WARN)
        self.cs = CameraSyncNode(
            context=self.ctx,
            parameter_overrides=[
                *(Parameter(k, value=v) for k, v in node_params['camera_sync'].items()),
                Parameter('resolution', value=res),
                Parameter('learn_background_on_start', value=True),
                Parameter('background_frames', value=int(a.background_frames)),
                Parameter('silent_timeout', value=60.0),
            ],
        )
        self.est = EstimatorNode(
            context=self.ctx,
            parameter_overrides=[
                *(Parameter(k, value=v) for k, v in node_params['estimator'].items()),
                Parameter('resolution', value=res),
                Parameter('mode', value=a.mode),
                Parameter('nover', value=int(a.nover)),
                Parameter('nlimit', value=int(a.nlimit)),
                Parameter('seed', value=int(a.seed)),
                Parameter('frame_policy', value='latest' if a.rate > 0 else 'all'),
                Parameter('silent_timeout', value=60.0),
            ],
        )
        from silpose_ros.tools.demo_cameras import CameraStandIn

        self.stand_in = CameraStandIn(
            self.ctx,
            self.rig,
            self.model,
            self.est.get_fully_qualified_name(),
            record=self._open_bag(),
            record_images=a.record_images,
        )
        self.stats = {}
        self.stats_lock = threading.Lock()
        self.est.add_result_listener(self._on_result)
        self.exe = MultiThreadedExecutor(num_threads=4, context=self.ctx)
        for n in (self.cs, self.est, self.stand_in):
            self.exe.add_node(n)
        self.spin_thread = threading.Thread(
            target=self.exe.spin, name='demo_executor', daemon=True
        )
        self.spin_thread.start()

    def _open_bag(self):
        if not self.args.record:
            return None
        from silpose_ros.bag import ThreadedBagWriter

        # the recorder's callbacks run on the executor's threads; sqlite3 wants one thread
        return ThreadedBagWriter(self.args.record, storage=self.args.storage)

    def _teardown(self):
        for name in ('exe',):
            if hasattr(self, name):
                self.exe.shutdown(timeout_sec=5.0)
        for name in ('stand_in', 'est', 'cs'):
            node = getattr(self, name, None)
            if node is not None:
                node.destroy_node()
        if hasattr(self, 'ctx'):
            self.ctx.try_shutdown()
        if getattr(self, 'stand_in', None) is not None:
            self.stand_in.close_bag()

    def _on_result(self, stamp_ns, estimate, seconds):
        with self.stats_lock:
            if estimate is None:
                self.stats[stamp_ns] = {'missing': True}
                return
            self.stats[stamp_ns] = {
                'residual': float(estimate.residual),
                'seconds': float(seconds),
                'estimate_seconds': float(estimate.seconds),
                'evaluations': int(estimate.evaluations),
                'temperature_steps': int(estimate.temperature_steps),
            }

    def _done(self, stamp_ns) -> bool:
        """
        Return whether the estimator is through with this set.

        No person found, or the pose arrived on joint_states.
        """
        with self.stats_lock:
            st = self.stats.get(stamp_ns)
        return st is not None and (
            st.get('missing') or self.stand_in.estimate_for(stamp_ns) is not None
        )

    def _wait(self, pred, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if pred():
                return True
            time.sleep(0.005)
        return bool(pred())

    # ------------------------------------------------------------------------------------- phases
    def run(self) -> int:
        a = self.args
        t_start = time.perf_counter()
        try:
            self._build()
            if not self._wait(self.stand_in.connected, 30.0):
                _err(
                    'silpose demo: the nodes did not discover each other within 30 s (is DDS on '
                    'loopback '
                    'blocked?)'
                )
                return 1
            from silpose_ros.sim.scene import room_images

            rng = np.random.default_rng(a.seed)
            motion = demo_motion(self.model, self.rig, a.frames, seed=a.seed)
            # --- background: empty-room sets until camera_sync has learnt its model
            t_bg = time.perf_counter()
            sent = 0
            while self.cs.background_state != 'ready':
                if sent > 3 * a.background_frames + 20:
                    _err(f'silpose demo: camera_sync did not learn a background from {sent} sets')
                    return 1
                progress = self.cs.counters()['capture_progress']
                self.stand_in.publish_set(room_images(self.rig, None, rng, model=self.model), None)
                sent += 1

                # pace by camera_sync's capture progress: sets it has no time for would only be
                # dropped; once the capture holds every set it needs, wait for the model instead of
                # sending one set too many (the room is still empty, and the estimator would only
                # warn that it found no person)
                def advanced(before=progress or 0):
                    now = self.cs.counters()['capture_progress'] or 0
                    return (
                        self.cs.background_state == 'ready' or before < now < a.background_frames
                    )

                full = (self.cs.counters()['capture_progress'] or 0) >= a.background_frames - 1
                self._wait(advanced, 30.0 if full else 2.0)
            print(
                f'background: camera_sync learnt the empty room from {a.background_frames} sets '
                f'({sent} sent, {time.perf_counter() - t_bg:.1f} s)',
                flush=True,
            )
            # --- motion
            records, kept = self._motion(motion, rng)
            if not records:
                _err('silpose demo: no frame was estimated')
                return 1
            summary = self._summary(records, motion)
            bench = self._bench(kept) if a.bench else None
            figure = self._figure(kept[-1]) if a.figure and kept else None
        finally:
            self._teardown()
        summary['wall_seconds'] = time.perf_counter() - t_start
        self._print_summary(summary, figure)
        if bench is not None:
            self._print_bench(bench, summary)
        if a.json:
            doc = {
                'command': 'silpose demo',
                'config': {k: v for k, v in vars(a).items() if not k.startswith('_')},
                'platform': {
                    'python': platform.python_version(),
                    'machine': platform.machine(),
                    'cpus': os.cpu_count(),
                },
                'frames': records,
                'summary': summary,
                'bench': bench,
            }
            with open(a.json, 'w') as f:
                json.dump(doc, f, indent=2, default=float)
            print(f'wrote {a.json}')
        # free running skips sets by design; in lockstep every frame must have been estimated
        return 0 if summary['frames_estimated'] == a.frames or (a.rate > 0 and records) else 1

    def _motion(self, motion, rng):
        from silpose_ros.sim.scene import room_images

        a = self.args
        records, kept, published = [], [], []
        next_images = room_images(self.rig, motion[0], rng, model=self.model)
        t0 = time.perf_counter()
        period = 1.0 / a.rate if a.rate > 0 else 0.0
        for k in range(len(motion)):
            imgs = next_images
            t_pub = time.perf_counter()
            stamp_ns = self.stand_in.publish_set(imgs, motion[k])
            published.append((k, stamp_ns, imgs, motion[k]))
            del published[:-10]  # colour images for the figure: the last few are enough
            # render the next set while the pipeline works on this one
            next_images = (
                room_images(self.rig, motion[k + 1], rng, model=self.model)
                if k + 1 < len(motion)
                else None
            )
            if period:
                time.sleep(max(0.0, t_pub + period - time.perf_counter()))
                continue
            ok = self._wait(lambda: self._done(stamp_ns), a.timeout)
            rec = self._record(k, stamp_ns, motion[k], t_pub)
            if rec is None:
                why = (
                    'no person in the silhouettes' if ok else f'no estimate within {a.timeout:g} s'
                )
                print(f'frame {k + 1:3d}  stamp {stamp_ns * 1e-9:.3f}  {why}', flush=True)
                continue
            records.append(rec)
            kept.append((k, stamp_ns, imgs, motion[k]))
        if period:  # free running: score what was estimated once the pipeline drained
            self._wait(
                lambda: self.stand_in.estimate_for(self.stand_in.last_stamp) is not None, 5.0
            )
            for k, stamp_ns in enumerate(self.stand_in.stamps):
                rec = self._record(k, stamp_ns, motion[k], None)
                if rec is not None:
                    records.append(rec)
            kept = [p for p in published if self.stand_in.estimate_for(p[1]) is not None]
        self.motion_seconds = time.perf_counter() - t0
        return records, kept

    def _record(self, k, stamp_ns, truth, t_pub):
        js = self.stand_in.estimate_for(stamp_ns)
        if js is None:
            return None
        pose = np.array(js['position'])
        err = float(self.model.positional_residual_cm(pose, truth)[0])
        with self.stats_lock:
            st = dict(self.stats.get(stamp_ns, {}))
        rec = {
            'frame': k + 1,
            'stamp': stamp_ns * 1e-9,
            'residual': st.get('residual'),
            'error_cm': err,
            'frame_seconds': st.get('seconds'),
            'evaluations': st.get('evaluations'),
            'temperature_steps': st.get('temperature_steps'),
            'latency_seconds': (js['received'] - t_pub) if t_pub is not None else None,
        }
        res = '  n/a ' if rec['residual'] is None else f'{rec["residual"]:.4f}'
        ms = 'n/a' if rec['frame_seconds'] is None else f'{1e3 * rec["frame_seconds"]:6.0f} ms'
        e2e = '' if t_pub is None else f'  end-to-end {1e3 * rec["latency_seconds"]:6.0f} ms'
        print(
            f'frame {k + 1:3d}  stamp {rec["stamp"]:.3f}  residual {res}  error {err:6.2f} cm  '
            f'estimate {ms}{e2e}',
            flush=True,
        )
        return rec

    def _summary(self, records, motion) -> dict:
        err = np.array([r['error_cm'] for r in records])
        res = np.array([r['residual'] for r in records if r['residual'] is not None])
        secs = np.array([r['frame_seconds'] for r in records if r['frame_seconds'] is not None])
        evals = np.array([r['evaluations'] for r in records if r['evaluations'] is not None])
        # the first frame of tracking mode has no previous pose and searches like single mode
        track = secs[1:] if (self.args.mode == 'tracking' and len(secs) > 1) else secs
        return {
            'frames': len(motion),
            'frames_estimated': len(records),
            'mode': self.args.mode,
            'resolution': f'{self.resolution[0]}x{self.resolution[1]}',
            'nover': self.args.nover,
            'nlimit': self.args.nlimit,
            'error_cm_mean': float(err.mean()),
            'error_cm_median': float(np.median(err)),
            'error_cm_max': float(err.max()),
            'residual_mean': float(res.mean()) if res.size else None,
            'seconds_per_frame_mean': float(secs.mean()) if secs.size else None,
            'estimator_fps': float(1.0 / secs.mean()) if secs.size else None,
            'estimator_fps_after_first': float(1.0 / track.mean()) if track.size else None,
            'pipeline_fps': len(records) / self.motion_seconds
            if self.motion_seconds > 0
            else None,
            'evaluations_per_frame': float(evals.mean()) if evals.size else None,
            'evaluations_per_second': float(evals.sum() / secs.sum())
            if secs.size and secs.sum() > 0
            else None,
            'camera_sync_ms_per_set': self._sync_ms(),
        }

    def _sync_ms(self) -> float:
        """
        camera_sync's median time per set.

        Its counters' mean includes the first sets' kernel compilation.
        """
        times = list(getattr(self.cs, '_times', ()))
        return 1e3 * float(np.median(times)) if times else self.cs.counters()['time_per_set_ms']

    def _print_summary(self, s, figure):
        def f(v, fmt):
            return 'n/a' if v is None else format(v, fmt)

        print(
            f'summary: {s["frames_estimated"]}/{s["frames"]} frames estimated ({s["mode"]}, '
            f'{s["resolution"]}, '
            f'nover {s["nover"]}, nlimit {s["nlimit"]})'
        )
        print(
            f'  positional error  mean {s["error_cm_mean"]:.2f} cm, median '
            f'{s["error_cm_median"]:.2f} cm, '
            f'max {s["error_cm_max"]:.2f} cm'
        )
        print(f'  silhouette residual mean {f(s["residual_mean"], ".4f")}')
        print(
            f'  estimator {f(s["estimator_fps"], ".2f")} fps '
            f'({f(s["seconds_per_frame_mean"], ".3f")} s per '
            f'frame; {f(s["estimator_fps_after_first"], ".2f")} fps after the first), '
            f'{f(s["evaluations_per_second"], ".0f")} evaluations/s'
        )
        print(
            f'  pipeline {f(s["pipeline_fps"], ".2f")} fps end to end (rendering, camera_sync '
            f'{f(s["camera_sync_ms_per_set"], ".1f")} ms per set median, estimation); total '
            f'{s["wall_seconds"]:.1f} s'
        )
        if figure:
            print(f'wrote {figure}')

    # ------------------------------------------------------------------------------------- bench
    def _bench(self, kept) -> dict:
        """Publish recorded sets at 30 Hz; camera_sync's time per set says whether it keeps up."""
        rate = 30.0
        before = self.cs.counters()
        msgs = [self.stand_in.prepare(imgs) for _, _, imgs, _ in kept[-10:]]
        n = int(self.args.bench_seconds * rate)
        t0 = time.perf_counter()
        for i in range(n):
            self.stand_in.publish_prepared(msgs[i % len(msgs)])
            time.sleep(max(0.0, t0 + (i + 1) / rate - time.perf_counter()))
        offered_s = time.perf_counter() - t0
        before_pub = before['sets_published']
        self._wait(lambda: self.cs.counters()['sets_published'] - before_pub >= n, 3.0)
        after = self.cs.counters()
        published = after['sets_published'] - before_pub
        # the node's per-set times of this phase (its counters give only the mean over a longer
        # window)
        times = list(getattr(self.cs, '_times', ()))[-published:] if published else []
        dropped = {
            k: v - before['sets_dropped'].get(k, 0) for k, v in after['sets_dropped'].items()
        }
        mean_ms = 1e3 * float(np.mean(times)) if times else float('nan')
        return {
            'camera_sync': {
                'cameras': len(self.rig),
                'camera_resolution': f'{self.rig.width}x{self.rig.height}',
                'output_resolution': f'{self.resolution[0]}x{self.resolution[1]}',
                'rate_hz': rate,
                'sets_sent': n,
                'send_seconds': offered_s,
                'sets_published': published,
                'sets_dropped': dropped,
                'ms_per_set_mean': mean_ms,
                'ms_per_set_p95': 1e3 * float(np.percentile(times, 95)) if times else float('nan'),
                'keeps_up': bool(published >= 0.95 * n and mean_ms < 1e3 / rate),
                'note': 'measured with the estimator running alongside on the same cores',
            }
        }

    def _print_bench(self, b, s):
        c = b['camera_sync']
        rows = [
            (
                'camera_sync',
                f'{c["cameras"]} x {c["camera_resolution"]} rgb8 -> {c["output_resolution"]} @ 30 '
                'Hz',
                f'{c["ms_per_set_mean"]:.1f} ms/set (p95 {c["ms_per_set_p95"]:.1f}); '
                f'{c["sets_published"]}/'
                f'{c["sets_sent"]} sets; keeps up: {"yes" if c["keeps_up"] else "no"}',
            ),
            (
                'estimator',
                f'{s["mode"]} {s["resolution"]} nover {s["nover"]} nlimit {s["nlimit"]}',
                f'{s["estimator_fps_after_first"] or float("nan"):.2f} fps, error mean '
                f'{s["error_cm_mean"]:.2f} cm / '
                f'median {s["error_cm_median"]:.2f} cm, '
                f'{s["evaluations_per_second"] or float("nan"):.0f} eval/s',
            ),
        ]
        w0, w1 = max(len(r[0]) for r in rows), max(len(r[1]) for r in rows)
        print(f'\n{"stage":<{w0}}  {"workload":<{w1}}  result')
        for r in rows:
            print(f'{r[0]:<{w0}}  {r[1]:<{w1}}  {r[2]}')

    # ------------------------------------------------------------------------------------- figure
    def _figure(self, kept_item) -> str | None:
        import cv2
        from silpose_ros.core.residual import residual_image
        from silpose_ros.sim.render import Renderer

        k, stamp_ns, imgs, truth = kept_item
        js = self.stand_in.estimate_for(stamp_ns)
        pose = np.array(js['position'])
        sils = self.stand_in.silhouettes_for(stamp_ns)
        resid = self.stand_in.residual_image_for(stamp_ns)
        with Renderer(self.rig, self.model) as r:
            over = r.overlay(imgs, pose, alpha=0.55)
        w, h = self.resolution
        rows = []
        for c in range(len(self.rig)):
            sil = sils[c] if sils is not None and sils[c] is not None else np.zeros((h, w), bool)
            if resid is not None:
                res_img = resid[:, c * (w + 2):c * (w + 2) + w]
            else:  # the residual image topic gave nothing: compute the same picture here
                res_img = residual_image(sil, self.est.estimator.evaluator.spans_masks(pose)[c])
            cells = [
                imgs[c],
                np.repeat((sil.astype(np.uint8) * 255)[:, :, None], 3, axis=2),
                over[c],
                res_img,
            ]
            interp = [cv2.INTER_AREA, cv2.INTER_NEAREST, cv2.INTER_AREA, cv2.INTER_NEAREST]
            rows.append(
                np.concatenate(
                    [
                        cv2.resize(np.ascontiguousarray(x), CELL, interpolation=i)
                        for x, i in zip(cells, interp)
                    ],
                    axis=1,
                )
            )
        body = np.concatenate(rows, axis=0)
        header = np.full((36, body.shape[1], 3), 255, np.uint8)
        titles = ('(a) camera image', '(b) silhouette', '(c) estimated avatar', '(d) residual')
        for i, t in enumerate(titles):
            cv2.putText(
                header,
                t,
                (i * CELL[0] + 10, 25),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.65,
                (0, 0, 0),
                1,
                cv2.LINE_AA,
            )
        err = float(self.model.positional_residual_cm(pose, truth)[0])
        footer = np.full((30, body.shape[1], 3), 255, np.uint8)
        st = self.stats.get(stamp_ns, {})
        cv2.putText(
            footer,
            f'frame {k + 1}, stamp {stamp_ns * 1e-9:.3f} s: residual '
            f'{st.get("residual", float("nan")):.4f}, '
            f'positional error {err:.2f} cm ({self.args.mode}, {w}x{h}, nover {self.args.nover}, '
            f'nlimit {self.args.nlimit}); red: person only, blue: avatar only, grey: both',
            (10, 20),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.5,
            (0, 0, 0),
            1,
            cv2.LINE_AA,
        )
        fig = np.concatenate([header, body, footer], axis=0)
        path = self.args.figure
        if not cv2.imwrite(path, cv2.cvtColor(fig, cv2.COLOR_RGB2BGR)):
            _err(f'silpose demo: could not write {path}')
            return None
        return path
