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
What the tests share.

Folders follow the package's layers (core, pipeline, sim, bag, ros, offline, tools).

- ``pytest test/core test/pipeline`` runs the ROS-free tests alone; they must not import rclpy, and
  a run of those folders alone fails if anything did (``pytest_sessionfinish`` below, and each test
  that imported it is named).
- Fixtures: ``model`` / ``rig`` (the avatar and the default 640x480 rig), ``scene`` and
  ``make_scene`` (poses with their rendered silhouettes), ``cheap_anneal`` / ``cheap_estimator``
  (the schedule that is cheap enough for a test), ``wait_for`` and ``ros`` (a private graph: rclpy
  context + spinning executor in the module's own ``DOMAIN_ID``).
- Helpers that code outside fixtures needs (test harness classes, subprocess command lines) live in
  ``ros_helpers``: this folder is on sys.path (pytest puts a conftest's folder there), so tests
  import it by name.
"""

from pathlib import Path
import sys
from typing import NamedTuple

import numpy as np
import pytest
import ros_helpers


TEST_DIR = Path(__file__).resolve().parent
ROS_FREE = ('core', 'pipeline')  # folders whose tests run without ROS: rclpy must stay unimported


# ------------------------------------------------------------------------------------------------
# scene
class Scene(NamedTuple):
    """Poses and their exact silhouettes; unpacks as ``model, rig, poses, sils``."""

    model: object
    rig: object
    poses: np.ndarray
    sils: list  # per pose, one boolean mask per camera at the scene's resolution


@pytest.fixture(scope='module')
def model():
    """Return the shipped avatar, loaded once per module."""
    from silpose_ros.core.avatar import AvatarModel

    return AvatarModel.load()


@pytest.fixture(scope='module')
def rig():
    """Return the default four-camera rig at 640x480."""
    from silpose_ros.core.cameras import default_rig

    return default_rig()


@pytest.fixture(scope='module')
def make_scene(model, rig):
    """
    Return a function of ``poses`` and ``resolution=(160, 120)`` that builds a Scene.

    A Scene of these poses, rendered with the exact raster on ``rig`` scaled to ``resolution``.
    """
    from silpose_ros.core.raster import render_pose

    def make(poses, resolution=(160, 120)) -> Scene:
        low = rig.at_resolution(resolution)
        return Scene(model, rig, poses, [render_pose(low, model, q) for q in poses])

    return make


@pytest.fixture(scope='module')
def scene(make_scene, model, rig):
    """
    Three seeded plausible poses (``sample_poses`` seed 11) at 160x120.

    A module that needs other poses overrides ``scene`` with ``make_scene``.
    """
    from silpose_ros.core.poses import sample_poses

    return make_scene(sample_poses(model, rig, 3, seed=11))


# ------------------------------------------------------------------------------------------------
# cheap configs
@pytest.fixture
def cheap_anneal():
    """
    Return the fast preset's schedule (nover 2, nlimit 1), seeded.

    a pose in a fraction of a second.
    """
    from silpose_ros.core.anneal import AnnealConfig

    return AnnealConfig(nover=2, nlimit=1, seed=3)


@pytest.fixture
def cheap_estimator(cheap_anneal):
    """
    Return an EstimatorConfig with the cheap schedule.

    ``dataclasses.replace`` it for other fields.
    """
    from silpose_ros.core.estimator import EstimatorConfig

    return EstimatorConfig(anneal=cheap_anneal)


# ------------------------------------------------------------------------------------------------
# graph
@pytest.fixture(scope='session', name='wait_for')
def wait_for_fixture():
    """
    ``ros_helpers.wait_for``.

    Poll a condition (optionally spinning an executor, watching subprocesses).
    """
    return ros_helpers.wait_for


@pytest.fixture(scope='module')
def ros(request):
    """
    (context, executor) of a private graph for the module.

    Discovery on loopback, in the module's own ``DOMAIN_ID`` (moved by SILPOSE_TEST_DOMAIN_OFFSET),
    with a MultiThreadedExecutor spinning on a thread.
    """
    domain_id = getattr(request.module, 'DOMAIN_ID', None)
    if domain_id is None:
        pytest.fail(f"{request.module.__name__} uses the 'ros' fixture but sets no DOMAIN_ID")
    pytest.importorskip('rclpy')
    with (
        ros_helpers.environment(ros_helpers.graph_env(domain_id)),
        ros_helpers.spinning_context() as (ctx, exe),
    ):
        yield ctx, exe


# ------------------------------------------------------------------------------------------------
# ROS-free check
def _ros_free(path) -> bool:
    try:
        rel = Path(path).resolve().relative_to(TEST_DIR)
    except ValueError:
        return False
    return len(rel.parts) > 1 and rel.parts[0] in ROS_FREE


@pytest.fixture(autouse=True)
def _ros_free_tests_do_not_import_rclpy(request):
    """
    Fail a ROS-free test that imports rclpy (itself or through the package).

    Wherever it runs, as long as rclpy was not loaded before it (in a full run the graph tests'
    modules load it at collection).
    """
    if not _ros_free(request.node.path):
        yield
        return
    before = 'rclpy' in sys.modules
    yield
    if not before and 'rclpy' in sys.modules:
        pytest.fail(
            f'{request.node.nodeid} imported rclpy: {"/".join(ROS_FREE)} tests must run without '
            'ROS'
        )


def pytest_sessionfinish(session, exitstatus):
    """
    When only ROS-free tests ran, rclpy must not have been imported at all.

    (collection included).
    """
    items = getattr(session, 'items', None) or []
    if items and all(_ros_free(item.path) for item in items) and 'rclpy' in sys.modules:
        reporter = session.config.pluginmanager.get_plugin('terminalreporter')
        if reporter is not None:
            reporter.write_line(
                f'ERROR: rclpy was imported in a run of ROS-free tests ({", ".join(ROS_FREE)})',
                red=True,
            )
        session.exitstatus = pytest.ExitCode.TESTS_FAILED
