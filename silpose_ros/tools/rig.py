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
silpose rig import: a calibration made by another tool -> a rig file.

``silpose rig import FORMAT FILES... -o rig.yaml`` reads OpenCV FileStorage files (one per
camera), a Pose2Sim / anipose TOML or a Qualisys ``.qca.txt``, converts it to REP 103 (metres,
z up), checks each camera against the capture volume and writes the rig file, which is then loaded
back as the nodes will load it.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import sys

from silpose_ros.core.calibration import CalibrationError


def _size(text):
    try:
        w, h = (int(v) for v in text.lower().split('x'))
    except ValueError:
        raise argparse.ArgumentTypeError(f"must look like '644x486', got {text!r}") from None
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f'must be positive, got {text!r}')
    return w, h


def _volume(text):
    try:
        v = [float(x) for x in text.split(',')]
    except ValueError:
        v = []
    if len(v) != 6:
        raise argparse.ArgumentTypeError(
            f"must be six numbers 'x0,y0,z0,x1,y1,z1' (metres, rig world), got {text!r}"
        )
    return v[:3], v[3:]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest='rig_command', metavar='ACTION', required=True)
    p = sub.add_parser(
        'import', help="write a rig file from another tool's calibration",
        description="write a rig file from another tool's calibration",
    )
    p.add_argument(
        'format', metavar='FORMAT',
        help='opencv (FileStorage XML/YAML, one file per camera), toml (Pose2Sim/anipose) or '
             'qualisys (.qca.txt)',
    )
    p.add_argument('files', metavar='FILES', nargs='+', type=Path, help='calibration files')
    p.add_argument('-o', '--output', type=Path, required=True, help='the rig file to write')
    p.add_argument('--names', nargs='+', metavar='NAME',
                   help='camera names in file order (space or comma separated)')
    p.add_argument('--units', choices=('mm', 'cm', 'm'),
                   help="the file's length unit (default: mm for opencv and qualisys, m for toml)")
    p.add_argument('--world-up', metavar='AXIS',
                   help="the file's axis that points up: +x -x +y -y +z -z (default: found from "
                        "the cameras' image-up directions)")
    p.add_argument('--world-axes', metavar='X,Y,Z',
                   help="the rig's x, y, z as axes of the file's world, e.g. 'y,x,-z' "
                        '(overrides --world-up)')
    p.add_argument('--capture-volume', type=_volume, metavar='X0,Y0,Z0,X1,Y1,Z1',
                   help='the capture volume in the rig world, metres (default: 2 x 2 x 2 m on '
                        'the floor around the point the cameras look at)')
    p.add_argument('--size', type=_size, metavar='WxH',
                   help='image size for files that have none (default: from a video next to '
                        'the file)')
    p.add_argument('--calibration-dir', type=Path, metavar='DIR',
                   help="write each camera's camera_calibration_parsers YAML here and refer to "
                        'it from the rig file (default: inline camera_info)')
    p.add_argument('--json', type=Path, metavar='FILE', help='also write the summary as JSON')
    p.add_argument('--overwrite', action='store_true',
                   help='replace the rig file (and the --json and --calibration-dir files) if '
                        'they exist')


def run(args) -> int:
    from silpose_ros.core.cameras import load_rig
    from silpose_ros.core.rig_import import import_rig
    from silpose_ros.offline.output import write_atomically
    from silpose_ros.offline.output_checks import check_new_files

    out = args.output
    check_new_files([('-o', out), ('--json', args.json)], args.overwrite, CalibrationError)
    names = None
    if args.names:
        names = [n for item in args.names for n in item.split(',') if n]
    rig = import_rig(
        args.format, args.files, names=names, units=args.units, world_up=args.world_up,
        world_axes=args.world_axes, volume=args.capture_volume, size=args.size,
    )
    if args.calibration_dir is not None:
        check_new_files(
            [('--calibration-dir', args.calibration_dir / f'{c.name}.yaml') for c in rig.cameras],
            args.overwrite, CalibrationError,
        )
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.stem + '.partial' + out.suffix)
    tmp.write_text(rig.to_yaml(args.calibration_dir, out.parent))
    try:
        loaded = load_rig(tmp)
    except CalibrationError as exc:
        tmp.unlink()
        text = str(exc).replace(str(tmp), str(out))
        raise CalibrationError(f'the rig file written does not load back: {text}') from None
    os.replace(tmp, out)
    summary = _summary(rig, loaded)
    print(f'{out}: {len(loaded)} cameras, world transform A = {rig.A.astype(int).tolist()} '
          f'x {rig.scale:g}')
    for line in rig.how:
        print(f'  {line}')
    for text in rig.warnings:
        print(f'silpose rig: warning: {text}', file=sys.stderr)
    print(f"  capture volume {summary['capture_volume']['lower']} .. "
          f"{summary['capture_volume']['upper']} m")
    print(f"  {'camera':<10} {'size':>10} {'position (m)':>26} {'to centre':>10} "
          f"{'centre at (px)':>15}")
    for c in summary['cameras']:
        pos = ' '.join(f'{v:7.3f}' for v in c['position'])
        print(f"  {c['name']:<10} {c['size']:>10} {pos:>26} {c['distance_to_centre']:>8.2f} m "
              f"{c['centre_px'][0]:>7.0f} {c['centre_px'][1]:>6.0f}")
    if args.json:
        write_atomically(args.json, json.dumps(summary, indent=2) + '\n')
    return 0


def _summary(rig, loaded) -> dict:
    import numpy as np

    centre = rig.center
    cams = []
    for cam in loaded:
        uv, _ = cam.project(centre)
        cams.append({
            'name': cam.name,
            'size': f'{cam.width}x{cam.height}',
            'position': np.round(cam.position, 4).tolist(),
            'distance_to_centre': round(float(np.linalg.norm(cam.position - centre)), 4),
            'centre_px': np.round(uv, 1).tolist(),
        })
    return {
        'format': rig.fmt,
        'world_transform': rig.A.tolist(),
        'scale': rig.scale,
        'capture_volume': {'lower': np.round(rig.lower, 3).tolist(),
                           'upper': np.round(rig.upper, 3).tolist()},
        'cameras': cams,
    }


def main(argv=None) -> int:
    from silpose_ros.cli import standalone

    return standalone('silpose rig', __doc__, add_arguments, run, argv)


if __name__ == '__main__':
    sys.exit(main())
