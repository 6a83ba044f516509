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
Anatomical keypoints and bodies of other proportions, posed by real motion capture.

No ROS here. The accuracy benchmark on bodies that are not the avatar (``silpose bench --motion``)
compares the same 12 anatomical points on both sides:

- ``head``: the centre of the skull. Avatar: the centre of the larger sphere of its ``head`` part.
  Truth: the centre of the body's head ellipsoid.
- ``left_shoulder``, ``right_shoulder``: the shoulder (glenohumeral) joint centres. Avatar: the
  origins of its ``*_upper_arm`` links.
- ``left_elbow``, ``right_elbow``: the elbow joint centres. Avatar: the origins of ``*_forearm``.
- ``left_wrist``, ``right_wrist``: the wrist joint centres. Avatar: the end of its ``*_hand`` part
  nearer the elbow, where the forearm part ends and the hand begins (not the avatar's own
  ``*_hand`` keypoint, which lies in the palm).
- ``pelvis``: the midpoint of the two hip joint centres. Avatar: the midpoint of the ``*_thigh``
  link origins.
- ``left_knee``, ``right_knee``: the knee joint centres. Avatar: the origins of ``*_shin``.
- ``left_ankle``, ``right_ankle``: the ankle joint centres. Avatar: the end of its ``*_shin`` part
  away from the knee.

A body (:class:`BodyShape`) is a set of segment lengths and girths. It is posed by a motion source
(named joint positions per frame, e.g. from a BVH clip: :func:`source_from_bvh`): every bone keeps
the source's direction and takes the body's own length, so the body moves as the mocap actor did
with its own proportions. The root follows the source's pelvis, its travel scaled by the ratio of
leg lengths, its height such that the feet stand on the floor where the source's did.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

KEYPOINTS = ('head', 'left_shoulder', 'right_shoulder', 'left_elbow', 'right_elbow', 'left_wrist',
             'right_wrist', 'pelvis', 'left_knee', 'right_knee', 'left_ankle', 'right_ankle')
SEGMENTS = ('thigh', 'shin', 'upper_arm', 'forearm', 'trunk', 'neck_head', 'shoulder_width',
            'hip_width')
SIDES = ('left', 'right')

# Motion source points (each (F, 3), world, metres). The ``*_end`` points and ``neck`` only give
# directions.
SOURCE_POINTS = ('left_hip', 'right_hip', 'left_knee', 'right_knee', 'left_ankle', 'right_ankle',
                 'left_toe', 'right_toe', 'spine', 'left_shoulder', 'right_shoulder', 'left_elbow',
                 'right_elbow', 'left_wrist', 'right_wrist', 'left_hand_end', 'right_hand_end',
                 'neck', 'head', 'head_end')

# BVH joint names per skeleton; None: the skeleton has no such joint (a direction is then
# continued).
_CMU_131 = {
    'left_hip': 'LeftHip', 'left_knee': 'LeftKnee', 'left_ankle': 'LeftAnkle',
    'left_toe': 'LeftToe',
    'left_shoulder': 'LeftShoulder', 'left_elbow': 'LeftElbow', 'left_wrist': 'LeftWrist',
    'left_hand_end': 'LFingers', 'spine': 'Chest', 'neck': 'Neck', 'head': 'Head',
    'head_end': 'Head_end',
}
_BANDAI = {
    'left_hip': 'UpperLeg_L', 'left_knee': 'LowerLeg_L', 'left_ankle': 'Foot_L',
    'left_toe': 'Toes_L',
    'left_shoulder': 'UpperArm_L', 'left_elbow': 'LowerArm_L', 'left_wrist': 'Hand_L',
    'left_hand_end': None, 'spine': 'Spine', 'neck': 'Neck', 'head': 'Head', 'head_end': None,
}


def _mirror(names: dict, left: str, right: str) -> dict:
    out = dict(names)
    for k, v in names.items():
        if k.startswith('left_'):
            out['right_' + k[5:]] = None if v is None else v.replace(left, right)
    return out


SKELETONS = {
    'cmu131': _mirror(_CMU_131, 'Left', 'Right') | {'right_hand_end': 'RFingers'},
    'bandai': _mirror(_BANDAI, '_L', '_R'),
}


class AnatomyError(ValueError):
    """A motion source or model that lacks what the anatomical keypoints need."""


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-12)


def _orthogonal(v: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Return ``v`` without its component along the unit ``axis``, normalised."""
    return _unit(v - np.sum(v * axis, axis=-1, keepdims=True) * axis)


# ----------------------------------------------------------------------------------------------
# the avatar
def _part(model, name: str):
    for p in model.parts:
        if p.name == name:
            return p
    raise AnatomyError(f'{model.source}: the anatomical keypoints need a part named {name!r}')


def _link_point(kin, link: str, point) -> np.ndarray:
    return kin.link_positions[link] + kin.link_rotations[link] @ np.asarray(point, float)


def avatar_keypoints(model, poses) -> np.ndarray:
    """Return the avatar's 12 anatomical keypoints (``KEYPOINTS``), (N, 12, 3), of (N, D) poses."""
    kin = model.forward(poses)
    pos = kin.link_positions
    out = {}
    head = _part(model, 'head')
    big = head.a if head.a[3] >= head.b[3] else head.b
    out['head'] = _link_point(kin, head.link, big[:3])
    for side in SIDES:
        out[f'{side}_shoulder'] = pos[f'{side}_upper_arm']
        out[f'{side}_elbow'] = pos[f'{side}_forearm']
        out[f'{side}_knee'] = pos[f'{side}_shin']
        hand = _part(model, f'{side}_hand')
        ends = sorted((hand.a, hand.b), key=lambda e: np.linalg.norm(e[:3]))
        out[f'{side}_wrist'] = _link_point(kin, hand.link, ends[0][:3])
        shin = _part(model, f'{side}_shin')
        ends = sorted((shin.a, shin.b), key=lambda e: np.linalg.norm(e[:3]))
        out[f'{side}_ankle'] = _link_point(kin, shin.link, ends[1][:3])
    out['pelvis'] = 0.5 * (pos['left_thigh'] + pos['right_thigh'])
    return np.stack([out[k] for k in KEYPOINTS], axis=1)


def fit_pose_to_keypoints(model, start, keypoints, iterations: int = 30) -> np.ndarray:
    """
    Return the pose, within the joint limits, whose keypoints come nearest ``keypoints``.

    Levenberg-Marquardt on the 12 anatomical keypoints (``KEYPOINTS``, (12, 3) m) from ``start``
    (D,), with a forward-difference Jacobian; a step is kept only when it brings the keypoints
    nearer, so the result is never further off than ``start``. The nearest the avatar can come
    to a measured pose: what its joints would be if the search found the truth.
    """
    q = model.clip(np.asarray(start, dtype=float)).copy()
    target = np.asarray(keypoints, dtype=float).ravel()
    h, damping = 1e-5, 1e-3
    r = avatar_keypoints(model, q[None]).ravel() - target
    for _ in range(iterations):
        probes = np.repeat(q[None], q.size + 1, axis=0)
        probes[1:] += h * np.eye(q.size)
        kp = avatar_keypoints(model, probes).reshape(q.size + 1, -1)
        J = (kp[1:] - kp[0]).T / h
        step = np.linalg.solve(J.T @ J + damping * np.eye(q.size), -J.T @ r)
        trial = model.clip(q + step)
        r_trial = avatar_keypoints(model, trial[None]).ravel() - target
        if r_trial @ r_trial < r @ r:
            q, r, damping = trial, r_trial, max(damping / 3, 1e-6)
            if np.abs(step).max() < 1e-6:
                break
        else:
            damping *= 10
    return q


def segment_lengths(points: dict) -> dict:
    """
    Return the segment lengths (m, ``SEGMENTS``) of one straight pose.

    ``points``: name -> (3,) with the 12 keypoints plus ``left_hip`` and ``right_hip`` (the joint
    centres). Limbs are the mean of both sides; ``trunk`` runs from the pelvis centre to the
    midpoint of the shoulders, ``neck_head`` from there to the head centre.
    """
    def d(a, b):
        return float(np.linalg.norm(np.asarray(points[a]) - np.asarray(points[b])))

    def both(a, b):
        return 0.5 * (d(f'left_{a}', f'left_{b}') + d(f'right_{a}', f'right_{b}'))

    mid = 0.5 * (np.asarray(points['left_shoulder']) + np.asarray(points['right_shoulder']))
    return {
        'thigh': both('hip', 'knee'), 'shin': both('knee', 'ankle'),
        'upper_arm': both('shoulder', 'elbow'), 'forearm': both('elbow', 'wrist'),
        'trunk': float(np.linalg.norm(mid - points['pelvis'])),
        'neck_head': float(np.linalg.norm(np.asarray(points['head']) - mid)),
        'shoulder_width': d('left_shoulder', 'right_shoulder'),
        'hip_width': d('left_hip', 'right_hip'),
    }


def avatar_segments(model) -> dict:
    """Return the avatar's segment lengths (m) in its straight pose (every joint at 0)."""
    q = np.zeros((1, model.dof))
    kp = avatar_keypoints(model, q)[0]
    points = dict(zip(KEYPOINTS, kp))
    kin = model.forward(q)
    for side in SIDES:
        points[f'{side}_hip'] = kin.link_positions[f'{side}_thigh'][0]
    return segment_lengths(points)


def source_from_avatar(model, poses) -> dict:
    """Return a motion source that is the avatar itself: joint centres and part ends, (F, 3)."""
    kin = model.forward(poses)
    pos = kin.link_positions
    src = {'spine': pos['torso'], 'head': pos['head']}
    head = _part(model, 'head')
    big = head.a if head.a[3] >= head.b[3] else head.b
    src['head_end'] = _link_point(kin, head.link, big[:3])
    src['neck'] = pos['torso']
    for side in SIDES:
        src[f'{side}_hip'] = pos[f'{side}_thigh']
        src[f'{side}_knee'] = pos[f'{side}_shin']
        src[f'{side}_shoulder'] = pos[f'{side}_upper_arm']
        src[f'{side}_elbow'] = pos[f'{side}_forearm']
        hand = _part(model, f'{side}_hand')
        src[f'{side}_wrist'] = _link_point(kin, hand.link, hand.a[:3])
        src[f'{side}_hand_end'] = _link_point(kin, hand.link, hand.b[:3])
        shin = _part(model, f'{side}_shin')
        src[f'{side}_ankle'] = _link_point(kin, shin.link, shin.b[:3])
        foot = _part(model, f'{side}_foot')
        src[f'{side}_toe'] = _link_point(kin, foot.link, foot.b[:3])
    return src


def avatar_body(model, name: str = 'avatar') -> 'BodyShape':
    """Return the body whose keypoints coincide with the avatar's in every pose."""
    kin = model.forward(np.zeros((1, model.dof)))
    pos = kin.link_positions

    def dist(a, b):
        return float(np.linalg.norm(pos[a][0] - pos[b][0]))

    head = _part(model, 'head')
    big = head.a if head.a[3] >= head.b[3] else head.b
    shoulders = 0.5 * (pos['left_upper_arm'][0] + pos['right_upper_arm'][0])
    pelvis = 0.5 * (pos['left_thigh'][0] + pos['right_thigh'][0])
    seg = avatar_segments(model)
    lengths = {
        'thigh': seg['thigh'], 'shin': seg['shin'], 'upper_arm': seg['upper_arm'],
        'forearm': seg['forearm'],
        'shoulder_width': seg['shoulder_width'], 'hip_width': seg['hip_width'],
        'trunk_lower': float(np.linalg.norm(pos['torso'][0] - pelvis)),
        'trunk_upper': float(np.linalg.norm(shoulders - pos['torso'][0])),
        'neck': float(np.linalg.norm(pos['head'][0] - shoulders)),
        'head_up': float(np.linalg.norm(big[:3])), 'head_forward': 0.0,
    }
    return replace(CANONICAL, name=name, lengths={**CANONICAL.lengths, **lengths}, scale=1.0)


# ----------------------------------------------------------------------------------------------
# bodies Lengths (m) of a body of about 1.74 m at scale 1. Where the avatar has the same segment,
# the avatar's own length at its nominal 1.75 m; so a body's factors are its deviation from the
# avatar's proportions.
_CANONICAL_LENGTHS = {
    'ankle_height': 0.07, 'thigh': 0.43, 'shin': 0.43, 'foot': 0.25, 'heel': 0.05,
    'trunk_lower': 0.19, 'trunk_upper': 0.315, 'neck': 0.10, 'head_up': 0.09, 'head_forward': 0.02,
    'head_top': 0.115, 'upper_arm': 0.325, 'forearm': 0.255, 'hand': 0.19,
    'shoulder_width': 0.35, 'hip_width': 0.18,
}
# Which length a segment factor scales (the lengths not named keep factor 1 times the body's
# scale).
FACTOR_OF = {'thigh': 'leg', 'shin': 'leg', 'trunk_lower': 'trunk', 'trunk_upper': 'trunk',
             'upper_arm': 'upper_arm', 'forearm': 'forearm', 'shoulder_width': 'shoulder_width',
             'hip_width': 'hip_width', 'neck': 'neck_head', 'head_up': 'neck_head',
             'head_top': 'neck_head',
             'hand': 'hand', 'foot': 'foot', 'heel': 'foot'}


@dataclass(frozen=True)
class BodyShape:
    """
    A person's proportions and surface girths.

    ``lengths`` at scale 1 (see ``_CANONICAL_LENGTHS``), times ``scale``; ``girth`` multiplies
    every radius of the surface, ``head`` the head's size; ``clothing`` names a palette of the
    renderer.
    """

    name: str
    lengths: dict = field(default_factory=lambda: dict(_CANONICAL_LENGTHS))
    scale: float = 1.0
    girth: float = 1.0
    head: float = 1.0
    clothing: str = 'default'

    def length(self, name: str) -> float:
        return self.lengths[name] * self.scale

    @property
    def stature(self) -> float:
        """Return the standing height (m): ankle, leg, trunk, neck and head, stacked straight."""
        return sum(self.length(k) for k in ('ankle_height', 'thigh', 'shin', 'trunk_lower',
                                            'trunk_upper', 'neck', 'head_up', 'head_top'))

    def segments(self) -> dict:
        """Return the segment lengths (m, ``SEGMENTS``) in the straight pose."""
        return {
            'thigh': self.length('thigh'), 'shin': self.length('shin'),
            'upper_arm': self.length('upper_arm'), 'forearm': self.length('forearm'),
            'trunk': self.length('trunk_lower') + self.length('trunk_upper'),
            'neck_head': float(np.hypot(self.length('neck') + self.length('head_up'),
                                        self.length('head_forward'))),
            'shoulder_width': self.length('shoulder_width'), 'hip_width': self.length('hip_width'),
        }


CANONICAL = BodyShape('canonical')


def make_body(name: str, stature: float, factors: dict | None = None, girth: float = 1.0,
              head: float = 1.0, clothing: str = 'default') -> BodyShape:
    """Return a body of ``stature`` m: the canonical segments times ``factors`` (per group)."""
    factors = factors or {}
    unknown = set(factors) - set(FACTOR_OF.values())
    if unknown:
        known = sorted(set(FACTOR_OF.values()))
        raise AnatomyError(f'unknown body factors {sorted(unknown)}; known: {known}')
    lengths = {k: v * factors.get(FACTOR_OF.get(k, ''), 1.0)
               for k, v in _CANONICAL_LENGTHS.items()}
    body = BodyShape(name, lengths, 1.0, girth, head, clothing)
    return replace(body, scale=stature / body.stature)


# ----------------------------------------------------------------------------------------------
# posing
@dataclass
class PosedBody:
    """A body's skeleton over F frames: named joint positions (F, 3) and per-segment axes."""

    body: BodyShape
    points: dict  # joints, pelvis, spine, neck_base, head_base, head
    axes: dict  # unit vectors (F, 3): pelvis_left, chest_left, chest_forward, head_up, ...

    @property
    def frames(self) -> int:
        return len(self.points['pelvis'])

    def keypoints(self) -> np.ndarray:
        """Return the 12 anatomical keypoints of every frame, (F, 12, 3)."""
        return np.stack([self.points[k] for k in KEYPOINTS], axis=1)


def source_leg_length(source: dict) -> float:
    """Return the source's mean thigh plus shin length, over frames and sides."""
    total = 0.0
    for side in SIDES:
        total += np.linalg.norm(source[f'{side}_knee'] - source[f'{side}_hip'], axis=-1).mean()
        total += np.linalg.norm(source[f'{side}_ankle'] - source[f'{side}_knee'], axis=-1).mean()
    return float(total / 2)


def _end_direction(source: dict, end: str, base: str, before: str) -> np.ndarray:
    """Return the direction base -> end, or before -> base where there is no distinct end."""
    cont = _unit(source[base] - source[before])
    if source.get(end) is None:
        return cont
    d = source[end] - source[base]
    ok = np.linalg.norm(d, axis=-1, keepdims=True) > 1e-3
    return np.where(ok, _unit(d), cont)


def _flexion_side(upper: np.ndarray, lower: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """
    Return a limb's side axis: its flexion axis where bent, the body's ``reference`` where not.

    Where the joint is straight its flexion axis is undefined; the weight of the flexion axis grows
    with the sine of the bend and is full from 30 degrees on, so the axis turns smoothly.
    """
    axis = np.cross(upper, lower)
    s = np.linalg.norm(axis, axis=-1, keepdims=True)
    axis = axis / np.maximum(s, 1e-12)
    axis = np.where(np.sum(axis * reference, axis=-1, keepdims=True) < 0, -axis, axis)
    w = np.clip(s / 0.5, 0.0, 1.0)
    return _orthogonal(w * axis + (1.0 - w) * reference, upper)


def pose_body(body: BodyShape, source: dict, root=None) -> PosedBody:
    """
    Pose ``body`` by ``source``: the source's bone directions with the body's lengths.

    ``root``: (F, 3) pelvis centres to use; by default the source's own (no scaling: the avatar
    check).
    """
    L = body.length
    missing = [k for k in SOURCE_POINTS if k not in source and not k.endswith('_end')]
    if missing:
        raise AnatomyError(f'the motion source lacks {", ".join(missing)}')
    hips_src = 0.5 * (source['left_hip'] + source['right_hip'])
    shoulders_src = 0.5 * (source['left_shoulder'] + source['right_shoulder'])
    pelvis = hips_src if root is None else np.asarray(root, float)
    pts, axes = {'pelvis': pelvis}, {}
    pelvis_left = _unit(source['left_hip'] - source['right_hip'])
    spine = pelvis + L('trunk_lower') * _unit(source['spine'] - hips_src)
    neck_base = spine + L('trunk_upper') * _unit(shoulders_src - source['spine'])
    chest_left = _unit(source['left_shoulder'] - source['right_shoulder'])
    chest_up = _orthogonal(neck_base - spine, chest_left)
    pelvis_up = _orthogonal(spine - pelvis, pelvis_left)
    axes.update(pelvis_left=pelvis_left, pelvis_up=pelvis_up,
                pelvis_forward=np.cross(pelvis_left, pelvis_up),
                chest_left=chest_left, chest_up=chest_up,
                chest_forward=np.cross(chest_left, chest_up))
    pts.update(spine=spine, neck_base=neck_base)
    for side, sign in (('left', 0.5), ('right', -0.5)):
        hip = pelvis + sign * L('hip_width') * pelvis_left
        thigh = _unit(source[f'{side}_knee'] - source[f'{side}_hip'])
        shin = _unit(source[f'{side}_ankle'] - source[f'{side}_knee'])
        knee = hip + L('thigh') * thigh
        ankle = knee + L('shin') * shin
        foot = _orthogonal(source[f'{side}_toe'] - source[f'{side}_ankle'], shin)
        shoulder = neck_base + sign * L('shoulder_width') * chest_left
        upper = _unit(source[f'{side}_elbow'] - source[f'{side}_shoulder'])
        fore = _unit(source[f'{side}_wrist'] - source[f'{side}_elbow'])
        elbow = shoulder + L('upper_arm') * upper
        wrist = elbow + L('forearm') * fore
        hand = _end_direction(source, f'{side}_hand_end', f'{side}_wrist', f'{side}_elbow')
        pts.update({f'{side}_hip': hip, f'{side}_knee': knee, f'{side}_ankle': ankle,
                    f'{side}_shoulder': shoulder, f'{side}_elbow': elbow, f'{side}_wrist': wrist})
        axes.update({f'{side}_thigh': thigh, f'{side}_shin': shin, f'{side}_foot': foot,
                     f'{side}_upper_arm': upper, f'{side}_forearm': fore, f'{side}_hand': hand,
                     f'{side}_leg_side': _flexion_side(thigh, shin, pelvis_left),
                     f'{side}_arm_side': _flexion_side(upper, fore, chest_left)})
    head_base = neck_base + L('neck') * _unit(source['head'] - shoulders_src)
    head_up = _end_direction(source, 'head_end', 'head', 'neck')
    head_forward = _orthogonal(axes['chest_forward'], head_up)
    head = head_base + L('head_up') * head_up + L('head_forward') * head_forward
    pts.update(head_base=head_base, head=head)
    axes.update(head_up=head_up, head_forward=head_forward,
                head_left=np.cross(head_up, head_forward))
    return PosedBody(body, pts, axes)


def retarget(body: BodyShape, source: dict, centre=None, heading: float = 0.0) -> PosedBody:
    """
    Pose ``body`` by a mocap ``source``, placed on the floor of the room.

    The pelvis travel is scaled by the ratio of the body's leg length to the source's, turned by
    ``heading`` about the vertical and centred on ``centre`` (x, y; default the origin) by its
    mean. Its height is set per frame: where the source's lower ankle is lowest, the body's stands
    at its own ankle height; above that it rises by the source's rise, scaled the same way.
    """
    ratio = (body.length('thigh') + body.length('shin')) / source_leg_length(source)
    hips = 0.5 * (source['left_hip'] + source['right_hip'])
    c, s = np.cos(heading), np.sin(heading)
    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    turned = {k: (None if v is None else (v - hips.mean(axis=0) * [1, 1, 0]) @ turn.T)
              for k, v in source.items()}
    hips_t = 0.5 * (turned['left_hip'] + turned['right_hip'])
    root = hips_t * [ratio, ratio, 0.0]
    if centre is not None:
        root[:, :2] += np.asarray(centre, float)[:2]
    posed = pose_body(body, turned, root)
    low_src = np.minimum(turned['left_ankle'][:, 2], turned['right_ankle'][:, 2])
    low_body = np.minimum(posed.points['left_ankle'][:, 2], posed.points['right_ankle'][:, 2])
    # The source's lowest ankle over the frames is its foot on the floor: the body's stands at its
    # own ankle height there, and rises by the scaled amount above it (a hop stays a hop).
    target = body.length('ankle_height') + ratio * (low_src - low_src.min())
    lift = (target - low_body)[:, None] * [0.0, 0.0, 1.0]
    posed.points = {k: v + lift for k, v in posed.points.items()}
    return posed


def source_from_bvh(bvh, scale: float, skeleton: str | None = None, frames=None) -> dict:
    """Return a BVH clip's motion source: world positions (F, 3) per ``SOURCE_POINTS`` name."""
    names = set(bvh.names)
    if skeleton is None:
        for key, mapping in SKELETONS.items():
            if all(v in names for v in mapping.values() if v is not None):
                skeleton = key
                break
        else:
            raise AnatomyError(f'{bvh.source}: no known skeleton ({", ".join(SKELETONS)}) matches '
                               'its joints')
    mapping = SKELETONS[skeleton]
    pos, _ = bvh.forward(frames, scale=scale)
    return {k: (None if v is None else pos[:, bvh.index(v)]) for k, v in mapping.items()}
