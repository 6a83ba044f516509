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
``silpose compare-trc OUTPUT.csv REFERENCE.trc``: keypoints against a reference TRC, per keypoint.

OUTPUT.csv is a ``--csv`` of process-bag / process-video: its joint values give the avatar's
anatomical keypoints (:func:`silpose_ros.core.anatomy.avatar_keypoints`, in the rig's world) of the
avatar given with ``--avatar`` (the run's, e.g. the OUTPUT.avatar.yaml of ``--fit-body``), else the
one ``silpose export`` takes for a CSV (the body its avatar_file column names, else the built-in
avatar or a fitted body in its folder, whichever gives the CSV's own keypoints;
:func:`silpose_ros.offline.export.motion_avatar`). The
TRC's header gives its rate and units; its markers are mapped to those keypoints (:data:`MARKERS`;
``pelvis`` is the middle of the two hips) and its axes turned to the rig's with ``--axes``
(default ``Z,X,Y``: our x, y, z are the TRC's Z, X, Y, as for a Y-up Pose2Sim file over a z-up
Qualisys world). Frames are matched by index: a row stamped ``t`` s is frame ``round(t * rate) +
--offset`` of the TRC (its rows counted from 0); rows stamped between the TRC's frames (a CSV of
another rate or recording) are refused unless ``--force``. The mean and median distance per
keypoint over the matched frames are printed, and written with ``--json``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys

import numpy as np

# our keypoint -> TRC marker(s), averaged (OpenPose BODY_25B names, as Pose2Sim writes them)
MARKERS = {
    'head': ('Head',), 'left_shoulder': ('LShoulder',), 'right_shoulder': ('RShoulder',),
    'left_elbow': ('LElbow',), 'right_elbow': ('RElbow',), 'left_wrist': ('LWrist',),
    'right_wrist': ('RWrist',), 'pelvis': ('LHip', 'RHip'), 'left_knee': ('LKnee',),
    'right_knee': ('RKnee',), 'left_ankle': ('LAnkle',), 'right_ankle': ('RAnkle',),
}
UNITS = {'m': 1.0, 'mm': 0.001, 'cm': 0.01}


class CompareError(ValueError):
    """A file or option that cannot be used; the message says which."""


def _text(path: Path, what: str) -> str:
    """Return the file's text, or raise CompareError naming it and why it cannot be read."""
    try:
        return path.read_text()
    except OSError as exc:
        raise CompareError(f'{path}: cannot read {what} ({exc.strerror or exc})') from None
    except UnicodeDecodeError:
        raise CompareError(f'{path}: not a {what} (binary data)') from None


def read_trc(path) -> tuple[float, list[str], np.ndarray]:
    """Return (rate, marker names, (F, M, 3) positions in metres; NaN where missing)."""
    path = Path(path)
    lines = _text(path, 'TRC file').splitlines()
    if len(lines) < 6:
        raise CompareError(f'{path}: not a TRC file (fewer than 6 lines)')
    keys, vals = lines[1].split('\t'), lines[2].split('\t')
    head = dict(zip((k.strip() for k in keys), (v.strip() for v in vals)))
    if 'DataRate' not in head:
        raise CompareError(f'{path}: not a TRC file: its second line names no DataRate (an '
                           "OpenSim TRC's is 'DataRate CameraRate NumFrames NumMarkers Units "
                           "...', tab-separated)")
    try:
        rate = float(head['DataRate'])
    except ValueError:
        raise CompareError(f'{path}: DataRate {head["DataRate"]!r} is no number') from None
    if head.get('Units', 'm') not in UNITS:
        raise CompareError(f'{path}: Units {head["Units"]!r}, expected one of '
                           f'{", ".join(UNITS)}')
    scale = UNITS[head.get('Units', 'm')]
    names = [n.strip() for n in lines[3].split('\t')[2:] if n.strip()]
    rows = []
    for number, line in enumerate(lines[5:], start=6):
        cells = line.split('\t')
        if len(cells) < 2 or not cells[0].strip():
            continue
        try:
            vals = [float(c) if c.strip() else np.nan for c in cells[2:2 + 3 * len(names)]]
        except ValueError as exc:
            raise CompareError(f'{path}: line {number}: {exc}') from None
        vals += [np.nan] * (3 * len(names) - len(vals))
        rows.append(vals)
    data = np.asarray(rows, dtype=np.float64).reshape(len(rows), len(names), 3) * scale
    return rate, names, data


def parse_axes(text: str) -> tuple[list[int], np.ndarray]:
    """Return (TRC column per rig axis, sign per rig axis) of ``--axes`` such as ``Z,X,Y``."""
    parts = [p.strip().upper() for p in text.split(',')]
    idx, sign = [], []
    for p in parts:
        s = -1.0 if p.startswith('-') else 1.0
        p = p.lstrip('+-')
        if p not in ('X', 'Y', 'Z'):
            raise CompareError(f'--axes {text}: expected three of X, Y, Z (signed), e.g. Z,X,Y')
        idx.append('XYZ'.index(p))
        sign.append(s)
    if len(idx) != 3 or sorted(idx) != [0, 1, 2]:
        raise CompareError(f'--axes {text}: name each of X, Y, Z once, e.g. Z,X,Y')
    return idx, np.asarray(sign)


def _our_keypoints(poses, model) -> np.ndarray:
    from silpose_ros.core.anatomy import avatar_keypoints, KEYPOINTS

    kps = avatar_keypoints(model, poses.reshape(-1, model.dof))
    return kps[:, [list(KEYPOINTS).index(k) for k in MARKERS]]


def _motion(csv_path: Path, avatar):
    """Return (model, avatar, notes, Motion) of the CSV, read as ``silpose export`` reads it."""
    from silpose_ros.offline.export import csv_motion, ExportError

    try:
        model, avatar, notes, motion, _ = csv_motion(csv_path, avatar, use='the comparison',
                                                     height_option=None)
    except ExportError as exc:  # names the file and the missing column or bad row
        raise CompareError(str(exc)) from None
    except OSError as exc:
        raise CompareError(f'{csv_path}: cannot read CSV file ({exc.strerror or exc})') from None
    except UnicodeDecodeError:
        raise CompareError(f'{csv_path}: not a CSV file (binary data)') from None
    return model, avatar, notes, motion


def check_rate(csv_path, trc_path, stamps, rate: float, force: bool = False) -> list:
    """
    Refuse rows stamped between the TRC's frames (another recording or rate); return notes.

    Rows on the TRC's grid may skip frames (a CSV of every 5th frame is fine). With ``force``
    the refusal becomes a warning and each row is matched with the nearest frame.
    """
    from silpose_ros.offline.export import GRID_TOLERANCE, off_grid

    bad, worst, apart = off_grid(stamps, rate)
    if not bad:
        return []
    start = float(np.min(stamps))
    shifted = (np.asarray(stamps, dtype=float) - start) * rate
    if start and not np.any(np.abs(shifted - np.round(shifted)) > GRID_TOLERANCE):
        # on the TRC's grid once counted from its first row: a clock that does not start at 0
        clock = ' (wall-clock time, as a --csv of process-bag has)' if start > 1e6 else ''
        text = (f'{csv_path}: its stamps do not start at 0: the first is {start:.9g} s{clock}, '
                f'and a row stamped t s is matched with frame round(t * {rate:g}) + --offset of '
                f"{trc_path}. If its first row is the TRC's frame N, pass --force --offset "
                f'{{N - {int(round(start * rate))}}}')
        if not force:
            raise CompareError(text)
        return [('warning', text + '; compared anyway (--force), each with the nearest frame')]
    text = (f'{csv_path}: {apart}{bad} of {len(stamps)} fall between the {rate:g} Hz frames of '
            f'{trc_path}: another recording or another rate (matched by index, a row is paired '
            f'with a frame up to {1000 * worst / rate:.1f} ms away)')
    if not force:
        raise CompareError(text + '; --force compares them anyway, each with the nearest frame')
    return [('warning', text + '; compared anyway (--force), each with the nearest frame')]


def compare(csv_path, trc_path, axes: str = 'Z,X,Y', offset: int = 0, avatar=None,
            force: bool = False) -> dict:
    """
    Return {'frames': n, 'per_keypoint': {name: {mean_m, median_m, n}}, 'mean_m': ...}.

    ``avatar``: the run's avatar file (default: found as ``silpose export`` finds it); the result's
    'avatar' and 'notes' ([(level, text)]) say which was used. Rows stamped between the TRC's
    frames are refused (:func:`check_rate`) unless ``force``.
    """
    from silpose_ros.offline.export import csv_rate

    rate, names, data = read_trc(trc_path)
    idx, sign = parse_axes(axes)
    data = data[..., idx] * sign
    missing = sorted({m for ms in MARKERS.values() for m in ms} - set(names))
    if missing:
        raise CompareError(f'{trc_path}: markers {", ".join(missing)} missing (has '
                           f'{", ".join(names)})')
    ref = {k: np.mean([data[:, names.index(m)] for m in ms], axis=0)
           for k, ms in MARKERS.items()}
    model, avatar, notes, motion = _motion(Path(csv_path), avatar)
    kps = _our_keypoints(motion.poses, model)
    stamps = motion.stamps_ns * 1e-9
    notes = notes + check_rate(csv_path, trc_path, stamps, rate, force)
    dist = {k: [] for k in MARKERS}
    frames = 0
    for t, kp in zip(stamps, kps):
        i = int(round(t * rate)) + offset
        if not 0 <= i < data.shape[0]:
            continue
        frames += 1
        for j, k in enumerate(MARKERS):
            d = float(np.linalg.norm(kp[j] - ref[k][i]))
            if np.isfinite(d):
                dist[k].append(d)
    if not frames:
        raise CompareError(f'no row of {csv_path} matches a frame of {trc_path} ({data.shape[0]} '
                           f'frames at {rate:g} Hz, --offset {offset})')
    per = {k: {'mean_m': float(np.mean(v)), 'median_m': float(np.median(v)), 'n': len(v)}
           for k, v in dist.items() if v}
    every = [d for v in dist.values() for d in v]
    return {'frames': frames, 'rate_hz': rate, 'csv_rate_hz': csv_rate(stamps), 'axes': axes,
            'offset': offset,
            'avatar': str(avatar or 'built-in'), 'notes': notes,
            'per_keypoint': per, 'mean_m': float(np.mean(every))}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the command's options."""
    parser.add_argument('output', metavar='OUTPUT.csv', help='a --csv of process-bag/-video')
    parser.add_argument('reference', metavar='REFERENCE.trc', help='reference keypoints (TRC)')
    parser.add_argument('--axes', default='Z,X,Y',
                        help="the TRC's axis for our x,y,z, signed (default Z,X,Y: Y-up TRC)")
    parser.add_argument('--offset', type=int, default=0, metavar='N',
                        help='our frame k is TRC frame k + N, rows counted from 0 (default 0)')
    parser.add_argument('--avatar', metavar='FILE',
                        help="avatar file of the run (default: the one the CSV's avatar_file "
                        'column names, else the built-in avatar or a fitted body beside the CSV '
                        '(*.avatar.yaml), the one that gives its keypoints)')
    parser.add_argument('--force', action='store_true',
                        help="compare even when the CSV's rows fall between the TRC's frames "
                        '(another recording or rate), each with the nearest frame')
    parser.add_argument('--json', metavar='FILE', help='also write the numbers as JSON')


def run(args) -> int:
    from silpose_ros.core.avatar import AvatarError

    try:
        res = compare(args.output, args.reference, args.axes, args.offset, args.avatar,
                      args.force)
    except (AvatarError, CompareError, OSError, KeyError, ValueError) as exc:
        print(f'silpose compare-trc: error: {exc}', file=sys.stderr)
        return 1
    for level, text in res['notes']:
        print(f'silpose compare-trc: {level}: {text}', file=sys.stderr)
    print(f'{res["frames"]} frames matched ({res["rate_hz"]:g} Hz, axes {args.axes}, offset '
          f'{args.offset})')
    print('| keypoint | TRC marker(s) | mean cm | median cm |')
    print('|---|---|---|---|')
    for k, v in res['per_keypoint'].items():
        print(f'| {k} | {" + ".join(MARKERS[k])} | {100 * v["mean_m"]:.1f} | '
              f'{100 * v["median_m"]:.1f} |')
    print(f'| all | | {100 * res["mean_m"]:.1f} | |')
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2) + '\n')
    return 0


def main(argv=None) -> int:
    from silpose_ros.cli import standalone

    return standalone('compare_trc', __doc__, add_arguments, run, argv)


if __name__ == '__main__':
    sys.exit(main())
