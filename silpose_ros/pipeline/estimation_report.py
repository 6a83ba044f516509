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
The estimator's bookkeeping and diagnostics report, without ROS.

:class:`EstimationReport` keeps what the estimator node counts around its
:class:`~silpose_ros.pipeline.sets.SetAssembler` and
:class:`~silpose_ros.pipeline.health.Health`: unusable silhouettes, refused stamps, incomplete
sets, the outcome of each set (residual, latency, evaluations per second, the last error). It
gives the counters (``counters()``) and the diagnostics entries (``statuses()``) the node
publishes; the node translates messages and logs.
"""

from __future__ import annotations

import collections
import math
import threading
from typing import Sequence

from silpose_ros.core.tracking import TRIGGERS
from silpose_ros.pipeline import health
from silpose_ros.pipeline.sets import DUPLICATE, OUT_OF_ORDER, SetAssembler


SILHOUETTE_ENCODINGS = ('mono8', '8UC1')
# frame_policy 'all' keeps every set for replay; this bound only stops a runaway producer from
# eating the memory.
ALL_POLICY_LIMIT = 1000
BAD_INPUT = ('unsupported_encoding', 'wrong_size')
_TOTALS = (
    'sets_complete', 'sets_incomplete', 'sets_skipped', 'sets_estimated', 'silhouette_missing',
    'processing_errors', 'fresh_searches', 'fresh_searches_won',
)


def fresh_searches_text(won: int, by_trigger: dict) -> str:
    """Say how often tracking's fresh searches won, and which checks started them."""
    why = ', '.join(f'{k.replace("_", " ")} {v}' for k, v in by_trigger.items() if v)
    return f'{won} kept the fresh pose; started by: {why}'


class EstimationReport:
    """
    Counters and diagnostics of the estimator, thread-safe under ``lock``.

    ``lock`` also guards ``sets``: the node shares its own lock so that matching stamps and
    queueing a set stay one step.
    """

    def __init__(self, cameras: Sequence[str], health_: health.Health, sets: SetAssembler,
                 lock: threading.Lock | None = None):
        self.cameras = list(cameras)
        self.health = health_
        self.sets = sets
        self.lock = lock if lock is not None else threading.Lock()
        self.bad = {k: [0] * len(self.cameras) for k in BAD_INPUT}
        self.evals_per_s: collections.deque = collections.deque(maxlen=100)
        self.last_residual = float('nan')
        self.last_latency = float('nan')
        self.last_error = ''
        self.last_missing: tuple = ()  # the cameras missing from the last estimated set
        self.last_done: float | None = None  # health clock at the last estimate

    # ------------------------------------------------------------------------------- input
    def check_silhouette(self, i: int, topic: str, encoding: str, width: int, height: int,
                         resolution) -> tuple | None:
        """
        Count an image of camera ``i`` and judge it.

        Returns None for a usable silhouette, else (warning key, warning text); the image is
        counted as unusable. A 0x0 image is usable: camera_sync's "camera missing from this set".
        """
        self.health.received(i)
        w, h = resolution
        if encoding not in SILHOUETTE_ENCODINGS:
            kind, key = 'unsupported_encoding', ('encoding', topic, encoding)
            text = f"{topic}: silhouettes must be mono8, got '{encoding}'; skipping these images"
        elif (width, height) not in ((w, h), (0, 0)):
            kind, key = 'wrong_size', ('size', topic)
            text = (f"{topic}: silhouette is {width}x{height}, the parameter 'resolution' is "
                    f'{w}x{h} (camera_sync and estimator must agree); skipping these images')
        else:
            return None
        with self.lock:
            self.bad[kind][i] += 1
        return key, text

    def assemble(self, i: int, ns: int, item, topic: str) -> tuple:
        """
        Add camera ``i``'s silhouette at ``ns`` to the sets; the caller holds ``lock``.

        Returns (the complete set as (ns, items, restart) or None, the warning text for a refused
        stamp or '').
        """
        last = self.sets.last_ns
        out = self.sets.add(i, ns, item)
        for lacking in out.incomplete:
            self.health.count('sets_incomplete')
            for k in lacking:
                self.health.count(('missing', k))
        if not out.refused:
            return out.complete, ''
        self.health.count('bad_stamp')
        return out.complete, (
            f"{topic}: stamp {ns * 1e-9:.6f} s is not newer than the last set's "
            f'({last * 1e-9:.6f} s); {self.sets.refused[out.refused][i]} such images so far, '
            'skipped'
        )

    # ------------------------------------------------------------------------------- outcomes
    def failed(self, cause: str, detail: str) -> None:
        self.health.count('processing_errors')
        self.health.error(cause, detail)
        with self.lock:
            self.last_error = detail

    def no_person(self, detail: str) -> None:
        self.health.count('silhouette_missing')
        with self.lock:
            self.last_error = f'no person: {detail}'

    def estimated(self, seconds: float, residual: float, latency: float, evaluations: float,
                  search_seconds: float, missing: Sequence[str] = (),
                  fresh: tuple | None = None) -> None:
        """
        Count a set estimated in ``seconds`` (``search_seconds`` of them annealing).

        ``missing``: the cameras the set lacked (a degraded estimate). ``fresh``: (trigger, won)
        when tracking searched this set afresh (EstimationResult.fresh_search).
        """
        self.health.count('sets_estimated')
        self.health.took(seconds)
        if missing:
            self.health.count('sets_degraded')
        if fresh:
            self.health.count('fresh_searches')
            self.health.count(('fresh', fresh[0]))
            if fresh[1]:
                self.health.count('fresh_searches_won')
        with self.lock:
            self.last_missing = tuple(missing)
            self.last_done = self.health.now()
            if search_seconds > 0:
                self.evals_per_s.append(evaluations / search_seconds)
            self.last_residual = residual
            self.last_latency = latency
            self.last_error = ''

    # ------------------------------------------------------------------------------- reports
    def counters(self) -> dict:
        names = self.cameras
        t = self.health.totals
        times = self.health.times()
        received = self.health.received_counts()
        with self.lock:
            s = self.sets
            duplicate = [a + b for a, b in zip(s.refused[DUPLICATE], s.replaced)]
            evals = self.evals_per_s
            return {
                'received': dict(zip(names, received)),
                **{k: dict(zip(names, v)) for k, v in self.bad.items()},
                'out_of_order': dict(zip(names, s.refused[OUT_OF_ORDER])),
                'duplicate': dict(zip(names, duplicate)),
                'missing_from_incomplete_sets': dict(zip(names, s.missing)),
                **{k: t[k] for k in _TOTALS if t[k]},
                'time_per_frame_ms': 1e3 * sum(times) / len(times) if times else float('nan'),
                'evaluations_per_second': sum(evals) / len(evals) if evals else float('nan'),
                'last_residual': self.last_residual,
                'errors': self.health.errors(),
            }

    def statuses(self, name: str, mode: str, frame_policy: str) -> list[health.Status]:
        """
        Return the diagnostics entries of node ``name``, for the window since the last call.

        The first is the pose estimation's, then one per cause of failure.
        """
        w = self.health.take_window()
        with self.lock:
            latency = self.last_latency
            last_error = self.last_error
        c = self.counters()
        times = self.health.times()
        est_rate = w.rate('sets_estimated')
        values = [(f'input rate {cam} (Hz)', f'{r:.2f}')
                  for cam, r in zip(self.cameras, w.stream_rates)]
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
            *self.health.time_values('frame'),
            ('evaluations per second', f'{c["evaluations_per_second"]:.0f}' if times else 'n/a'),
            ('last residual', f'{c["last_residual"]:.4f}' if times else 'n/a'),
            ('latency (s)', f'{latency:.3f}' if not math.isnan(latency) else 'n/a'),
            ('mode', mode),
            ('frame policy', frame_policy),
            ('sets estimated with cameras missing', str(self.health.totals['sets_degraded'])),
            ('fresh searches (tracking)', f'{c["fresh_searches"]} (' + fresh_searches_text(
                c.get('fresh_searches_won', 0),
                {k: self.health.totals[('fresh', k)] for k in TRIGGERS}) + ')'
             if c.get('fresh_searches') else 'none'),
            ('cameras missing', ', '.join(self.last_missing) or 'none'),
        ]
        silent = [self.cameras[i] for i in self.health.silent()]
        bad_input = sum(c['unsupported_encoding'].values()) + sum(c['wrong_size'].values())
        flow = health.flow_status(w.rate('sets_complete'), est_rate, 'sets', 'estimates')
        # a frame may take longer than a window: a stall is no estimate for 3 of the longest
        stalled = (flow is not None and flow[0] == health.ERROR and self.last_done is not None
                   and self.health.now() - self.last_done > max(w.seconds, 3 * max(times)))
        if w.counts['processing_errors']:
            level, text = health.ERROR, f'estimation failed: {last_error}'
        elif len(silent) == len(self.cameras) and self.health.heard_from_any():
            level, text = health.ERROR, 'input stopped: no silhouettes from any camera'
        elif stalled and not w.counts['silhouette_missing']:
            level, text = flow
        elif silent:
            level, text = health.WARN, f'no silhouettes from {", ".join(silent)}'
        elif w.counts['silhouette_missing'] and not w.counts['sets_estimated']:
            level, text = health.WARN, 'no person in view'
        elif bad_input and not w.counts['sets_complete']:
            level, text = health.WARN, 'unusable silhouettes (encoding or size), see the log'
        elif w.counts['bad_stamp'] or w.counts['sets_incomplete']:
            missing = [cam for k, cam in enumerate(self.cameras) if w.counts[('missing', k)]]
            level, text = health.WARN, (
                f'{w.counts["sets_incomplete"]} incomplete sets'
                + (f' (missing {", ".join(missing)})' if missing else '')
                + f', {w.counts["bad_stamp"]} images with old stamps'
            )
        elif self.last_missing and w.counts['sets_estimated']:
            n = len(self.cameras)
            level, text = health.WARN, (
                f'degraded: estimating from {n - len(self.last_missing)} of {n} cameras, without '
                f'{", ".join(self.last_missing)}, at {est_rate:.1f} Hz')
        elif flow is not None and flow[0] == health.WARN:
            level, text = flow
        elif times:
            level = health.OK
            text = f'estimating at {est_rate:.1f} Hz, residual {c["last_residual"]:.3f}'
        else:
            level, text = health.OK, 'waiting for silhouettes'
        status = health.Status(level, f'{name}: pose estimation', text, values)
        return [status, *self.health.error_statuses(name, w)]


def startup_text(names: Sequence[str], values: dict, config, dof: int) -> str:
    """Return the info line the estimator logs once it runs (``values``: its parameters)."""
    (w, h), a = config.resolution, config.anneal
    return (f"cameras {', '.join(names)} on '{values['silhouette_topic']}' at {w}x{h}; mode "
            f'{config.mode}, nover {a.nover:g}, nlimit {a.nlimit:g}, {dof} DOF; frame policy '
            f"{values['frame_policy']}; min_cameras {values['min_cameras']}; publishing "
            f"joint_states in '{values['world_frame']}'")


class SetWorker(threading.Thread):
    """
    The thread that serves an estimator's complete sets, from a drop-oldest queue.

    Parameter changes (``pending``) and reset requests wait for the next set. ``process(ns,
    items)`` runs each set; whatever it raises goes to ``failed(ns, cause, detail)``, and
    ``log(level, text)`` says what the worker does.
    """

    def __init__(self, stage, cond: threading.Condition, health_: health.Health, process,
                 failed, log, loop):
        # ``loop`` (the node's own method that calls serve) runs the thread, so a stack dump of
        # the node names the node's file
        super().__init__(name='estimator_worker', daemon=True, target=loop)
        self.stage, self.cond, self.health = stage, cond, health_
        self._process, self._failed, self._log = process, failed, log
        self.work: collections.deque = collections.deque()
        self.pending: dict = {}  # parameter changes, applied between sets (guarded by cond)
        self.reset_requested = False
        self.stopping = False

    def put(self, ns: int, items, restart: bool, frame_policy: str) -> None:
        """Queue a complete set (``cond`` held); 'latest' keeps only the newest."""
        self.health.count('sets_complete')
        limit = 1 if frame_policy == 'latest' else ALL_POLICY_LIMIT
        while len(self.work) >= limit:
            self.work.popleft()
            self.health.count('sets_skipped')
        self.work.append((ns, items, restart))
        self.cond.notify()

    def request_reset(self) -> None:
        with self.cond:
            self.reset_requested = True

    def stop(self, timeout: float = 10.0) -> None:
        with self.cond:
            self.stopping = True
            self.cond.notify_all()
        if self.is_alive():
            self.join(timeout=timeout)

    def serve(self) -> None:
        """Warm the kernels up, then serve sets until stopped."""
        try:
            from silpose_ros.core.estimator import warmup

            seconds = warmup()  # compile or load the kernels now rather than on the first frame
            if seconds > 2.0:  # a compile, not a cache load: say why the first pose was late
                self._log('info', f"compiled the estimator's kernels in {seconds:.0f} s (numba "
                          'caches them on disk; later starts load them in well under a second)')
            else:  # said either way: the moment the estimator is ready for its first set
                self._log('info', f"loaded the estimator's kernels in {seconds:.1f} s")
        except Exception as exc:  # noqa: BLE001 - the first frame then pays for it, nothing worse
            self._log('warning',
                      f'kernel warm-up failed, the first frame compiles them instead: {exc}')
        while True:
            with self.cond:
                while not self.work and not self.stopping:
                    self.cond.wait(0.5)
                if self.stopping:
                    return
                ns, items, restart = self.work.popleft()
                pending, self.pending = self.pending, {}
                reset, self.reset_requested = self.reset_requested, False
            try:
                if pending:
                    self.stage.reconfigure(**pending)
                if reset or restart:
                    self.stage.reset()
                    if restart:
                        self._log('info', f'stamps jumped back to {ns * 1e-9:.3f} s: starting '
                                  'over (tracking state dropped)')
                self._process(ns, items)
            # the worker must survive anything a message or parameter causes
            except Exception as exc:  # noqa: BLE001
                self._failed(ns, type(exc).__name__, f'{type(exc).__name__}: {exc}')
