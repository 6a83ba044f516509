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
A bag that can always be closed: what the writer does when its disk fills up.

Closing a bag writes more (the MCAP summary and footer, metadata.yaml), and on a full disk that is
exactly what fails, leaving a bag that no reader opens. So the writer holds space back: a reserve
file in the bag's folder, grown at every flush to what closing the bag would need, *before* the
flush commits any data. At every flush that succeeds it also takes a :class:`Checkpoint` of the
storage. When a write or flush then fails for lack of space, :func:`roll_back` returns the storage
to the last checkpoint (sqlite3: the open transaction is rolled back; MCAP: the file is cut back to
the end of the last flushed chunk and the writer's index trimmed to match) and the reserve is
released, so that the bag closes with everything up to the last flush. The reserve is removed on
close; one left by a killed writer is harmless and ``repair`` removes it.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
import errno
from io import BytesIO
import os
from pathlib import Path
import sqlite3

RESERVE_NAME = '.silpose-reserve'
NO_SPACE_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG})
# What closing needs besides the MCAP chunk index: metadata.yaml twice (write + rename), the
# metadata record inside the file, schemas, channels and statistics. Measured at 8-20 kB for the
# outputs of this package; the margin covers bags of many more topics.
RESERVE_BASE = 256 * 1024
RESERVE_PER_CHUNK = 512  # a chunk index record: ~70 bytes + 10 per channel in the chunk


def is_out_of_space(err: BaseException | None) -> bool:
    """Whether ``err`` (or what caused it) says the disk, a quota or a file-size limit is full."""
    seen = 0
    while err is not None and seen < 8:
        if isinstance(err, OSError) and err.errno in NO_SPACE_ERRNOS:
            return True
        if isinstance(err, sqlite3.Error) and (
            getattr(err, 'sqlite_errorcode', None) == 13  # SQLITE_FULL
            or 'database or disk is full' in str(err)
        ):
            return True
        err = err.__cause__ or err.__context__
        seen += 1
    return False


def describe(err: BaseException) -> str:
    """One line for an out-of-space error, e.g. ``ENOSPC: no space left on device``."""
    if isinstance(err, OSError) and err.errno in NO_SPACE_ERRNOS:
        return f'{errno.errorcode[err.errno]}: {os.strerror(err.errno).lower()}'
    return f'SQLITE_FULL: {err}' if isinstance(err, sqlite3.Error) else str(err)


class Reserve:
    """Space held back in the bag's folder for closing it."""

    def __init__(self, folder: Path):
        self.path = Path(folder) / RESERVE_NAME
        self.size = 0

    def ensure(self, nbytes: int) -> None:
        """Grow the reserve file to ``nbytes`` (OSError ENOSPC when the disk has no room)."""
        if nbytes <= self.size:
            return
        fd = os.open(self.path, os.O_WRONLY | os.O_CREAT, 0o644)
        try:
            try:
                os.posix_fallocate(fd, 0, nbytes)
            except OSError as err:
                if err.errno in NO_SPACE_ERRNOS:
                    raise
                # a file system without fallocate: write the bytes, so they are really taken
                os.lseek(fd, self.size, os.SEEK_SET)
                left = nbytes - self.size
                while left > 0:
                    left -= os.write(fd, b'\0' * min(left, 1 << 16))
        finally:
            os.close(fd)
        self.size = nbytes

    def release(self) -> None:
        """Give the space back (before closing, or once the bag is closed)."""
        try:
            self.path.unlink()
        except FileNotFoundError:
            pass
        self.size = 0


def reserve_needed(storage) -> int:
    """Return the bytes closing the bag would take (a rosbags storage writer, as it is now)."""
    chunks = len(getattr(storage, 'chunks', ())) + 1
    return RESERVE_BASE + RESERVE_PER_CHUNK * chunks


@dataclass
class Checkpoint:
    """The state of a bag at its last successful flush."""

    counts: dict
    min_t: int
    max_t: int
    writer_counts: dict
    writer_times: tuple
    # MCAP only
    offset: int = 0
    chunks: int = 0
    schemas: int = 0
    channels: int = 0
    channel_stats: dict | None = None
    message_times: tuple = (0, 0)


def take_checkpoint(kind: str, w, counts: dict, min_t: int, max_t: int) -> Checkpoint:
    """Remember where the bag stands (``w``: the rosbags Writer; counts: per topic)."""
    cp = Checkpoint(dict(counts), min_t, max_t, dict(w.counts),
                    (w.min_timestamp, w.max_timestamp))
    if kind == 'mcap':
        st = w.storage
        cp.offset = st.bio.tell()
        cp.chunks = len(st.chunks)
        cp.schemas = len(st.schemas)
        cp.channels = len(st.channels)
        cp.channel_stats = dict(st.channel_stats)
        cp.message_times = (st.message_start_time, st.message_end_time)
    return cp


def roll_back(kind: str, w, cp: Checkpoint) -> Checkpoint:
    """
    Return the storage of the rosbags Writer ``w`` to checkpoint ``cp``; return what it holds.

    Messages written since are dropped. For sqlite3 the returned counts are read from the
    database: a flush can fail after its commit (in the WAL checkpoint), and then the database
    holds more than ``cp``.
    """
    w.counts.clear()
    w.counts.update(cp.writer_counts)
    w.min_timestamp, w.max_timestamp = cp.writer_times
    st = w.storage
    if kind == 'sqlite3':
        try:
            st.conn.rollback()
        except sqlite3.Error:
            pass  # sqlite rolled the transaction back itself (SQLITE_FULL in a commit)
        rows = st.conn.execute(
            'SELECT t.name, count(m.id), min(m.timestamp), max(m.timestamp) FROM topics t '
            'LEFT JOIN messages m ON m.topic_id = t.id GROUP BY t.id').fetchall()
        counts = {name: n for name, n, _, _ in rows}
        lows = [lo for _, n, lo, _ in rows if n]
        highs = [hi for _, n, _, hi in rows if n]
        return Checkpoint(counts, min(lows, default=cp.min_t), max(highs, default=cp.max_t),
                          cp.writer_counts, cp.writer_times)
    # MCAP: close the old handle first, so bytes it still buffers cannot land after the cut.
    try:
        st.bio.close()
    except OSError:
        pass
    bio = open(st.path, 'r+b')  # the storage owns the handle from here on
    bio.truncate(cp.offset)
    bio.seek(cp.offset)
    st.bio = bio
    del st.chunks[cp.chunks:]
    del st.schemas[cp.schemas:]
    del st.channels[cp.channels:]
    st.channel_stats = dict(cp.channel_stats)
    st.message_start_time, st.message_end_time = cp.message_times
    st.chunk = type(st.chunk)(2**63 - 1, 0, BytesIO(), defaultdict(list))
    return cp
