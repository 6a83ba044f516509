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
The bag round trip on a live graph (real DDS on loopback, private domain 83).

Record -> play -> camera_sync + estimator -> joint_states.

1. The test process publishes synthetic 640x480 camera images of the room (empty sets first, then
   sets with a person in known poses; one stamp per set) on the four ``<camera>/image_raw`` topics
   while ``silpose record`` runs as a subprocess and stops itself with ``--max-messages``.
2. ``silpose run`` starts camera_sync and estimator from a parameter file on sim time: background
   learnt on start from exactly the empty sets, the cheapest schedule, ``frame_policy: all``.
3. ``silpose play BAG --clock`` replays the recording.
4. The test's subscriber gets one joint_states per person set, stamped with the recorded image
   stamps, with the root position near the truth.

No wall-clock speed is asserted; every wait has a generous timeout.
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
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402, I100
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from ros_helpers import cli, environment, graph_env, probe_graph  # noqa: E402
from sensor_msgs.msg import Image, JointState  # noqa: E402
from silpose_ros.bag import open_reader  # noqa: E402
from silpose_ros.bag.record import CAMERA_NAMES  # noqa: E402
from silpose_ros.ros import messages  # noqa: E402


REPO = Path(__file__).resolve().parents[2]
ROS_ENV = graph_env('83')
N_EMPTY = 4
N_PERSON = 2
T0 = 1_700_000_000_000_000_000
PERIOD = 40_000_000  # header stamps 25 Hz apart
SEND_GAP = 0.25  # wall seconds between published sets (so play replays them that far apart, too)
ESTIMATOR = {
    'resolution': '160x120',
    'mode': 'single',
    'nover': 2,
    'nlimit': 1,
    'restarts': 2,
    'seed': 7,
    'frame_policy': 'all',
    'publish_residual_image': False,
}


@pytest.fixture(scope='module', autouse=True)
def ros_env():
    # Set before any rclpy.init in this process and inherited by every subprocess.
    with environment(ROS_ENV):
        yield


@pytest.fixture(scope='module')
def graph(ros_env):
    with probe_graph('roundtrip_probe') as (node, ex, context):
        yield node, ex


@pytest.fixture(scope='module')
def scene():
    """
    (rig, poses, sets).

    Sets = [(stamp_ns, [image per camera])], N_EMPTY empty-room sets then one per pose.
    """
    from silpose_ros.core.avatar import AvatarModel
    from silpose_ros.core.cameras import default_rig
    from silpose_ros.core.poses import sample_poses
    from silpose_ros.sim.scene import room_images

    model = AvatarModel.load()
    rig = default_rig()
    assert [c.name for c in rig] == list(CAMERA_NAMES)
    assert all((c.width, c.height) == (640, 480) for c in rig)
    poses = sample_poses(model, rig, 3, seed=3)[
        :N_PERSON
    ]  # poses the cheap schedule finds (test_process_bag)
    rng = np.random.default_rng(0)
    sets = []
    for i in range(N_EMPTY + N_PERSON):
        imgs = room_images(rig, None if i < N_EMPTY else poses[i - N_EMPTY], rng, model=model)
        sets.append((T0 + i * PERIOD, imgs))
    _warm_kernel_cache(rig, model, poses[0], sets)
    return rig, poses, sets


def _warm_kernel_cache(rig, model, pose, sets):
    """
    Compile the numba kernels here, so they land in numba's on-disk cache.

    Then ``silpose run`` loads them.

    With a cold cache the nodes' first pose waits for the compile (over a minute on a busy
    machine); this test is about the graph, not about compile times.
    """
    from silpose_ros.core.anneal import AnnealConfig
    from silpose_ros.core.background import BackgroundModel, warm_up
    from silpose_ros.core.estimator import EstimatorConfig, PoseEstimator
    from silpose_ros.core.extractor import SilhouetteExtractor, silhouettes_from_images
    from silpose_ros.core.raster import render_pose

    warm_up()
    # camera_sync's path on a frame with a person (clean-up kernels only run on foreground), as in
    # the node
    cam = rig[0]
    ex = SilhouetteExtractor(cam, 160, 120, BackgroundModel(cam.name))
    ex.learn([imgs[0] for _, imgs in sets[:N_EMPTY]])
    silhouettes_from_images([ex], [sets[-1][1][0]])
    small = rig.at_resolution((160, 120))
    est = PoseEstimator(
        rig, model, EstimatorConfig(anneal=AnnealConfig(nover=2, nlimit=1, seed=7), restarts=2)
    )
    est.estimate(render_pose(small, model, pose))


def _wait(pred, timeout, ex=None, what='condition', procs=()):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return
        for p in procs:
            if p.poll() is not None:
                raise AssertionError(
                    f'a subprocess exited ({p.returncode}) while waiting for {what}:\n'
                    f'{p.stdout.read() if p.stdout else ""}'
                )
        if ex is not None:
            ex.spin_once(timeout_sec=0.02)
        else:
            time.sleep(0.02)
    raise AssertionError(f'timed out after {timeout} s waiting for {what}')


def _stop(proc, timeout=15):
    """SIGINT, then wait; kill if it hangs. Returns its output."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out or ''


def _record(graph, scene, out):
    node, ex = graph
    rig, _, sets = scene
    topics = [f'/{c.name}/image_raw' for c in rig]
    qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
    pubs = [node.create_publisher(Image, t, qos) for t in topics]
    n = len(sets) * len(rig)
    proc = subprocess.Popen(
        cli(
            'record',
            str(out),
            '--topics',
            *topics,
            '--max-messages',
            str(n),
            '--duration',
            '60',
            '--json',
        ),
        cwd=str(REPO),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        _wait(
            lambda: all(p.get_subscription_count() > 0 for p in pubs),
            30,
            what="the recorder's subscriptions",
            procs=[proc],
        )
        for stamp, imgs in sets:
            for p, cam, img in zip(pubs, rig, imgs):
                msg = messages.array_to_image_msg(img, 'rgb8')
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
                msg.header.frame_id = cam.frame_id
                p.publish(msg)
            time.sleep(SEND_GAP)
        output, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            output = _stop(proc)
        for p in pubs:
            node.destroy_publisher(p)
    assert proc.returncode == 0, output
    return topics


def _params(path: Path, topics) -> Path:
    """
    One file for ``silpose run``: camera_sync learns the background from the first N_EMPTY sets.

    camera_sync's image subscriptions are switched to reliable (its documented ``qos_overrides``):
    with the default sensor-data QoS (best effort, depth 5) most replayed 640x480 rgb8 frames were
    lost on loopback, so the background never completed; that is a QoS choice to make per
    deployment, not what this test is about.
    """
    qos = ''.join(
        f'      {t}:\n        subscription:\n          reliability: reliable\n          depth: '
        '20\n'
        for t in topics
    )
    text = (
        'camera_sync:\n  ros__parameters:\n    use_sim_time: true\n    resolution: "160x120"\n'
        f'    learn_background_on_start: true\n    background_frames: {N_EMPTY}\n'
        '    worker_queue: 20\n    queue_size: 20\n    workers: 2\n'
        '    qos_overrides:\n'
        + qos
        + 'estimator:\n  ros__parameters:\n    use_sim_time: true\n    queue_size: 20\n'
        + ''.join(f'    {k}: {json.dumps(v)}\n' for k, v in ESTIMATOR.items())
    )
    path.write_text(text)
    return path


def test_record_play_estimate_roundtrip(graph, scene, tmp_path):
    node, ex = graph
    rig, poses, sets = scene
    bag = tmp_path / 'rec'

    # (1) record the live images
    topics = _record(graph, scene, bag)
    with open_reader(bag) as r:
        assert r.warnings == []
        assert {n: t.count for n, t in r.topics.items()} == {t: len(sets) for t in topics}
        frames = list(r.images())
        assert r.undecodable == 0
    for t in topics:
        assert [f.stamp_ns for f in frames if f.topic == t] == [s for s, _ in sets]
    for f in frames:
        assert f.image.shape == (480, 640, 3)
    person_stamps = [s for s, _ in sets[N_EMPTY:]]

    # (2) the nodes, on sim time
    params = _params(tmp_path / 'params.yaml', topics)
    got = []
    sub = node.create_subscription(
        JointState,
        'joint_states',
        got.append,
        QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE),
    )
    diags = []
    dsub = node.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 50)
    log = tmp_path / 'run.log'
    log_fh = open(log, 'w')
    run = subprocess.Popen(
        cli('run', '--params', str(params), '--ros-args', '-p', 'use_sim_time:=true'),
        cwd=str(REPO),
        stdout=log_fh,
        stderr=subprocess.STDOUT,
        text=True,
    )
    play = None
    try:
        _wait(
            lambda: (
                all(node.count_subscribers(t) > 0 for t in topics)
                and node.count_publishers('/joint_states') > 0
                and sub.get_publisher_count() > 0
            ),
            40,
            ex,
            what='camera_sync and estimator on the graph',
            procs=[run],
        )
        # (3) replay with /clock
        play = subprocess.Popen(
            cli('play', str(bag), '--clock', '--wait-for-subscribers', '20', '--json'),
            cwd=str(REPO),
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        _wait(lambda: play.poll() is not None, 60, ex, what='play to finish', procs=[run])
        play_out = play.stdout.read()
        assert play.returncode == 0, play_out
        summary = json.loads(play_out[play_out.index('{'):])
        assert summary['published'] == {t: len(sets) for t in topics}
        assert summary['unacknowledged'] == [], play_out
        # (4) one pose per person set
        _wait(lambda: len(got) >= N_PERSON, 60, ex, what=f'{N_PERSON} joint_states', procs=[run])
        end = time.monotonic() + 0.5  # anything extra (there must be nothing) would show up now
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
    except AssertionError as exc:
        if run.poll() is None:  # where its threads wait (enable_stack_dumps), then stop it
            run.send_signal(signal.SIGUSR1)
            time.sleep(1.0)
        _stop(run)
        last = {
            st.name: '; '.join(f'{kv.key}={kv.value}' for kv in st.values)
            for d in diags
            for st in d.status
        }
        raise AssertionError(
            f'{exc}\n--- last /diagnostics: {last}\n--- silpose run:\n{log.read_text()}'
        ) from None
    finally:
        node.destroy_subscription(sub)
        node.destroy_subscription(dsub)
        if play is not None and play.poll() is None:
            _stop(play)
        _stop(run)
        log_fh.close()
    run_out = log.read_text()
    assert run.returncode == 0, run_out
    assert 'background ready: learnt from 4 synchronised sets' in run_out, run_out

    assert [
        m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in got
    ] == person_stamps, run_out
    for m, truth in zip(got, poses):
        assert m.header.frame_id == 'world'
        assert list(m.name[:2]) == ['root_x', 'root_y']
        q = np.asarray(m.position)
        assert np.linalg.norm(q[:2] - truth[:2]) < 0.3, (q[:3], truth[:3])
