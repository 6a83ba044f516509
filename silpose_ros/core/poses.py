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
Plausible human poses for simulations: seeded, varied, standing on the floor, visible to the rig.

Poses are drawn from a few everyday activities (standing with arms anywhere, walking strides,
reaching, crouching, bending, one-leg balance), at a random place of the capture volume and a
random heading. The root height follows from the legs so that the lowest point of the body touches
the floor (z = 0).
"""

from __future__ import annotations

import numpy as np
from silpose_ros.core.avatar import AvatarModel
from silpose_ros.core.cameras import Rig


ACTIVITIES = ('stand', 'walk', 'reach', 'crouch', 'bend', 'balance')


def on_floor(model: AvatarModel, poses: np.ndarray, centers=None) -> np.ndarray:
    """
    Set root_z of each pose so that the lowest point of the body touches the floor.

    ``centers(poses) -> (N, P, 2, 3)`` sphere centres, default ``model.forward``; the estimator's
    posture search passes the compiled kinematics
    (:func:`silpose_ros.core.evaluator_kernels.forward_centers`), which is much cheaper.
    """
    q = np.atleast_2d(np.array(poses, float))
    iz = model.index('root_z')
    q[:, iz] = 0.0
    c = model.forward(q).centers if centers is None else centers(q)
    bottom = (c[..., 2] - model.radii[None]).reshape(len(q), -1).min(axis=1)
    q[:, iz] = -bottom
    return q


def fully_visible(
    model: AvatarModel, rig: Rig, poses: np.ndarray, margin: float = 2.0
) -> np.ndarray:
    """
    Which poses lie entirely inside every camera's image.

    (each capsule sphere with its projected radius).
    """
    kin = model.forward(poses)
    ok = np.ones(len(kin.centers), bool)
    for cam in rig:
        uv, z = cam.project(kin.centers)
        with np.errstate(divide='ignore', invalid='ignore'):
            r = cam.K[0, 0] * kin.radii[None] / z
        inside = (
            (z > 0.1)
            & (uv[..., 0] - r >= margin)
            & (uv[..., 0] + r <= cam.width - 1 - margin)
            & (uv[..., 1] - r >= margin)
            & (uv[..., 1] + r <= cam.height - 1 - margin)
        )
        ok &= inside.reshape(len(ok), -1).all(axis=1)
    return ok


def _activity(model: AvatarModel, kind: str, rng: np.random.Generator) -> dict[str, float]:
    u = rng.uniform
    arms = {}
    for side in ('left', 'right'):
        arms[f'{side}_shoulder_pitch'] = u(-0.6, 2.2)
        arms[f'{side}_shoulder_roll'] = u(0.0, 1.8)
        arms[f'{side}_shoulder_yaw'] = u(-0.8, 0.8)
        arms[f'{side}_elbow'] = u(0.0, 2.0)
    q = {
        'spine_pitch': u(-0.1, 0.25),
        'spine_roll': u(-0.15, 0.15),
        'spine_yaw': u(-0.3, 0.3),
        'neck_pitch': u(-0.3, 0.4),
        **arms,
    }
    legs = {f'{s}_{j}': 0.0 for s in ('left', 'right') for j in ('hip_pitch', 'hip_roll', 'knee')}
    for s in ('left', 'right'):
        legs[f'{s}_hip_roll'] = u(0.0, 0.25)
        legs[f'{s}_knee'] = u(0.0, 0.3)
        legs[f'{s}_hip_pitch'] = u(-0.1, 0.3)
    if kind == 'walk':
        a = u(0.3, 0.6)
        front, back = ('left', 'right') if rng.random() < 0.5 else ('right', 'left')
        legs.update(
            {
                f'{front}_hip_pitch': a,
                f'{back}_hip_pitch': -a * u(0.3, 0.7),
                f'{front}_knee': u(0.0, 0.3),
                f'{back}_knee': u(0.2, 0.9),
            }
        )
        q.update(
            {
                f'{front}_shoulder_pitch': -a * u(0.3, 1.0),
                f'{back}_shoulder_pitch': a * u(0.3, 1.0),
                'left_shoulder_roll': u(0.05, 0.3),
                'right_shoulder_roll': u(0.05, 0.3),
            }
        )
    elif kind == 'reach':
        side = 'left' if rng.random() < 0.5 else 'right'
        q.update(
            {
                f'{side}_shoulder_pitch': u(1.2, 2.8),
                f'{side}_elbow': u(0.0, 0.5),
                'spine_pitch': u(0.0, 0.4),
            }
        )
    elif kind == 'crouch':
        h, k = u(0.7, 1.5), u(1.0, 2.0)
        for s in ('left', 'right'):
            legs.update(
                {
                    f'{s}_hip_pitch': h + u(-0.1, 0.1),
                    f'{s}_knee': k + u(-0.1, 0.1),
                    f'{s}_hip_roll': u(0.05, 0.4),
                }
            )
        q['spine_pitch'] = u(0.3, 0.9)
    elif kind == 'bend':
        q['spine_pitch'] = u(0.6, 1.15)
        q['neck_pitch'] = u(-0.5, 0.1)
    elif kind == 'balance':
        side = 'left' if rng.random() < 0.5 else 'right'
        legs.update(
            {
                f'{side}_hip_pitch': u(0.3, 1.5),
                f'{side}_knee': u(0.5, 1.8),
                f'{side}_hip_roll': u(0.0, 0.6),
            }
        )
        q.update({'left_shoulder_roll': u(0.8, 1.6), 'right_shoulder_roll': u(0.8, 1.6)})
    q.update(legs)
    return q


def sample_poses(
    model: AvatarModel, rig: Rig, n: int, seed: int = 0, area=(1.5, 0.75)
) -> np.ndarray:
    """
    Return n plausible poses (N, D), each fully visible in every camera of ``rig``.

    Deterministic for a seed.

    ``area`` is the half-extent (x, y) in metres of the floor region, around the capture volume's
    centre, where the person stands.
    """
    rng = np.random.default_rng(seed)
    cx, cy = rig.volume.center[:2]
    out = []
    tries = 0
    while len(out) < n:
        tries += 1
        if tries > 200 * n:
            raise RuntimeError(
                f'could not place {n} fully visible poses in the rig {rig.source}; '
                f"placed {len(out)} (is area={area} inside every camera's view?)"
            )
        kind = ACTIVITIES[len(out) % len(ACTIVITIES)]
        values = _activity(model, kind, rng)
        values.update(
            root_x=cx + rng.uniform(-area[0], area[0]),
            root_y=cy + rng.uniform(-area[1], area[1]),
            root_yaw=rng.uniform(-np.pi, np.pi),
        )
        q = model.clip(on_floor(model, model.pose(**values)))
        if fully_visible(model, rig, q)[0]:
            out.append(q[0])
    return np.array(out)
