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
An offline run whose output disk fills up: a clear error, a readable bag and a true summary.

The bag writer rolls the bag back to its last flush and closes it readable (``bag.space``); the
run stops there. Frames estimated after that flush are in no file, so :func:`settle` reads the
closed bag back and takes them out of the counts: the summary, the exit code (4) and ``--json``
say what OUTPUT really holds, and ``--resume`` estimates the rest once there is room.
"""

from __future__ import annotations

from pathlib import Path

from silpose_ros.bag.space import describe, is_out_of_space


def is_full(exc: BaseException) -> bool:
    """Whether a run stopped because an output's disk (quota, file-size limit) is full."""
    return is_out_of_space(exc)


def error_text(exc: BaseException) -> str:
    """Return the summary's one-line error for a full output disk."""
    from silpose_ros.bag import BagFullError

    if isinstance(exc, BagFullError):
        what = str(exc)
    else:  # e.g. the --csv file's disk
        name = getattr(exc, 'filename', None) or 'an output'
        what = f'{name}: the disk is full ({describe(exc)})'
    return f'{what}. Free space, then run the same command with --resume to finish'


def settle(out: Path, written: list, counts, residuals: list) -> int:
    """
    Take the frames written this run but absent from the closed bag ``out`` out of the counts.

    ``written`` lists (stamp_ns, status) in the order the frames were written; the bag keeps a
    prefix of them. ``counts`` (estimated and skip causes) and ``residuals`` (one per estimated
    frame, same order) are corrected in place. Returns the number of frames lost.
    """
    from silpose_ros.bag import BagError, open_reader
    from silpose_ros.offline.output import STATIC_TOPICS

    try:
        with open_reader(out) as bag:
            present = {m.log_time_ns for m in bag.messages()
                       if m.topic not in STATIC_TOPICS}
    except (BagError, OSError):
        present = set()  # unreadable: nothing of this run can be counted as kept
    lost = [(s, st) for s, st in written if s not in present]
    for _, status in lost:
        counts['estimated' if status == 'ok' else status] -= 1
    n_ok = sum(1 for _, st in lost if st == 'ok')
    if n_ok:
        del residuals[len(residuals) - n_ok:]
    return len(lost)
