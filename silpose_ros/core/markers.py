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
The layout of the keypoint markers.

(the estimator's ``~/keypoints``, process-bag's ``/estimator/keypoints``), without message classes.
No ROS here.

One SPHERE per keypoint (``ns`` = the keypoint's name, id 0, 8 cm, orange) and one LINE_LIST
(``ns`` = ``skeleton``, id 0, 2.5 cm wide, light blue) joining the keypoints of :data:`SKELETON`
that the avatar has. The node turns the specs into rclpy ``visualization_msgs`` messages,
process-bag into rosbags ones; poses are identity but for a sphere's position.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np


# Keypoint name pairs drawn as bones; pairs naming a keypoint the avatar lacks are left out.
SKELETON = (
    ('head', 'left_shoulder'),
    ('head', 'right_shoulder'),
    ('left_shoulder', 'right_shoulder'),
    ('left_shoulder', 'left_elbow'),
    ('left_elbow', 'left_hand'),
    ('right_shoulder', 'right_elbow'),
    ('right_elbow', 'right_hand'),
    ('left_shoulder', 'hip'),
    ('right_shoulder', 'hip'),
    ('hip', 'left_knee'),
    ('left_knee', 'left_foot'),
    ('hip', 'right_knee'),
    ('right_knee', 'right_foot'),
)

KEYPOINT_SCALE = (0.08, 0.08, 0.08)  # sphere diameter, m
KEYPOINT_COLOR = (1.0, 0.55, 0.1, 1.0)
SKELETON_NS = 'skeleton'
SKELETON_SCALE = (0.025, 0.0, 0.0)  # line width, m
SKELETON_COLOR = (0.2, 0.8, 1.0, 1.0)

Point3 = tuple[float, float, float]


@dataclass(frozen=True)
class MarkerSpec:
    """One ``visualization_msgs/Marker`` (action ADD, identity orientation) as plain values."""

    ns: str
    id: int  # noqa: A003 (named as the visualization_msgs/Marker field)
    # 'sphere' or 'line_list': the lower-case name of the Marker type constant
    type: str  # noqa: A003 (named as the Marker field)
    position: Point3  # the marker's pose position
    points: tuple[
        Point3, ...
    ]  # LINE_LIST: the segments' ends, two per segment; empty for a sphere
    scale: Point3
    color: tuple[float, float, float, float]  # r, g, b, a


def skeleton_pairs(names: Sequence[str]) -> list[tuple[int, int]]:
    """
    Return the :data:`SKELETON` pairs as indices into ``names``, in SKELETON order.

    Only the pairs both of whose keypoints are named.
    """
    index = {n: k for k, n in enumerate(names)}
    return [(index[a], index[b]) for a, b in SKELETON if a in index and b in index]


def keypoint_marker_specs(names: Sequence[str], keypoints) -> list[MarkerSpec]:
    """
    Return the markers of one pose.

    a sphere per keypoint (``names[k]`` at ``keypoints[k]``, world frame, m), then the skeleton
    line list.
    """
    kp = np.asarray(keypoints, dtype=np.float64).reshape(-1, 3)
    pts = [(float(p[0]), float(p[1]), float(p[2])) for p in kp]
    specs = [
        MarkerSpec(name, 0, 'sphere', p, (), KEYPOINT_SCALE, KEYPOINT_COLOR)
        for name, p in zip(names, pts)
    ]
    segments = tuple(pts[k] for pair in skeleton_pairs(names) for k in pair)
    specs.append(
        MarkerSpec(
            SKELETON_NS, 0, 'line_list', (0.0, 0.0, 0.0), segments, SKELETON_SCALE, SKELETON_COLOR
        )
    )
    return specs
