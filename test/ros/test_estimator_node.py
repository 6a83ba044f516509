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
The estimator node in a real graph (rclpy, DDS on loopback).

Synthetic silhouettes of a known pose in, joint_states / residual / keypoints / residual image /
diagnostics out; a subscriber in another process; parameter files, start-up validation, live
parameter changes over the parameter services, sim time, and bad input that must not stop the node.
Plus the launch file's structure, without ros2 launch.
"""

import os
from pathlib import Path
import re
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest


rclpy = pytest.importorskip('rclpy')

# imported after importorskip, so the module skips without ROS: hence E402 (and I100 here)
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402, I100
from rcl_interfaces.msg import Log  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.parameter_client import AsyncParameterClient  # noqa: E402
from ros_helpers import graph_env, wait_for  # noqa: E402
from silpose_ros.core import images  # noqa: E402
from silpose_ros.core.cameras import default_rig  # noqa: E402
from silpose_ros.ros import messages  # noqa: E402
from silpose_ros.tools.demo_motion import demo_motion  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from visualization_msgs.msg import Marker  # noqa: E402
from estimator_harness import estimate, Harness, next_stamp, RES  # noqa: E402, I100


DOMAIN_ID = '75'
CONFIG_DOMAIN_ID = (
    '77'  # parameter-file nodes live apart, so their 'estimator' does not join the main graph
)
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope='module')
def scene(make_scene, model, rig):
    """
    Return conftest's make_scene with two walking poses of the demo at RES.

    The graph is conftest's 'ros'.
    """
    return make_scene(demo_motion(model, rig, 13, seed=3)[[0, 12]], RES)


@pytest.fixture(scope='module')
def graph(ros):
    from silpose_ros.ros.estimator_node import EstimatorNode

    ctx, exe = ros
    names = default_rig().names
    node = EstimatorNode(
        context=ctx,
        parameter_overrides=[
            Parameter('nover', value=2),
            Parameter('nlimit', value=1),
            Parameter('mode', value='single'),
            Parameter('restarts', value=2),
            Parameter('frame_policy', value='all'),
            Parameter('diagnostics_period', value=0.3),
            Parameter('silent_timeout', value=1.0),
            Parameter('queue_size', value=4),
        ],
    )
    exe.add_node(node)
    h = Harness(ctx, exe, names)
    assert wait_for(lambda: all(p.get_subscription_count() >= 1 for p in h.pubs)), (
        'discovery: silhouettes'
    )
    assert wait_for(lambda: node._joint_pub.get_subscription_count() >= 1), (
        'discovery: joint_states'
    )
    assert wait_for(lambda: node._image_pub.get_subscription_count() >= 1), (
        'discovery: residual image'
    )
    yield node, h
    exe.remove_node(h.node)
    exe.remove_node(node)
    h.node.destroy_node()
    node.destroy_node()


# ------------------------------------------------------------------------------------------------
# outputs
def test_joint_states_near_the_truth_with_the_input_stamp(graph, scene):
    node, h = graph
    model, rig, poses, sils = scene
    # The cheap schedule of the other tests (nover 2, nlimit 1) sometimes settles on a mirrored
    # pose from a single view set; the balanced row of Table 1 makes the accuracy check robust
    # (about 0.4 s here).
    assert all(
        r.successful
        for r in node.set_parameters(
            [
                Parameter('nover', value=10),
                Parameter('nlimit', value=5),
                Parameter('restarts', value=4),
            ]
        )
    )
    try:
        stamp, js = estimate(h, sils[0])
    finally:
        node.set_parameters(
            [
                Parameter('nover', value=2),
                Parameter('nlimit', value=1),
                Parameter('restarts', value=2),
            ]
        )
    urdf_joints = re.findall(
        r'<joint name="([^"]+)" type="(?:prismatic|revolute)"', model.to_urdf()
    )
    assert list(js.name) == model.joint_names == urdf_joints
    assert js.header.frame_id == 'world'
    assert (js.header.stamp.sec, js.header.stamp.nanosec) == stamp
    assert len(js.velocity) == 0 and len(js.effort) == 0
    pose = np.array(js.position)
    assert np.hypot(*(pose[:2] - poses[0][:2])) < 0.15
    err = float(model.positional_residual_cm(pose, poses[0])[0])
    assert err < 15.0, err  # measured: about 3 cm

    assert wait_for(lambda: h.residuals and h.markers and h.images, timeout=10.0)
    assert 0.0 <= h.residuals[-1].data < 0.5
    markers = h.markers[-1].markers
    spheres = [m for m in markers if m.type == Marker.SPHERE]
    assert sorted(m.ns for m in spheres) == sorted(model.keypoint_names)
    assert all(
        m.header.frame_id == 'world' and (m.header.stamp.sec, m.header.stamp.nanosec) == stamp
        for m in markers
    )
    lines = [m for m in markers if m.type == Marker.LINE_LIST]
    assert len(lines) == 1 and len(lines[0].points) % 2 == 0 and len(lines[0].points) >= 20
    kp = model.keypoints_of(pose)[0]
    head = next(m for m in spheres if m.ns == 'head')
    assert np.allclose(
        [head.pose.position.x, head.pose.position.y, head.pose.position.z],
        kp[model.keypoint_names.index('head')],
    )
    img = h.images[-1]
    assert img.encoding == 'rgb8' and img.height == RES[1] and img.width == 4 * RES[0] + 3 * 2
    assert (img.header.stamp.sec, img.header.stamp.nanosec) == stamp
    arr = images.image_msg_to_array(img)
    assert (arr[:, : RES[0]] == (200, 200, 200)).all(
        axis=2
    ).sum() > 100  # overlap pixels in the first camera


def test_diagnostics_report_rates_times_and_residual(graph, scene):
    node, h = graph
    sils = scene[3]

    def ok():
        return [
            s
            for s in h.statuses('estimator')
            if s.level == DiagnosticStatus.OK and 'estimating' in s.message
        ]

    # OK needs silhouettes from every camera within silent_timeout (1 s here), so keep them coming
    assert wait_for(lambda: (estimate(h, sils[1]), ok())[1], timeout=20.0, period=0.05)
    st = ok()[-1]
    keys = {kv.key for kv in st.values}
    for k in (
        'set rate (Hz)',
        'sets skipped',
        'time per frame mean (ms)',
        'evaluations per second',
        'last residual',
        'input rate cam_front_left (Hz)',
        'fresh searches (tracking)',
    ):
        assert k in keys, k
    values = {kv.key: kv.value for kv in st.values}
    assert float(values['evaluations per second']) > 0
    assert values['fresh searches (tracking)'] == 'none'  # single mode never searches afresh


def test_subscriber_in_another_process(graph, scene, tmp_path):
    node, h = graph
    model, rig, poses, sils = scene
    script = tmp_path / 'listen.py'
    script.write_text(
        textwrap.dedent("""
        import sys, rclpy
        from rclpy.node import Node
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64
        rclpy.init()
        n = Node("external_listener")
        got = {}
        n.create_subscription(
            JointState, "joint_states",
            lambda m: got.setdefault("js", f"{m.header.stamp.sec} {len(m.name)}"), 10)
        n.create_subscription(
            Float64, "/estimator/residual", lambda m: got.setdefault("res", m.data), 10)
        print("READY", flush=True)
        while rclpy.ok() and len(got) < 2:
            rclpy.spin_once(n, timeout_sec=0.1)
        print("JS", got["js"], flush=True)
        print("RES", got["res"], flush=True)
        n.destroy_node()
        rclpy.try_shutdown()
    """)
    )
    env = dict(os.environ, **graph_env(DOMAIN_ID))
    proc = subprocess.Popen(
        [sys.executable, str(script)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        assert wait_for(
            lambda: (
                node._joint_pub.get_subscription_count() >= 2
                and node._residual_pub.get_subscription_count() >= 2
            ),
            timeout=30.0,
        ), 'external discovery'
        sent = []
        end = time.monotonic() + 45.0
        while proc.poll() is None and time.monotonic() < end:
            stamp, _ = estimate(h, sils[1])
            sent.append(stamp[0])
            time.sleep(0.2)
        out, err = proc.communicate(timeout=10.0)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    js = next(line for line in out.splitlines() if line.startswith('JS')).split()
    assert int(js[1]) in sent and int(js[2]) == len(model.joint_names)
    res = float(next(line for line in out.splitlines() if line.startswith('RES')).split()[1])
    assert 0.0 <= res < 1.0


# ------------------------------------------------------------------------------------------------
# parameters
def test_live_parameter_change_and_refusals(graph, scene):
    node, h = graph
    model, rig, poses, sils = scene
    client = AsyncParameterClient(h.node, 'estimator')
    assert client.wait_for_services(timeout_sec=10.0)

    def set_params(params):
        fut = client.set_parameters(params)
        assert wait_for(fut.done, timeout=10.0)
        return fut.result().results

    (ok,) = set_params([Parameter('nover', value=3)])
    assert ok.successful, ok.reason
    assert node.get_parameter('nover').value == 3
    estimate(h, sils[0])
    assert node.estimator.config.anneal.nover == 3.0  # applied by the worker before that frame

    (bad,) = set_params([Parameter('nover', value=0)])
    assert not bad.successful and 'nover' in bad.reason and 'range' in bad.reason
    # each within its range, but together a schedule that cannot run (nover 10000 once took
    # 1.5 GB and more and never finished a frame)
    both = [Parameter('nover', value=1000), Parameter('cooling', value=0.99)]
    bad = node._validate_parameters(both)
    assert not bad.successful and 'nover 1000' in bad.reason and 'GiB' in bad.reason
    (bad,) = set_params([Parameter('mode', value='fastest')])
    assert not bad.successful and 'mode' in bad.reason and 'tracking' in bad.reason
    (bad,) = set_params([Parameter('cooling', value=1.5)])
    assert not bad.successful and 'cooling' in bad.reason
    (bad,) = set_params([Parameter('resolution', value='320x240')])
    assert not bad.successful and 'read-only' in bad.reason.lower().replace(
        'read only', 'read-only'
    )
    assert node.get_parameter('nover').value == 3 and node.get_parameter('mode').value == 'single'
    (ok,) = set_params([Parameter('nover', value=2)])
    assert ok.successful


def test_tracking_fresh_searches_reach_the_diagnostics(graph, scene):
    node, h = graph
    sils = scene[3]
    # the other checks off, recovery_interval 1: every tracking frame is searched afresh
    change = {'mode': 'tracking', 'recovery_interval': 1, 'recovery_residual_ratio': 0.0,
              'recovery_max_root_step': 0.0, 'recovery_max_joint_step': 0.0,
              'recovery_min_limb_support': 0.0}
    old = [node.get_parameter(k) for k in change]
    results = node.set_parameters([Parameter(k, value=v) for k, v in change.items()])
    try:
        assert all(r.successful for r in results), [r.reason for r in results]
        before = node.counters().get('fresh_searches', 0)
        for _ in range(3):
            estimate(h, sils[1])
        assert node.counters().get('fresh_searches', 0) - before >= 2

        def reported():
            return [kv.value for st in h.statuses('estimator') for kv in st.values
                    if kv.key == 'fresh searches (tracking)' and 'periodic' in kv.value]

        assert wait_for(reported, timeout=10.0)
        assert re.match(r'\d+ \(\d+ kept the fresh pose; started by: periodic \d+\)$',
                        reported()[-1])
    finally:
        assert all(r.successful for r in node.set_parameters(old))


def test_reset_service(graph):
    node, h = graph
    cli = h.node.create_client(Trigger, '/estimator/reset')
    assert cli.wait_for_service(timeout_sec=10.0)
    fut = cli.call_async(Trigger.Request())
    assert wait_for(fut.done, timeout=10.0)
    assert fut.result().success and 'tracking' in fut.result().message
    h.node.destroy_client(cli)


# ------------------------------------------------------------------------------------------------
# bad input
def test_bad_input_is_reported_and_the_node_keeps_running(graph, scene):
    node, h = graph
    model, rig, poses, sils = scene
    base = node.counters()

    # wrong encoding on one camera: that set never completes, the others' images wait in the buffer
    rgb = messages.array_to_image_msg(np.zeros((RES[1], RES[0], 3), np.uint8), 'rgb8')
    h.publish(sils[0], next_stamp(), override={1: rgb})
    # wrong size on another
    small = messages.mask_to_image_msg(np.zeros((60, 80), bool))
    h.publish(sils[0], next_stamp(), override={2: small})
    assert wait_for(
        lambda: (
            node.counters()['unsupported_encoding']['cam_front_right']
            > base['unsupported_encoding']['cam_front_right']
            and node.counters()['wrong_size']['cam_back_right']
            > base['wrong_size']['cam_back_right']
        ),
        timeout=10.0,
    )
    assert wait_for(lambda: h.log_matching('mono8', 'rgb8', level=Log.WARN), timeout=5.0)
    assert wait_for(lambda: h.log_matching('80x60', '160x120', level=Log.WARN), timeout=5.0)

    # a camera that stops publishing: its sets never complete; diagnostics name it
    n_diags = len(h.statuses('estimator'))

    def partial_sets_named():
        h.publish(sils[0], next_stamp(), cameras={0, 1, 2})
        return any(
            s.level == DiagnosticStatus.WARN and 'cam_back_left' in s.message
            for s in h.statuses('estimator')[n_diags:]
        )

    assert wait_for(partial_sets_named, timeout=10.0, period=0.1)

    # stamps out of order: an older set than the last one is refused, not estimated
    stamp_new, _ = estimate(h, sils[0])
    old = (stamp_new[0], stamp_new[1] - 200_000_000)
    h.publish(sils[0], old)
    assert wait_for(
        lambda: (
            sum(node.counters()['out_of_order'].values()) >= sum(base['out_of_order'].values()) + 4
        ),
        timeout=10.0,
    )
    assert wait_for(lambda: h.log_matching('not newer', level=Log.WARN), timeout=5.0)
    c = node.counters()
    assert (
        c['sets_incomplete'] >= base.get('sets_incomplete', 0) + 5
    )  # the 2 bad + at least 3 partial sets
    assert (
        c['missing_from_incomplete_sets']['cam_back_left']
        >= base['missing_from_incomplete_sets']['cam_back_left'] + 3
    )

    # nobody in view: SilhouetteMissing is counted and warned about
    empty = [np.zeros((RES[1], RES[0]), bool)] * 4
    h.publish(empty, next_stamp())
    assert wait_for(
        lambda: node.counters().get('silhouette_missing', 0) > base.get('silhouette_missing', 0),
        timeout=15.0,
    )
    assert wait_for(
        lambda: h.log_matching('silhouette', 'no pose published', level=Log.WARN), timeout=5.0
    )

    # and the node still estimates
    estimate(h, sils[1])
    assert h.joint_state(old) is None
    assert node.counters().get('processing_errors', 0) == base.get('processing_errors', 0)


def test_a_warning_then_malformed_silhouettes_never_stop_the_worker(graph, scene):
    """
    A warning (wrong encoding), then silhouettes labelled 8UC1.

    (the same bytes as mono8: estimated), then silhouettes whose fields contradict each other
    (errors, raised in the worker): each error is counted and logged, and the node goes on
    estimating.
    """
    node, h = graph
    model, rig, poses, sils = scene
    rgb = messages.array_to_image_msg(np.zeros((RES[1], RES[0], 3), np.uint8), 'rgb8')
    h.publish(sils[0], next_stamp(), override={0: rgb})
    assert wait_for(lambda: h.log_matching('mono8', 'rgb8', level=Log.WARN), timeout=5.0)

    as_8uc1 = []
    for m in sils[0]:
        msg = messages.mask_to_image_msg(m)
        msg.encoding = '8UC1'
        as_8uc1.append(msg)
    stamp = next_stamp()
    h.publish(sils[0], stamp, override=dict(enumerate(as_8uc1)))
    assert wait_for(lambda: h.joint_state(stamp) is not None, timeout=30.0), (
        '8UC1 silhouettes not estimated'
    )

    good = messages.mask_to_image_msg(sils[0][3])
    short = messages.mask_to_image_msg(sils[0][3])
    short.data = good.data[: RES[0] * (RES[1] - 1)]
    narrow = messages.mask_to_image_msg(sils[0][3])
    narrow.step = RES[0] // 2
    for bad in (short, narrow):
        before = node.counters().get('processing_errors', 0)
        h.publish(sils[0], next_stamp(), override={3: bad})
        assert wait_for(lambda: node.counters().get('processing_errors', 0) > before, timeout=15.0)
        estimate(h, sils[1])
    assert node._worker.is_alive()
    # Both are MalformedImage: the log says the first, as the throttle logs one per cause per 5 s.
    assert h.log_matching('failed', 'bytes', level=Log.ERROR)

    def cause_entry():
        """Return the newest /diagnostics entry of this cause, once it counts both errors."""
        entries = [
            {kv.key: kv.value for kv in s.values} for s in h.statuses('estimator: MalformedImage')
        ]
        return next((v for v in reversed(entries) if int(v['count']) >= 2), None)

    # one /diagnostics entry for this cause of failure, with its last example
    assert wait_for(lambda: cause_entry() is not None, timeout=10.0)
    assert 'step' in cause_entry()['last example']
    assert any(s.level == DiagnosticStatus.ERROR for s in h.statuses('estimator: MalformedImage'))
