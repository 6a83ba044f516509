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
Camera calibration files (the ``camera_calibration_parsers`` YAML format).

No ROS here. :func:`load_camera_info` and :func:`parse_camera_info` check every field and name the
file and the field in a :class:`CalibrationError`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from silpose_ros.core.files import read_yaml


DISTORTION_MODELS = {
    # model name -> allowed numbers of coefficients
    'plumb_bob': (4, 5),
    'rational_polynomial': (8, 12, 14),
    'equidistant': (4,),
    'none': (0,),
}


class CalibrationError(ValueError):
    """Bad calibration; the message names the file, the camera and the field."""


@dataclass(frozen=True)
class RawCalibration:
    """
    One camera_calibration_parsers file.

    The raw camera's intrinsics, distortion, rectification, projection.
    """

    width: int
    height: int
    K: np.ndarray
    D: np.ndarray
    model: str
    R_rect: np.ndarray
    P: np.ndarray

    def rectified_K(self) -> np.ndarray:
        P3 = self.P[:, :3]
        return P3.copy() if abs(P3[0, 0]) > 0 and abs(P3[1, 1]) > 0 else self.K.copy()

    def is_identity(self) -> bool:
        return (
            (not np.any(self.D))
            and np.allclose(self.R_rect, np.eye(3))
            and np.allclose(self.rectified_K(), self.K)
        )

    def maps(self):
        cache = self.__dict__.get('_maps')
        if cache is None:
            import cv2

            size = (self.width, self.height)
            if self.model == 'equidistant':
                cache = cv2.fisheye.initUndistortRectifyMap(
                    self.K, self.D[:4], self.R_rect, self.rectified_K(), size, cv2.CV_32FC1
                )
            else:
                cache = cv2.initUndistortRectifyMap(
                    self.K, self.D, self.R_rect, self.rectified_K(), size, cv2.CV_32FC1
                )
            object.__setattr__(self, '_maps', cache)
        return cache

    def maps_at(self, width: int, height: int):
        """
        Return the rectification maps of the image area-downscaled to ``width`` x ``height``.

        In that small image's pixel coordinates, so rectifying there costs no pass at the
        camera's resolution: :meth:`maps` sampled at the small grid's pixel centres
        (cv2.resize's linear mapping is the same pixel-centre mapping as INTER_AREA's), their
        raw-image coordinates then scaled to the small image. Cached per size.
        """
        size = (int(width), int(height))
        cache = self.__dict__.setdefault('_maps_at', {})
        if size not in cache:
            import cv2

            fx, fy = size[0] / self.width, size[1] / self.height
            mx, my = self.maps()
            sx = cv2.resize(mx, size, interpolation=cv2.INTER_LINEAR)
            sy = cv2.resize(my, size, interpolation=cv2.INTER_LINEAR)
            cache[size] = ((sx + 0.5) * fx - 0.5, (sy + 0.5) * fy - 0.5)
        return cache[size]


# ----------------------------------------------------------------------------------------------
# parsing
def _matrix(node, rows, cols, where, name):
    if not isinstance(node, dict):
        raise CalibrationError(
            f"{where}: field '{name}' must be a mapping with rows, cols and data, got {node!r}"
        )
    for key in ('rows', 'cols', 'data'):
        if key not in node:
            raise CalibrationError(f"{where}: field '{name}.{key}' is missing")
    r, c, data = node['rows'], node['cols'], node['data']
    for key, n in (('rows', r), ('cols', c)):
        if isinstance(n, bool) or not isinstance(n, int) or not 0 <= n <= 64:
            raise CalibrationError(
                f"{where}: field '{name}.{key}' must be an integer 0..64, got {n!r}"
            )
    if rows is not None and (r, c) != (rows, cols):
        raise CalibrationError(f"{where}: field '{name}' must be {rows}x{cols}, got {r}x{c}")
    try:
        arr = np.asarray(data, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise CalibrationError(
            f"{where}: field '{name}.data' must be numbers, got {data!r}"
        ) from None
    if arr.size != int(r) * int(c):
        raise CalibrationError(
            f"{where}: field '{name}.data' has {arr.size} values, expected {r}x{c} = {r * c}"
        )
    if not np.all(np.isfinite(arr)):
        raise CalibrationError(f"{where}: field '{name}' contains non-finite values")
    return arr.reshape(int(r), int(c))


def parse_camera_info(info: dict, where: str) -> tuple[str | None, RawCalibration]:
    """Parse a camera_calibration_parsers mapping. Returns (camera_name, calibration)."""
    if not isinstance(info, dict):
        raise CalibrationError(
            f'{where}: expected a camera_info mapping, got {type(info).__name__}'
        )
    for key in ('image_width', 'image_height', 'camera_matrix'):
        if key not in info:
            raise CalibrationError(f"{where}: field '{key}' is missing")
    w, h = info['image_width'], info['image_height']
    for key, n in (('image_width', w), ('image_height', h)):
        if isinstance(n, bool) or not isinstance(n, int) or not 0 < n <= 65535:
            raise CalibrationError(
                f"{where}: field '{key}' must be a positive integer (pixels), got {n!r}"
            )
    K = _matrix(info['camera_matrix'], 3, 3, where, 'camera_matrix')
    if K[0, 0] <= 0 or K[1, 1] <= 0 or not np.allclose(K[2], [0, 0, 1]) or K[1, 0] != 0:
        raise CalibrationError(
            f"{where}: field 'camera_matrix' is not an intrinsic matrix "
            f'(positive fx, fy and last row 0 0 1), got {K.tolist()}'
        )
    # Older camera_info files say camera_model: instead of distortion_model:.
    model = info.get('distortion_model', info.get('camera_model'))
    if 'distortion_coefficients' in info and info['distortion_coefficients'] is not None:
        D = _matrix(
            info['distortion_coefficients'], None, None, where, 'distortion_coefficients'
        ).reshape(-1)
    else:
        D = np.zeros(0)
    if model is None:
        model = 'plumb_bob' if D.size else 'none'
    model = str(model)
    if model not in DISTORTION_MODELS:
        raise CalibrationError(
            f"{where}: field 'distortion_model' is {model!r}; supported: "
            f'{", ".join(DISTORTION_MODELS)}'
        )
    if D.size not in DISTORTION_MODELS[model] and not (model == 'plumb_bob' and D.size == 0):
        raise CalibrationError(
            f"{where}: field 'distortion_coefficients' has {D.size} values; model {model!r} "
            f'takes {" or ".join(map(str, DISTORTION_MODELS[model]))}'
        )
    R_rect = (
        _matrix(info['rectification_matrix'], 3, 3, where, 'rectification_matrix')
        if info.get('rectification_matrix') is not None
        else np.eye(3)
    )
    if not np.allclose(R_rect @ R_rect.T, np.eye(3), atol=1e-4):
        raise CalibrationError(f"{where}: field 'rectification_matrix' is not a rotation")
    P = (
        _matrix(info['projection_matrix'], 3, 4, where, 'projection_matrix')
        if info.get('projection_matrix') is not None
        else np.hstack([K, np.zeros((3, 1))])
    )
    name = info.get('camera_name')
    return (str(name) if name is not None else None), RawCalibration(w, h, K, D, model, R_rect, P)


def load_camera_info(path: str | Path) -> tuple[str | None, RawCalibration]:
    path = Path(path)
    info = read_yaml(path, 'calibration file', CalibrationError)
    return parse_camera_info(info, str(path))
