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
The clean-up of a background model's raw foreground (see :mod:`silpose_ros.core.background`).

Morphological opening and closing, small-blob removal, the largest components, hole filling.
"""

from __future__ import annotations

import numpy as np


def _bbox(m: np.ndarray):
    rows, cols = np.flatnonzero(m.any(axis=1)), np.flatnonzero(m.any(axis=0))
    if rows.size == 0:
        return None
    return rows[0], rows[-1] + 1, cols[0], cols[-1] + 1


def clean_mask(mask: np.ndarray, params) -> np.ndarray:
    """
    Morphological open/close, small-blob removal, largest components, hole filling.

    In that order, with the sizes and fractions of ``params`` (BackgroundParams; see the
    background module's doc).

    Labelling runs on the foreground's bounding box only, and areas come from a bincount of the
    labels: OpenCV's connectedComponentsWithStats costs several times the labelling itself.
    """
    import cv2

    p = params
    m = (np.asarray(mask) != 0).astype(np.uint8)  # a copy: the caller's mask is never modified
    if p.open_size > 1:
        m = cv2.morphologyEx(
            m, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (p.open_size,) * 2)
        )
    if p.close_size > 1:
        m = cv2.morphologyEx(
            m, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (p.close_size,) * 2)
        )
    box = _bbox(m)
    if box is None:
        return m.astype(bool)
    area = m.shape[0] * m.shape[1]
    min_area = p.min_blob_fraction * area
    if min_area > 0 or p.max_components > 0:
        y0, y1, x0, x1 = box
        sub = m[y0:y1, x0:x1]
        n, labels = cv2.connectedComponents(sub, connectivity=8, ltype=cv2.CV_32S)
        if n > 1:
            areas = np.bincount(labels.ravel(), minlength=n)[1:]
            order = np.argsort(-areas, kind='stable')
            keep_ids = [i + 1 for i in order if areas[i] >= min_area]
            if p.max_components > 0:
                keep_ids = keep_ids[: p.max_components]
            if len(keep_ids) < n - 1:
                lut = np.zeros(n, np.uint8)
                lut[keep_ids] = 1
                m[y0:y1, x0:x1] = lut[labels]
                box = _bbox(m)
    max_hole = p.max_hole_fraction * area
    if max_hole > 0 and box is not None:
        # Holes lie inside the foreground's bounding box; one pixel more all round is background
        # that connects to everything outside, so labelling that window finds the same holes as
        # labelling the whole image.
        y0, y1, x0, x1 = box
        y0, y1, x0, x1 = (
            max(y0 - 1, 0),
            min(y1 + 1, m.shape[0]),
            max(x0 - 1, 0),
            min(x1 + 1, m.shape[1]),
        )
        win = m[y0:y1, x0:x1]
        n, labels = cv2.connectedComponents(1 - win, connectivity=4, ltype=cv2.CV_32S)
        if n > 1:
            areas = np.bincount(labels.ravel(), minlength=n)
            fill = areas <= max_hole
            fill[0] = False  # label 0 is the foreground itself in the inverted window
            fill[
                np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
            ] = False
            if fill.any():
                m[y0:y1, x0:x1] = win | fill.astype(np.uint8)[labels]
    return m.astype(bool)
