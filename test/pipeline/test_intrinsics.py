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

"""Intrinsics from camera_info (ROS-free): parsing, comparison, the waiting gate, decoding."""

import cv2
import numpy as np
import pytest
from rig_fixtures import pose_only_rig
from silpose_ros.core import images
from silpose_ros.core.cameras import default_rig, load_rig
from silpose_ros.core.files import read_yaml
from silpose_ros.pipeline import health
from silpose_ros.pipeline.intrinsics import (
    differences, IntrinsicsGate, raw_from_info, rectified_info,
)
from silpose_ros.pipeline.silhouettes import decode_message


def info(width=640, height=480, f=560.0):
    k = [f, 0.0, 319.5, 0.0, f, 239.5, 0.0, 0.0, 1.0]
    return {'width': width, 'height': height, 'distortion_model': 'plumb_bob', 'd': [0.0] * 5,
            'k': k, 'r': [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0], 'p': k[:3] + [0] + k[3:6] + [0]
            + k[6:] + [0]}


def test_a_rig_may_give_poses_only_when_intrinsics_come_from_topics(tmp_path):
    path = pose_only_rig(tmp_path)
    with pytest.raises(ValueError, match='intrinsics_source'):
        load_rig(path)
    rig = load_rig(path, intrinsics_optional=True)
    assert not any(c.has_intrinsics for c in rig.cameras)
    assert read_yaml(path, 'rig file', ValueError)['cameras'][0]['pose']


def test_topic_intrinsics_complete_the_rig_with_the_file_poses(tmp_path):
    rig = load_rig(pose_only_rig(tmp_path), intrinsics_optional=True)
    gate = IntrinsicsGate(rig, 'auto')
    assert not gate.ready and gate.missing() == rig.names
    st = gate.status('camera_sync')
    assert st.level == health.WARN and all(n in st.message for n in rig.names)
    assert gate.new_rig() is None
    for i in range(len(rig.names)):
        assert gate.offer(i, info()) == []  # nothing in the file to disagree with
    assert gate.ready and gate.status('x').level == health.OK
    new = gate.new_rig()
    ref = default_rig()
    for a, b in zip(new.cameras, ref.cameras):
        assert a.has_intrinsics and (a.width, a.height) == (640, 480)
        np.testing.assert_allclose(a.K, b.K)
        np.testing.assert_allclose(a.R, b.R, atol=1e-12)
        np.testing.assert_allclose(a.t, b.t, atol=1e-12)
    assert gate.new_rig() is None  # once


def test_a_mismatch_is_reported_once_by_camera_and_field():
    rig = default_rig()
    gate = IntrinsicsGate(rig, 'file', tolerance=0.01)
    assert gate.ready
    assert gate.offer(0, info(f=561.0)) == []  # within 1% of fx
    texts = gate.offer(0, info(f=600.0))
    assert len(texts) == 2 and all('cam_front_left' in t for t in texts)
    assert 'K fx 600' in texts[0] and 'K fy 600' in texts[1]
    assert gate.offer(0, info(f=600.0)) == []  # once
    size = gate.offer(1, info(width=1280, height=720))
    assert any('size 1280x720 in camera_info, 640x480 in the rig file' in t for t in size)
    st = gate.status('estimator')
    assert st.level == health.WARN and 'cam_front_left' in st.message
    assert gate.new_rig() is None  # file: the rig file's intrinsics stay


def test_uncalibrated_camera_info_is_not_used():
    gate = IntrinsicsGate(default_rig(), 'topic')
    texts = gate.offer(0, {**info(), 'k': [0.0] * 9})
    assert len(texts) == 1 and 'K is all zero' in texts[0]
    assert 'cam_front_left' in gate.missing()


def test_differences_and_rectified_info():
    a = raw_from_info(info(), 'a')
    assert differences(a, raw_from_info(info(), 'b'), 0.0) == []
    assert [f for f, _ in differences(a, raw_from_info(info(f=570.0), 'c'), 0.01)] == [
        'K.fx', 'K.fy']
    f = rectified_info(default_rig().cameras[0], 160, 120)
    assert (f['width'], f['height']) == (160, 120)
    assert f['k'][0] == pytest.approx(140.0) and f['k'][2] == pytest.approx(79.5)


class _Msg:
    """A CompressedImage's fields."""

    def __init__(self, fmt, data):
        self.format, self.data = fmt, data


def test_compressed_decoding_and_a_corrupt_jpeg():
    cam = default_rig().cameras[0]
    img = np.full((480, 640, 3), (10, 120, 240), np.uint8)
    ok, jpg = cv2.imencode('.jpg', img[:, :, ::-1])
    out = decode_message(cam, _Msg('rgb8; jpeg compressed bgr8', jpg.reshape(-1)), True)
    assert out.shape == (480, 640, 3) and abs(int(out[0, 0, 2]) - 240) < 6
    with pytest.raises(images.CorruptImage):
        decode_message(cam, _Msg('rgb8; jpeg compressed bgr8', jpg.reshape(-1)[:200]), True)
    with pytest.raises(images.CorruptImage, match='expects 640x480'):
        ok, small = cv2.imencode('.png', img[:100, :100])
        decode_message(cam, _Msg('png', small.reshape(-1)), True)
