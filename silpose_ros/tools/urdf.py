"""``silpose urdf``: write the avatar's URDF, generated from the same model file the estimator uses."""
from __future__ import annotations

import sys
from pathlib import Path

from silpose_ros.core.avatar import AvatarModel


def add_arguments(parser):
    parser.add_argument("-o", "--output", help="file to write (default: standard output)")
    parser.add_argument("--avatar", help="avatar model file (default: the built-in avatar)")
    parser.add_argument("--height", type=float, help="body height in metres (default: the model's nominal height)")


def run(args) -> int:
    text = AvatarModel.load(args.avatar, height=args.height).to_urdf()
    if args.output:
        Path(args.output).write_text(text)
        print(f"wrote {args.output}", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0
