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

"""The warning at start when the nodes and their services are reachable from other hosts."""

import subprocess

import pytest
from ros_helpers import cli
from silpose_ros.ros.security import discovery_warning


@pytest.mark.parametrize(
    'env',
    [
        {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'},
        {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'off'},
        {'ROS_LOCALHOST_ONLY': '1'},
        {'ROS_SECURITY_ENABLE': 'true', 'ROS_SECURITY_STRATEGY': 'Enforce'},
    ],
)
def test_no_warning_when_discovery_is_limited_or_secured(env):
    assert discovery_warning(env) == ''


@pytest.mark.parametrize(
    'env, words',
    [
        ({}, ['unset', 'ROS_DOMAIN_ID 0', '~/capture_background', 'LOCALHOST']),
        ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'ROS_DOMAIN_ID': '7'}, ['SUBNET', 'ID 7']),
        ({'ROS_SECURITY_ENABLE': 'true'}, ['unset']),  # security on but not enforced
    ],
)
def test_warning_names_the_exposure_and_the_fix(env, words):
    text = discovery_warning(env)
    assert all(w in text for w in words), text


@pytest.mark.parametrize('limited', [False, True])
def test_silpose_run_warns_before_any_node_starts(tmp_path, limited):
    """A bad parameter file stops `silpose run` before its nodes: the warning comes first."""
    bad = tmp_path / 'bad.yaml'
    bad.write_text('estimator:\n  ros__parameters:\n    nover: 0\n')
    env = {'ROS_DOMAIN_ID': '90', 'PYTHONUNBUFFERED': '1'}
    if limited:
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    proc = subprocess.run(
        cli('run', '--params', str(bad)), env=env, capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 2 and 'nover' in proc.stderr, proc.stderr
    assert ('discovery spans the local network' in proc.stderr) != limited, proc.stderr
