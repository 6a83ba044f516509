"""rosbag2 reading and writing with the pure-Python ``rosbags`` library (no rclpy, no ROS install).

Reading (``open_reader``): rosbag2 directories (``metadata.yaml`` + storage files) and bare ``.db3`` / ``.mcap``
files, as written by ``ros2 bag record`` on Humble, Jazzy and later (metadata versions 4-9, sqlite3 schemas 1-4,
MCAP with ``ros2msg``/``ros2idl`` schemas). Messages are deserialised with the typestore of the distro that wrote
the bag (see ``_pick_store``); types the store lacks are taken from the definitions embedded in the bag.

Writing (``BagWriter``): new rosbag2 bags with the Jazzy message definitions and RIHS01 type-description hashes,
metadata version 8 (the version Jazzy's rosbag2 writes and reads). Interruption safety is described at
``BagWriter``; ``repair(path)`` makes a bag whose writer was killed readable again.

Image decoding (``image_to_array``, ``compressed_to_array``) turns ``sensor_msgs/Image`` and
``sensor_msgs/CompressedImage`` into numpy arrays: ``(H, W)`` uint8/uint16 for mono, ``(H, W, 3)`` uint8 RGB
for colour. Raw images go through ``silpose_ros.core.images.decode_image``, the decoder the live nodes use.
"""
from __future__ import annotations

import os
import shutil
import sqlite3
import threading
import time
from dataclasses import dataclass, field
from io import StringIO
from pathlib import Path
from typing import Iterable, Iterator, NamedTuple, Sequence

import numpy as np

try:  # rosbags is a hard dependency of the package; keep the import error readable.
    from rosbags.interfaces import (
        MessageDefinitionFormat,
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )
    from rosbags.rosbag2 import Reader as _Reader
    from rosbags.rosbag2 import Writer as _Writer
    from rosbags.rosbag2.enums import StoragePlugin
    from rosbags.rosbag2.metadata import dump_qos_v8, parse_qos
    from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
except ImportError as err:  # pragma: no cover
    raise ImportError(f"silpose_ros.bag.io needs the 'rosbags' package (pip install rosbags): {err}") from err

from ruamel.yaml import YAML

CAMERA_NAMES = ("cam_front_left", "cam_front_right", "cam_back_right", "cam_back_left")
DEFAULT_CAMERA_TOPICS = tuple(f"{c}/image_raw" for c in CAMERA_NAMES)
IMAGE_TYPE = "sensor_msgs/msg/Image"
COMPRESSED_TYPE = "sensor_msgs/msg/CompressedImage"
METADATA_VERSION = 8  # Jazzy writes 8; 9 changes the QoS encoding, which Jazzy's rosbag2 cannot parse.
STORAGES = ("sqlite3", "mcap")
_STORAGE_SUFFIX = {".db3": "sqlite3", ".mcap": "mcap"}
_MCAP_MAGIC = b"\x89MCAP0\r\n"


class BagError(RuntimeError):
    """A bag could not be opened, read or written; the message names the file and what failed."""


class ImageDecodeError(ValueError):
    """One image message could not be turned into an array."""


# ----------------------------------------------------------------------------------------------------------------
# Typestores


_DISTRO_STORES = {
    "foxy": Stores.ROS2_FOXY,
    "galactic": Stores.ROS2_GALACTIC,
    "humble": Stores.ROS2_HUMBLE,
    "iron": Stores.ROS2_IRON,
    "jazzy": Stores.ROS2_JAZZY,
    "kilted": Stores.ROS2_KILTED,
    "rolling": Stores.LATEST,
}


def jazzy_typestore():
    """A fresh typestore with the ROS 2 Jazzy message definitions (the ones this package writes)."""
    return get_typestore(Stores.ROS2_JAZZY)


def _pick_store(ros_distro: str | None, metadata_version: int | None) -> Stores:
    # Bags say which distro wrote them only since metadata v8 (Jazzy). Older ones are dated by their version:
    # Foxy/Galactic/Humble write <= 5, Iron 6-7. The CDR layout of the common message packages is the same
    # across these distros, so a wrong guess only matters for the few types that changed.
    # 'rolling' names no fixed set of definitions, so the metadata version dates such a bag better.
    distro = (ros_distro or "").lower()
    if distro in _DISTRO_STORES and distro != "rolling":
        return _DISTRO_STORES[distro]
    if metadata_version is not None and metadata_version <= 5:
        return Stores.ROS2_HUMBLE
    if metadata_version is not None and metadata_version <= 7:
        return Stores.ROS2_IRON
    return Stores.LATEST if distro == "rolling" else Stores.ROS2_JAZZY


def _types_from_definition(msgtype: str, msgdef) -> dict:
    if msgdef.format == MessageDefinitionFormat.MSG and msgdef.data.strip():
        return get_types_from_msg(msgdef.data, msgtype)
    if msgdef.format == MessageDefinitionFormat.IDL and msgdef.data.strip():
        sep = "=" * 80 + "\n"
        types = {}
        parts = msgdef.data.split(sep)[1:] if msgdef.data.startswith(sep + "IDL: ") else [None, msgdef.data]
        for part in parts:
            if part is None:
                continue
            idl = part.split("\n", 1)[1] if part.startswith("IDL: ") else part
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
    type_hash: str = ""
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


def _norm_topic(name: str) -> str:
    return name if name.startswith("/") else "/" + name


def _bag_files(path: Path) -> list[Path]:
    return sorted(p for p in path.iterdir() if p.suffix in _STORAGE_SUFFIX and p.is_file())


class BagReader:
    """An open rosbag2 recording. Use ``open_reader(path)``; close with ``close()`` or a ``with`` block."""

    def __init__(self, path: Path, reader, storage: str, metadata: dict | None, files: list[Path]):
        self.path = path
        self._reader = reader
        self.storage = storage
        self.files = files
        self.metadata = metadata  # the parsed metadata.yaml, None for a bare storage file
        info = (metadata or {}).get("rosbag2_bagfile_information", {})
        self.version: int | None = info.get("version")
        self.ros_distro: str | None = info.get("ros_distro") or _storage_distro(files) or None
        self.store_name = _pick_store(self.ros_distro, self.version)
        self.typestore = get_typestore(self.store_name)
        self.warnings: list[str] = []
        self.undecodable = 0  # images() that could not be decoded in the last images() pass
        # Messages are read from the storage files directly: rosbags' directory reader pairs metadata.yaml topics
        # with storage topics by QoS too, and rosbag2 itself often writes different QoS text into the two
        # (the shared talker bags do), which silently yields no messages at all.
        inner = reader.storage
        self._storages = list(getattr(inner, "storages", None) or [inner])
        self._message_compressed = (reader.compression_mode or "") == "message"
        meta_conns = {c.topic: c for c in reader.connections} if metadata is not None else {}
        self._meta_conns = meta_conns
        self._conns: dict[str, list] = {}
        for st in self._storages:
            for conn in st.connections:
                self._conns.setdefault(conn.topic, []).append((st, conn))
        for name, conn in meta_conns.items():  # topics listed in metadata but without a storage entry
            self._conns.setdefault(name, [])
        self._register_embedded_types()
        self._check_consistency()

    # -- metadata -----------------------------------------------------------------------------------------------
    @property
    def message_count(self) -> int:
        """Messages in the storage files (the truth; metadata.yaml may be stale after an interruption)."""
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
                type_hash=next((c.digest for c in conns if c.digest), "") or (meta.digest if meta else "") or "",
                qos=qos,
            )
        return out

    def summary(self) -> dict:
        """A JSON-friendly description (what ``ros2 bag info`` prints)."""
        return {
            "path": str(self.path),
            "storage": self.storage,
            "metadata_version": self.version,
            "ros_distro": self.ros_distro,
            "typestore": self.store_name.name,
            "files": [p.name for p in self.files],
            "message_count": self.message_count,
            "start_ns": self.start_ns,
            "end_ns": self.end_ns,
            "duration_s": self.duration_ns * 1e-9,
            "topics": {t.name: {"type": t.msgtype, "count": t.count, "type_hash": t.type_hash}
                       for t in self.topics.values()},
            "warnings": list(self.warnings),
        }

    # -- messages -----------------------------------------------------------------------------------------------
    def _connections(self, topics: Iterable[str] | None):
        if topics is None:
            return [p for pairs in self._conns.values() for p in pairs]
        wanted = [_norm_topic(t) for t in ([topics] if isinstance(topics, str) else topics)]
        missing = [t for t in wanted if t not in self._conns]
        if missing:
            have = ", ".join(f"{n} [{t.msgtype}]" for n, t in self.topics.items()) or "none"
            raise BagError(f"{self.path}: topic(s) {', '.join(missing)} not in the bag; topics there: {have}")
        return [p for t in dict.fromkeys(wanted) for p in self._conns[t]]

    def resolve_topics(self, topics: Iterable[str] | None = None) -> list[str]:
        """Bag topic names for ``topics`` (names with or without the leading '/'; all when None). Raises
        BagError naming the topics the bag has when one is missing."""
        if topics is None:
            return sorted(self._conns)
        self._connections(topics)
        wanted = [topics] if isinstance(topics, str) else list(topics)
        return list(dict.fromkeys(_norm_topic(t) for t in wanted))

    def _raw_stream(self, pairs, start_ns, stop_ns):
        import heapq

        by_storage: dict[int, tuple] = {}
        for st, conn in pairs:
            by_storage.setdefault(id(st), (st, []))[1].append(conn)
        streams = []
        for st, conns in by_storage.values():
            streams.append(((t, i, c, d) for i, (c, t, d) in enumerate(st.messages(conns, start_ns, stop_ns))))
        # Split bags hold one time range per file; merging keeps the order right even when they overlap.
        for t, _, conn, data in heapq.merge(*streams, key=lambda e: (e[0], e[1])):
            if self._message_compressed:
                data = _zstd().decompress(data)
            yield conn, t, data

    def messages(self, topics: Iterable[str] | None = None, *, start_ns: int | None = None,
                 stop_ns: int | None = None, decode: bool = False) -> Iterator[BagMessage]:
        """Messages of ``topics`` (all when None) in log-time order, ``start_ns <= t < stop_ns``.

        With ``decode=True`` each carries its deserialised message; a message that does not deserialise raises
        BagError naming the topic and time (use ``images()`` for per-message error reporting).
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
            except Exception as err:  # noqa: BLE001 - rosbags, apsw and decompressors raise many kinds
                raise BagError(f"{self._files_text()}: reading messages failed ({type(err).__name__}: {err}); "
                               "the file is truncated or corrupt") from err
            msg = None
            if decode:
                msg = self.deserialize(data, conn.msgtype, where=f"{conn.topic} at t={t}")
            yield BagMessage(conn.topic, conn.msgtype, t, bytes(data), msg)

    def deserialize(self, data: bytes, msgtype: str, where: str = ""):
        try:
            return self.typestore.deserialize_cdr(data, msgtype)
        except KeyError:
            raise BagError(f"{self.path}: no definition for message type {msgtype} ({where}) in the bag or in "
                           f"the {self.store_name.name} typestore") from None
        except Exception as err:  # noqa: BLE001
            raise BagError(f"{self.path}: cannot deserialise {msgtype} ({where}): {err}") from err

    def images(self, topics: Iterable[str] | None = None, *, start_ns: int | None = None,
               stop_ns: int | None = None) -> Iterator[ImageFrame]:
        """Decoded frames of Image / CompressedImage topics (all image topics when None), in time order.

        An undecodable message yields a frame with ``image=None`` and ``error`` set, and is counted in
        ``self.undecodable``; reading goes on.
        """
        if topics is None:
            topics = [n for n, t in self.topics.items() if t.msgtype in (IMAGE_TYPE, COMPRESSED_TYPE)]
            if not topics:
                return
        self.undecodable = 0
        for m in self.messages(topics, start_ns=start_ns, stop_ns=stop_ns):
            try:
                msg = self.typestore.deserialize_cdr(m.data, m.msgtype)
            except Exception as err:  # noqa: BLE001
                self.undecodable += 1
                yield ImageFrame(m.topic, m.log_time_ns, None, "", None, "", f"cannot deserialise: {err}")
                continue
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            enc = msg.encoding if m.msgtype == IMAGE_TYPE else getattr(msg, "format", "")
            try:
                if m.msgtype == IMAGE_TYPE:
                    img = image_to_array(msg)
                elif m.msgtype == COMPRESSED_TYPE:
                    img = compressed_to_array(msg)
                else:
                    raise ImageDecodeError(f"{m.msgtype} is not an image type")
            except ImageDecodeError as err:
                self.undecodable += 1
                yield ImageFrame(m.topic, m.log_time_ns, stamp, msg.header.frame_id, None, enc, str(err))
                continue
            yield ImageFrame(m.topic, m.log_time_ns, stamp, msg.header.frame_id, img, enc, None)

    # -- internals ----------------------------------------------------------------------------------------------
    def _files_text(self) -> str:
        return ", ".join(str(p) for p in self.files) or str(self.path)

    def _register_embedded_types(self):
        # Only types the distro store lacks come from the bag: some writers (old rosbag2 sqlite3 conversions,
        # e.g. the shared talker.db3) embed truncated definitions, and the store's are known to be right.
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
                self.warnings.append(f"{conn.topic}: embedded definition of {conn.msgtype} unusable: {err}")
            if conn.msgtype not in self.typestore.types:
                self.warnings.append(f"{conn.topic}: no definition for {conn.msgtype}; its messages stay raw")

    def _check_consistency(self):
        for f in self.files:
            for suffix in ("-journal", "-wal"):
                side = f.with_name(f.name + suffix)
                if side.exists() and side.stat().st_size > 0:
                    self.warnings.append(f"{side.name} exists: the writer of {f.name} did not finish; "
                                         "run silpose_ros.bag.io.repair() on a copy you may modify")
        if self.metadata is not None:
            listed = int(self.metadata["rosbag2_bagfile_information"].get("message_count", 0) or 0)
            if listed != self.message_count:
                self.warnings.append(f"metadata.yaml counts {listed} messages, the storage holds "
                                     f"{self.message_count}: the writer was interrupted; repair() rebuilds it")

    def close(self):
        if self._reader is not None:
            self._reader.close()
            self._reader = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _storage_distro(files: Sequence[Path]) -> str | None:
    for f in files:
        if f.suffix == ".db3":
            try:
                con = sqlite3.connect(f"file:{f}?immutable=1", uri=True)
                try:
                    row = con.execute("SELECT ros_distro FROM schema").fetchone()
                finally:
                    con.close()
                if row and row[0]:
                    return str(row[0])
            except sqlite3.Error:
                return None
    return None


def _load_metadata(path: Path) -> dict:
    meta = path / "metadata.yaml"
    try:
        data = YAML(typ="safe").load(meta.read_text())
    except Exception as err:  # noqa: BLE001
        raise BagError(f"{meta}: cannot parse metadata ({err})") from err
    if not isinstance(data, dict) or "rosbag2_bagfile_information" not in data:
        raise BagError(f"{meta}: not rosbag2 metadata (no 'rosbag2_bagfile_information')")
    return data


def open_reader(path: str | os.PathLike) -> BagReader:
    """Open a rosbag2 directory or a bare ``.db3`` / ``.mcap`` file for reading.

    A directory without ``metadata.yaml`` (a writer killed before it wrote one) is read through its single
    storage file. Raises BagError (FileNotFoundError for a missing path) with the file and the reason.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"bag {path} does not exist")
    metadata = None
    if path.is_dir():
        if (path / "metadata.yaml").exists():
            metadata = _load_metadata(path)
            info = metadata["rosbag2_bagfile_information"]
            storage = str(info.get("storage_identifier", ""))
            if storage not in STORAGES:
                raise BagError(f"{path / 'metadata.yaml'}: unknown storage format {storage!r} "
                               f"(supported: {', '.join(STORAGES)})")
            files = [path / Path(p).name for p in info.get("relative_file_paths", [])]
            if missing := [p for p in files if not p.exists()]:
                raise BagError(f"{path}: storage file(s) listed in metadata.yaml are missing: "
                               f"{', '.join(p.name for p in missing)}")
            target = path
        else:
            files = _bag_files(path)
            if len(files) != 1:
                raise BagError(f"{path}: no metadata.yaml and {len(files)} storage files (.db3/.mcap) — not a "
                               "rosbag2 directory" + ("; repair() rebuilds the metadata" if files else ""))
            target = files[0]
            storage = _STORAGE_SUFFIX[target.suffix]
    else:
        storage = _STORAGE_SUFFIX.get(path.suffix)
        if storage is None:
            raise BagError(f"{path}: unknown storage format {path.suffix!r} (expected a rosbag2 directory, "
                           ".db3 or .mcap)")
        files = [path]
        target = path
    if storage == "mcap":
        for f in files:
            _check_mcap_complete(f)
    try:
        reader = _Reader(target)
        reader.open()
    except FileNotFoundError:
        raise
    except Exception as err:  # noqa: BLE001
        raise BagError(f"{', '.join(map(str, files))}: cannot open {storage} storage "
                       f"({type(err).__name__}: {err}); the file is truncated, corrupt or not a rosbag2") from err
    try:
        bag = BagReader(path, reader, storage, metadata, files)
    except BaseException:
        reader.close()
        raise
    if metadata is None and path.is_dir():
        bag.warnings.append(f"{path} has no metadata.yaml; read {target.name} directly (repair() rebuilds it)")
    return bag


def _check_mcap_complete(f: Path):
    try:
        size = f.stat().st_size
        with f.open("rb") as fh:
            head = fh.read(8)
            fh.seek(max(0, size - 8))
            tail = fh.read(8)
    except OSError as err:
        raise BagError(f"{f}: cannot read ({err})") from err
    if head != _MCAP_MAGIC:
        raise BagError(f"{f}: not an MCAP file (bad magic)")
    if tail != _MCAP_MAGIC or size < 8 + 37:
        raise BagError(f"{f}: MCAP footer missing — the file is truncated (its writer was interrupted); "
                       "silpose_ros.bag.io.repair(bag_dir) rewrites it with every complete message")


# ----------------------------------------------------------------------------------------------------------------
# Image decoding


def _as_bytes(data) -> np.ndarray:
    if isinstance(data, np.ndarray):
        return data.view(np.uint8).reshape(-1)
    return np.frombuffer(memoryview(data).cast("B"), dtype=np.uint8)


def image_to_array(msg) -> np.ndarray:
    """``sensor_msgs/Image`` -> ``(H, W)`` mono (uint8; uint16 for mono16) or ``(H, W, 3)`` uint8 RGB.

    The decoding is ``silpose_ros.core.images.decode_image`` (the live nodes use the same function): mono8, mono16,
    rgb8, bgr8, rgba8, bgra8 (alpha dropped), yuv422/uyvy, yuv422_yuy2/yuyv; ``step`` and ``is_bigendian``
    honoured. Works for rosbags and rclpy message objects. Raises ImageDecodeError.
    """
    from silpose_ros.core import images

    try:
        return images.decode_image(msg.height, msg.width, str(msg.encoding), msg.step, _as_bytes(msg.data),
                                   msg.is_bigendian)
    except ValueError as err:  # UnsupportedEncoding, MalformedImage, and numpy's reshape complaints
        raise ImageDecodeError(str(err)) from err


def compressed_to_array(msg) -> np.ndarray:
    """``sensor_msgs/CompressedImage`` (jpeg/png, as image_transport's compressed plugin writes it) -> array.

    ``format`` is ``"<orig encoding>; <jpeg|png> compressed <codec encoding>"`` (e.g. ``"rgb8; jpeg compressed
    bgr8"``) or, from older drivers, just ``"jpeg"``/``"png"``. Colour comes back RGB; mono when the original
    encoding was mono or the payload has one channel. ``compressedDepth`` (16-bit PNG after a 12-byte header)
    gives uint16. Raises ImageDecodeError.
    """
    import cv2

    fmt = str(msg.format).strip()
    low = fmt.lower()
    buf = _as_bytes(msg.data)
    if "compresseddepth" in low:
        if buf.size <= 12:
            raise ImageDecodeError(f"compressedDepth payload too short ({buf.size} bytes)")
        buf = buf[12:]
    if buf.size == 0:
        raise ImageDecodeError("empty compressed payload")
    img = cv2.imdecode(np.ascontiguousarray(buf), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ImageDecodeError(f"cannot decode {buf.size}-byte payload with format {fmt!r}")
    orig = low.split(";", 1)[0].strip() if ";" in low else ""
    if img.ndim == 3 and img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    if img.ndim == 3:
        if orig.startswith("mono") or orig in ("8uc1", "16uc1"):
            return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        # image_transport stores the payload in the codec encoding named after 'compressed' (bgr8 or rgb8).
        codec_enc = low.rsplit("compressed", 1)[1].strip() if "compressed" in low else "bgr8"
        return np.ascontiguousarray(img if codec_enc.startswith("rgb") else img[:, :, ::-1])
    return img


# ----------------------------------------------------------------------------------------------------------------
# Message builders (rosbags typestore classes; serialise with BagWriter.write)


_T = jazzy_typestore()


def _cls(name: str):
    return _T.types[name]


def time_msg(stamp_ns: int):
    stamp_ns = int(stamp_ns)
    return _cls("builtin_interfaces/msg/Time")(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)


def header(stamp_ns: int, frame_id: str = ""):
    return _cls("std_msgs/msg/Header")(stamp=time_msg(stamp_ns), frame_id=frame_id)


def stamp_to_ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def clock_msg(stamp_ns: int):
    return _cls("rosgraph_msgs/msg/Clock")(clock=time_msg(stamp_ns))


def float64_msg(value: float):
    return _cls("std_msgs/msg/Float64")(data=float(value))


def float32_msg(value: float):
    return _cls("std_msgs/msg/Float32")(data=float(value))


def joint_state_msg(names: Sequence[str], positions, stamp_ns: int, frame_id: str = "", velocities=None,
                    efforts=None):
    positions = np.asarray(positions, dtype=np.float64).reshape(-1)
    if len(names) != positions.size:
        raise ValueError(f"{len(names)} joint names but {positions.size} positions")
    empty = np.zeros(0, np.float64)
    return _cls("sensor_msgs/msg/JointState")(
        header=header(stamp_ns, frame_id), name=list(names), position=positions,
        velocity=empty if velocities is None else np.asarray(velocities, np.float64).reshape(-1),
        effort=empty if efforts is None else np.asarray(efforts, np.float64).reshape(-1))


def image_msg(array: np.ndarray, stamp_ns: int, frame_id: str = "", encoding: str | None = None):
    """numpy -> ``sensor_msgs/Image``: (H, W) uint8 -> mono8, (H, W) uint16 -> mono16, (H, W, 3) -> rgb8
    (or ``encoding='bgr8'`` when the array is BGR), (H, W, 4) -> rgba8. ``step = width * bytes_per_pixel``."""
    a = np.ascontiguousarray(array)
    if a.ndim == 2:
        enc = encoding or ("mono16" if a.dtype == np.uint16 else "mono8")
        ch = 1
    elif a.ndim == 3 and a.shape[2] in (3, 4):
        enc = encoding or ("rgb8" if a.shape[2] == 3 else "rgba8")
        ch = a.shape[2]
    else:
        raise ValueError(f"image array must be (H, W), (H, W, 3) or (H, W, 4), got {a.shape}")
    if enc == "mono16":
        a = a.astype("<u2")
    elif a.dtype != np.uint8:
        raise ValueError(f"{enc} needs uint8 data, got {a.dtype}")
    h, w = a.shape[:2]
    return _cls("sensor_msgs/msg/Image")(
        header=header(stamp_ns, frame_id), height=h, width=w, encoding=enc, is_bigendian=0,
        step=w * ch * a.dtype.itemsize, data=a.reshape(-1).view(np.uint8))


def compressed_image_msg(array: np.ndarray, stamp_ns: int, frame_id: str = "", codec: str = "jpeg",
                         quality: int = 95):
    """numpy (mono or RGB) -> ``sensor_msgs/CompressedImage`` with image_transport's format string."""
    import cv2

    a = np.ascontiguousarray(array)
    if codec not in ("jpeg", "png"):
        raise ValueError(f"codec must be 'jpeg' or 'png', got {codec!r}")
    if a.ndim == 2:
        orig, coded, src = "mono8", "mono8", a
    elif a.ndim == 3 and a.shape[2] == 3:
        orig, coded, src = "rgb8", "bgr8", a[:, :, ::-1]
    else:
        raise ValueError(f"compressed images must be (H, W) or (H, W, 3), got {a.shape}")
    params = [cv2.IMWRITE_JPEG_QUALITY, int(quality)] if codec == "jpeg" else [cv2.IMWRITE_PNG_COMPRESSION, 3]
    ok, enc = cv2.imencode(".jpg" if codec == "jpeg" else ".png", np.ascontiguousarray(src), params)
    if not ok:
        raise ValueError("cv2.imencode failed")
    return _cls("sensor_msgs/msg/CompressedImage")(
        header=header(stamp_ns, frame_id), format=f"{orig}; {codec} compressed {coded}",
        data=enc.reshape(-1).astype(np.uint8))


def _point(x, y, z):
    return _cls("geometry_msgs/msg/Point")(x=float(x), y=float(y), z=float(z))


def _color(rgba):
    r, g, b, a = (float(v) for v in rgba)
    return _cls("std_msgs/msg/ColorRGBA")(r=r, g=g, b=b, a=a)


MARKER_TYPES = {"arrow": 0, "cube": 1, "sphere": 2, "cylinder": 3, "line_strip": 4, "line_list": 5,
                "cube_list": 6, "sphere_list": 7, "points": 8, "text_view_facing": 9, "mesh_resource": 10,
                "triangle_list": 11}


def marker_msg(points, stamp_ns: int, frame_id: str, *, ns: str = "", marker_id: int = 0,
               kind: str = "sphere_list", scale=(0.05, 0.05, 0.05), color=(0.1, 0.8, 0.1, 1.0),
               colors=None, text: str = "", lifetime_s: float = 0.0, action: int = 0):
    """A ``visualization_msgs/Marker`` with identity pose; ``points`` (N, 3) in metres (list kinds)."""
    T = _T.types
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3) if points is not None else np.zeros((0, 3))
    pose = T["geometry_msgs/msg/Pose"](position=_point(0, 0, 0),
                                      orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
    life_ns = int(round(lifetime_s * 1e9))
    return T["visualization_msgs/msg/Marker"](
        header=header(stamp_ns, frame_id), ns=ns, id=int(marker_id), type=MARKER_TYPES[kind], action=int(action),
        pose=pose, scale=T["geometry_msgs/msg/Vector3"](x=float(scale[0]), y=float(scale[1]), z=float(scale[2])),
        color=_color(color),
        lifetime=T["builtin_interfaces/msg/Duration"](sec=life_ns // 1_000_000_000, nanosec=life_ns % 1_000_000_000),
        frame_locked=False, points=[_point(*p) for p in pts],
        colors=[_color(c) for c in colors] if colors is not None else [],
        texture_resource="", texture=T["sensor_msgs/msg/CompressedImage"](
            header=header(0), format="", data=np.zeros(0, np.uint8)),
        uv_coordinates=[], text=text, mesh_resource="",
        mesh_file=T["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, np.uint8)),
        mesh_use_embedded_materials=False)


def marker_array_msg(markers: Sequence):
    return _cls("visualization_msgs/msg/MarkerArray")(markers=list(markers))


DIAG_LEVELS = {"ok": 0, "warn": 1, "error": 2, "stale": 3}


def diagnostic_array_msg(stamp_ns: int, statuses: Sequence[dict]):
    """``diagnostic_msgs/DiagnosticArray``; each status a dict with name, level ('ok'|'warn'|'error'|'stale' or
    0-3), message, hardware_id and values (a mapping, stringified)."""
    T = _T.types
    out = []
    for s in statuses:
        level = s.get("level", 0)
        level = DIAG_LEVELS[level.lower()] if isinstance(level, str) else int(level)
        out.append(T["diagnostic_msgs/msg/DiagnosticStatus"](
            level=level, name=str(s.get("name", "")), message=str(s.get("message", "")),
            hardware_id=str(s.get("hardware_id", "")),
            values=[T["diagnostic_msgs/msg/KeyValue"](key=str(k), value=str(v))
                    for k, v in dict(s.get("values", {})).items()]))
    return T["diagnostic_msgs/msg/DiagnosticArray"](header=header(stamp_ns), status=out)


# ----------------------------------------------------------------------------------------------------------------
# QoS profiles for metadata (what ros2 bag play uses to configure its publishers)


_NO_TIME = QosTime(0, 0)


def make_qos(reliable: bool = True, transient_local: bool = False, depth: int = 10) -> Qos:
    return Qos(QosHistory.KEEP_LAST, int(depth),
               QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
               _NO_TIME, _NO_TIME, QosLiveliness.AUTOMATIC, _NO_TIME, False)


# ----------------------------------------------------------------------------------------------------------------
# Writing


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
    return "metadata.yaml" in names or any(Path(n).suffix in _STORAGE_SUFFIX for n in names)


def _metadata_lists(bag_dir: Path, name: str) -> bool:
    """Whether ``bag_dir/metadata.yaml`` lists the storage file ``name`` (unreadable metadata: assume it does)."""
    if not (bag_dir / "metadata.yaml").is_file():
        return False
    try:
        info = _load_metadata(bag_dir)["rosbag2_bagfile_information"]
        return any(Path(str(p)).name == name for p in info.get("relative_file_paths") or [])
    except Exception:  # noqa: BLE001 - cannot tell, so protect the folder too
        return True


def input_paths(inp: str | os.PathLike) -> list[Path]:
    """What writing a bag must not touch for the input ``inp`` (absolute paths): a bag directory (or a path
    without a suffix); a bare ``.db3``/``.mcap`` file, and its folder only where that folder is a bag whose
    metadata.yaml lists the file. Files beside a bare input are fair game."""
    ip = Path(inp).absolute()
    if ip.is_dir() or not ip.suffix:
        return [ip]
    return [ip, ip.parent] if _metadata_lists(ip.parent, ip.name) else [ip]


def overlaps_input(out: str | os.PathLike, inp: str | os.PathLike) -> bool:
    """Whether a bag written at ``out`` would overwrite or write into the input ``inp``: ``out`` is, lies inside
    or holds one of :func:`input_paths`."""
    op = Path(out).absolute()
    return any(_is_within(op, p) or _is_within(p, op) for p in input_paths(inp))


def prepare_output(path: str | os.PathLike, *, overwrite: bool = False, inputs: Sequence = ()) -> Path:
    """Check that ``path`` may be written as a new bag; with ``overwrite`` remove an existing *bag* there.

    Refuses: an existing output without ``overwrite``; an output that is, contains or lies inside an input
    (see :func:`input_paths`: beside a bare .db3/.mcap is allowed) or lies inside another bag; overwriting
    something that is not a bag (never deletes arbitrary folders).
    """
    out = Path(path).absolute()
    for inp in inputs:
        if overlaps_input(out, inp):
            raise BagError(f"refusing to write {out}: it would overwrite or write into the input "
                           f"{Path(inp).absolute()}")
    for parent in out.parents:
        if (parent / "metadata.yaml").exists():
            raise BagError(f"refusing to write {out}: it is inside the bag {parent}")
    if out.exists() or out.is_symlink():
        if not overwrite:
            raise BagError(f"{out} exists already; choose another output or pass overwrite=True "
                           "(--overwrite) to replace it")
        if out.is_dir() and not any(out.iterdir()):
            out.rmdir()
        elif _looks_like_bag(out):
            shutil.rmtree(out)
        else:
            raise BagError(f"{out} exists and is not a rosbag2 directory; not removing it even with overwrite")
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
    """Write a new rosbag2 (sqlite3 or MCAP) that ``ros2 bag info/play``, PlotJuggler and Foxglove read.

    Interruption safety: rosbags keeps everything in one sqlite transaction / in-memory MCAP chunk and writes
    metadata.yaml only on close, so a killed writer leaves nothing readable. This writer therefore flushes every
    ``flush_interval_s`` seconds (and on ``flush()``):

    * sqlite3 runs in WAL mode; a flush commits and checkpoints into the .db3, so the .db3 always holds a
      consistent database up to the last flush (uncommitted pages live only in the -wal file, which readers of
      a killed bag ignore). On close the journal mode goes back to DELETE, the format every reader expects.
    * MCAP: a flush closes the pending chunk and hands it to the OS, so the file holds complete chunks up to the
      last flush but no summary/footer. ``open_reader`` reports such a file; ``repair()`` rewrites it.
    * metadata.yaml is rewritten atomically (write + rename) after every flush with the counts flushed so far.

    A SIGKILL therefore loses at most the last ``flush_interval_s`` of data. A Python exception (Ctrl-C
    included) inside a ``with BagWriter(...)`` block still closes the bag properly.
    """

    def __init__(self, path: str | os.PathLike, storage: str = "sqlite3", *, overwrite: bool = False,
                 inputs: Sequence = (), flush_interval_s: float = 1.0, typestore=None, fsync: bool = False):
        if storage not in STORAGES:
            raise BagError(f"unknown storage format {storage!r} (supported: {', '.join(STORAGES)})")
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
        self._w = _Writer(self.path, version=METADATA_VERSION,
                          storage_plugin=StoragePlugin.SQLITE3 if storage == "sqlite3" else StoragePlugin.MCAP)
        try:
            self._w.open()
        except Exception as err:  # noqa: BLE001
            raise BagError(f"{self.path}: cannot create bag ({err})") from err
        self.file = self._w.storage.path
        if storage == "sqlite3":
            self._w.storage.conn.execute("PRAGMA journal_mode=WAL")
        self._write_metadata()

    # -- topics and messages ------------------------------------------------------------------------------------
    def add_topic(self, topic: str, msgtype: str, *, qos: Sequence[Qos] | None = None, msgdef: str | None = None,
                  type_hash: str | None = None) -> str:
        """Register ``topic`` (made absolute, as rosbag2 stores it). Definition and RIHS01 hash come from the
        typestore unless given (``msgdef``/``type_hash`` for types the store lacks, e.g. when recording)."""
        name = _norm_topic(topic)
        if name in self._topics:
            if self._topics[name].msgtype != msgtype:
                raise BagError(f"{self.path}: topic {name} already added with type {self._topics[name].msgtype}")
            return name
        qos = [make_qos()] if qos is None else list(qos)
        kwargs = {}
        if msgtype in self.typestore.types and (msgdef is None or type_hash is None):
            kwargs["typestore"] = self.typestore
        else:
            if msgdef is None or not type_hash:
                raise BagError(f"{self.path}: no definition for {msgtype} (topic {name}): not in the typestore "
                               "and no msgdef/type_hash given")
            kwargs.update(msgdef=msgdef, rihs01=type_hash)
        conn = self._w.add_connection(name, msgtype, offered_qos_profiles=qos, **kwargs)
        self._topics[name] = _Topic(conn, msgtype, 0, qos)
        return name

    def write(self, topic: str, log_time_ns: int, msg, msgtype: str | None = None):
        """Serialise a rosbags message object and write it; the topic is added on first use."""
        msgtype = msgtype or getattr(msg, "__msgtype__", None)
        if msgtype is None:
            raise BagError(f"{self.path}: cannot tell the message type of {type(msg).__name__}; pass msgtype=")
        name = self.add_topic(topic, msgtype)
        self.write_raw(name, log_time_ns, self.typestore.serialize_cdr(msg, msgtype))

    def write_raw(self, topic: str, log_time_ns: int, data: bytes | memoryview):
        """Write already serialised CDR bytes to a topic added with ``add_topic``."""
        name = _norm_topic(topic)
        t = self._topics.get(name)
        if t is None:
            raise BagError(f"{self.path}: topic {name} was not added (add_topic first)")
        if self._closed:
            raise BagError(f"{self.path}: writer is closed")
        ts = int(log_time_ns)
        self._w.write(t.conn, ts, data)
        t.count += 1
        self._min_t = min(self._min_t, ts)
        self._max_t = max(self._max_t, ts)
        self.maybe_flush()

    def maybe_flush(self):
        """Flush when ``flush_interval_s`` has passed since the last flush (a negative interval: never)."""
        if self.flush_interval_s >= 0 and time.monotonic() - self._last_flush >= self.flush_interval_s:
            self.flush()

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self._topics.values())

    # -- durability ---------------------------------------------------------------------------------------------
    def flush(self):
        """Make everything written so far survive a kill of this process (see the class docstring)."""
        if self._closed:
            return
        st = self._w.storage
        if self.storage == "sqlite3":
            st.conn.commit()
            st.conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        else:
            if st.chunk.msgs:  # a chunk with only schemas/channels would carry a nonsense time range
                st.close_chunk()
            st.bio.flush()
            if self.fsync:
                os.fsync(st.bio.fileno())
        self._write_metadata()
        self._last_flush = time.monotonic()

    def _metadata_dict(self) -> dict:
        count = self.message_count
        start = self._min_t if count else 0
        duration = max(0, self._max_t - self._min_t) if count else 0
        return build_metadata(self.storage, [self.file.name], [
            (name, t.msgtype, t.count, t.conn.digest, t.qos) for name, t in self._topics.items()
        ], start, duration, [(self.file.name, start, duration, count)])

    def _write_metadata(self):
        write_metadata(self.path, self._metadata_dict(), fsync=self.fsync)

    def close(self):
        if self._closed:
            return
        self._closed = True
        if self.storage == "sqlite3":
            self._w.storage.conn.commit()
            self._w.storage.conn.execute("PRAGMA journal_mode=DELETE")
        try:
            self._w.close()
        except Exception as err:  # noqa: BLE001
            raise BagError(f"{self.path}: closing the bag failed ({err})") from err
        # rosbags wrote its own metadata.yaml; replace it with ours so that eager and final files agree.
        self._write_metadata()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        # Close even on exceptions (Ctrl-C): what was written is valid and worth keeping.
        self.close()
        return False


class ThreadedBagWriter:
    """A :class:`BagWriter` owned by a thread of its own, for callers that write from several threads (the
    callbacks of a multi-threaded executor): sqlite3 objects may only be used in the thread that made them.
    ``add_topic`` and ``close`` wait for the writer thread and raise what it raised; ``write_raw`` only queues.
    A write error stays: every later call, and ``close``, raises it (the bag keeps what was written before).
    A writer never closed is closed at interpreter exit. Same arguments as :class:`BagWriter`."""

    def __init__(self, path, storage: str = "sqlite3", **kwargs):
        import atexit
        import queue
        self._q: "queue.Queue" = queue.Queue()
        self._error: BaseException | None = None
        self._closed = False
        self._thread = threading.Thread(target=self._serve, args=(path, storage, kwargs), name="bag_writer",
                                        daemon=True)
        self._thread.start()
        self._call("open")  # raises BagError (exists, unknown storage, ...) here, in the caller's thread
        self.path = self._path
        atexit.register(self.close)

    def _serve(self, path, storage, kwargs):
        writer = None
        while True:
            op, args, done = self._q.get()
            try:
                if op == "open":
                    writer = BagWriter(path, storage, **kwargs)
                    self._path = writer.path
                elif op == "add_topic" and self._error is None:
                    writer.add_topic(*args[0], **args[1])
                elif op == "write" and self._error is None:
                    writer.write_raw(*args)
                    writer.maybe_flush()
                elif op == "close":
                    if writer is not None:
                        writer.close()
                    return
            except BaseException as err:  # noqa: BLE001 - handed to the caller
                if self._error is None:
                    self._error = err
                if op == "open":
                    return
            finally:
                if done is not None:
                    done.set()

    def _check(self):
        if self._error is not None:
            raise self._error
        if self._closed or not self._thread.is_alive():
            raise BagError(f"{getattr(self, 'path', '?')}: the bag writer is closed")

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
        self._call("add_topic", args, kwargs)

    def write_raw(self, topic: str, log_time_ns: int, data):
        self._check()
        self._q.put(("write", (topic, log_time_ns, bytes(data)), None))

    def maybe_flush(self):
        """Flushing happens in the writer thread, after every write that is due for one."""

    def close(self):
        import atexit
        if self._closed:
            return
        atexit.unregister(self.close)
        if self._thread.is_alive():
            done = threading.Event()
            self._q.put(("close", (), done))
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


def build_metadata(storage: str, files: Sequence[str], topics: Sequence[tuple], start_ns: int, duration_ns: int,
                   file_infos: Sequence[tuple], ros_distro: str = "jazzy") -> dict:
    """rosbag2 metadata (version 8). ``topics``: (name, type, count, type_hash, [Qos]);
    ``file_infos``: (file name, start_ns, duration_ns, count)."""
    count = sum(t[2] for t in topics)
    return {"rosbag2_bagfile_information": {
        "version": METADATA_VERSION,
        "storage_identifier": storage,
        "relative_file_paths": list(files),
        "duration": {"nanoseconds": int(duration_ns)},
        "starting_time": {"nanoseconds_since_epoch": int(start_ns)},
        "message_count": int(count),
        "topics_with_message_count": [
            {"topic_metadata": {"name": name, "type": msgtype, "serialization_format": "cdr",
                                "offered_qos_profiles": dump_qos_v8(list(qos)),
                                "type_description_hash": type_hash or ""},
             "message_count": int(n)}
            for name, msgtype, n, type_hash, qos in topics],
        "compression_format": "",
        "compression_mode": "",
        "files": [{"path": f, "starting_time": {"nanoseconds_since_epoch": int(s)},
                   "duration": {"nanoseconds": int(d)}, "message_count": int(c)} for f, s, d, c in file_infos],
        "custom_data": None,
        "ros_distro": ros_distro,
    }}


def write_metadata(bag_dir: Path, metadata: dict, fsync: bool = False):
    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    text = StringIO()
    yaml.dump(metadata, text)
    tmp = bag_dir / "metadata.yaml.tmp"
    with tmp.open("w", encoding="utf8") as fh:
        fh.write(text.getvalue())
        fh.flush()
        if fsync:
            os.fsync(fh.fileno())
    os.replace(tmp, bag_dir / "metadata.yaml")


# ----------------------------------------------------------------------------------------------------------------
# Repair


def _salvage_mcap(src: Path) -> dict:
    """Rewrite ``src`` in place with every complete record before the first damaged one (plus a proper index,
    summary and footer). Returns what was kept."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader
    from mcap.writer import CompressionType, Writer as McapFileWriter

    tmp = src.with_name(src.name + ".repair.tmp")
    kept = 0
    error = None
    schema_map: dict[int, int] = {}
    channel_map: dict[int, int] = {}
    with src.open("rb") as fin, tmp.open("wb") as fout:
        w = McapFileWriter(fout, compression=CompressionType.NONE)
        w.start(profile="ros2", library="silpose_ros bag_io.repair")
        try:
            for rec in StreamReader(fin, skip_magic=False, emit_chunks=False).records:
                if isinstance(rec, Schema):
                    if rec.id not in schema_map:
                        schema_map[rec.id] = w.register_schema(rec.name, rec.encoding, rec.data)
                elif isinstance(rec, Channel):
                    if rec.id not in channel_map:
                        channel_map[rec.id] = w.register_channel(
                            rec.topic, rec.message_encoding, schema_map.get(rec.schema_id, 0), dict(rec.metadata))
                elif isinstance(rec, Message):
                    if rec.channel_id in channel_map:
                        w.add_message(channel_map[rec.channel_id], rec.log_time, rec.data, rec.publish_time,
                                      rec.sequence)
                        kept += 1
        except (McapError, EOFError, ValueError, OSError, RuntimeError, IndexError) as err:
            error = f"{type(err).__name__}: {err}"
        except Exception as err:  # noqa: BLE001 - a half-written chunk can fail in any decompressor
            error = f"{type(err).__name__}: {err}"
        w.finish()
    os.replace(tmp, src)
    return {"file": src.name, "messages_kept": kept, "stopped_at": error}


def _settle_sqlite(db: Path) -> dict:
    """Let sqlite roll back an unfinished transaction / fold a WAL in, then switch to the DELETE journal."""
    try:
        con = sqlite3.connect(str(db))
        try:
            con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
            con.execute("PRAGMA journal_mode=DELETE")
            check = con.execute("PRAGMA quick_check").fetchone()[0]
            has_tables = con.execute("SELECT count(*) FROM sqlite_master WHERE type='table' AND "
                                     "name IN ('messages','topics')").fetchone()[0]
        finally:
            con.close()
    except sqlite3.Error as err:
        raise BagError(f"{db}: sqlite cannot open or recover the database ({err})") from err
    if check != "ok":
        raise BagError(f"{db}: database is damaged beyond rollback ({check})")
    if has_tables != 2:
        raise BagError(f"{db}: not a rosbag2 database (no topics/messages tables)")
    return {"file": db.name, "integrity": check}


def repair(path: str | os.PathLike) -> dict:
    """Make an interrupted rosbag2 directory readable again, in place.

    sqlite3: sqlite rolls back the unfinished transaction (or folds in the WAL); everything committed stays.
    MCAP: the file is rewritten with every complete message before the damage, then indexed and closed.
    Then metadata.yaml is rebuilt from what the storage files really hold (keeping type hashes from the old
    metadata.yaml where the storage has none). Returns a report dict.
    """
    bag = Path(path)
    if not bag.is_dir():
        raise BagError(f"repair needs a rosbag2 directory, got {bag}")
    files = _bag_files(bag)
    if not files:
        raise BagError(f"{bag}: no .db3 or .mcap storage files to repair")
    kinds = {_STORAGE_SUFFIX[f.suffix] for f in files}
    if len(kinds) != 1:
        raise BagError(f"{bag}: mixed storage files ({', '.join(f.name for f in files)})")
    storage = kinds.pop()
    old_hashes, old_qos = {}, {}
    if (bag / "metadata.yaml").exists():
        try:
            info = _load_metadata(bag)["rosbag2_bagfile_information"]
            for t in info.get("topics_with_message_count", []):
                md = t["topic_metadata"]
                old_hashes[md["name"]] = md.get("type_description_hash", "")
                old_qos[md["name"]] = md.get("offered_qos_profiles", "")
        except (BagError, KeyError, TypeError):
            pass
    report = {"path": str(bag), "storage": storage, "files": []}
    for f in files:
        if storage == "sqlite3":
            report["files"].append(_settle_sqlite(f))
        else:
            try:
                _check_mcap_complete(f)
                with _Reader(f):
                    pass
                report["files"].append({"file": f.name, "messages_kept": None, "stopped_at": None})
            except Exception:  # noqa: BLE001
                report["files"].append(_salvage_mcap(f))
    topics: dict[str, list] = {}
    file_infos = []
    for f in files:
        try:
            with _Reader(f) as r:
                n = r.message_count
                start = r.start_time if n else 0
                dur = (r.end_time - 1 - r.start_time) if n else 0
                file_infos.append((f.name, start, dur, n))
                for c in r.connections:
                    t = topics.setdefault(c.topic, [c.topic, c.msgtype, 0, c.digest or old_hashes.get(c.topic, ""),
                                                    c.ext.offered_qos_profiles
                                                    or parse_qos(old_qos.get(c.topic, ""))])
                    t[2] += c.msgcount
        except Exception as err:  # noqa: BLE001
            raise BagError(f"{f}: still unreadable after repair ({err})") from err
    counted = [fi for fi in file_infos if fi[3]]
    start = min((fi[1] for fi in counted), default=0)
    end = max((fi[1] + fi[2] for fi in counted), default=0)
    for t in topics.values():
        if not t[3] and t[1] in _T.types:
            t[3] = _T.hash_rihs01(t[1])
    meta = build_metadata(storage, [f.name for f in files], [tuple(t) for t in topics.values()], start,
                          end - start, file_infos)
    write_metadata(bag, meta)
    report["message_count"] = sum(fi[3] for fi in file_infos)
    report["topics"] = {t[0]: t[2] for t in topics.values()}
    return report


# ----------------------------------------------------------------------------------------------------------------
# Synthetic fixtures


def synthetic_frames(n_frames: int, width: int = 64, height: int = 48, cameras: Sequence[str] = CAMERA_NAMES,
                     start_ns: int = 1_700_000_000_000_000_000, period_ns: int = 33_333_333, mono: bool = False,
                     seed: int = 0) -> dict[str, list[tuple[int, np.ndarray]]]:
    """Deterministic test frames: per camera a list of (stamp_ns, image) with a bright square moving over a
    textured background; all cameras share stamps (a synchronised rig)."""
    rng = np.random.default_rng(seed)
    out = {}
    for ci, cam in enumerate(cameras):
        bg = rng.integers(0, 96, size=(height, width, 3), dtype=np.uint8)
        frames = []
        for i in range(n_frames):
            img = bg.copy()
            s = max(2, min(width, height) // 4)
            x = (i * 3 + ci * 7) % max(1, width - s)
            y = (i * 2 + ci * 5) % max(1, height - s)
            img[y:y + s, x:x + s] = (255, 200 - 40 * ci, 40 * ci)
            frames.append((start_ns + i * period_ns, img.mean(axis=2).astype(np.uint8) if mono else img))
        out[cam] = frames
    return out


def write_camera_bag(path: str | os.PathLike, frames: dict[str, list[tuple[int, np.ndarray]]], *,
                     storage: str = "sqlite3", compressed: str | None = None, encoding: str | None = None,
                     log_delay_ns: int = 1_000_000, overwrite: bool = False, qos: Sequence[Qos] | None = None) -> Path:
    """Write ``<camera>/image_raw`` (raw Image) or ``<camera>/image_raw/compressed`` (CompressedImage with
    ``compressed='jpeg'|'png'``, image_transport's naming) topics from ``synthetic_frames``-style input.

    Log time = stamp + ``log_delay_ns`` (a recorder logs at receive time, a little after the stamp); messages
    go in in time order across cameras. ``encoding`` e.g. 'bgr8' writes raw images in that encoding.
    """
    events = []
    for cam, seq in frames.items():
        for stamp, img in seq:
            events.append((stamp, cam, img))
    events.sort(key=lambda e: (e[0], e[1]))
    with BagWriter(path, storage, overwrite=overwrite) as w:
        for cam in frames:
            topic = f"/{cam}/image_raw" + ("/compressed" if compressed else "")
            w.add_topic(topic, COMPRESSED_TYPE if compressed else IMAGE_TYPE,
                        qos=qos if qos is not None else [make_qos(reliable=True, depth=10)])
        for stamp, cam, img in events:
            frame_id = f"{cam}_optical_frame"
            topic = f"/{cam}/image_raw" + ("/compressed" if compressed else "")
            if compressed:
                msg = compressed_image_msg(img, stamp, frame_id, codec=compressed)
            else:
                arr = img
                if encoding == "bgr8":
                    arr = img[:, :, ::-1]
                msg = image_msg(arr, stamp, frame_id, encoding=encoding)
            w.write(topic, stamp + log_delay_ns, msg)
        return w.path
