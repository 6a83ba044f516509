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

"""A bag whose disk fills up: BagFullError, rolled back to its last flush, closed readable."""

import errno
import io
import os

import pytest
from silpose_ros import bag as b
from silpose_ros.bag import space


class _Quota(io.RawIOBase):
    """A file that takes ``left`` more bytes, then fails like a full disk (ENOSPC)."""

    def __init__(self, inner, left):
        self.inner, self.left = inner, left

    def write(self, data):
        if len(data) > self.left:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self.left -= len(data)
        return self.inner.write(data)

    def writable(self):
        return True

    def tell(self):
        return self.inner.tell()

    def flush(self):
        self.inner.flush()

    def fileno(self):
        return self.inner.fileno()

    def close(self):
        self.inner.close()


def _fill_until_full(w, start):
    """Write 2 kB messages, flushing every 5, until the disk is full; return how many."""
    i = start
    with pytest.raises(b.BagFullError) as exc:
        while i < start + 10_000:
            w.write('/x', 1000 + i, b.float64_msg(float(i)))
            w.write_raw('/blob', 1000 + i, bytes(2048))
            i += 1
            if i % 5 == 0:
                w.flush()
    return exc.value


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_full_disk_rolls_back_to_the_last_flush_and_closes_readable(tmp_path, storage):
    w = b.BagWriter(tmp_path / 'bag', storage, flush_interval_s=-1)
    w.add_topic('/blob', 'std_msgs/msg/UInt8MultiArray')
    for i in range(10):
        w.write('/x', 1000 + i, b.float64_msg(float(i)))
    w.flush()
    if storage == 'sqlite3':
        # SQLite's own "database or disk is full" (SQLITE_FULL), a few pages from now
        pages = w._w.storage.conn.execute('PRAGMA page_count').fetchone()[0]
        w._w.storage.conn.execute(f'PRAGMA max_page_count = {pages + 6}')
    else:
        st = w._w.storage
        st.bio = io.BufferedWriter(_Quota(st.bio, 30_000), buffer_size=4096)
    err = _fill_until_full(w, 10)
    assert 'the disk is full' in str(err) and str(tmp_path / 'bag') in str(err)
    assert ('SQLITE_FULL' if storage == 'sqlite3' else 'ENOSPC') in str(err)
    with pytest.raises(b.BagFullError):  # a failed writer stays failed
        w.write('/x', 99_999, b.float64_msg(0.0))
    w.close()
    assert not (tmp_path / 'bag' / space.RESERVE_NAME).exists()
    with b.open_reader(tmp_path / 'bag') as r:
        assert r.warnings == []  # metadata.yaml agrees with the storage
        xs = [m.msg.data for m in r.messages(['/x'], decode=True)]
        blobs = r.topics['/blob'].count
    # what is kept is an unbroken prefix, of whole flushes (a flush every 5 of the blob loop)
    assert xs == [float(i) for i in range(len(xs))] and len(xs) >= 10
    assert blobs == len(xs) - 10 and blobs % 5 == 0


def test_no_room_for_the_reserve_fails_before_the_flush_commits(tmp_path, monkeypatch):
    w = b.BagWriter(tmp_path / 'bag', 'mcap', flush_interval_s=-1)
    for i in range(3):
        w.write('/x', 1000 + i, b.float64_msg(float(i)))
    w.flush()
    for i in range(3, 6):
        w.write('/x', 1000 + i, b.float64_msg(float(i)))

    def full(*_args):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(space.os, 'posix_fallocate', full)
    monkeypatch.setattr(space, 'reserve_needed', lambda _st: 10**9)
    with pytest.raises(b.BagFullError, match='ENOSPC'):
        w.flush()
    monkeypatch.undo()
    w.close()
    with b.open_reader(tmp_path / 'bag') as r:
        assert r.warnings == [] and [m.msg.data for m in r.messages(decode=True)] == [0, 1, 2]


def test_out_of_space_is_told_apart_from_other_errors():
    import sqlite3

    assert space.is_out_of_space(OSError(errno.ENOSPC, 'x'))
    assert space.is_out_of_space(OSError(errno.EDQUOT, 'x'))
    assert space.is_out_of_space(sqlite3.OperationalError('database or disk is full'))
    wrapped = b.BagError('closing failed')
    wrapped.__cause__ = OSError(errno.ENOSPC, 'x')
    assert space.is_out_of_space(wrapped)
    assert not space.is_out_of_space(OSError(errno.EACCES, 'x'))
    assert not space.is_out_of_space(sqlite3.OperationalError('no such table: messages'))
    assert space.describe(OSError(errno.ENOSPC, 'x')) == 'ENOSPC: no space left on device'
