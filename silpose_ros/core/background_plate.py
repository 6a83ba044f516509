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
A background plate for footage without an empty room, and regions of interest per camera.

No ROS here. :func:`median_plate` is the per-pixel temporal median of frames in which a person
moves: a pixel shows the room wherever the person covers it in fewer than half of the frames, and
the person wherever they stay longer (a person who stays in one place stays in the plate there).
:func:`person_free_frames` replaces, in every frame, the pixels that differ from the plate by more
than a threshold with the plate's, so that the kernel density model
(:class:`~silpose_ros.core.background.BackgroundModel`) can learn its bandwidths from the frames'
own noise without learning the person.

A region of interest (:func:`load_roi`, :func:`roi_mask`) says per camera which pixels may hold
the person: ``keep`` shapes (default: the whole image) less ``exclude`` shapes, each a
``rect: [x0, y0, x1, y1]`` or a ``polygon: [[x, y], ...]`` in the camera's pixels.
:func:`apply_roi` puts the plate outside it, so nothing there is ever foreground.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

DIFF_LEVEL = 30  # 8-bit units: a pixel this far from the plate is taken for the person's
GROW = 7  # px: the person's pixels grow by this much before they are replaced


class RoiError(ValueError):
    """A region-of-interest file that cannot be used; the message names file, camera, field."""


def median_plate(frames: Sequence[np.ndarray]) -> np.ndarray:
    """Return the per-pixel temporal median of ``frames`` (N >= 3, one size), as uint8."""
    stack = np.stack([np.asarray(f) for f in frames])
    if stack.shape[0] < 3:
        raise ValueError(f'a median plate needs at least 3 frames, got {stack.shape[0]}')
    return np.median(stack, axis=0).round().astype(np.uint8)


def person_free_frames(frames, plate: np.ndarray, level: int = DIFF_LEVEL,
                       grow: int = GROW) -> tuple[list[np.ndarray], float]:
    """
    Return the frames with what differs from ``plate`` replaced by it, and the fraction replaced.

    A pixel differs when any channel is more than ``level`` away; the differing pixels grow by
    ``grow`` pixels first, so the person's soft edges go too.
    """
    import cv2

    plate = np.asarray(plate)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * grow + 1, 2 * grow + 1))
    out, replaced = [], 0.0
    for f in frames:
        f = np.asarray(f)
        d = np.abs(f.astype(np.int16) - plate.astype(np.int16))
        moving = (d.max(axis=-1) if d.ndim == 3 else d) > level
        if grow:
            moving = cv2.dilate(moving.astype(np.uint8), kernel) > 0
        m = moving[..., None] if f.ndim == 3 else moving
        out.append(np.where(m, plate, f).astype(f.dtype))
        replaced += float(moving.mean())
    return out, replaced / max(1, len(out))


def _points(value, where: str, n: int | None) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise RoiError(f'{where}: not a list of numbers: {value!r}') from None
    if n is not None and a.shape != (n,):
        raise RoiError(f'{where}: expected [x0, y0, x1, y1], got {value!r}')
    if n is None and (a.ndim != 2 or a.shape[1] != 2 or a.shape[0] < 3):
        raise RoiError(f'{where}: expected at least 3 [x, y] points, got {value!r}')
    if not np.isfinite(a).all():
        raise RoiError(f'{where}: not finite: {value!r}')
    return a


def _shapes(entries, where: str) -> list:
    if not isinstance(entries, list):
        raise RoiError(f'{where}: expected a list of {{rect: ...}} or {{polygon: ...}}')
    shapes = []
    for i, e in enumerate(entries):
        w = f'{where}[{i}]'
        if not isinstance(e, dict) or len(e) != 1 or next(iter(e)) not in ('rect', 'polygon'):
            raise RoiError(f'{w}: expected {{rect: [x0, y0, x1, y1]}} or {{polygon: [[x, y], '
                           f'...]}}, got {e!r}')
        kind, value = next(iter(e.items()))
        shapes.append((kind, _points(value, f'{w}.{kind}', 4 if kind == 'rect' else None)))
    return shapes


def load_roi(path, cameras: Sequence[str]) -> dict:
    """
    Read a region-of-interest YAML file: ``{camera: {keep: [...], exclude: [...]}}``.

    Return {camera: (keep shapes or None, exclude shapes)} for the cameras it names; a camera it
    does not name keeps its whole image. Raises RoiError naming file, camera and field.
    """
    from silpose_ros.core.files import yaml_error_text
    import yaml

    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise RoiError(f'{path}: cannot read: {exc}') from None
    except yaml.YAMLError as exc:
        raise RoiError(yaml_error_text(exc, str(path))) from None
    if not isinstance(data, dict):
        raise RoiError(f'{path}: expected a mapping of camera names to {{keep, exclude}}')
    unknown = sorted(set(map(str, data)) - set(cameras))
    if unknown:
        raise RoiError(f'{path}: camera(s) {", ".join(unknown)} not in the rig '
                       f'({", ".join(cameras)})')
    out = {}
    for cam, entry in data.items():
        where = f'{path}: {cam}'
        if not isinstance(entry, dict) or not set(entry) <= {'keep', 'exclude'} or not entry:
            raise RoiError(f'{where}: expected keep: and/or exclude: lists, got {entry!r}')
        keep = _shapes(entry['keep'], f'{where}.keep') if 'keep' in entry else None
        out[str(cam)] = (keep, _shapes(entry.get('exclude', []), f'{where}.exclude'))
    return out


def _paint(mask: np.ndarray, shapes, value: int) -> None:
    import cv2

    for kind, a in shapes:
        if kind == 'rect':
            x0, y0, x1, y1 = a
            a = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
        cv2.fillPoly(mask, [np.round(a).astype(np.int32)], value)


def roi_mask(roi, width: int, height: int) -> np.ndarray:
    """Return the bool (height, width) mask of one camera's ``(keep, exclude)`` shapes."""
    keep, exclude = roi
    mask = np.full((height, width), 0 if keep is not None else 1, np.uint8)
    if keep is not None:
        _paint(mask, keep, 1)
    _paint(mask, exclude, 0)
    return mask > 0


def apply_roi(image: np.ndarray, mask: np.ndarray, plate: np.ndarray) -> np.ndarray:
    """Return ``image`` with the plate's pixels outside ``mask`` (same sizes)."""
    image = np.asarray(image)
    m = mask[..., None] if image.ndim == 3 else mask
    return np.where(m, image, plate).astype(image.dtype)


def median_difference(image: np.ndarray, plate: np.ndarray, threshold: float) -> np.ndarray:
    """
    Return the pixels whose colour lies more than ``threshold`` from the plate's (bool (H, W)).

    The simple baseline the density model is measured against: the Euclidean distance in 8-bit
    RGB (or grey) units to a per-pixel median plate, thresholded, with no clean-up.
    """
    d = np.asarray(image, np.float32) - np.asarray(plate, np.float32)
    dist2 = (d * d).sum(axis=-1) if d.ndim == 3 else d * d
    return dist2 > float(threshold) ** 2
