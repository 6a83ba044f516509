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
silpose calibrate: calibrate a rig here, with OpenCV underneath.

``silpose calibrate intrinsics SOURCE -o cam.yaml`` finds a checkerboard or a ChArUco board in the
frames of a video, an image folder or a bag's camera topic and writes the camera's
camera_calibration_parsers YAML. ``silpose calibrate
extrinsics SOURCES... --intrinsics RIG -o rig.yaml`` finds the board lying on the floor in every
camera's view (the world: origin at its first corner, z up), solves each camera's pose, refines all
of them jointly and writes the rig file; ``--compare RIG`` reports how far its camera centres lie
from another calibration's.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import sys

import numpy as np
from silpose_ros.core.calibration import CalibrationError


def _board_arguments(p):
    p.add_argument('--board', metavar='COLSxROWS', help="inner corners, e.g. '8x6'")
    p.add_argument('--square', type=float, metavar='M', help='square size in metres')
    p.add_argument('--board-file', type=Path, metavar='FILE',
                   help='OpenCV board file (CheckerBoardWidth/Height/SquareSize in mm)')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest='calibrate_command', metavar='STEP', required=True)
    p = sub.add_parser('intrinsics', help='one camera from checkerboard or ChArUco views',
                       description='one camera from checkerboard or ChArUco views')
    p.add_argument('source', type=Path,
                   help='a video file, a folder of images, or a bag (folder, .db3 or .mcap)')
    p.add_argument('--topic', help="the bag's image topic (raw, or its /compressed; default: "
                   'the only image topic)')
    p.add_argument('-o', '--output', type=Path, required=True,
                   help='the camera_calibration_parsers YAML to write')
    p.add_argument('--name', help='camera_name (default: the source folder or file name)')
    p.add_argument('--step', type=int, default=5, help='look at every Nth frame (default 5)')
    p.add_argument('--max-views', type=int, default=40, help='views used at most (default 40)')
    _board_arguments(p)
    p.add_argument('--charuco', metavar='SXxSY',
                   help="a ChArUco board of SX x SY squares, e.g. '7x5' (with --square, --marker)")
    p.add_argument('--marker', type=float, metavar='M', help='ChArUco marker size in metres')
    p.add_argument('--dictionary', default='DICT_5X5_100',
                   help='ChArUco ArUco dictionary (default DICT_5X5_100)')
    _overwrite_argument(p)
    p = sub.add_parser('extrinsics', help='every camera from a board lying on the floor',
                       description='every camera from a board lying on the floor')
    p.add_argument('sources', nargs='+', type=Path, metavar='SOURCES',
                   help='per camera, a video or image folder of the board on the floor')
    p.add_argument('-o', '--output', type=Path, required=True, help='the rig file to write')
    p.add_argument('--intrinsics', nargs='+', type=Path, required=True, metavar='FILE',
                   help='a rig file, or one camera_calibration_parsers YAML per source')
    p.add_argument('--names', nargs='+', metavar='NAME',
                   help='camera names in source order (default: the folder names)')
    p.add_argument('--no-prior', action='store_true',
                   help="do not use the intrinsics rig's poses to choose the board's ordering")
    p.add_argument('--flip', nargs='+', default=(), metavar='NAME',
                   help='cameras whose view of the board is turned by 180 degrees')
    p.add_argument('--compare', nargs='+', type=Path, default=(), metavar='RIG',
                   help='report how far the camera centres lie from these rigs')
    p.add_argument('--json', type=Path, metavar='FILE', help='also write the report as JSON')
    _board_arguments(p)
    _overwrite_argument(p)


def _overwrite_argument(p):
    p.add_argument('--overwrite', action='store_true',
                   help='replace the output files if they exist')


def _board(args):
    from silpose_ros.core.board import Board, CharucoBoard

    if getattr(args, 'charuco', None):
        if args.board or args.board_file:
            raise CalibrationError('give one board: --charuco, or --board / --board-file')
        return CharucoBoard.parse(args.charuco, args.square, args.marker, args.dictionary)
    if args.board_file:
        return Board.from_file(args.board_file)
    if not args.board or args.square is None:
        raise CalibrationError('give the board: --board COLSxROWS --square M, or --board-file'
                               + (', or --charuco SXxSY --square M --marker M'
                                  if hasattr(args, 'charuco') else ''))
    return Board.parse(args.board, args.square)


def _names(sources, names):
    from silpose_ros.core.rig_formats import camera_name

    if names:
        names = [n for item in names for n in item.split(',') if n]
        if len(names) != len(sources):
            raise CalibrationError(f'--names gives {len(names)} names for {len(sources)} sources')
        return [camera_name(n) for n in names]
    same_stem = len({s.name for s in sources}) == 1 and len(sources) > 1
    return [camera_name(s.parent.name if same_stem else s.stem) for s in sources]


def run(args) -> int:
    from silpose_ros.offline.output_checks import check_new_files

    check_new_files([('-o', args.output), ('--json', getattr(args, 'json', None))],
                    args.overwrite, CalibrationError)
    if args.calibrate_command == 'intrinsics':
        return _intrinsics(args)
    return _extrinsics(args)


def _intrinsics(args) -> int:
    from silpose_ros.core.calibrate import calibrate_intrinsics
    from silpose_ros.core.rig_import import camera_info, camera_info_yaml
    from silpose_ros.offline.bag_frames import bag_frames, is_bag
    from silpose_ros.offline.output import write_atomically

    board = _board(args)
    step = max(1, args.step)
    frames = None
    if is_bag(args.source):
        frames = bag_frames(args.source, args.topic, step)
    elif args.topic:
        raise CalibrationError(f'--topic is for a bag; {args.source} is not one')
    name = args.name or _default_name(args.source, args.topic if frames is not None else None)
    res = calibrate_intrinsics(args.source, board, step=step, max_views=args.max_views,
                               frames=frames)
    info = camera_info(name, res.width, res.height, res.K, res.D, 'plumb_bob')
    args.output.parent.mkdir(parents=True, exist_ok=True)
    write_atomically(args.output, camera_info_yaml(info))
    print(f'{args.output}: {name} {res.width}x{res.height}, {board.label} found in {res.views} of '
          f'{res.frames} frames, RMS reprojection {res.rms:.3f} px')
    print(f'  fx {res.K[0, 0]:.2f} fy {res.K[1, 1]:.2f} cx {res.K[0, 2]:.2f} '
          f'cy {res.K[1, 2]:.2f}  D {np.round(res.D, 5).tolist()}')
    return 0


def _default_name(source, topic):
    """Return the camera name: the topic's first part (``/cam1/image_raw``), else the source's."""
    from silpose_ros.core.rig_formats import camera_name

    parts = [p for p in (topic or '').split('/') if p]
    if parts:
        return camera_name(parts[0])
    return _names([source], None)[0]


def _load_intrinsics(paths, names, use_prior):
    """Per camera name: (K, D, width, height, prior centre or None)."""
    from silpose_ros.core.calibration import load_camera_info
    from silpose_ros.core.cameras import load_rig
    from silpose_ros.core.files import read_yaml

    spec = read_yaml(paths[0], 'intrinsics file', CalibrationError) if len(paths) == 1 else None
    if isinstance(spec, dict) and 'cameras' in spec:
        rig = {c.name: c for c in load_rig(paths[0])}
        out = {}
        for n in names:
            if n not in rig:
                raise CalibrationError(
                    f"{paths[0]}: no camera '{n}' (it has {', '.join(rig)}); give --names"
                )
            c = rig[n]
            prior = c.position if use_prior else None
            out[n] = (c.raw.K, c.raw.D, c.raw.width, c.raw.height, prior)
        return out
    if len(paths) != len(names):
        raise CalibrationError(
            f'--intrinsics: give one rig file or one calibration file per source '
            f'({len(names)}), got {len(paths)}'
        )
    out = {}
    for n, p in zip(names, paths):
        _, raw = load_camera_info(p)
        out[n] = (raw.K, raw.D, raw.width, raw.height, None)
    return out


def _extrinsics(args) -> int:
    from silpose_ros.core.board import detect_corners, median_frame
    from silpose_ros.core.calibrate import BoardView, calibrate_extrinsics, match_board_frame
    from silpose_ros.core.cameras import load_rig
    from silpose_ros.core.rig_formats import ForeignCamera
    from silpose_ros.core.rig_import import auto_volume, check_rig, ImportedRig
    from silpose_ros.offline.output import write_atomically

    board = _board(args)
    names = _names(args.sources, args.names)
    if len(set(names)) != len(names):
        raise CalibrationError(f'camera names must be unique, got {names}; give --names')
    intr = _load_intrinsics(args.intrinsics, names, not args.no_prior)
    views = []
    for n, src in zip(names, args.sources):
        K, D, w, h, prior = intr[n]
        gray = median_frame(src)
        if gray.shape != (h, w):
            raise CalibrationError(
                f"{src}: camera '{n}': frames are {gray.shape[1]}x{gray.shape[0]}, the "
                f'intrinsics are for {w}x{h}'
            )
        corners = detect_corners(gray, board)
        if corners is None:
            raise CalibrationError(
                f"{src}: camera '{n}': the {board.cols}x{board.rows} board was not found"
            )
        views.append(BoardView(n, corners, K, D, w, h, prior))
    res = calibrate_extrinsics(views, board, flips=set(args.flip))
    cams = [
        ForeignCamera(p.name, str(src), v.width, v.height, v.K, v.D, 'plumb_bob', p.R, p.t)
        for p, v, src in zip(res.cameras, views, args.sources)
    ]
    lower, upper, note = auto_volume(cams)
    how = [f'board {board.cols}x{board.rows} corners, {board.square * 1000:g} mm squares, on the '
           'floor'] + res.notes + [note]
    rig = ImportedRig(cams, lower, upper, np.eye(3), 1.0, 'm', how, 'calibrate',
                      title='# Rig calibrated by `silpose calibrate extrinsics` from:')
    check_rig(rig)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.output.with_name(args.output.stem + '.partial' + args.output.suffix)
    tmp.write_text(rig.to_yaml())
    try:
        load_rig(tmp)
    except CalibrationError:
        tmp.unlink()
        raise
    os.replace(tmp, args.output)
    report = {'cameras': [], 'board_shift_mm': round(res.board_shift_mm, 2), 'compare': {}}
    print(f'{args.output}: {len(cams)} cameras; joint refinement moved board corners by at most '
          f'{res.board_shift_mm:.1f} mm')
    for line in how:
        print(f'  {line}')
    print(f"  {'camera':<8} {'PnP rms':>8} {'joint rms':>9}   position (m)")
    for p in res.cameras:
        pos = ' '.join(f'{v:7.3f}' for v in p.position)
        print(f'  {p.name:<8} {p.pnp_rms:>6.2f}px {p.rms:>7.2f}px   {pos}')
        report['cameras'].append({'name': p.name, 'pnp_rms_px': round(p.pnp_rms, 3),
                                  'rms_px': round(p.rms, 3),
                                  'position': np.round(p.position, 4).tolist()})
    for other in args.compare:
        ref = {c.name: c for c in load_rig(other)}
        common = [p for p in res.cameras if p.name in ref]
        if not common:
            raise CalibrationError(f'{other}: no camera of the same name to compare')
        (label, A, b), _, dists = match_board_frame(
            board, [p.position for p in common], [ref[p.name].position for p in common]
        )
        gaps = {p.name: round(d, 4) for p, d in zip(common, dists)}
        report['compare'][str(other)] = {'frame': label, 'centre_distance_m': gaps}
        text = ', '.join(f'{k} {v * 100:.1f} cm' for k, v in gaps.items())
        print(f'  camera centres vs {other} (its frame on the board: {label}): {text}')
    if args.json:
        write_atomically(args.json, json.dumps(report, indent=2) + '\n')
    return 0


def main(argv=None) -> int:
    from silpose_ros.cli import standalone

    return standalone('silpose calibrate', __doc__, add_arguments, run, argv)


if __name__ == '__main__':
    sys.exit(main())
