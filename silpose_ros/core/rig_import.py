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
Another tool's calibration -> a REP 103 rig file.

No ROS here. :func:`import_rig` reads the files (:mod:`silpose_ros.core.rig_formats`), converts
the length unit to metres and the world axes to z up (``X_rig = A @ (scale * X_file)``), finds or
takes the capture volume, checks every camera against it and returns an :class:`ImportedRig`
whose :meth:`~ImportedRig.to_yaml` writes the rig file, the transform applied as a comment.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from silpose_ros.core import rig_formats
from silpose_ros.core.calibration import CalibrationError
from silpose_ros.core.cameras import matrix_to_quaternion
from silpose_ros.core.rig_checks import axis_focus, far_camera
from silpose_ros.core.rig_formats import ForeignCamera


UNITS = {'m': 1.0, 'cm': 0.01, 'mm': 0.001}
AXES = {'x': 0, 'y': 1, 'z': 2}
VOLUME_HALF_WIDTH = 1.0  # m: the automatic capture volume is 2 m x 2 m around the rig's focus
VOLUME_HEIGHT = 2.0  # m above the floor (z = 0)
# A rig that films a person: cameras within this of each other and of the capture volume, and
# not all within MIN_SPREAD of one another (no baseline for a visual hull). A file read in the
# wrong unit lands 100 or 1000 times off, far outside.
MAX_DISTANCE = 50.0  # m
MIN_SPREAD = 0.05  # m
TYPICAL_SIZE = 4.0  # m: a studio's camera distances, what a --units suggestion aims for


def parse_axis(text: str) -> np.ndarray:
    """'+z', '-y', 'x' -> a signed unit vector of the file's world."""
    t = text.strip().lower()
    sign = -1.0 if t.startswith('-') else 1.0
    t = t.lstrip('+-')
    if t not in AXES:
        raise CalibrationError(f'world axis must be one of +x -x +y -y +z -z, got {text!r}')
    v = np.zeros(3)
    v[AXES[t]] = sign
    return v


def up_transform(up: np.ndarray) -> np.ndarray:
    """Return the rotation A (X_rig = A @ X_file) that turns the file's ``up`` axis into +z."""
    z = np.asarray(up, dtype=float)
    x = np.array([0.0, 1.0, 0.0]) if abs(z[0]) > 0.5 else np.array([1.0, 0.0, 0.0])
    y = np.cross(z, x)
    return np.stack([x, y, z])


def axes_transform(text: str) -> np.ndarray:
    """'y,x,-z' (the rig's x, y, z as axes of the file's world) -> A; must be a rotation."""
    parts = [p for p in text.replace(' ', '').split(',') if p]
    if len(parts) != 3:
        raise CalibrationError(f"--world-axes needs three axes like 'y,x,-z', got {text!r}")
    A = np.stack([parse_axis(p) for p in parts])
    if abs(np.linalg.det(A) - 1.0) > 1e-9:
        raise CalibrationError(
            f'--world-axes {text!r} is not a rotation (axes repeated, or a mirror image)'
        )
    return A


def auto_up(cameras: list[ForeignCamera]) -> tuple[np.ndarray, str]:
    """
    Return the file's axis that points up, from the cameras' image-up directions.

    Rigs are mounted upright, so the mean of the cameras' 'up in the image' (optical -y, in the
    world) points up; it is snapped to the nearest axis.
    """
    ups = np.array([-c.R[1] for c in cameras])
    mean = ups.mean(axis=0)
    i = int(np.argmax(np.abs(mean)))
    if np.linalg.norm(mean) < 0.5 or abs(mean[i]) < 0.8 * np.linalg.norm(mean):
        raise CalibrationError(
            f'{cameras[0].source}: cannot tell which world axis is up from the cameras (their '
            f'image-up directions average {mean.round(2).tolist()}); give --world-up'
        )
    up = np.zeros(3)
    up[i] = np.sign(mean[i])
    return up, f"{'+' if up[i] > 0 else '-'}{'xyz'[i]}"


def auto_volume(cameras) -> tuple[np.ndarray, np.ndarray, str]:
    """Return a 2 x 2 x 2 m capture volume on the floor where the cameras look, and a note."""
    focus = axis_focus(cameras).round(3)
    lower = np.array([focus[0] - VOLUME_HALF_WIDTH, focus[1] - VOLUME_HALF_WIDTH, 0.0])
    upper = np.array([focus[0] + VOLUME_HALF_WIDTH, focus[1] + VOLUME_HALF_WIDTH, VOLUME_HEIGHT])
    note = (f'capture volume: 2 x 2 x 2 m on the floor around {_flow(focus)}, the point nearest '
            'all optical axes')
    return lower, upper, note


@dataclass
class ImportedRig:
    """Cameras in the rig's world (metres, z up), the capture volume and how we got there."""

    cameras: list[ForeignCamera]
    lower: np.ndarray
    upper: np.ndarray
    A: np.ndarray
    scale: float
    unit: str
    how: list[str] = field(default_factory=list)  # what was applied, for the file's comment
    fmt: str = ''
    title: str = ''  # the file's first comment line (default: imported by silpose rig import)
    warnings: list[str] = field(default_factory=list)  # what is suspect but not refused

    @property
    def center(self) -> np.ndarray:
        return 0.5 * (self.lower + self.upper)

    def to_dict(self) -> dict:
        return {
            'capture_volume': {'lower': self.lower.tolist(), 'upper': self.upper.tolist()},
            'cameras': [_camera_dict(c) for c in self.cameras],
        }

    def to_yaml(self, calibration_dir: Path | None = None, rig_dir: Path | None = None) -> str:
        """Return the rig file; with ``calibration_dir`` each camera's file is written there."""
        lines = [self.title or f'# Rig imported by `silpose rig import {self.fmt}` from:']
        lines += [f'#   {s}' for s in dict.fromkeys(c.source for c in self.cameras)]
        lines += [
            '# World transform applied (REP 103: metres, z up):',
            f'#   X_rig = A @ ({self.scale:g} * X_file)   (file lengths in {self.unit})',
            '#   A = ' + _flow(np.round(self.A, 9).tolist()),
        ]
        lines += [f'# {h}' for h in self.how]
        lines += [
            f'capture_volume: {{lower: {_flow(self.lower)}, upper: {_flow(self.upper)}}}',
            'cameras:',
        ]
        for c in self.cameras:
            d = _camera_dict(c)
            lines.append(f'  - name: {c.name}')
            if calibration_dir is not None:
                calibration_dir.mkdir(parents=True, exist_ok=True)
                path = calibration_dir / f'{c.name}.yaml'
                path.write_text(camera_info_yaml(d['camera_info']))
                ref = path if rig_dir is None else _relative(path, rig_dir)
                lines.append(f'    calibration: {ref}')
            else:
                lines.append('    camera_info:')
                lines += ['      ' + x for x in camera_info_yaml(d['camera_info']).splitlines()]
            pose = d['pose']
            lines.append(
                f"    pose: {{position: {_flow(pose['position'])}, "
                f"orientation: {_flow(pose['orientation'])}}}"
            )
        return '\n'.join(lines) + '\n'


def _relative(path: Path, base: Path) -> str:
    import os

    return os.path.relpath(path.resolve(), base.resolve())


def _flow(values) -> str:
    def fmt(v):
        if isinstance(v, (list, tuple, np.ndarray)):
            return _flow(v)
        v = float(v)
        return repr(0.0 if v == 0 else float(f'{v:.10g}'))

    return '[' + ', '.join(fmt(v) for v in values) + ']'


def camera_info_yaml(info: dict) -> str:
    """Return a camera_calibration_parsers file, laid out as cameracalibrator writes it."""
    out = [
        f"image_width: {info['image_width']}",
        f"image_height: {info['image_height']}",
        f"camera_name: {info['camera_name']}",
    ]
    for key in ('camera_matrix', 'distortion_model', 'distortion_coefficients',
                'rectification_matrix', 'projection_matrix'):
        v = info[key]
        if isinstance(v, dict):
            out += [f'{key}:', f"  rows: {v['rows']}", f"  cols: {v['cols']}",
                    f"  data: {_flow(v['data'])}"]
        else:
            out.append(f'{key}: {v}')
    return '\n'.join(out) + '\n'


def camera_info(name, width, height, K, D, model) -> dict:
    """Return a camera_calibration_parsers mapping; the rectified image keeps K (P = [K | 0])."""
    K = np.asarray(K, dtype=float)
    D = np.asarray(D, dtype=float).reshape(-1)
    P = np.hstack([K, np.zeros((3, 1))])
    return {
        'image_width': int(width),
        'image_height': int(height),
        'camera_name': name,
        'camera_matrix': {'rows': 3, 'cols': 3, 'data': K.reshape(-1).tolist()},
        'distortion_model': model,
        'distortion_coefficients': {'rows': 1, 'cols': int(D.size), 'data': D.tolist()},
        'rectification_matrix': {'rows': 3, 'cols': 3, 'data': np.eye(3).reshape(-1).tolist()},
        'projection_matrix': {'rows': 3, 'cols': 4, 'data': P.reshape(-1).tolist()},
    }


def _camera_dict(c: ForeignCamera) -> dict:
    return {
        'name': c.name,
        'camera_info': camera_info(c.name, c.width, c.height, c.K, c.D, c.model),
        'pose': {
            'position': c.position.tolist(),
            'orientation': matrix_to_quaternion(c.R.T).tolist(),
        },
    }


def transform(cameras, A: np.ndarray, scale: float) -> list[ForeignCamera]:
    """Cameras in the world ``X_rig = A @ (scale * X_file)``: R' = R A^T, t' = scale t."""
    return [replace(c, R=c.R @ A.T, t=scale * c.t) for c in cameras]


def rig_extent(cameras, centre) -> tuple[float, float]:
    """Return (the largest camera-to-camera distance, the largest camera-to-``centre`` one)."""
    pos = np.array([c.position for c in cameras])
    spread = float(np.max(np.linalg.norm(pos[:, None] - pos[None], axis=2)))
    return spread, float(np.max(np.linalg.norm(pos - centre, axis=1)))


def _plausible(spread: float, far: float, n: int) -> bool:
    return max(spread, far) <= MAX_DISTANCE and (n < 2 or spread >= MIN_SPREAD)


def _metres(d: float) -> str:
    if d >= 1000:
        return f'{d / 1000:.1f} km'
    return f'{d:.2f} m' if d >= 0.1 else f'{d * 1000:.1f} mm'


def _sized(cameras, unit: str, other: str, volume) -> ImportedRig:
    """Return the rig as if the file's lengths were in ``other`` (cameras are in ``unit``)."""
    cams = [replace(c, t=UNITS[other] / UNITS[unit] * c.t) for c in cameras]
    lower, upper = auto_volume(cams)[:2] if volume is None else volume
    return ImportedRig(cams, np.asarray(lower, float), np.asarray(upper, float), np.eye(3),
                       UNITS[other], other)


def units_hint(cameras, unit: str, volume=None) -> tuple[str, str] | None:
    """
    Return the other --units that gives a plausible, checked rig and its size in words, or None.

    The one whose size is nearest a room's (TYPICAL_SIZE) wins, and only if it is nearer than the
    rig read in ``unit``: a rig 1000 times too big is often only 10 times too big in the unit
    between, and a room-sized rig that fails a check has another fault.
    """
    def off(spread, far):
        size = max(spread, far)
        # cameras all at the volume centre have no size that any unit could make a room's
        return abs(np.log(size / TYPICAL_SIZE)) if size > 0 else np.inf

    lower, upper = auto_volume(cameras)[:2] if volume is None else volume
    centre = 0.5 * (np.asarray(lower, float) + np.asarray(upper, float))
    found = []
    now = off(*rig_extent(cameras, centre))
    for other in UNITS:
        if other == unit:
            continue
        rig = _sized(cameras, unit, other, volume)
        spread, far = rig_extent(rig.cameras, rig.center)
        if not _plausible(spread, far, len(cameras)):
            continue
        try:
            check_rig(rig)
        except CalibrationError:
            continue
        if off(spread, far) < now:
            found.append((off(spread, far), other, spread, far))
    if not found:
        return None
    _, other, spread, far = min(found)
    apart = f'cameras {_metres(spread)} apart, ' if len(cameras) > 1 else ''
    return other, f'--units {other} gives {apart}{_metres(far)} from the capture volume centre'


def check_units(rig: ImportedRig, volume=None) -> None:
    """
    Refuse a rig whose size says its file was read in the wrong length unit.

    ``rig.cameras`` are in metres, read as ``rig.unit``; the error says which --units gives a rig
    of a plausible size, if one does.
    """
    cameras = rig.cameras
    n = len(cameras)
    spread, far = rig_extent(cameras, rig.center)
    if _plausible(spread, far, n):
        return
    size = (f'the cameras are up to {_metres(spread)} apart and up to {_metres(far)} from the '
            'capture volume centre' if n > 1 else f'the camera is {_metres(far)} from the '
            'capture volume centre')
    sources = list(dict.fromkeys(c.source for c in cameras))
    where = sources[0] + (f' (and {len(sources) - 1} more)' if len(sources) > 1 else '')
    msg = (f'{where}: with --units {rig.unit} {size}: not a mocap rig (cameras within '
           f'{MAX_DISTANCE:g} m of each other and of the volume'
           + (f', at least {MIN_SPREAD * 100:g} cm apart' if n > 1 else '') + '); ')
    hint = units_hint(cameras, rig.unit, volume)
    if hint is not None:
        raise CalibrationError(msg + f"the file's lengths are probably in {hint[0]}: {hint[1]}")
    if volume is not None:
        lower, upper, _ = auto_volume(cameras)
        if _plausible(*rig_extent(cameras, 0.5 * (lower + upper)), n):
            # the cameras make a rig around where they look: the volume given is what is off
            raise CalibrationError(
                msg + 'the cameras make a rig of a plausible size around the point they look '
                f'at, {_flow(0.5 * (lower + upper))}: check --capture-volume (rig world, metres), '
                'or leave it out for 2 x 2 x 2 m there')
    limit = (f' (a rig over {MAX_DISTANCE:g} m cannot be imported: no option lifts the limit)'
             if max(spread, far) > MAX_DISTANCE else '')
    also = ' and --capture-volume' if volume is not None else ''
    raise CalibrationError(
        msg + f'no --units gives a rig of that size: check the translations{also}{limit}')


def check_rig(rig: ImportedRig) -> None:
    """
    Each camera faces the capture volume and sees its centre inside the image.

    The error names the file, the camera and the field of the pose.
    """
    import cv2

    centre = rig.center
    for c in rig.cameras:
        field_names = f"'{c.rotation_field}'/'{c.translation_field}'"
        depth = (c.R @ centre + c.t)[2]
        if depth <= 0:
            raise CalibrationError(
                f'{c.where}: fields {field_names}: the camera faces away from the capture volume '
                f'(its centre {_flow(centre)} m lies {-depth:.2f} m behind it)'
            )
        dist = c.D if c.model != 'equidistant' else np.zeros(5)
        uv = cv2.projectPoints(
            centre.reshape(1, 3), cv2.Rodrigues(c.R)[0], c.t, c.K, dist
        )[0].reshape(2)
        if not (-0.5 <= uv[0] <= c.width - 0.5 and -0.5 <= uv[1] <= c.height - 0.5):
            raise CalibrationError(
                f'{c.where}: fields {field_names}: the capture volume centre {_flow(centre)} m '
                f'projects to ({uv[0]:.0f}, {uv[1]:.0f}), outside the {c.width}x{c.height} image'
            )


def import_rig(fmt, files, *, names=None, units=None, world_up=None, world_axes=None,
               volume=None, size=None) -> ImportedRig:
    """
    Read another tool's calibration and return the checked rig in REP 103.

    ``names`` renames the cameras in file order; ``units`` is the file's length unit (default:
    the format's); ``world_up`` ('+z', '-y', ...; default: found from the cameras) or
    ``world_axes`` ('y,x,-z': the rig's axes in the file's) fixes the axes; ``volume`` is
    (lower, upper) in the rig's world, default 2 m x 2 m x 2 m around the point the cameras
    look at, on the floor.
    """
    fmt = rig_formats.format_name(fmt)
    cameras = rig_formats.read(fmt, files, size)
    how = []
    if names:
        if len(names) != len(cameras):
            raise CalibrationError(
                f'--names gives {len(names)} names for {len(cameras)} cameras '
                f'({", ".join(c.name for c in cameras)})'
            )
        cameras = [replace(c, name=rig_formats.camera_name(n)) for c, n in zip(cameras, names)]
    seen = [c.name for c in cameras]
    if len(set(seen)) != len(seen):
        raise CalibrationError(
            f'camera names must be unique, got {seen}; give --names (one per camera)'
        )
    unit = units or rig_formats.FORMATS[fmt][1]
    if unit not in UNITS:
        raise CalibrationError(f'--units must be one of {", ".join(UNITS)}, got {unit!r}')
    if world_axes:
        A = axes_transform(world_axes)
        how.append(f'axes given: the rig x, y, z are the file axes {world_axes}')
    else:
        if world_up:
            up, label = parse_axis(world_up), world_up
            how.append(f'world up given: the file axis {label}')
        else:
            up, label = auto_up(cameras)
            how.append(f"world up found from the cameras' image-up directions: the file axis "
                       f'{label}')
        A = up_transform(up)
    if fmt == 'toml' and all(c.model == 'plumb_bob' and np.all(np.abs(c.D[:2]) < 0.005)
                             for c in cameras):
        how.append('note: the distortions are tiny; a Pose2Sim TOML converted from Qualisys '
                   'holds them divided by 64: import the .qca.txt (format qualisys) instead')
    cameras = transform(cameras, A, UNITS[unit])
    for c in cameras:
        if c.size_from:
            how.append(f'{c.name}: image size {c.width}x{c.height} from {c.size_from}')
    if volume is None:
        lower, upper, note = auto_volume(cameras)
        how.append(note)
    else:
        lower, upper = (np.asarray(v, dtype=float).reshape(3) for v in volume)
        if not np.all(lower < upper):
            raise CalibrationError('--capture-volume: lower must be below upper')
    rig = ImportedRig(cameras, lower, upper, A, UNITS[unit], unit, how, fmt)
    check_units(rig, volume)
    # before check_rig: a camera that a typo put far out also misses the volume centre, and this
    # says why
    far, away = far_camera(cameras, lambda c: c.where)
    if away:
        raise CalibrationError(far)
    if far:
        rig.warnings.append(far)
    try:
        check_rig(rig)
    except CalibrationError as exc:
        # a rig of a size we accept can still be read in the wrong unit (cm for m: cameras
        # inside the 2 m volume); say so when another unit gives a rig that passes
        hint = units_hint(cameras, unit, volume)
        if hint is None:
            raise
        raise CalibrationError(f'{exc}; or the file is not in {unit}: {hint[1]}') from None
    return rig
