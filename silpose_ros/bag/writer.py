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
Writing new rosbag2 recordings (sqlite3 or MCAP) with the pure-Python ``rosbags`` library.

Bags are what rosbag2 on Jazzy writes: the Jazzy message definitions and RIHS01 type-description
hashes, metadata version 9, the distro in the sqlite3 schema row and ``topic_type_hash`` on MCAP
channels (``storage_jazzy``). Interruption safety is described at ``BagWriter``;
``repair(path)`` makes a bag whose writer was killed readable again. ``prepare_output`` holds the
rules for where a bag may be written.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import os
from pathlib import Path
import shutil
import threading
import time
from typing import Sequence

from rosbags.interfaces import Qos
from rosbags.rosbag2 import Writer as _Writer
from rosbags.rosbag2.enums import StoragePlugin
from silpose_ros.bag import space
from silpose_ros.bag.errors import BagError, BagFullError
from silpose_ros.bag.messages import jazzy_typestore
from silpose_ros.bag.metadata import (
    build_metadata,
    dump_yaml,
    load_metadata,
    make_qos,
    METADATA_VERSION,
    norm_topic,
    STORAGE_SUFFIX,
    STORAGES,
    write_metadata,
)
from silpose_ros.bag.storage_jazzy import adapt as _adapt_storage


# ----------------------------------------------------------------------------------------------------------------
# Where a bag may be written


def _is_within(a: Path, b: Path) -> bool:
    try:
        a.relative_to(b)
        return True
    except ValueError:
        return False


def _looks_like_bag(path: Path) -> bool:
    if not path.is_dir():
        return False
    names = {p.name for p in path.iterdir()}
    return 'metadata.yaml' in names or any(Path(n).suffix in STORAGE_SUFFIX for n in names)


def _metadata_lists(bag_dir: Path, name: str) -> bool:
    """
    Whether ``bag_dir/metadata.yaml`` lists the storage file ``name``.

    (unreadable metadata: assume it does).
    """
    if not (bag_dir / 'metadata.yaml').is_file():
        return False
    try:
        info = load_metadata(bag_dir)['rosbag2_bagfile_information']
        return any(Path(str(p)).name == name for p in info.get('relative_file_paths') or [])
    except Exception:  # noqa: BLE001 - cannot tell, so protect the folder too
        return True


def input_paths(inp: str | os.PathLike) -> list[Path]:
    """
    Return what writing a bag must not touch for the input ``inp`` (absolute paths).

    a bag directory (or a path without a suffix); a bare ``.db3``/``.mcap`` file, and its folder
    only where that folder is a bag whose metadata.yaml lists the file. Files beside a bare input
    are fair game.
    """
    ip = Path(inp).absolute()
    if ip.is_dir() or not ip.suffix:
        return [ip]
    return [ip, ip.parent] if _metadata_lists(ip.parent, ip.name) else [ip]


def overlaps_input(out: str | os.PathLike, inp: str | os.PathLike) -> bool:
    """
    Whether a bag written at ``out`` would overwrite or write into the input ``inp``.

    ``out`` is, lies inside or holds one of :func:`input_paths`.
    """
    op = Path(out).absolute()
    return any(_is_within(op, p) or _is_within(p, op) for p in input_paths(inp))


def prepare_output(
    path: str | os.PathLike, *, overwrite: bool = False, inputs: Sequence = ()
) -> Path:
    """
    Check that ``path`` may be written as a new bag.

    With ``overwrite`` remove an existing *bag* there.

    Refuses: an existing output without ``overwrite``; an output that is, contains or lies inside
    an input (see :func:`input_paths`: beside a bare .db3/.mcap is allowed) or lies inside another
    bag; overwriting something that is not a bag (never deletes arbitrary folders).
    """
    out = Path(path).absolute()
    for inp in inputs:
        if overlaps_input(out, inp):
            raise BagError(
                f'refusing to write {out}: it would overwrite or write into the input '
                f'{Path(inp).absolute()}'
            )
    for parent in out.parents:
        if (parent / 'metadata.yaml').exists():
            raise BagError(f'refusing to write {out}: it is inside the bag {parent}')
    if out.exists() or out.is_symlink():
        if not overwrite:
            raise BagError(
                f'{out} exists already; choose another output or pass overwrite=True '
                '(--overwrite) to replace it'
            )
        if out.is_dir() and not any(out.iterdir()):
            out.rmdir()
        elif _looks_like_bag(out):
            shutil.rmtree(out)
        else:
            raise BagError(
                f'{out} exists and is not a rosbag2 directory; not removing it even with overwrite'
            )
    if not out.parent.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
    return out


@dataclass
class _Topic:
    conn: object
    msgtype: str
    count: int = 0
    qos: list = field(default_factory=list)


class BagWriter:
    """
    Write a new rosbag2.

    (sqlite3 or MCAP) that ``ros2 bag info/play``, PlotJuggler and Foxglove read.

    Interruption safety: rosbags keeps everything in one sqlite transaction / in-memory MCAP chunk
    and writes metadata.yaml only on close, so a killed writer leaves nothing readable. This writer
    therefore flushes every ``flush_interval_s`` seconds (and on ``flush()``):

    * sqlite3 runs in WAL mode; a flush commits and checkpoints into the .db3, so the .db3 always
      holds a consistent database up to the last flush (uncommitted pages live only in the -wal
      file, which readers of a killed bag ignore). On close the journal mode goes back to DELETE,
      the format every reader expects.
    * MCAP: a flush closes the pending chunk and hands it to the OS, so the file holds complete
      chunks up to the last flush but no summary/footer. ``open_reader`` reports such a file;
      ``repair()`` rewrites it.
    * metadata.yaml is rewritten atomically (write + rename) after every flush with the counts
      flushed so far.

    A SIGKILL therefore loses at most the last ``flush_interval_s`` of data. A Python exception
    (Ctrl-C included) inside a ``with BagWriter(...)`` block still closes the bag properly. A full
    disk raises :class:`BagFullError` from the write or flush that met it, with the bag rolled back
    to its last flush and the space for closing it held back (``space``): ``close()`` then leaves a
    readable bag of everything flushed, and later writes raise the same error.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        storage: str = 'sqlite3',
        *,
        overwrite: bool = False,
        inputs: Sequence = (),
        flush_interval_s: float = 1.0,
        typestore=None,
        fsync: bool = False,
    ):
        if storage not in STORAGES:
            raise BagError(
                f'unknown storage format {storage!r} (supported: {", ".join(STORAGES)})'
            )
        self.path = prepare_output(path, overwrite=overwrite, inputs=inputs)
        self.storage = storage
        self.flush_interval_s = float(flush_interval_s)
        self.fsync = fsync
        self.typestore = typestore or jazzy_typestore()
        self._topics: dict[str, _Topic] = {}
        self._min_t = 2**63 - 1
        self._max_t = 0
        self._last_flush = time.monotonic()
        self._closed = False
        self._w = _Writer(
            self.path,
            version=METADATA_VERSION,
            storage_plugin=StoragePlugin.SQLITE3 if storage == 'sqlite3' else StoragePlugin.MCAP,
        )
        try:
            self._w.open()
        except Exception as err:  # noqa: BLE001
            raise BagError(f'{self.path}: cannot create bag ({err})') from err
        self.file = self._w.storage.path
        _adapt_storage(self._w.storage, storage, self._storage_metadata_text)
        if storage == 'sqlite3':
            self._w.storage.conn.execute('PRAGMA journal_mode=WAL')
        self._failed: str | None = None
        self._reserve = space.Reserve(self.path)
        try:
            self._write_metadata()
            self._reserve.ensure(space.reserve_needed(self._w.storage))
        except OSError as err:
            if not space.is_out_of_space(err):
                raise
            self._reserve.release()
            raise BagFullError(f'{self.path}: no room to start a bag on this disk '
                               f'({space.describe(err)})') from err
        self._checkpoint = self._take_checkpoint()

    # -- topics and messages
    # ------------------------------------------------------------------------------------
    def add_topic(
        self,
        topic: str,
        msgtype: str,
        *,
        qos: Sequence[Qos] | None = None,
        msgdef: str | None = None,
        type_hash: str | None = None,
    ) -> str:
        """
        Register ``topic`` (made absolute, as rosbag2 stores it).

        Definition and RIHS01 hash come from the typestore unless given (``msgdef``/``type_hash``
        for types the store lacks, e.g. when recording).
        """
        name = norm_topic(topic)
        if name in self._topics:
            if self._topics[name].msgtype != msgtype:
                raise BagError(
                    f'{self.path}: topic {name} already added with type '
                    f'{self._topics[name].msgtype}'
                )
            return name
        qos = [make_qos()] if qos is None else list(qos)
        kwargs = {}
        if msgtype in self.typestore.types and (msgdef is None or type_hash is None):
            kwargs['typestore'] = self.typestore
        else:
            if msgdef is None or not type_hash:
                raise BagError(
                    f'{self.path}: no definition for {msgtype} (topic {name}): not in the '
                    'typestore '
                    'and no msgdef/type_hash given'
                )
            kwargs.update(msgdef=msgdef, rihs01=type_hash)
        conn = self._w.add_connection(name, msgtype, offered_qos_profiles=qos, **kwargs)
        self._topics[name] = _Topic(conn, msgtype, 0, qos)
        return name

    def write(self, topic: str, log_time_ns: int, msg, msgtype: str | None = None):
        """Serialise a rosbags message object and write it; the topic is added on first use."""
        msgtype = msgtype or getattr(msg, '__msgtype__', None)
        if msgtype is None:
            raise BagError(
                f'{self.path}: cannot tell the message type of {type(msg).__name__}; pass msgtype='
            )
        name = self.add_topic(topic, msgtype)
        self.write_raw(name, log_time_ns, self.typestore.serialize_cdr(msg, msgtype))

    def write_raw(self, topic: str, log_time_ns: int, data: bytes | memoryview):
        """Write already serialised CDR bytes to a topic added with ``add_topic``."""
        name = norm_topic(topic)
        t = self._topics.get(name)
        if t is None:
            raise BagError(f'{self.path}: topic {name} was not added (add_topic first)')
        if self._closed:
            raise BagError(f'{self.path}: writer is closed')
        if self._failed:
            raise BagFullError(self._failed)
        ts = int(log_time_ns)
        try:
            self._w.write(t.conn, ts, data)
        except Exception as err:  # noqa: BLE001 - only a full disk is handled here
            if space.is_out_of_space(err):
                self._out_of_space(err, f'writing {name}')
            raise
        t.count += 1
        self._min_t = min(self._min_t, ts)
        self._max_t = max(self._max_t, ts)
        self.maybe_flush()

    def maybe_flush(self):
        """
        Flush when ``flush_interval_s`` has passed since the last flush.

        (a negative interval: never).
        """
        if (
            self.flush_interval_s >= 0
            and time.monotonic() - self._last_flush >= self.flush_interval_s
        ):
            self.flush()

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self._topics.values())

    # -- durability
    # ---------------------------------------------------------------------------------------------
    def flush(self):
        """
        Make everything written so far survive a kill of this process.

        (see the class docstring).
        """
        if self._closed or self._failed:
            return
        st = self._w.storage
        try:
            # Space for closing the bag first: a flush that would leave none is not committed.
            self._reserve.ensure(space.reserve_needed(st))
            if self.storage == 'sqlite3':
                st.conn.commit()
                st.conn.execute('PRAGMA wal_checkpoint(TRUNCATE)')
            else:
                if (
                    st.chunk.msgs
                ):  # a chunk with only schemas/channels would carry a nonsense time range
                    st.close_chunk()
                st.bio.flush()
                if self.fsync:
                    os.fsync(st.bio.fileno())
        except Exception as err:  # noqa: BLE001 - only a full disk is handled here
            if space.is_out_of_space(err):
                self._out_of_space(err, 'flushing')
            raise
        self._checkpoint = self._take_checkpoint()
        try:
            self._write_metadata()
        except OSError as err:
            if space.is_out_of_space(err):
                self._out_of_space(err, 'writing metadata.yaml')
            raise
        self._last_flush = time.monotonic()

    def _take_checkpoint(self) -> space.Checkpoint:
        counts = {name: t.count for name, t in self._topics.items()}
        return space.take_checkpoint(self.storage, self._w, counts, self._min_t, self._max_t)

    def _out_of_space(self, err: BaseException, what: str):
        """Roll back to the last flush, release the reserve and raise :class:`BagFullError`."""
        cp = space.roll_back(self.storage, self._w, self._checkpoint)
        for name, t in self._topics.items():
            t.count = cp.counts.get(name, 0)
        self._min_t, self._max_t = cp.min_t, cp.max_t
        self._reserve.release()
        self._failed = (
            f'{self.path}: the disk is full ({space.describe(err)}) while {what}; the bag keeps '
            f'the {sum(cp.counts.values())} messages written up to its last flush'
        )
        raise BagFullError(self._failed) from err

    def _metadata_dict(self) -> dict:
        count = self.message_count
        start = self._min_t if count else 0
        duration = max(0, self._max_t - self._min_t) if count else 0
        return build_metadata(
            self.storage,
            [self.file.name],
            [(name, t.msgtype, t.count, t.conn.digest, t.qos) for name, t in self._topics.items()],
            start,
            duration,
            [(self.file.name, start, duration, count)],
        )

    def _storage_metadata_text(self) -> str:
        return dump_yaml(self._metadata_dict()['rosbag2_bagfile_information']).strip()

    def _write_metadata(self):
        write_metadata(self.path, self._metadata_dict(), fsync=self.fsync)

    def close(self):
        if self._closed:
            return
        self._closed = True
        self._reserve.release()  # what closing needs was held back for this moment
        try:
            if self.storage == 'sqlite3':
                self._w.storage.conn.commit()
                self._w.storage.conn.execute('PRAGMA journal_mode=DELETE')
            self._w.close()
            # rosbags wrote its own metadata.yaml; replace it with ours so that eager and final
            # files agree.
            self._write_metadata()
        except Exception as err:  # noqa: BLE001
            why = space.describe(err) if space.is_out_of_space(err) else err
            raise BagError(f'{self.path}: closing the bag failed ({why}); `silpose repair '
                           f'{self.path}` keeps what was flushed') from err

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        # Close even on exceptions (Ctrl-C): what was written is valid and worth keeping.
        self.close()
        return False


class ThreadedBagWriter:
    """
    A :class:`BagWriter` owned by a thread of its own, for callers that write from several threads.

    (the callbacks of a multi-threaded executor): sqlite3 objects may only be used in the thread
    that made them. ``add_topic`` and ``close`` wait for the writer thread and raise what it
    raised; ``write_raw`` only queues. A write error stays: every later call, and ``close``, raises
    it (the bag keeps what was written before). A writer never closed is closed at interpreter
    exit. Same arguments as :class:`BagWriter`.
    """

    def __init__(self, path, storage: str = 'sqlite3', **kwargs):
        import atexit
        import queue

        self._q: 'queue.Queue' = queue.Queue()
        self._error: BaseException | None = None
        self._closed = False
        self._thread = threading.Thread(
            target=self._serve, args=(path, storage, kwargs), name='bag_writer', daemon=True
        )
        self._thread.start()
        self._call(
            'open'
        )  # raises BagError (exists, unknown storage, ...) here, in the caller's thread
        self.path = self._path
        atexit.register(self.close)

    def _serve(self, path, storage, kwargs):
        writer = None
        while True:
            op, args, done = self._q.get()
            try:
                if op == 'open':
                    writer = BagWriter(path, storage, **kwargs)
                    self._path = writer.path
                elif op == 'add_topic' and self._error is None:
                    writer.add_topic(*args[0], **args[1])
                elif op == 'write' and self._error is None:
                    writer.write_raw(*args)
                    writer.maybe_flush()
                elif op == 'close':
                    if writer is not None:
                        writer.close()
                    return
            except BaseException as err:  # noqa: BLE001 - handed to the caller
                if self._error is None:
                    self._error = err
                if op == 'open':
                    return
            finally:
                if done is not None:
                    done.set()

    def _check(self):
        if self._error is not None:
            raise self._error
        if self._closed or not self._thread.is_alive():
            raise BagError(f'{getattr(self, "path", "?")}: the bag writer is closed')

    def _call(self, op, *args):
        self._check()
        done = threading.Event()
        self._q.put((op, args, done))
        while not done.wait(0.5):
            if not self._thread.is_alive():
                break
        if self._error is not None:
            raise self._error

    def add_topic(self, *args, **kwargs):
        self._call('add_topic', args, kwargs)

    def write_raw(self, topic: str, log_time_ns: int, data):
        self._check()
        self._q.put(('write', (topic, log_time_ns, bytes(data)), None))

    def maybe_flush(self):
        """Flushing happens in the writer thread, after every write that is due for one."""

    def close(self):
        import atexit

        if self._closed:
            return
        atexit.unregister(self.close)
        if self._thread.is_alive():
            done = threading.Event()
            self._q.put(('close', (), done))
            done.wait()
        self._closed = True
        self._thread.join()
        if self._error is not None:
            raise self._error

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        self.close()
        return False
