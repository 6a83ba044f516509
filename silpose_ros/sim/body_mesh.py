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
The surface of a benchmark body: a triangle mesh that is not the avatar's capsules.

No GL here (numpy only); ``silpose_ros.sim.mesh_render`` draws it. Every segment is a tube of
elliptical cross-sections whose radii follow a profile along the segment (a thigh thickest near the
hip, a calf bulge, a flat forearm and palm), closed by rounded ends. The trunk is one tube through
pelvis, waist, chest and shoulders, its sections turning from the pelvis's frame to the chest's;
the head is an ellipsoid with a jaw; each foot a flattened tube from heel to toes. Radii are metres
of a 1.74 m person, times the body's scale and girth. The topology is fixed per body, so a frame is
one (V, 3) array of vertex positions.
"""
from __future__ import annotations

import numpy as np

from silpose_ros.core.anatomy import BodyShape, PosedBody, SIDES

# Clothing palettes (sRGB 0..1): shirt, trousers, skin, shoes.
PALETTES = {
    'default': ((0.72, 0.12, 0.10), (0.10, 0.16, 0.40), (0.86, 0.62, 0.48), (0.07, 0.07, 0.08)),
    'green': ((0.16, 0.45, 0.22), (0.22, 0.20, 0.18), (0.62, 0.45, 0.34), (0.85, 0.85, 0.82)),
    'yellow': ((0.85, 0.70, 0.15), (0.30, 0.30, 0.34), (0.90, 0.72, 0.60), (0.25, 0.14, 0.08)),
    'purple': ((0.42, 0.20, 0.55), (0.08, 0.08, 0.10), (0.45, 0.30, 0.22), (0.70, 0.10, 0.10)),
    'teal': ((0.10, 0.50, 0.55), (0.50, 0.36, 0.24), (0.80, 0.58, 0.46), (0.12, 0.12, 0.30)),
}
SEGMENTS_AROUND = 20
# A rounded end: (axial offset, radius) as fractions of the end radius.
_CAP = ((0.9, 0.44), (0.6, 0.8))

# (profile along the segment: (fraction, radius m), radius factor along u, along v)
_THIGH = (((0.0, 0.088), (0.2, 0.083), (0.6, 0.066), (1.0, 0.050)), 1.0, 0.92)
_SHIN = (((0.0, 0.050), (0.3, 0.056), (0.7, 0.040), (1.0, 0.032)), 1.0, 0.9)
_UPPER_ARM = (((0.0, 0.052), (0.3, 0.049), (0.7, 0.042), (1.0, 0.036)), 0.88, 1.0)
_FOREARM = (((0.0, 0.040), (0.25, 0.043), (0.7, 0.032), (1.0, 0.026)), 0.72, 1.0)
_HAND = (((0.0, 0.030), (0.35, 0.046), (0.7, 0.043), (1.0, 0.020)), 0.35, 1.0)
_FOOT = (((0.0, 0.036), (0.35, 0.042), (0.75, 0.046), (1.0, 0.030)), 0.65, 1.0)
_NECK = (((0.0, 0.058), (1.0, 0.050)), 1.0, 0.95)
# Trunk stations: (where, lateral half-width m, depth half-width m); where = (point, along,
# fraction).
_TRUNK = (
    ('pelvis', 'pelvis_up', -0.09, 0.140, 0.095),
    ('pelvis', 'pelvis_up', 0.0, None, 0.110),  # lateral: half the hip width plus a thigh
    ('pelvis', 'pelvis_up', 0.09, 0.150, 0.105),
    ('spine', None, 0.0, 0.135, 0.100),
    ('spine', 'chest', 0.4, 0.150, 0.112),
    ('spine', 'chest', 0.75, 0.160, 0.118),
    ('neck_base', None, 0.0, None, 0.090),  # lateral: half the shoulder width plus a deltoid
    ('neck_base', 'chest_up', 0.035, 0.090, 0.065),
)


def _unit(v):
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _orthogonal(v, axis):
    return _unit(v - np.sum(v * axis, axis=-1, keepdims=True) * axis)


def tube_triangles(stations: int, around: int = SEGMENTS_AROUND) -> np.ndarray:
    """Return a closed tube's triangles (T, 3): rings of ``around`` vertices and 2 poles."""
    S, K = around, stations
    i = np.arange(S)
    j = (i + 1) % S
    tris = [np.column_stack([np.zeros(S, int), 1 + j, 1 + i])]
    for k in range(K - 1):
        lo, hi = 1 + k * S, 1 + (k + 1) * S
        tris.append(np.column_stack([lo + i, lo + j, hi + j]))
        tris.append(np.column_stack([lo + i, hi + j, hi + i]))
    top = 1 + K * S
    last = 1 + (K - 1) * S
    tris.append(np.column_stack([last + i, last + j, np.full(S, top)]))
    return np.concatenate(tris)


def tube_vertices(centres, u, v, a, b, pole_a, pole_b,
                  around: int = SEGMENTS_AROUND) -> np.ndarray:
    """
    Return the vertices (F, K * around + 2, 3) of a tube of elliptical rings.

    ``centres``, ``u``, ``v``: (F, K, 3) ring centres and unit section axes; ``a``, ``b``: (K,) or
    (F, K) semi-axes along ``u`` and ``v``; ``pole_a``, ``pole_b``: (F, 3) the closing points
    before the first ring and after the last.
    """
    theta = 2.0 * np.pi * np.arange(around) / around
    a = np.broadcast_to(a, centres.shape[:2])[..., None, None]
    b = np.broadcast_to(b, centres.shape[:2])[..., None, None]
    ring = (centres[:, :, None] + a * np.cos(theta)[:, None] * u[:, :, None]
            + b * np.sin(theta)[:, None] * v[:, :, None])
    f = centres.shape[0]
    return np.concatenate([pole_a[:, None], ring.reshape(f, -1, 3), pole_b[:, None]], axis=1)


def _limb_stations(profile):
    """Return (axial fraction or end offset, radius) stations: rounded ends around the profile."""
    r0, r1 = profile[0][1], profile[-1][1]
    before = [(0.0, -off * r0, rad * r0) for off, rad in _CAP]
    after = [(1.0, off * r1, rad * r1) for off, rad in reversed(_CAP)]
    return before + [(t, 0.0, r) for t, r in profile] + after


def limb_vertices(start, end, side, spec, size: float) -> np.ndarray:
    """Return a limb's vertices (F, V, 3) from ``start`` to ``end``, turned by ``side``."""
    profile, fu, fv = spec
    stations = _limb_stations(profile)
    d = end - start
    length = np.linalg.norm(d, axis=-1, keepdims=True)
    d = d / np.maximum(length, 1e-12)
    u = _orthogonal(side, d)
    v = np.cross(d, u)
    frac = np.array([s[0] for s in stations])
    off = np.array([s[1] for s in stations]) * size
    rad = np.array([s[2] for s in stations]) * size
    along = frac[None, :, None] * length[:, None] + off[None, :, None]
    centres = start[:, None] + along * d[:, None]
    k = len(stations)
    uu = np.repeat(u[:, None], k, axis=1)
    vv = np.repeat(v[:, None], k, axis=1)
    pole_a = start - rad[0] / 0.44 * d
    pole_b = end + rad[-1] / 0.44 * d
    return tube_vertices(centres, uu, vv, rad * fu, rad * fv, pole_a, pole_b)


def ellipsoid_vertices(centre, forward, left, up, semi, rings: int = 9) -> np.ndarray:
    """Return an ellipsoid's vertices; ``semi`` = its (forward, left, up) semi-axes."""
    phi = np.linspace(-0.5 * np.pi, 0.5 * np.pi, rings + 2)[1:-1]
    z = semi[2] * np.sin(phi)
    c = np.cos(phi)
    centres = centre[:, None] + z[None, :, None] * up[:, None]
    k = len(phi)
    uu = np.repeat(forward[:, None], k, axis=1)
    vv = np.repeat(left[:, None], k, axis=1)
    return tube_vertices(centres, uu, vv, semi[0] * c, semi[1] * c, centre - semi[2] * up,
                         centre + semi[2] * up)


class BodyMesh:
    """The triangle mesh of one body: fixed triangles and colours, vertices per posed frame."""

    def __init__(self, body: BodyShape):
        self.body = body
        shirt, trousers, skin, shoes = PALETTES[body.clothing]
        self._pieces = []  # (name, stations, colour)
        k_limb = lambda spec: len(_limb_stations(spec[0]))  # noqa: E731
        self._pieces.append(('trunk', len(_TRUNK), shirt))
        self._pieces.append(('neck', k_limb(_NECK), skin))
        self._pieces.append(('head', 9, skin))
        self._pieces.append(('jaw', 9, skin))
        for side in SIDES:
            self._pieces += [(f'{side}_thigh', k_limb(_THIGH), trousers),
                             (f'{side}_shin', k_limb(_SHIN), trousers),
                             (f'{side}_foot', k_limb(_FOOT), shoes),
                             (f'{side}_upper_arm', k_limb(_UPPER_ARM), shirt),
                             (f'{side}_forearm', k_limb(_FOREARM), skin),
                             (f'{side}_hand', k_limb(_HAND), skin)]
        tris, colours, n = [], [], 0
        for _, k, colour in self._pieces:
            count = k * SEGMENTS_AROUND + 2
            tris.append(tube_triangles(k) + n)
            colours.append(np.tile(colour, (count, 1)))
            n += count
        self.triangles = np.concatenate(tris).astype('u4')
        self.colors = np.concatenate(colours).astype('f4')
        self.vertex_count = n

    def vertices(self, posed: PosedBody) -> np.ndarray:
        """Return the vertex positions (F, V, 3) of every frame of ``posed``."""
        body = self.body
        g = body.scale * body.girth
        p, ax = posed.points, posed.axes
        out = {'trunk': self._trunk(posed, g)}
        out['neck'] = limb_vertices(p['neck_base'] - 0.02 * body.scale * ax['chest_up'],
                                    p['head_base'] + 0.03 * body.scale * ax['head_up'],
                                    ax['chest_left'],
                                    _NECK, g)
        h = body.scale * body.head
        out['head'] = ellipsoid_vertices(p['head'], ax['head_forward'], ax['head_left'],
                                         ax['head_up'],
                                         (0.10 * h, 0.08 * h, 0.115 * h))
        jaw = p['head'] + h * (0.04 * ax['head_forward'] - 0.075 * ax['head_up'])
        out['jaw'] = ellipsoid_vertices(jaw, ax['head_forward'], ax['head_left'], ax['head_up'],
                                        (0.06 * h, 0.055 * h, 0.045 * h))
        for side in SIDES:
            out[f'{side}_thigh'] = limb_vertices(p[f'{side}_hip'], p[f'{side}_knee'],
                                                 ax[f'{side}_leg_side'],
                                                 _THIGH, g)
            out[f'{side}_shin'] = limb_vertices(p[f'{side}_knee'], p[f'{side}_ankle'],
                                                ax[f'{side}_leg_side'],
                                                _SHIN, g)
            fwd, up = ax[f'{side}_foot'], -ax[f'{side}_shin']
            ankle, ah = p[f'{side}_ankle'], body.length('ankle_height')
            heel = ankle - body.length('heel') * fwd - 0.55 * ah * up
            toe = ankle + (body.length('foot') - body.length('heel')) * fwd - 0.7 * ah * up
            out[f'{side}_foot'] = limb_vertices(heel, toe, up, _FOOT, body.scale)
            arm = ax[f'{side}_arm_side']
            out[f'{side}_upper_arm'] = limb_vertices(p[f'{side}_shoulder'], p[f'{side}_elbow'],
                                                     arm,
                                                     _UPPER_ARM, g)
            out[f'{side}_forearm'] = limb_vertices(p[f'{side}_elbow'], p[f'{side}_wrist'], arm,
                                                   _FOREARM, g)
            tip = p[f'{side}_wrist'] + body.length('hand') * ax[f'{side}_hand']
            out[f'{side}_hand'] = limb_vertices(p[f'{side}_wrist'], tip, arm, _HAND, body.scale)
        return np.concatenate([out[name] for name, _, _ in self._pieces], axis=1)

    def _trunk(self, posed: PosedBody, g: float) -> np.ndarray:
        body, p, ax = self.body, posed.points, posed.axes
        lower = (ax['pelvis_left'], ax['pelvis_forward'], ax['pelvis_up'])
        upper = (ax['chest_left'], ax['chest_forward'], ax['chest_up'])
        mid = tuple(_unit(a + b) for a, b in zip(lower, upper))
        centres, us, vs, lat, dep = [], [], [], [], []
        for point, along, amount, half_width, depth in _TRUNK:
            if along == 'chest':
                c = p['spine'] + amount * (p['neck_base'] - p['spine'])
            elif along is not None:
                c = p[point] + amount * body.scale * ax[along]
            else:
                c = p[point]
            if point == 'pelvis':
                frame = lower
            else:
                frame = mid if point == 'spine' and along is None else upper
            centres.append(c)
            us.append(frame[0])
            vs.append(frame[1])
            if half_width is None:
                half_width = (0.5 * body.length('hip_width') + 0.085 * g if point == 'pelvis'
                              else 0.5 * body.length('shoulder_width') + 0.045 * g)
                lat.append(np.full(len(c), half_width))
            else:
                lat.append(np.full(len(c), half_width * g))
            dep.append(np.full(len(c), depth * g))
        centres = np.stack(centres, axis=1)
        bottom = centres[:, 0] - 0.05 * body.scale * ax['pelvis_up']
        top = centres[:, -1] + 0.02 * body.scale * ax['chest_up']
        return tube_vertices(centres, np.stack(us, axis=1), np.stack(vs, axis=1),
                             np.stack(lat, axis=1),
                             np.stack(dep, axis=1), bottom, top)


def vertex_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Return area-weighted vertex normals (V, 3) of one frame (the shader ignores their sign)."""
    v0, v1, v2 = (vertices[triangles[:, k]] for k in range(3))
    n = np.cross(v1 - v0, v2 - v0)
    out = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(out, triangles[:, k], n)
    return _unit(out)
