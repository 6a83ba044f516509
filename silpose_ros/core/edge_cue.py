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
A second image cue beside the silhouettes: the distance of the body parts' outlines to image edges.

Silhouettes cannot place an arm in front of the trunk: wherever the arm lies inside the trunk's
silhouette, Eq. 1 does not change. The colour image still shows the arm there (skin or sleeve
against the shirt). This module turns each camera's colour image into an **edge distance map** at
the working resolution, and scores poses by the mean of that map over the outlines of their
body parts (a chamfer distance, as in Gall et al.'s silhouettes-plus-edges annealing):

- :func:`edge_distance_map`: the image, area-downscaled to the working resolution and rectified
  there like the silhouette; Canny per colour channel (an edge in any channel counts); only the
  edges inside the silhouette dilated by ``dilate_px``; then the distance to the nearest of them,
  clipped at ``clip_px`` and scaled to [0, 1] (0 on an edge, 1 at ``clip_px`` or further).
- :class:`EdgeTerm`: per pose, the mean of the maps at both ends of every part's covered
  interval in every row of every camera, the very intervals the silhouette evaluator rasterises
  (``evaluator_kernels._camera_rows``, imported, not copied). 1 when no part is in view.

The maps travel as mono8 (:func:`to_mono8`, 0..255) between camera_sync and the estimator.
"""

from typing import Sequence

from numba import get_num_threads, njit, prange
import numpy as np
from silpose_ros.core.evaluator_kernels import (
    _camera_rows, _fk, camera_arrays, kernel_scratch, model_arrays)

# Defaults of the map: pixels at the working resolution.
CLIP_PX = 3.0
DILATE_PX = 2
CANNY_LOW = 20
CANNY_HIGH = 60


def edge_distance_map(image: np.ndarray, silhouette: np.ndarray, camera=None, size=None,
                      clip_px: float = CLIP_PX, dilate_px: int = DILATE_PX,
                      low: int = CANNY_LOW, high: int = CANNY_HIGH) -> np.ndarray:
    """
    Return one camera's edge distance map, float32 (H, W) in [0, 1].

    ``image``: the raw camera image (H0, W0[, 3]), area-downscaled to the map's size and then
    rectified there with ``camera``'s maps (``RawCalibration.maps_at``) when a camera is given,
    as camera_sync rectifies the masks (no pass at the camera's resolution; an image already at
    the map's size is only rectified). ``silhouette``: the working-resolution mask (non-zero =
    person). ``size`` (W, H): the map's resolution (default the silhouette's); the silhouette is
    scaled to it (nearest) and ``clip_px`` and ``dilate_px`` are pixels of the map. No edge
    inside: all ones.
    """
    import cv2

    if not clip_px > 0:
        raise ValueError(f'clip_px must be > 0, got {clip_px}')
    sil = np.asarray(silhouette) != 0
    w, h = (sil.shape[1], sil.shape[0]) if size is None else (int(size[0]), int(size[1]))
    if sil.shape != (h, w):
        sil = cv2.resize(sil.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST) > 0
    img = np.asarray(image)
    if img.dtype != np.uint8:
        img = np.clip(img, 0, 255).astype(np.uint8)
    if img.shape[:2] != (h, w):
        inter = cv2.INTER_AREA if img.shape[1] > w else cv2.INTER_LINEAR
        img = cv2.resize(img, (w, h), interpolation=inter)
    raw = None if camera is None else camera.raw
    if raw is not None and not raw.is_identity():
        img = cv2.remap(img, *raw.maps_at(w, h), cv2.INTER_LINEAR)
    chans = [img] if img.ndim == 2 else [img[..., c] for c in range(img.shape[2])]
    edges = np.zeros((h, w), dtype=bool)
    for ch in chans:
        edges |= cv2.Canny(np.ascontiguousarray(ch), low, high, L2gradient=True) > 0
    if dilate_px > 0:
        k = 2 * int(dilate_px) + 1
        inside = cv2.dilate(sil.astype(np.uint8), np.ones((k, k), np.uint8)) > 0
    else:
        inside = sil
    edges &= inside
    if not edges.any():
        return np.ones((h, w), dtype=np.float32)
    dist = cv2.distanceTransform(np.where(edges, 0, 255).astype(np.uint8), cv2.DIST_L2, 3)
    return (np.minimum(dist, clip_px) / clip_px).astype(np.float32)


def edge_maps(cameras, frames, silhouettes, map_fn=map, **options) -> list:
    """
    Return one set's edge distance maps, in camera order (None where the image or mask is None).

    ``frames``: the decoded raw images, ``silhouettes`` the set's working-resolution masks; each
    map as :func:`edge_distance_map` with that camera (what process-bag, process-video and
    camera_sync give the estimator when ``edge_weight`` > 0). ``map_fn`` may be a thread pool's
    map (OpenCV releases the GIL).
    """
    def one(args):
        cam, f, s = args
        return None if f is None or s is None else edge_distance_map(f, s, cam, **options)

    return list(map_fn(one, zip(cameras, frames, silhouettes)))


def to_mono8(dist: np.ndarray) -> np.ndarray:
    """Return a [0, 1] distance map as uint8 0..255 (the ``edges/<camera>`` images)."""
    return np.round(np.clip(dist, 0.0, 1.0) * 255.0).astype(np.uint8)


def from_mono8(image: np.ndarray) -> np.ndarray:
    """Return a mono8 distance map as float32 in [0, 1]."""
    return np.asarray(image, dtype=np.float32) / 255.0


def pack_maps(maps: Sequence[np.ndarray], dims: np.ndarray) -> np.ndarray:
    """Return per-camera maps as one (C, Hmax, Wmax) float64 array; each camera's size checked."""
    if len(maps) != len(dims):
        raise ValueError(f'expected {len(dims)} edge maps (one per camera), got {len(maps)}')
    out = np.ones((len(dims), int(dims[:, 1].max()), int(dims[:, 0].max())))
    for i, (m, (w, h)) in enumerate(zip(maps, dims)):
        a = np.asarray(m)
        if a.shape != (h, w):
            raise ValueError(f'edge map {i} must be {h}x{w} (H x W), got shape {a.shape}')
        out[i, :h, :w] = from_mono8(a) if a.dtype == np.uint8 else a
    return out


@njit(cache=True, nogil=True)
def _edge_range(Q, lo, hi, jint, jflt, plink, pflt, rad, cams, dims, dist, out):
    Rl, pl, cen, buf, fl, fr = kernel_scratch(jint, plink, dist.shape[1])
    for i in range(lo, hi):
        # a non-finite pose projects nowhere (the rasterisation refuses non-finite discs)
        _fk(Q[i], jint, jflt, plink, pflt, Rl, pl, cen)
        total = 0.0
        count = 0
        for c in range(cams.shape[0]):
            y0, y1 = _camera_rows(cen, rad, cams[c], dims[c, 0], dims[c, 1], buf, fl, fr)
            for iy in range(y0, y1 + 1):
                for j in range(1, buf[iy, 0] + 1):
                    total += dist[c, iy, buf[iy, j] >> 32] + dist[c, iy, buf[iy, j] & 0xFFFFFFFF]
                    count += 2
                buf[iy, 0] = 0
        out[i] = total / count if count > 0 else 1.0


@njit(cache=True, parallel=True, nogil=True)
def _edge_batch(Q, jint, jflt, plink, pflt, rad, cams, dims, dist, out, nchunks):
    n = Q.shape[0]
    for c in prange(nchunks):
        _edge_range(Q, c * n // nchunks, (c + 1) * n // nchunks, jint, jflt, plink, pflt, rad,
                    cams, dims, dist, out)


class EdgeTerm:
    """
    The edge term of one set: the maps packed with the cameras at the maps' own resolution.

    ``evaluator``: the silhouette evaluator in use (its model and rig); ``maps``: one edge
    distance map per camera of its rig (float [0, 1] or mono8), any size of the cameras' aspect
    (each camera is scaled to its map, as :meth:`Camera.scaled`). The term is the mean of the
    maps over all samples: both ends of every part's covered interval in every row of every
    camera.
    """

    def __init__(self, evaluator, maps: Sequence[np.ndarray]):
        cams = evaluator.rig.cameras
        if len(maps) != len(cams):
            raise ValueError(f'expected {len(cams)} edge maps (one per camera), got {len(maps)}')
        scaled = [c.scaled(np.shape(m)[1], np.shape(m)[0]) for c, m in zip(cams, maps)]
        self._cams, self._dims = camera_arrays(scaled)
        self._dist = pack_maps(maps, self._dims)
        self._model = tuple(model_arrays(evaluator.model).values())
        # as many pieces as the evaluator may use threads (1 beside other evaluators, --jobs)
        self._chunks = int(evaluator.threads or get_num_threads())

    def __call__(self, poses: np.ndarray) -> np.ndarray:
        """Return the edge term (N,) in [0, 1] of poses (N, D); NaN for a non-finite pose."""
        Q = np.ascontiguousarray(np.atleast_2d(np.asarray(poses, dtype=np.float64)))
        out = np.empty(Q.shape[0])
        _edge_batch(Q, *self._model, self._cams, self._dims, self._dist, out,
                    max(1, min(self._chunks, Q.shape[0])))
        out[~np.isfinite(Q).all(axis=1)] = np.nan
        return out
