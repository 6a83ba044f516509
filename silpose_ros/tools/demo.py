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
import os
import platform
import sys
import threading
import time

import numpy as np
from silpose_ros.pipeline.presets import PARAMS_HELP
from silpose_ros.ros.security import keep_discovery_local
from silpose_ros.tools.demo_motion import demo_motion
from silpose_ros.tools.demo_report import compose_figure, print_bench, print_summary, summarise


DEFAULT_DOMAIN_ID = '61'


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
        f'win), {PARAMS_HELP}; the options below override them',
    )
    parser.add_argument('--allow-unknown-params', action='store_true',
                        help='go on when a node section of --params has an unknown key')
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
    if not a.allow_unknown_params:
        files.refuse_unknown()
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


def run(args) -> int:
    if args.frames < 1:
        _err('silpose demo: --frames must be >= 1')
        return 2
    notes = keep_discovery_local(DEFAULT_DOMAIN_ID)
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
        from silpose_ros.ros.common import spin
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
            target=spin, args=(self.exe,), name='demo_executor', daemon=True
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
        from silpose_ros.pipeline.estimation import warm_kernels

        a = self.args
        t_start = time.perf_counter()
        warm_kernels(lambda text: print(text, flush=True))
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
            summary = summarise(
                records,
                len(motion),
                a.mode,
                self.resolution,
                a.nover,
                a.nlimit,
                self.motion_seconds,
                self._sync_ms(),
            )
            bench = self._bench(kept) if a.bench else None
            figure = self._figure(kept[-1]) if a.figure and kept else None
        finally:
            self._teardown()
        summary['wall_seconds'] = time.perf_counter() - t_start
        print_summary(summary, figure)
        if bench is not None:
            print_bench(bench, summary)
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

    def _sync_ms(self) -> float:
        """
        camera_sync's median time per set.

        Its counters' mean includes the first sets' kernel compilation.
        """
        times = list(getattr(self.cs, '_times', ()))
        return 1e3 * float(np.median(times)) if times else self.cs.counters()['time_per_set_ms']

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

    # ------------------------------------------------------------------------------------- figure

    def _figure(self, kept_item) -> str | None:
        import cv2
        from silpose_ros.sim.render import Renderer

        k, stamp_ns, imgs, truth = kept_item
        js = self.stand_in.estimate_for(stamp_ns)
        pose = np.array(js['position'])
        sils = self.stand_in.silhouettes_for(stamp_ns)
        resid = self.stand_in.residual_image_for(stamp_ns)
        with Renderer(self.rig, self.model) as r:
            over = r.overlay(imgs, pose, alpha=0.55)
        w, h = self.resolution
        err = float(self.model.positional_residual_cm(pose, truth)[0])
        st = self.stats.get(stamp_ns, {})
        caption = (
            f'frame {k + 1}, stamp {stamp_ns * 1e-9:.3f} s: residual '
            f'{st.get("residual", float("nan")):.4f}, '
            f'positional error {err:.2f} cm ({self.args.mode}, {w}x{h}, nover {self.args.nover}, '
            f'nlimit {self.args.nlimit}); red: person only, blue: avatar only, grey: both'
        )
        fig = compose_figure(
            imgs,
            sils,
            over,
            resid,
            lambda: self.est.estimator.evaluator.spans_masks(pose),
            self.resolution,
            caption,
        )
        path = self.args.figure
        if not cv2.imwrite(path, cv2.cvtColor(fig, cv2.COLOR_RGB2BGR)):
            _err(f'silpose demo: could not write {path}')
            return None
        return path
