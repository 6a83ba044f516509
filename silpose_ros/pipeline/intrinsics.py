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
Each camera's intrinsics from the rig file or from a driver's camera_info, ROS-free.

``intrinsics_source``: ``file`` (the rig file gives them all), ``topic`` (every camera's
camera_info) or ``auto`` (the rig file's where it gives them, else the topic). The poses always
come from the rig file. :class:`IntrinsicsGate` says which cameras still wait, reports a
camera_info that disagrees with the rig file's (size, K) once per camera and field, and builds
the rig once every camera is known. camera_info is taken as its fields (``width``, ``height``,
``distortion_model``, ``d``, ``k``, ``r``, ``p``): a ``sensor_msgs/CameraInfo`` or a dict.
"""

from __future__ import annotations

from dataclasses import replace
import threading

import numpy as np
from silpose_ros.core.calibration import CalibrationError, parse_camera_info, RawCalibration
from silpose_ros.core.cameras import Camera, Rig
from silpose_ros.pipeline import health


FILE, TOPIC, AUTO = 'file', 'topic', 'auto'
_K_NAMES = {(0, 0): 'fx', (1, 1): 'fy', (0, 2): 'cx', (1, 2): 'cy', (0, 1): 'skew'}


def _get(info, name):
    return info[name] if isinstance(info, dict) else getattr(info, name)


def _matrix(values, rows: int, cols: int):
    data = [float(v) for v in values]
    return {'rows': rows, 'cols': cols, 'data': data} if any(data) else None


def raw_from_info(info, where: str) -> RawCalibration:
    """
    Return the calibration a camera_info gives; CalibrationError when it gives none.

    A driver without a calibration publishes K = 0: that is 'not calibrated', not a camera.
    """
    d = [float(v) for v in _get(info, 'd')]
    spec = {
        'image_width': int(_get(info, 'width')), 'image_height': int(_get(info, 'height')),
        'camera_matrix': _matrix(_get(info, 'k'), 3, 3),
        'distortion_model': str(_get(info, 'distortion_model') or ('plumb_bob' if d else 'none')),
        'distortion_coefficients': {'rows': 1, 'cols': len(d), 'data': d} if d else None,
        'rectification_matrix': _matrix(_get(info, 'r'), 3, 3),
        'projection_matrix': _matrix(_get(info, 'p'), 3, 4),
    }
    if spec['camera_matrix'] is None:
        raise CalibrationError(f'{where}: K is all zero (the driver has no calibration)')
    return parse_camera_info(spec, where)[1]


def differences(file_raw: RawCalibration, topic_raw: RawCalibration, tolerance: float):
    """
    Return (field, text) for each way camera_info disagrees with the rig file.

    Size exactly; K entries by more than ``tolerance`` times the file's fx.
    """
    out = []
    if (file_raw.width, file_raw.height) != (topic_raw.width, topic_raw.height):
        out.append(('size', f'size {topic_raw.width}x{topic_raw.height} in camera_info, '
                            f'{file_raw.width}x{file_raw.height} in the rig file'))
    limit = tolerance * abs(file_raw.K[0, 0])
    for (r, c), name in _K_NAMES.items():
        a, b = float(topic_raw.K[r, c]), float(file_raw.K[r, c])
        if abs(a - b) > limit:
            out.append((f'K.{name}', f'K {name} {a:g} in camera_info, {b:g} in the rig file'))
    return out


def with_intrinsics(cam: Camera, raw: RawCalibration) -> Camera:
    """Return ``cam`` (its pose kept) with these intrinsics and their rectification."""
    R_pose = cam.raw.R_rect.T @ cam.R if cam.raw is not None else cam.R
    t_pose = cam.raw.R_rect.T @ cam.t if cam.raw is not None else cam.t
    return replace(cam, width=raw.width, height=raw.height, K=raw.rectified_K(),
                   R=raw.R_rect @ R_pose, t=raw.R_rect @ t_pose, raw=raw, has_intrinsics=True)


def rectified_info(cam: Camera, width: int, height: int) -> dict:
    """Return the camera_info fields of ``cam``'s rectified silhouettes at this size."""
    K = cam.scaled(width, height).K
    P = np.hstack([K, np.zeros((3, 1))])
    return {'width': int(width), 'height': int(height), 'distortion_model': 'plumb_bob',
            'd': [0.0] * 5, 'k': K.reshape(-1).tolist(), 'r': np.eye(3).reshape(-1).tolist(),
            'p': P.reshape(-1).tolist()}


class IntrinsicsGate:
    """
    Which cameras' intrinsics are known, and the rig once all are.

    Thread-safe: camera_info callbacks offer, the worker takes the rig.
    """

    def __init__(self, rig: Rig, source: str, tolerance: float = 0.01):
        self._lock = threading.Lock()
        self._cameras = list(rig.cameras)
        self._rig, self.source, self.tolerance = rig, source, float(tolerance)
        self._from_topic = [source == TOPIC or (source == AUTO and not c.has_intrinsics)
                            for c in self._cameras]
        self._known = [not t for t in self._from_topic]
        self._reported: set = set()
        self.mismatches: dict[str, list[str]] = {}  # camera -> texts
        self.unusable: dict[str, str] = {}  # camera -> why its camera_info is not used
        self._version, self._taken = 0, 0

    @property
    def ready(self) -> bool:
        with self._lock:
            return all(self._known)

    def missing(self) -> list[str]:
        with self._lock:
            return [c.name for c, k in zip(self._cameras, self._known) if not k]

    def offer(self, i: int, info) -> list[str]:
        """
        Take camera ``i``'s camera_info; return the texts to log (each problem only once).

        A mismatch with the rig file, or a camera_info that cannot be used.
        """
        cam = self._cameras[i]
        try:
            raw = raw_from_info(info, f'camera {cam.name}: camera_info')
        except CalibrationError as exc:
            return self._report(cam.name, 'unusable', str(exc))
        texts = []
        if cam.has_intrinsics and cam.raw is not None:
            for field, text in differences(cam.raw, raw, self.tolerance):
                texts += self._report(cam.name, field, f'camera {cam.name}: {text}')
        with self._lock:
            self.unusable.pop(cam.name, None)
            if self._from_topic[i] and not self._known[i]:
                self._cameras[i], self._known[i] = with_intrinsics(cam, raw), True
                self._version += 1
        return texts

    def _report(self, name: str, field: str, text: str) -> list[str]:
        with self._lock:
            if field == 'unusable':
                self.unusable[name] = text
            elif (name, field) not in self._reported:
                self.mismatches.setdefault(name, []).append(text)
            if (name, field) in self._reported:
                return []
            self._reported.add((name, field))
        return [text]

    def new_rig(self) -> Rig | None:
        """Return the rig with every camera's intrinsics once they are all known and changed."""
        with self._lock:
            if not all(self._known) or self._version == self._taken:
                return None
            self._taken = self._version
            return replace(self._rig, cameras=tuple(self._cameras))

    def status(self, node: str) -> health.Status:
        """Return the /diagnostics entry: waiting (naming the cameras), mismatches, or OK."""
        missing = self.missing()
        with self._lock:
            values = [('intrinsics_source', self.source)]
            values += [(f'mismatch {n}', '; '.join(t)) for n, t in self.mismatches.items()]
            values += [(f'unusable {n}', t) for n, t in self.unusable.items()]
            mismatch = bool(self.mismatches)
        name = f'{node}: intrinsics'
        if missing:
            return health.Status(health.WARN, name, 'waiting for camera_info from: '
                                 + ', '.join(missing) + '; nothing is estimated meanwhile', values)
        if mismatch:
            return health.Status(health.WARN, name, 'camera_info disagrees with the rig file: '
                                 + ', '.join(self.mismatches), values)
        return health.Status(health.OK, name, 'every camera has its intrinsics', values)
