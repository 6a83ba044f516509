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
``silpose export``: write the motion of a ``process-bag`` result as BVH, TRC, C3D or CSV.

INPUT is an output bag of ``silpose process-bag`` (its ``/joint_states``) or a CSV written with its
``--csv``. Each FILE's format comes from its extension (``.bvh``, ``.trc``, ``.c3d``, ``.csv``), or
from ``--format``. The keypoints are the avatar's forward kinematics of the joint values, so the
avatar must be the one the motion was estimated with: ``--avatar`` (and ``--body-height``), else
the fitted body ``process-bag --fit-body`` wrote beside the bag (``OUTPUT.avatar.yaml``), else the
built-in avatar; for a CSV, the first that reproduces the CSV's own keypoints of: the body its
``avatar_file`` column names (also looked for beside the CSV), the built-in avatar, a fitted body
in the CSV's folder (``*.avatar.yaml``), with a warning when none does or the named body is not
found (:func:`silpose_ros.offline.export.motion_avatar`). Files are refused in the input or
over an existing file (without ``--overwrite``) and written under a temporary name, then moved
into place. Exit codes: 0 written, 1 a refusal or bad input, 2 a usage error, 3 nothing estimated
in INPUT.
"""

from __future__ import annotations

import json
from pathlib import Path
import sys

from silpose_ros.core.avatar_shape import HEIGHT_RANGE

PROG = 'silpose export'
INTERMIXED = True  # FILE ... may follow options: `silpose export out --rate 25 walk.bvh`


def add_arguments(parser) -> None:
    parser.add_argument('input', metavar='INPUT',
                        help='output bag of silpose process-bag, or its --csv file')
    parser.add_argument('files', metavar='FILE', nargs='*', default=[],
                        help='files to write: .bvh, .trc, .c3d or .csv')
    parser.add_argument('-o', '--output', metavar='FILE', action='append', default=[],
                        help='a file to write (repeatable; the same as a FILE argument)')
    parser.add_argument('--format', choices=('bvh', 'trc', 'c3d', 'csv'),
                        help='the format of every file, whatever its extension')
    parser.add_argument('--avatar', metavar='FILE',
                        help='the avatar the motion was estimated with (default: '
                        'INPUT.avatar.yaml beside a bag when there is one, else the built-in one; '
                        'for a CSV the body its avatar_file column names, else the one beside it '
                        "that gives the CSV's keypoints)")
    parser.add_argument('--body-height', type=float, metavar='M',
                        help=f'body height in m, {HEIGHT_RANGE[0]:g} .. {HEIGHT_RANGE[1]:g} '
                        "(as the estimator parameter body_height; 0: the avatar file's own)")
    parser.add_argument('--rate', type=float, metavar='HZ',
                        help='frame rate of the files (default: from the median stamp interval)')
    parser.add_argument('--overwrite', action='store_true', help='replace existing files')
    parser.add_argument('--json', metavar='FILE', help='write what was written as JSON')


def run(args) -> int:
    from silpose_ros.core.avatar import AvatarError
    from silpose_ros.core.export_motion import ExportError
    from silpose_ros.offline.settings import ProcessBagError

    try:
        return _run(args)
    except (ExportError, ProcessBagError, AvatarError, OSError) as exc:
        print(f'{PROG}: error: {exc}', file=sys.stderr)
        return 1


def _body_height(value):
    """Return --body-height for the avatar (0: the file's own), refused as the parameter is."""
    from silpose_ros.offline.settings import ProcessBagError
    from silpose_ros.pipeline import params

    if value is None:
        return None
    reason = params.check(params.for_node(params.ESTIMATOR)['body_height'], float(value))
    if reason:  # before the avatar file is read, which would take the blame
        raise ProcessBagError(f'--body-height {value:g}: {reason}')
    return value or None


def _run(args) -> int:
    from silpose_ros.offline import export
    from silpose_ros.offline.output import write_atomically
    from silpose_ros.offline.settings import ProcessBagError

    files = list(args.files) + list(args.output)
    if not files:
        print(f'{PROG}: error: no file to write; give FILE.bvh, .trc, .c3d or .csv',
              file=sys.stderr)
        return 2
    if args.rate is not None and not args.rate > 0:
        print(f'{PROG}: error: --rate must be > 0, got {args.rate:g}', file=sys.stderr)
        return 2
    inp = Path(args.input)
    if not inp.exists():
        raise ProcessBagError(f'{inp} does not exist')
    is_csv = inp.is_file() and inp.suffix.lower() == '.csv'
    formats = ('bvh', 'trc', 'c3d', 'csv')
    targets = export.check_exports(files, inp, None, args.overwrite, formats, 'FILE', args.format)
    if args.json:
        export.check_exports([args.json], inp, None, args.overwrite, ('json',), '--json', 'json')
    height = _body_height(args.body_height)
    if is_csv:
        model, avatar, notes, motion, residuals = export.csv_motion(inp, args.avatar, height)
    else:
        model, avatar, notes = export.motion_avatar(inp, args.avatar, height)
        motion, residuals = export.motion_from_bag(inp, model)
    for level, text in notes:
        print(f'{PROG}: {level}: {text}', file=sys.stderr)
    if not motion.valid.any():
        print(f'{PROG}: nothing estimated in {inp}; no file written', file=sys.stderr)
        return 3
    reports = export.write_exports(targets, motion, model, args.rate, residuals, avatar)
    for r in reports:
        print(export.report_line(r), file=sys.stderr)
        for n in r['notes']:
            print(f'{PROG}: note: {r["file"]}: {n}', file=sys.stderr)
    if args.json:
        write_atomically(Path(args.json), json.dumps(
            {'input': str(inp), 'avatar': str(avatar or 'built-in'), 'files': reports},
            indent=2) + '\n')
    return 0
