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
Triangle meshes of the avatar for :mod:`silpose_ros.sim.render`: a tapered capsule per part.

The geometry and the choice of tessellation are described in the render module's notes. No GL
here: the vertex shaders (``silpose_ros.sim.shaders``) place the templates from a pose's spheres.
"""

import math

import numpy as np
from silpose_ros.core.avatar import AvatarModel
from silpose_ros.core.cameras import Rig


def capsule_template(
    segments: int, rings_a: int, rings_b: int, inflate: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """
    Template of one tapered capsule.

    Vertices (V, 4) = (end 0|1, latitude fraction, longitude, inflate) and triangles (T, 3),
    counter-clockwise seen from outside.

    Latitude fraction s runs over cap a's span [-pi/2, alpha] (end 0) and cap b's [alpha, pi/2]
    (end 1); the last ring of cap a and the first ring of cap b both sit on the tangent circle, so
    the strip joining them is the tangent cone. The poles are single vertices (triangle fans).
    """
    S = int(segments)
    theta = 2.0 * np.pi * np.arange(S) / S
    rows = [np.array([[0.0, 0.0, 0.0, inflate]])]
    for j in range(1, rings_a + 1):
        rows.append(
            np.column_stack([np.zeros(S), np.full(S, j / rings_a), theta, np.full(S, inflate)])
        )
    for j in range(rings_b):
        rows.append(
            np.column_stack([np.ones(S), np.full(S, j / rings_b), theta, np.full(S, inflate)])
        )
    rows.append(np.array([[1.0, 1.0, 0.0, inflate]]))
    verts = np.concatenate(rows)
    nrings = rings_a + rings_b
    i = np.arange(S)
    i1 = (i + 1) % S
    ring = lambda k: 1 + k * S  # noqa: E731
    tris = [np.column_stack([np.zeros(S, int), ring(0) + i1, ring(0) + i])]
    for k in range(nrings - 1):
        lo, hi = ring(k), ring(k + 1)
        tris.append(np.column_stack([lo + i, lo + i1, hi + i1]))
        tris.append(np.column_stack([lo + i, hi + i1, hi + i]))
    top = len(verts) - 1
    last = ring(nrings - 1)
    tris.append(np.column_stack([last + i, last + i1, np.full(S, top)]))
    return verts.astype('f4'), np.concatenate(tris).astype('u4')


def _nearest_distance(rig: Rig) -> float:
    """
    Closest approach of any camera centre to the capture volume (m).

    Where parts look largest.
    """
    lo, hi = rig.volume.lower, rig.volume.upper
    d = min(float(np.linalg.norm(c.position - np.clip(c.position, lo, hi))) for c in rig.cameras)
    # A camera inside the volume could see a part arbitrarily close; 0.5 m bounds the mesh size
    # sensibly.
    return max(d, 0.5)


def tessellation(
    radius_a: float, radius_b: float, length: float, pixel_scale: float, max_error_px: float
) -> tuple[int, int, int, float]:
    """
    Return (segments, rings_a, rings_b, inflate) for one part.

    For a part whose 1 m looks like at most ``pixel_scale`` px.

    The longest chord of a quad of the latitude/longitude grid is its diagonal, about sqrt(2) *
    delta for an angular step delta; its sagitta rho * (1 - cos(delta / sqrt(2))) must stay below
    max_error_px at the largest projected radius rho.
    """
    rho = max(radius_a, radius_b) * pixel_scale
    ratio = min(max_error_px / max(rho, 1e-9), 1.0)
    delta = math.sqrt(2.0) * math.acos(1.0 - ratio)
    segments = int(min(max(math.ceil(2.0 * math.pi / delta / 4.0) * 4, 12), 192))
    delta = 2.0 * math.pi / segments
    sin_alpha = (
        (radius_a - radius_b) / length
        if length > 1e-12
        else math.copysign(1.0, radius_a - radius_b)
    )
    alpha = math.asin(min(max(sin_alpha, -1.0), 1.0))
    rings_a = max(2, math.ceil((alpha + math.pi / 2) / delta))
    rings_b = max(2, math.ceil((math.pi / 2 - alpha) / delta))
    # Vertices on the sphere put every chord inside it; moving them out by half the worst sagitta
    # centres the error.
    inflate = 2.0 / (1.0 + math.cos(delta / math.sqrt(2.0)))
    return segments, rings_a, rings_b, inflate


def avatar_mesh(model: AvatarModel, rig: Rig, max_error_px: float = 0.1):
    """
    All parts' templates in one vertex/index array.

    Returns (vertices (V, 4) f4, part index (V,) i4, triangles (T, 3) u4, per-part (first index,
    index count)).
    """
    pixel_scale = max(max(c.K[0, 0], c.K[1, 1]) for c in rig.cameras) / _nearest_distance(rig)
    # A sphere off the optical axis projects to an ellipse stretched by up to 1/cos(field angle);
    # 1.5 covers field angles up to 48 degrees.
    pixel_scale *= 1.5
    verts, parts, tris, ranges = [], [], [], []
    nv = nt = 0
    for p, part in enumerate(model.parts):
        length = float(np.linalg.norm(part.b[:3] - part.a[:3]))
        seg, ra, rb, inflate = tessellation(
            part.a[3], part.b[3], length, pixel_scale, max_error_px
        )
        v, t = capsule_template(seg, ra, rb, inflate)
        verts.append(v)
        parts.append(np.full(len(v), p, 'i4'))
        tris.append(t + nv)
        ranges.append((3 * nt, 3 * len(t)))
        nv += len(v)
        nt += len(t)
    return np.concatenate(verts), np.concatenate(parts), np.concatenate(tris), ranges
