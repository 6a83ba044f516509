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
camera_sync in-process with real rclpy and DDS on loopback.

Synthetic 640x480 images on 4 topics (two reliable, two best-effort publishers), background capture
through the service, silhouettes out; bad inputs keep it running.

Every test runs alone: ``graph`` is a node whose background is already captured (shared by the
module's tests, which only count from where they start), ``fresh_graph`` a node of the test's own,
in a namespace of its own, that has none yet.
"""

import contextlib
import itertools
import threading
import time

import numpy as np
import pytest


rclpy = pytest.importorskip('rclpy')

# imported after importorskip, so the module skips without ROS: hence E402 (and I100 here)
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402, I100
from rcl_interfaces.msg import Log  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import qos_profile_sensor_data, QoSProfile, ReliabilityPolicy  # noqa: E402
from ros_helpers import retire, wait_for  # noqa: E402
from sensor_msgs.msg import Image  # noqa: E402
from silpose_ros.core import images  # noqa: E402
from silpose_ros.core.cameras import load_rig  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402


DOMAIN_ID = '73'  # the conftest 'ros' fixture's graph
W, H = 640, 480
RES = (160, 120)
PERSON = (slice(160, 320), slice(280, 360))  # rows, cols at 640x480
NODE_PARAMETERS = {
    'background_frames': 3,
    'resolution': f'{RES[0]}x{RES[1]}',
    'diagnostics_period': 0.3,
}
_fresh_namespaces = (f'fresh_{k}' for k in itertools.count(1))


class Harness:
    """
    The test's side of the graph.

    Image publishers, silhouette/rosout/diagnostics subscribers, in namespace ``ns`` (None = root)
    like the node under test.
    """

    def __init__(self, ctx, exe, names, ns=None):
        self.node = Node('camera_sync_test_harness', context=ctx, namespace=ns)
        self.names = names
        self.lock = threading.Lock()
        self.sils = {n: [] for n in names}
        self.logs = []
        self.diags = []
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        # two cameras like reliable drivers, two like best-effort drivers or bag replay
        self.pubs = [
            self.node.create_publisher(
                Image, f'{n}/image_raw', reliable if i < 2 else qos_profile_sensor_data
            )
            for i, n in enumerate(names)
        ]
        for n in names:
            self.node.create_subscription(
                Image, f'silhouettes/{n}', lambda m, n=n: self._add(self.sils[n], m), reliable
            )
        self.node.create_subscription(
            Log, '/rosout', lambda m: self._add(self.logs, m), QoSProfile(depth=1000)
        )
        self.node.create_subscription(
            DiagnosticArray, '/diagnostics', lambda m: self._add(self.diags, m), 10
        )
        self.client = self.node.create_client(Trigger, 'camera_sync/capture_background')
        exe.add_node(self.node)
        rng = np.random.default_rng(0)
        yy, xx = np.mgrid[0:H, 0:W]
        base = np.stack([60 + 120 * xx / W, 80 + 80 * yy / H, 120 + 0 * xx], -1) + rng.normal(
            0, 10, (H, W, 3)
        )
        self.backgrounds, self.people = [], []
        for _ in range(4):
            noisy = np.clip(base + rng.normal(0, 2.5, base.shape), 0, 255).astype(np.uint8)
            self.backgrounds.append(images.encode_image(noisy, 'rgb8'))
            person = noisy.copy()
            person[PERSON] = (245, 240, 235)
            self.people.append(images.encode_image(person, 'rgb8'))
        self.k = 0

    def _add(self, lst, m):
        with self.lock:
            lst.append(m)

    def publish_set(self, person=False, override=None):
        """
        One image per camera with the same nominal stamp.

        (+ a little per-camera jitter, within slop).
        """
        self.k += 1
        t_ns = 1_000_000_000_000 + self.k * 33_333_333
        stamps = []
        for i, pub in enumerate(self.pubs):
            fields = (self.people if person else self.backgrounds)[self.k % 4]
            if override and i in override:
                fields = override[i]
            msg = images.fill_image_msg(Image(), fields)
            ns = t_ns + i * 1_500_000
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
            msg.header.frame_id = f'{self.names[i]}_optical_frame'
            pub.publish(msg)
            stamps.append((msg.header.stamp.sec, msg.header.stamp.nanosec))
        return stamps

    def sils_with_stamp(self, stamp):
        with self.lock:
            return {
                n: [
                    m
                    for m in self.sils[n]
                    if (m.header.stamp.sec, m.header.stamp.nanosec) == stamp
                ]
                for n in self.names
            }

    def log_matching(self, *words, level=None):
        with self.lock:
            return [
                m
                for m in self.logs
                if all(w in m.msg for w in words) and (level is None or m.level == level)
            ]

    def person_set_until_received(self, attempts=20):
        """Best-effort delivery may lose an image; publish sets until one comes back complete."""
        for _ in range(attempts):
            stamps = self.publish_set(person=True)
            if wait_for(lambda: all(self.sils_with_stamp(stamps[0]).values()), timeout=3.0):
                return stamps, {n: v[0] for n, v in self.sils_with_stamp(stamps[0]).items()}
        raise AssertionError(f'no complete silhouette set after {attempts} attempts')


@contextlib.contextmanager
def camera_sync_graph(ros, ns=None):
    """
    (node, harness).

    a camera_sync node (the test parameters) and its harness in namespace ``ns``, once each side
    has discovered the other; both destroyed afterwards.
    """
    from silpose_ros.ros.camera_sync_node import CameraSyncNode

    ctx, exe = ros
    names = load_rig(None).names
    node = CameraSyncNode(
        context=ctx,
        namespace=ns,
        parameter_overrides=[Parameter(k, value=v) for k, v in NODE_PARAMETERS.items()],
    )
    exe.add_node(node)
    h = Harness(ctx, exe, names, ns=ns)
    try:
        assert wait_for(
            lambda: all(p.get_subscription_count() >= 1 for p in h.pubs), timeout=20.0
        ), 'discovery'
        assert wait_for(
            lambda: all(node.count_publishers(s.topic_name) >= 1 for s in node._subs), timeout=20.0
        )
        assert wait_for(
            lambda: all(node.count_subscribers(p.topic_name) >= 1 for p in node._pubs),
            timeout=20.0,
        )
        yield node, h
    finally:
        retire(exe, h.node, node)


def capture_background(node, h):
    """Ask for a background over the service and send empty-scene sets until the node has it."""
    assert h.client.wait_for_service(timeout_sec=10.0)
    future = h.client.call_async(Trigger.Request())
    assert wait_for(future.done, timeout=10.0)
    assert future.result().success, future.result().message
    assert wait_for(
        lambda: (h.publish_set(), node.background_state == 'ready')[1], timeout=20.0, period=0.06
    )


@pytest.fixture(scope='module')
def graph(ros):
    """(node, harness) in the root namespace, the background captured: silhouettes come out."""
    with camera_sync_graph(ros) as (node, h):
        capture_background(node, h)
        yield node, h


@pytest.fixture
def fresh_graph(ros):
    """(node, harness) of this test alone, in a namespace of its own: no background yet."""
    with camera_sync_graph(ros, ns=next(_fresh_namespaces)) as (node, h):
        yield node, h


def test_no_silhouettes_before_a_background(fresh_graph):
    node, h = fresh_graph
    assert node.background_state == 'missing'
    assert wait_for(
        lambda: (h.publish_set(), node.counters()['sets_dropped'].get('no_background', 0) >= 2)[1],
        timeout=15.0,
        period=0.05,
    )
    assert wait_for(lambda: h.log_matching('capture_background', level=Log.WARN), timeout=5.0)
    time.sleep(0.2)
    assert all(not v for v in h.sils.values())


def test_a_capture_with_a_person_in_view_is_refused_and_the_old_background_kept(fresh_graph):
    """~/capture_background with someone standing in view differs from the background in use."""
    node, h = fresh_graph
    capture_background(node, h)
    future = h.client.call_async(Trigger.Request())
    assert wait_for(future.done, timeout=10.0) and future.result().success
    assert wait_for(
        lambda: (h.publish_set(person=True), h.log_matching('capture refused', level=Log.WARN))[1],
        timeout=20.0,
        period=0.06,
    )
    text = h.log_matching('capture refused', level=Log.WARN)[0].msg
    # the person stepping in moves, and standing there differs from the background in use
    assert 'differs from the background in use' in text or 'moves between frames' in text
    assert 'background_force' in text and node._stage.last_refusal in text
    assert node.background_state == 'ready'
    h.person_set_until_received()  # the old background still cuts the person out


def test_capture_background_then_silhouettes(fresh_graph):
    node, h = fresh_graph
    assert h.client.wait_for_service(timeout_sec=10.0)
    future = h.client.call_async(Trigger.Request())
    assert wait_for(future.done, timeout=10.0)
    res = future.result()
    assert res.success and '3' in res.message
    assert node.background_state == 'capturing'
    dropped_before = node.counters()['sets_dropped'].get('no_background', 0)
    second = h.client.call_async(Trigger.Request())
    assert wait_for(second.done, timeout=10.0)
    assert not second.result().success and 'already' in second.result().message
    assert wait_for(
        lambda: (h.publish_set(), node.background_state == 'ready')[1], timeout=20.0, period=0.06
    )
    assert wait_for(lambda: h.log_matching('background ready'), timeout=5.0)
    # the capture's sets are the empty scene: none of them, the last included, comes out as
    # silhouettes
    assert node.counters()['sets_dropped']['no_background'] - dropped_before == 3

    stamps, sils = h.person_set_until_received()
    for i, (name, msg) in enumerate(sils.items()):
        assert msg.encoding == 'mono8' and (msg.width, msg.height) == RES and msg.step == RES[0]
        assert msg.is_bigendian == 0
        assert msg.header.frame_id == f'{name}_optical_frame'
        # every camera's silhouette carries the first camera's stamp
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == stamps[0]
        arr = images.image_msg_to_array(msg)
        assert set(np.unique(arr)) <= {0, 255}
        truth = np.zeros((H, W), bool)
        truth[PERSON] = True
        truth = truth.reshape(RES[1], 4, RES[0], 4).mean(axis=(1, 3)) >= 0.5
        fg = arr > 0
        iou = (fg & truth).sum() / (fg | truth).sum()
        assert iou > 0.9, (name, iou)


def test_unsupported_encoding_warns_and_keeps_running(graph):
    node, h = graph
    bad = images.ImageFields(
        H, W, '32FC1', 0, W * 4, images.encode_image(np.zeros((H, W * 4), np.uint8), 'mono8').data
    )
    h.publish_set(person=True, override={0: bad})
    topic = node._subs[0].topic_name
    assert wait_for(lambda: h.log_matching(topic, "'32FC1'", level=Log.WARN), timeout=10.0)
    assert wait_for(lambda: node.counters()['unsupported_encoding'][h.names[0]] >= 1, timeout=5.0)
    h.person_set_until_received()


def test_wrong_size_warns_and_keeps_running(graph):
    node, h = graph
    small = images.encode_image(np.zeros((240, 320, 3), np.uint8), 'rgb8')
    h.publish_set(person=True, override={1: small})
    assert wait_for(
        lambda: h.log_matching(h.names[1], '640x480', '320x240', level=Log.WARN), timeout=10.0
    )
    h.person_set_until_received()


def test_diagnostics_report_the_ready_background_rates_and_times_per_set(graph):
    node, h = graph
    h.person_set_until_received()

    def ready_status():
        with h.lock:
            for arr in reversed(h.diags):
                for st in arr.status:
                    if st.name == 'camera_sync: synchronisation':
                        vals = {kv.key: kv.value for kv in st.values}
                        if (
                            vals.get('background', '').startswith('ready')
                            and int(vals['sets published']) > 0
                        ):
                            return vals
        return None

    assert wait_for(lambda: ready_status() is not None, timeout=10.0)
    vals = ready_status()
    for key in (
        'sets dropped',
        'time per set mean (ms)',
        f'input rate {h.names[0]} (Hz)',
        'set rate (Hz)',
    ):
        assert key in vals
    assert float(vals['time per set mean (ms)']) > 0


def test_silent_camera_is_reported_with_publisher_qos(ros, graph):
    from silpose_ros.ros.camera_sync_node import CameraSyncNode

    ctx, exe = ros
    _, h = graph
    node = CameraSyncNode(
        context=ctx,
        namespace='silent_test',
        parameter_overrides=[
            Parameter('cameras', value=['cam_front_left', 'cam_back_left']),
            Parameter('silent_timeout', value=0.3),
            # the QoS override parameters exist: asking reliable here makes the best-effort
            # publisher below unusable
            Parameter(
                'qos_overrides./silent_test/cam_front_left/image_raw.subscription.reliability',
                value='reliable',
            ),
        ],
    )
    assert node._subs[0].qos_profile.reliability == ReliabilityPolicy.RELIABLE
    # a publisher whose QoS does not match, and a topic nobody publishes
    pub = h.node.create_publisher(
        Image, '/silent_test/cam_front_left/image_raw', qos_profile_sensor_data
    )
    exe.add_node(node)
    try:
        assert wait_for(
            lambda: node.count_publishers('/silent_test/cam_front_left/image_raw') >= 1,
            timeout=20.0,
        )
        assert wait_for(
            lambda: h.log_matching(
                'no images',
                '/silent_test/cam_back_left/image_raw: no publishers',
                'camera_sync_test_harness offers reliability=BEST_EFFORT',
                'incompatible: the subscription asks RELIABLE',
            ),
            timeout=15.0,
        ), [m.msg for m in h.logs if 'silent_test' in m.name]
    finally:
        retire(exe, node)
        h.node.destroy_publisher(pub)


def test_bad_parameters_fail_at_start_naming_the_parameter(ros, tmp_path):
    from silpose_ros.ros.camera_sync_node import CameraSyncNode

    ctx, _ = ros
    with pytest.raises(ValueError, match=r"'slop' = 5.0 is out of range: allowed 0.0 \.\. 1.0"):
        CameraSyncNode(
            context=ctx, namespace='bad1', parameter_overrides=[Parameter('slop', value=5.0)]
        )
    with pytest.raises(
        ValueError, match="'workers' = 2.0 has the wrong type: expected an integer"
    ):
        CameraSyncNode(
            context=ctx, namespace='bad1', parameter_overrides=[Parameter('workers', value=2.0)]
        )
    with pytest.raises(
        ValueError, match='max_sigma'
    ):  # each value in range, together they conflict
        CameraSyncNode(
            context=ctx, namespace='bad1', parameter_overrides=[Parameter('min_sigma', value=50.0)]
        )
    with pytest.raises(ValueError, match="'cameras'.*cam_front_left"):
        CameraSyncNode(
            context=ctx,
            namespace='bad2',
            parameter_overrides=[Parameter('cameras', value=['nope'])],
        )
    for bad in ('big', '60x45', '7x5000'):  # 60x45 is 4:3 but below Table 1's 80x60
        with pytest.raises(ValueError, match="'resolution'"):
            CameraSyncNode(
                context=ctx,
                namespace='bad3',
                parameter_overrides=[Parameter('resolution', value=bad)],
            )
    with pytest.raises(ValueError, match="'background_dir'.*no background"):
        CameraSyncNode(
            context=ctx,
            namespace='bad4',
            parameter_overrides=[Parameter('background_dir', value='/nonexistent/backgrounds')],
        )
    (tmp_path / 'bg.npz').write_bytes(b'PK\x03\x04' + bytes(100))  # a truncated download
    with pytest.raises(ValueError, match="'background_dir'.*bg.npz: not a background .npz"):
        CameraSyncNode(
            context=ctx,
            namespace='bad5',
            parameter_overrides=[Parameter('background_dir', value=str(tmp_path / 'bg.npz'))],
        )


def test_background_dir_makes_it_ready_at_start(ros, tmp_path):
    from silpose_ros.core.background_files import save_frames
    from silpose_ros.ros.camera_sync_node import CameraSyncNode

    ctx, _ = ros
    rng = np.random.default_rng(0)
    for name in ('cam_front_left', 'cam_back_left'):
        save_frames(tmp_path / name, rng.integers(0, 255, (2, H, W, 3), dtype=np.uint8))
    node = CameraSyncNode(
        context=ctx,
        namespace='from_dir',
        parameter_overrides=[
            Parameter('cameras', value=['cam_back_left', 'cam_front_left']),
            Parameter('background_dir', value=str(tmp_path)),
        ],
    )
    try:
        assert node.background_state == 'ready'
        assert node.counters()['background'] == 'ready'
    finally:
        node.destroy_node()


def test_parameter_file_matches_the_declarations(ros):
    """Check that config/camera_sync.yaml holds every declared parameter, type and default."""
    from pathlib import Path

    from rclpy.parameter import parameter_dict_from_yaml_file
    from silpose_ros.ros.camera_sync_node import CameraSyncNode

    ctx, _ = ros
    path = Path(__file__).resolve().parents[2] / 'config' / 'camera_sync.yaml'
    msgs = parameter_dict_from_yaml_file(str(path))
    overrides = [Parameter.from_parameter_msg(m) for m in msgs.values()]
    node = CameraSyncNode(context=ctx, namespace='yaml_test', parameter_overrides=overrides)
    defaults = CameraSyncNode(context=ctx, namespace='defaults_test')
    try:
        declared = {
            n
            for n in defaults._parameters
            if not n.startswith(
                ('qos_overrides.', 'use_sim_time', 'start_type_description_service')
            )
        }
        assert declared == set(msgs), declared ^ set(msgs)
        for name in msgs:
            assert node.get_parameter(name).value == defaults.get_parameter(name).value, name
    finally:
        node.destroy_node()
        defaults.destroy_node()


def test_out_of_order_sets_are_dropped_and_parameters_change_at_run_time(graph):
    node, h = graph
    h.person_set_until_received()
    before = node.counters()['messages_dropped']['late']
    h.k -= 10  # stamps from the past
    h.publish_set(person=True)
    h.k += 10
    assert wait_for(lambda: node.counters()['messages_dropped']['late'] > before, timeout=10.0)
    assert wait_for(lambda: h.log_matching('out-of-order', level=Log.WARN), timeout=10.0)
    # clean-up and threshold parameters change at run time, out-of-range values are refused
    res = node.set_parameters([Parameter('shadow_min_ratio', value=2.0)])
    assert not res[0].successful
    res = node.set_parameters([Parameter('close_size', value=9)])
    assert res[0].successful
    h.person_set_until_received()
    # the parameter is in camera pixels; the model at the working resolution (the coarse one of
    # the coarse-to-fine path) gets it scaled
    assert all(ex.params.close_size == 9 for ex in node._stage.extractors)
    assert all((ex.coarse_model() if ex.refine else ex.model).params.close_size
               == ex.model_params(ex.params).close_size for ex in node._stage.extractors)
    res = node.set_parameters([Parameter('close_size', value=7)])
    assert res[0].successful


def test_a_warning_then_malformed_images_never_stop_the_worker(graph):
    """
    A driver's bad frames, as they come live.

    An unsupported encoding (a warning) and then images whose fields contradict each other (errors,
    raised in the worker). Every one is counted, and silhouettes keep coming.
    """
    node, h = graph
    h.person_set_until_received()
    unsupported = images.ImageFields(
        H, W, '32FC1', 0, W * 4, images.encode_image(np.zeros((H, W * 4), np.uint8), 'mono8').data
    )
    full = images.encode_image(np.zeros((H, W, 3), np.uint8), 'rgb8')
    short = images.ImageFields(H, W, 'rgb8', 0, W * 3, full.data[: W * 3 * (H - 1)])
    narrow_step = images.ImageFields(H, W, 'rgb8', 0, W, full.data)
    h.publish_set(person=True, override={0: unsupported})
    assert wait_for(lambda: h.log_matching("'32FC1'", level=Log.WARN), timeout=10.0)
    for k, bad in enumerate((short, narrow_step, short)):
        before = node.counters()['sets_dropped'].get('processing_error', 0)
        # best effort may lose the bad image: send until the worker has met it
        assert wait_for(
            lambda: (
                h.publish_set(person=True, override={1 + k % 3: bad}),
                node.counters()['sets_dropped'].get('processing_error', 0) > before,
            )[1],
            timeout=15.0,
            period=0.2,
        ), k
        h.person_set_until_received()
    assert node._worker.is_alive()
    assert h.log_matching('dropped a set', 'bytes', level=Log.ERROR)
    assert h.log_matching('dropped a set', 'step', level=Log.ERROR)

    def cause_entry():
        with h.lock:
            return [
                st
                for arr in h.diags
                for st in arr.status
                if st.name.endswith(': MalformedImage') and st.level == DiagnosticStatus.ERROR
            ]

    # one /diagnostics entry for this cause of failure, with its last example
    assert wait_for(lambda: cause_entry(), timeout=10.0)
    values = {kv.key: kv.value for kv in cause_entry()[-1].values}
    assert int(values['count']) >= 3 and (
        'bytes' in values['last example'] or 'step' in values['last example']
    )
