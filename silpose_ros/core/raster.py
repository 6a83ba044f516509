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
Pixel-exact CPU reference rasteriser of the avatar's tapered capsules.

numpy only, no OpenGL.

A tapered capsule is the convex hull of two spheres, which is the same solid as the union of the
spheres whose centre and radius are interpolated linearly between the two ends:
``c(t) = c1 + t (c2 - c1)``, ``r(t) = r1 + t (r2 - r1)``, ``t`` in [0, 1]. A pixel is covered iff
the ray from the optical centre through the pixel's centre (OpenCV convention: pixel (u, v) has its
centre at integer (u, v)) meets that solid, i.e. iff ``min_t g(t) <= 0`` with
``g(t) = dist(ray, c(t)) - r(t)``. ``g`` is convex in ``t`` (the distance of an affinely moving
point to a convex set is convex; ``r`` is affine), so its minimum over [0, 1] is either an end
point or the clipped stationary point, which has a closed form (see :func:`_line_cover`). That
makes the test exact, not an approximation of the projected outline; the fast evaluator's disc
approximation is measured against it.

This is the oracle for tests and the renderer for synthetic ground truth; it is far too slow for
the annealer (use :class:`silpose_ros.core.evaluator.SilhouetteEvaluator`).
"""

from __future__ import annotations

import numpy as np


# Parts closer to the camera plane than this (sphere surface to the plane z = 0, metres) are
# rendered with the slower half-line search, because for them a line through the optical centre may
# meet the solid behind the camera.
_FRONT_MARGIN = 1e-6


def _line_cover(C1, D, r1, dr, dirs):
    """
    Covered flags for unit ray directions ``dirs``.

    (M, 3) from the origin, for a solid wholly in front.

    Writes the perpendicular parts of ``c(t)`` relative to each ray as ``p1 + t q`` so that
    ``dist^2(t) = a t^2 + 2 b t + c``; setting the derivative of ``sqrt(dist^2) - r(t)`` to zero
    gives ``a (a - dr^2) t^2 + 2 b (a - dr^2) t + (b^2 - dr^2 c) = 0`` whose root with ``sign(a t +
    b) = sign(dr)`` is ``t* = (-b + dr sqrt((a c - b^2) / (a - dr^2))) / a``; when ``a <= dr^2``
    the function is monotone and an end point is the minimum.
    """
    s1 = dirs @ C1
    sd = dirs @ D
    p1 = C1[None, :] - s1[:, None] * dirs
    q = D[None, :] - sd[:, None] * dirs
    a = np.einsum('ij,ij->i', q, q)
    b = np.einsum('ij,ij->i', p1, q)
    c = np.einsum('ij,ij->i', p1, p1)

    def g(t):
        return np.sqrt(np.maximum(a * t * t + 2.0 * b * t + c, 0.0)) - (r1 + dr * t)

    best = np.minimum(g(0.0), g(1.0))
    k = a - dr * dr
    ok = k > 1e-18 * np.maximum(a, 1e-300)
    if np.any(ok):
        disc = np.maximum(a * c - b * b, 0.0)
        with np.errstate(divide='ignore', invalid='ignore'):
            ts = (-b + dr * np.sqrt(disc / np.where(ok, k, 1.0))) / np.where(ok, a, 1.0)
        ts = np.clip(np.where(ok, ts, 0.0), 0.0, 1.0)
        best = np.minimum(best, g(ts))
    return best <= 0.0


def _halfline_cover(C1, D, r1, dr, dirs, iterations=80):
    """
    Covered flags for rays (half-lines, s >= 0) when the solid reaches the camera plane.

    golden-section search of the convex ``dist(half-line, c(t)) - r(t)`` (the closed form of
    :func:`_line_cover` assumes the whole line, which would also count the part of the solid behind
    the camera).
    """

    def g(t):
        w = C1[None, :] + t[:, None] * D[None, :]
        s = np.einsum('ij,ij->i', w, dirs)
        perp = w - np.maximum(s, 0.0)[:, None] * dirs
        return np.sqrt(np.einsum('ij,ij->i', perp, perp)) - (r1 + dr * t)

    m = dirs.shape[0]
    lo, hi = np.zeros(m), np.ones(m)
    phi = (np.sqrt(5.0) - 1.0) / 2.0
    x1, x2 = hi - phi * (hi - lo), lo + phi * (hi - lo)
    f1, f2 = g(x1), g(x2)
    for _ in range(iterations):
        left = f1 < f2  # minimum lies in [lo, x2]
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        x1n = hi - phi * (hi - lo)
        x2n = lo + phi * (hi - lo)
        x1, x2 = x1n, x2n
        f1, f2 = g(x1), g(x2)
    best = np.minimum.reduce([g(np.zeros(m)), g(np.ones(m)), f1, f2])
    return best <= 0.0


def _part_box(cam, C, r):
    """
    Conservative pixel box (u0, u1, v0, v1), inclusive, of a solid wholly in front of the camera.

    The projection of the camera-frame cubes around both spheres contains the projection of their
    convex hull.
    """
    corners = []
    for c, rad in zip(C, r):
        for sx in (-1, 1):
            for sy in (-1, 1):
                for sz in (-1, 1):
                    corners.append(c + rad * np.array([sx, sy, sz]))
    P = np.array(corners)
    uvw = P @ cam.K.T
    u = uvw[:, 0] / uvw[:, 2]
    v = uvw[:, 1] / uvw[:, 2]
    u0 = max(int(np.ceil(u.min())), 0)
    u1 = min(int(np.floor(u.max())), cam.width - 1)
    v0 = max(int(np.ceil(v.min())), 0)
    v1 = min(int(np.floor(v.max())), cam.height - 1)
    return u0, u1, v0, v1


def render_masks(rig, centers: np.ndarray, radii: np.ndarray) -> list[np.ndarray]:
    """
    Exact silhouettes of tapered capsules.

    ``centers`` (P, 2, 3) world sphere centres, ``radii`` (P, 2).

    Returns one (H, W) bool mask per camera of ``rig`` (each camera at its own width x height).
    """
    centers = np.asarray(centers, dtype=np.float64)
    radii = np.asarray(radii, dtype=np.float64)
    if centers.ndim != 3 or centers.shape[1:] != (2, 3):
        raise ValueError(f'centers must have shape (P, 2, 3), got {centers.shape}')
    if radii.shape != centers.shape[:2]:
        raise ValueError(
            f'radii must have shape {centers.shape[:2]} (one per sphere), got {radii.shape}'
        )
    masks = []
    for cam in rig:
        mask = np.zeros((cam.height, cam.width), dtype=bool)
        Kinv = np.linalg.inv(cam.K)
        for k in range(centers.shape[0]):
            C = centers[k] @ cam.R.T + cam.t  # (2, 3) camera frame
            r = radii[k]
            in_front = bool(np.all(C[:, 2] - r > _FRONT_MARGIN))
            if in_front:
                u0, u1, v0, v1 = _part_box(cam, C, r)
            elif np.all(C[:, 2] + r <= 0.0):
                continue  # wholly behind the camera
            else:
                u0, u1, v0, v1 = 0, cam.width - 1, 0, cam.height - 1
            if u0 > u1 or v0 > v1:
                continue
            vv, uu = np.mgrid[v0:v1 + 1, u0:u1 + 1]
            pix = np.stack([uu.ravel(), vv.ravel(), np.ones(uu.size)], axis=1).astype(np.float64)
            dirs = pix @ Kinv.T
            dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
            cover = (_line_cover if in_front else _halfline_cover)(
                C[0], C[1] - C[0], r[0], r[1] - r[0], dirs
            )
            mask[v0:v1 + 1, u0:u1 + 1] |= cover.reshape(uu.shape)
        masks.append(mask)
    return masks


def render_pose(rig, model, pose) -> list[np.ndarray]:
    """Exact silhouettes of ``model`` at one pose (D,) in every camera of ``rig``."""
    q = np.asarray(pose, dtype=np.float64)
    if q.ndim != 1:
        raise ValueError(
            f'render_pose takes one pose of shape ({model.dof},), got shape {q.shape}'
        )
    kin = model.forward(q[None])
    return render_masks(rig, kin.centers[0], kin.radii)
