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
The estimator's live body fit over DDS: ``~/fit_body``, ``robot_description``, the refusals.

A simulated person whose legs are longer and arms shorter than the default avatar's walks on;
the fit runs beside the estimation, which keeps publishing, and the node switches to the fitted
body, saves it and publishes its URDF. Without a person in view the fit is refused.
"""

import time

import numpy as np
import pytest


rclpy = pytest.importorskip('rclpy')

# imported after importorskip, so the module skips without ROS: hence E402 (and I100 here)
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402, I100
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile  # noqa: E402
from ros_helpers import retire, wait_for  # noqa: E402
from silpose_ros.core.avatar import AvatarModel  # noqa: E402
from silpose_ros.core.cameras import default_rig  # noqa: E402
from silpose_ros.core.poses import on_floor, sample_poses  # noqa: E402
from silpose_ros.core.raster import render_pose  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from estimator_harness import estimate, Harness, next_stamp, RES  # noqa: E402, I100


DOMAIN_ID = '84'


@pytest.fixture(scope='module')
def person(model, rig):
    """Return exact silhouettes at RES of 6 poses of a body unlike the default avatar."""
    truth = model.with_shape(thigh=1.1, shin=1.1, upper_arm=0.92)
    poses = on_floor(truth, sample_poses(truth, rig, 6, seed=3))
    return [render_pose(rig.at_resolution(RES), truth, q) for q in poses]


@pytest.fixture(scope='module')
def graph(ros, tmp_path_factory):
    from silpose_ros.ros.estimator_node import EstimatorNode

    ctx, exe = ros
    path = tmp_path_factory.mktemp('fit') / 'person.yaml'
    node = EstimatorNode(context=ctx, parameter_overrides=[
        Parameter('nover', value=2), Parameter('nlimit', value=1),
        Parameter('mode', value='single'), Parameter('restarts', value=2),
        Parameter('frame_policy', value='all'), Parameter('diagnostics_period', value=0.3),
        Parameter('body_fit_file', value=str(path)), Parameter('body_fit_sets', value=5),
        Parameter('body_fit_rounds', value=1), Parameter('body_fit_interval', value=0.0),
        Parameter('body_fit_timeout', value=60.0),
    ])
    exe.add_node(node)
    h = Harness(ctx, exe, default_rig().names, name='fit_body_test_harness')
    h.urdfs = []
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    h.node.create_subscription(String, 'robot_description', lambda m: h._add(h.urdfs, m.data),
                               latched)
    h.fit = h.node.create_client(Trigger, '/estimator/fit_body')
    assert h.fit.wait_for_service(timeout_sec=10.0)
    assert wait_for(lambda: all(p.get_subscription_count() >= 1 for p in h.pubs)), 'discovery'
    yield node, h, path
    retire(exe, h.node, node)


def _call(h):
    fut = h.fit.call_async(Trigger.Request())
    assert wait_for(fut.done, timeout=10.0), 'no answer from ~/fit_body'
    return fut.result()


def _urdfs(h):
    with h.lock:
        return list(h.urdfs)


def test_the_start_body_is_published_on_robot_description(graph, model):
    node, h, _ = graph
    assert wait_for(lambda: _urdfs(h), timeout=10.0), 'no robot_description'
    assert _urdfs(h)[0] == model.to_urdf()


def test_fit_body_fits_beside_the_estimation_and_switches_the_body(graph, person, model):
    node, h, path = graph
    assert wait_for(lambda: _urdfs(h), timeout=10.0)
    before = _urdfs(h)
    r = _call(h)
    # the answer comes at once: the collection is open, no set was sent yet
    assert r.success and 'body fit started' in r.message, r.message
    assert node._fit.state == 'collecting sets'
    again = _call(h)
    assert not again.success and 'running already' in again.message
    during = []
    # sets go on until the fit is in: its length depends on the machine (a fit scores every
    # candidate shape with a tracking frame per set), so the limit is time, not a count of sets
    end = time.monotonic() + 240.0
    k = 0
    while len(_urdfs(h)) <= len(before) and time.monotonic() < end:
        fitting = node._fit.state == 'fitting'
        estimate(h, person[k % len(person)])
        if fitting and node._fit.state == 'fitting':
            during.append(k)  # published while the fit ran, before and after
        k += 1
    assert len(_urdfs(h)) > len(before), 'no new robot_description'
    assert during, 'no pose was published while the fit ran'
    new = _urdfs(h)[-1]
    assert new != before[-1]
    assert path.exists() and path.with_suffix('.urdf').read_text() == new
    saved = AvatarModel.load(path)
    assert saved.shape != model.shape
    assert saved.joint_names == model.joint_names
    estimate(h, person[0])  # the next set is estimated with the fitted body
    assert node.estimator.model.shape == pytest.approx(saved.shape, abs=1e-4)  # 5 digits in files
    assert wait_for(lambda: h.log_matching('body fitted on', 'saved to'), timeout=5.0)
    assert wait_for(lambda: any(s.level == DiagnosticStatus.OK and 'in use, saved to' in s.message
                                for s in h.statuses('body fit')), timeout=5.0)


def test_a_fit_without_a_person_in_view_is_refused_and_the_body_kept(graph, person):
    node, h, path = graph
    assert all(r.successful for r in node.set_parameters(
        [Parameter('body_fit_timeout', value=1.0)]))
    body, urdfs = node.estimator.model, len(_urdfs(h))
    r = _call(h)
    assert r.success, r.message
    empty = [np.zeros_like(m) for m in person[0]]
    end = time.monotonic() + 20.0
    while node._fit.state != 'idle' and time.monotonic() < end:
        h.publish(empty, next_stamp())  # sets without a person: none is taken
        time.sleep(0.1)

    def refused():
        return h.log_matching('body fit refused', 'too few sets with a person')

    assert wait_for(refused, timeout=10.0), 'no refusal logged'
    assert wait_for(lambda: any(
        s.level == DiagnosticStatus.WARN and 'too few sets with a person' in s.message
        for s in h.statuses('body fit')), timeout=5.0)
    estimate(h, person[1])
    assert node.estimator.model is body and len(_urdfs(h)) == urdfs
