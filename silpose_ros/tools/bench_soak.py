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
``silpose bench --soak``: a long run of camera_sync and the estimator, for leaks and crashes.

Both nodes run in this process on one MultiThreadedExecutor, on loopback DDS with their own
domain id (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, ``ROS_DOMAIN_ID`` ``SOAK_DOMAIN_ID`` unless
set). They are fed from a recording: the image sets of ``--bag`` (four cameras of the default rig
on ``/<camera>/image_raw``, as ``silpose demo --record BAG --record-images`` writes), or, without
it, a few sets rendered once into memory. The empty-room sets (those without ground truth, or the
first ones of a bag without it) teach camera_sync its background; then the sets with a person are
replayed in a loop with fresh stamps at ``--rate`` Hz for ``--minutes``.

RSS (VmRSS of /proc/self/status) is sampled after the warm-up (30 s, or a quarter of a shorter
run), every 30 s (or a sixth of a shorter run) and at the end, with both nodes' counters. Python
exceptions are caught on the executor and on every thread (``threading.excepthook``); the nodes'
error counters are reported beside them. The verdict compares against issue 10's target: RSS
growth under 50 MB and no exception. The command exits 0 whatever the verdict.
"""

from __future__ import annotations

import json
import os
import platform
import resource
import sys
import threading
import time
import traceback

from silpose_ros.ros.security import keep_discovery_local

SOAK_DOMAIN_ID = '62'
TARGET_RSS_GROWTH_MB = 50.0
WARMUP_S = 30.0
INTERVAL_S = 30.0
RENDERED_BACKGROUND = 10
RENDERED_MOTION = 20


def add_arguments(parser):
    g = parser.add_argument_group('soak (--soak)')
    g.add_argument('--minutes', type=float, default=None,
                   help='--soak, --live: how long to replay (default 10; --live: 5)')
    g.add_argument('--bag', metavar='BAG', default=None,
                   help='--soak, --live: recording with the images of the 4 cameras (default: a '
                        'few sets rendered into memory)')
    g.add_argument('--rate', type=float, default=None,
                   help='--soak, --live: image sets per second (default 10; --live: 30)')


def rss_mb() -> float:
    """Return this process's resident set size in MB (VmRSS; without /proc, the peak)."""
    try:
        with open('/proc/self/status') as f:
            for line in f:
                if line.startswith('VmRSS:'):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _err(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


# ---------------------------------------------------------------------------------------- sets
def _image_msgs(rig, imgs):
    from sensor_msgs.msg import Image
    from silpose_ros.core import images

    out = []
    for cam, img in zip(rig, imgs):
        msg = images.fill_image_msg(Image(), images.encode_image(img, 'rgb8'))
        msg.header.frame_id = cam.frame_id
        out.append(msg)
    return out


def rendered_sets(rig, model, seed=0):
    """Return empty-room and motion sets rendered once: (background, motion) Image lists."""
    import numpy as np
    from silpose_ros.sim.scene import room_images
    from silpose_ros.tools.demo_motion import demo_motion

    rng = np.random.default_rng(seed)
    bg = [_image_msgs(rig, room_images(rig, None, rng, model=model))
          for _ in range(RENDERED_BACKGROUND)]
    motion = demo_motion(model, rig, RENDERED_MOTION, seed=seed)
    sets = [_image_msgs(rig, room_images(rig, q, rng, model=model)) for q in motion]
    return bg, sets


def bag_sets(path, rig):
    """
    Return the complete image sets of a recording: (background, motion), lists of Image lists.

    Background: the sets without ground truth, or the first third (at most 20) without any.
    """
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import Image, JointState
    from silpose_ros.bag import open_reader
    from silpose_ros.core.stamps import stamp_to_ns

    index = {f'/{c.name}/image_raw': i for i, c in enumerate(rig)}
    with open_reader(path) as reader:
        missing = [t for t in index if t not in reader.topics]
        if missing:
            raise SystemExit(f'silpose bench --soak: {path} has no {", ".join(missing)} (record '
                             'with silpose demo --record BAG --record-images)')
        truth_topics = [t for t, info in reader.topics.items()
                        if t.endswith('/ground_truth') and info.msgtype.endswith('JointState')]
        truth = {stamp_to_ns(deserialize_message(m.data, JointState).header.stamp)
                 for m in reader.messages(truth_topics)} if truth_topics else set()
        by_stamp = {}
        for m in reader.messages(list(index)):
            msg = deserialize_message(m.data, Image)
            by_stamp.setdefault(stamp_to_ns(msg.header.stamp), [None] * len(rig))[
                index[m.topic]] = msg
    complete = [(ns, v) for ns, v in sorted(by_stamp.items()) if all(x is not None for x in v)]
    if truth:
        bg = [v for ns, v in complete if ns not in truth]
        motion = [v for ns, v in complete if ns in truth]
    else:
        k = min(20, len(complete) // 3)
        bg, motion = [v for _, v in complete[:k]], [v for _, v in complete[k:]]
    if not bg or not motion:
        raise SystemExit(f'silpose bench --soak: {path} holds {len(complete)} complete sets, '
                         f'{len(bg)} of the empty room and {len(motion)} with a person; both are '
                         'needed')
    return bg, motion


# ---------------------------------------------------------------------------------------- soak
class _Soak:
    label = 'soak'  # the command's option, in messages

    def __init__(self, args):
        self.args = args
        self.exceptions = []
        self.executor_races = 0  # ros.common.executor_race: carried past, counted apart
        self.exc_lock = threading.Lock()
        self.stop = threading.Event()
        self.t0 = time.monotonic()

    def _exception(self, where, exc_type, exc, tb=None):
        with self.exc_lock:
            self.exceptions.append({
                't_s': round(time.monotonic() - self.t0, 3), 'where': where,
                'type': getattr(exc_type, '__name__', str(exc_type)), 'message': str(exc),
                'traceback': ''.join(traceback.format_exception(exc_type, exc, tb))[-2000:],
            })
        _err(f'silpose bench --{self.label}: exception in {where}: {exc_type.__name__}: {exc}')

    def _build(self, bg_count, sync_params=None, est_params=None, ros_args=(), events=False):
        """
        Start both nodes and the cameras' node; ``*_params`` override the nodes' defaults.

        ``events``: rclpy's EventsExecutor instead of a MultiThreadedExecutor of 4 threads.
        """
        import rclpy
        from rclpy.executors import MultiThreadedExecutor
        from rclpy.logging import LoggingSeverity
        from rclpy.node import Node
        from rclpy.parameter import Parameter
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import Image
        from silpose_ros.ros.camera_sync_node import CameraSyncNode
        from silpose_ros.ros.estimator_node import EstimatorNode

        from silpose_ros.ros import image_qos

        image_qos.MESSAGE_INFO = not events  # see there: the EventsExecutor cannot hand it over
        self.ctx = rclpy.context.Context()
        rclpy.init(args=['silpose', *ros_args], context=self.ctx)
        for name in ('camera_sync', 'estimator', 'soak_cameras'):
            rclpy.logging.set_logger_level(name, LoggingSeverity.WARN)
        sync = {'learn_background_on_start': True, 'background_frames': int(bg_count),
                'silent_timeout': 60.0, **(sync_params or {})}
        est = {'frame_policy': 'latest', 'silent_timeout': 60.0, **(est_params or {})}
        self.cs = CameraSyncNode(context=self.ctx, parameter_overrides=[
            Parameter(k, value=v) for k, v in sync.items()])
        self.est = EstimatorNode(context=self.ctx, parameter_overrides=[
            Parameter(k, value=v) for k, v in est.items()])
        self.cams = Node('soak_cameras', context=self.ctx)
        reliable = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)
        self.pubs = [self.cams.create_publisher(Image, f'{c.name}/image_raw', reliable)
                     for c in self.rig]
        if events:
            from rclpy.experimental import EventsExecutor

            self.exe = EventsExecutor(context=self.ctx)
        else:
            self.exe = MultiThreadedExecutor(num_threads=4, context=self.ctx)
        for n in (self.cs, self.est, self.cams):
            self.exe.add_node(n)
        self.spin_thread = threading.Thread(target=self._spin, name='soak_executor', daemon=True)
        self.spin_thread.start()

    def _spin(self):
        from rclpy.executors import ExternalShutdownException
        from silpose_ros.ros.common import spin_once

        while not self.stop.is_set() and self.ctx.ok():
            try:
                self.executor_races += spin_once(self.exe, 0.1)
            except ExternalShutdownException:
                break
            except Exception as exc:  # noqa: BLE001 - a callback's exception: counted, spin on
                if self.stop.is_set():
                    break
                self._exception('executor', type(exc), exc, exc.__traceback__)

    def _teardown(self):
        self.stop.set()
        if hasattr(self, 'spin_thread'):
            self.spin_thread.join(timeout=5.0)
        if hasattr(self, 'exe'):
            self.exe.shutdown(timeout_sec=5.0)
        for name in ('cams', 'est', 'cs'):
            node = getattr(self, name, None)
            if node is not None:
                node.destroy_node()
        if hasattr(self, 'ctx'):
            self.ctx.try_shutdown()

    def _publish(self, msgs):
        stamp = self.cams.get_clock().now().to_msg()
        for pub, msg in zip(self.pubs, msgs):
            msg.header.stamp = stamp
            pub.publish(msg)
        self.sent += 1

    def _connected(self):
        return (all(p.get_subscription_count() > 0 for p in self.pubs)
                and all(self.cams.count_publishers(f'silhouettes/{c.name}') > 0
                        for c in self.rig))

    def _wait(self, pred, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end and not pred():
            time.sleep(0.01)
        return bool(pred())

    def _sample(self, label, t_run):
        cs, est = self.cs.counters(), self.est.counters()
        return {
            'label': label, 't_s': round(t_run, 1), 'rss_mb': round(rss_mb(), 1),
            'sets_sent': self.sent,
            'sets_synchronised': cs['sets_synchronised'],
            'sets_published': cs['sets_published'],
            'sets_estimated': est.get('sets_estimated', 0),
            'camera_sync_dropped': drops_camera_sync(cs),
            'estimator_dropped': drops_estimator(est),
            'exceptions': len(self.exceptions),
        }

    def run(self) -> dict:
        from silpose_ros.core.avatar import AvatarModel
        from silpose_ros.core.cameras import default_rig

        a = self.args
        self.rig, model = default_rig(), AvatarModel.load()
        t_load = time.perf_counter()
        if a.bag:
            bg, motion = bag_sets(a.bag, self.rig)
            source = f'bag {a.bag}'
        else:
            bg, motion = rendered_sets(self.rig, model)
            source = 'rendered into memory'
        load_s = time.perf_counter() - t_load
        print(f'{self.label}: {len(bg)} empty-room and {len(motion)} sets with a person ('
              f'{source}, {load_s:.1f} s), replayed at {a.rate:g} Hz for {a.minutes:g} min',
              flush=True)
        self.sent = 0
        old_hook = threading.excepthook

        def hook(h):
            self._exception(f'thread {h.thread.name if h.thread else "?"}', h.exc_type,
                            h.exc_value, h.exc_traceback)
            old_hook(h)

        threading.excepthook = hook
        try:
            self._build(min(len(bg), 20))
            if not self._wait(self._connected, 30.0):
                raise SystemExit(f'silpose bench --{self.label}: the nodes did not discover each '
                                 'other within 30 s (is DDS on loopback blocked?)')
            period = 1.0 / a.rate
            t_bg, k = time.monotonic(), 0
            while self.cs.background_state != 'ready':
                if time.monotonic() - t_bg > 60.0:
                    raise SystemExit(f'silpose bench --{self.label}: camera_sync did not learn a '
                                     f'background from {k} sets in 60 s')
                self._publish(bg[k % len(bg)])
                k += 1
                time.sleep(period)
            print(f'background learnt from {k} sets in {time.monotonic() - t_bg:.1f} s',
                  flush=True)
            samples = self._loop(motion, period)
        finally:
            threading.excepthook = old_hook
            cs = self.cs.counters() if hasattr(self, 'cs') else {}
            est = self.est.counters() if hasattr(self, 'est') else {}
            self._teardown()
        return self._result(source, len(bg), len(motion), samples, cs, est)

    def _loop(self, motion, period):
        a = self.args
        total = 60.0 * a.minutes
        warmup = min(WARMUP_S, 0.25 * total)
        interval = min(INTERVAL_S, max(1.0, total / 6.0))
        samples, next_sample = [], warmup
        t0 = time.monotonic()
        i = 0
        while True:
            t_run = time.monotonic() - t0
            if t_run >= next_sample and t_run < total:
                samples.append(self._sample('start' if not samples else '', t_run))
                print(format_sample(samples[-1], header=len(samples) == 1), flush=True)
                next_sample += interval
            if t_run >= total:
                break
            self._publish(motion[i % len(motion)])
            i += 1
            time.sleep(max(0.0, t0 + i * period - time.monotonic()))
        # let the last sets through before the end sample
        self._wait(lambda: self.cs.counters()['sets_published'] + 4 >= self.sent, 3.0)
        time.sleep(min(3.0, max(0.5, 2 * period)))
        samples.append(self._sample('end', time.monotonic() - t0))
        print(format_sample(samples[-1], header=len(samples) == 1), flush=True)
        return samples

    def _result(self, source, n_bg, n_motion, samples, cs, est) -> dict:
        a = self.args
        start, end = samples[0], samples[-1]
        growth = end['rss_mb'] - start['rss_mb']
        node_errors = {'camera_sync': cs.get('errors', {}), 'estimator': est.get('errors', {})}
        n_err = sum(c for errs in node_errors.values() for c, _ in errs.values())
        ok = growth < TARGET_RSS_GROWTH_MB and not self.exceptions and not n_err
        return {
            'command': 'silpose bench --soak',
            'source': source, 'sets_background': n_bg, 'sets_motion': n_motion,
            'minutes': a.minutes, 'rate_hz': a.rate,
            'domain_id': os.environ.get('ROS_DOMAIN_ID'),
            'machine': platform.machine(), 'cpu_count': os.cpu_count(),
            'rss_start_mb': start['rss_mb'], 'rss_end_mb': end['rss_mb'],
            'rss_max_mb': max(s['rss_mb'] for s in samples),
            'rss_growth_mb': round(growth, 1), 'samples': samples,
            'sets_sent': end['sets_sent'],
            'sets_dropped': {'camera_sync': drops_camera_sync(cs),
                             'estimator': drops_estimator(est)},
            'counters': {'camera_sync': cs, 'estimator': est},
            'exceptions': self.exceptions, 'executor_races': self.executor_races,
            'node_errors': node_errors,
            'target': {'rss_growth_mb_below': TARGET_RSS_GROWTH_MB, 'exceptions': 0},
            'meets_target': bool(ok),
        }


def drops_camera_sync(c: dict) -> dict:
    """Return camera_sync's losses by cause: sets dropped, messages dropped, bad headers."""
    out = {f'set {k}': v for k, v in c.get('sets_dropped', {}).items() if v}
    out.update({f'msg {k}': v for k, v in c.get('messages_dropped', {}).items() if v})
    for k in ('unsupported_encoding', 'wrong_size', 'out_of_order'):
        n = sum(c.get(k, {}).values())
        if n:
            out[k] = n
    return out


def drops_estimator(c: dict) -> dict:
    """Return the estimator's losses by cause: sets skipped, incomplete, failed, bad input."""
    out = {k: c[k] for k in ('sets_skipped', 'sets_incomplete', 'silhouette_missing',
                             'processing_errors') if c.get(k)}
    for k, v in c.items():
        if isinstance(v, dict) and k not in ('received', 'errors', 'missing_from_incomplete_sets'):
            n = sum(x for x in v.values() if isinstance(x, (int, float)))
            if n:
                out[k] = n
    return out


def _causes(d: dict) -> str:
    return ', '.join(f'{k} {v}' for k, v in d.items()) or '-'


def format_sample(s: dict, header=False) -> str:
    line = (f'{s["t_s"]:7.1f} {s["rss_mb"]:8.1f} {s["sets_sent"]:6d} {s["sets_published"]:6d} '
            f'{s["sets_estimated"]:6d} {s["exceptions"]:4d}  {_causes(s["camera_sync_dropped"])}'
            f' | {_causes(s["estimator_dropped"])}  {s["label"]}').rstrip()
    if not header:
        return line
    head = (f'{"t s":>7} {"RSS MB":>8} {"sent":>6} {"publ":>6} {"estim":>6} {"exc":>4}  '
            'dropped by cause: camera_sync | estimator')
    return head + '\n' + line


def verdict(r: dict) -> str:
    n_err = sum(c for errs in r['node_errors'].values() for c, _ in errs.values())
    return (f'verdict: {"meets" if r["meets_target"] else "misses"} the target (RSS growth < '
            f'{TARGET_RSS_GROWTH_MB:g} MB, no exception): RSS {r["rss_start_mb"]:.1f} -> '
            f'{r["rss_end_mb"]:.1f} MB ({r["rss_growth_mb"]:+.1f} MB), '
            f'{len(r["exceptions"])} exceptions, {n_err} node errors; {r["sets_sent"]} sets '
            f'sent, {r["samples"][-1]["sets_published"]} published, '
            f'{r["samples"][-1]["sets_estimated"]} estimated')


def run(args) -> int:
    args.minutes = 10.0 if args.minutes is None else args.minutes
    args.rate = 10.0 if args.rate is None else args.rate
    if not args.minutes > 0 or not args.rate > 0:
        _err('silpose bench --soak: --minutes and --rate must be > 0')
        return 2
    return run_with(args, _Soak, SOAK_DOMAIN_ID, verdict)


def run_with(args, cls, domain_id: str, report) -> int:
    """
    Run ``cls(args)`` (a :class:`_Soak`) with discovery kept local; print ``report(result)``.

    ``domain_id`` is the ROS_DOMAIN_ID unless one is set; --json writes the result.
    """
    notes = keep_discovery_local(domain_id)
    if notes:
        _err(f'silpose bench --{cls.label}: set {" and ".join(notes)} (discovery stays on this '
             'machine; export them to override)')
    try:
        result = cls(args).run()
    except KeyboardInterrupt:
        _err(f'silpose bench --{cls.label}: interrupted')
        return 130
    print(report(result), flush=True)
    if args.json:
        with open(args.json, 'w') as f:
            json.dump(result, f, indent=2, default=str)
        print(f'wrote {args.json}')
    return 0
