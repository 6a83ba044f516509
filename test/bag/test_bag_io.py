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
The bag library without a ROS graph.

Round trips in both storage formats, image decoding, the real rosbag2-written bags in
../shared/data/rosbag2, error reporting and overwrite protection (a killed writer and repair:
test_bag_repair.py).
"""

import contextlib
import os
from pathlib import Path
import shutil
import sqlite3

from bag_fixtures import CAMERA_NAMES, synthetic_frames, write_camera_bag
import cv2
import numpy as np
import pytest
from silpose_ros import bag as b
from silpose_ros.core.stamps import stamp_to_ns


REPO = Path(__file__).resolve().parents[2]
SHARED_BAGS = REPO.parent / 'shared' / 'data' / 'rosbag2'
STORAGES = ['sqlite3', 'mcap']


def _frames(n=4, w=32, h=24, mono=False):
    return synthetic_frames(n, w, h, mono=mono)


# -------------------------------------------------------------------------------------------------
# round trips


@pytest.mark.parametrize('storage', STORAGES)
@pytest.mark.parametrize('encoding', ['rgb8', 'bgr8', 'mono8'])
def test_raw_image_round_trip(tmp_path, storage, encoding):
    frames = _frames(mono=encoding == 'mono8')
    path = write_camera_bag(
        tmp_path / 'bag',
        frames,
        storage=storage,
        encoding=None if encoding == 'mono8' else encoding,
    )
    with b.open_reader(path) as r:
        assert r.storage == storage
        assert r.warnings == []
        topics = r.topics
        assert sorted(topics) == sorted(f'/{c}/image_raw' for c in CAMERA_NAMES)
        for t in topics.values():
            assert t.msgtype == b.IMAGE_TYPE and t.count == 4
            assert t.type_hash == b.jazzy_typestore().hash_rihs01(b.IMAGE_TYPE)
        assert r.message_count == 16
        first = frames[CAMERA_NAMES[0]][0][0]
        assert r.start_ns == first + 1_000_000
        assert r.end_ns == frames[CAMERA_NAMES[0]][-1][0] + 1_000_000
        seen = []
        for f in r.images():
            cam = f.topic.split('/')[1]
            ref = dict(frames[cam])[f.stamp_ns]
            assert f.error is None and f.encoding == encoding
            assert f.frame_id == f'{cam}_optical_frame'
            assert f.log_time_ns == f.stamp_ns + 1_000_000
            np.testing.assert_array_equal(f.image, ref)
            seen.append(f.log_time_ns)
        assert len(seen) == 16 and seen == sorted(seen)
        # topic names work with or without the leading slash; selecting one topic yields only it
        only = list(r.messages(['cam_back_left/image_raw']))
        assert [m.topic for m in only] == ['/cam_back_left/image_raw'] * 4
        # start/stop select by log time, [start, stop)
        mid = frames[CAMERA_NAMES[0]][2][0] + 1_000_000
        assert {m.log_time_ns for m in r.messages(start_ns=mid)} == {mid, mid + 33_333_333}


@pytest.mark.parametrize('storage', STORAGES)
@pytest.mark.parametrize('codec', ['png', 'jpeg'])
def test_compressed_image_round_trip(tmp_path, storage, codec):
    frames = _frames(n=3, w=48, h=32)
    path = write_camera_bag(tmp_path / 'bag', frames, storage=storage, compressed=codec)
    with b.open_reader(path) as r:
        assert all(t.msgtype == b.COMPRESSED_TYPE for t in r.topics.values())
        assert all(n.endswith('/image_raw/compressed') for n in r.topics)
        frames_out = list(r.images())
        assert len(frames_out) == 12 and r.undecodable == 0
        for f in frames_out:
            ref = dict(frames[f.topic.split('/')[1]])[f.stamp_ns]
            assert f.encoding == f'rgb8; {codec} compressed bgr8'
            assert f.image.shape == ref.shape and f.image.dtype == np.uint8
            err = np.abs(f.image.astype(int) - ref.astype(int))
            if codec == 'png':
                assert err.max() == 0
            # lossy, and the background is noise: judge the colour of the bright square's inside
            else:
                mask = ref[:, :, 0] == 255
                inner = cv2.erode(mask.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
                assert inner.sum() > 4
                got = f.image[inner].mean(axis=0)
                want = ref[inner].mean(axis=0)
                assert np.abs(got - want).max() < 20, (
                    got,
                    want,
                )  # a colour swap would be off by > 100


@pytest.mark.parametrize('storage', STORAGES)
def test_output_message_types_round_trip(tmp_path, storage):
    names = ['root_x', 'root_y', 'root_yaw']
    stamp = 1_700_000_000_123_456_789
    with b.BagWriter(tmp_path / 'out', storage) as w:
        w.write('joint_states', stamp, b.joint_state_msg(names, [0.1, -0.2, 1.5], stamp))
        w.write('estimator/residual', stamp, b.float64_msg(0.125))
        w.write('estimator/residual32', stamp, b.float32_msg(0.5))
        w.write(
            'estimator/keypoints',
            stamp,
            b.marker_array_msg(
                [
                    b.marker_msg(
                        [[0, 0, 1], [0.5, 0.1, 1.2]], stamp, 'world', ns='keypoints', marker_id=3
                    ),
                    b.marker_msg(
                        None, stamp, 'world', kind='text_view_facing', text='hi', marker_id=4
                    ),
                ]
            ),
        )
        w.write(
            'estimator/residual_image',
            stamp,
            b.image_msg(np.full((4, 5), 255, np.uint8), stamp, 'cam'),
        )
        w.write(
            '/diagnostics',
            stamp,
            b.diagnostic_array_msg(
                stamp,
                [
                    {
                        'name': 'silpose: estimator',
                        'level': 'warn',
                        'message': 'slow',
                        'values': {'fps': 7.5},
                    }
                ],
            ),
        )
        w.write('/clock', stamp, b.clock_msg(stamp))
    meta = (tmp_path / 'out' / 'metadata.yaml').read_text()
    assert 'version: 9' in meta and 'ros_distro: jazzy' in meta
    store = b.jazzy_typestore()
    with b.open_reader(tmp_path / 'out') as r:
        for t in r.topics.values():
            assert t.type_hash == store.hash_rihs01(t.msgtype) and t.type_hash.startswith(
                'RIHS01_'
            )
            assert t.type_hash in meta
        msgs = {m.topic: m.msg for m in r.messages(decode=True)}
    js = msgs['/joint_states']
    assert list(js.name) == names and np.allclose(js.position, [0.1, -0.2, 1.5])
    assert stamp_to_ns(js.header.stamp) == stamp and len(js.velocity) == 0
    assert msgs['/estimator/residual'].data == 0.125
    assert msgs['/estimator/residual32'].data == 0.5
    ma = msgs['/estimator/keypoints'].markers
    assert (
        ma[0].type == 7
        and ma[0].points[1].x == 0.5
        and ma[0].pose.orientation.w == 1.0
        and ma[1].text == 'hi'
    )
    assert msgs['/estimator/residual_image'].encoding == 'mono8'
    d = msgs['/diagnostics'].status[0]
    assert d.level == 1 and d.values[0].key == 'fps' and d.values[0].value == '7.5'
    assert stamp_to_ns(msgs['/clock'].clock) == stamp


# -------------------------------------------------------------------------------------------------
# decoding


def _img(encoding, data, h, w, step, bigendian=0):
    T = b.jazzy_typestore().types
    return T['sensor_msgs/msg/Image'](
        header=b.header(0),
        height=h,
        width=w,
        encoding=encoding,
        is_bigendian=bigendian,
        step=step,
        data=np.frombuffer(data, np.uint8),
    )


def test_decode_raw_encodings_and_step():
    rng = np.random.default_rng(1)
    rgb = rng.integers(0, 255, (6, 8, 3), dtype=np.uint8)
    alpha = np.full((6, 8, 1), 7, np.uint8)
    pad = 5
    padded = np.concatenate([rgb[:, :, ::-1].reshape(6, 24), np.zeros((6, pad), np.uint8)], axis=1)
    assert np.array_equal(b.image_to_array(_img('bgr8', padded.tobytes(), 6, 8, 24 + pad)), rgb)
    rgba = np.concatenate([rgb, alpha], axis=2)
    assert np.array_equal(b.image_to_array(_img('rgba8', rgba.tobytes(), 6, 8, 32)), rgb)
    bgra = np.concatenate([rgb[:, :, ::-1], alpha], axis=2)
    assert np.array_equal(b.image_to_array(_img('bgra8', bgra.tobytes(), 6, 8, 32)), rgb)
    mono = rng.integers(0, 255, (6, 8), dtype=np.uint8)
    mono_padded = np.concatenate([mono, np.zeros((6, 3), np.uint8)], axis=1)
    assert np.array_equal(b.image_to_array(_img('mono8', mono_padded.tobytes(), 6, 8, 11)), mono)
    m16 = rng.integers(0, 65535, (6, 8), dtype=np.uint16)
    assert np.array_equal(
        b.image_to_array(_img('mono16', m16.astype('>u2').tobytes(), 6, 8, 16, 1)), m16
    )
    yuv = rng.integers(16, 235, (6, 8, 2), dtype=np.uint8)
    for enc, code in (('yuv422', cv2.COLOR_YUV2RGB_UYVY), ('yuv422_yuy2', cv2.COLOR_YUV2RGB_YUY2)):
        ref = cv2.cvtColor(yuv, code)
        assert np.array_equal(b.image_to_array(_img(enc, yuv.tobytes(), 6, 8, 16)), ref)
    # UYVY and YUYV differ: the byte order matters
    assert not np.array_equal(
        b.image_to_array(_img('yuv422', yuv.tobytes(), 6, 8, 16)),
        b.image_to_array(_img('yuv422_yuy2', yuv.tobytes(), 6, 8, 16)),
    )
    with pytest.raises(b.ImageDecodeError, match='unsupported'):
        b.image_to_array(_img('bayer_rggb8', mono.tobytes(), 6, 8, 8))
    with pytest.raises(b.ImageDecodeError, match='bytes'):
        b.image_to_array(_img('rgb8', rgb.tobytes()[:50], 6, 8, 24))
    with pytest.raises(b.ImageDecodeError, match='even width'):
        b.image_to_array(_img('yuv422', bytes(60), 6, 5, 10))
    with pytest.raises(b.ImageDecodeError, match='step'):
        b.image_to_array(_img('rgb8', rgb.tobytes(), 6, 8, 10))


def test_decode_compressed_format_strings():
    T = b.jazzy_typestore().types
    rgb = np.zeros((16, 16, 3), np.uint8)
    rgb[:, :8] = (255, 0, 0)  # left half red: tells RGB from BGR
    ok, png_bgr = cv2.imencode('.png', rgb[:, :, ::-1])
    for fmt in ('png', 'rgb8; png compressed bgr8', 'bgr8; png compressed bgr8'):
        msg = T['sensor_msgs/msg/CompressedImage'](
            header=b.header(0), format=fmt, data=png_bgr.reshape(-1)
        )
        assert np.array_equal(b.compressed_to_array(msg), rgb), fmt
    ok, png_rgb = cv2.imencode('.png', rgb)  # payload stored in rgb8 order, as the format says
    msg = T['sensor_msgs/msg/CompressedImage'](
        header=b.header(0), format='rgb8; png compressed rgb8', data=png_rgb.reshape(-1)
    )
    assert np.array_equal(b.compressed_to_array(msg), rgb)
    ok, jpg = cv2.imencode('.jpg', rgb[:, :, ::-1])
    msg = T['sensor_msgs/msg/CompressedImage'](
        header=b.header(0), format='mono8; jpeg compressed mono8', data=jpg.reshape(-1)
    )
    assert b.compressed_to_array(msg).ndim == 2
    gray = np.arange(256, dtype=np.uint8).reshape(16, 16)
    ok, png_gray = cv2.imencode('.png', gray)
    msg = T['sensor_msgs/msg/CompressedImage'](
        header=b.header(0), format='jpeg', data=png_gray.reshape(-1)
    )
    assert np.array_equal(b.compressed_to_array(msg), gray)  # payload sniffed, not the format word
    with pytest.raises(b.ImageDecodeError):
        b.compressed_to_array(
            T['sensor_msgs/msg/CompressedImage'](
                header=b.header(0), format='jpeg', data=np.arange(40, dtype=np.uint8)
            )
        )


def test_undecodable_images_are_reported_not_fatal(tmp_path):
    T = b.jazzy_typestore().types
    good = b.image_msg(np.full((4, 6), 9, np.uint8), 10)
    bad_enc = _img('bayer_rggb8', bytes(24), 4, 6, 6)
    short = _img('rgb8', bytes(10), 4, 6, 18)
    junk = T['sensor_msgs/msg/CompressedImage'](
        header=b.header(30), format='jpeg', data=np.arange(50, dtype=np.uint8)
    )
    with b.BagWriter(tmp_path / 'bag', 'mcap') as w:
        w.write('cam/image_raw', 10, good)
        w.write('cam/image_raw', 20, bad_enc)
        w.write('cam/image_raw', 25, short)
        w.write('cam/image_raw/compressed', 30, junk)
        w.write('cam/image_raw', 40, good)
    with b.open_reader(tmp_path / 'bag') as r:
        out = list(r.images())
    assert [f.image is not None for f in out] == [True, False, False, False, True]
    assert r.undecodable == 3
    assert 'bayer_rggb8' in out[1].error and 'bytes' in out[2].error and 'decode' in out[3].error


# -------------------------------------------------------------------------------------------------
# real bags

REAL_DIRS = ['sqlite3/talker', 'mcap/talker', 'sqlite3/cdr_test', 'mcap/cdr_test']
needs_shared = pytest.mark.skipif(
    not SHARED_BAGS.is_dir(), reason=f'real rosbag2 bags not available at {SHARED_BAGS}'
)


@needs_shared
@pytest.mark.parametrize('sub', REAL_DIRS)
@pytest.mark.parametrize('bare', [False, True], ids=['dir', 'file'])
def test_real_rosbag2_bags(sub, bare):
    d = SHARED_BAGS / sub
    if not d.is_dir():
        pytest.skip(f'{d} not available')
    target = b.bag_files(d)[0] if bare else d
    with b.open_reader(target) as r:
        s = r.summary()
        if not bare:
            assert s['metadata_version'] == (4 if 'talker' in sub else 7)
        assert r.storage == sub.split('/')[0]
        if 'talker' in sub:
            assert {n: t.count for n, t in r.topics.items()} == {
                '/topic': 10,
                '/rosout': 10,
                '/parameter_events': 0,
            }
            assert r.topics['/topic'].msgtype == 'std_msgs/msg/String'
            assert [m.msg.data for m in r.messages('topic', decode=True)] == [
                f'Hello, world! {i}' for i in range(10)
            ]
            logs = [m.msg for m in r.messages('/rosout', decode=True)]
            assert len(logs) == 10 and all(isinstance(x.msg, str) for x in logs)
            assert r.start_ns == 1585866235112411371 and r.duration_ns == 4531096768
        else:
            assert {n: t.count for n, t in r.topics.items()} == {
                '/test_topic': 3,
                '/array_topic': 4,
            }
            basics = [
                m.msg for m in r.messages('/test_topic', decode=True)
            ]  # type from the bag's definition
            assert len(basics) == 3 and hasattr(basics[0], 'float64_value')
            arrays = [m.msg for m in r.messages('/array_topic', decode=True)]
            assert len(arrays) == 4 and len(arrays[0].bool_values) == 3
        times = [m.log_time_ns for m in r.messages()]
        assert times == sorted(times) and len(times) == r.message_count
        assert r.images() is not None and list(r.images()) == []  # no image topics in these bags


@needs_shared
def test_real_bag_missing_topic_names_the_topics_there():
    with b.open_reader(SHARED_BAGS / 'sqlite3' / 'talker') as r:
        with pytest.raises(b.BagError) as err:
            list(r.messages(['/cam_front_left/image_raw']))
    text = str(err.value)
    assert (
        '/cam_front_left/image_raw' in text
        and '/topic [std_msgs/msg/String]' in text
        and '/rosout' in text
    )


@needs_shared
def test_never_writes_into_an_input(tmp_path):
    src = SHARED_BAGS / 'mcap' / 'talker'
    with pytest.raises(b.BagError, match='input'):
        b.BagWriter(src / 'out', 'mcap', inputs=[src])
    with pytest.raises(b.BagError, match='inside the bag'):
        b.BagWriter(src / 'out', 'mcap')
    assert not (src / 'out').exists()


# -------------------------------------------------------------------------------------------------
# errors


def test_errors_missing_path_unknown_storage_and_corruption(tmp_path):
    with pytest.raises(FileNotFoundError, match='does not exist'):
        b.open_reader(tmp_path / 'nope')
    (tmp_path / 'x.bag').write_bytes(b'#ROSBAG V2.0\n')
    with pytest.raises(b.BagError, match="unknown storage format '.bag'"):
        b.open_reader(tmp_path / 'x.bag')
    with pytest.raises(b.BagError, match="unknown storage format 'leveldb'"):
        bag = write_camera_bag(tmp_path / 'lvl', _frames(n=1))
        meta = bag / 'metadata.yaml'
        meta.write_text(
            meta.read_text().replace('storage_identifier: sqlite3', 'storage_identifier: leveldb')
        )
        b.open_reader(bag)
    with pytest.raises(b.BagError, match='unknown storage format'):
        b.BagWriter(tmp_path / 'w', 'leveldb')
    junk = tmp_path / 'junk.db3'
    junk.write_bytes(os.urandom(3000))
    with pytest.raises(b.BagError, match='junk.db3.*beyond what silpose repair mends'):
        b.open_reader(junk)
    other = tmp_path / 'other'
    other.mkdir()
    with contextlib.closing(sqlite3.connect(other / 'notes.db3')) as con:
        con.execute('CREATE TABLE notes (t TEXT)')
        con.commit()
    with pytest.raises(b.BagError) as err:
        b.open_reader(other)
    assert 'not a rosbag2 (no topics/messages tables)' in str(err.value), err.value
    assert 'try: silpose repair' not in str(err.value)  # repair refuses it too
    empty = tmp_path / 'empty'
    empty.mkdir()
    with pytest.raises(b.BagError, match='not a rosbag2 directory'):
        b.open_reader(empty)


@pytest.mark.parametrize('storage', STORAGES)
def test_truncated_storage_file_is_a_clear_error(tmp_path, storage):
    bag = write_camera_bag(tmp_path / 'bag', _frames(n=6, w=64, h=48), storage=storage)
    f = b.bag_files(bag)[0]
    data = f.read_bytes()
    f.write_bytes(data[: len(data) // 2])
    with pytest.raises(b.BagError) as err:
        with b.open_reader(bag) as r:
            list(r.messages())
    assert f.name in str(err.value)
    assert 'truncated' in str(err.value) or 'corrupt' in str(err.value)
    # what repair mends, repair is offered for (test_bag_repair follows the advice)
    assert f'try: silpose repair {bag} ' in str(err.value), err.value
    # a storage file given alone: repaired through its folder only when that is all the folder
    # holds, as silpose repair copies the folder whole
    (bag / 'metadata.yaml').unlink()
    with pytest.raises(b.BagError, match=f'try: silpose repair {bag} '):
        b.open_reader(f)
    (bag / 'thesis.txt').write_text('keep me')
    with pytest.raises(b.BagError, match=f'move {f.name} into a folder of its own'):
        b.open_reader(f)


def test_missing_topic_error_lists_topics(tmp_path):
    bag = write_camera_bag(tmp_path / 'bag', _frames(n=1), compressed='png')
    with b.open_reader(bag) as r:
        with pytest.raises(b.BagError) as err:
            r.resolve_topics(['cam_front_left/image_raw'])
    assert '/cam_front_left/image_raw/compressed [sensor_msgs/msg/CompressedImage]' in str(
        err.value
    )


def test_overwrite_protection(tmp_path):
    out = tmp_path / 'bag'
    write_camera_bag(out, _frames(n=1))
    with pytest.raises(b.BagError, match='exists already'):
        write_camera_bag(out, _frames(n=2))
    with b.open_reader(out) as r:
        assert r.message_count == 4  # untouched
    write_camera_bag(out, _frames(n=2), overwrite=True, storage='mcap')
    with b.open_reader(out) as r:
        assert r.message_count == 8 and r.storage == 'mcap'
    precious = tmp_path / 'notes'
    precious.mkdir()
    (precious / 'thesis.txt').write_text('keep me')
    with pytest.raises(b.BagError, match='not a rosbag2 directory'):
        b.BagWriter(precious, overwrite=True)
    assert (precious / 'thesis.txt').read_text() == 'keep me'
    with pytest.raises(b.BagError, match='input'):
        b.BagWriter(out, overwrite=True, inputs=[out])
    with pytest.raises(b.BagError, match='input'):
        b.BagWriter(out / 'sub', inputs=[out])


@pytest.mark.parametrize('storage', STORAGES)
def test_bare_storage_file_input_protects_itself_and_only_its_own_bag(tmp_path, storage):
    bag = write_camera_bag(tmp_path / 'bag', _frames(n=1), storage=storage)
    listed = b.bag_files(bag)[0]
    loose = tmp_path / 'loose' / listed.name  # a bare file in an ordinary folder
    loose.parent.mkdir()
    shutil.copy(listed, loose)
    (loose.parent / 'notes.txt').write_text('mine')

    # beside a bare file: allowed, and the input is untouched
    with b.BagWriter(loose.parent / 'out', storage, inputs=[loose]) as w:
        w.add_topic('/x', 'std_msgs/msg/Float64')
        w.write('/x', 1, b.float64_msg(1.0))
    with b.open_reader(loose.parent / 'out') as r:
        assert r.message_count == 1
    with b.open_reader(loose) as r:
        assert r.message_count == 4
    # the file itself and any folder holding it stay refused, overwrite or not
    for out in (loose, loose.parent, tmp_path):
        with pytest.raises(b.BagError, match='input'):
            b.BagWriter(out, storage, overwrite=True, inputs=[loose])
    assert b.input_paths(loose) == [loose.absolute()]

    # a storage file that its folder's metadata.yaml lists: the whole bag is the input
    assert b.input_paths(listed) == [listed.absolute(), bag.absolute()]
    for out in (bag, bag / 'sub'):
        with pytest.raises(b.BagError, match='input'):
            b.BagWriter(out, storage, overwrite=True, inputs=[listed])
    with b.BagWriter(tmp_path / 'beside', storage, inputs=[listed]):
        pass
    with b.open_reader(bag) as r:
        assert r.message_count == 4 and r.warnings == []
    assert (loose.parent / 'notes.txt').read_text() == 'mine'
