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
The storage files as rosbag2 on Jazzy writes them, where ``rosbags`` writes them differently.

Read from rosbag2's Jazzy branch (0.26.x), ``rosbag2_storage_sqlite3/sqlite_storage.cpp`` and
``rosbag2_storage_mcap/mcap_storage.cpp``:

* sqlite3: the ``schema`` row names the distro (``ROS_DISTRO``), not ``rosbags``;
* MCAP: every channel's metadata holds ``offered_qos_profiles`` *and* ``topic_type_hash`` (the
  RIHS01 hash that Jazzy's MCAP reader takes the topic's type hash from);
* both: the QoS text is ``serialize_rclcpp_qos_vector`` of version 9, and the metadata embedded in
  the storage (sqlite3 ``metadata`` table, MCAP ``rosbag2`` metadata record) is the same document
  as ``metadata.yaml``.

``adapt(writer_storage, kind, metadata_text)`` patches an open ``rosbags`` storage writer
instance; nothing global changes.
"""

from __future__ import annotations

from io import BytesIO
from typing import Callable

from rosbags.rosbag2.storage_mcap import Channel, write_channel, write_string
from silpose_ros.bag.metadata import dump_qos_text, ROS_DISTRO


def _kv(pairs) -> bytes:
    out = BytesIO()
    for key, value in pairs:
        write_string(out, key)
        write_string(out, value)
    return out.getvalue()


def channel_metadata(qos_text: str, type_hash: str) -> bytes:
    """Return an MCAP channel's metadata map as Jazzy's rosbag2 writes it."""
    return _kv((('offered_qos_profiles', qos_text), ('topic_type_hash', type_hash or '')))


def read_channel_metadata(data: bytes) -> dict:
    """Return an MCAP channel's metadata map (the bytes of a rosbags ``Channel.metadata``)."""
    out, pos = {}, 0
    while pos + 4 <= len(data):
        parts = []
        for _ in range(2):
            n = int.from_bytes(data[pos:pos + 4], 'little')
            parts.append(data[pos + 4:pos + 4 + n].decode('utf8', 'replace'))
            pos += 4 + n
        out[parts[0]] = parts[1]
    return out


def adapt(storage, kind: str, metadata_text: Callable[[], str]):
    """
    Make an open rosbags storage writer write what Jazzy's rosbag2 writes.

    ``kind`` is ``sqlite3`` or ``mcap``; ``metadata_text()`` returns the YAML (the content of
    ``rosbag2_bagfile_information``) stored inside the file on close.
    """
    if kind == 'sqlite3':
        storage.cursor.execute('UPDATE schema SET ros_distro = ?', (ROS_DISTRO,))
        storage.conn.commit()  # no open transaction: the writer switches to WAL next
        orig_add = storage.add_connection

        def add_connection(connection, _offered: str):
            orig_add(connection, dump_qos_text(connection.ext.offered_qos_profiles))

    else:

        def add_connection(connection, _offered: str):
            qos_text = dump_qos_text(connection.ext.offered_qos_profiles)
            storage.channels.append(
                Channel(
                    connection.id,
                    connection.msgtype,
                    connection.topic,
                    connection.ext.serialization_format,
                    channel_metadata(qos_text, connection.digest),
                )
            )
            storage.channel_stats[connection.id] = 0
            write_channel(storage.chunk.bio, storage.channels[-1], storage.schemas)

    orig_close = storage.close

    def close(version: int, _metadata: str):
        orig_close(version, metadata_text())

    storage.add_connection = add_connection
    storage.close = close
