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
rosbag2 recordings without rclpy or a ROS install, on the pure-Python ``rosbags`` library.

- ``reader``: ``open_reader`` for rosbag2 directories and bare .db3 / .mcap files of Humble and
  later.
- ``writer``: ``BagWriter`` (interruption-safe), ``ThreadedBagWriter``, and where a bag may be
  written.
- ``metadata``: storage formats, ``metadata.yaml`` (version 9, as rosbag2 on Jazzy writes it), QoS
  profiles.
- ``storage_jazzy``: the sqlite3 / MCAP details where Jazzy's rosbag2 and ``rosbags`` differ (the
  distro in the schema row, ``topic_type_hash`` on MCAP channels).
- ``repair``: making a bag whose writer was killed readable again.
- ``messages``: building the messages the package writes, decoding the images it reads.
- ``errors``: ``BagError``, ``BagFullError`` (a full disk), ``ImageDecodeError``.

The ``silpose record`` / ``silpose play`` commands live in ``record`` and ``play`` (with ``cli``);
they need rclpy and are not imported here.
"""

try:  # rosbags is a hard dependency of the package; keep the import error readable.
    import rosbags.rosbag2  # noqa: F401
except ImportError as err:  # pragma: no cover
    raise ImportError(
        f"silpose_ros.bag needs the 'rosbags' package (pip install rosbags): {err}"
    ) from err

from silpose_ros.bag.errors import BagError, BagFullError, ImageDecodeError
from silpose_ros.bag.messages import (
    clock_msg,
    compressed_image_msg,
    compressed_to_array,
    COMPRESSED_TYPE,
    DIAG_LEVELS,
    diagnostic_array_msg,
    float32_msg,
    float64_msg,
    header,
    image_msg,
    image_to_array,
    IMAGE_TYPE,
    jazzy_typestore,
    joint_state_msg,
    keypoint_markers,
    marker_array_msg,
    marker_msg,
    MARKER_TYPES,
    string_msg,
    STRING_TYPE,
    tf_msg,
    TF_TYPE,
    time_msg,
    type_hash,
)
from silpose_ros.bag.metadata import (
    bag_files,
    build_metadata,
    load_metadata,
    make_qos,
    METADATA_VERSION,
    ROS_DISTRO,
    STORAGES,
    write_metadata,
)
from silpose_ros.bag.reader import BagMessage, BagReader, ImageFrame, open_reader, TopicInfo
from silpose_ros.bag.repair import repair
from silpose_ros.bag.writer import (
    BagWriter,
    input_paths,
    overlaps_input,
    prepare_output,
    ThreadedBagWriter,
)


__all__ = [
    # errors
    'BagError',
    'BagFullError',
    'ImageDecodeError',
    # reading
    'BagMessage',
    'BagReader',
    'ImageFrame',
    'TopicInfo',
    'open_reader',
    # writing
    'BagWriter',
    'ThreadedBagWriter',
    'input_paths',
    'overlaps_input',
    'prepare_output',
    # metadata
    'METADATA_VERSION',
    'ROS_DISTRO',
    'STORAGES',
    'bag_files',
    'build_metadata',
    'load_metadata',
    'make_qos',
    'write_metadata',
    # repair
    'repair',
    # messages
    'COMPRESSED_TYPE',
    'DIAG_LEVELS',
    'IMAGE_TYPE',
    'MARKER_TYPES',
    'STRING_TYPE',
    'TF_TYPE',
    'clock_msg',
    'compressed_image_msg',
    'compressed_to_array',
    'diagnostic_array_msg',
    'float32_msg',
    'float64_msg',
    'header',
    'image_msg',
    'image_to_array',
    'jazzy_typestore',
    'joint_state_msg',
    'keypoint_markers',
    'marker_array_msg',
    'marker_msg',
    'string_msg',
    'tf_msg',
    'time_msg',
    'type_hash',
]
