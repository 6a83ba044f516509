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
``silpose record`` and ``silpose play`` on a live graph (real DDS on loopback, private domain).

record and play run as subprocesses of the ``silpose`` CLI, as a user would run them; the test
process holds the camera publishers and the subscribers that check what play sends.
"""

import json
from pathlib import Path
import signal
import subprocess
import time

import numpy as np
import pytest


rclpy = pytest.importorskip('rclpy')
# imported after importorskip, so the module skips without ROS: hence E402 (and I100 here)
from bag_fixtures import CAMERA_NAMES, synthetic_frames, write_camera_bag  # noqa: E402, I100
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from ros_helpers import cli, environment, graph_env, probe_graph  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Image  # noqa: E402
from silpose_ros.bag import jazzy_typestore, open_reader  # noqa: E402


REPO = Path(__file__).resolve().parents[2]
CAMS = list(CAMERA_NAMES)
N_FRAMES = 5
STAMP0_NS = 100 * 1_000_000_000


ROS_ENV = graph_env('58')


@pytest.fixture(scope='module', autouse=True)
def ros_env():
    # Set before any rclpy.init in this process and inherited by the record/play subprocesses.
    with environment(ROS_ENV):
        yield


@pytest.fixture(scope='module')
def graph(ros_env):
    with probe_graph('bag_test_probe') as (node, ex, context):
        yield node, ex, context


def _wait(pred, timeout, ex=None, what='condition'):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return
        if ex is not None:
            ex.spin_once(timeout_sec=0.02)
        else:
            time.sleep(0.02)
    raise AssertionError(f'timed out after {timeout} s waiting for {what}')


def _frame(i, ci):
    m = Image()
    m.height, m.width, m.encoding, m.step = 4, 6, 'mono8', 6
    m.data = bytes((i * 10 + ci + k) % 256 for k in range(24))
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(STAMP0_NS + i * 50_000_000, 1_000_000_000)
    m.header.frame_id = f'{CAMS[ci]}_optical_frame'
    return m


def _publish_frames(node, pubs):
    for i in range(N_FRAMES):
        for ci, c in enumerate(CAMS):
            pubs[c].publish(_frame(i, ci))
        time.sleep(0.05)


def _record(graph, tmp_path, storage, stop):
    node, ex, _ = graph
    qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
    pubs = {c: node.create_publisher(Image, f'{c}/image_raw', qos) for c in CAMS}
    out = tmp_path / f'rec_{storage}'
    extra = ['--max-messages', str(N_FRAMES * len(CAMS))] if stop == 'max' else []
    proc = subprocess.Popen(
        cli('record', str(out), '--storage', storage, '--duration', '40', *extra),
        cwd=str(REPO),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        _wait(
            lambda: all(p.get_subscription_count() > 0 for p in pubs.values()),
            20,
            what='the recorder to subscribe to all four cameras',
        )
        _publish_frames(node, pubs)
        if stop == 'sigint':
            _wait(
                lambda: _count_in(out) >= N_FRAMES * len(CAMS) or proc.poll() is not None,
                15,
                what='the recorder to flush the frames',
            )
            proc.send_signal(signal.SIGINT)
        output, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for p in pubs.values():
            node.destroy_publisher(p)
    assert proc.returncode == 0, output
    return out


def _count_in(out):
    try:
        with open_reader(out) as r:
            return r.message_count
    except Exception:  # noqa: BLE001 - not written yet / not flushed yet
        return 0


def _check_recording(out, storage):
    with open_reader(out) as r:
        assert r.warnings == [] and r.storage == storage
        assert {n: (t.msgtype, t.count) for n, t in r.topics.items()} == {
            f'/{c}/image_raw': ('sensor_msgs/msg/Image', N_FRAMES) for c in CAMS
        }
        h = r.topics[f'/{CAMS[0]}/image_raw'].type_hash
        assert h == jazzy_typestore().hash_rihs01('sensor_msgs/msg/Image')
        frames = list(r.images())
        assert r.undecodable == 0
        for f in frames:
            ci = CAMS.index(f.topic.split('/')[1])
            i = (f.stamp_ns - STAMP0_NS) // 50_000_000
            ref = np.frombuffer(bytes(_frame(i, ci).data), np.uint8).reshape(4, 6)
            np.testing.assert_array_equal(f.image, ref)
            assert f.frame_id == f'{CAMS[ci]}_optical_frame'
        for c in CAMS:
            stamps = [f.stamp_ns for f in frames if f.topic == f'/{c}/image_raw']
            assert stamps == [STAMP0_NS + i * 50_000_000 for i in range(N_FRAMES)]
        logs = [f.log_time_ns for f in frames]
        assert logs == sorted(logs)
        return [(m.topic, m.log_time_ns, m.data) for m in r.messages()]


def test_record_stops_on_max_messages_then_play_with_clock(graph, tmp_path):
    out = _record(graph, tmp_path, 'mcap', stop='max')
    recorded = _check_recording(out, 'mcap')

    node, ex, context = graph
    got = []
    qos = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
    subs = [
        node.create_subscription(
            Image,
            f'{c}/image_raw',
            lambda m, c=c: got.append((f'/{c}/image_raw', m)),
            qos,
            raw=False,
        )
        for c in CAMS
    ]
    raw_got = []
    subs += [
        node.create_subscription(
            Image,
            f'{c}/image_raw',
            lambda d, c=c: raw_got.append((f'/{c}/image_raw', d)),
            qos,
            raw=True,
        )
        for c in CAMS
    ]
    subs.append(
        node.create_subscription(Clock, '/clock', lambda m: got.append(('/clock', m)), qos)
    )
    # A node on sim time, as the estimator would run during replay.
    sim = rclpy.create_node(
        'bag_test_sim',
        context=context,
        parameter_overrides=[Parameter('use_sim_time', value=True)],
    )
    ex.add_node(sim)
    try:
        proc = subprocess.Popen(
            cli('play', str(out), '--rate', '2', '--wait-for-subscribers', '15', '--json'),
            cwd=str(REPO),
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        _wait(lambda: proc.poll() is not None, 40, ex, what='play to finish')
        output = proc.stdout.read()
        assert proc.returncode == 0, output
        # every reliable subscriber (ours) acknowledged every message before the player left
        assert json.loads(output[output.index('{'):])['unacknowledged'] == [], output
        n_img = N_FRAMES * len(CAMS)
        _wait(
            lambda: len(raw_got) >= n_img and sum(t != '/clock' for t, _ in got) >= n_img,
            5,
            ex,
            what='all played frames',
        )
        last_log = recorded[-1][1]
        _wait(
            lambda: sim.get_clock().now().nanoseconds == last_log,
            5,
            ex,
            what='sim time to reach the bag end',
        )
    finally:
        for s in subs:
            node.destroy_subscription(s)
        ex.remove_node(sim)
        sim.destroy_node()

    # Same bytes, per topic in recorded order.
    for c in CAMS:
        t = f'/{c}/image_raw'
        assert [d for tt, d in raw_got if tt == t] == [d for tt, _, d in recorded if tt == t]
    # Stamps survive the round trip.
    for c in CAMS:
        t = f'/{c}/image_raw'
        stamps = [
            m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for tt, m in got if tt == t
        ]
        assert stamps == [STAMP0_NS + i * 50_000_000 for i in range(N_FRAMES)]
    # /clock carries bag time: never goes back, starts at the bag start, ends at the last message,
    # and holds every message's log time (it is published right before each message).
    clocks = [m.clock.sec * 1_000_000_000 + m.clock.nanosec for t, m in got if t == '/clock']
    assert clocks == sorted(clocks)
    assert clocks[0] == recorded[0][1] and clocks[-1] == last_log
    assert {lt for _, lt, _ in recorded} <= set(clocks)
    assert len(clocks) > len(recorded)  # the 100 Hz ticks in between as well


def test_record_sigint_sqlite_then_play_selected_topic_without_clock(graph, tmp_path):
    out = _record(graph, tmp_path, 'sqlite3', stop='sigint')
    recorded = _check_recording(out, 'sqlite3')
    node, ex, _ = graph
    got = []
    # Reliable: the player publishes reliably, and a best-effort subscriber lost frames on a busy
    # machine.
    qos = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
    topic = f'/{CAMS[1]}/image_raw'
    subs = [
        node.create_subscription(Image, topic, lambda d: got.append(('img', d)), qos, raw=True),
        node.create_subscription(Clock, '/clock', lambda m: got.append(('clock', m)), qos),
    ]
    try:
        proc = subprocess.Popen(
            cli(
                'play',
                str(out),
                '--rate',
                '4',
                '--no-clock',
                '--topics',
                topic.lstrip('/'),
                '--wait-for-subscribers',
                '15',
                '--start-offset',
                '0.04',
            ),
            cwd=str(REPO),
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        _wait(lambda: proc.poll() is not None, 40, ex, what='play to finish')
        assert proc.returncode == 0, proc.stdout.read()
        start = recorded[0][1] + 40_000_000
        want = [d for t, lt, d in recorded if t == topic and lt >= start]
        _wait(lambda: len(got) >= len(want), 5, ex, what='played frames')
        end = time.monotonic() + 0.3
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
    finally:
        for s in subs:
            node.destroy_subscription(s)
    assert [d for k, d in got if k == 'img'] == want and 0 < len(want) <= N_FRAMES
    assert not any(k == 'clock' for k, _ in got)


def test_play_reports_missing_topic_and_bad_rate(tmp_path):
    bag = write_camera_bag(tmp_path / 'bag', synthetic_frames(1, 8, 6))
    r = subprocess.run(
        cli('play', str(bag), '--topics', '/nope'),
        cwd=str(REPO),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert (
        r.returncode == 1
        and '/nope' in r.stderr
        and '/cam_front_left/image_raw [sensor_msgs/msg/Image]' in r.stderr
    )
    r = subprocess.run(
        cli('play', str(bag), '--rate', '0'),
        cwd=str(REPO),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and '--rate' in r.stderr
    for bad in ('inf', 'nan', '-1'):
        r = subprocess.run(
            cli('play', str(bag), '--wait-for-all-acked', bad),
            cwd=str(REPO),
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert r.returncode == 2 and '--wait-for-all-acked must be 0 .. 3600 s' in r.stderr, (
            r.stderr
        )
    r = subprocess.run(
        cli('record', str(bag)), cwd=str(REPO), capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 1 and 'exists already' in r.stderr
