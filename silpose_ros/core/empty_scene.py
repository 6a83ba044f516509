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
Is the scene empty? The check before frames are learnt as the background.

Learning a background with a person in it spoils every silhouette after it (the estimate was
38-44 cm off in one such run), so the frames are checked first, in two ways:

- **Motion:** between consecutive frames of one camera, the fraction of pixels that change by
  more than ``MOTION_LEVEL`` 8-bit levels, on frames area-downscaled to about 160 pixels wide so
  that sensor noise averages out. An empty room does not move; a person walking in view moves a
  few per cent.
- **Against the last background:** when one is in use, the fraction of the new frames' pixels
  that it calls foreground (after its clean-up). This also finds a person who stands still, which
  motion cannot.

A person who stands still during the very first capture passes both: nothing here can tell them
from the furniture. The callers refuse a failed check with its reason, unless told to force it.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

# 8-bit levels a pixel must change by to count as moving, after downscaling.
MOTION_LEVEL = 20
MOTION_WIDTH = 160
# Fractions of the image: above these the scene is taken for not empty.
MAX_MOVING_FRACTION = 0.003
MAX_FOREGROUND_FRACTION = 0.01


def _small(frame: np.ndarray) -> np.ndarray:
    import cv2

    h, w = frame.shape[:2]
    size = (MOTION_WIDTH, max(1, round(h * MOTION_WIDTH / w))) if w > MOTION_WIDTH else (w, h)
    return cv2.resize(np.asarray(frame), size, interpolation=cv2.INTER_AREA).astype(np.int16)


def moving_fraction(frames: Sequence[np.ndarray]) -> float:
    """Return the largest fraction of pixels that change between two consecutive frames."""
    small = [_small(f) for f in frames]
    worst = 0.0
    for a, b in zip(small, small[1:]):
        d = np.abs(a - b)
        if d.ndim == 3:
            d = d.max(axis=-1)
        worst = max(worst, float((d > MOTION_LEVEL).mean()))
    return worst


def not_empty_reason(
    frames_per_camera: Sequence[Sequence[np.ndarray]], names: Sequence[str], previous=None
) -> str:
    """
    Say why these frames do not show an empty scene, or return '' when they may.

    ``previous``: per camera, a callable image -> foreground mask (the background in use), or None.
    """
    problems = []
    for k, (name, frames) in enumerate(zip(names, frames_per_camera)):
        moving = moving_fraction(frames)
        if moving > MAX_MOVING_FRACTION:
            problems.append(
                f'{name}: {100 * moving:.1f} % of the image moves between frames (at most '
                f'{100 * MAX_MOVING_FRACTION:.1f} % in an empty scene)'
            )
            continue
        if previous is not None and previous[k] is not None and len(frames):
            fg = float(np.mean(previous[k](frames[-1])))
            if fg > MAX_FOREGROUND_FRACTION:
                problems.append(
                    f'{name}: {100 * fg:.1f} % of the image differs from the background in use '
                    f'(at most {100 * MAX_FOREGROUND_FRACTION:.1f} %)'
                )
    return '; '.join(problems)
