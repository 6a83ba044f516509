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
Calibrated cameras and camera rigs.

No ROS here.

Conventions (REP 103):
- World: metres, right-handed, z up. The floor is z = 0.
- Camera optical frame ``<name>_optical_frame``: z forward, x right, y down.
- Pixels: OpenCV's convention, pixel (u, v) has its centre at integer coordinates (u, v); the image
  spans [-0.5, width - 0.5] x [-0.5, height - 0.5].
- A rig file gives each camera's *pose in the world*: the position of its optical centre and the
  orientation of its optical frame (the rotation that maps optical-frame vectors to world vectors,
  i.e. ``world_R_optical``). From it, a world point X projects as ``x_cam = R @ X + t`` with
  ``R = world_R_optical.T`` and ``t = -R @ position`` (what ``cv2.projectPoints`` calls rvec/tvec).

Intrinsics are read in the ``camera_calibration_parsers`` YAML format (what ``cameracalibrator``
writes). The estimator works on rectified silhouettes, so a ``Camera`` projects with the pinhole
model of the rectified image: the left 3x3 of the projection matrix P (or K when P is absent or
zero), in the frame rotated by the rectification matrix. ``Camera.rectify`` turns a raw image into
that rectified image.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from importlib import resources
import math
import os
from pathlib import Path

import numpy as np
from silpose_ros.core.calibration import (
    CalibrationError,
    load_camera_info,
    parse_camera_info,
    RawCalibration,
)
from silpose_ros.core.files import parse_yaml, read_yaml
from silpose_ros.core.rig_checks import far_camera


@dataclass(frozen=True)
class CaptureVolume:
    """The box the person moves in (world frame)."""

    lower: np.ndarray = field(default_factory=lambda: np.array([-4.0, -2.0, 0.0]))
    upper: np.ndarray = field(default_factory=lambda: np.array([4.0, 2.0, 2.0]))

    def sample_points(self, n: int = 5) -> np.ndarray:
        axes = [np.linspace(self.lower[i], self.upper[i], n) for i in range(3)]
        g = np.stack(np.meshgrid(*axes, indexing='ij'), axis=-1)
        return g.reshape(-1, 3)

    @property
    def center(self) -> np.ndarray:
        return 0.5 * (self.lower + self.upper)


@dataclass(frozen=True)
class Camera:
    """
    A calibrated camera, as the estimator sees it.

    a rectified pinhole camera with a pose in the world.

    ``K`` (3x3) are the rectified intrinsics at ``width`` x ``height``; ``R``/``t`` map world
    points to the rectified optical frame. ``raw`` keeps the unrectified calibration for
    :meth:`rectify`. ``has_intrinsics`` False: a rig camera with a pose only, whose intrinsics are
    a placeholder until a driver's camera_info gives them (:mod:`silpose_ros.pipeline.intrinsics`).
    """

    name: str
    width: int
    height: int
    K: np.ndarray
    R: np.ndarray
    t: np.ndarray
    raw: 'RawCalibration | None' = None
    has_intrinsics: bool = True

    @property
    def frame_id(self) -> str:
        return f'{self.name}_optical_frame'

    @property
    def position(self) -> np.ndarray:
        return -self.R.T @ self.t

    def world_to_camera(self, points: np.ndarray) -> np.ndarray:
        return np.asarray(points) @ self.R.T + self.t

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """
        World points (..., 3) -> pixel coordinates (..., 2) and depth along the optical axis.

        (...).
        """
        pc = self.world_to_camera(points)
        z = pc[..., 2]
        with np.errstate(divide='ignore', invalid='ignore'):
            u = self.K[0, 0] * pc[..., 0] / z + self.K[0, 1] * pc[..., 1] / z + self.K[0, 2]
            v = self.K[1, 1] * pc[..., 1] / z + self.K[1, 2]
        return np.stack([u, v], axis=-1), z

    def scaled(self, width: int, height: int) -> 'Camera':
        """
        Return the same camera at another working resolution.

        (what cv2.resize with INTER_AREA produces).
        """
        sx, sy = width / self.width, height / self.height
        S = np.array([[sx, 0, 0.5 * sx - 0.5], [0, sy, 0.5 * sy - 0.5], [0, 0, 1.0]])
        return replace(self, width=int(width), height=int(height), K=S @ self.K)

    def rvec_tvec(self) -> tuple[np.ndarray, np.ndarray]:
        import cv2

        rvec, _ = cv2.Rodrigues(self.R)
        return rvec.reshape(3), self.t.copy()

    def sees(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Which world points project inside the image and lie in front of the camera."""
        uv, z = self.project(points)
        return (
            (z > 0.05)
            & (uv[..., 0] >= -0.5 + margin)
            & (uv[..., 0] <= self.width - 0.5 - margin)
            & (uv[..., 1] >= -0.5 + margin)
            & (uv[..., 1] <= self.height - 0.5 - margin)
        )

    def rectify(self, image: np.ndarray, interpolation: int | None = None) -> np.ndarray:
        """Raw image of the calibrated size -> rectified image at the camera's calibrated size."""
        if self.raw is None or self.raw.is_identity():
            return image
        import cv2

        maps = self.raw.maps()
        if interpolation is None:
            interpolation = (
                cv2.INTER_NEAREST
                if image.dtype == np.uint8 and image.ndim == 2
                else cv2.INTER_LINEAR
            )
        return cv2.remap(image, maps[0], maps[1], interpolation)


def quaternion_to_matrix(q) -> np.ndarray:
    x, y, z, w = q
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quaternion(R: np.ndarray) -> np.ndarray:
    """Rotation matrix -> quaternion (x, y, z, w)."""
    m = R
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        w, x, y, z = (
            0.25 * s,
            (m[2, 1] - m[1, 2]) / s,
            (m[0, 2] - m[2, 0]) / s,
            (m[1, 0] - m[0, 1]) / s,
        )
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        w, x, y, z = (
            (m[2, 1] - m[1, 2]) / s,
            0.25 * s,
            (m[0, 1] + m[1, 0]) / s,
            (m[0, 2] + m[2, 0]) / s,
        )
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        w, x, y, z = (
            (m[0, 2] - m[2, 0]) / s,
            (m[0, 1] + m[1, 0]) / s,
            0.25 * s,
            (m[1, 2] + m[2, 1]) / s,
        )
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        w, x, y, z = (
            (m[1, 0] - m[0, 1]) / s,
            (m[0, 2] + m[2, 0]) / s,
            (m[1, 2] + m[2, 1]) / s,
            0.25 * s,
        )
    return np.array([x, y, z, w])


def look_at_rotation(position, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """
    Return world_R_optical for a camera at ``position`` looking at ``target``.

    The image's 'up' points towards ``up``.
    """
    position, target, up = (np.asarray(v, dtype=float) for v in (position, target, up))
    z = target - position
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        raise ValueError('look_at: the viewing direction is parallel to the up vector')
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1)


def _pose(node, where):
    """Parse a camera pose: position + (orientation quaternion | look_at), or OpenCV rvec/tvec."""
    if not isinstance(node, dict):
        raise CalibrationError(f"{where}: field 'pose' must be a mapping")
    if 'rvec' in node or 'tvec' in node:
        import cv2

        for key in ('rvec', 'tvec'):
            if key not in node:
                raise CalibrationError(
                    f"{where}: field 'pose.{key}' is missing (rvec and tvec go together)"
                )
        rvec = _floats(node['rvec'], 3, where, 'pose.rvec')
        tvec = _floats(node['tvec'], 3, where, 'pose.tvec')
        R, _ = cv2.Rodrigues(rvec.reshape(3, 1))
        return R, tvec
    if 'position' not in node:
        raise CalibrationError(f"{where}: field 'pose.position' is missing")
    position = _floats(node['position'], 3, where, 'pose.position')
    if 'orientation' in node:
        q = node['orientation']
        if isinstance(q, dict):
            try:
                q = [q['x'], q['y'], q['z'], q['w']]
            except KeyError as exc:
                raise CalibrationError(
                    f"{where}: field 'pose.orientation.{exc.args[0]}' is missing"
                ) from None
        q = _floats(q, 4, where, 'pose.orientation')
        if np.linalg.norm(q) < 1e-9:
            raise CalibrationError(f"{where}: field 'pose.orientation' is a zero quaternion")
        world_R_opt = quaternion_to_matrix(q)
    elif 'look_at' in node:
        target = _floats(node['look_at'], 3, where, 'pose.look_at')
        up = _floats(node.get('up', [0, 0, 1]), 3, where, 'pose.up')
        try:
            world_R_opt = look_at_rotation(position, target, up)
        except ValueError as exc:
            raise CalibrationError(f"{where}: field 'pose.look_at': {exc}") from None
    else:
        raise CalibrationError(
            f"{where}: field 'pose' needs 'orientation' (quaternion x, y, z, w) or 'look_at'"
        )
    R = world_R_opt.T
    return R, -R @ position


def _floats(value, n, where, name):
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise CalibrationError(
            f"{where}: field '{name}' must be {n} numbers, got {value!r}"
        ) from None
    if arr.size != n:
        raise CalibrationError(f"{where}: field '{name}' must be {n} numbers, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise CalibrationError(f"{where}: field '{name}' contains non-finite values")
    return arr


@dataclass(frozen=True)
class Rig:
    cameras: tuple[Camera, ...]
    volume: CaptureVolume = field(default_factory=CaptureVolume)
    source: str = '<rig>'

    def __iter__(self):
        return iter(self.cameras)

    def __len__(self):
        return len(self.cameras)

    def __getitem__(self, i):
        return self.cameras[i]

    @property
    def names(self) -> list[str]:
        return [c.name for c in self.cameras]

    @property
    def width(self) -> int:
        return self.cameras[0].width

    @property
    def height(self) -> int:
        return self.cameras[0].height

    def scaled(self, width: int, height: int) -> 'Rig':
        return replace(self, cameras=tuple(c.scaled(width, height) for c in self.cameras))

    def select(self, names) -> 'Rig':
        """
        Return the rig with only these cameras, in this order (the first gives the set stamp).

        ValueError names the rig's cameras when a name is unknown, repeated or none is given (an
        unknown one first: 'cam_x, cam_y are not in the rig (its cameras: a, b)').
        """
        names = list(names)
        by_name = {c.name: c for c in self.cameras}
        unknown = [n for n in names if n not in by_name]
        if unknown:
            raise ValueError(
                f'{", ".join(unknown)} {"is" if len(unknown) == 1 else "are"} not in the rig '
                f'(its cameras: {", ".join(by_name)})'
            )
        if not names or len(set(names)) != len(names):
            raise ValueError(
                f'must be distinct names from the rig ({", ".join(by_name)}), got {names}'
            )
        return replace(self, cameras=tuple(by_name[n] for n in names))

    def at_resolution(self, resolution) -> 'Rig':
        w, h = parse_resolution(resolution)
        return self.scaled(w, h)

    @property
    def warnings(self) -> list[str]:
        """Return what is suspect about these cameras but not refused (one camera far out)."""
        far = far_camera(self.cameras, self._where)[0]
        return [far] if far else []

    def _where(self, cam) -> str:
        return f"{self.source}: camera '{cam.name}'"


def _width_height(value) -> tuple[int, int]:
    if isinstance(value, str):
        try:
            w, h = (int(v) for v in value.lower().replace('*', 'x').split('x'))
        except ValueError:
            raise ValueError(f"resolution must look like '160x120', got {value!r}") from None
        return w, h
    w, h = (int(v) for v in value)
    return w, h


def parse_resolution(value) -> tuple[int, int]:
    """
    Return (width, height) of '160x120' or (160, 120): any image size from 16x16 to 4096x4096.

    Rigs and maps are scaled to such sizes; the estimator's working resolution is narrower, see
    :func:`working_resolution`.
    """
    w, h = _width_height(value)
    if not (16 <= w <= 4096 and 16 <= h <= 4096):
        raise ValueError(f'resolution must be between 16x16 and 4096x4096, got {w}x{h}')
    return w, h


# The working resolutions the estimator supports (Table 1's 80x60 .. 640x480; README "Resolution"):
# the same in the parameter descriptions, both nodes, the offline tools and the benchmarks.
WORKING_WIDTHS = (80, 640)
WORKING_RESOLUTIONS = '4:3, width 80..640'


def working_resolution(value) -> tuple[int, int]:
    """
    Return (width, height) of a working resolution: 4:3 with a width of 80 .. 640.

    ValueError says what is allowed and what was given.
    """
    w, h = _width_height(value)
    if not WORKING_WIDTHS[0] <= w <= WORKING_WIDTHS[1] or 3 * w != 4 * h:
        raise ValueError(
            f'resolution must be {WORKING_RESOLUTIONS} (80x60, 160x120, 320x240, 640x480, ...), '
            f'got {w}x{h}'
        )
    return w, h


# Rig.source of the built-in rig, what a run without rig_file uses.
DEFAULT_RIG_SOURCE = 'silpose_ros/data/default_rig.yaml'


def load_rig(path: str | Path | None = None, intrinsics_optional: bool = False) -> Rig:
    """
    Load a rig YAML file (``None``: the built-in default rig).

    Format::

        capture_volume: {lower: [-4, -2, 0], upper: [4, 2, 2]}   # optional, world frame, metres
        cameras:
          - name: cam_a
            calibration: cam_a.yaml   # camera_calibration_parsers file, relative to the rig file
            # or camera_info: {image_width: ..., camera_matrix: {...}, ...} inline
            pose:                     # the optical frame in the world
              position: [x, y, z]
              orientation: [qx, qy, qz, qw]   # world_R_optical
              # or look_at: [x, y, z] (+ optional up), or rvec / tvec (OpenCV, world -> camera)

    With ``intrinsics_optional`` a camera may give only its pose (intrinsics from camera_info).
    """
    if path is None:
        text = (resources.files('silpose_ros') / 'data' / 'default_rig.yaml').read_text()
        source, base = DEFAULT_RIG_SOURCE, None
        spec = parse_yaml(text, source, CalibrationError)
    else:
        source, base = str(path), Path(path).parent
        if not Path(path).is_absolute() and not Path(path).exists():
            # a rig_file in a parameter file reads as if beside it; say where it was looked for
            raise CalibrationError(
                f'{path}: no such rig file: {os.path.abspath(path)} (a relative path is taken '
                'from the folder you run in)'
            )
        spec = read_yaml(path, 'rig file', CalibrationError)
    return rig_from_dict(spec, source, base, intrinsics_optional)


# The stand-in intrinsics of a camera whose rig entry gives only a pose (until camera_info).
PLACEHOLDER_INFO = {'image_width': 640, 'image_height': 480,
                    'camera_matrix': {'rows': 3, 'cols': 3,
                                      'data': [500, 0, 319.5, 0, 500, 239.5, 0, 0, 1]}}


def rig_from_dict(
    spec, source: str = '<rig>', base: Path | None = None, intrinsics_optional: bool = False
) -> Rig:
    if not isinstance(spec, dict) or 'cameras' not in spec:
        raise CalibrationError(f"{source}: field 'cameras' is missing")
    cams_spec = spec['cameras']
    if not isinstance(cams_spec, list) or not cams_spec:
        raise CalibrationError(f"{source}: field 'cameras' must be a non-empty list")
    vol = CaptureVolume()
    if 'capture_volume' in spec:
        vs = spec['capture_volume'] or {}
        if not isinstance(vs, dict):
            raise CalibrationError(
                f"{source}: field 'capture_volume' must be a mapping with lower and upper, "
                f'got {vs!r}'
            )
        lo = _floats(vs.get('lower'), 3, source, 'capture_volume.lower')
        hi = _floats(vs.get('upper'), 3, source, 'capture_volume.upper')
        if not np.all(lo < hi):
            raise CalibrationError(f"{source}: field 'capture_volume': lower must be below upper")
        vol = CaptureVolume(lo, hi)
    cameras = []
    for i, cs in enumerate(cams_spec):
        if not isinstance(cs, dict):
            raise CalibrationError(f'{source}: cameras[{i}] must be a mapping')
        name = cs.get('name')
        if not name:
            raise CalibrationError(f"{source}: cameras[{i}]: field 'name' is missing")
        where = f"{source}: camera '{name}'"
        if 'calibration' in cs:
            cal_path = Path(cs['calibration'])
            if base is not None and not cal_path.is_absolute():
                cal_path = base / cal_path
            try:
                _, raw = load_camera_info(cal_path)
            except CalibrationError as exc:
                raise CalibrationError(f'{where}: {exc}') from None
        elif 'camera_info' in cs:
            _, raw = parse_camera_info(cs['camera_info'], f'{where}: camera_info')
        elif intrinsics_optional:
            _, raw = parse_camera_info(PLACEHOLDER_INFO, where)
        else:
            raise CalibrationError(
                f"{where}: needs 'calibration' (a file) or 'camera_info' (inline), or "
                "intrinsics_source 'topic' or 'auto' (intrinsics from its camera_info topic)"
            )
        if 'pose' not in cs:
            raise CalibrationError(f"{where}: field 'pose' is missing")
        R, t = _pose(cs['pose'], where)
        cam = Camera(
            str(name),
            raw.width,
            raw.height,
            raw.rectified_K(),
            raw.R_rect @ R,
            raw.R_rect @ t,
            raw,
            'calibration' in cs or 'camera_info' in cs,
        )
        seen = cam.sees(vol.sample_points())
        if cam.has_intrinsics and not seen.any():
            raise CalibrationError(
                f'{where}: the camera cannot see any part of the capture volume '
                f"{vol.lower.tolist()}..{vol.upper.tolist()} (check 'pose')"
            )
        cameras.append(cam)
    names = [c.name for c in cameras]
    if len(set(names)) != len(names):
        raise CalibrationError(f'{source}: camera names must be unique, got {names}')
    rig = Rig(tuple(cameras), vol, source)
    far, away = far_camera(rig.cameras, rig._where)
    if away:  # far out and looking elsewhere: a typo (Rig.warnings has the other kind)
        raise CalibrationError(far)
    return rig


def default_rig(resolution=None) -> Rig:
    rig = load_rig(None)
    return rig.at_resolution(resolution) if resolution is not None else rig


def downscale_mask(mask: np.ndarray, width: int, height: int) -> np.ndarray:
    """
    Silhouette at another resolution.

    area-average, then a pixel is set when at least half of it was.

    This is the image-side twin of :meth:`Camera.scaled` (INTER_AREA keeps the pixel-centre mapping
    used there).
    """
    import cv2

    if mask.shape[:2] == (height, width):
        return mask.astype(bool)
    small = cv2.resize(
        mask.astype(np.float32), (int(width), int(height)), interpolation=cv2.INTER_AREA
    )
    return small >= 0.5
