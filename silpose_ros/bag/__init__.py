"""rosbag2 recordings without rclpy or a ROS install, on the pure-Python ``rosbags`` library.

- ``reader``: ``open_reader`` for rosbag2 directories and bare .db3 / .mcap files of Humble and later.
- ``writer``: ``BagWriter`` (interruption-safe), ``ThreadedBagWriter``, and where a bag may be written.
- ``metadata``: storage formats, ``metadata.yaml``, QoS profiles.
- ``repair``: making a bag whose writer was killed readable again.
- ``messages``: building the messages the package writes, decoding the images it reads.
- ``errors``: ``BagError``, ``ImageDecodeError``.

The ``silpose record`` / ``silpose play`` commands live in ``record`` and ``play`` (with ``cli``); they need
rclpy and are not imported here.
"""
try:  # rosbags is a hard dependency of the package; keep the import error readable.
    import rosbags.rosbag2  # noqa: F401
except ImportError as err:  # pragma: no cover
    raise ImportError(f"silpose_ros.bag needs the 'rosbags' package (pip install rosbags): {err}") from err

from silpose_ros.bag.errors import BagError, ImageDecodeError
from silpose_ros.bag.messages import (COMPRESSED_TYPE, DIAG_LEVELS, IMAGE_TYPE, MARKER_TYPES, clock_msg,
                                      compressed_image_msg, compressed_to_array, diagnostic_array_msg, float32_msg,
                                      float64_msg, header, image_msg, image_to_array, jazzy_typestore,
                                      joint_state_msg, keypoint_markers, marker_array_msg, marker_msg, time_msg,
                                      type_hash)
from silpose_ros.bag.metadata import (METADATA_VERSION, STORAGES, bag_files, build_metadata, load_metadata,
                                      make_qos, write_metadata)
from silpose_ros.bag.reader import BagMessage, BagReader, ImageFrame, TopicInfo, open_reader
from silpose_ros.bag.repair import repair
from silpose_ros.bag.writer import BagWriter, ThreadedBagWriter, input_paths, overlaps_input, prepare_output

__all__ = [
    # errors
    "BagError", "ImageDecodeError",
    # reading
    "BagMessage", "BagReader", "ImageFrame", "TopicInfo", "open_reader",
    # writing
    "BagWriter", "ThreadedBagWriter", "input_paths", "overlaps_input", "prepare_output",
    # metadata
    "METADATA_VERSION", "STORAGES", "bag_files", "build_metadata", "load_metadata", "make_qos", "write_metadata",
    # repair
    "repair",
    # messages
    "COMPRESSED_TYPE", "DIAG_LEVELS", "IMAGE_TYPE", "MARKER_TYPES", "clock_msg", "compressed_image_msg",
    "compressed_to_array", "diagnostic_array_msg", "float32_msg", "float64_msg", "header", "image_msg",
    "image_to_array", "jazzy_typestore", "joint_state_msg", "keypoint_markers", "marker_array_msg", "marker_msg",
    "time_msg", "type_hash",
]
