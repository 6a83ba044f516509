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
The articulated avatar.

joints, limits, tapered-capsule body parts and keypoints, from one data file.

No ROS here. The model file (``silpose_ros/data/avatar.yaml``) is the single source of the joint
names the estimator publishes in ``sensor_msgs/JointState`` and of the URDF that
robot_state_publisher and RViz use.

Forward kinematics is batched: ``AvatarModel.forward(poses)`` takes an ``(N, D)`` array of joint
values and returns world-frame capsule end points, radii and keypoints for all N poses at once.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
import math
from pathlib import Path
from typing import Sequence

import numpy as np
from silpose_ros.core.avatar_shape import (
    _expanded_names,
    _FlowDumper,
    _parse_shape,
    _rounded,
    _shape_entries,
    _shape_maps,
    _shaped_end,
    _substitute,
    HEIGHT_RANGE,
)
from silpose_ros.core.avatar_urdf import urdf_text
from silpose_ros.core.files import parse_yaml, read_yaml
import yaml


KEYPOINT_NAMES = (
    'head',
    'left_shoulder',
    'right_shoulder',
    'left_elbow',
    'right_elbow',
    'left_hand',
    'right_hand',
    'hip',
    'left_knee',
    'right_knee',
    'left_foot',
    'right_foot',
)


class AvatarError(ValueError):
    """A model file that cannot be used; the message names the file and the field."""


@dataclass(frozen=True)
class Joint:
    name: str
    type: str  # noqa: A003 (the URDF attribute's name) 'prismatic' | 'revolute'
    parent: str
    child: str
    origin: np.ndarray  # (3,)
    axis: np.ndarray  # (3,) unit
    lower: float
    upper: float
    default: float
    step: float


@dataclass(frozen=True)
class Part:
    name: str
    link: str
    a: np.ndarray  # (4,) x, y, z, radius
    b: np.ndarray


@dataclass(frozen=True)
class Keypoint:
    name: str
    link: str
    point: np.ndarray


@dataclass
class Kinematics:
    """World-frame geometry of N poses."""

    centers: np.ndarray  # (N, P, 2, 3) capsule sphere centres
    radii: np.ndarray  # (P, 2) sphere radii (pose independent)
    keypoints: np.ndarray  # (N, 12, 3)
    link_rotations: dict  # link -> (N, 3, 3)
    link_positions: dict  # link -> (N, 3)


def _rotation(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rodrigues rotation about a fixed unit axis for an array of angles: (N,) -> (N, 3, 3)."""
    x, y, z = axis
    c = np.cos(angles)
    s = np.sin(angles)
    C = 1.0 - c
    R = np.empty(angles.shape + (3, 3))
    R[..., 0, 0] = c + x * x * C
    R[..., 0, 1] = x * y * C - z * s
    R[..., 0, 2] = x * z * C + y * s
    R[..., 1, 0] = y * x * C + z * s
    R[..., 1, 1] = c + y * y * C
    R[..., 1, 2] = y * z * C - x * s
    R[..., 2, 0] = z * x * C - y * s
    R[..., 2, 1] = z * y * C + x * s
    R[..., 2, 2] = c + z * z * C
    return R


def _number(value, where, field):
    """Return ``value`` as a finite float; AvatarError names ``field`` otherwise."""
    try:
        number = float(value)
    except (TypeError, ValueError, OverflowError):
        raise AvatarError(f"{where}: field '{field}' must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise AvatarError(f"{where}: field '{field}' must be finite, got {value!r}")
    return number


def _text(value, where, field):
    """Return ``value``, a non-empty string; AvatarError names ``field`` otherwise."""
    if not isinstance(value, str) or not value:
        raise AvatarError(f"{where}: field '{field}' must be a name (text), got {value!r}")
    return value


def _mappings(value, where, field):
    """Return ``value``, a list of mappings; AvatarError names ``field`` otherwise."""
    if not isinstance(value, list):
        raise AvatarError(f"{where}: field '{field}' must be a list, got {value!r}")
    for i, item in enumerate(value):
        if not isinstance(item, dict):
            raise AvatarError(f'{where}: {field}[{i}] must be a mapping, got {item!r}')
    return value


def _vec(value, length, where):
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise AvatarError(f'{where}: expected {length} numbers, got {value!r}') from None
    if arr.size != length or not np.all(np.isfinite(arr)):
        raise AvatarError(f'{where}: expected {length} finite numbers, got {value!r}')
    return arr


class AvatarModel:
    """
    An articulated human.

    Every joint listed in the model file is one estimated degree of freedom.
    """

    def __init__(
        self,
        spec: dict,
        height: float | None = None,
        source: str = '<dict>',
        shape: dict | None = None,
    ):
        """
        Build the model of ``spec`` (a parsed avatar file).

        ``height`` (m) scales the whole model (default: the file's ``height`` shape value, else
        ``nominal_height``); ``shape`` overrides shape values of the file by name.
        """
        self.source = source
        self._spec = spec
        where = source
        try:
            self.name = str(spec.get('name', 'silpose_avatar'))
            self.nominal_height = _number(spec['nominal_height'], where, 'nominal_height')
            self.world_frame = str(spec.get('world_frame', 'world'))
            joint_specs = spec['joints']
            part_specs = spec['parts']
            keypoint_specs = spec['keypoints']
        except KeyError as exc:
            raise AvatarError(f'{where}: missing field {exc.args[0]!r}') from None
        if self.nominal_height <= 0:
            raise AvatarError(f"{where}: field 'nominal_height' must be positive")
        for field_name, value in (('joints', joint_specs), ('parts', part_specs),
                                  ('keypoints', keypoint_specs)):
            _mappings(value, where, field_name)
        self.shape_parameters, values = _parse_shape(spec, self.nominal_height, where)
        known = {p.name for p in self.shape_parameters}
        for name, value in (shape or {}).items():
            if name not in known:
                raise AvatarError(
                    f'{where}: unknown shape parameter {name!r}; the file declares '
                    f'{", ".join(sorted(known)) or "none"}'
                )
            values[name] = float(value)
        if height is not None:
            values['height'] = float(height)
        for p in self.shape_parameters:
            v = values[p.name]
            if p.name != 'height' and not (p.lower <= v <= p.upper):
                raise AvatarError(
                    f'{where}: shape parameter {p.name!r} = {v:g} is outside its bounds '
                    f'[{p.lower:g}, {p.upper:g}]'
                )
        self.shape_values = values
        height = values.get('height', height)
        stretch, radius = _shape_maps(self.shape_parameters, values)
        self.height = float(height) if height is not None else self.nominal_height
        lo, hi = HEIGHT_RANGE
        if not (lo <= self.height <= hi):
            raise AvatarError(
                f'{where}: body height must be within [{lo:g}, {hi:g}] m, got {self.height}'
            )
        k = self.height / self.nominal_height
        self.scale = k

        links = {self.world_frame}
        joints = []
        for i, js in enumerate(joint_specs):
            jw = f'{where}: joints[{i}]'
            try:
                name = _text(js['name'], jw, 'name')
                jtype = js['type']
                parent = _text(js['parent'], jw, 'parent')
                child = _text(js['child'], jw, 'child')
                lo, hi = (float(v) for v in _vec(js['limits'], 2, f"{jw}: field 'limits'"))
            except KeyError as exc:
                raise AvatarError(f'{jw}: missing field {exc.args[0]!r}') from None
            jw = f'{where}: joint {name!r}'
            if jtype not in ('prismatic', 'revolute'):
                raise AvatarError(f"{jw}: type must be 'prismatic' or 'revolute', got {jtype!r}")
            if parent not in links:
                raise AvatarError(
                    f'{jw}: parent link {parent!r} is not defined by an earlier joint'
                )
            if child in links:
                raise AvatarError(f'{jw}: child link {child!r} is defined twice')
            if not lo < hi:
                raise AvatarError(f'{jw}: limits must satisfy lower < upper, got [{lo}, {hi}]')
            axis = _vec(js.get('axis'), 3, f'{jw}: axis')
            if np.linalg.norm(axis) < 1e-9:
                raise AvatarError(f'{jw}: axis must be non-zero')
            axis = axis / np.linalg.norm(axis)
            scales = jtype == 'prismatic' and js.get('scale', True)
            f = k if scales else 1.0
            step = _number(js.get('step', 0.05 * (hi - lo)), jw, 'step')
            default = _number(js.get('default', 0.5 * (lo + hi)), jw, 'default')
            if not lo <= default <= hi:
                raise AvatarError(f'{jw}: default {default} is outside the limits [{lo}, {hi}]')
            joints.append(
                Joint(
                    name,
                    jtype,
                    parent,
                    child,
                    stretch(parent, _vec(js.get('origin', [0, 0, 0]), 3, f'{jw}: origin')) * k,
                    axis,
                    lo * f,
                    hi * f,
                    default * f,
                    step * (k if jtype == 'prismatic' else 1.0),
                )
            )
            links.add(child)
        names = [j.name for j in joints]
        if len(set(names)) != len(names):
            raise AvatarError(f'{where}: joint names must be unique')
        self.joints: tuple[Joint, ...] = tuple(joints)
        self.links = tuple(links)

        parts = []
        for i, ps in enumerate(part_specs):
            pw = f'{where}: parts[{i}]'
            if _text(ps.get('link'), pw, 'link') not in links:
                raise AvatarError(f'{pw}: link {ps.get("link")!r} is not a link of the model')
            a, b = _vec(ps.get('a'), 4, f'{pw}: a'), _vec(ps.get('b'), 4, f'{pw}: b')
            if a[3] <= 0 or b[3] <= 0:
                raise AvatarError(f'{pw}: radii must be positive')
            pname = str(ps.get('name', f'part{i}'))
            a, b = (_shaped_end(e, ps['link'], stretch, radius.get(pname)) * k for e in (a, b))
            parts.append(Part(pname, ps['link'], a, b))
        self.parts: tuple[Part, ...] = tuple(parts)

        kps = {}
        for i, ks in enumerate(keypoint_specs):
            kw = f'{where}: keypoints[{i}]'
            _text(ks.get('name'), kw, 'name')
            if _text(ks.get('link'), kw, 'link') not in links:
                raise AvatarError(f'{kw}: link {ks.get("link")!r} is not a link of the model')
            kps[ks.get('name')] = Keypoint(
                ks['name'], ks['link'],
                stretch(ks['link'], _vec(ks.get('point'), 3, f'{kw}: point')) * k,
            )
        missing = [n for n in KEYPOINT_NAMES if n not in kps]
        if missing:
            raise AvatarError(f'{where}: keypoints missing: {", ".join(missing)}')
        self.keypoints: tuple[Keypoint, ...] = tuple(kps[n] for n in KEYPOINT_NAMES)

        self.lower = np.array([j.lower for j in self.joints])
        self.upper = np.array([j.upper for j in self.joints])
        self.default_pose = np.array([j.default for j in self.joints])
        self.steps = np.array([j.step for j in self.joints])
        self.radii = np.array([[p.a[3], p.b[3]] for p in self.parts])
        self._index = {n: i for i, n in enumerate(names)}
        parts_known = {p.name for p in self.parts}
        for p in self.shape_parameters:
            for st in p.stretches:
                if st.link not in links:
                    raise AvatarError(
                        f'{where}: shape parameter {p.name!r}: link {st.link!r} is not a link '
                        'of the model'
                    )
            for name in p.radii:
                if name not in parts_known:
                    raise AvatarError(
                        f'{where}: shape parameter {p.name!r}: part {name!r} is not a part of '
                        'the model'
                    )

    # ------------------------------------------------------------------ construction
    @classmethod
    def load(cls, path: str | Path | None = None, height: float | None = None) -> 'AvatarModel':
        """Load a model file; ``None`` loads the built-in avatar."""
        if path is None:
            ref = resources.files('silpose_ros') / 'data' / 'avatar.yaml'
            source = 'silpose_ros/data/avatar.yaml'
            spec = parse_yaml(ref.read_text(), source, AvatarError)
        else:
            source = str(path)
            spec = read_yaml(path, 'avatar file', AvatarError)
        if not isinstance(spec, dict):
            raise AvatarError(f'{source}: expected a mapping at the top level')
        return cls(spec, height=height, source=source)

    # ------------------------------------------------------------------ shape
    @property
    def shape(self) -> dict:
        """Return the shape values of this model by name (``height`` in m, the rest factors)."""
        return {p.name: float(self.shape_values[p.name]) for p in self.shape_parameters}

    def shape_bounds(self) -> dict:
        """Return (lower, upper) per shape parameter; the height's are in m."""
        return {p.name: (p.lower, p.upper) for p in self.shape_parameters}

    def with_shape(self, values: dict | None = None, **more: float) -> 'AvatarModel':
        """
        Return the same model with other shape values.

        Values not given keep this model's; keypoints, parts and child joints move with the
        segments they belong to. ``height`` scales the whole body, as ``body_height`` does.
        """
        shape = {**self.shape, **(values or {}), **more}
        return AvatarModel(self._spec, source=self.source, shape=shape)

    def to_spec(self) -> dict:
        """Return the model file's content with this model's shape values written in."""
        spec = dict(self._spec)
        entries = []
        for entry in _shape_entries(self._spec):
            entry = dict(entry)
            names = _expanded_names(entry)
            if len(names) == 1:
                entry['value'] = _rounded(self.shape_values[names[0]])
                entries.append(entry)
                continue
            for side, name in zip(('left', 'right'), names):  # an asymmetric pair, written out
                one = _substitute(entry, side)
                one.update(name=name, symmetric=True, value=_rounded(self.shape_values[name]))
                entries.append(one)
        if not any(e['name'] == 'height' for e in entries):
            entries.insert(0, {'name': 'height'})
        for e in entries:
            if e['name'] == 'height':
                e['value'] = _rounded(self.height)
        spec['shape'] = entries
        return spec

    def to_yaml(self, comment: str = '') -> str:
        """Return this model as an avatar file of the same format (loads to this very model)."""
        head = [f'# {line}'.rstrip() for line in comment.splitlines()] if comment else []
        head.append(f'# Written by silpose_ros from {self.source}; shape values under `shape`.')
        return '\n'.join(head) + '\n' + yaml.dump(
            self.to_spec(), Dumper=_FlowDumper, sort_keys=False, default_flow_style=None,
            width=110,
        )

    def save(self, path: str | Path, comment: str = '') -> Path:
        """Write :meth:`to_yaml` to ``path``; return the path."""
        path = Path(path)
        path.write_text(self.to_yaml(comment))
        return path

    # ------------------------------------------------------------------ properties
    @property
    def dof(self) -> int:
        return len(self.joints)

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.joints]

    @property
    def keypoint_names(self) -> list[str]:
        return list(KEYPOINT_NAMES)

    def index(self, joint_name: str) -> int:
        return self._index[joint_name]

    def clip(self, poses: np.ndarray) -> np.ndarray:
        return np.clip(poses, self.lower, self.upper)

    def pose(self, **values: float) -> np.ndarray:
        """
        Return the default pose with some joints set by name.

        For example ``model.pose(root_x=1.0, left_elbow=1.2)``.
        """
        q = self.default_pose.copy()
        for name, v in values.items():
            if name not in self._index:
                raise KeyError(f'unknown joint {name!r}; joints are {", ".join(self.joint_names)}')
            q[self._index[name]] = v
        return q

    def turned_round(self, poses: np.ndarray, heading_joint: str = 'root_yaw') -> np.ndarray:
        """
        Return the same body facing the other way.

        Every pose turned a half turn about its own vertical axis and its left and right sides
        swapped, so each part lies about where it lay (exactly where the model is front-back
        symmetric and the limits allow; clipped to the limits otherwise, e.g. a knee cannot bend
        forwards). Silhouettes barely tell these two apart, which is why the estimator checks this
        pose too.

        Formally the half turn conjugates every joint below ``heading_joint``: its origin and axis
        map by (x, y, z) -> (-x, -y, z), onto the joint of the mirrored side (or onto itself on the
        midline), whose value is then +-the original by how the axes compare. ``heading_joint``
        turns by pi; the joints above it (the root's position) stay.
        """
        q = np.array(poses, dtype=np.float64, copy=True)
        src, sign = self._mirror_map(heading_joint)
        out = q[..., src] * sign
        h = self.index(heading_joint)
        out[..., h] = (q[..., h] + 2.0 * np.pi) % (2.0 * np.pi) - np.pi
        return self.clip(out)

    def _mirror_map(self, heading_joint: str):
        cached = getattr(self, '_mirror', None)
        if cached is not None and cached[0] == heading_joint:
            return cached[1], cached[2]
        h = self.index(heading_joint)
        body = {self.joints[h].child}
        below = []
        for j, joint in enumerate(self.joints):  # topological order: a parent link comes first
            if joint.parent in body:
                body.add(joint.child)
                below.append(j)
        flip = np.array([-1.0, -1.0, 1.0])
        mirror_link = {self.joints[h].child: self.joints[h].child}
        src = np.arange(self.dof)
        sign = np.ones(self.dof)
        for j in below:
            joint = self.joints[j]
            parent = mirror_link.get(joint.parent)
            match = None
            for k in below:
                other = self.joints[k]
                if (
                    other.parent == parent
                    and other.type == joint.type
                    and np.allclose(other.origin, flip * joint.origin, atol=1e-9)
                    and abs(abs(float(np.dot(other.axis, flip * joint.axis))) - 1.0) < 1e-9
                ):
                    match = k
                    break
            if match is None:
                raise AvatarError(
                    f'{self.source}: joint {joint.name!r} has no mirror image (a joint at origin '
                    f'{(flip * joint.origin).tolist()} with axis +-{(flip * joint.axis).tolist()} '
                    f'under {parent!r}), so the model cannot be turned round'
                )
            other = self.joints[match]
            # the value of `other` that reproduces `joint`'s motion, mirrored
            src[match] = j
            sign[match] = float(np.sign(np.dot(other.axis, flip * joint.axis)))
            mirror_link[joint.child] = other.child
        self._mirror = (heading_joint, src, sign)
        return src, sign

    # ------------------------------------------------------------------ kinematics
    def forward(self, poses: np.ndarray) -> Kinematics:
        """
        Batched forward kinematics.

        (N, D) or (D,) joint values -> world geometry (always batched).
        """
        q = np.atleast_2d(np.asarray(poses, dtype=float))
        if q.shape[1] != self.dof:
            raise ValueError(
                f'poses must have {self.dof} columns (one per joint), got shape {q.shape}'
            )
        n = q.shape[0]
        R = {self.world_frame: np.broadcast_to(np.eye(3), (n, 3, 3))}
        p = {self.world_frame: np.zeros((n, 3))}
        for i, j in enumerate(self.joints):
            Rp, pp = R[j.parent], p[j.parent]
            origin = pp + Rp @ j.origin
            if j.type == 'revolute':
                R[j.child] = Rp @ _rotation(j.axis, q[:, i])
                p[j.child] = origin
            else:
                R[j.child] = Rp
                p[j.child] = origin + (Rp @ j.axis) * q[:, i:i + 1]
        centers = np.empty((n, len(self.parts), 2, 3))
        for k, part in enumerate(self.parts):
            Rl, pl = R[part.link], p[part.link]
            centers[:, k, 0] = pl + Rl @ part.a[:3]
            centers[:, k, 1] = pl + Rl @ part.b[:3]
        kps = np.empty((n, len(self.keypoints), 3))
        for k, kp in enumerate(self.keypoints):
            kps[:, k] = p[kp.link] + R[kp.link] @ kp.point
        return Kinematics(centers, self.radii, kps, R, p)

    def keypoints_of(self, poses: np.ndarray) -> np.ndarray:
        return self.forward(poses).keypoints

    def positional_residual_cm(self, poses: np.ndarray, truth: np.ndarray) -> np.ndarray:
        """
        Return the paper's positional residual.

        Mean 3D distance over the 12 keypoints, in cm, per pose.
        """
        a = self.keypoints_of(poses)
        b = self.keypoints_of(truth)
        return 100.0 * np.linalg.norm(a - b, axis=-1).mean(axis=-1)

    # ------------------------------------------------------------------ URDF
    def to_urdf(self) -> str:
        """Return a URDF whose joint names equal the JointState names (see ``avatar_urdf``)."""
        return urdf_text(self)


def as_batch(poses: Sequence[float] | np.ndarray) -> np.ndarray:
    return np.atleast_2d(np.asarray(poses, dtype=float))
