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
Bags as rosbag2 on Jazzy writes them, field by field.

The expectation is ``data/jazzy_metadata_v9.yaml`` (built from rosbag2's Jazzy source, see its
header) and, for the fields every version since 7 shares, the real rosbag2 bags in
``../shared/data/rosbag2``. Type hashes are checked against the type descriptions that the
installed ROS message packages ship (``share/<pkg>/msg/<Type>.json``, written by rosidl) and
rosidl's own hash function.
"""

from __future__ import annotations

import json
from pathlib import Path
import sqlite3
import sys

from mcap.reader import make_reader
import numpy as np
import pytest
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.rosbag2 import Writer as RosbagsWriter
from rosbags.rosbag2.enums import StoragePlugin
from rosbags.typesys import get_typestore, Stores
from ruamel.yaml import YAML
import silpose_ros.bag as b
from silpose_ros.bag.storage_jazzy import read_channel_metadata


HERE = Path(__file__).resolve().parent
REFERENCE = HERE / 'data' / 'jazzy_metadata_v9.yaml'
SHARED = HERE.parents[1].parent / 'shared' / 'data' / 'rosbag2'
RMW_STRINGS = {
    'history': {'system_default', 'keep_last', 'keep_all', 'unknown'},
    'reliability': {'system_default', 'reliable', 'best_effort', 'best_available', 'unknown'},
    'durability': {'system_default', 'transient_local', 'volatile', 'best_available', 'unknown'},
    'liveliness': {'system_default', 'automatic', 'manual_by_topic', 'best_available', 'unknown'},
}
STAMP = 1_700_000_000_000_000_000


def _load(text_or_path) -> dict:
    text = text_or_path.read_text() if isinstance(text_or_path, Path) else text_or_path
    return YAML(typ='safe').load(text)


def _write_bag(path: Path, storage: str) -> Path:
    with b.BagWriter(path, storage) as w:
        w.add_topic(
            '/tf_static', 'tf2_msgs/msg/TFMessage', qos=[b.make_qos(transient_local=True, depth=1)]
        )
        w.write('/clock', STAMP, b.clock_msg(STAMP))
        w.write('/cam0/image_raw', STAMP + 5, b.image_msg(np.zeros((2, 3), np.uint8), STAMP, 'c'))
        w.write('/joint_states', STAMP + 9, b.joint_state_msg(['a'], [0.5], STAMP))
    return path


@pytest.fixture(scope='module', params=['sqlite3', 'mcap'])
def bag(request, tmp_path_factory) -> Path:
    return _write_bag(tmp_path_factory.mktemp('jazzy') / 'out', request.param)


def _same_shape(ours, ref, where='') -> None:
    """Assert that ``ours`` has the keys of ``ref`` in ``ref``'s order, recursively, same types."""
    if isinstance(ref, dict):
        assert isinstance(ours, dict), where
        assert list(ours) == list(ref), f'{where}: {list(ours)} != {list(ref)}'
        for key in ref:
            _same_shape(ours[key], ref[key], f'{where}/{key}')
    elif isinstance(ref, list):
        assert isinstance(ours, list) and ours, where
        for item in ours:
            _same_shape(item, ref[0], f'{where}[]')
    elif ref is None:
        assert ours is None, where
    else:
        assert type(ours) is type(ref), f'{where}: {type(ours)} != {type(ref)}'


def test_metadata_fields_as_jazzy_writes_them(bag):
    ours = _load(bag / 'metadata.yaml')
    _same_shape(ours, _load(REFERENCE))
    info = ours['rosbag2_bagfile_information']
    assert info['version'] == 9 == b.METADATA_VERSION and info['ros_distro'] == 'jazzy'
    assert info['custom_data'] is None and info['compression_format'] == ''
    assert info['message_count'] == 3 and info['files'][0]['message_count'] == 3
    assert info['starting_time'] == {'nanoseconds_since_epoch': STAMP}
    assert info['duration'] == {'nanoseconds': 9}
    assert info['relative_file_paths'] == [info['files'][0]['path']]
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert {n: t['message_count'] for n, t in topics.items()} == {
        '/tf_static': 0,
        '/clock': 1,
        '/cam0/image_raw': 1,
        '/joint_states': 1,
    }
    for t in topics.values():
        md = t['topic_metadata']
        for qos in md['offered_qos_profiles']:  # a YAML list, not a string, since version 9
            for policy, allowed in RMW_STRINGS.items():
                assert qos[policy] in allowed, (md['name'], policy, qos[policy])
        assert md['serialization_format'] == 'cdr'
        assert md['type_description_hash'] == b.type_hash(md['type'])
    tf = topics['/tf_static']['topic_metadata']
    ref_tf = _load(REFERENCE)['rosbag2_bagfile_information']['topics_with_message_count'][0]
    assert tf['type_description_hash'] == ref_tf['topic_metadata']['type_description_hash']
    assert tf['offered_qos_profiles'][0]['durability'] == 'transient_local'
    assert tf['offered_qos_profiles'][0]['depth'] == 1


@pytest.mark.skipif(not SHARED.is_dir(), reason='no ../shared/data/rosbag2')
@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_fields_match_a_real_rosbag2_bag(bag, storage):
    """The fields (and their order) of a bag rosbag2 wrote (version 7), plus what 8 and 9 add."""
    real = _load(SHARED / storage / 'cdr_test' / 'metadata.yaml')['rosbag2_bagfile_information']
    ours = _load(bag / 'metadata.yaml')['rosbag2_bagfile_information']
    assert [k for k in ours if k != 'ros_distro'] == list(real)  # ros_distro: since version 8
    for key in ('duration', 'starting_time'):
        assert list(ours[key]) == list(real[key])
    assert list(ours['files'][0]) == list(real['files'][0])
    real_t = real['topics_with_message_count'][0]
    ours_t = ours['topics_with_message_count'][0]
    assert list(ours_t) == list(real_t)
    assert list(ours_t['topic_metadata']) == list(real_t['topic_metadata'])
    # version 7 keeps the QoS as one YAML text with integer policies, version 9 as a list with
    # rmw strings; the fields and their order are the same.
    real_qos = _load(real_t['topic_metadata']['offered_qos_profiles'])[0]
    assert list(ours_t['topic_metadata']['offered_qos_profiles'][0]) == list(real_qos)


def test_storage_files_as_jazzy_writes_them(bag):
    info = _load(bag / 'metadata.yaml')['rosbag2_bagfile_information']
    (name,) = info['relative_file_paths']
    hashes = {
        t['topic_metadata']['name']: t['topic_metadata']['type_description_hash']
        for t in info['topics_with_message_count']
    }
    if name.endswith('.db3'):
        con = sqlite3.connect(bag / name)
        try:
            assert con.execute('SELECT schema_version, ros_distro FROM schema').fetchall() == [
                (4, 'jazzy')
            ]
            (version, text), = con.execute('SELECT metadata_version, metadata FROM metadata')
            rows = con.execute(
                'SELECT name, offered_qos_profiles, type_description_hash FROM topics'
            )
            topics = {n: (_load(q), h) for n, q, h in rows}
        finally:
            con.close()
    else:
        with (bag / name).open('rb') as fh:
            reader = make_reader(fh)
            summary = reader.get_summary()
            channels = {c.topic: c.metadata for c in summary.channels.values()}
            (record,) = [m for m in reader.iter_metadata() if m.name == 'rosbag2']
        keys = {'offered_qos_profiles', 'topic_type_hash'}
        assert all(set(m) == keys for m in channels.values())
        topics = {
            n: (_load(m['offered_qos_profiles']), m['topic_type_hash'])
            for n, m in channels.items()
        }
        version, text = 9, record.metadata['serialized_metadata']
    # the embedded metadata is the metadata.yaml document
    assert version == 9 and _load(text) == info
    assert set(topics) == set(hashes)
    for topic, (qos, type_hash) in topics.items():
        assert type_hash == hashes[topic] and type_hash.startswith('RIHS01_')
        assert qos == info_qos(info, topic)


def info_qos(info: dict, topic: str) -> list:
    for t in info['topics_with_message_count']:
        if t['topic_metadata']['name'] == topic:
            return t['topic_metadata']['offered_qos_profiles']
    raise KeyError(topic)


def _installed_type_description(msgtype: str) -> Path | None:
    pkg, _, name = msgtype.split('/')
    for prefix in (Path(sys.prefix), *(Path(p) for p in sys.path if p)):
        for share in (prefix / 'share', prefix.parent / 'share'):
            path = share / pkg / 'msg' / f'{name}.json'
            if path.is_file():
                return path
    return None


@pytest.mark.parametrize(
    'msgtype',
    [
        'sensor_msgs/msg/Image',
        'sensor_msgs/msg/CompressedImage',
        'sensor_msgs/msg/CameraInfo',
        'sensor_msgs/msg/JointState',
        'rosgraph_msgs/msg/Clock',
        'std_msgs/msg/String',
        'geometry_msgs/msg/TransformStamped',
        'visualization_msgs/msg/MarkerArray',
        'diagnostic_msgs/msg/DiagnosticArray',
    ],
)
def test_type_hash_is_what_rosidl_computes(msgtype):
    """Our RIHS01 hashes equal the installed packages' and rosidl's hash of the description."""
    path = _installed_type_description(msgtype)
    if path is None:
        pytest.skip(f'no installed type description for {msgtype}')
    desc = json.loads(path.read_text())
    shipped = {h['type_name']: h['hash_string'] for h in desc['type_hashes']}
    assert b.type_hash(msgtype) == shipped[msgtype]
    calc = pytest.importorskip('rosidl_generator_type_description').calculate_type_hash
    assert calc(desc['type_description_msg']) == shipped[msgtype]


def test_tf_message_hash_is_jazzys():
    # tf2_msgs is not installed here: the value `ros2 topic info -v /tf` prints on Jazzy.
    ref = _load(REFERENCE)['rosbag2_bagfile_information']['topics_with_message_count'][0]
    assert b.type_hash('tf2_msgs/msg/TFMessage') == ref['topic_metadata']['type_description_hash']


def test_our_reader_and_rosbags_read_it(bag):
    with b.open_reader(bag) as r:
        assert r.version == 9 and r.ros_distro == 'jazzy' and r.warnings == []
        topics = r.topics
        assert topics['/tf_static'].qos[0].durability.name == 'TRANSIENT_LOCAL'
        assert topics['/tf_static'].qos[0].depth == 1
        assert all(t.type_hash == b.type_hash(t.msgtype) for t in topics.values())
        msgs = {m.topic: m.msg for m in r.messages(decode=True)}
    assert list(msgs['/joint_states'].position) == [0.5]
    store = get_typestore(Stores.ROS2_JAZZY)
    with RosbagsReader(bag) as r:
        assert r.ros_distro == 'jazzy'
        conns = {c.topic: c for c in r.connections}
        assert conns['/tf_static'].ext.offered_qos_profiles[0].depth == 1
        got = {c.topic: store.deserialize_cdr(d, c.msgtype) for c, _, d in r.messages()}
    assert got['/clock'].clock.sec == STAMP // 10**9


def test_the_sqlite3_writer_still_runs_in_wal_mode(tmp_path):
    """Naming the distro in the schema row must not leave a transaction open (WAL needs none)."""
    with b.BagWriter(tmp_path / 'wal', 'sqlite3') as w:
        conn = w._w.storage.conn
        assert conn.execute('PRAGMA journal_mode').fetchone()[0] == 'wal'
        w.write('/clock', STAMP, b.clock_msg(STAMP))


def test_bare_mcap_file_gives_the_channel_type_hash(tmp_path):
    bag = _write_bag(tmp_path / 'bare', 'mcap')
    (bag / 'metadata.yaml').unlink()
    (mcap,) = bag.glob('*.mcap')
    with b.open_reader(mcap) as r:
        assert r.topics['/cam0/image_raw'].type_hash == b.type_hash('sensor_msgs/msg/Image')
    with mcap.open('rb') as fh:
        summary = make_reader(fh).get_summary()
    meta = next(iter(summary.channels.values())).metadata
    assert read_channel_metadata(_mcap_metadata_bytes(meta)) == dict(meta)


def _mcap_metadata_bytes(meta: dict) -> bytes:
    out = b''
    for key, value in meta.items():
        for s in (key, value):
            out += len(s.encode()).to_bytes(4, 'little') + s.encode()
    return out


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_older_bags_still_read(tmp_path, storage):
    """A version 8 bag (QoS as one string of integer enums, no MCAP type hash) still reads."""
    store = get_typestore(Stores.ROS2_JAZZY)
    path = tmp_path / 'v8'
    w = RosbagsWriter(path, version=8, storage_plugin=StoragePlugin[storage.upper()])
    w.open()
    conn = w.add_connection(
        '/clock', 'rosgraph_msgs/msg/Clock', typestore=store,
        offered_qos_profiles=[b.make_qos(transient_local=True, depth=3)],
    )
    w.write(conn, STAMP, store.serialize_cdr(b.clock_msg(STAMP), 'rosgraph_msgs/msg/Clock'))
    w.close()
    info = _load(path / 'metadata.yaml')['rosbag2_bagfile_information']
    qos_text = info['topics_with_message_count'][0]['topic_metadata']['offered_qos_profiles']
    assert isinstance(qos_text, str)
    with b.open_reader(path) as r:
        assert r.version == 8 and r.message_count == 1
        (topic,) = r.topics.values()
        assert topic.qos[0].depth == 3 and topic.qos[0].durability.name == 'TRANSIENT_LOCAL'
        assert topic.type_hash == b.type_hash('rosgraph_msgs/msg/Clock')
        (m,) = list(r.messages(decode=True))
    assert m.msg.clock.sec == STAMP // 10**9


@pytest.mark.skipif(not SHARED.is_dir(), reason='no ../shared/data/rosbag2')
@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_real_rosbag2_bags_still_read(storage):
    with b.open_reader(SHARED / storage / 'talker') as r:
        assert r.version == 4 and r.topics['/topic'].count == 10
        assert r.topics['/topic'].qos[0].durability.name == 'VOLATILE'
    with b.open_reader(SHARED / storage / 'cdr_test') as r:
        assert r.version == 7 and r.message_count == 7
