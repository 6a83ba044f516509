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
Read Biovision hierarchy (BVH) motion capture files and run their forward kinematics.

No ROS here. A BVH file holds a joint hierarchy (each joint's ``OFFSET`` from its parent and its
``CHANNELS``) and a ``MOTION`` block with one line of channel values per frame. What this module
assumes, where files differ:

- Rotation channels are Euler angles in degrees, applied in the order they are listed, each about
  the joint's own axis as rotated by the channels before it: ``Zrotation Xrotation Yrotation``
  gives ``R = Rz(a) @ Rx(b) @ Ry(c)``. A point of the child's frame maps to the parent's as ``t + R
  @ p``.
- Position channels, where a joint has them, give the joint's translation from its parent for those
  axes and replace the ``OFFSET`` (as Blender's importer reads them). Bandai Namco's files have six
  channels on every joint, whose position values repeat the offsets; CMU's have them on the root
  only, with a zero offset.
- ``End Site`` blocks become joints of their own, named ``<parent>_end``, with no channels.

:meth:`Bvh.forward` returns world positions and rotations of every joint, in metres (``scale``
converts the file's unit) and, by default, in REP 103's z-up frame: BVH's y-up axes (x, y, z) map
to (z, x, y), so a character facing +z with its left along +x ends up facing +x with its left along
+y.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

# (x, y, z) of a y-up BVH file -> (x, y, z) of REP 103: forward z -> x, left x -> y, up y -> z.
Y_UP_TO_Z_UP = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
_AXES = {'X': 0, 'Y': 1, 'Z': 2}


class BvhError(ValueError):
    """A BVH file that cannot be read; the message names the file and the line or field."""


@dataclass(frozen=True)
class BvhJoint:
    """One joint of the hierarchy (an ``End Site`` is a joint without channels)."""

    name: str
    parent: int  # index into Bvh.joints, -1 for the root
    offset: np.ndarray  # (3,) in the file's unit, parent frame
    channels: tuple[str, ...]  # e.g. ('Xposition', 'Yposition', 'Zposition', 'Zrotation', ...)
    first_channel: int  # column of its first channel in the motion block
    end_site: bool = False


@dataclass
class Bvh:
    """A parsed BVH file: joints in file order (parents first) and the motion block."""

    joints: tuple[BvhJoint, ...]
    frame_time: float
    motion: np.ndarray  # (frames, channels) as in the file
    source: str = '<bvh>'

    @property
    def frames(self) -> int:
        return int(self.motion.shape[0])

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    @property
    def names(self) -> list[str]:
        return [j.name for j in self.joints]

    def index(self, name: str) -> int:
        for i, j in enumerate(self.joints):
            if j.name == name:
                return i
        raise KeyError(f'{self.source}: no joint {name!r}; joints are {", ".join(self.names)}')

    def forward(self, frames=None, scale: float = 1.0, z_up: bool = True):
        """
        Return world positions (F, J, 3) and rotations (F, J, 3, 3) of every joint.

        ``frames``: indices or a slice of the motion block (all by default). ``scale``: metres per
        unit of the file (0.01 for centimetres). ``z_up``: convert BVH's y-up frame to REP 103's
        z-up frame.
        """
        values = self.motion[frames] if frames is not None else self.motion
        values = np.atleast_2d(values)
        n = values.shape[0]
        pos = np.empty((n, len(self.joints), 3))
        rot = np.empty((n, len(self.joints), 3, 3))
        for i, joint in enumerate(self.joints):
            t = np.broadcast_to(joint.offset, (n, 3)).copy()
            r = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
            for k, channel in enumerate(joint.channels):
                col = values[:, joint.first_channel + k]
                axis = _AXES[channel[0].upper()]
                if channel[1:].lower() == 'position':
                    t[:, axis] = col
                else:
                    r = r @ axis_rotation(axis, np.radians(col))
            if joint.parent < 0:
                pos[:, i] = t
                rot[:, i] = r
            else:
                rp = rot[:, joint.parent]
                pos[:, i] = pos[:, joint.parent] + np.einsum('nij,nj->ni', rp, t)
                rot[:, i] = rp @ r
        pos *= scale
        if z_up:
            a = Y_UP_TO_Z_UP
            pos = pos @ a.T
            rot = a @ rot @ a.T
        return pos, rot


def axis_rotation(axis: int, angles: np.ndarray) -> np.ndarray:
    """Return rotations (N, 3, 3) about coordinate axis 0, 1 or 2 by ``angles`` (N,), radians."""
    angles = np.asarray(angles, dtype=float)
    c, s = np.cos(angles), np.sin(angles)
    r = np.zeros(angles.shape + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r[..., axis, axis] = 1.0
    r[..., i, i] = c
    r[..., j, j] = c
    r[..., i, j] = -s
    r[..., j, i] = s
    return r


def _numbers(tokens, where):
    try:
        return [float(t) for t in tokens]
    except ValueError:
        raise BvhError(f'{where}: expected numbers, got {" ".join(tokens)!r}') from None


def parse_bvh(text: str, source: str = '<bvh>') -> Bvh:
    """Parse the text of a BVH file."""
    lines = text.splitlines()
    specs: list[dict] = []
    stack: list[int] = []
    pending = None
    n_channels = 0
    i = 0
    while i < len(lines):
        tokens = lines[i].split()
        where = f'{source}:{i + 1}'
        i += 1
        if not tokens or tokens[0] == 'HIERARCHY':
            continue
        key = tokens[0]
        if key in ('ROOT', 'JOINT', 'End'):
            if key != 'ROOT' and not stack:
                raise BvhError(f'{where}: {key} outside the ROOT')
            if key == 'End':
                name = specs[stack[-1]]['name'] + '_end'
            elif len(tokens) < 2:
                raise BvhError(f'{where}: {key} without a name')
            else:
                name = ' '.join(tokens[1:])
            pending = {'name': name, 'end': key == 'End', 'parent': stack[-1] if stack else -1,
                       'offset': None, 'channels': (), 'first': n_channels}
        elif key == '{':
            if pending is None:
                raise BvhError(f'{where}: an opening brace without a joint')
            stack.append(len(specs))
            specs.append(pending)
            pending = None
        elif key == 'OFFSET':
            values = _numbers(tokens[1:], where)
            if len(values) != 3 or not stack:
                raise BvhError(f'{where}: OFFSET needs 3 numbers inside a joint')
            specs[stack[-1]]['offset'] = np.array(values)
        elif key == 'CHANNELS':
            if not stack:
                raise BvhError(f'{where}: CHANNELS outside a joint')
            try:
                count = int(tokens[1])
            except (IndexError, ValueError):
                raise BvhError(f'{where}: CHANNELS needs a count') from None
            names = tuple(tokens[2:])
            if len(names) != count:
                raise BvhError(f'{where}: CHANNELS says {count} but lists {len(names)}')
            for c in names:
                if len(c) < 2 or c[0].upper() not in _AXES or c[1:].lower() not in ('position',
                                                                                    'rotation'):
                    raise BvhError(f'{where}: unknown channel {c!r}')
            specs[stack[-1]].update(channels=names, first=n_channels)
            n_channels += count
        elif key == '}':
            if not stack:
                raise BvhError(f'{where}: an unbalanced closing brace')
            stack.pop()
        elif key == 'MOTION':
            break
        else:
            raise BvhError(f'{where}: unexpected {key!r} in the hierarchy')
    if not specs:
        raise BvhError(f'{source}: no ROOT joint')
    if stack:
        raise BvhError(f'{source}: the hierarchy is not closed')
    joints = []
    for s in specs:
        if s['offset'] is None:
            raise BvhError(f'{source}: joint {s["name"]!r} has no OFFSET')
        joints.append(BvhJoint(s['name'], s['parent'], s['offset'], s['channels'], s['first'],
                               s['end']))
    frames, frame_time = None, None
    rows = []
    for k in range(i, len(lines)):
        tokens = lines[k].replace(':', ': ').split()
        if not tokens:
            continue
        where = f'{source}:{k + 1}'
        if tokens[0] == 'Frames:':
            frames = int(_numbers(tokens[1:2], where)[0])
        elif tokens[0] == 'Frame' and len(tokens) > 1 and tokens[1] == 'Time:':
            frame_time = _numbers(tokens[2:3], where)[0]
        else:
            values = _numbers(tokens, where)
            if len(values) != n_channels:
                raise BvhError(f'{where}: a frame has {len(values)} values, the hierarchy '
                               f'{n_channels} channels')
            rows.append(values)
    if frames is None or frame_time is None or frame_time <= 0:
        raise BvhError(f'{source}: MOTION needs "Frames:" and a positive "Frame Time:"')
    if len(rows) < frames:
        raise BvhError(f'{source}: "Frames: {frames}" but {len(rows)} frames follow')
    motion = np.array(rows[:frames], dtype=float).reshape(frames, n_channels)
    return Bvh(tuple(joints), float(frame_time), motion, source)


def load_bvh(path: str | Path) -> Bvh:
    """Read and parse a BVH file."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise BvhError(f'{p}: cannot read ({exc.strerror})') from None
    return parse_bvh(text, str(p))
