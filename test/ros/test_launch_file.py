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

"""The launch file's structure, without ros2 launch (stand-ins for launch and launch_ros)."""

import ast
from pathlib import Path
import sys
import types

import pytest


rclpy = pytest.importorskip('rclpy')

# imported after importorskip, so the module skips without ROS: hence E402 (and I100 here)
from silpose_ros.core.avatar import AvatarModel  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


# ------------------------------------------------------------------------------------------------
# launch file
class _Recorder:

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def test_launch_file_structure(monkeypatch):
    path = ROOT / 'launch' / 'silpose.launch.py'
    compile(path.read_text(), str(path), 'exec')
    tree = ast.parse(path.read_text())
    assert any(
        isinstance(n, ast.FunctionDef) and n.name == 'generate_launch_description'
        for n in tree.body
    )
    # Stand-ins for what a pip install lacks (launch, launch_ros, the ament index); the real
    # `launch` if installed.
    fakes = {}
    try:
        from launch import LaunchContext, LaunchDescription  # noqa: F401
    except ImportError:
        launch = types.ModuleType('launch')
        launch.LaunchDescription = type(
            'LaunchDescription',
            (),
            {'__init__': lambda self, entities: setattr(self, 'entities', list(entities))},
        )
        launch.actions = types.ModuleType('launch.actions')
        launch.actions.DeclareLaunchArgument = type(
            'DeclareLaunchArgument',
            (),
            {
                '__init__': lambda self, name, default_value='', description='': (
                    self.__dict__.update(
                        name=name, default_value=default_value, description=description
                    )
                )
            },
        )
        launch.actions.OpaqueFunction = type(
            'OpaqueFunction',
            (),
            {'__init__': lambda self, function: setattr(self, 'function', function)},
        )
        launch.substitutions = types.ModuleType('launch.substitutions')
        launch.substitutions.LaunchConfiguration = type(
            'LaunchConfiguration',
            (),
            {
                '__init__': lambda self, name: setattr(self, 'name', name),
                'perform': lambda self, context: context.launch_configurations[self.name],
            },
        )
        LaunchContext = type(
            'LaunchContext',
            (),
            {'__init__': lambda self: setattr(self, 'launch_configurations', {})},
        )
        fakes.update(
            {
                'launch': launch,
                'launch.actions': launch.actions,
                'launch.substitutions': launch.substitutions,
            }
        )
    fake_ros = types.ModuleType('launch_ros')
    fake_ros.actions = types.ModuleType('launch_ros.actions')
    fake_ros.actions.Node = type('Node', (_Recorder,), {})
    fake_index = types.ModuleType('ament_index_python')
    fake_index.packages = types.ModuleType('ament_index_python.packages')
    fake_index.packages.get_package_share_directory = lambda pkg: str(ROOT)
    fakes.update(
        {
            'launch_ros': fake_ros,
            'launch_ros.actions': fake_ros.actions,
            'ament_index_python': fake_index,
            'ament_index_python.packages': fake_index.packages,
        }
    )
    for name, mod in fakes.items():
        monkeypatch.setitem(sys.modules, name, mod)
    ns = {'__file__': str(path), '__name__': 'silpose_launch'}
    exec(compile(path.read_text(), str(path), 'exec'), ns)
    ld = ns['generate_launch_description']()
    args = {e.name: e for e in ld.entities if hasattr(e, 'name') and hasattr(e, 'default_value')}
    assert {'params_file', 'cameras'} <= set(args)
    ctx = LaunchContext()
    ctx.launch_configurations.update(
        {
            'params_file': str(ROOT / 'config' / 'preset_fast.yaml'),
            'cameras': 'cam_front_left, cam_back_right',
            'use_sim_time': 'false',
        }
    )
    nodes = ns['_nodes'](ctx)
    by_exe = {n.kwargs['executable']: n.kwargs for n in nodes}
    assert set(by_exe) == {'camera_sync', 'estimator', 'robot_state_publisher'}
    for exe in ('camera_sync', 'estimator'):
        params = by_exe[exe]['parameters']
        assert str(ROOT / 'config' / 'preset_fast.yaml') in params
        assert {'cameras': ['cam_front_left', 'cam_back_right']} in params
    # one publisher on robot_description: robot_state_publisher's
    assert {'publish_robot_description': False} in by_exe['estimator']['parameters']
    urdf = by_exe['robot_state_publisher']['parameters'][0]['robot_description']
    model = AvatarModel.load()
    assert all(f'<joint name="{j}"' in urdf for j in model.joint_names)
    assert ns['parse_cameras']('[a, b]') == ['a', 'b'] and ns['parse_cameras']('') == []
