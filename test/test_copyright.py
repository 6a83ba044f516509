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
Copyright and licence headers (the ament_python template's test_copyright).

In a ROS install ament_copyright does the check. It is not on PyPI, so on a pip-only machine the
test checks the same thing itself: every Python file of the package, its tests, the launch files
and setup.py opens (after an optional shebang line) with a copyright line and the Apache-2.0
licence header, the licence package.xml declares.
"""

from pathlib import Path
import re

import pytest

try:
    from ament_copyright.main import main
except ImportError:  # not on PyPI: the check below stands in for it
    main = None

REPO = Path(__file__).resolve().parent.parent
# Explicit paths, not '.': the repository root also holds .venv, which must never be checked.
PATHS = [REPO / p for p in ('silpose_ros', 'test', 'launch', 'setup.py')]

COPYRIGHT = re.compile(r'^# Copyright (\d{4}(-\d{4})?|\(c\) \d{4}) \S.*$')
APACHE2 = [
    '#',
    '# Licensed under the Apache License, Version 2.0 (the "License");',
    '# you may not use this file except in compliance with the License.',
    '# You may obtain a copy of the License at',
    '#',
    '#     http://www.apache.org/licenses/LICENSE-2.0',
    '#',
    '# Unless required by applicable law or agreed to in writing, software',
    '# distributed under the License is distributed on an "AS IS" BASIS,',
    '# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.',
    '# See the License for the specific language governing permissions and',
    '# limitations under the License.',
]


def python_files():
    for path in PATHS:
        if path.is_dir():
            yield from sorted(p for p in path.rglob('*.py') if '__pycache__' not in p.parts)
        elif path.exists():
            yield path


def has_header(path):
    lines = path.read_text(encoding='utf-8').splitlines()
    if lines and lines[0].startswith('#!'):
        lines = lines[1:]
        while lines and not lines[0].strip():
            lines = lines[1:]
    return (
        len(lines) > len(APACHE2)
        and COPYRIGHT.match(lines[0]) is not None
        and lines[1:1 + len(APACHE2)] == APACHE2
    )


@pytest.mark.copyright
@pytest.mark.linter
def test_copyright():
    if main is not None:
        rc = main(argv=[str(p) for p in PATHS])
        assert rc == 0, 'Found errors'
        return
    files = list(python_files())
    assert files, 'no Python files found under ' + ', '.join(str(p) for p in PATHS)
    missing = [str(p.relative_to(REPO)) for p in files if not has_header(p)]
    assert not missing, (
        '%d of %d files lack the copyright line and Apache-2.0 licence header:\n'
        % (len(missing), len(files))
        + '\n'.join(missing)
    )
