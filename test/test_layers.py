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
The layers' import rules, read from the source (every import, also those inside functions).

``core`` imports no ROS, bag or GL library, and no layer imports one above it.
"""

import ast
from pathlib import Path

import pytest


PKG = Path(__file__).resolve().parents[1] / 'silpose_ros'
# What each layer may import of the package's own layers (besides itself).
ALLOWED = {
    'core': set(),
    'pipeline': {'core'},
    'sim': {'core'},
    'bag': {'core', 'pipeline'},
    'ros': {'core', 'pipeline', 'sim'},
    'offline': {'core', 'pipeline', 'bag', 'sim'},
    'tools': {'core', 'pipeline', 'sim', 'bag', 'ros', 'offline'},
}
FOREIGN_IN_CORE = (
    'rclpy',
    'rosbags',
    'moderngl',
    'glcontext',
    'mcap',
    'sensor_msgs',
    'std_msgs',
    'std_srvs',
    'diagnostic_msgs',
    'visualization_msgs',
    'rcl_interfaces',
    'builtin_interfaces',
    'rosgraph_msgs',
    'geometry_msgs',
    'matplotlib',
)


def _imports(path: Path):
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module


@pytest.mark.parametrize('layer', sorted(ALLOWED))
def test_layer_imports_point_down(layer):
    wrong = []
    for path in sorted((PKG / layer).rglob('*.py')):
        for name in _imports(path):
            parts = name.split('.')
            if layer == 'core' and parts[0] in FOREIGN_IN_CORE:
                wrong.append(f'{path.relative_to(PKG)} imports {name}')
            if (
                parts[0] == 'silpose_ros'
                and len(parts) > 1
                and parts[1] in ALLOWED
                and parts[1] != layer
                and parts[1] not in ALLOWED[layer]
            ):
                wrong.append(f'{path.relative_to(PKG)} imports {name}')
    assert not wrong, '\n'.join(wrong)


def test_every_module_lives_in_a_layer():
    top = sorted(p.name for p in PKG.glob('*.py'))
    assert top == ['__init__.py', 'cli.py'], top
