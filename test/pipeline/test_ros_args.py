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
``--ros-args -p`` read as rcl reads it, and checked before silpose run starts a node.

A bad ``-p`` blamed the preset: the nodes see one merged set of overrides and named the file they
were given. The typing below was measured with rclpy's own parser (Jazzy), as the node gets it.
"""

import math

import pytest
from silpose_ros.pipeline import ros_args
from silpose_ros.pipeline.params import ParameterError
from silpose_ros.pipeline.presets import find_param_file
from silpose_ros.ros.launcher import check_params


@pytest.mark.parametrize('text, value', [
    ('20', 20), ('20.0', 20.0), ('1e-3', 0.001), ('.5', 0.5), ('0x10', 16), ('010', 8),
    ('08', 8.0), ('yes', True), ('Off', False), ('Y', True), ('oN', 'oN'), ('abc', 'abc'),
    ("'3'", '3'), ('"true"', 'true'), ('1_000', '1_000'), ('~', '~'), ('[a, b]', ['a', 'b']),
    ('[1, 2]', [1, 2]), ('-.inf', -math.inf), ('160x120', '160x120'),
])
def test_values_are_typed_as_rcl_types_them(text, value):
    got = ros_args.parse(['--ros-args', '-p', f'estimator:nover:={text}'])[1][0].value
    assert got == value and type(got) is type(value), (text, got)


def test_only_ros_arguments_are_read_and_values_are_skipped():
    files, over = ros_args.parse(['--ros-args', '-r', '-p:=x', '--log-level', 'debug',
                                  '-p', 'estimator:nover:=3', '--params-file', 'a.yaml', '--',
                                  '-p', 'not_ros:=1', '--ros-args', '--param', 'nlimit:=2'])
    assert files == ['a.yaml']
    assert [(o.node, o.name, o.value) for o in over] == [('estimator', 'nover', 3),
                                                         ('', 'nlimit', 2)]


@pytest.mark.parametrize('arg, want', [
    ('nover=3', 'expected -p NAME:=VALUE, or -p NODE:NAME:=VALUE'),
    ('nover:=', 'expected -p NAME:=VALUE'),
    ('cameras:=[a, 1]', 'the values of a list must be of one type'),
    ('/estimator:nover:=3', "NODE must be one node's name (camera_sync, estimator)"),
])
def test_a_malformed_p_is_named_as_typed(arg, want):
    with pytest.raises(ParameterError) as info:
        ros_args.parse(['--ros-args', '-p', arg])
    assert str(info.value).startswith(f'--ros-args -p {arg}: ') and want in str(info.value)


BALANCED = find_param_file('balanced')


def _check(*args, **kw):
    return check_params(BALANCED, ros_args=['--ros-args', *args], **kw)


@pytest.mark.parametrize('arg, want', [
    ('nover:=abc', "parameter 'nover' = 'abc' has the wrong type: expected an integer"),
    ('estimator:nover:=20.5', "parameter 'nover' = 20.5 has the wrong type: expected an integer"),
    ('estimator:nover:=-5', "parameter 'nover' = -5 is out of range: allowed 1 .. 1000"),
    ('resolution:=100x100', 'resolution must be 4:3, width 80..640'),
])
def test_a_bad_p_value_names_the_argument_not_the_preset(arg, want):
    problem = _check('-p', arg)
    assert problem.startswith(f'--ros-args -p {arg}: ') and want in problem, problem
    assert str(BALANCED) not in problem and 'preset' not in problem, problem


def test_the_last_p_wins_and_a_good_one_passes():
    assert _check('-p', 'estimator:nover:=20', '-p', 'use_sim_time:=true') == ''
    assert _check('-p', 'nover:=0', '-p', 'nover:=3') == ''
    assert _check('-p', 'nover:=3', '-p', 'nover:=0').startswith('--ros-args -p nover:=0: ')
    assert _check('-p', 'robot_state_publisher:publish_frequency:=5.0') == ''  # not our node


@pytest.mark.parametrize('arg, want', [
    ('nvoer:=20', 'camera_sync and estimator have no parameter nvoer (did you mean nover?)'),
    ('estimator:nvoer:=2', 'estimator has no parameter nvoer (did you mean nover?)'),
    ('camera_sync:nover:=3', "camera_sync has no parameter nover (it is estimator's)"),
    ('estimater:nover:=3', "no node 'estimater' (did you mean estimator?)"),
])
def test_an_unknown_p_is_refused_unless_allowed(arg, want):
    assert _check('-p', arg) == (f'--ros-args -p {arg}: {want}; correct the name, or pass '
                                 '--allow-unknown-params to ignore it')
    assert _check('-p', arg, allow_unknown=True) == ''  # the nodes then warn and run


def test_a_params_file_in_ros_args_is_checked_and_named(tmp_path):
    mine = tmp_path / 'mine.yaml'
    mine.write_text('estimator:\n  ros__parameters:\n    nlimit: 0.5\n')
    problem = _check('--params-file', str(mine))
    assert problem.startswith(f"{mine}: estimator: parameter 'nlimit' = 0.5 has the wrong type")
    assert _check('--params-file', str(mine), '-p', 'nlimit:=2') == ''  # -p wins over files
    assert _check('--params-file', 'balanced') == (  # rcl opens the path: no preset by name
        '--ros-args --params-file balanced: no such file')
    cameras = check_params(BALANCED, cameras=['a', 'a'], ros_args=[])
    assert cameras.startswith("--cameras: parameter 'cameras': must be distinct"), cameras
