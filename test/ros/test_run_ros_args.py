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
What rcl makes of the ``--ros-args`` that silpose run scopes: only which node gets a ``-p``.

:func:`silpose_ros.pipeline.ros_args.scoped` gives ``-p nover:=3`` to the estimator alone, so
camera_sync does not warn of it; the nodes built here read their overrides from rcl as the
nodes of silpose run do, with the scoped line and with the line as typed.
"""

import pytest


rclpy = pytest.importorskip('rclpy')

from rclpy.node import Node  # noqa: E402
from ros_helpers import domain, environment  # noqa: E402
from silpose_ros.pipeline import ros_args  # noqa: E402
from silpose_ros.pipeline.params import for_node  # noqa: E402
from silpose_ros.pipeline.presets import find_param_file  # noqa: E402


DOMAIN_ID = '74'
P = str(find_param_file('balanced'))
MINE = 'estimator:\n  ros__parameters:\n    nover: 5\n    nlimit: 4\n'
ALL = ('/**:\n  ros__parameters:\n    nover: 7\n'
       '/estimator:\n  ros__parameters:\n    nlimit: 4\n')


@pytest.mark.parametrize('args', [
    ['-p', 'nover:=3'],
    ['-p', 'nover:=3', '--params-file', 'mine'],
    ['--params-file', 'mine', '-p', 'nover:=3'],
    ['-p', 'nover:=3', '--params-file', 'all'],
    ['--params-file', 'all', '-p', 'nover:=3'],
    ['--params-file', 'all', '-p', 'nlimit:=2'],
    ['-p', 'nlimit:=2', '--params-file', 'all'],
    ['-p', 'nover:=4', '-p', 'estimator:nover:=3', '-p', 'nlimit:=2', '-p', 'nlimit:=3'],
    ['-p', 'estimator:nover:=3', '-p', 'nover:=4', '--params-file', 'mine', '-p', 'seed:=2'],
    ['-p', 'resolution:=320x240', '-p', 'image_qos:=reliable', '-p', 'use_sim_time:=true'],
])
def test_scoping_changes_which_node_gets_a_p_not_the_value(args, tmp_path):
    # rcl's own merge of the files and -p, as silpose run hands them over (the preset first)
    everyone = 'all' in args  # a file's /** sets nover: that -p stays for every node, as typed
    (tmp_path / 'mine').write_text(MINE)
    (tmp_path / 'all').write_text(ALL)
    args = [str(tmp_path / a) if a in ('mine', 'all') else a for a in args]

    def got(line):
        ctx = rclpy.context.Context()
        with environment({'ROS_DOMAIN_ID': domain(DOMAIN_ID), 'ROS_AUTOMATIC_DISCOVERY_RANGE':
                          'LOCALHOST'}):
            rclpy.init(context=ctx, args=['x', '--ros-args', '--params-file', P, *line[1:]])
        try:
            nodes = {n: Node(n, context=ctx) for n in ros_args.NODES}
            out = {n: {k: p.value for k, p in node._parameter_overrides.items()}
                   for n, node in nodes.items()}
            for node in nodes.values():
                node.destroy_node()
            return out
        finally:
            rclpy.shutdown(context=ctx)

    before, after = got(['--ros-args', *args]), got(ros_args.scoped(['--ros-args', *args], P))
    schema = {k for n in ros_args.NODES for k in for_node(n)}
    for node in ros_args.NODES:  # the same value of each of its parameters and of rclpy's
        mine = set(for_node(node)) | (set(before[node]) | set(after[node])) - schema
        assert ({k: v for k, v in after[node].items() if k in mine}
                == {k: v for k, v in before[node].items() if k in mine}), node
    assert ('nover' in after['camera_sync']) == everyone, after['camera_sync']
