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
Messages as rosbags typestore objects.

Builders for what the package writes (serialise them with ``BagWriter.write``), and image decoding
for what it reads.

Builders use the ROS 2 Jazzy definitions, the ones this package writes. Decoding
(``image_to_array``, ``compressed_to_array``) turns ``sensor_msgs/Image`` and
``sensor_msgs/CompressedImage`` into numpy arrays: ``(H, W)`` uint8/uint16 for mono, ``(H, W, 3)``
uint8 RGB for colour. Raw images go through ``silpose_ros.core.images.decode_image``, the decoder
the live nodes use; both work for rosbags and rclpy message objects.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from rosbags.typesys import get_typestore, Stores
from silpose_ros.bag.errors import ImageDecodeError
from silpose_ros.core.markers import keypoint_marker_specs
from silpose_ros.core.stamps import from_ns


IMAGE_TYPE = 'sensor_msgs/msg/Image'
COMPRESSED_TYPE = 'sensor_msgs/msg/CompressedImage'
TF_TYPE = 'tf2_msgs/msg/TFMessage'
STRING_TYPE = 'std_msgs/msg/String'


def jazzy_typestore():
    """
    Return a fresh typestore with the ROS 2 Jazzy message definitions.

    (the ones this package writes).
    """
    return get_typestore(Stores.ROS2_JAZZY)


_T = jazzy_typestore()


def type_hash(msgtype: str) -> str:
    """
    Return the RIHS01 type-description hash of a Jazzy message type.

    "" for a type Jazzy lacks.
    """
    return _T.hash_rihs01(msgtype) if msgtype in _T.types else ''


def _cls(name: str):
    return _T.types[name]


# ----------------------------------------------------------------------------------------------------------------
# Builders


def time_msg(stamp_ns: int):
    sec, nanosec = from_ns(stamp_ns)
    return _cls('builtin_interfaces/msg/Time')(sec=sec, nanosec=nanosec)


def header(stamp_ns: int, frame_id: str = ''):
    return _cls('std_msgs/msg/Header')(stamp=time_msg(stamp_ns), frame_id=frame_id)


def clock_msg(stamp_ns: int):
    return _cls('rosgraph_msgs/msg/Clock')(clock=time_msg(stamp_ns))


def float64_msg(value: float):
    return _cls('std_msgs/msg/Float64')(data=float(value))


def float32_msg(value: float):
    return _cls('std_msgs/msg/Float32')(data=float(value))


def string_msg(text: str):
    return _cls(STRING_TYPE)(data=str(text))


def tf_msg(transforms: Sequence, stamp_ns: int):
    """
    Return a ``tf2_msgs/TFMessage`` of :class:`~silpose_ros.core.tf_frames.FrameTransform` s.

    Each ``geometry_msgs/TransformStamped`` is stamped ``stamp_ns``: ``parent -> child``, as
    :mod:`silpose_ros.ros.tf_publish` publishes them live.
    """
    T = _T.types
    out = []
    for t in transforms:
        x, y, z = (float(v) for v in t.translation)
        qx, qy, qz, qw = (float(v) for v in t.rotation)
        out.append(T['geometry_msgs/msg/TransformStamped'](
            header=header(stamp_ns, t.parent),
            child_frame_id=t.child,
            transform=T['geometry_msgs/msg/Transform'](
                translation=T['geometry_msgs/msg/Vector3'](x=x, y=y, z=z),
                rotation=T['geometry_msgs/msg/Quaternion'](x=qx, y=qy, z=qz, w=qw),
            ),
        ))
    return _cls(TF_TYPE)(transforms=out)


def joint_state_msg(
    names: Sequence[str],
    positions,
    stamp_ns: int,
    frame_id: str = '',
    velocities=None,
    efforts=None,
):
    positions = np.asarray(positions, dtype=np.float64).reshape(-1)
    if len(names) != positions.size:
        raise ValueError(f'{len(names)} joint names but {positions.size} positions')
    empty = np.zeros(0, np.float64)
    return _cls('sensor_msgs/msg/JointState')(
        header=header(stamp_ns, frame_id),
        name=list(names),
        position=positions,
        velocity=empty if velocities is None else np.asarray(velocities, np.float64).reshape(-1),
        effort=empty if efforts is None else np.asarray(efforts, np.float64).reshape(-1),
    )


def image_msg(array: np.ndarray, stamp_ns: int, frame_id: str = '', encoding: str | None = None):
    """
    Build a ``sensor_msgs/Image`` from a numpy array.

    (H, W) uint8 -> mono8, (H, W) uint16 -> mono16, (H, W, 3) -> rgb8 (or ``encoding='bgr8'`` when
    the array is BGR), (H, W, 4) -> rgba8. ``step = width * bytes_per_pixel``.
    """
    a = np.ascontiguousarray(array)
    if a.ndim == 2:
        enc = encoding or ('mono16' if a.dtype == np.uint16 else 'mono8')
        ch = 1
    elif a.ndim == 3 and a.shape[2] in (3, 4):
        enc = encoding or ('rgb8' if a.shape[2] == 3 else 'rgba8')
        ch = a.shape[2]
    else:
        raise ValueError(f'image array must be (H, W), (H, W, 3) or (H, W, 4), got {a.shape}')
    if enc == 'mono16':
        a = a.astype('<u2')
    elif a.dtype != np.uint8:
        raise ValueError(f'{enc} needs uint8 data, got {a.dtype}')
    h, w = a.shape[:2]
    return _cls('sensor_msgs/msg/Image')(
        header=header(stamp_ns, frame_id),
        height=h,
        width=w,
        encoding=enc,
        is_bigendian=0,
        step=w * ch * a.dtype.itemsize,
        data=a.reshape(-1).view(np.uint8),
    )


def compressed_image_msg(
    array: np.ndarray, stamp_ns: int, frame_id: str = '', codec: str = 'jpeg', quality: int = 95
):
    """
    Build a ``sensor_msgs/CompressedImage`` from a numpy array (mono or RGB).

    With image_transport's format string.
    """
    import cv2

    a = np.ascontiguousarray(array)
    if codec not in ('jpeg', 'png'):
        raise ValueError(f"codec must be 'jpeg' or 'png', got {codec!r}")
    if a.ndim == 2:
        orig, coded, src = 'mono8', 'mono8', a
    elif a.ndim == 3 and a.shape[2] == 3:
        orig, coded, src = 'rgb8', 'bgr8', a[:, :, ::-1]
    else:
        raise ValueError(f'compressed images must be (H, W) or (H, W, 3), got {a.shape}')
    params = (
        [cv2.IMWRITE_JPEG_QUALITY, int(quality)]
        if codec == 'jpeg'
        else [cv2.IMWRITE_PNG_COMPRESSION, 3]
    )
    ok, enc = cv2.imencode(
        '.jpg' if codec == 'jpeg' else '.png', np.ascontiguousarray(src), params
    )
    if not ok:
        raise ValueError('cv2.imencode failed')
    return _cls('sensor_msgs/msg/CompressedImage')(
        header=header(stamp_ns, frame_id),
        format=f'{orig}; {codec} compressed {coded}',
        data=enc.reshape(-1).astype(np.uint8),
    )


def _point(x, y, z):
    return _cls('geometry_msgs/msg/Point')(x=float(x), y=float(y), z=float(z))


def _color(rgba):
    r, g, b, a = (float(v) for v in rgba)
    return _cls('std_msgs/msg/ColorRGBA')(r=r, g=g, b=b, a=a)


MARKER_TYPES = {
    'arrow': 0,
    'cube': 1,
    'sphere': 2,
    'cylinder': 3,
    'line_strip': 4,
    'line_list': 5,
    'cube_list': 6,
    'sphere_list': 7,
    'points': 8,
    'text_view_facing': 9,
    'mesh_resource': 10,
    'triangle_list': 11,
}


def marker_msg(
    points,
    stamp_ns: int,
    frame_id: str,
    *,
    ns: str = '',
    marker_id: int = 0,
    kind: str = 'sphere_list',
    scale=(0.05, 0.05, 0.05),
    color=(0.1, 0.8, 0.1, 1.0),
    colors=None,
    text: str = '',
    lifetime_s: float = 0.0,
    action: int = 0,
):
    """
    Return a ``visualization_msgs/Marker`` with identity pose.

    ``points`` (N, 3) in metres (list kinds).
    """
    T = _T.types
    pts = (
        np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if points is not None
        else np.zeros((0, 3))
    )
    pose = T['geometry_msgs/msg/Pose'](
        position=_point(0, 0, 0),
        orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0),
    )
    life_sec, life_nanosec = from_ns(round(lifetime_s * 1e9))
    return T['visualization_msgs/msg/Marker'](
        header=header(stamp_ns, frame_id),
        ns=ns,
        id=int(marker_id),
        type=MARKER_TYPES[kind],
        action=int(action),
        pose=pose,
        scale=T['geometry_msgs/msg/Vector3'](
            x=float(scale[0]), y=float(scale[1]), z=float(scale[2])
        ),
        color=_color(color),
        lifetime=T['builtin_interfaces/msg/Duration'](sec=life_sec, nanosec=life_nanosec),
        frame_locked=False,
        points=[_point(*p) for p in pts],
        colors=[_color(c) for c in colors] if colors is not None else [],
        texture_resource='',
        texture=T['sensor_msgs/msg/CompressedImage'](
            header=header(0), format='', data=np.zeros(0, np.uint8)
        ),
        uv_coordinates=[],
        text=text,
        mesh_resource='',
        mesh_file=T['visualization_msgs/msg/MeshFile'](filename='', data=np.zeros(0, np.uint8)),
        mesh_use_embedded_materials=False,
    )


def marker_array_msg(markers: Sequence):
    return _cls('visualization_msgs/msg/MarkerArray')(markers=list(markers))


def keypoint_markers(names, keypoints: np.ndarray, stamp_ns: int, frame_id: str):
    """
    ``visualization_msgs/MarkerArray`` laid out as the estimator node's ``~/keypoints``.

    (:func:`silpose_ros.core.markers.keypoint_marker_specs`).
    """
    markers = []
    for spec in keypoint_marker_specs(names, keypoints):
        m = marker_msg(
            spec.points,
            stamp_ns,
            frame_id,
            ns=spec.ns,
            marker_id=spec.id,
            kind=spec.type,
            scale=spec.scale,
            color=spec.color,
        )
        m.pose.position.x, m.pose.position.y, m.pose.position.z = spec.position
        markers.append(m)
    return marker_array_msg(markers)


DIAG_LEVELS = {'ok': 0, 'warn': 1, 'error': 2, 'stale': 3}


def diagnostic_array_msg(stamp_ns: int, statuses: Sequence[dict]):
    """
    ``diagnostic_msgs/DiagnosticArray``.

    Each status a dict with name, level ('ok'|'warn'|'error'|'stale' or 0-3), message, hardware_id
    and values (a mapping, stringified).
    """
    T = _T.types
    out = []
    for s in statuses:
        level = s.get('level', 0)
        level = DIAG_LEVELS[level.lower()] if isinstance(level, str) else int(level)
        out.append(
            T['diagnostic_msgs/msg/DiagnosticStatus'](
                level=level,
                name=str(s.get('name', '')),
                message=str(s.get('message', '')),
                hardware_id=str(s.get('hardware_id', '')),
                values=[
                    T['diagnostic_msgs/msg/KeyValue'](key=str(k), value=str(v))
                    for k, v in dict(s.get('values', {})).items()
                ],
            )
        )
    return T['diagnostic_msgs/msg/DiagnosticArray'](header=header(stamp_ns), status=out)


# ----------------------------------------------------------------------------------------------------------------
# Image decoding


def _as_bytes(data) -> np.ndarray:
    if isinstance(data, np.ndarray):
        return data.view(np.uint8).reshape(-1)
    return np.frombuffer(memoryview(data).cast('B'), dtype=np.uint8)


def image_to_array(msg) -> np.ndarray:
    """
    ``sensor_msgs/Image`` -> ``(H, W)`` mono (uint8; uint16 for mono16) or ``(H, W, 3)`` uint8 RGB.

    The decoding is ``silpose_ros.core.images.decode_image`` (the live nodes use the same
    function): mono8, mono16, rgb8, bgr8, rgba8, bgra8 (alpha dropped), yuv422/uyvy,
    yuv422_yuy2/yuyv; ``step`` and ``is_bigendian`` honoured. Works for rosbags and rclpy message
    objects. Raises ImageDecodeError.
    """
    from silpose_ros.core import images

    try:
        return images.decode_image(
            msg.height,
            msg.width,
            str(msg.encoding),
            msg.step,
            _as_bytes(msg.data),
            msg.is_bigendian,
        )
    except (
        ValueError
    ) as err:  # UnsupportedEncoding, MalformedImage, and numpy's reshape complaints
        raise ImageDecodeError(str(err)) from err


def compressed_to_array(msg) -> np.ndarray:
    """
    ``sensor_msgs/CompressedImage`` (jpeg/png, as image_transport writes it) -> array.

    :func:`silpose_ros.core.images.decode_compressed`, the one camera_sync uses live: RGB colour,
    mono for mono originals, uint16 for compressedDepth. Raises ImageDecodeError.
    """
    from silpose_ros.core.images import CorruptImage, decode_compressed

    try:
        return decode_compressed(msg.format, msg.data)
    except CorruptImage as err:
        raise ImageDecodeError(str(err)) from err
