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
Agreement between cameras: the silhouettes' visual hull, projected back into each view.

No ROS here. The capture volume is cut into voxels; a voxel is in the hull when its centre
projects inside the silhouette of every camera that carves (a voxel that a carving camera does not
see is carved away). Projecting the hull back into a camera gives the silhouette the other views
agree on. A camera's own silhouette always holds the projection of the full hull, so the fairer cue
is the **leave-one-out** hull, carved by the other cameras only: its projection's IoU with the
camera's silhouette is high when the silhouette shows what the other views show, and drops for
foreground that only this camera sees (noise, shadows, reflections: false positives) and for the
person's parts this camera misses (holes: false negatives). Three views over-estimate the body
(the hull is a superset of it), so even perfect silhouettes score below 1; the score compares
silhouette methods on the same frames, it is not an absolute accuracy.

Cameras are rectified pinhole :class:`silpose_ros.core.cameras.Camera` objects at the
silhouettes' resolution. Voxel centres are projected once (:class:`HullGrid`); per frame, only
look-ups remain. The voxel is chosen so that it covers at most ``footprint`` pixels in every
view, so a projected solid has no holes between the voxel centres.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np


def auto_voxel(cameras, lower, upper, footprint: float = 0.9, smallest: float = 0.005) -> float:
    """Return the voxel edge (m) spanning at most ``footprint`` px where it is nearest a camera."""
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    corners = np.array([[x, y, z] for x in (lower[0], upper[0]) for y in (lower[1], upper[1])
                        for z in (lower[2], upper[2])])
    best = np.inf
    for cam in cameras:
        z = cam.world_to_camera(corners)[:, 2]
        near = max(float(z.min()), 0.3)  # a volume reaching the camera: 30 cm is near enough
        f = float(max(cam.K[0, 0], cam.K[1, 1]))
        best = min(best, footprint * near / f)
    return float(max(smallest, best))


@dataclass
class HullGrid:
    """The voxel centres of a capture volume and each camera's pixel index of every centre."""

    lower: np.ndarray
    upper: np.ndarray
    voxel: float
    shape: tuple[int, int, int]
    index: list[np.ndarray]  # per camera (N,) int: v * width + u; width * height: not seen
    sizes: list[tuple[int, int]]  # per camera (height, width)

    @classmethod
    def build(cls, cameras: Sequence, lower, upper, voxel: float | None = None,
              max_voxels: int = 20_000_000) -> 'HullGrid':
        lower, upper = np.asarray(lower, float), np.asarray(upper, float)
        if voxel is None:
            voxel = auto_voxel(cameras, lower, upper)
        shape = tuple(int(max(1, np.ceil((b - a) / voxel))) for a, b in zip(lower, upper))
        n = int(np.prod(shape))
        if n > max_voxels:
            raise ValueError(
                f'a {voxel * 100:.2f} cm voxel cuts the capture volume into {n} voxels (at most '
                f'{max_voxels}); give a larger voxel'
            )
        axes = [a + (np.arange(k) + 0.5) * voxel for a, k in zip(lower, shape)]
        index = [np.full(n, c.width * c.height, np.int32) for c in cameras]
        chunk = 1_000_000
        flat = np.arange(n)
        for s in range(0, n, chunk):
            i, j, k = np.unravel_index(flat[s:s + chunk], shape)
            pts = np.stack([axes[0][i], axes[1][j], axes[2][k]], axis=1)
            for c, cam in enumerate(cameras):
                uv, z = cam.project(pts)
                u = np.floor(uv[:, 0] + 0.5)
                v = np.floor(uv[:, 1] + 0.5)
                ok = (z > 0.05) & (u >= 0) & (u < cam.width) & (v >= 0) & (v < cam.height)
                index[c][s:s + chunk][ok] = (v[ok] * cam.width + u[ok]).astype(np.int32)
        return cls(lower, upper, float(voxel), shape, index,
                   [(int(c.height), int(c.width)) for c in cameras])

    def inside(self, c: int, mask: np.ndarray) -> np.ndarray:
        """Return which voxels camera ``c``'s silhouette holds (bool (N,))."""
        flat = np.asarray(mask, bool).ravel()
        if flat.size != self.sizes[c][0] * self.sizes[c][1]:
            raise ValueError(f'camera {c}: silhouette is {np.shape(mask)}, the grid was built '
                             f'for {self.sizes[c]}')
        return np.append(flat, False)[self.index[c]]  # the last slot: not seen

    def project(self, c: int, voxels: np.ndarray) -> np.ndarray:
        """Return the pixels of camera ``c`` that the kept ``voxels`` (bool (N,)) project onto."""
        h, w = self.sizes[c]
        hit = np.zeros(h * w + 1, bool)  # the last slot: not seen
        hit[self.index[c][voxels]] = True
        return hit[:-1].reshape(h, w)


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """Return |a and b| / |a or b| (nan when both are empty)."""
    a, b = np.asarray(a, bool), np.asarray(b, bool)
    union = int(np.count_nonzero(a | b))
    return float(np.count_nonzero(a & b)) / union if union else float('nan')


@dataclass
class CameraAgreement:
    """How one camera's silhouette agrees with the others' (one frame)."""

    silhouette_px: int
    loo_iou: float  # IoU with the projection of the hull carved by the other cameras
    loo_px: int  # pixels of that projection
    explained: float  # fraction of the silhouette that the full hull's projection covers


def hull_agreement(grid: HullGrid, masks: Sequence[np.ndarray]) -> list[CameraAgreement]:
    """Return the agreement of every camera's silhouette with the others' (one frame)."""
    inside = [grid.inside(c, m) for c, m in enumerate(masks)]
    n = len(inside)
    count = np.zeros(inside[0].size, np.uint8)
    for s in inside:
        count += s
    near = np.flatnonzero(count >= n - 1)  # the only voxels a hull of n - 1 cameras can hold
    full = np.zeros(count.size, bool)
    full[near[count[near] == n]] = True
    out = []
    for c, m in enumerate(masks):
        others = np.zeros(count.size, bool)
        keep = near[(count[near] - inside[c][near]) == n - 1]
        others[keep] = True
        loo = grid.project(c, others)
        m = np.asarray(m, bool)
        k = int(np.count_nonzero(m))
        covered = int(np.count_nonzero(grid.project(c, full) & m))
        out.append(CameraAgreement(k, iou(loo, m), int(np.count_nonzero(loo)),
                                   covered / k if k else float('nan')))
    return out
