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
Where the sets of a batch run are estimated: this process, ``--jobs`` processes or ``--cluster``.

:func:`run_estimation` is what :func:`~silpose_ros.offline.batch.process_sets` calls. Single mode
sends every set on its own; tracking with ``--segment-length`` sends overlapping segments
(:mod:`silpose_ros.offline.segments`). Whatever runs them, the results come back to the one writer
of the driving process in recording order, and since every set (or segment) is estimated from its
own data and the configured seed alone, they are the same for any number of workers.

An executor has ``submit_set(task)`` and ``submit_segment(segment)`` (each returns a future) and
``slots`` (how many tasks it runs at once): a process pool here, a Dask client there
(:mod:`silpose_ros.offline.cluster`). Twice as many sets as slots are kept in flight, so no worker
waits; of segments, which carry all their sets' images, one more than the slots.
"""

from __future__ import annotations

import collections

from silpose_ros.offline.processor import SetProcessor, worker_init, worker_run


def run_in_order(window: int, items, call, emit, guard) -> None:
    """
    Submit ``call(item)`` for every item, ``emit`` the results in the items' order.

    At most ``window`` futures are in flight. A future leaves the queue only once its result
    is in hand, so an interrupt while waiting cannot lose it and the output stays an unbroken
    prefix of the recording. On an interrupt the results already computed are emitted (in order)
    and nothing new starts.
    """
    inflight: collections.deque = collections.deque()
    try:
        for item in items:
            inflight.append(call(item))
            while len(inflight) >= window:
                r = inflight[0].result()
                inflight.popleft()
                emit(r)
        while inflight:
            r = inflight[0].result()
            inflight.popleft()
            emit(r)
    except KeyboardInterrupt:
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


class LocalPool:
    """``--jobs N``: worker processes of this machine, each with its own processor."""

    def __init__(self, jobs: int, spec):
        from concurrent.futures import ProcessPoolExecutor
        import multiprocessing

        # spawn: forking a parent that has started numba/OpenMP thread pools or GL contexts can
        # hang.
        self._pool = ProcessPoolExecutor(
            jobs, mp_context=multiprocessing.get_context('spawn'), initializer=worker_init,
            initargs=(spec,))
        self.slots = jobs

    def submit_set(self, task):
        return self._pool.submit(worker_run, task)

    def submit_segment(self, segment):
        return self._pool.submit(worker_run_segment, segment)

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class InProcess:
    """``--jobs 1``: this process; a future is the finished result."""

    slots = 1

    def __init__(self, spec):
        self._proc = SetProcessor(spec)

    def submit_set(self, task):
        return _Done(self._proc.process(task))

    def submit_segment(self, segment):
        return _Done(run_segment(self._proc, segment))

    def close(self) -> None:
        pass


class _Done:

    def __init__(self, value):
        self.value = value

    def result(self):
        return self.value

    def cancel(self) -> bool:
        return False

    def cancelled(self) -> bool:
        return False


def run_segment(proc: SetProcessor, segment) -> list:
    """Estimate one segment's sets in order, starting from a fresh search (no tracking state)."""
    proc.estimation.reset()
    return [proc.process(task) for task in segment.tasks]


def worker_run_segment(segment) -> list:
    from silpose_ros.offline import processor

    return run_segment(processor._WORKER, segment)


def run_estimation(args, spec, jobs: int, tasks, emit, guard, done, say) -> dict:
    """
    Estimate the sets of ``tasks(keep_done)`` on the executor the options ask for.

    Return what the summary gains: ``segments`` (tracking with ``--segment-length``: the stitches)
    and ``cluster`` (``--cluster``: address and workers). ``done``: the stamps already in OUTPUT
    (a resumed run); in segments they are computed again where a segment needs them, but never
    written twice. ``say(text)`` reports (the stitches that disagree).
    """
    from silpose_ros.offline import segments
    from silpose_ros.pipeline.estimation import warm_kernels

    address = getattr(args, 'cluster', None)
    if not address:  # here, before the workers start: they then load the kernels from the cache
        warm_kernels(say)
    if address:
        from silpose_ros.offline.cluster import ClusterExecutor

        executor = ClusterExecutor(args.cluster_client, address, spec)
    elif jobs > 1:
        executor = LocalPool(jobs, spec)
    else:
        executor = InProcess(spec)
    extra = {'cluster': executor.describe()} if address else {}
    plan = segments.plan_of(args, spec.config.mode)
    try:
        if plan is None:
            run_in_order(2 * executor.slots, tasks(False), executor.submit_set, emit, guard)
        else:
            extra['segments'] = segments.run_segments(
                executor, plan, tasks(True), done, emit, guard, say)
        return extra
    finally:
        guard.closing = True
        executor.close()


def prepare_workers(args, mode: str, say) -> int:
    """
    Return ``--jobs`` (0: one per CPU; 1 where tracking runs as one track, in order).

    With ``--cluster``, connect to it now (``args.cluster_client``), before any output is opened:
    a missing package or an unreachable scheduler is a one-line error
    (:class:`~silpose_ros.offline.settings.ProcessBagError`).
    """
    import os

    from silpose_ros.offline import segments
    from silpose_ros.offline.settings import ProcessBagError

    reason = segments.check_options(args)
    if reason:
        raise ProcessBagError(reason)
    if getattr(args, 'cluster', None):
        from silpose_ros.offline.cluster import connect

        args.cluster_client = connect(args.cluster)
        if args.jobs != 1:
            say(f"note: --cluster runs on the cluster's workers; --jobs {args.jobs} ignored")
        return 1
    jobs = args.jobs if args.jobs > 0 else (os.cpu_count() or 1)
    if mode == 'tracking' and jobs > 1 and segments.plan_of(args, mode) is None:
        say(f'note: tracking mode runs the sets in order; --jobs {jobs} ignored (or cut it into '
            'segments: --segment-length)')
        return 1
    return jobs
