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

from silpose_ros.bag.errors import BagError
from silpose_ros.bag.metadata import bag_files, load_metadata

_SQLITE_MAGIC = b'SQLite format 3\x00'


def _bag_members(folder: Path, given: str) -> tuple[list[str], set[str]]:
    """
    Return the bag's storage file names in ``folder`` and every name that belongs to the bag.

    A split bag holds several storage files: those metadata.yaml lists or, without readable
    metadata, every .db3/.mcap of the folder (what repair rebuilds the metadata from).
    """
    try:
        info = load_metadata(folder)['rosbag2_bagfile_information']
        listed = [Path(str(p)).name for p in info.get('relative_file_paths') or []]
    except (BagError, AttributeError, TypeError):
        listed = [p.name for p in bag_files(folder)]
    storage = [given] + [n for n in listed if n != given and (folder / n).exists()]
    side = {f'{n}{s}' for n in storage for s in ('-journal', '-wal', '-shm')}
    return storage, {'metadata.yaml', *storage, *side}


def repair_hint(path: str | Path) -> str:
    """
    ``try: silpose repair DIR`` for the bag at ``path`` (a bag directory or one of its files).

    ``silpose repair`` takes a rosbag2 directory, and copies it whole: a storage file given alone
    is repaired through its folder only when that holds nothing but the bag (its metadata and all
    its split storage files).
    """
    path = Path(path)
    if path.is_file():
        folder = path.parent if path.parent.name else path.resolve().parent  # never '.'
        storage, bag = _bag_members(folder, path.name)
        if any(p.name not in bag for p in folder.iterdir()):
            names = ', '.join(storage[:-1]) + f' and {storage[-1]}' if storage[1:] else path.name
            return (f'move {names} into a folder of {"their" if storage[1:] else "its"} own '
                    'and run silpose repair FOLDER (it mends a rosbag2 directory, copied whole)')
        path = folder
    return f'try: silpose repair {path} (it writes the repaired bag to {repaired_path(path)})'


def repaired_path(src: str | Path) -> Path:
    """Return where ``silpose repair SRC`` copies the bag: beside it, named after it."""
    src = Path(src)
    # '.' has no name and '..' names no folder: the copy would land inside the bag it copies
    named = src if src.name not in ('', '..') else src.resolve()
    return named.with_name(named.name + '.repaired')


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
