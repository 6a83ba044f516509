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

"""The estimator node's parameters: start-up refusals, the generated files, the presets."""

from pathlib import Path

import pytest
import yaml


rclpy = pytest.importorskip('rclpy')

# imported after importorskip, so the module skips without ROS: hence E402 (and I100 here)
from rclpy.parameter import Parameter  # noqa: E402, I100
from ros_helpers import domain, environment  # noqa: E402


DOMAIN_ID = '80'  # the conftest 'ros' fixture's graph
CONFIG_DOMAIN_ID = '81'  # parameter-file nodes live apart from the start-up refusals
ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(
    'override, words',
    [
        (Parameter('nover', value=0), ["'nover'", '1 .. 1000']),
        (Parameter('cooling', value=1.2), ["'cooling'", '0.01 .. 0.999']),
        (Parameter('nlimit', value=2.5), ["'nlimit'", 'integer']),
        (Parameter('mode', value='fast'), ["'mode'", 'single, tracking']),
        (Parameter('frame_policy', value='some'), ["'frame_policy'", 'latest, all']),
        (Parameter('resolution', value='big'), ["'resolution'", '160x120']),
        # the documented range (Table 1's 80x60 .. 640x480), not just any image size
        (Parameter('resolution', value='1000x750'), ["'resolution'", '4:3, width 80..640']),
        (Parameter('resolution', value='100x100'), ["'resolution'", '4:3, width 80..640']),
        (Parameter('cameras', value=['nope']), ["'cameras'", 'cam_front_left']),
        (Parameter('body_height', value=4.0), ["'body_height'", '0.8 .. 2.4']),
    ],
)
def test_bad_start_up_values_fail_clearly(ros, override, words):
    from silpose_ros.ros.estimator_node import EstimatorNode

    ctx, _ = ros
    with pytest.raises(ValueError) as info:
        EstimatorNode(context=ctx, namespace='/bad', parameter_overrides=[override])
    for w in words:
        assert w in str(info.value), (w, str(info.value))


CONFIGS = ['estimator.yaml', 'preset_fast.yaml', 'preset_balanced.yaml', 'preset_accurate.yaml',
           'preset_live.yaml']


def test_body_height_zero_takes_the_avatar_files_height(ros, tmp_path):
    from silpose_ros.core.avatar import AvatarModel
    from silpose_ros.ros.estimator_node import EstimatorNode

    ctx, _ = ros
    path = AvatarModel.load().with_shape(shin=1.1, height=1.83).save(tmp_path / 'person.yaml')
    for extra, height in (([], 1.83), ([Parameter('body_height', value=1.6)], 1.6)):
        node = EstimatorNode(context=ctx, namespace='/fitted', parameter_overrides=[
            Parameter('avatar_file', value=str(path)), *extra])
        try:
            assert node._model.height == pytest.approx(height)
            assert node._model.shape['shin'] == pytest.approx(1.1)
        finally:
            node.destroy_node()


@pytest.mark.parametrize('name', CONFIGS)
def test_parameter_files_load_into_the_nodes(name):
    from silpose_ros.ros.camera_sync_node import CameraSyncNode
    from silpose_ros.ros.estimator_node import EstimatorNode

    path = ROOT / 'config' / name
    doc = yaml.safe_load(path.read_text())
    ctx = rclpy.context.Context()
    with environment({'ROS_DOMAIN_ID': domain(CONFIG_DOMAIN_ID)}):
        rclpy.init(context=ctx, args=['test', '--ros-args', '--params-file', str(path)])
    nodes = []
    try:
        sections = {'estimator': EstimatorNode}
        if 'camera_sync' in doc:
            sections['camera_sync'] = CameraSyncNode
        if name.startswith('preset_'):
            assert set(doc) == {'camera_sync', 'estimator'}  # one file configures a whole run
            assert (
                doc['camera_sync']['ros__parameters']['resolution']
                == doc['estimator']['ros__parameters']['resolution']
            )
        for section, cls in sections.items():
            # no /rosout: rcl keys rosout publishers by logger name, and destroying this
            # 'estimator' would cut the main graph's 'estimator' off /rosout
            node = cls(context=ctx, start_parameter_services=False, enable_rosout=False)
            nodes.append(node)
            for key, value in doc[section]['ros__parameters'].items():
                assert node.has_parameter(key), (
                    f'{name}: {section}.{key} is not a parameter of the node'
                )
                got = node.get_parameter(key).value
                got = (
                    list(got) if isinstance(got, (list, tuple)) or hasattr(got, 'tolist') else got
                )
                assert got == value, (section, key, got, value)
    finally:
        for n in nodes:
            n.destroy_node()
        ctx.try_shutdown()


def test_presets_follow_table_1():
    rows = {
        'fast': ('160x120', 2, 1),
        'balanced': ('160x120', 10, 5),
        'accurate': ('320x240', 50, 5),
    }
    for preset, (res, nover, nlimit) in rows.items():
        est = yaml.safe_load((ROOT / 'config' / f'preset_{preset}.yaml').read_text())['estimator'][
            'ros__parameters'
        ]
        assert (est['resolution'], est['nover'], est['nlimit']) == (res, nover, nlimit)
