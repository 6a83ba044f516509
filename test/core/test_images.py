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

"""sensor_msgs/Image field conversions, without a ROS graph."""

import numpy as np
import pytest
from silpose_ros.core import images
from silpose_ros.core.images import (
    decode_image,
    encode_image,
    encode_mask,
    MalformedImage,
    UnsupportedEncoding,
)


def _rgb(h=6, w=8, seed=0):
    return np.random.default_rng(seed).integers(0, 256, (h, w, 3), dtype=np.uint8)


def _roundtrip(img, encoding, **kw):
    f = encode_image(img, encoding, **kw)
    return f, decode_image(f.height, f.width, f.encoding, f.step, f.data, f.is_bigendian)


@pytest.mark.parametrize('encoding', ['rgb8', 'bgr8', 'rgba8', 'bgra8'])
def test_colour_roundtrip_is_exact_and_rgb(encoding):
    img = _rgb()
    f, out = _roundtrip(img, encoding)
    assert f.step == img.shape[1] * (4 if 'a' in encoding[3:] else 3)
    assert out.dtype == np.uint8 and out.shape == img.shape
    np.testing.assert_array_equal(out, img)


def test_bgr8_wire_order_is_blue_first():
    img = np.zeros((1, 2, 3), np.uint8)
    img[..., 0] = 200  # red
    f = encode_image(img, 'bgr8')
    assert bytes(f.data[:3]) == bytes([0, 0, 200])
    out = decode_image(1, 2, 'bgr8', 6, bytes([10, 20, 30, 40, 50, 60]))
    np.testing.assert_array_equal(out[0, 0], [30, 20, 10])


def test_mono8_roundtrip_with_step_padding():
    img = np.arange(5 * 7, dtype=np.uint8).reshape(5, 7)
    f, out = _roundtrip(img, 'mono8', step=12)
    assert f.step == 12 and len(f.data) == 12 * 5
    np.testing.assert_array_equal(out, img)


@pytest.mark.parametrize('encoding', ['rgb8', 'bgra8', 'yuv422', 'yuv422_yuy2'])
def test_step_padding_colour(encoding):
    img = np.repeat(
        _rgb(4, 4), 2, axis=1
    )  # pairs of equal pixels survive 4:2:2 chroma subsampling
    f, out = _roundtrip(img, encoding, step=img.shape[1] * 4 + 6)
    tol = 0 if encoding in ('rgb8', 'bgra8') else 12
    assert np.abs(out.astype(int) - img).max() <= tol


@pytest.mark.parametrize('big', [0, 1])
def test_mono16_roundtrip_and_endianness(big):
    img = np.array([[0, 1, 258, 65535]], np.uint16)
    f, out = _roundtrip(img, 'mono16', is_bigendian=big)
    assert f.is_bigendian == big and out.dtype == np.uint16
    np.testing.assert_array_equal(out, img)
    # 258 = 0x0102: the byte order on the wire follows is_bigendian
    assert bytes(f.data[4:6]) == (b'\x01\x02' if big else b'\x02\x01')


@pytest.mark.parametrize('encoding', ['yuv422', 'yuv422_yuy2', 'uyvy', 'yuyv'])
def test_yuv_roundtrip_close(encoding):
    img = np.repeat(_rgb(6, 4, seed=3), 2, axis=1)
    # keep colours inside the YUV gamut so the limited-range round trip does not clip
    img = (img // 2 + 64).astype(np.uint8)
    f, out = _roundtrip(img, encoding)
    assert f.step == img.shape[1] * 2
    assert out.shape == img.shape
    assert np.abs(out.astype(int) - img).max() <= 6


def test_yuv422_is_uyvy_and_yuy2_is_yuyv():
    # Two grey pixels, dark then bright (U = V = 128): the luma bytes sit at odd offsets in UYVY,
    # even in YUYV.
    uyvy = bytes([128, 40, 128, 220])
    yuyv = bytes([40, 128, 220, 128])
    for enc, data in (('yuv422', uyvy), ('uyvy', uyvy), ('yuv422_yuy2', yuyv), ('yuyv', yuyv)):
        out = decode_image(1, 2, enc, 4, data)
        assert out[0, 0].max() < 40 < 200 < out[0, 1].min(), (enc, out)
        assert np.ptp(out[0, 0]) <= 2 and np.ptp(out[0, 1]) <= 2  # grey


@pytest.mark.parametrize('encoding', ['32FC1', 'bayer_rggb8', 'nv21', 'jpeg', ''])
def test_unsupported_encoding(encoding):
    with pytest.raises(UnsupportedEncoding) as exc:
        decode_image(2, 2, encoding, 8, bytes(16))
    assert exc.value.encoding == encoding
    assert repr(encoding) in str(exc.value)
    assert not images.is_supported(encoding)


def test_malformed_fields():
    with pytest.raises(MalformedImage, match='step'):
        decode_image(2, 4, 'rgb8', 10, bytes(24))
    with pytest.raises(MalformedImage, match='bytes'):
        decode_image(2, 4, 'rgb8', 12, bytes(20))
    with pytest.raises(MalformedImage, match='even'):
        decode_image(2, 3, 'yuv422', 6, bytes(12))


def test_encode_mask_is_mono8_0_255():
    m = np.zeros((3, 5), bool)
    m[1, 2:4] = True
    f = encode_mask(m)
    assert (f.encoding, f.step, f.is_bigendian, f.height, f.width) == ('mono8', 5, 0, 3, 5)
    arr = np.frombuffer(f.data, np.uint8).reshape(3, 5)
    assert set(np.unique(arr)) == {0, 255}
    np.testing.assert_array_equal(arr > 0, m)


def test_message_helpers():
    sensor_msgs = pytest.importorskip('sensor_msgs.msg')
    from silpose_ros.ros import messages

    img = _rgb(4, 6)
    msg = messages.array_to_image_msg(img, 'bgr8')
    assert isinstance(msg, sensor_msgs.Image) and msg.encoding == 'bgr8' and msg.step == 18
    np.testing.assert_array_equal(images.image_msg_to_array(msg), img)
    from std_msgs.msg import Header

    h = Header(frame_id='cam_optical_frame')
    h.stamp.sec, h.stamp.nanosec = 12, 34
    m = messages.mask_to_image_msg(img[..., 0] > 128, h)
    assert m.header.frame_id == 'cam_optical_frame' and m.header.stamp.nanosec == 34
    assert m.encoding == 'mono8' and m.step == 6
