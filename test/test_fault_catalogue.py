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
README's "Faults and what happens": at least 40 rows, and a test behind every row.

Each row's test cell holds pytest node ids in backticks (``test/x.py::test_y``, ``::Class::test``,
``test_y[param]`` for a parametrized one). Every id must name a test function that exists: the
file is parsed with ``ast`` (nothing is imported or run). The only other thing a cell may hold is
the marker ``(lead: pending)`` after an id whose file is not written yet.
"""

import ast
from pathlib import Path
import re

import pytest


REPO = Path(__file__).resolve().parents[1]
SECTION = '## Faults and what happens'
HEADER = ['fault', 'where', 'outcome', 'test']
PENDING = '(lead: pending)'
MIN_ROWS = 40
NODE_ID = re.compile(r'`([^`]+)`')


def _cells(line: str) -> list[str]:
    """Split a Markdown table row on pipes that are not inside backticks or escaped."""
    cells, cur, code, prev = [], '', False, ''
    for ch in line.strip().strip('|'):
        if ch == '`':
            code = not code
        if ch == '|' and not code and prev != '\\':
            cells.append(cur.strip())
            cur = ''
        else:
            cur += ch
        prev = ch
    return cells + [cur.strip()]


def catalogue_rows(text: str) -> list[list[str]]:
    """Return the table of the section, one list of cells per row (header and rule left out)."""
    assert SECTION in text, f'README.md has no section {SECTION!r}'
    body = text.split(SECTION, 1)[1]
    body = re.split(r'\n## ', body, maxsplit=1)[0]
    lines = [ln for ln in body.splitlines() if ln.startswith('|')]
    assert lines, f'{SECTION}: no table'
    head = [c.lower() for c in _cells(lines[0])]
    assert head == HEADER, f'{SECTION}: columns {head}, expected {HEADER}'
    assert set(lines[1].replace('|', '').strip()) <= set('-: '), f'{SECTION}: no header rule'
    return [_cells(ln) for ln in lines[2:]]


def test_ids(cell: str) -> tuple[list[str], bool]:
    """Return (the node ids of a test cell, whether it carries the pending marker)."""
    pending = PENDING in cell
    rest = NODE_ID.sub('', cell.replace(PENDING, '')).strip(' ,;')
    assert not rest, f'test cell {cell!r}: text outside the node ids: {rest!r}'
    return NODE_ID.findall(cell), pending


test_ids.__test__ = False  # a helper, not a test


def _defined(path: Path) -> set[str]:
    """Return 'name' for every test function and 'Class::name' for every method, of one file."""
    tree = ast.parse(path.read_text(), str(path))
    out = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            out.add(node.name)
        elif isinstance(node, ast.ClassDef):
            for sub in node.body:
                if isinstance(sub, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    out.add(f'{node.name}::{sub.name}')
    return {n for n in out if n.split('::')[-1].startswith('test')}


def missing_node(node_id: str, root: Path = REPO) -> str:
    """Return why ``node_id`` names no test ('' when it does)."""
    if '::' not in node_id:
        return f'{node_id}: not a node id (file::function)'
    file, name = node_id.split('::', 1)
    name = re.sub(r'\[.*\]$', '', name)
    path = root / file
    if not (file.startswith('test/') and file.endswith('.py')):
        return f'{node_id}: not a test file under test/'
    if not path.is_file():
        return f'{node_id}: {file} does not exist'
    if name not in _defined(path):
        return f'{node_id}: {file} defines no test {name!r}'
    return ''


def problems(text: str, root: Path = REPO) -> list[str]:
    """Return every reason the catalogue in ``text`` fails (an empty list when it is sound)."""
    rows = catalogue_rows(text)
    out = []
    if len(rows) < MIN_ROWS:
        out.append(f'{len(rows)} rows, at least {MIN_ROWS} wanted')
    for row in rows:
        if len(row) != len(HEADER):
            out.append(f'row {row[:1]}: {len(row)} cells, expected {len(HEADER)}')
            continue
        fault, where, outcome, cell = row
        if not (fault and where and outcome):
            out.append(f'row {fault!r}: an empty cell')
        try:
            ids, pending = test_ids(cell)
        except AssertionError as exc:
            out.append(str(exc))
            continue
        if not ids:
            out.append(f'row {fault!r}: no test')
        if pending and len(ids) != 1:
            out.append(f'row {fault!r}: {PENDING} goes with exactly one node id')
        for node_id in ids:
            why = missing_node(node_id, root)
            # the marker excuses only a file not written yet, never a wrong name in a real one
            if why and not (pending and not (root / node_id.split('::')[0]).exists()):
                out.append(f'row {fault!r}: {why}')
    return out


def test_every_row_has_a_test_that_exists():
    text = (REPO / 'README.md').read_text()
    assert problems(text) == []


def _table(rows: list[str]) -> str:
    return '\n'.join([f'{SECTION}\n', '| fault | where | outcome | test |', '|---|---|---|---|',
                      *rows, '', '## Next'])


GOOD = '| f | w | o | `test/test_fault_catalogue.py::test_the_checker_is_strict` |'


@pytest.mark.parametrize('row, why', [
    ('| f | w | o | |', 'no test'),
    ('| f | w | o | see the logs |', 'text outside the node ids'),
    ('| f | w | o | `test/test_fault_catalogue.py::test_nothing_like_this` |', 'defines no test'),
    ('| f | w | o | `test/no_such_file.py::test_x` |', 'does not exist'),
    ('| f | w | o | `test/test_fault_catalogue.py` |', 'not a node id'),
    ('| f | w | o | `setup.py::main` |', 'not a test file'),
    ('| f | w | o | `test/test_fault_catalogue.py::test_nothing_like_this` (lead: pending) |',
     'defines no test'),
    ('| f | | o | `test/test_fault_catalogue.py::test_the_checker_is_strict` |', 'an empty cell'),
])
def test_the_checker_is_strict(row, why):
    found = problems(_table([GOOD] * MIN_ROWS + [row]))
    assert len(found) == 1 and why in found[0], found
    assert problems(_table([GOOD] * MIN_ROWS)) == []
    assert 'at least 40' in problems(_table([GOOD] * (MIN_ROWS - 1)))[0]


def test_the_pending_marker_excuses_only_a_file_not_yet_written():
    pending = '| f | w | o | `test/offline/not_written_yet.py::test_x` (lead: pending) |'
    assert problems(_table([GOOD] * MIN_ROWS + [pending])) == []
    two = ('| f | w | o | `test/a_file.py::test_x` `test/b_file.py::test_y` (lead: pending) |')
    assert 'exactly one node id' in ' '.join(problems(_table([GOOD] * MIN_ROWS + [two])))


def test_parametrized_ids_and_methods_map_to_their_function(tmp_path):
    (tmp_path / 'test').mkdir()
    (tmp_path / 'test' / 'test_m.py').write_text(
        'class TestK:\n    def test_m(self):\n        pass\n\n\ndef test_p(x):\n    pass\n')
    assert missing_node('test/test_m.py::test_p[a-1]', tmp_path) == ''
    assert missing_node('test/test_m.py::TestK::test_m', tmp_path) == ''
    assert 'defines no test' in missing_node('test/test_m.py::test_m', tmp_path)
