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
Synthetic camera recordings for the bag and process-bag tests.

Deterministic frames, written as a rosbag2.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import numpy as np
from silpose_ros.bag import (
    BagWriter,
    compressed_image_msg,
    COMPRESSED_TYPE,
    image_msg,
    IMAGE_TYPE,
    make_qos,
)
from silpose_ros.bag.record import CAMERA_NAMES


START_NS = 1_700_000_000_000_000_000
PERIOD_NS = 33_333_333  # 30 Hz
LOG_DELAY_NS = 1_000_000  # a recorder logs at receive time, a little after the stamp


def synthetic_frames(
    n_frames: int,
    width: int = 64,
    height: int = 48,
    cameras: Sequence[str] = CAMERA_NAMES,
    mono: bool = False,
) -> dict[str, list[tuple[int, np.ndarray]]]:
    """
    Deterministic test frames.

    Per camera a list of (stamp_ns, image) with a bright square moving over a textured background;
    all cameras share stamps (a synchronised rig).
    """
    rng = np.random.default_rng(0)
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
            frames.append(
                (START_NS + i * PERIOD_NS, img.mean(axis=2).astype(np.uint8) if mono else img)
            )
        out[cam] = frames
    return out


def write_camera_bag(
    path: str | os.PathLike,
    frames: dict[str, list[tuple[int, np.ndarray]]],
    *,
    storage: str = 'sqlite3',
    compressed: str | None = None,
    encoding: str | None = None,
    overwrite: bool = False,
) -> Path:
    """
    Write ``<camera>/image_raw`` (raw Image) or ``<camera>/image_raw/compressed``.

    (CompressedImage with ``compressed='jpeg'|'png'``, image_transport's naming) topics from
    ``synthetic_frames``-style input.

    Log time = stamp + ``LOG_DELAY_NS``; messages go in in time order across cameras. ``encoding``
    e.g. 'bgr8' writes raw images in that encoding.
    """
    events = []
    for cam, seq in frames.items():
        for stamp, img in seq:
            events.append((stamp, cam, img))
    events.sort(key=lambda e: (e[0], e[1]))
    with BagWriter(path, storage, overwrite=overwrite) as w:
        for cam in frames:
            topic = f'/{cam}/image_raw' + ('/compressed' if compressed else '')
            w.add_topic(
                topic,
                COMPRESSED_TYPE if compressed else IMAGE_TYPE,
                qos=[make_qos(reliable=True, depth=10)],
            )
        for stamp, cam, img in events:
            frame_id = f'{cam}_optical_frame'
            topic = f'/{cam}/image_raw' + ('/compressed' if compressed else '')
            if compressed:
                msg = compressed_image_msg(img, stamp, frame_id, codec=compressed)
            else:
                arr = img
                if encoding == 'bgr8':
                    arr = img[:, :, ::-1]
                msg = image_msg(arr, stamp, frame_id, encoding=encoding)
            w.write(topic, stamp + LOG_DELAY_NS, msg)
        return w.path
