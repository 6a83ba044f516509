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
``silpose urdf``.

Write the avatar's URDF, generated from the same model file the estimator uses.
"""

from __future__ import annotations

from pathlib import Path
import sys

from silpose_ros.core.avatar import AvatarModel
from silpose_ros.core.avatar_shape import HEIGHT_RANGE


def add_arguments(parser):
    parser.add_argument('-o', '--output', help='file to write (default: standard output)')
    parser.add_argument('--avatar', help='avatar model file (default: the built-in avatar)')
    parser.add_argument(
        '--height',
        type=float,
        default=0.0,
        help=f'body height in metres, {HEIGHT_RANGE[0]:g} .. {HEIGHT_RANGE[1]:g} (default 0: the '
        "model file's own height)",
    )


def run(args) -> int:
    lo, hi = HEIGHT_RANGE
    if args.height and not lo <= args.height <= hi:
        print(f'silpose urdf: --height must be 0 or {lo:g} .. {hi:g} m, got {args.height:g}',
              file=sys.stderr)
        return 2
    text = AvatarModel.load(args.avatar, height=args.height or None).to_urdf()
    if args.output:
        Path(args.output).write_text(text)
        print(f'wrote {args.output}', file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0
