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
The edge cue live, over DDS on loopback: camera_sync, and two estimators on its silhouettes.

``est`` starts at ``edge_weight`` 0: no edge subscriptions, and camera_sync computes no maps.
Set to 2 at run time, it subscribes to ``edges/<camera>``, camera_sync publishes the maps with
the silhouettes' headers, and the sets are refined with them. ``lonely`` (edge_weight 2, in a
namespace of its own, where nobody publishes edge maps) estimates from Eq. 1 alone and says so on
/diagnostics, its joint_states going on.
"""

import threading

import pytest


rclpy = pytest.importorskip('rclpy')

# imported after importorskip, so the module skips without ROS: hence E402 (and I100 here)
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402, I100
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from ros_helpers import wait_for  # noqa: E402
from sensor_msgs.msg import Image, JointState  # noqa: E402
from stand_in_cameras import live_graph, overrides  # noqa: E402


DOMAIN_ID = '72'  # the conftest 'ros' fixture's graph
COMMON = {'resolution': '160x120', 'diagnostics_period': 0.3, 'silent_timeout': 1.0}
SYNC = {**COMMON, 'background_frames': 3}
ESTIMATOR = {**COMMON, 'nover': 2, 'nlimit': 1, 'mode': 'single', 'restarts': 2,
             'frame_policy': 'latest'}


@pytest.fixture(scope='module')
def graph(ros, model, rig):
    estimators = {
        'est': {'parameter_overrides': overrides(ESTIMATOR)},
        'lonely': {'namespace': 'lonely', 'cli_args': ['--ros-args', '-r', '__node:=lonely'],
                   'parameter_overrides': overrides({
                       **ESTIMATOR, 'edge_weight': 2.0,
                       'silhouette_topic': '/silhouettes/{camera}'})},
    }
    with live_graph(ros, model, rig, SYNC, estimators) as (sync, nodes, cams):
        yield sync, nodes, cams


class Headers:
    """The headers of one camera's silhouettes and edge maps, and the lonely estimator's poses."""

    def __init__(self, cams, camera):
        self.lock = threading.Lock()
        self.sil, self.edge, self.lonely_joints = {}, {}, []
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        for topic, store in ((f'silhouettes/{camera}', self.sil), (f'edges/{camera}', self.edge)):
            cams.node.create_subscription(Image, topic, self._keep(store), reliable)
        cams.node.create_subscription(JointState, 'lonely/joint_states',
                                      self._keep(self.lonely_joints), reliable)

    def _keep(self, store):
        def add(msg):
            with self.lock:
                if isinstance(store, dict):
                    s = msg.header.stamp
                    store[(s.sec, s.nanosec)] = (msg.header.frame_id, msg.width, msg.height,
                                                 msg.encoding)
                else:
                    store.append(msg)
        return add


def test_edge_maps_flow_only_while_wanted_and_the_lonely_estimator_warns(graph):
    sync, nodes, cams = graph
    est, lonely = nodes['est'], nodes['lonely']
    assert wait_for(lambda: len(cams.joints) >= 3, timeout=60.0), 'poses at edge_weight 0'
    # edge_weight 0: no subscriptions, so camera_sync computes no maps and nothing says 'edges'
    assert est._edges.subs == [] and est.counters().get('sets_refined_with_edges') is None
    assert all(p.get_subscription_count() == 0 for p in sync._edges.pubs)
    assert sync.counters()['sets_with_edge_maps'] == 0
    assert not cams.statuses('estimator: edges')

    # the estimator that gets no maps: Eq. 1 alone, a WARN naming its topics, poses go on
    headers = Headers(cams, cams.names[0])
    assert wait_for(lambda: any(
        s.level == DiagnosticStatus.WARN and s.message.startswith('edge_weight 2 but no ')
        and '/lonely/edges/' in s.message for s in cams.statuses('lonely: edges')),
        timeout=30.0), [s.message for s in cams.statuses('lonely: edges')][-3:]
    seen = len(headers.lonely_joints)
    assert wait_for(lambda: len(headers.lonely_joints) >= seen + 2, timeout=30.0)
    assert lonely.counters()['sets_without_edges'] > 0
    assert lonely.counters()['sets_refined_with_edges'] == 0

    # edge_weight set at run time: subscribed, the maps come, the sets are refined with them
    assert est.set_parameters([Parameter('edge_weight', value=2.0)])[0].successful
    assert len(est._edges.subs) == len(cams.names)
    assert wait_for(lambda: est.counters().get('sets_refined_with_edges', 0) >= 3,
                    timeout=60.0), est.counters()
    assert sync.counters()['sets_with_edge_maps'] > 0
    assert wait_for(lambda: any(
        s.level == DiagnosticStatus.OK and s.message.startswith('refining with edge maps')
        for s in cams.statuses('estimator: edges')), timeout=30.0), (
        [s.message for s in cams.statuses('estimator: edges')][-3:])
    # each map carries exactly its silhouette's header
    assert wait_for(lambda: len(set(headers.sil) & set(headers.edge)) >= 3, timeout=30.0)
    with headers.lock:
        for stamp in set(headers.sil) & set(headers.edge):
            frame, w, h, enc = headers.edge[stamp]
            assert frame == headers.sil[stamp][0] == f'{cams.names[0]}_optical_frame'
            assert (w, h, enc) == (160, 120, 'mono8')
    assert est.counters()['errors'] == {} and lonely.counters()['errors'] == {}

    # and back to 0: unsubscribed, camera_sync stops computing them
    assert est.set_parameters([Parameter('edge_weight', value=0.0)])[0].successful
    assert est._edges.subs == []
