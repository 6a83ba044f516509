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
sensor_msgs/Image fields <-> numpy arrays.

No ROS needed for the pure functions.

Conventions:
- Decoded colour images are always ``(H, W, 3) uint8`` in **RGB** order, whatever the wire order
  (bgr8, bgra8, YUV); alpha is dropped. Mono images are ``(H, W)``: uint8 for mono8, native-endian
  uint16 for mono16.
- ``step`` (bytes per row, row padding allowed) and ``is_bigendian`` (mono16 only) are honoured.
- YUV 4:2:2 names follow ``sensor_msgs/image_encodings.hpp``: ``yuv422`` (deprecated alias of
  ``uyvy``) is U Y0 V Y1, ``yuv422_yuy2`` (deprecated alias of ``yuyv``) is Y0 U Y1 V. The colour
  conversion is OpenCV's (BT.601, limited range).

The pure functions take and return plain fields ``(height, width, encoding, step, data)`` so they
are testable without a ROS graph; :func:`image_msg_to_array` and :func:`fill_image_msg` work on any
object with the message's fields, so no message class is imported here
(``silpose_ros.ros.messages`` builds the rclpy messages).
"""

from __future__ import annotations

import array
from dataclasses import dataclass

import numpy as np


# encoding -> (channels in the wire format, bytes per channel)
_LAYOUT = {
    'mono8': (1, 1),
    'mono16': (1, 2),
    'rgb8': (3, 1),
    'bgr8': (3, 1),
    'rgba8': (4, 1),
    'bgra8': (4, 1),
    # 4:2:2 packs two pixels into 4 bytes: 2 bytes per pixel.
    'uyvy': (2, 1),
    'yuyv': (2, 1),
}
# 8UC1/16UC1 are the same bytes as mono8/mono16 (one unsigned channel), as cv_bridge reads them.
_ALIASES = {'yuv422': 'uyvy', 'yuv422_yuy2': 'yuyv', '8UC1': 'mono8', '16UC1': 'mono16'}

SUPPORTED_ENCODINGS = tuple(sorted(set(_LAYOUT) | set(_ALIASES)))


class UnsupportedEncoding(ValueError):
    """An image encoding this package cannot decode. ``.encoding`` holds the offending name."""

    def __init__(self, encoding: str):
        self.encoding = encoding
        super().__init__(
            f'unsupported image encoding {encoding!r}; supported: {", ".join(SUPPORTED_ENCODINGS)}'
        )


class MalformedImage(ValueError):
    """
    Image fields that contradict each other.

    (step too small, data too short, odd width for YUV 4:2:2).
    """


class CorruptImage(ValueError):
    """A compressed image (jpeg/png) whose payload does not decode."""


@dataclass(frozen=True)
class ImageFields:
    """The fields of a sensor_msgs/Image except the header."""

    height: int
    width: int
    encoding: str
    is_bigendian: int
    step: int
    data: array.array

    def as_dict(self) -> dict:
        return {
            'height': self.height,
            'width': self.width,
            'encoding': self.encoding,
            'is_bigendian': self.is_bigendian,
            'step': self.step,
            'data': self.data,
        }


def canonical_encoding(encoding: str) -> str:
    """Return the canonical name of a supported encoding; raises UnsupportedEncoding otherwise."""
    enc = _ALIASES.get(encoding, encoding)
    if enc not in _LAYOUT:
        raise UnsupportedEncoding(encoding)
    return enc


def is_supported(encoding: str) -> bool:
    return _ALIASES.get(encoding, encoding) in _LAYOUT


def is_colour(encoding: str) -> bool:
    return _LAYOUT[canonical_encoding(encoding)][0] > 1


def _integer(value, field: str) -> int:
    """Return an image field as an int; MalformedImage names the field when it is none."""
    try:
        number = int(value)
    except (TypeError, ValueError, OverflowError):
        raise MalformedImage(f'{field} must be an integer, got {value!r}') from None
    if number != value:
        raise MalformedImage(f'{field} must be an integer, got {value!r}')
    return number


def decode_image(
    height: int, width: int, encoding: str, step: int, data, is_bigendian: int = 0
) -> np.ndarray:
    """Decode raw image fields into a numpy array (see the module docstring for the layout)."""
    enc = canonical_encoding(encoding)
    channels, depth = _LAYOUT[enc]
    height, width, step = (_integer(v, n) for v, n in
                           ((height, 'height'), (width, 'width'), (step, 'step')))
    if height <= 0 or width <= 0:
        raise MalformedImage(f'image size must be positive, got {width}x{height}')
    row_bytes = width * channels * depth
    if step < row_bytes:
        raise MalformedImage(
            f'step {step} is smaller than width * bytes per pixel = {width} * '
            f'{channels * depth} = {row_bytes} for {encoding}'
        )
    if enc in ('uyvy', 'yuyv') and width % 2:
        raise MalformedImage(f'{encoding} needs an even width, got {width}')
    buf = np.frombuffer(data, dtype=np.uint8)
    if buf.size < step * height:
        raise MalformedImage(
            f'data has {buf.size} bytes, expected step * height = {step} * {height} = '
            f'{step * height}'
        )
    rows = buf[: step * height].reshape(height, step)[:, :row_bytes]
    if enc == 'mono16':
        dt = np.dtype('>u2' if is_bigendian else '<u2')
        return np.ascontiguousarray(rows).view(dt).reshape(height, width).astype(np.uint16)
    if enc == 'mono8':
        return np.ascontiguousarray(rows)
    pix = rows.reshape(height, width, channels)
    if enc == 'rgb8':
        return np.ascontiguousarray(pix)
    if enc == 'rgba8':
        return np.ascontiguousarray(pix[..., :3])
    if enc in ('bgr8', 'bgra8'):
        return np.ascontiguousarray(pix[..., 2::-1])
    import cv2

    code = cv2.COLOR_YUV2RGB_UYVY if enc == 'uyvy' else cv2.COLOR_YUV2RGB_YUYV
    return cv2.cvtColor(np.ascontiguousarray(pix), code)


def encode_image(
    image: np.ndarray, encoding: str, step: int | None = None, is_bigendian: int = 0
) -> ImageFields:
    """
    Encode an array into image fields.

    Colour input is RGB ``(H, W, 3)`` (or ``(H, W, 4)`` RGBA for the alpha encodings; alpha 255 is
    added when missing). ``step`` > the row size pads each row with zeros.
    """
    enc = canonical_encoding(encoding)
    channels, depth = _LAYOUT[enc]
    img = np.asarray(image)
    h, w = img.shape[:2]
    if enc in ('mono8', 'mono16'):
        if img.ndim != 2:
            raise ValueError(f'{encoding} needs a 2-D array, got shape {img.shape}')
        if enc == 'mono8':
            pix = img.astype(np.uint8, copy=False)
        else:
            pix = img.astype('>u2' if is_bigendian else '<u2').view(np.uint8).reshape(h, w * 2)
    else:
        if img.ndim != 3 or img.shape[2] not in (3, 4):
            raise ValueError(
                f'{encoding} needs an RGB(A) array of shape (H, W, 3|4), got {img.shape}'
            )
        img = img.astype(np.uint8, copy=False)
        rgb = img[..., :3]
        if enc == 'rgb8':
            pix = rgb
        elif enc == 'bgr8':
            pix = rgb[..., ::-1]
        elif enc in ('rgba8', 'bgra8'):
            alpha = img[..., 3:4] if img.shape[2] == 4 else np.full((h, w, 1), 255, np.uint8)
            pix = np.concatenate([rgb if enc == 'rgba8' else rgb[..., ::-1], alpha], axis=2)
        else:
            if w % 2:
                raise MalformedImage(f'{encoding} needs an even width, got {w}')
            import cv2

            code = cv2.COLOR_RGB2YUV_UYVY if enc == 'uyvy' else cv2.COLOR_RGB2YUV_YUYV
            pix = cv2.cvtColor(np.ascontiguousarray(rgb), code)
    row_bytes = w * channels * depth
    pix = np.ascontiguousarray(pix).reshape(h, row_bytes)
    step = row_bytes if step is None else int(step)
    if step < row_bytes:
        raise MalformedImage(f'step {step} is smaller than the row size {row_bytes}')
    if step > row_bytes:
        padded = np.zeros((h, step), np.uint8)
        padded[:, :row_bytes] = pix
        pix = padded
    return ImageFields(
        h,
        w,
        encoding,
        int(bool(is_bigendian)) if enc == 'mono16' else 0,
        step,
        array.array('B', pix.tobytes()),
    )


def encode_mask(mask: np.ndarray) -> ImageFields:
    """Return a boolean (or 0/nonzero) mask -> mono8 fields with values 0/255 and step = width."""
    m = np.asarray(mask)
    if m.ndim != 2:
        raise ValueError(f'a mask must be 2-D, got shape {m.shape}')
    # Multiplying a bool array by 255 goes through a wider type; np.where keeps it uint8 and fast.
    pix = np.where(m.astype(bool, copy=False), np.uint8(255), np.uint8(0))
    return ImageFields(
        m.shape[0], m.shape[1], 'mono8', 0, m.shape[1], array.array('B', pix.tobytes())
    )


def encode_rgb8(image: np.ndarray) -> ImageFields:
    return encode_image(image, 'rgb8')


# ------------------------------------------------------------------------------------- message
# helpers
def image_msg_to_array(msg) -> np.ndarray:
    """
    Return a sensor_msgs/Image.

    (or anything with its fields) -> numpy array, see :func:`decode_image`.
    """
    return decode_image(msg.height, msg.width, msg.encoding, msg.step, msg.data, msg.is_bigendian)


def fill_image_msg(msg, fields: ImageFields):
    """
    Copy fields into an existing message object; returns it.

    The data is assigned as array.array('B'), which the generated setter stores without a per-byte
    check (assigning bytes would check every byte).
    """
    msg.height, msg.width, msg.encoding = fields.height, fields.width, fields.encoding
    msg.is_bigendian, msg.step, msg.data = fields.is_bigendian, fields.step, fields.data
    return msg


def decode_compressed(fmt: str, data) -> np.ndarray:
    """
    Return a sensor_msgs/CompressedImage's pixels (jpeg/png, as image_transport writes them).

    ``fmt`` is ``"<orig encoding>; <jpeg|png> compressed <codec encoding>"`` (e.g. ``"rgb8; jpeg
    compressed bgr8"``) or, from older drivers, just ``"jpeg"``/``"png"``. Colour comes back RGB;
    mono when the original encoding was mono or the payload has one channel. ``compressedDepth``
    (16-bit PNG after a 12-byte header) gives uint16. Raises CorruptImage.
    """
    import cv2

    fmt = str(fmt).strip()
    low = fmt.lower()
    buf = (data.view(np.uint8).reshape(-1) if isinstance(data, np.ndarray)
           else np.frombuffer(memoryview(data).cast('B'), dtype=np.uint8))
    if 'compresseddepth' in low:
        if buf.size <= 12:
            raise CorruptImage(f'compressedDepth payload too short ({buf.size} bytes)')
        buf = buf[12:]
    if buf.size == 0:
        raise CorruptImage('empty compressed payload')
    img = cv2.imdecode(np.ascontiguousarray(buf), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise CorruptImage(f'cannot decode {buf.size}-byte payload with format {fmt!r}')
    orig = low.split(';', 1)[0].strip() if ';' in low else ''
    if img.ndim == 3 and img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    if img.ndim == 3:
        if orig.startswith('mono') or orig in ('8uc1', '16uc1'):
            return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        # the payload is in the codec encoding named after 'compressed' (bgr8 or rgb8)
        codec_enc = low.rsplit('compressed', 1)[1].strip() if 'compressed' in low else 'bgr8'
        return np.ascontiguousarray(img if codec_enc.startswith('rgb') else img[:, :, ::-1])
    return img
