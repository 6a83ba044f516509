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
``silpose repair BAG``: make a rosbag2 whose writer was killed readable again.

    silpose repair BAG [-o OUTPUT | --in-place] [--json FILE]

The repair works on a copy (OUTPUT, default ``BAG.repaired``) unless ``--in-place`` is given, so
the damaged original is never lost. MCAP: every complete message before the damage is kept, and
the file is indexed and closed. sqlite3: sqlite rolls back an unfinished transaction; a database
damaged beyond that is read row by row and every readable row kept. metadata.yaml is rebuilt from
what the storage holds. The report says how many messages were kept and what could not be read.
"""

from __future__ import annotations

import json
from pathlib import Path
import shutil
import sys


def add_arguments(parser) -> None:
    parser.add_argument('bag', metavar='BAG', help='rosbag2 directory to repair')
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        '-o', '--output', metavar='OUTPUT', help='repaired copy (default BAG.repaired)'
    )
    where.add_argument(
        '--in-place',
        action='store_true',
        help='repair BAG itself (no copy of the damaged bag is kept)',
    )
    parser.add_argument('--json', metavar='FILE', help='write the report as JSON')


def run(args) -> int:
    from silpose_ros.bag import BagError, repair
    from silpose_ros.bag.damage import repaired_path
    from silpose_ros.bag.metadata import bag_files

    src = Path(args.bag)
    if not src.is_dir():
        print(f'silpose repair: {src} is not a rosbag2 directory', file=sys.stderr)
        return 1
    if not bag_files(src):  # before the copy: a folder that is no bag may be large
        print(f'silpose repair: {src}: no .db3 or .mcap storage files to repair (not a rosbag2 '
              'directory)', file=sys.stderr)
        return 1
    target = src
    if not args.in_place:
        target = Path(args.output) if args.output else repaired_path(src)
        if target.exists():
            print(f'silpose repair: {target} exists already; choose another -o', file=sys.stderr)
            return 1
        shutil.copytree(src, target)
    try:
        report = repair(target)
    except BagError as exc:
        # The copy is removed below, so name the user's files, not the copy's.
        why = str(exc).replace(str(target), str(src)) if target != src else str(exc)
        print(f'silpose repair: cannot repair {src}: {why}', file=sys.stderr)
        if target != src:
            shutil.rmtree(target, ignore_errors=True)
        return 1
    report['source'] = str(src)
    if not report['message_count']:
        damage = '; '.join(
            str(f.get('stopped_at')) for f in report['files'] if f.get('stopped_at')
        )
        print(
            f'silpose repair: nothing of {src} could be recovered: no complete message before the '
            f'damage ({damage or "no readable message"})',
            file=sys.stderr,
        )
        if target != src:
            shutil.rmtree(target, ignore_errors=True)
        return 1
    print(f'silpose repair: {target} holds {report["message_count"]} messages')
    for f in report['files']:
        lost = f.get('rows_lost') or {}
        if f.get('stopped_at') is not None:
            print(
                f'  {f["file"]}: kept {f["messages_kept"]} messages; damage at {f["stopped_at"]}'
            )
        elif lost:
            print(f'  {f["file"]}: {f["integrity"]}; rows that could not be read: {lost}')
        else:
            print(f'  {f["file"]}: nothing lost')
    for topic, n in report['topics'].items():
        print(f'  {topic}: {n}')
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2, default=str) + '\n')
    return 0


def main(argv=None) -> int:
    from silpose_ros.cli import standalone

    return standalone('silpose repair', __doc__, add_arguments, run, argv)


if __name__ == '__main__':
    sys.exit(main())
