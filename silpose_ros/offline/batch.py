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
The run over a recording's synchronised sets, shared by ``process-bag`` and ``process-video``.

A front end reads its input (a bag's topics, or video files), learns the background and builds the
:class:`~silpose_ros.offline.processor.ProcessorSpec`; :func:`process_sets` then opens (or resumes)
OUTPUT, runs every set through the one processor (in this process, or over ``--jobs`` worker
processes), writes the frames, ``--csv``, ``--export`` and ``--json`` and returns the exit code.

The source of sets is duck-typed: ``source`` has ``path``, ``storage`` (the default output format)
and ``warnings``; ``reader`` has ``sets()`` (objects with ``stamp`` and ``items``), ``counters()``,
``examples`` and ``read_error``, as :class:`~silpose_ros.offline.reader.SetReader` does.
"""

from __future__ import annotations

import collections
import json
from pathlib import Path
import sys
import time

from silpose_ros.bag import BagError
from silpose_ros.offline import full_disk
from silpose_ros.offline.dispatch import run_estimation
from silpose_ros.offline.export import export_output
from silpose_ros.offline.output import (
    CsvOutput,
    open_output,
    topic_qos,
    write_atomically,
    write_frame,
    write_static,
)
from silpose_ros.offline.processor import FrameResult, SET_SKIP_REASONS, SetTask
from silpose_ros.offline.progress import Progress
from silpose_ros.offline.segments import plan_of
from silpose_ros.offline.settings import PROG
from silpose_ros.offline.summary import (
    build_summary, count_fresh_search, count_missing, print_summary)


FLUSH_INTERVAL_S = 1.0


def process_sets(args, guard, settings, rig, model, source, make_reader, spec, topics,
                 background, inp: Path, out: Path, jobs: int, t_start: float, upper: int,
                 prog: str = PROG) -> dict:
    """
    Estimate every set that is neither background nor already in OUTPUT; return the summary.

    ``make_reader(skip)`` gives the reader of sets; ``skip`` (stamps not to decode) lets a video
    reader pass over the frames of a resumed run cheaply. ``background`` is (stamps of the
    background sets, description, seconds). ``upper`` bounds the number of sets (progress).
    """
    bg_stamps, bg_note, bg_seconds = background
    resume, storage, writer = open_output(args, topics, inp, out, source)
    if settings.mode == 'tracking' and resume is not None and resume.last_pose is not None:
        spec.previous = resume.last_pose

    counts = collections.Counter()
    residuals: list[float] = []
    examples: dict[str, str] = {}
    state = {'interrupted': None, 'error': None}
    extra: dict = {}
    csv_file = None
    no_estimate: list[int] = []
    done_stamps = resume.done if resume else set()
    progress = Progress(
        max(0, upper - len(bg_stamps) - len(done_stamps)), args.log_every,
        enabled=not args.quiet, prog=prog,
    )
    # segments compute the sets of OUTPUT again where they need them: the reader must not skip them
    reader = make_reader(set() if plan_of(args, settings.mode) else done_stamps)
    t_main = time.monotonic()
    last_flush = time.monotonic()
    written: list[tuple[int, str]] = []  # (stamp, status) of every frame written, in order
    emitted: list[float] = []  # monotonic time of every frame written: start-up cost, steady rate
    # /tf_static and /robot_description: once, at the first frame kept or written
    static = {'written': False}

    def write_static_once(stamp_ns: int) -> None:
        if not static['written']:
            write_static(writer, stamp_ns, model, rig, settings)
            static['written'] = True

    def skipped():
        return sum(counts[k] for k in SET_SKIP_REASONS)

    def emit(r: FrameResult):
        nonlocal last_flush
        emitted.append(time.monotonic())
        written.append((r.stamp_ns, r.status))
        with guard.critical():
            write_static_once(r.stamp_ns)
            write_frame(writer, r, model, rig, settings)
            if r.status == 'ok':
                counts['estimated'] += 1
                residuals.append(r.residual)
                if csv_file is not None:
                    csv_file.write(r)
            else:
                counts[r.status] += 1
                no_estimate.append(r.stamp_ns)
                examples.setdefault(r.status, f'set stamped {r.stamp_ns}: {r.detail}')
            count_missing(counts, examples, r)
            count_fresh_search(counts, r)
            # Flushing only here keeps whole frames on disk whatever kills the process.
            if time.monotonic() - last_flush >= FLUSH_INTERVAL_S:
                writer.flush()
                last_flush = time.monotonic()
        progress.update(counts['estimated'] + skipped(), counts['estimated'], skipped())

    def tasks(keep_done: bool):
        for s in reader.sets():
            counts['sets'] += 1
            if s.stamp in bg_stamps:
                counts['background'] += 1
                continue
            if s.stamp in done_stamps:
                counts['already_done'] += 1
                if not keep_done:  # segments compute them again where they need them
                    continue
            yield SetTask(counts['sets'] - 1, s.stamp, s.items)

    try:
        with guard.critical():
            for name, msgtype in topics.items():
                writer.add_topic(name, msgtype,
                                 qos=resume.qos.get(name) if resume else topic_qos(name))
            if resume:
                resume.copy_into(writer)
                if resume.first_stamp is not None:
                    write_static_once(resume.first_stamp)
            writer.flush()
            if args.csv:
                csv_file = CsvOutput(Path(args.csv), model, resume, spec.avatar_file)
        extra = run_estimation(args, spec, jobs, tasks, emit, guard, done_stamps,
                               lambda t: print(f'{prog}: {t}', file=sys.stderr))
    except KeyboardInterrupt as exc:
        state['interrupted'] = str(exc) or 'SIGINT'
    except Exception as exc:  # noqa: BLE001 - keep what was written; report below
        state['full'] = full_disk.is_full(exc)
        state['error'] = (full_disk.error_text(exc) if state['full']
                          else f'{type(exc).__name__}: {exc}')
    finally:
        guard.closing = True
        try:
            writer.close()
        except BagError as exc:
            state['error'] = state['error'] or str(exc)
        if csv_file is not None:
            # after a full disk the rows stay in <csv>.partial, which --resume completes
            csv_file.close(keep_partial=state.get('full', False))
        if resume:
            resume.swap()
        guard.closing = False
    if state.get('full'):
        counts['lost_to_full_disk'] = full_disk.settle(out, written, counts, residuals)
    progress.update(counts['estimated'] + skipped(), counts['estimated'], skipped(), final=True)
    if reader.read_error:
        state['error'] = state['error'] or f'input: {reader.read_error}'
    exports = export_output(args.export_targets, out, model, no_estimate, state,
                            lambda t: print(f'{prog}: {t}', file=sys.stderr))
    summary = build_summary(
        args, settings, source, out, storage, jobs, counts, residuals, reader, examples,
        bg_note, bg_seconds, len(bg_stamps), time.monotonic() - t_main,
        time.monotonic() - t_start, state, resume, topics, [t - t_main for t in emitted],
    )
    if exports:
        summary['exports'] = exports
    summary.update(extra)
    return summary


def finish(args, summary: dict, prog: str = PROG) -> int:
    """Print the summary, write ``--json``; return the exit code."""
    print_summary(summary, prog)
    if args.json:
        try:
            write_atomically(Path(args.json), json.dumps(summary, indent=2, default=str) + '\n')
        except OSError as exc:
            print(f'{prog}: error: --json {args.json} could not be written ({exc})',
                  file=sys.stderr)
            return summary['exit_code'] or 4
    return summary['exit_code']
