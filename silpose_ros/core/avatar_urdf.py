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
The avatar's URDF: its links with capsules drawn as two spheres and a cylinder, its joints.

Written by :meth:`~silpose_ros.core.avatar.AvatarModel.to_urdf`; joint names equal the
JointState names, so robot_state_publisher and RViz follow the estimator.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING
from xml.sax.saxutils import escape

import numpy as np

if TYPE_CHECKING:  # avatar imports this module
    from silpose_ros.core.avatar import AvatarModel, Part


def urdf_text(model: 'AvatarModel') -> str:
    """
    Return a URDF whose joint names equal the JointState names.

    Capsules are drawn as two spheres + a cylinder.
    """
    out = [
        '<?xml version="1.0"?>',
        f'<!-- Generated from {escape(model.source)} by silpose_ros (height {model.height:.3f} '
        'm). -->',
        f'<robot name="{escape(model.name)}">',
        '  <material name="skin"><color rgba="0.85 0.65 0.5 1"/></material>',
    ]
    parts_by_link: dict[str, list[Part]] = {}
    for part in model.parts:
        parts_by_link.setdefault(part.link, []).append(part)
    for link in [model.world_frame] + [j.child for j in model.joints]:
        out.append(f'  <link name="{link}">')
        for part in parts_by_link.get(link, []):
            out.extend(_capsule_visuals(part))
        out.append('  </link>')
    for j in model.joints:
        ox, oy, oz = j.origin
        ax, ay, az = j.axis
        out += [
            f'  <joint name="{j.name}" type="{j.type}">',
            f'    <parent link="{j.parent}"/>',
            f'    <child link="{j.child}"/>',
            f'    <origin xyz="{ox:.6g} {oy:.6g} {oz:.6g}" rpy="0 0 0"/>',
            f'    <axis xyz="{ax:.6g} {ay:.6g} {az:.6g}"/>',
            f'    <limit lower="{j.lower:.6g}" upper="{j.upper:.6g}" effort="100" '
            'velocity="10"/>',
            '  </joint>',
        ]
    out.append('</robot>')
    return '\n'.join(out) + '\n'


def _capsule_visuals(part: Part) -> list[str]:
    a, b = part.a, part.b
    lines = []
    for end in (a, b):
        lines.append(
            f'    <visual><origin xyz="{end[0]:.6g} {end[1]:.6g} {end[2]:.6g}"/>'
            f'<geometry><sphere radius="{end[3]:.6g}"/></geometry><material name="skin"/></visual>'
        )
    d = b[:3] - a[:3]
    length = float(np.linalg.norm(d))
    if length > 1e-9:
        mid = 0.5 * (a[:3] + b[:3])
        u = d / length
        # URDF cylinders lie along z: find roll/pitch/yaw turning z onto u.
        pitch = math.acos(max(-1.0, min(1.0, u[2])))
        yaw = math.atan2(u[1], u[0])
        r = 0.5 * (a[3] + b[3])
        lines.append(
            f'    <visual><origin xyz="{mid[0]:.6g} {mid[1]:.6g} {mid[2]:.6g}" rpy="0 {pitch:.6g} '
            f'{yaw:.6g}"/>'
            f'<geometry><cylinder radius="{r:.6g}" length="{length:.6g}"/></geometry>'
            '<material name="skin"/></visual>'
        )
    return lines
