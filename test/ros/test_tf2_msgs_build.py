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
tf2_msgs built from the rosidl generators of the pip install, and TF over DDS with it.

The build goes to a temporary folder; ``test_tf_publish.py`` then runs in a fresh interpreter
with that folder on the Python path, so its live tests read /tf_static back over DDS (and check
the advertised type hash against Jazzy's). Skips where no C/C++ compiler or generator is installed.
"""

import os
from pathlib import Path
import subprocess
import sys

import pytest


pytest.importorskip('rclpy')
pytest.importorskip('rosidl_generator_py')

from silpose_ros.tools import build_tf2_msgs  # noqa: E402

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope='module')
def built(tmp_path_factory):
    dest = tmp_path_factory.mktemp('tf2_msgs')
    try:
        build_tf2_msgs.build(dest)
    except build_tf2_msgs.BuildError as err:
        pytest.skip(f'cannot build tf2_msgs here: {err}')
    return dest


def _env(dest: Path) -> dict:
    env = dict(os.environ, SILPOSE_EXPECT_TF2_MSGS='1')
    env['PYTHONPATH'] = os.pathsep.join(p for p in (str(dest), env.get('PYTHONPATH')) if p)
    return env


def test_the_built_message_serialises_like_ros(built):
    """The built type's CDR bytes equal those of rosbags' Jazzy definition of TFMessage."""
    code = (
        'from rclpy.serialization import serialize_message\n'
        'from geometry_msgs.msg import TransformStamped\n'
        'from tf2_msgs.msg import TFMessage\n'
        't = TransformStamped(child_frame_id="cam_optical_frame")\n'
        't.header.frame_id, t.header.stamp.sec = "world", 7\n'
        't.transform.translation.x, t.transform.rotation.w = 1.5, 1.0\n'
        'print(serialize_message(TFMessage(transforms=[t, t])).hex())\n'
    )
    done = subprocess.run([sys.executable, '-c', code], env=_env(built), capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    from silpose_ros.bag import jazzy_typestore

    store = jazzy_typestore()
    T = store.types
    stamp = T['builtin_interfaces/msg/Time'](sec=7, nanosec=0)
    ts = T['geometry_msgs/msg/TransformStamped'](
        header=T['std_msgs/msg/Header'](stamp=stamp, frame_id='world'),
        child_frame_id='cam_optical_frame',
        transform=T['geometry_msgs/msg/Transform'](
            translation=T['geometry_msgs/msg/Vector3'](x=1.5, y=0.0, z=0.0),
            rotation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)))
    msg = T['tf2_msgs/msg/TFMessage'](transforms=[ts, ts])
    assert bytes.fromhex(done.stdout.strip()) == bytes(
        store.serialize_cdr(msg, 'tf2_msgs/msg/TFMessage'))


def test_tf_over_dds_with_the_built_message(built):
    done = subprocess.run(
        [sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider',
         'test/ros/test_tf_publish.py'],
        cwd=REPO, env=_env(built), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-2000:]
    assert 'passed' in done.stdout and 'skipped' not in done.stdout
