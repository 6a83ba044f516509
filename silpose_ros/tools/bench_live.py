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
``silpose bench --live``: the live pipeline at the cameras' rate, on this machine.

Four 640x480 colour streams replayed from a recording (``--bag``, as ``silpose demo --record BAG
--record-images`` writes; without it the sets the soak benchmark renders into memory) go through
camera_sync and the estimator at ``--rate`` Hz (30) for ``--minutes`` (5) or ``--seconds``.

Both nodes and the replaying cameras' node run in this process on one MultiThreadedExecutor over
loopback DDS in their own domain (``ROS_DOMAIN_ID`` ``LIVE_DOMAIN_ID`` unless set), as
``silpose run`` runs the two nodes: the images cross real DDS and the nodes run as they do in
use, and no renderer shares the cores. The sets with a person play forward, then backward, in a
loop, so the motion never jumps; every set gets a fresh stamp from the clock.

Reported, for the time after the first second (``SETTLE_S``):

- the rate of joint_states answered, sets sent and sets left without an answer, with the drops by
  cause from both nodes' counters;
- latency from a set's image stamp to the arrival of its joint_states, p50/p90/p99/max;
- CPU per stage from the threads' CPU times (/proc/self/task): camera_sync (its worker and
  silhouette threads), the estimator (its worker and numba's thread pool, started before DDS so
  its threads are known), the executor (both nodes' callbacks: taking the images in, building
  and converting messages), the middleware's native threads ("dds": rcl, Fast DDS) and the
  replay (the main thread); as core-ms per sent set and per cent of one core;
- the verdict against issue 13's target: the rate kept, no set dropped, median latency
  < 100 ms.

The parameters are the ``live`` preset unless ``--params`` gives files; the estimator runs with
``--frame-policy all`` (every set in order, so a slow frame delays the next ones instead of
dropping them; ``latest`` skips to the newest set, and its skips count as drops), and the nodes
on a MultiThreadedExecutor as ``silpose run`` does (``--executor events``: rclpy's experimental
EventsExecutor, whose callbacks cost far less Python).
"""

from __future__ import annotations

import os
import platform
import threading
import time

import numpy as np
from silpose_ros.tools.bench_soak import _err, _Soak, drops_camera_sync, drops_estimator, run_with

LIVE_DOMAIN_ID = '63'
SETTLE_S = 1.0
TARGET_LATENCY_MS = 100.0
STAGES = ('camera_sync', 'estimator', 'executor', 'dds', 'replay', 'other')


def add_arguments(parser):
    g = parser.add_argument_group('live (--live; with --minutes, --bag, --rate and --params)')
    g.add_argument('--seconds', type=float, default=None,
                   help='--live: how long to replay, s (instead of --minutes)')
    g.add_argument('--frame-policy', choices=('all', 'latest'), default='all',
                   help="--live: the estimator's frame_policy (default all)")
    g.add_argument('--executor', choices=('multi', 'events'), default='multi',
                   help="--live: the nodes' executor: multi, a MultiThreadedExecutor as silpose "
                        "run's (default), or events, rclpy's experimental EventsExecutor")


# ---------------------------------------------------------------------------------------- CPU
def thread_cpu() -> dict:
    """Return {thread id: (Python name or None, comm, CPU seconds)} of this process's threads."""
    names = {t.native_id: t.name for t in threading.enumerate()}
    tick = os.sysconf('SC_CLK_TCK')
    out = {}
    for tid in os.listdir('/proc/self/task'):
        try:
            with open(f'/proc/self/task/{tid}/stat') as f:
                stat = f.read()
            with open(f'/proc/self/task/{tid}/comm') as f:
                comm = f.read().strip()
        except OSError:  # the thread ended meanwhile
            continue
        rest = stat[stat.rindex(')') + 2:].split()  # fields from the 3rd on: utime is the 14th
        out[int(tid)] = (names.get(int(tid)), comm, (int(rest[11]) + int(rest[12])) / tick)
    return out


def launch_numba_threads() -> set:
    """Start numba's thread pool now (it starts on first use); return its threads' ids."""
    before = set(thread_cpu())
    try:
        from numba.np.ufunc.parallel import _launch_threads

        _launch_threads()
    except ImportError:  # pragma: no cover - numba is a dependency
        return set()
    return set(thread_cpu()) - before


def stage_of(tid: int, name, numba_tids: set) -> str:
    """Return the stage a thread works for, from its Python name (None: a native thread)."""
    if name is None:
        # numba's pool runs the evaluator's parallel chains; the other native threads are the
        # middleware's (rcl, Fast DDS)
        return 'estimator' if tid in numba_tids else 'dds'
    if name == 'camera_sync_worker' or name.startswith('silhouettes'):
        return 'camera_sync'
    if name == 'estimator_worker':
        return 'estimator'
    if name == 'soak_executor' or name.startswith('ThreadPoolExecutor'):
        return 'executor'
    if name == 'MainThread':
        return 'replay'
    return 'other'


def cpu_by_stage(before: dict, after: dict, numba_tids: set) -> dict:
    """Return CPU seconds per stage between two :func:`thread_cpu` samples."""
    out = dict.fromkeys(STAGES, 0.0)
    for tid, (name, _, cpu) in after.items():
        out[stage_of(tid, name, numba_tids)] += cpu - before.get(tid, (None, '', 0.0))[2]
    return out


def percentiles(values) -> dict:
    """Return p50, p90, p99, max and mean of ``values`` (nan when there are none)."""
    if not len(values):
        return {k: float('nan') for k in ('p50', 'p90', 'p99', 'max', 'mean')}
    v = np.asarray(values, float)
    return {'p50': float(np.percentile(v, 50)), 'p90': float(np.percentile(v, 90)),
            'p99': float(np.percentile(v, 99)), 'max': float(v.max()), 'mean': float(v.mean())}


def _diff(a: dict, b: dict) -> dict:
    return {k: v - a.get(k, 0) for k, v in b.items() if v - a.get(k, 0)}


# ---------------------------------------------------------------------------------------- run
class _Live(_Soak):
    label = 'live'

    def _build(self, bg_count):
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from silpose_ros.pipeline.presets import find_param_file

        self.numba_tids = launch_numba_threads()  # before DDS starts its own native threads
        ros_args = ['--ros-args']
        for p in self.args.params or ['live']:
            ros_args += ['--params-file', str(find_param_file(p))]
        super()._build(bg_count, est_params={'frame_policy': self.args.frame_policy},
                       ros_args=ros_args, events=self.args.executor == 'events')
        self.answers = []  # (stamp ns, arrival ns) of every joint_states
        self.sent_stamps = []  # (stamp ns, monotonic s since the start of the loop)
        self.cams.create_subscription(
            JointState, 'joint_states', self._on_joint_states,
            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))

    def _on_joint_states(self, msg):
        from silpose_ros.core.stamps import stamp_to_ns

        self.answers.append((stamp_to_ns(msg.header.stamp), time.time_ns()))

    def _publish(self, msgs):
        from silpose_ros.core.stamps import stamp_to_ns

        super()._publish(msgs)
        self.sent_stamps.append((stamp_to_ns(msgs[0].header.stamp), time.monotonic()))

    def _snapshot(self):
        return {'t': time.monotonic(), 'cpu': thread_cpu(), 'process_cpu': time.process_time(),
                'camera_sync': self.cs.counters(), 'estimator': self.est.counters()}

    def _loop(self, motion, period):
        a = self.args
        total = 60.0 * a.minutes
        order = list(motion) + list(motion[-2:0:-1])  # forward, then back: no jump in the loop
        t0 = time.monotonic()
        self.loop_t0, self.missed, settled, i, slot = t0, 0, None, 0, 0
        while True:
            now = time.monotonic() - t0
            if settled is None and now >= SETTLE_S:
                settled = self._snapshot()
            if now >= total:
                break
            if now > (slot + 1) * period:  # the replay itself fell a whole period behind
                self.missed += 1
                slot = int(now / period)
                continue
            self._publish(order[i % len(order)])
            i += 1
            slot += 1
            time.sleep(max(0.0, t0 + slot * period - time.monotonic()))
        end_send = time.monotonic()
        # the sets in flight get their answers before the end sample
        last = self.sent_stamps[-1][0] if self.sent_stamps else None
        self._wait(lambda: any(ns == last for ns, _ in self.answers[-20:]), 10.0)
        time.sleep(0.2)
        self.settled, self.end_send = settled or self._snapshot(), end_send
        self.end = self._snapshot()
        return []

    def _result(self, source, n_bg, n_motion, samples, cs, est) -> dict:
        a = self.args
        s0, s1 = self.settled, self.end
        t_settle = s0['t'] - self.loop_t0
        sent = [ns for ns, t in self.sent_stamps if t - self.loop_t0 >= t_settle]
        window = max(1e-9, self.end_send - s0['t'])
        arrival = dict(self.answers)
        answered = [ns for ns in sent if ns in arrival]
        latency = [(arrival[ns] - ns) / 1e6 for ns in answered]
        cpu = cpu_by_stage(s0['cpu'], s1['cpu'], self.numba_tids)
        n = max(1, len(sent))
        drops = {'camera_sync': _diff(drops_camera_sync(s0['camera_sync']),
                                      drops_camera_sync(s1['camera_sync'])),
                 'estimator': _diff(drops_estimator(s0['estimator']),
                                    drops_estimator(s1['estimator']))}
        cs1, est1 = s1['camera_sync'], s1['estimator']
        est_done = est1.get('sets_estimated', 0) - s0['estimator'].get('sets_estimated', 0)
        lat = percentiles(latency)
        rate_out = len(answered) / window
        unanswered = len(sent) - len(answered)
        ok = (unanswered == 0 and self.missed == 0 and lat['p50'] < TARGET_LATENCY_MS
              and rate_out >= 0.98 * a.rate)
        return {
            'command': 'silpose bench --live', 'source': source,
            'sets_background': n_bg, 'sets_motion': n_motion,
            'params': a.params or ['live'], 'frame_policy': a.frame_policy,
            'executor': a.executor,
            'rate_hz': a.rate, 'seconds': round(self.end_send - self.loop_t0, 2),
            'settle_s': SETTLE_S, 'domain_id': os.environ.get('ROS_DOMAIN_ID'),
            'machine': platform.machine(), 'cpu_count': os.cpu_count(),
            'load_average_1min': os.getloadavg()[0],
            'after_settle': {
                'seconds': round(window, 2),
                'sets_sent': len(sent), 'sent_rate_hz': len(sent) / window,
                'replay_slots_missed': self.missed,
                'joint_states': len(answered), 'answered_rate_hz': rate_out,
                'sets_unanswered': unanswered,
                'sets_estimated': est_done,
                'dropped_by_cause': drops,
                'latency_ms': lat,
                'cpu_s': cpu, 'process_cpu_s': s1['process_cpu'] - s0['process_cpu'],
                'cpu_ms_per_set': {k: 1e3 * v / n for k, v in cpu.items()},
                'cpu_percent_of_a_core': {k: 100 * v / window for k, v in cpu.items()},
            },
            'camera_sync_ms_per_set': cs1.get('time_per_set_ms'),
            'estimator_ms_per_frame': est1.get('time_per_frame_ms'),
            'estimator_evaluations_per_s': est1.get('evaluations_per_second'),
            'counters': {'camera_sync': cs1, 'estimator': est1},
            'exceptions': self.exceptions, 'executor_races': self.executor_races,
            'target': {'rate_hz': a.rate, 'sets_dropped': 0,
                       'median_latency_ms_below': TARGET_LATENCY_MS},
            'meets_target': bool(ok),
        }


def format_report(r: dict) -> str:
    s = r['after_settle']
    lat = s['latency_ms']
    lines = [
        f'live pipeline: {r["source"]}, {r["rate_hz"]:g} Hz for {r["seconds"]:.0f} s, params '
        f'{", ".join(r["params"])}, frame_policy {r["frame_policy"]}, {r["executor"]} executor, '
        f'{r["cpu_count"]} CPUs, '
        f'load {r["load_average_1min"]:.2f}',
        f'  after the first {r["settle_s"]:g} s ({s["seconds"]:.1f} s):',
        f'    sets sent {s["sets_sent"]} ({s["sent_rate_hz"]:.2f} Hz; replay slots missed '
        f'{s["replay_slots_missed"]}), joint_states {s["joint_states"]} '
        f'({s["answered_rate_hz"]:.2f} Hz), unanswered {s["sets_unanswered"]}',
        '    dropped by cause: camera_sync '
        + (', '.join(f'{k} {v}' for k, v in s['dropped_by_cause']['camera_sync'].items()) or '-')
        + ' | estimator '
        + (', '.join(f'{k} {v}' for k, v in s['dropped_by_cause']['estimator'].items()) or '-'),
        f'    latency image stamp -> joint_states, ms: p50 {lat["p50"]:.1f}  p90 '
        f'{lat["p90"]:.1f}  p99 {lat["p99"]:.1f}  max {lat["max"]:.1f}',
        f'    {"stage":<12} {"CPU s":>8} {"core-ms/set":>12} {"% of a core":>12}',
    ]
    for k in STAGES:
        lines.append(f'    {k:<12} {s["cpu_s"][k]:8.2f} {s["cpu_ms_per_set"][k]:12.2f} '
                     f'{s["cpu_percent_of_a_core"][k]:12.1f}')
    lines.append(f'    {"process":<12} {s["process_cpu_s"]:8.2f}')
    lines.append(f'  node counters: camera_sync {r["camera_sync_ms_per_set"]:.1f} ms per set, '
                 f'estimator {r["estimator_ms_per_frame"]:.1f} ms per frame '
                 f'({r["estimator_evaluations_per_s"]:.0f} evaluations/s)')
    if r['exceptions']:
        lines.append(f'  {len(r["exceptions"])} exceptions (see --json)')
    return '\n'.join(lines)


def verdict(r: dict) -> str:
    s = r['after_settle']
    return (f'verdict: {"meets" if r["meets_target"] else "misses"} the target ({r["rate_hz"]:g} '
            f'Hz, no set dropped after the first {r["settle_s"]:g} s, median latency < '
            f'{TARGET_LATENCY_MS:g} ms): {s["answered_rate_hz"]:.2f} Hz answered, '
            f'{s["sets_unanswered"]} of {s["sets_sent"]} sets unanswered, median latency '
            f'{s["latency_ms"]["p50"]:.1f} ms')


def run(args) -> int:
    from silpose_ros.pipeline.presets import find_param_file

    args.minutes = 5.0 if args.minutes is None else args.minutes
    args.rate = 30.0 if args.rate is None else args.rate
    if args.seconds is not None:
        args.minutes = args.seconds / 60.0
    total = 60.0 * args.minutes
    if not total > SETTLE_S or not args.rate > 0:
        _err(f'silpose bench --live: the run must be longer than {SETTLE_S:g} s and --rate > 0, '
             f'got {total:g} s and {args.rate:g} Hz')
        return 2
    try:
        for p in args.params or ['live']:
            find_param_file(p)
    except FileNotFoundError as exc:
        _err(f'silpose bench --live: --params: {exc}')
        return 2
    return run_with(args, _Live, LIVE_DOMAIN_ID,
                    lambda result: format_report(result) + '\n' + verdict(result))
