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
Degraded operation live, over DDS on loopback: camera_sync and the estimator in one graph.

Four synthetic 640x480 camera streams with a person in view. One camera's publisher stops: poses
keep coming, from three cameras, with "degraded" on /diagnostics of both nodes and on
``estimator/residual_context``; it resumes, and the estimates are from all four again.
"""

import pytest


rclpy = pytest.importorskip('rclpy')

# imported after importorskip, so the module skips without ROS: hence E402 (and I100 here)
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402, I100
from ros_helpers import wait_for  # noqa: E402
from stand_in_cameras import live_graph, overrides  # noqa: E402


DOMAIN_ID = '66'  # the conftest 'ros' fixture's graph
COMMON = {'resolution': '160x120', 'diagnostics_period': 0.3, 'silent_timeout': 1.0,
          'min_cameras': 3}
SYNC = {**COMMON, 'background_frames': 3, 'missing_timeout': 0.3}
ESTIMATOR = {**COMMON, 'nover': 2, 'nlimit': 1, 'mode': 'single', 'restarts': 2,
             'frame_policy': 'latest'}


@pytest.fixture(scope='module')
def graph(ros, model, rig):
    with live_graph(ros, model, rig, SYNC,
                    {'est': {'parameter_overrides': overrides(ESTIMATOR)}}) as (sync, est, cams):
        yield sync, est['est'], cams


def test_one_silent_camera_degrades_and_its_return_restores_all_cameras(graph):
    sync, est, cams = graph
    lost = cams.names[3]
    assert wait_for(lambda: any(c.message == 'from all 4 cameras'
                                for c in cams.contexts_since(0)), timeout=60.0), 'full estimates'
    # the camera's publisher stops: poses keep coming, from the other three
    start, joints = cams.count(cams.contexts), cams.count(cams.joints)
    cams.silent = {3}
    degraded = f'degraded: from 3 of 4 cameras, without {lost}'
    assert wait_for(lambda: sum(c.message == degraded and c.level == DiagnosticStatus.WARN
                                for c in cams.contexts_since(start)) >= 3, timeout=30.0), (
        [c.message for c in cams.contexts_since(start)][-5:])
    # joint_states and the residual context are two topics: their arrival order is not fixed
    assert wait_for(lambda: cams.count(cams.joints) >= joints + 3, timeout=10.0)
    assert wait_for(lambda: any(
        s.level == DiagnosticStatus.WARN and f'without {lost}' in s.message
        for s in cams.statuses('estimator: pose estimation')), timeout=10.0)
    assert wait_for(lambda: any(
        s.level == DiagnosticStatus.WARN and f'without {lost}' in s.message
        for s in cams.statuses('camera_sync: synchronisation')), timeout=10.0)
    assert sync.counters()['sets_degraded'] > 0
    # it comes back: all four again
    back = cams.count(cams.contexts)
    cams.silent = set()
    assert wait_for(lambda: sum(c.message == 'from all 4 cameras'
                                for c in cams.contexts_since(back)) >= 3, timeout=30.0)
    assert est.counters()['errors'] == {}
