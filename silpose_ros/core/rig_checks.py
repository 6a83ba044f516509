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
Checks of a rig's geometry that the rig loader and the rig import share.

No ROS here. A camera is anything with ``name``, ``R`` (world -> camera), ``t``, ``position``,
``K``, ``width`` and ``height``: the loader's :class:`~silpose_ros.core.cameras.Camera` and the
import's :class:`~silpose_ros.core.rig_formats.ForeignCamera` alike.
"""

from __future__ import annotations

import numpy as np


# One camera far out of the rig: a typo in one translation (39 m for 3.9 m) passes the wrong-unit
# check (rig_import.MAX_DISTANCE), which only catches a whole rig at the wrong scale. A camera
# counts as far out when it is both OUTLIER_RATIO times as far from the point the other cameras
# look at as they typically are and OUTLIER_MARGIN farther: a ratio, so that a 20 m stadium rig is
# judged as a 4 m studio is, and a margin, so that a 1.5 m close-up rig with one camera at 5 m is
# not. The real rigs measured (the shipped ones, the studio and the Pose2Sim/Qualisys
# calibrations of ../shared/data) have their farthest camera at 1.1 to 1.6 times the others'.
OUTLIER_RATIO = 3.0
OUTLIER_MARGIN = 3.0  # m
# Others closer than this to where they look give no distance to judge by: two of three cameras
# at one position (a copied line) meet there, and the third came out '1.7e14 times their typical
# 0.0 m' far.
MIN_TYPICAL = 0.1  # m


def axis_focus(cameras) -> np.ndarray:
    """Return the point closest to all optical axes (least squares), in the rig's world."""
    return _focus(cameras)[0]


def _focus(cameras) -> tuple[np.ndarray, bool]:
    """Return (the point nearest all optical axes, whether the axes fix it: not all parallel)."""
    A = np.zeros((3, 3))
    b = np.zeros(3)
    for c in cameras:
        d = c.R[2]
        P = np.eye(3) - np.outer(d, d)
        A += P
        b += P @ c.position
    return np.linalg.lstsq(A, b, rcond=None)[0], np.linalg.cond(A) < 1e6


def _in_view(cam, point) -> bool:
    """Return whether ``point`` lies in front of ``cam`` and inside its image (pinhole)."""
    x = cam.R @ point + cam.t
    if x[2] <= 0:
        return False
    u, v = (cam.K @ (x / x[2]))[:2]
    return -0.5 <= u <= cam.width - 0.5 and -0.5 <= v <= cam.height - 0.5


def far_camera(cameras, where) -> tuple[str, bool]:
    """
    Return (what is wrong with the one camera far out of the rig, whether it looks away).

    ('', False) when no camera is. Each camera is measured against the point the *others* look at
    (their optical axes' nearest point) and the others' median distance to it, so the outlier
    itself moves neither. One that also does not have that point in its image (its rotation
    still aims where the camera was meant to be) is all but surely a typo, and the caller
    refuses it; one that looks there may be a long lens placed far on purpose, and is a warning.
    ``where(camera)`` names a camera in the message ("rig.yaml: camera 'cam_a'"). Needs three
    cameras: of two, neither is the odd one.
    """
    cameras = list(cameras)
    if len(cameras) < 3:
        return '', False
    worst = None
    for i, cam in enumerate(cameras):
        others = cameras[:i] + cameras[i + 1:]
        focus, fixed = _focus(others)
        if not fixed:
            continue
        typical = float(np.median([np.linalg.norm(o.position - focus) for o in others]))
        if typical < MIN_TYPICAL:
            continue
        dist = float(np.linalg.norm(cam.position - focus))
        if dist > OUTLIER_RATIO * typical and dist > typical + OUTLIER_MARGIN:
            if worst is None or dist / typical > worst[0]:
                worst = (dist / typical, cam, focus, dist, typical)
    if worst is None:
        return '', False
    _, cam, focus, dist, typical = worst
    point = ', '.join(f'{round(v, 2) + 0.0:.2f}' for v in focus)  # + 0.0: no '-0.00'
    text = (f'{where(cam)}: the camera is {dist:.1f} m from the point the other cameras look at '
            f'({point}), {dist / typical:.1f} times their typical {typical:.1f} m (a camera '
            f'more than {OUTLIER_RATIO:g} times as far is suspect): check its position, a typo '
            'in one translation lands a camera there')
    if _in_view(cam, focus):
        return text + '; it does look at that point, so it is used', False
    to = focus - cam.position
    off = float(np.degrees(np.arccos(np.clip(cam.R[2] @ to / dist, -1.0, 1.0))))
    return (text + f', and it does not look at that point ({off:.0f} degrees off its optical '
            f'axis, outside its {cam.width}x{cam.height} image)'), True
