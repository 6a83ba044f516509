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
rosbag2 metadata.

The storage formats, ``metadata.yaml`` (read, built, written atomically) and the QoS profiles it
records (what ``ros2 bag play`` configures its publishers with).

What is written follows rosbag2 on Jazzy (``rosbag2_storage/yaml.hpp`` and ``qos.cpp``, 0.26.x):
metadata version 9, the fields in its order, ``offered_qos_profiles`` as a YAML list whose
policies are the rmw strings (``keep_last``, ``reliable``, ``transient_local``, ``automatic``),
``ros_distro: jazzy``. Versions 4-8 (QoS as one YAML string with integer enums) are still read.
"""

from __future__ import annotations

from io import StringIO
import os
from pathlib import Path
from typing import Sequence

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2.metadata import dump_qos_v9
from ruamel.yaml import YAML
from silpose_ros.bag.errors import BagError


METADATA_VERSION = 9  # what rosbag2 on Jazzy writes (BagMetadata::version) and reads
ROS_DISTRO = 'jazzy'  # metadata.yaml, the sqlite3 schema row, MCAP's serialized metadata
STORAGES = ('sqlite3', 'mcap')
STORAGE_SUFFIX = {'.db3': 'sqlite3', '.mcap': 'mcap'}


def norm_topic(name: str) -> str:
    """Return a topic name as rosbag2 stores it: absolute."""
    return name if name.startswith('/') else '/' + name


def bag_files(path: Path) -> list[Path]:
    """Return the storage files (.db3 / .mcap) in a bag directory, sorted."""
    return sorted(p for p in path.iterdir() if p.suffix in STORAGE_SUFFIX and p.is_file())


def load_metadata(path: Path) -> dict:
    """
    Return the parsed ``metadata.yaml`` of the bag directory ``path``.

    BagError when it is not rosbag2 metadata.
    """
    meta = path / 'metadata.yaml'
    try:
        data = YAML(typ='safe').load(meta.read_text())
    except Exception as err:  # noqa: BLE001
        raise BagError(f'{meta}: cannot parse metadata ({err})') from err
    if not isinstance(data, dict) or 'rosbag2_bagfile_information' not in data:
        raise BagError(f"{meta}: not rosbag2 metadata (no 'rosbag2_bagfile_information')")
    return data


_NO_TIME = QosTime(0, 0)


def make_qos(reliable: bool = True, transient_local: bool = False, depth: int = 10) -> Qos:
    return Qos(
        QosHistory.KEEP_LAST,
        int(depth),
        QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
        _NO_TIME,
        _NO_TIME,
        QosLiveliness.AUTOMATIC,
        _NO_TIME,
        False,
    )


def build_metadata(
    storage: str,
    files: Sequence[str],
    topics: Sequence[tuple],
    start_ns: int,
    duration_ns: int,
    file_infos: Sequence[tuple],
    ros_distro: str = ROS_DISTRO,
) -> dict:
    """
    rosbag2 metadata (version 9), the fields in the order rosbag2 writes them.

    ``topics``: (name, type, count, type_hash, [Qos]); ``file_infos``: (file name, start_ns,
    duration_ns, count).
    """
    count = sum(t[2] for t in topics)
    return {
        'rosbag2_bagfile_information': {
            'version': METADATA_VERSION,
            'storage_identifier': storage,
            'duration': {'nanoseconds': int(duration_ns)},
            'starting_time': {'nanoseconds_since_epoch': int(start_ns)},
            'message_count': int(count),
            'topics_with_message_count': [
                {
                    'topic_metadata': {
                        'name': name,
                        'type': msgtype,
                        'serialization_format': 'cdr',
                        'offered_qos_profiles': dump_qos(qos),
                        'type_description_hash': type_hash or '',
                    },
                    'message_count': int(n),
                }
                for name, msgtype, n, type_hash, qos in topics
            ],
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': list(files),
            'files': [
                {
                    'path': f,
                    'starting_time': {'nanoseconds_since_epoch': int(s)},
                    'duration': {'nanoseconds': int(d)},
                    'message_count': int(c),
                }
                for f, s, d, c in file_infos
            ],
            'custom_data': None,
            'ros_distro': ros_distro,
        }
    }


def dump_qos(qos: Sequence[Qos]) -> list[dict]:
    """Return QoS profiles as metadata version 9 holds them: a list, policies as rmw strings."""
    return dump_qos_v9(list(qos))


def _yaml(top_level_list: bool = False) -> YAML:
    # yaml-cpp's layout (what rosbag2 emits): insertion order, block style, sequences indented
    # inside mappings (not at the top level), ``~`` for null, no line folding.
    yaml = YAML()
    yaml.default_flow_style = False
    yaml.width = 1 << 16
    if top_level_list:
        yaml.indent(mapping=2, sequence=2, offset=0)
    else:
        yaml.indent(mapping=2, sequence=4, offset=2)
    yaml.representer.add_representer(
        type(None), lambda rep, _: rep.represent_scalar('tag:yaml.org,2002:null', '~')
    )
    return yaml


def dump_yaml(data) -> str:
    """Return ``data`` as YAML text laid out as rosbag2 writes metadata."""
    text = StringIO()
    _yaml(isinstance(data, list)).dump(data, text)
    return text.getvalue()


def dump_qos_text(qos: Sequence[Qos]) -> str:
    """
    Return QoS profiles as one YAML text.

    What rosbag2 on Jazzy stores in the sqlite3 ``topics`` table and in an MCAP channel's
    ``offered_qos_profiles`` (``serialize_rclcpp_qos_vector``, version 9).
    """
    return dump_yaml(dump_qos(qos)).strip() if qos else ''


def write_metadata(bag_dir: Path, metadata: dict, fsync: bool = False):
    """
    Replace ``bag_dir/metadata.yaml`` atomically (write + rename).

    a reader never sees half a file.
    """
    tmp = bag_dir / 'metadata.yaml.tmp'
    with tmp.open('w', encoding='utf8') as fh:
        fh.write(dump_yaml(metadata))
        fh.flush()
        if fsync:
            os.fsync(fh.fileno())
    os.replace(tmp, bag_dir / 'metadata.yaml')
