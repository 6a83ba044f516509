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
Property-based fuzz tests of image decoding (issue 10).

Raw image fields that contradict each other and compressed payloads that are mutated or random
must decode or raise UnsupportedEncoding, MalformedImage or CorruptImage (what the nodes count as
a dropped image) with a one-line message that names the field, never another exception.
"""

import cv2
from fuzz_mutations import FUZZ
from hypothesis import given, strategies as st
import numpy as np
from silpose_ros.core.images import (
    CorruptImage,
    decode_compressed,
    decode_image,
    encode_image,
    MalformedImage,
    SUPPORTED_ENCODINGS,
    UnsupportedEncoding,
)


ERRORS = (UnsupportedEncoding, MalformedImage, CorruptImage)
FIELDS = ('height', 'width', 'step', 'data', 'encoding', 'size', 'payload', 'format')
SIZES = st.one_of(st.integers(-3, 12), st.sampled_from([2 ** 31, 2 ** 62, -(2 ** 62), 10 ** 20]),
                  st.sampled_from([None, 4.5, float('nan'), float('inf'), '8', [8]]))
RGB = np.random.default_rng(0).integers(0, 255, (6, 8, 3), dtype=np.uint8)
PAYLOADS = {
    'png': cv2.imencode('.png', RGB)[1].tobytes(),
    'jpeg': cv2.imencode('.jpg', RGB)[1].tobytes(),
    'png16': cv2.imencode('.png', RGB[..., 0].astype(np.uint16) * 200)[1].tobytes(),
}


def _check(call):
    try:
        return call()
    except Exception as exc:  # noqa: B902 - the property: only the image errors, naming a field
        text = str(exc)
        assert isinstance(exc, ERRORS), f'{type(exc).__name__} leaked: {text}'
        assert '\n' not in text and any(f in text for f in FIELDS), text
        return None


@FUZZ
@given(SIZES, SIZES, st.one_of(st.sampled_from(SUPPORTED_ENCODINGS), st.text(max_size=8)),
       SIZES, st.binary(max_size=400), st.integers(-1, 2))
def test_raw_fields(height, width, encoding, step, data, bigendian):
    img = _check(lambda: decode_image(height, width, encoding, step, data, bigendian))
    if img is not None:
        assert img.shape[:2] == (int(height), int(width))


@FUZZ
@given(st.sampled_from(['rgb8', 'bgr8', 'mono8', 'mono16', 'uyvy', 'rgba8']), st.data())
def test_valid_image_with_fields_changed(encoding, data):
    """A valid image whose height, width, step or data is then changed."""
    image = RGB[..., 0] if encoding.startswith('mono') else RGB
    f = encode_image(image, encoding).as_dict()
    key = data.draw(st.sampled_from(['height', 'width', 'step', 'data']))
    if key == 'data':
        raw = bytes(f['data'])
        f['data'] = raw[:data.draw(st.integers(0, len(raw)))]
    else:
        f[key] = data.draw(SIZES)
    _check(lambda: decode_image(f['height'], f['width'], f['encoding'], f['step'], f['data'],
                                f['is_bigendian']))


FORMATS = st.one_of(
    st.sampled_from(['jpeg', 'png', 'rgb8; jpeg compressed bgr8', 'mono8; png compressed mono8',
                     'bgr8; png compressed rgb8', '16UC1; compressedDepth png', '', ';',
                     'compressed', 'rgb8; jpeg compressed']),
    st.text(max_size=12))


@FUZZ
@given(FORMATS, st.sampled_from(sorted(PAYLOADS)), st.data())
def test_compressed_payload_mutated(fmt, kind, data):
    raw = PAYLOADS[kind]
    action = data.draw(st.sampled_from(['truncate', 'flip', 'random', 'whole']))
    if action == 'truncate':
        raw = raw[:data.draw(st.integers(0, len(raw)))]
    elif action == 'flip':
        at = data.draw(st.integers(0, len(raw) - 1))
        raw = raw[:at] + bytes([raw[at] ^ data.draw(st.integers(1, 255))]) + raw[at + 1:]
    elif action == 'random':
        raw = data.draw(st.binary(max_size=300))
    img = _check(lambda: decode_compressed(fmt, raw))
    if img is not None:
        assert img.ndim in (2, 3) and img.size > 0
    _check(lambda: decode_compressed(fmt, np.frombuffer(raw, np.uint8)))
