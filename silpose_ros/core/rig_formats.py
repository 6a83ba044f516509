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
Readers for the calibration files other tools write.

No ROS here. Each reader returns :class:`ForeignCamera` objects in the file's own world and units
(OpenCV convention: ``x_cam = R @ X + t``); :mod:`silpose_ros.core.rig_import` turns them into a
REP 103 rig. A bad file raises :class:`CalibrationError` naming the file, the camera and the field.

- ``opencv``: ``cv2.FileStorage`` XML, YAML or JSON, one file per camera. Node names of both
  conventions in use (``RotationVector``/``TranslationVector`` and ``RotationValues``/
  ``TranslationValues``, plus the common lower-case spellings); rotation as Rodrigues or 3x3.
- ``toml``: Pose2Sim / anipose TOML (Rodrigues ``rotation``, ``translation``, ``size`` = width x
  height, ``fisheye``), one section per camera.
- ``qualisys``: a Qualisys ``.qca.txt`` export: intrinsics in 1/64-pixel sensor units, the pose of
  the camera in the world (mm), the camera frame x right, y up, z backwards.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
import re
import tomllib
import xml.etree.ElementTree as ET

import numpy as np
from silpose_ros.core.calibration import CalibrationError


@dataclass
class ForeignCamera:
    """One camera as another tool's file gives it (its world, its length unit)."""

    name: str
    source: str  # the file it came from
    width: int
    height: int
    K: np.ndarray
    D: np.ndarray
    model: str  # plumb_bob or equidistant
    R: np.ndarray  # world -> camera (OpenCV optical frame)
    t: np.ndarray  # in the file's length unit
    rotation_field: str = 'rotation'
    translation_field: str = 'translation'
    size_from: str = ''  # where the image size came from, when not from the file itself

    @property
    def where(self) -> str:
        return f"{self.source}: camera '{self.name}'"

    @property
    def position(self) -> np.ndarray:
        return -self.R.T @ self.t


FORMATS = {
    # name -> (reader, default length unit, aliases)
    'opencv': ('read_opencv', 'mm', ('xml', 'filestorage')),
    'toml': ('read_toml', 'm', ('pose2sim', 'anipose')),
    'qualisys': ('read_qualisys', 'mm', ('qca',)),
}


def format_name(name: str) -> str:
    """Return the canonical format name for a name or alias; CalibrationError lists them."""
    key = name.lower()
    for fmt, (_, _, aliases) in FORMATS.items():
        if key == fmt or key in aliases:
            return fmt
    known = ', '.join(f'{f} ({", ".join(a)})' for f, (_, _, a) in FORMATS.items())
    raise CalibrationError(f'unknown calibration format {name!r}; known: {known}')


def read(fmt: str, files, size=None) -> list[ForeignCamera]:
    """Read the files of one format; ``size`` (w, h) fills in an image size a file lacks."""
    fmt = format_name(fmt)
    files = [Path(f) for f in files]
    if not files:
        raise CalibrationError('no calibration files given')
    for f in files:
        if not f.is_file():
            raise CalibrationError(f'{f}: no such file')
    reader = globals()[FORMATS[fmt][0]]
    if fmt == 'opencv':
        return [reader(f, size) for f in files]
    cams = []
    for f in files:
        cams += reader(f)
    return cams


def camera_name(text: str) -> str:
    """Return a camera name as REP 144 wants it: lowercase, underscores."""
    name = re.sub(r'[^a-z0-9]+', '_', str(text).lower()).strip('_')
    return name or 'cam'


def _array(value, where, field, shapes):
    """Numbers of one of the allowed sizes; the error names the field and the sizes wanted."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise CalibrationError(
            f"{where}: field '{field}' must be numbers, got {value!r}"
        ) from None
    if arr.size not in shapes:
        want = ' or '.join(str(s) for s in shapes)
        raise CalibrationError(
            f"{where}: field '{field}' must have {want} values, got shape "
            f"{'x'.join(map(str, arr.shape)) or 'scalar'}"
        )
    if not np.all(np.isfinite(arr)):
        raise CalibrationError(f"{where}: field '{field}' contains non-finite values")
    return arr.reshape(-1)


def _intrinsic(K, where, field):
    K = _array(K, where, field, (9,)).reshape(3, 3)
    if K[0, 0] <= 0 or K[1, 1] <= 0 or not np.allclose(K[2], [0, 0, 1]) or K[1, 0] != 0:
        raise CalibrationError(
            f"{where}: field '{field}' is not an intrinsic matrix (positive fx, fy and last row "
            f'0 0 1), got {K.tolist()}'
        )
    return K


def _rotation(value, where, field):
    """Rodrigues vector (3) or a 3x3 rotation matrix -> world -> camera rotation."""
    import cv2

    arr = _array(value, where, field, (3, 9))
    if arr.size == 3:
        return cv2.Rodrigues(arr.reshape(3, 1))[0]
    R = arr.reshape(3, 3)
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-4) or np.linalg.det(R) < 0:
        raise CalibrationError(f"{where}: field '{field}' is not a rotation matrix")
    return R


def _distortion(value, where, field, fisheye=False):
    D = _array(value, where, field, (4,) if fisheye else (0, 4, 5, 8, 12, 14))
    if fisheye:
        return D, 'equidistant'
    if D.size == 0:
        return np.zeros(5), 'plumb_bob'
    if D.size == 4:
        D = np.append(D, 0.0)
    return D, ('plumb_bob' if D.size == 5 else 'rational_polynomial')


def _size(value, where, field):
    arr = _array(value, where, field, (2,))
    w, h = int(round(arr[0])), int(round(arr[1]))
    if w <= 0 or h <= 0 or abs(arr[0] - w) > 1e-6 or abs(arr[1] - h) > 1e-6:
        raise CalibrationError(
            f"{where}: field '{field}' must be two positive integers, got {arr}"
        )
    return w, h


# ----------------------------------------------------------------------------------------------
# OpenCV FileStorage
OPENCV_NODES = {
    # what -> node names tried in order (both conventions of studio_4cam_background first)
    'K': ('CameraMatrix', 'camera_matrix', 'cameraMatrix', 'K', 'intrinsic', 'Intrinsics', 'M'),
    'D': (
        'DistortionCoeffs', 'distortion_coefficients', 'dist_coeffs', 'distCoeffs',
        'Distortion', 'D', 'dist',
    ),
    'rotation': ('RotationVector', 'RotationValues', 'rvec', 'rotation', 'R', 'Rotation'),
    'translation': (
        'TranslationVector', 'TranslationValues', 'tvec', 'translation', 'T', 'Translation',
    ),
    'width': ('image_width', 'ImageWidth', 'imageWidth', 'width'),
    'height': ('image_height', 'ImageHeight', 'imageHeight', 'height'),
    'size': ('image_size', 'imageSize', 'ImageSize', 'size'),
}


def _open_filestorage(path: Path):
    import cv2

    head = path.read_bytes()[:4096]
    if b'\0' in head:
        raise CalibrationError(f'{path}: not an OpenCV FileStorage file (binary data)')
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
        ok = fs.isOpened()
    except (cv2.error, SystemError, ValueError) as exc:
        # cv2 raises cv2.error, or a SystemError wrapping it, for a file it cannot parse
        cause = exc.__cause__ or exc.__context__ or exc
        text = str(cause).strip()
        reason = text.splitlines()[-1].strip() if text else 'unreadable'
        raise CalibrationError(
            f'{path}: not an OpenCV FileStorage file (XML, YAML or JSON): {reason}'
        ) from None
    if not ok:
        raise CalibrationError(f'{path}: not an OpenCV FileStorage file (XML, YAML or JSON)')
    return fs


def _node(fs, what, where):
    """
    Return (node name, value) of the first node present for ``what``, or (None, None).

    A node cv2 cannot read (a mapping without a matrix's fields, say) is a CalibrationError.
    """
    import cv2

    for name in OPENCV_NODES[what]:
        try:
            return _node_value(fs, name)
        except KeyError:
            continue
        except cv2.error as exc:
            reason = str(exc).strip().splitlines()[-1].strip() if str(exc).strip() else ''
            raise CalibrationError(
                f"{where}: node '{name}' cannot be read as numbers ({reason})"
            ) from None
    return None, None


def _node_value(fs, name):
    """Return (name, value) of node ``name``; KeyError when it is absent."""
    node = fs.getNode(name)
    if node.empty() or node.isNone():
        raise KeyError(name)
    if node.isSeq():  # a plain list (of lists) of numbers; mat() reads only !!opencv-matrix
        return name, np.array(_seq_numbers(node, name))
    if node.isMap():
        return name, _matrix(node)
    if node.isString():
        return name, node.string()
    return name, node.real()


def _matrix(node) -> np.ndarray:
    """
    Return an !!opencv-matrix node's values (rows x cols); cv2.error when it is not one.

    Read field by field rather than with ``node.mat()``: on some malformed matrices (a ``dt`` or
    ``data`` that does not match) cv2 aborts the whole process instead of raising.
    """
    import cv2

    rows, cols, data = (node.getNode(k) for k in ('rows', 'cols', 'data'))
    if not (rows.isInt() and cols.isInt()) or not data.isSeq():
        raise cv2.error('not a matrix: it needs integer rows and cols and a data list')
    r, c = int(rows.real()), int(cols.real())
    values = _seq_numbers(data, '')
    if not (0 < r <= 64 and 0 < c <= 64) or len(values) != r * c:
        raise cv2.error(f'{r}x{c} matrix with {len(values)} values')
    return np.array(values, dtype=np.float64).reshape(r, c)


def _seq_numbers(node, name) -> list:
    """Return the numbers of a sequence node, nested sequences flattened; cv2.error otherwise."""
    import cv2

    out = []
    for i in range(node.size()):
        item = node.at(i)
        if item.isSeq():
            out += _seq_numbers(item, name)
        elif item.isInt() or item.isReal():
            out.append(item.real())
        else:
            raise cv2.error(f'item {i} is not a number')
    return out


def read_opencv(path: Path, size=None) -> ForeignCamera:
    """One camera from an OpenCV FileStorage file (XML, YAML or JSON)."""
    fs = _open_filestorage(path)
    try:
        name = camera_name(path.parent.name if path.parent.name else path.stem)
        where = f"{path}: camera '{name}'"
        found = {what: _node(fs, what, where) for what in OPENCV_NODES}
    finally:
        fs.release()
    for what in ('K', 'rotation', 'translation'):
        if found[what][0] is None:
            names = ' or '.join(OPENCV_NODES[what][:3])
            raise CalibrationError(f'{where}: node {names} is missing')
    kname, K = found['K']
    K = _intrinsic(K, where, kname)
    dname, D = found['D']
    D, model = _distortion([] if D is None else D, where, dname or 'DistortionCoeffs')
    rname, rot = found['rotation']
    tname, tvec = found['translation']
    R = _rotation(rot, where, rname)
    t = _array(tvec, where, tname, (3,))
    size_from = ''
    if found['width'][0] and found['height'][0]:
        (wname, width), (hname, height) = found['width'], found['height']
        w, h = _size([_array(width, where, wname, (1,))[0], _array(height, where, hname, (1,))[0]],
                     where, f'{wname}/{hname}')
    elif found['size'][0]:
        w, h = _size(found['size'][1], where, found['size'][0])
    elif size is not None:
        (w, h), size_from = size, '--size'
    else:
        (w, h), size_from = _size_from_video(path, where)
    return ForeignCamera(name, str(path), w, h, K, D, model, R, t, rname, tname, size_from)


VIDEO_SUFFIXES = ('.avi', '.mp4', '.mkv', '.mov', '.webm', '.mpg', '.mpeg')


def _size_from_video(path: Path, where):
    """Return the image size of a video next to the calibration (the file has none)."""
    import cv2

    for video in sorted(p for p in path.parent.iterdir() if p.suffix.lower() in VIDEO_SUFFIXES):
        cap = cv2.VideoCapture(str(video))
        try:
            w = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
            h = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        finally:
            cap.release()
        if w > 0 and h > 0:
            return (w, h), str(video)
    raise CalibrationError(
        f"{where}: field 'image size' is missing (no image_width/image_height node and no video "
        'next to the file); give --size WxH'
    )


# ----------------------------------------------------------------------------------------------
# Pose2Sim / anipose TOML
def read_toml(path: Path) -> list[ForeignCamera]:
    """Every camera section of a Pose2Sim / anipose calibration TOML."""
    try:
        spec = tomllib.loads(path.read_text(encoding='utf-8'))
    except UnicodeDecodeError:
        raise CalibrationError(f'{path}: not a text TOML file (binary data)') from None
    except tomllib.TOMLDecodeError as exc:
        raise CalibrationError(f'{path}: not valid TOML ({exc})') from None
    cams = []
    for section, cs in spec.items():
        if not isinstance(cs, dict) or section == 'metadata':
            continue
        name = camera_name(cs.get('name', section))
        where = f"{path}: camera '{name}'"
        for key in ('size', 'matrix', 'rotation', 'translation'):
            if key not in cs:
                raise CalibrationError(f"{where}: field '{key}' is missing")
        fisheye = cs.get('fisheye', False)
        if not isinstance(fisheye, bool):
            raise CalibrationError(f"{where}: field 'fisheye' must be true or false")
        w, h = _size(cs['size'], where, 'size')
        K = _intrinsic(cs['matrix'], where, 'matrix')
        D, model = _distortion(cs.get('distortions', []), where, 'distortions', fisheye)
        R = _rotation(cs['rotation'], where, 'rotation')
        t = _array(cs['translation'], where, 'translation', (3,))
        cams.append(ForeignCamera(name, str(path), w, h, K, D, model, R, t))
    if not cams:
        raise CalibrationError(
            f'{path}: no camera sections (tables with size, matrix, rotation, translation)'
        )
    return cams


# ----------------------------------------------------------------------------------------------
# Qualisys .qca.txt
QCA_UNITS = 64.0  # focalLength*/centerPoint* are in 1/64 pixel (sensor units)
# The Qualisys camera frame is x right, y up, z backwards; OpenCV's is x right, y down, z forward.
QCA_TO_OPTICAL = np.diag([1.0, -1.0, -1.0])


def _attrs(elem, keys, where, tag):
    if elem is None:
        raise CalibrationError(f"{where}: element '{tag}' is missing")
    out = {}
    for key in keys:
        if key not in elem.attrib:
            raise CalibrationError(f"{where}: field '{tag}.{key}' is missing")
        try:
            out[key] = float(elem.attrib[key])
        except ValueError:
            raise CalibrationError(
                f"{where}: field '{tag}.{key}' must be a number, got {elem.attrib[key]!r}"
            ) from None
        if not np.isfinite(out[key]):
            raise CalibrationError(f"{where}: field '{tag}.{key}' is not finite")
    return out


def read_qualisys(path: Path) -> list[ForeignCamera]:
    """Every active camera of a Qualisys QTM calibration export (``.qca.txt``)."""
    data = path.read_bytes()
    if b'\0' in data[:4096]:
        raise CalibrationError(f'{path}: not a Qualisys .qca.txt file (binary data)')
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise CalibrationError(f'{path}: not a Qualisys .qca.txt file (XML: {exc})') from None
    cams = []
    for i, cam in enumerate(root.findall('cameras/camera')):
        name = camera_name(cam.attrib.get('serial', f'cam_{i + 1:02d}'))
        where = f"{path}: camera '{name}'"
        if cam.attrib.get('active', '1') == '0':
            continue
        view = cam.attrib.get('viewrotation', '0')
        if view not in ('0', '0.0'):
            raise CalibrationError(
                f"{where}: field 'viewrotation' is {view}; only unrotated views (0) are supported"
            )
        fov = _attrs(cam.find('fov_video'), ('left', 'top', 'right', 'bottom'), where, 'fov_video')
        w = int(fov['right'] - fov['left'] + 1)
        h = int(fov['bottom'] - fov['top'] + 1)
        if w <= 0 or h <= 0:
            raise CalibrationError(f"{where}: field 'fov_video' gives an empty image {w}x{h}")
        keys = ('focalLengthU', 'focalLengthV', 'centerPointU', 'centerPointV')
        dkeys = ('radialDistortion1', 'radialDistortion2', 'tangentalDistortion1',
                 'tangentalDistortion2')
        intr = _attrs(cam.find('intrinsic'), keys + dkeys, where, 'intrinsic')
        k3 = cam.find('intrinsic').attrib.get('radialDistortion3', '0')
        K = np.array([
            [intr['focalLengthU'] / QCA_UNITS, 0.0,
             intr['centerPointU'] / QCA_UNITS - fov['left']],
            [0.0, intr['focalLengthV'] / QCA_UNITS,
             intr['centerPointV'] / QCA_UNITS - fov['top']],
            [0.0, 0.0, 1.0],
        ])
        K = _intrinsic(K, where, 'intrinsic')
        D = np.array([intr['radialDistortion1'], intr['radialDistortion2'],
                      intr['tangentalDistortion1'], intr['tangentalDistortion2'],
                      float(k3)])
        tkeys = tuple(f'r{a}{b}' for a in '123' for b in '123') + ('x', 'y', 'z')
        tr = _attrs(cam.find('transform'), tkeys, where, 'transform')
        M = np.array([[tr[f'r{a}{b}'] for b in '123'] for a in '123'])
        # r_ab are stored column by column: world_R_qualisys = M.T
        world_R_opt = M.T @ QCA_TO_OPTICAL
        if not np.allclose(world_R_opt.T @ world_R_opt, np.eye(3), atol=1e-4):
            raise CalibrationError(f"{where}: field 'transform' r11..r33 is not a rotation")
        position = np.array([tr['x'], tr['y'], tr['z']])
        R = world_R_opt.T
        cams.append(ForeignCamera(
            name, str(path), w, h, K, D, 'plumb_bob', R, -R @ position,
            'transform.r11..r33', 'transform.x/y/z',
        ))
    if not cams:
        raise CalibrationError(f"{path}: no active 'cameras/camera' elements")
    return cams
