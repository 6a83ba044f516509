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
One camera's frames from a rosbag2: grey images of an Image or CompressedImage topic.

What ``silpose calibrate intrinsics`` reads when its source is a bag (a rosbag2 folder or a bare
.db3 / .mcap file). The topic may be named with or without image_transport's ``/compressed``; a
bag with a single image topic needs no name. Errors are CalibrationError naming the bag and topic.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from silpose_ros.core.calibration import CalibrationError


def is_bag(path: str | Path) -> bool:
    """Return True for a rosbag2 folder (with metadata.yaml) or a bare .db3 / .mcap file."""
    path = Path(path)
    if path.is_dir():
        return (path / 'metadata.yaml').is_file()
    return path.suffix.lower() in ('.db3', '.mcap')


def _grey(img: np.ndarray) -> np.ndarray:
    import cv2

    if img.dtype == np.uint16:  # mono16: keep the top byte's range
        img = (img.astype(np.float32) * (255.0 / max(1, int(img.max())))).astype(np.uint8)
    return cv2.cvtColor(img, cv2.COLOR_RGB2GRAY) if img.ndim == 3 else img


def pick_topic(bag, topic: str | None) -> str:
    """Return the image topic to read: ``topic`` (or its ``/compressed``), else the only one."""
    from silpose_ros.bag import COMPRESSED_TYPE, IMAGE_TYPE

    images = {n: t for n, t in bag.topics.items() if t.msgtype in (IMAGE_TYPE, COMPRESSED_TYPE)}
    have = ', '.join(f'{n} [{t.msgtype}]' for n, t in images.items()) or 'none'
    if topic is None:
        if len(images) != 1:
            raise CalibrationError(
                f'{bag.path}: give the camera topic with --topic (image topics: {have})'
            )
        return next(iter(images))
    base = '/' + topic.lstrip('/')
    for name in (base, base + '/compressed'):
        if name in images:
            return name
    raise CalibrationError(f'{bag.path}: no image topic {base} (image topics: {have})')


def bag_frames(path: str | Path, topic: str | None = None, step: int = 1,
               max_frames: int | None = None):
    """
    Yield (index, grey image) of every ``step``-th message of the camera topic, in time order.

    An undecodable image is skipped, a bag without a message on the topic refused.
    """
    from silpose_ros.bag import open_reader
    from silpose_ros.bag.errors import BagError

    try:
        bag = open_reader(path)
    except BagError as err:
        raise CalibrationError(str(err)) from None
    with bag:
        name = pick_topic(bag, topic)
        count = 0
        try:
            for k, frame in enumerate(bag.images([name])):
                if k % step or frame.image is None:
                    continue
                yield k, _grey(frame.image)
                count += 1
                if max_frames is not None and count >= max_frames:
                    return
        except BagError as err:
            raise CalibrationError(str(err)) from None
    if count == 0:
        raise CalibrationError(f'{path}: topic {name} holds no decodable image')
