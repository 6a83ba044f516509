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
Reading rosbag2 recordings with the pure-Python ``rosbags`` library (no rclpy, no ROS install).

``open_reader`` opens rosbag2 directories (``metadata.yaml`` + storage files) and bare ``.db3`` /
``.mcap`` files, as written by ``ros2 bag record`` on Humble, Jazzy and later (metadata versions
4-9, sqlite3 schemas 1-4, MCAP with ``ros2msg``/``ros2idl`` schemas). Messages are deserialised
with the typestore of the distro that wrote the bag (see ``_pick_store``); types the store lacks
are taken from the definitions embedded in the bag.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
from pathlib import Path
import sqlite3
from typing import Iterable, Iterator, NamedTuple, Sequence

import numpy as np
from rosbags.interfaces import MessageDefinitionFormat
from rosbags.rosbag2 import Reader as _Reader
from rosbags.typesys import get_types_from_idl, get_types_from_msg, get_typestore, Stores
from silpose_ros.bag.damage import repair_hint, why_unopenable
from silpose_ros.bag.errors import BagError, ImageDecodeError
from silpose_ros.bag.messages import (
    compressed_to_array,
    COMPRESSED_TYPE,
    image_to_array,
    IMAGE_TYPE,
)
from silpose_ros.bag.metadata import bag_files, load_metadata, norm_topic, STORAGE_SUFFIX, STORAGES
from silpose_ros.bag.storage_jazzy import read_channel_metadata
from silpose_ros.core.stamps import stamp_to_ns


_MCAP_MAGIC = b'\x89MCAP0\r\n'


# ----------------------------------------------------------------------------------------------------------------
# Typestores


_DISTRO_STORES = {
    'foxy': Stores.ROS2_FOXY,
    'galactic': Stores.ROS2_GALACTIC,
    'humble': Stores.ROS2_HUMBLE,
    'iron': Stores.ROS2_IRON,
    'jazzy': Stores.ROS2_JAZZY,
    'kilted': Stores.ROS2_KILTED,
    'rolling': Stores.LATEST,
}


def _pick_store(ros_distro: str | None, metadata_version: int | None) -> Stores:
    # Bags say which distro wrote them only since metadata v8 (Jazzy). Older ones are dated by
    # their version: Foxy/Galactic/Humble write <= 5, Iron 6-7. The CDR layout of the common
    # message packages is the same across these distros, so a wrong guess only matters for the few
    # types that changed. 'rolling' names no fixed set of definitions, so the metadata version
    # dates such a bag better.
    distro = (ros_distro or '').lower()
    if distro in _DISTRO_STORES and distro != 'rolling':
        return _DISTRO_STORES[distro]
    if metadata_version is not None and metadata_version <= 5:
        return Stores.ROS2_HUMBLE
    if metadata_version is not None and metadata_version <= 7:
        return Stores.ROS2_IRON
    return Stores.LATEST if distro == 'rolling' else Stores.ROS2_JAZZY


def _types_from_definition(msgtype: str, msgdef) -> dict:
    if msgdef.format == MessageDefinitionFormat.MSG and msgdef.data.strip():
        return get_types_from_msg(msgdef.data, msgtype)
    if msgdef.format == MessageDefinitionFormat.IDL and msgdef.data.strip():
        sep = '=' * 80 + '\n'
        types = {}
        parts = (
            msgdef.data.split(sep)[1:]
            if msgdef.data.startswith(sep + 'IDL: ')
            else [None, msgdef.data]
        )
        for part in parts:
            if part is None:
                continue
            idl = part.split('\n', 1)[1] if part.startswith('IDL: ') else part
            types.update(get_types_from_idl(idl))
        return types
    return {}


# ----------------------------------------------------------------------------------------------------------------
# Reading


@dataclass(frozen=True)
class TopicInfo:
    name: str
    msgtype: str
    count: int
    type_hash: str = ''
    qos: tuple = ()  # rosbags Qos profiles the publishers offered when recorded


class BagMessage(NamedTuple):
    topic: str
    msgtype: str
    log_time_ns: int  # the bag's timestamp (receive time for ros2 bag record)
    data: bytes  # serialised CDR, exactly as stored
    msg: object = None  # deserialised message (rosbags typestore class) when requested


class ImageFrame(NamedTuple):
    topic: str
    log_time_ns: int
    stamp_ns: int | None  # header.stamp; None when the message could not be deserialised
    frame_id: str
    image: np.ndarray | None  # (H, W) mono or (H, W, 3) RGB; None when undecodable
    encoding: str  # encoding / format string as recorded
    error: str | None = None


def _zstd():
    try:
        from compression import zstd  # Python >= 3.14
    except ImportError:
        from backports import zstd  # what rosbags itself uses before 3.14
    return zstd


class BagReader:
    """
    An open rosbag2 recording.

    Use ``open_reader(path)``; close with ``close()`` or a ``with`` block.
    """

    def __init__(self, path: Path, reader, storage: str, metadata: dict | None, files: list[Path]):
        self.path = path
        self._reader = reader
        self.storage = storage
        self.files = files
        self.metadata = metadata  # the parsed metadata.yaml, None for a bare storage file
        info = (metadata or {}).get('rosbag2_bagfile_information', {})
        self.version: int | None = info.get('version')
        self.ros_distro: str | None = info.get('ros_distro') or _storage_distro(files) or None
        self.store_name = _pick_store(self.ros_distro, self.version)
        self.typestore = get_typestore(self.store_name)
        self.warnings: list[str] = []
        self.undecodable = 0  # images() that could not be decoded in the last images() pass
        # Messages are read from the storage files directly: rosbags' directory reader pairs
        # metadata.yaml topics with storage topics by QoS too, and rosbag2 itself often writes
        # different QoS text into the two (the shared talker bags do), which silently yields no
        # messages at all.
        inner = reader.storage
        self._storages = list(getattr(inner, 'storages', None) or [inner])
        self._message_compressed = (reader.compression_mode or '') == 'message'
        meta_conns = {c.topic: c for c in reader.connections} if metadata is not None else {}
        self._meta_conns = meta_conns
        self._conns: dict[str, list] = {}
        for st in self._storages:
            for conn in st.connections:
                self._conns.setdefault(conn.topic, []).append((st, conn))
        for (
            name,
            conn,
        ) in meta_conns.items():  # topics listed in metadata but without a storage entry
            self._conns.setdefault(name, [])
        self._register_embedded_types()
        self._check_consistency()

    # -- metadata
    # -----------------------------------------------------------------------------------------------
    @property
    def message_count(self) -> int:
        """
        Messages in the storage files.

        (the truth; metadata.yaml may be stale after an interruption).
        """
        return sum(st.metadata.message_count for st in self._storages)

    @property
    def start_ns(self) -> int:
        starts = [st.metadata.start_time for st in self._storages if st.metadata.message_count]
        return min(starts) if starts else 0

    @property
    def end_ns(self) -> int:
        """Timestamp of the last message (inclusive; rosbags' own ``end_time`` is one past it)."""
        ends = [st.metadata.end_time - 1 for st in self._storages if st.metadata.message_count]
        return max(ends) if ends else 0

    @property
    def duration_ns(self) -> int:
        return self.end_ns - self.start_ns if self.message_count else 0

    @property
    def topics(self) -> dict[str, TopicInfo]:
        out = {}
        for name, pairs in sorted(self._conns.items()):
            conns = [c for _, c in pairs]
            meta = self._meta_conns.get(name)
            first = conns[0] if conns else meta
            qos = tuple(q for c in conns for q in c.ext.offered_qos_profiles)
            if not qos and meta is not None:
                qos = tuple(meta.ext.offered_qos_profiles)
            out[name] = TopicInfo(
                name=name,
                msgtype=first.msgtype,
                count=sum(c.msgcount for c in conns),
                type_hash=next((h for st, c in pairs if (h := _conn_hash(st, c))), '')
                or (meta.digest if meta else '')
                or '',
                qos=qos,
            )
        return out

    def summary(self) -> dict:
        """Return a JSON-friendly description (what ``ros2 bag info`` prints)."""
        return {
            'path': str(self.path),
            'storage': self.storage,
            'metadata_version': self.version,
            'ros_distro': self.ros_distro,
            'typestore': self.store_name.name,
            'files': [p.name for p in self.files],
            'message_count': self.message_count,
            'start_ns': self.start_ns,
            'end_ns': self.end_ns,
            'duration_s': self.duration_ns * 1e-9,
            'topics': {
                t.name: {'type': t.msgtype, 'count': t.count, 'type_hash': t.type_hash}
                for t in self.topics.values()
            },
            'warnings': list(self.warnings),
        }

    # -- messages
    # -----------------------------------------------------------------------------------------------
    def _connections(self, topics: Iterable[str] | None):
        if topics is None:
            return [p for pairs in self._conns.values() for p in pairs]
        wanted = [norm_topic(t) for t in ([topics] if isinstance(topics, str) else topics)]
        missing = [t for t in wanted if t not in self._conns]
        if missing:
            have = ', '.join(f'{n} [{t.msgtype}]' for n, t in self.topics.items()) or 'none'
            raise BagError(
                f'{self.path}: topic(s) {", ".join(missing)} not in the bag; topics there: {have}'
            )
        return [p for t in dict.fromkeys(wanted) for p in self._conns[t]]

    def resolve_topics(self, topics: Iterable[str] | None = None) -> list[str]:
        """
        Bag topic names for ``topics`` (names with or without the leading '/'; all when None).

        Raises BagError naming the topics the bag has when one is missing.
        """
        if topics is None:
            return sorted(self._conns)
        self._connections(topics)
        wanted = [topics] if isinstance(topics, str) else list(topics)
        return list(dict.fromkeys(norm_topic(t) for t in wanted))

    def _raw_stream(self, pairs, start_ns, stop_ns):
        import heapq

        by_storage: dict[int, tuple] = {}
        for st, conn in pairs:
            by_storage.setdefault(id(st), (st, []))[1].append(conn)
        streams = []
        for st, conns in by_storage.values():
            streams.append(
                ((t, i, c, d) for i, (c, t, d) in enumerate(st.messages(conns, start_ns, stop_ns)))
            )
        # Split bags hold one time range per file; merging keeps the order right even when they
        # overlap.
        for t, _, conn, data in heapq.merge(*streams, key=lambda e: (e[0], e[1])):
            if self._message_compressed:
                data = _zstd().decompress(data)
            yield conn, t, data

    def messages(
        self,
        topics: Iterable[str] | None = None,
        *,
        start_ns: int | None = None,
        stop_ns: int | None = None,
        decode: bool = False,
    ) -> Iterator[BagMessage]:
        """
        Messages of ``topics`` (all when None) in log-time order, ``start_ns <= t < stop_ns``.

        With ``decode=True`` each carries its deserialised message; a message that does not
        deserialise raises BagError naming the topic and time (use ``images()`` for per-message
        error reporting).
        """
        pairs = self._connections(topics)
        if not pairs:
            return
        it = self._raw_stream(pairs, start_ns, stop_ns)
        while True:
            try:
                conn, t, data = next(it)
            except StopIteration:
                return
            except BagError:
                raise
            # rosbags, apsw and decompressors raise many kinds
            except Exception as err:  # noqa: BLE001
                raise BagError(
                    f'{self._files_text()}: reading messages failed ({type(err).__name__}: '
                    f'{err}); '
                    'the file is truncated or corrupt'
                ) from err
            msg = None
            if decode:
                msg = self.deserialize(data, conn.msgtype, where=f'{conn.topic} at t={t}')
            yield BagMessage(conn.topic, conn.msgtype, t, bytes(data), msg)

    def deserialize(self, data: bytes, msgtype: str, where: str = ''):
        try:
            return self.typestore.deserialize_cdr(data, msgtype)
        except KeyError:
            raise BagError(
                f'{self.path}: no definition for message type {msgtype} ({where}) in the bag or '
                'in '
                f'the {self.store_name.name} typestore'
            ) from None
        except Exception as err:  # noqa: BLE001
            raise BagError(f'{self.path}: cannot deserialise {msgtype} ({where}): {err}') from err

    def images(
        self,
        topics: Iterable[str] | None = None,
        *,
        start_ns: int | None = None,
        stop_ns: int | None = None,
    ) -> Iterator[ImageFrame]:
        """
        Yield the decoded frames of Image / CompressedImage topics.

        (all image topics when None), in time order.

        An undecodable message yields a frame with ``image=None`` and ``error`` set, and is counted
        in ``self.undecodable``; reading goes on.
        """
        if topics is None:
            topics = [
                n for n, t in self.topics.items() if t.msgtype in (IMAGE_TYPE, COMPRESSED_TYPE)
            ]
            if not topics:
                return
        self.undecodable = 0
        for m in self.messages(topics, start_ns=start_ns, stop_ns=stop_ns):
            try:
                msg = self.typestore.deserialize_cdr(m.data, m.msgtype)
            except Exception as err:  # noqa: BLE001
                self.undecodable += 1
                yield ImageFrame(
                    m.topic, m.log_time_ns, None, '', None, '', f'cannot deserialise: {err}'
                )
                continue
            stamp = stamp_to_ns(msg.header.stamp)
            enc = msg.encoding if m.msgtype == IMAGE_TYPE else getattr(msg, 'format', '')
            try:
                if m.msgtype == IMAGE_TYPE:
                    img = image_to_array(msg)
                elif m.msgtype == COMPRESSED_TYPE:
                    img = compressed_to_array(msg)
                else:
                    raise ImageDecodeError(f'{m.msgtype} is not an image type')
            except ImageDecodeError as err:
                self.undecodable += 1
                yield ImageFrame(
                    m.topic, m.log_time_ns, stamp, msg.header.frame_id, None, enc, str(err)
                )
                continue
            yield ImageFrame(m.topic, m.log_time_ns, stamp, msg.header.frame_id, img, enc, None)

    # -- internals
    # ----------------------------------------------------------------------------------------------
    def _files_text(self) -> str:
        return ', '.join(str(p) for p in self.files) or str(self.path)

    def _register_embedded_types(self):
        # Only types the distro store lacks come from the bag: some writers (old rosbag2 sqlite3
        # conversions, e.g. the shared talker.db3) embed truncated definitions, and the store's are
        # known to be right.
        for pairs in self._conns.values():
            if not pairs:
                continue
            conn = pairs[0][1]
            if conn.msgtype in self.typestore.types:
                continue
            try:
                types = _types_from_definition(conn.msgtype, conn.msgdef)
                new = {k: v for k, v in types.items() if k not in self.typestore.types}
                if new:
                    self.typestore.register(new)
            except Exception as err:  # noqa: BLE001
                self.warnings.append(
                    f'{conn.topic}: embedded definition of {conn.msgtype} unusable: {err}'
                )
            if conn.msgtype not in self.typestore.types:
                self.warnings.append(
                    f'{conn.topic}: no definition for {conn.msgtype}; its messages stay raw'
                )

    def _check_consistency(self):
        for f in self.files:
            for suffix in ('-journal', '-wal'):
                side = f.with_name(f.name + suffix)
                if side.exists() and side.stat().st_size > 0:
                    self.warnings.append(
                        f'{side.name} exists: the writer of {f.name} did not finish; '
                        f'{repair_hint(self.path)}'
                    )
        if self.metadata is not None:
            listed = int(self.metadata['rosbag2_bagfile_information'].get('message_count', 0) or 0)
            if listed != self.message_count:
                self.warnings.append(
                    f'metadata.yaml counts {listed} messages, the storage holds '
                    f'{self.message_count}: the writer was interrupted; to rebuild it, '
                    f'{repair_hint(self.path)}'
                )

    def close(self):
        if self._reader is not None:
            self._reader.close()
            self._reader = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _conn_hash(storage, conn) -> str:
    """
    Return the RIHS01 hash a storage records for a connection.

    sqlite3 has it in the topics table (rosbags reads it); Jazzy's MCAP has it in the channel
    metadata as ``topic_type_hash``, which rosbags does not read.
    """
    if conn.digest:
        return conn.digest
    channels = getattr(storage, 'channels', None)
    channel = channels.get(conn.id) if isinstance(channels, dict) else None
    if channel is None or not isinstance(getattr(channel, 'metadata', None), bytes):
        return ''
    return read_channel_metadata(channel.metadata).get('topic_type_hash', '')


def _storage_distro(files: Sequence[Path]) -> str | None:
    for f in files:
        if f.suffix == '.db3':
            try:
                con = sqlite3.connect(f'file:{f}?immutable=1', uri=True)
                try:
                    row = con.execute('SELECT ros_distro FROM schema').fetchone()
                finally:
                    con.close()
                if row and row[0]:
                    return str(row[0])
            except sqlite3.Error:
                return None
    return None


def open_reader(path: str | os.PathLike) -> BagReader:
    """
    Open a rosbag2 directory or a bare ``.db3`` / ``.mcap`` file for reading.

    A directory without ``metadata.yaml`` (a writer killed before it wrote one) is read through its
    single storage file. Raises BagError (FileNotFoundError for a missing path) with the file and
    the reason.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f'bag {path} does not exist')
    metadata = None
    if path.is_dir():
        if (path / 'metadata.yaml').exists():
            metadata = load_metadata(path)
            info = metadata['rosbag2_bagfile_information']
            storage = str(info.get('storage_identifier', ''))
            if storage not in STORAGES:
                raise BagError(
                    f'{path / "metadata.yaml"}: unknown storage format {storage!r} '
                    f'(supported: {", ".join(STORAGES)})'
                )
            files = [path / Path(p).name for p in info.get('relative_file_paths', [])]
            if missing := [p for p in files if not p.exists()]:
                raise BagError(
                    f'{path}: storage file(s) listed in metadata.yaml are missing: '
                    f'{", ".join(p.name for p in missing)}'
                )
            target = path
        else:
            files = bag_files(path)
            if len(files) != 1:
                raise BagError(
                    f'{path}: no metadata.yaml and {len(files)} storage files (.db3/.mcap) — not '
                    'a rosbag2 directory' + (f'; to rebuild the metadata, {repair_hint(path)}'
                                             if len({f.suffix for f in files}) == 1 else '')
                )
            target = files[0]
            storage = STORAGE_SUFFIX[target.suffix]
    else:
        storage = STORAGE_SUFFIX.get(path.suffix)
        if storage is None:
            raise BagError(
                f'{path}: unknown storage format {path.suffix!r} (expected a rosbag2 directory, '
                '.db3 or .mcap)'
            )
        files = [path]
        target = path
    if storage == 'mcap':
        for f in files:
            check_mcap_complete(f, path)
    try:
        reader = _Reader(target)
        reader.open()
    except FileNotFoundError:
        raise
    except Exception as err:  # noqa: BLE001
        raise BagError(
            f'{", ".join(map(str, files))}: cannot open {storage} storage '
            f'({type(err).__name__}: {err}); {why_unopenable(storage, files, path)}'
        ) from err
    try:
        bag = BagReader(path, reader, storage, metadata, files)
    except BaseException:
        reader.close()
        raise
    if metadata is None and path.is_dir():
        bag.warnings.append(
            f'{path} has no metadata.yaml; read {target.name} directly (to rebuild it, '
            f'{repair_hint(path)})'
        )
    return bag


def check_mcap_complete(f: Path, bag: Path | None = None):
    """
    Raise BagError unless ``f`` is a whole MCAP file (magic at both ends).

    A killed writer leaves no footer. The repair advice is for ``bag`` (the bag ``f`` is part of,
    as the user named it), since repair mends a whole bag, every split file of it included.
    """
    try:
        size = f.stat().st_size
        with f.open('rb') as fh:
            head = fh.read(8)
            fh.seek(max(0, size - 8))
            tail = fh.read(8)
    except OSError as err:
        raise BagError(f'{f}: cannot read ({err})') from err
    if head != _MCAP_MAGIC:
        raise BagError(f'{f}: not an MCAP file (bad magic)')
    if tail != _MCAP_MAGIC or size < 8 + 37:
        raise BagError(
            f'{f}: MCAP footer missing — the file is truncated (its writer was interrupted); '
            f'every complete message before the cut can be kept — {repair_hint(bag or f)}'
        )
