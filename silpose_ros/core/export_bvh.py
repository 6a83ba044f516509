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
Write estimated motion as a Biovision hierarchy (BVH) file, for animation tools such as Blender.

No ROS here. The hierarchy is the avatar's, with the offsets of the model in use (a fitted body's
own lengths): consecutive joints of the avatar that sit at one point (a zero origin) and turn about
different axes make one BVH joint, named after the link they end in, so the 22 joints of the
built-in avatar become 11 BVH joints (``pelvis``, ``torso``, ``head``, the arms and the legs).
Every avatar joint is one channel, in the avatar's order: prismatic joints are position channels,
revolute ones rotation channels in degrees with the axis's sign folded in. BVH joints get three
rotation channels each (the root six), so that every reader takes them; a channel no avatar joint
drives is always 0. Leaf joints end in an ``End Site`` at the farthest point of their link's
keypoints and body parts (the top of the head, the hands, the toes).

Axes and units: y-up and centimetres, the usual BVH (and Blender's importer's) convention. REP
103's (x forward, y left, z up) map to BVH's (z, x, y): the character faces +z, its left is +x.
Import into Blender with Scale 0.01 for metres. :mod:`silpose_ros.core.bvh` reads the file back
with the inverse mapping, and its forward kinematics gives the avatar's joint positions.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from silpose_ros.core.export_motion import ExportError

CM_PER_M = 100.0
# BVH axis index of each REP 103 axis: x (forward) -> z, y (left) -> x, z (up) -> y.
BVH_AXIS = (2, 0, 1)
AXIS_NAMES = 'XYZ'


@dataclass
class Segment:
    """One BVH joint: a run of avatar joints at one point."""

    name: str
    parent: int  # index into the segment list, -1 for the root
    offset: np.ndarray  # (3,) BVH axes, m
    positions: list = field(default_factory=list)  # (bvh axis, avatar joint, sign)
    rotations: list = field(default_factory=list)  # (bvh axis, avatar joint, sign)
    end: np.ndarray | None = None  # End Site offset, BVH axes, m
    link: str = ''

    @property
    def channels(self) -> list[tuple[str, int, float]]:
        """Return (channel name, avatar joint or -1, sign), positions first (the root's six)."""
        out = []
        if self.parent < 0 or self.positions:
            given = {a: (j, s) for a, j, s in self.positions}
            out += [(f'{AXIS_NAMES[a]}position', *given.get(a, (-1, 1.0))) for a in range(3)]
        used = [a for a, _, _ in self.rotations]
        out += [(f'{AXIS_NAMES[a]}rotation', j, s) for a, j, s in self.rotations]
        out += [(f'{AXIS_NAMES[a]}rotation', -1, 1.0) for a in (2, 0, 1) if a not in used]
        return out


def _bvh_axis(joint) -> tuple[int, float]:
    k = int(np.argmax(np.abs(joint.axis)))
    if abs(abs(joint.axis[k]) - 1.0) > 1e-9:
        raise ExportError(f'joint {joint.name!r}: BVH channels turn about x, y or z only, and its '
                          f'axis is {joint.axis.tolist()}')
    return BVH_AXIS[k], float(np.sign(joint.axis[k]))


def _to_bvh(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return np.array([v[1], v[2], v[0]])


def skeleton(model) -> list[Segment]:
    """Return the BVH joints of ``model``, parents first."""
    children: dict[str, int] = {}
    for j in model.joints:
        children[j.parent] = children.get(j.parent, 0) + 1
    segs: list[Segment] = []
    ends: dict[str, int] = {}  # link -> the segment ending in it
    for i, j in enumerate(model.joints):
        axis, sign = _bvh_axis(j)
        k = ends.get(j.parent)
        cur = segs[k] if k is not None else None
        extend = (
            cur is not None and children[j.parent] == 1 and np.allclose(j.origin, 0.0)
            and (
                (j.type == 'prismatic' and not cur.rotations
                 and axis not in [a for a, _, _ in cur.positions])
                or (j.type == 'revolute' and axis not in [a for a, _, _ in cur.rotations])
            )
        )
        if extend:
            del ends[j.parent]
        else:
            if k is None and (j.parent != model.world_frame or segs):
                raise ExportError(f'joint {j.name!r}: BVH has one root, and its parent link '
                                  f'{j.parent!r} is not below the root joint')
            cur = Segment(j.child, -1 if k is None else k, _to_bvh(j.origin))
            segs.append(cur)
            k = len(segs) - 1
        (cur.positions if j.type == 'prismatic' else cur.rotations).append((axis, i, sign))
        cur.name = cur.link = j.child
        ends[j.child] = k
    parents = {s.parent for s in segs}
    for k, s in enumerate(segs):
        if k not in parents:
            s.end = _end_site(model, s.link)
    return segs


def _end_site(model, link: str) -> np.ndarray:
    points = [kp.point for kp in model.keypoints if kp.link == link]
    points += [p.b[:3] for p in model.parts if p.link == link]
    points += [p.a[:3] for p in model.parts if p.link == link]
    if not points:
        return _to_bvh(np.array([0.0, 0.0, 0.05]))
    return _to_bvh(max(points, key=lambda p: float(np.linalg.norm(p))))


def channel_values(model, segs: list[Segment], poses: np.ndarray) -> np.ndarray:
    """Return (F, channels) BVH values (cm, degrees) for (F, D) joint values (m, rad)."""
    q = np.atleast_2d(np.asarray(poses, dtype=float))
    cols = []
    for s in segs:
        for name, j, sign in s.channels:
            if name.endswith('position'):
                a = AXIS_NAMES.index(name[0])
                base = s.offset[a] * CM_PER_M
                cols.append(base + (sign * q[:, j] * CM_PER_M if j >= 0 else 0.0 * q[:, 0]))
            else:
                cols.append(np.degrees(sign * q[:, j]) if j >= 0 else 0.0 * q[:, 0])
    return np.stack(cols, axis=1)


def bvh_text(model, poses: np.ndarray, frame_time: float) -> str:
    """
    Return the BVH file of ``poses`` (F, D), one frame each ``frame_time`` seconds.

    Every row must hold an estimate (fill empty frames first, e.g. with ``export_motion.held``).
    """
    if not np.isfinite(poses).all():
        raise ExportError('BVH frames must all hold a pose (fill the empty ones first)')
    segs = skeleton(model)
    kids: dict[int, list[int]] = {}
    for k, s in enumerate(segs):
        kids.setdefault(s.parent, []).append(k)
    lines = ['HIERARCHY']

    def num(v):
        return ' '.join(f'{x * CM_PER_M:.6f}' for x in v)

    def write(k: int, depth: int) -> None:
        s, pad = segs[k], '  ' * depth
        lines.append(f'{pad}{"ROOT" if s.parent < 0 else "JOINT"} {s.name}')
        lines.append(f'{pad}{{')
        lines.append(f'{pad}  OFFSET {num(s.offset)}')
        chans = [c for c, _, _ in s.channels]
        lines.append(f'{pad}  CHANNELS {len(chans)} {" ".join(chans)}')
        for c in kids.get(k, []):
            write(c, depth + 1)
        if s.end is not None:
            lines.extend([f'{pad}  End Site', f'{pad}  {{', f'{pad}    OFFSET {num(s.end)}',
                          f'{pad}  }}'])
        lines.append(f'{pad}}}')

    write(0, 0)
    values = channel_values(model, segs, poses)
    lines += ['MOTION', f'Frames: {len(values)}', f'Frame Time: {frame_time:.8f}']
    lines += [' '.join(f'{v:.6f}' for v in row) for row in values]
    return '\n'.join(lines) + '\n'
