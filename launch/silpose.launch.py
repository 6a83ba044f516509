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
camera_sync + estimator + robot_state_publisher, configured by one parameter file.

    ros2 launch silpose_ros silpose.launch.py [params_file:=FILE]
        [cameras:=cam_a,cam_b,...] [use_sim_time:=true]

params_file: a file with camera_sync: and estimator: sections (default: the balanced preset).
cameras: overrides both nodes' cameras (comma or space separated, or a YAML list); empty = the
file's. robot_state_publisher gets the avatar's URDF (share/silpose_ros/urdf/silpose_avatar.urdf,
whose joints are the names on joint_states) and publishes TF for RViz, and robot_description:
the estimator's own robot_description is off here (publish_robot_description: false).
"""

import os
import sys

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
import yaml


PACKAGE = 'silpose_ros'


def parse_cameras(text):
    text = (text or '').strip()
    if not text:
        return []
    if text.startswith('['):
        return [str(c) for c in yaml.safe_load(text)]
    return [c for c in text.replace(',', ' ').split() if c]


def robot_description(share):
    path = os.path.join(share, 'urdf', 'silpose_avatar.urdf')
    if os.path.isfile(path):
        with open(path) as f:
            return f.read()
    # an install without the generated file: the same URDF straight from the avatar model
    from silpose_ros.core.avatar import AvatarModel

    return AvatarModel.load().to_urdf()


def _nodes(context):
    from silpose_ros.ros.security import discovery_warning

    exposed = discovery_warning()
    if exposed:
        print(f'[silpose_ros] warning: {exposed}', file=sys.stderr)
    share = get_package_share_directory(PACKAGE)
    params_file = LaunchConfiguration('params_file').perform(context)
    cameras = parse_cameras(LaunchConfiguration('cameras').perform(context))
    sim = LaunchConfiguration('use_sim_time').perform(context).strip().lower() in (
        'true',
        '1',
        'yes',
    )
    params = [params_file, {'use_sim_time': sim}] + ([{'cameras': cameras}] if cameras else [])
    return [
        Node(
            package=PACKAGE,
            executable='camera_sync',
            name='camera_sync',
            parameters=params,
            output='screen',
        ),
        Node(
            package=PACKAGE,
            executable='estimator',
            name='estimator',
            # robot_state_publisher publishes robot_description here; one publisher on the topic
            parameters=params + [{'publish_robot_description': False}],
            output='screen',
        ),
        Node(
            package='robot_state_publisher',
            executable='robot_state_publisher',
            name='robot_state_publisher',
            parameters=[{'robot_description': robot_description(share), 'use_sim_time': sim}],
            output='screen',
        ),
    ]


def generate_launch_description():
    share = get_package_share_directory(PACKAGE)
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                'params_file',
                default_value=os.path.join(share, 'config', 'preset_balanced.yaml'),
                description='parameter file with camera_sync: and estimator: sections',
            ),
            DeclareLaunchArgument(
                'cameras',
                default_value='',
                description="cameras for both nodes, comma separated (empty: the file's)",
            ),
            DeclareLaunchArgument(
                'use_sim_time',
                default_value='false',
                description='use /clock (e.g. ros2 bag play --clock)',
            ),
            OpaqueFunction(function=_nodes),
        ]
    )
