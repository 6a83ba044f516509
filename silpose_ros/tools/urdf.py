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


def add_arguments(parser):
    parser.add_argument('-o', '--output', help='file to write (default: standard output)')
    parser.add_argument('--avatar', help='avatar model file (default: the built-in avatar)')
    parser.add_argument(
        '--height', type=float, help="body height in metres (default: the model's nominal height)"
    )


def run(args) -> int:
    text = AvatarModel.load(args.avatar, height=args.height).to_urdf()
    if args.output:
        Path(args.output).write_text(text)
        print(f'wrote {args.output}', file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0
