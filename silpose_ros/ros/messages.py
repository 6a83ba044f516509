"""rclpy messages built from the core's arrays: one home per message type the nodes publish."""
from __future__ import annotations

import numpy as np
from sensor_msgs.msg import Image

from silpose_ros.core.images import encode_image, encode_mask, fill_image_msg


def array_to_image_msg(image: np.ndarray, encoding: str, header=None):
    msg = Image()
    if header is not None:
        msg.header = header
    return fill_image_msg(msg, encode_image(image, encoding))


def mask_to_image_msg(mask: np.ndarray, header=None):
    """A mask -> sensor_msgs/Image mono8 0/255, step = width, with the given header."""
    msg = Image()
    if header is not None:
        msg.header = header
    return fill_image_msg(msg, encode_mask(mask))
