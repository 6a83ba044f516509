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
What is wrong with a bag that will not open, and whether ``silpose repair`` mends it.

The advice names the command a user types, and only where repair can work: a rosbag2 storage
file that is cut off or damaged, or metadata to rebuild. A file that is no sqlite3 database, or
an sqlite3 database that is no rosbag2, gets no such advice (repair would refuse it too).
"""

from __future__ import annotations

from pathlib import Path
import sqlite3
from typing import Sequence

_SQLITE_MAGIC = b'SQLite format 3\x00'


def repair_hint(path: str | Path) -> str:
    """
    ``try: silpose repair DIR`` for the bag at ``path``.

    ``silpose repair`` takes a rosbag2 directory, and copies it whole: a storage file given alone
    is repaired through its folder only when that holds nothing else of the user's.
    """
    path = Path(path)
    if path.is_file():
        folder = path.parent if path.parent.name else path.resolve().parent  # never '.'
        bag = {path.name, 'metadata.yaml', f'{path.name}-journal', f'{path.name}-wal'}
        if any(p.name not in bag for p in folder.iterdir()):
            return (f'silpose repair mends a rosbag2 directory: move {path.name} into a folder '
                    'of its own and run silpose repair FOLDER')
        path = folder
    elif not path.name:
        path = path.resolve()  # '.' has no name to put '.repaired' after
    return f'try: silpose repair {path} (it writes the repaired bag to {path}.repaired)'


def why_unopenable(storage: str, files: Sequence[Path], bag: str | Path) -> str:
    """Say why storage files the reader could not open fail, with repair advice if it helps."""
    if storage == 'sqlite3':
        for f in files:
            try:
                with f.open('rb') as fh:
                    head = fh.read(len(_SQLITE_MAGIC))
            except OSError as err:
                return f'{f.name} cannot be read ({err.strerror or err})'
            if head != _SQLITE_MAGIC:
                return (f'{f.name} does not start like an sqlite3 database (overwritten, or no '
                        'rosbag2 file): beyond what silpose repair mends')
            try:  # read-only: opening a damaged input must not change it
                con = sqlite3.connect(f'{f.resolve().as_uri()}?mode=ro', uri=True)
                try:
                    tables = {r[0] for r in con.execute(
                        "SELECT name FROM sqlite_master WHERE type='table'")}
                finally:
                    con.close()
            except sqlite3.DatabaseError:
                continue  # damaged past its header: repair reads what it can
            if not {'messages', 'topics'} <= tables:
                return (f'{f.name} is an sqlite3 database but not a rosbag2 (no topics/messages '
                        'tables)')
    return f'the file is truncated or corrupt; {repair_hint(bag)}'
