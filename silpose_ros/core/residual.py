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
The silhouette residual (the paper's Eq. 1) and its picture.

Plain numpy: this is the reference the fast evaluator (:mod:`silpose_ros.core.evaluator`) is tested
against, and what figures and the residual-image topic use.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np


# Fig. 1(d) of the paper: black background, light grey overlap, and two darker tones for the two
# kinds of disagreement. Colour makes the two kinds easy to tell apart in RViz and in figures.
COLOR_BACKGROUND = (0, 0, 0)
COLOR_OVERLAP = (200, 200, 200)
COLOR_OBSERVED_ONLY = (230, 60, 40)  # the person is there, the avatar is not: red
COLOR_RENDERED_ONLY = (40, 110, 230)  # the avatar is there, the person is not: blue


def _as_masks(masks, what: str) -> list[np.ndarray]:
    if isinstance(masks, np.ndarray) and masks.ndim == 2:
        masks = [masks]
    out = []
    for i, m in enumerate(masks):
        a = np.asarray(m)
        if a.ndim != 2:
            raise ValueError(f'{what}[{i}]: expected a 2-D (H, W) mask, got shape {a.shape}')
        out.append(a != 0)
    return out


def _pair(observed, rendered) -> tuple[list[np.ndarray], list[np.ndarray]]:
    r = _as_masks(observed, 'observed')
    s = _as_masks(rendered, 'rendered')
    if len(r) != len(s):
        raise ValueError(
            f'observed has {len(r)} camera masks but rendered has {len(s)}; expected the same '
            'number'
        )
    for i, (a, b) in enumerate(zip(r, s)):
        if a.shape != b.shape:
            raise ValueError(
                f'camera {i}: observed mask is {a.shape} but rendered mask is {b.shape}; '
                f'expected equal shapes'
            )
    return r, s


def silhouette_counts(observed, rendered) -> tuple[int, int, int]:
    """Pooled pixel counts over all cameras: (|r|, |s|, |r AND s|)."""
    r, s = _pair(observed, rendered)
    nr = sum(int(a.sum()) for a in r)
    ns = sum(int(b.sum()) for b in s)
    nrs = sum(int(np.count_nonzero(a & b)) for a, b in zip(r, s))
    return nr, ns, nrs


def residual_from_counts(nr, ns, nrs):
    """
    ``|r XOR s| / |r OR s|`` from the pooled counts; 0 where the union is empty.

    Works on scalars and arrays.
    """
    nr, ns, nrs = (np.asarray(v, dtype=np.float64) for v in (nr, ns, nrs))
    union = nr + ns - nrs
    xor = union - nrs
    with np.errstate(divide='ignore', invalid='ignore'):
        res = np.where(union > 0, xor / np.where(union > 0, union, 1.0), 0.0)
    return float(res) if res.ndim == 0 else res


def silhouette_residual(observed: Sequence[np.ndarray], rendered: Sequence[np.ndarray]) -> float:
    """
    Return the silhouette residual between observed silhouettes r and rendered.

    (synthesized) silhouettes s.

    ``residual = |r XOR s| / (|r XOR s| + |r AND s|) = |r XOR s| / |r OR s| = 1 - IoU``, where each
    count is summed over all cameras first (pooled) and only then divided. Returns 0.0 when the
    union is empty (nothing observed and nothing rendered: nothing to disagree about).

    This is our reading of the paper's Eq. 1, whose extracted text is garbled (both sums print as
    ``r·s == 0`` and ``r·s == 1``). Taking the numerator as the pixels where exactly one of r, s is
    set and the denominator as that plus the overlap matches the text ("minimized to maximize the
    overlapping area") and the magnitudes of the paper's Table 1 (0.09-0.28); see DESIGN.md, "What
    the paper leaves open".

    ``observed`` and ``rendered`` are lists (one entry per camera) of (H, W) masks, any dtype,
    non-zero = set.
    """
    return residual_from_counts(*silhouette_counts(observed, rendered))


def residual_image(observed: np.ndarray, rendered: np.ndarray) -> np.ndarray:
    """
    One camera's residual picture, (H, W, 3) uint8 RGB, like the paper's Fig. 1(d).

    Background black, overlap light grey, observed-but-not-rendered red, rendered-but-not-observed
    blue.
    """
    (r,), (s,) = _pair([observed], [rendered])
    img = np.zeros(r.shape + (3,), dtype=np.uint8)
    img[r & s] = COLOR_OVERLAP
    img[r & ~s] = COLOR_OBSERVED_ONLY
    img[s & ~r] = COLOR_RENDERED_ONLY
    return img


def tile(images: Sequence[np.ndarray], gap: int = 2, gap_value: int = 255) -> np.ndarray:
    """
    Put the cameras' images side by side, left to right.

    They are separated by ``gap`` columns of ``gap_value``.

    Images of different heights are padded at the bottom with black; 2-D masks become 0/255 grey
    levels and are promoted to RGB when any image is RGB, so masks and residual images can share
    one strip.
    """
    if len(images) == 0:
        raise ValueError('tile: expected at least one image, got none')
    imgs = []
    for i, im in enumerate(images):
        a = np.asarray(im)
        if a.dtype == bool:
            a = a.astype(np.uint8) * 255
        if a.ndim not in (2, 3) or (a.ndim == 3 and a.shape[2] != 3):
            raise ValueError(f'tile: image {i} must be (H, W) or (H, W, 3), got shape {a.shape}')
        imgs.append(a.astype(np.uint8, copy=False))
    rgb = any(a.ndim == 3 for a in imgs)
    if rgb:
        imgs = [a if a.ndim == 3 else np.repeat(a[:, :, None], 3, axis=2) for a in imgs]
    h = max(a.shape[0] for a in imgs)
    w = sum(a.shape[1] for a in imgs) + gap * (len(imgs) - 1)
    out = np.zeros((h, w) + ((3,) if rgb else ()), dtype=np.uint8)
    x = 0
    for i, a in enumerate(imgs):
        out[: a.shape[0], x:x + a.shape[1]] = a
        x += a.shape[1]
        if i < len(imgs) - 1 and gap:
            out[:, x:x + gap] = gap_value
            x += gap
    return out
