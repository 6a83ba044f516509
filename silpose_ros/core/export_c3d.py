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
Write the avatar's keypoints as a C3D file, with the ``c3d`` package from PyPI.

No ROS here. The point section holds one point per keypoint and frame as floats (``POINT:SCALE``
-1), in millimetres (``POINT:UNITS mm``, what most C3D readers assume), in the lab frame of the
recording: REP 103's world, z up (``POINT:X_SCREEN +X``, ``POINT:Y_SCREEN +Z`` tell viewers so).
The parameter section has ``POINT:LABELS``, ``POINT:RATE``, ``POINT:UNITS`` and
``POINT:DESCRIPTIONS``. A frame without an estimate marks its points invalid: residual -1, as the
C3D format defines (ezc3d reads them as NaN). ``c3d`` is pure Python and needs only numpy; it is
imported only when a C3D file is written or read.
"""

from __future__ import annotations

from pathlib import Path
import warnings

import numpy as np
from silpose_ros.core.export_motion import ExportError

MM_PER_M = 1000.0
NEEDS = "C3D export needs the 'c3d' package (pip install c3d)"


def c3d_available() -> bool:
    try:
        import c3d  # noqa: F401
    except ImportError:
        return False
    return True


def write_c3d(path: str | Path, names, points: np.ndarray, rate_hz: float) -> None:
    """Write ``points`` (F, M, 3), REP 103 world coordinates in metres, NaN = none, to ``path``."""
    try:
        import c3d
    except ImportError:
        raise ExportError(NEEDS) from None
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 3 or pts.shape[1:] != (len(names), 3):
        raise ExportError(f'points must be (frames, {len(names)}, 3), got {pts.shape}')
    writer = c3d.Writer(point_rate=float(rate_hz), point_units='mm  ')
    writer.set_point_labels(list(names))
    group = writer.point_group
    width = max(len(n) for n in names)
    group.add_str('DESCRIPTIONS', 'Point descriptions.',
                  ''.join(f'silpose {n}'.ljust(width + 8) for n in names), width + 8, len(names))
    group.add_str('X_SCREEN', 'X axis of the screen.', '+X', 2)
    group.add_str('Y_SCREEN', 'Y axis of the screen (up).', '+Z', 2)
    no_analog = np.zeros((0, 0), dtype=np.float32)
    for frame in pts:
        block = np.zeros((len(names), 5), dtype=np.float32)
        ok = np.isfinite(frame).all(axis=1)
        block[ok, :3] = frame[ok] * MM_PER_M
        block[~ok, 3] = -1.0
        writer.add_frames((block, no_analog))
    with open(path, 'wb') as fh, warnings.catch_warnings():
        warnings.simplefilter('ignore')  # "no analog data": there is none
        writer.write(fh)


def read_c3d(path: str | Path):
    """Return (labels, rate Hz, units, points (F, M, 3) in the file's units, NaN where invalid)."""
    try:
        import c3d
    except ImportError:
        raise ExportError(NEEDS) from None
    with open(path, 'rb') as fh, warnings.catch_warnings():
        warnings.simplefilter('ignore')  # "no analog data": there is none
        reader = c3d.Reader(fh)
        labels = [s.strip() for s in reader.point_labels]
        units = reader.get('POINT:UNITS').string_value.strip()
        frames = []
        for _, pts, _ in reader.read_frames():
            xyz = np.array(pts[:, :3], dtype=float)
            xyz[pts[:, 3] < 0] = np.nan
            frames.append(xyz)
        return labels, float(reader.point_rate), units, np.array(frames)
