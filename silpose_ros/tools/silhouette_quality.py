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
silpose silhouette-quality: the background model against a median baseline, by camera agreement.

``silpose silhouette-quality INPUT --params FILE`` reads a recording laid out as for ``silpose
process-video`` (``<camera>/video.<ext>`` and ``<camera>/background.<ext>``), learns the
background model (camera_sync's parameters) and a per-pixel median plate from the first
``--background-sets`` frames of each background video, makes both methods' silhouettes of a
spread of frames (``--frames START:END:STEP``), and scores them by the leave-one-out visual hull
(:mod:`silpose_ros.core.visual_hull`) in the rig's capture volume. The median threshold is swept
(``--thresholds``) and the best one reported. ``--figure FILE`` draws frames side by side: camera
image, model silhouette, baseline silhouette (the other views' hull outlined in green) and, given
a process-video ``--poses CSV``, the fitted avatar over the image and its residual.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys

import numpy as np
from silpose_ros.offline.settings import ProcessBagError
from silpose_ros.pipeline.presets import PARAMS_HELP


PROG = 'silpose silhouette-quality'
CELL = (240, 180)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('input', type=Path, help='folder: <camera>/video.<ext>, '
                        '<camera>/background.<ext> per rig camera')
    parser.add_argument('--params', action='append', default=[], metavar='FILE',
                        help='parameter files (rig_file, cameras, resolution, background '
                             f'model), {PARAMS_HELP}')
    parser.add_argument('--rig', help='rig file (default: rig_file of the parameter files)')
    parser.add_argument('--frames', default='0:400:25', metavar='START:END:STEP',
                        help='frames of the videos to score (default 0:400:25)')
    parser.add_argument('--background-sets', type=int, metavar='N',
                        help="empty-room frames learnt (default camera_sync's background_frames)")
    parser.add_argument('--thresholds', default=','.join(str(t) for t in _defaults()),
                        help='median-baseline thresholds, RGB distance in 8-bit units')
    parser.add_argument('--voxel', type=float, metavar='M',
                        help='voxel edge (default: under one pixel wherever it is seen)')
    parser.add_argument('--json', type=Path, metavar='FILE', help='write the scores as JSON')
    parser.add_argument('--figure', type=Path, metavar='PNG', help='write the figure here')
    parser.add_argument('--figure-frames', default='', metavar='K,K',
                        help='frames in the figure (default: the first and last scored)')
    parser.add_argument('--poses', type=Path, metavar='CSV',
                        help='a process-video --csv of this recording: the avatar in the figure')
    parser.add_argument('--avatar', type=Path,
                        help="the CSV's avatar (default: the param files' avatar_file, else the "
                             "built-in avatar or a fitted body *.avatar.yaml in the CSV's "
                             "folder, whichever reproduces the CSV's keypoints)")
    parser.add_argument('--fps', type=float,
                        help="the CSV's frame rate (default: the videos'; stamps start at 0)")


def _defaults():
    from silpose_ros.pipeline.silhouette_quality import DEFAULT_THRESHOLDS

    return DEFAULT_THRESHOLDS


def _frames(text: str) -> range:
    try:
        parts = [int(v) for v in text.split(':')]
        start, end, step = (parts + [1])[:3] if len(parts) >= 2 else (None, None, None)
    except ValueError:
        start = None
    if start is None or not 0 <= start < end or step < 1:
        raise ProcessBagError(f'--frames must be START:END[:STEP] with 0 <= START < END, got '
                              f'{text!r}')
    return range(start, end, step)


def _read(camera: str, path: Path, wanted) -> dict[int, np.ndarray]:
    """Return {index: RGB frame} of the wanted frame indices (those the video holds)."""
    import cv2
    from silpose_ros.offline.video_reader import open_video

    cap, frame = open_video(camera, path)
    last, out, k = max(wanted), {}, 0
    try:
        while frame is not None and k <= last:
            if k in wanted:
                out[k] = cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
            ok, frame = cap.read()
            frame = frame if ok else None
            k += 1
    finally:
        cap.release()
    return out


def _setup(args):
    from silpose_ros.core.cameras import parse_resolution
    from silpose_ros.offline.settings import load_cameras, read_param_files
    from silpose_ros.pipeline import params

    files = read_param_files(args.params)
    given = files.given[params.CAMERA_SYNC]
    sync, est = files.values(params.CAMERA_SYNC), files.values(params.ESTIMATOR)  # naming files
    # the cameras the files name (the schema's default names the default rig's)
    names = given.get('cameras') or files.given[params.ESTIMATOR].get('cameras') or None
    # a bad --rig is named as the option, not as the files' rig_file it stands in for
    rig_from = '' if args.rig else files.labels(params.CAMERA_SYNC).get('rig_file', '')
    rig = load_cameras(args.rig or sync['rig_file'] or None, names, rig_from=rig_from,
                       rig_option='--rig' if args.rig else 'rig_file', prog=PROG)
    return rig, parse_resolution(sync['resolution']), params.background_params(sync), sync, est


def run(args) -> int:
    try:
        return _run(args)
    except (ProcessBagError, ValueError) as exc:
        print(f'{PROG}: error: {exc}', file=sys.stderr)
        return 1


def _run(args) -> int:
    from silpose_ros.core.visual_hull import HullGrid
    from silpose_ros.offline.output import write_atomically
    from silpose_ros.offline.video_reader import find_videos
    from silpose_ros.pipeline import silhouette_quality as sq

    for opt, path in (('--json', args.json), ('--figure', args.figure)):
        if path is not None and not path.parent.is_dir():
            raise ProcessBagError(f'{opt} {path}: no such folder {path.parent}')
    try:
        thresholds = [float(t) for t in args.thresholds.split(',') if t.strip()]
    except ValueError:
        raise ProcessBagError(f'--thresholds must be numbers, got {args.thresholds!r}') from None
    frames = _frames(args.frames)
    rig, resolution, bparams, sync, est = _setup(args)
    n_bg = args.background_sets or sync['background_frames'] or 10
    videos = find_videos(args.input, rig.names, {}, 'video', rig.source)
    backgrounds = find_videos(args.input, rig.names, {}, 'background', rig.source)
    same = [c for c in rig.names if backgrounds[c] == videos[c]]
    if same:
        # a flat folder of <camera>.<ext> (the balancing footage) is a recording without a
        # plate: its own videos were taken for the empty room
        raise ProcessBagError(
            f'{args.input} has no empty-room video for camera(s) {", ".join(same)}: '
            f'{videos[same[0]].name} is the recording; silhouette-quality needs '
            '<camera>/video.<ext> and <camera>/background.<ext> per camera')
    if args.poses and not args.figure:
        raise ProcessBagError('--poses draws the avatar in the figure: give --figure PNG too')
    # read before the scoring, so that a bad CSV is named at once, not after minutes of work
    poses = _poses(args, est, videos) if args.poses else None
    methods, images = [], []
    for cam in rig:
        bg = _read(cam.name, backgrounds[cam.name], set(range(n_bg)))
        methods.append(sq.CameraMethods.learn(cam, resolution, bparams, list(bg.values()),
                                              sync['background_scale']))
        images.append(_read(cam.name, videos[cam.name], set(frames)))
    ks = [k for k in frames if all(k in im for im in images)]
    if not ks:
        raise ProcessBagError(f'--frames {args.frames}: the videos hold none of these frames')
    work = rig.scaled(*resolution)
    lower, upper = rig.volume.lower, rig.volume.upper
    grid = HullGrid.build(list(work), lower, upper, args.voxel)
    records, masks = [], {}
    for k in ks:
        per_cam = [m.silhouettes(im[k], thresholds) for m, im in zip(methods, images)]
        masks[k] = per_cam
        records.append(sq.frame_scores(grid, per_cam))
    summary = sq.summarise(records, rig.names, thresholds)
    summary.update({'frames_scored': ks, 'resolution': f'{resolution[0]}x{resolution[1]}',
                    'voxel_m': grid.voxel, 'voxels': int(np.prod(grid.shape)),
                    'capture_volume': [list(map(float, lower)), list(map(float, upper))],
                    'background_sets': n_bg})
    _print(summary, rig.names, thresholds)
    if args.json:
        write_atomically(args.json, json.dumps(summary, indent=2) + '\n')
    if args.figure:
        # each frame once: the first and last scored are one frame when one is scored
        pick = list(dict.fromkeys([int(v) for v in args.figure_frames.split(',') if v.strip()]
                                  if args.figure_frames else [ks[0], ks[-1]]))
        bad = [k for k in pick if k not in masks]
        if bad:
            raise ProcessBagError(f'--figure-frames {bad} are not among the frames scored {ks}')
        lacking = [k for k in pick if poses is not None and k not in poses[1]]
        if lacking:
            rows = sorted(poses[1])
            held = f'frames {rows[0]}..{rows[-1]}' if rows else 'none estimated'
            print(f'{PROG}: warning: --poses {args.poses} has no row for frame(s) '
                  f'{", ".join(map(str, lacking))} of the figure (its rows: {held}); their '
                  "avatar and residual cells are grey, labelled 'no row in --poses'",
                  file=sys.stderr)
        _figure(args.figure, pick, images, masks, grid, rig, work, summary['best_median'],
                poses)
        print(f'wrote {args.figure}')
    return 0


def _print(summary, names, thresholds):
    from silpose_ros.pipeline.silhouette_quality import KDE, median_name

    m = summary['methods']
    print(f"{summary['frames']} frames at {summary['resolution']}, voxel "
          f"{summary['voxel_m'] * 100:.2f} cm ({summary['voxels']} voxels); background from "
          f"{summary['background_sets']} empty-room frames")
    for clean in (False, True):
        print(f'{median_name(0, clean)[:-2]}: mean leave-one-out IoU by threshold: ' + ', '.join(
            f"{t:g}: {m[median_name(t, clean)]['mean_loo_iou']:.3f}" for t in thresholds))
    cols = [KDE, summary['best_median'], summary['best_median_clean']]
    print('leave-one-out IoU (fraction of the silhouette the full hull explains; silhouette px)')
    print(f"{'camera':<8}" + ''.join(f'{c:>28}' for c in cols))
    for n in names:
        print(f'{n:<8}' + ''.join(
            f"{m[c]['cameras'][n]['loo_iou']:>14.3f} ({m[c]['cameras'][n]['explained']:.3f}; "
            f"{m[c]['cameras'][n]['silhouette_px']:>4.0f})" for c in cols))
    print(f"{'mean':<8}" + ''.join(f"{m[c]['mean_loo_iou']:>14.3f}{'':14}" for c in cols))


def _poses(args, est, videos):
    """
    Return (model, {frame: pose}) from a process-video --csv (stamp k / fps from 0).

    The avatar: --avatar, else the param files', else the one ``silpose export`` takes for the
    CSV (the body its avatar_file column names, or a fitted body beside it that gives its
    keypoints); a mismatch, or a named body not found, is warned about.
    """
    from silpose_ros.core.avatar import AvatarError
    from silpose_ros.offline.export import csv_motion, ExportError, off_grid
    from silpose_ros.offline.video_reader import frame_rate, probe

    try:
        model, _, notes, motion, _ = csv_motion(
            args.poses, args.avatar or est['avatar_file'] or None, est['body_height'] or None,
            use='the figure', height_option='--params body_height')
    except OSError as exc:
        raise ProcessBagError(f'--poses {args.poses}: cannot read it '
                              f'({exc.strerror or exc})') from None
    except (AvatarError, ExportError) as exc:
        raise ProcessBagError(f'--poses: {exc}') from None
    for level, text in notes:
        print(f'{PROG}: {level}: --poses: {text}', file=sys.stderr)
    fps, _ = frame_rate([probe(c, p) for c, p in videos.items()], args.fps)
    stamps = np.asarray(motion.stamps_ns, dtype=float) * 1e-9
    bad, _, apart = off_grid(stamps, fps)
    if bad:
        # another recording or rate: matched to the nearest frame, its avatar stood elsewhere
        raise ProcessBagError(
            f'--poses {args.poses}: {apart}{bad} of {len(stamps)} fall between the {fps:g} Hz '
            f'frames of {args.input} (frame k at k / fps s): a CSV of another recording, or made '
            'with another --fps (pass that --fps here)')
    out = {}
    for stamp, pose in zip(motion.stamps_ns, motion.poses):
        if np.all(np.isfinite(pose)):
            out[int(round(stamp * 1e-9 * fps))] = pose
    return model, out


def _outline(cell, mask, colour=(0, 200, 0)):
    import cv2

    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_NONE)
    cv2.drawContours(cell, contours, -1, colour, 1)
    return cell


def _blank(text: str) -> np.ndarray:
    """Return a grey cell that says why it is empty."""
    import cv2

    cell = np.full((CELL[1], CELL[0], 3), 96, np.uint8)
    cv2.putText(cell, text, (8, CELL[1] // 2), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255),
                1, cv2.LINE_AA)
    return cell


def _figure(path, pick, images, masks, grid, rig, work, best, poses):
    """
    One block per frame: rows are cameras; image, KDE, baseline, [avatar, residual].

    A frame the poses lack gets blank avatar and residual cells: a residual against no avatar
    would paint the whole silhouette as unexplained.
    """
    import cv2
    from silpose_ros.core.raster import render_pose
    from silpose_ros.core.residual import residual_image
    from silpose_ros.pipeline.silhouette_quality import KDE

    titles = ['camera image', 'KDE model', best]
    if poses is not None:
        titles += ['fitted avatar', 'residual: red KDE, blue avatar']
    blocks = []
    for k in pick:
        per_cam = masks[k]
        inside = {m: [grid.inside(c, s[m]) for c, s in enumerate(per_cam)] for m in (KDE, best)}
        rendered = None
        if poses is not None and k in poses[1]:
            rendered = render_pose(work, poses[0], poses[1][k])
        rows = []
        for c, cam in enumerate(work):
            img = cv2.resize(rig[c].rectify(images[c][k]), (cam.width, cam.height),
                             interpolation=cv2.INTER_AREA)  # where the silhouettes are
            cells = [img]
            for m in (KDE, best):
                others = np.logical_and.reduce([s for j, s in enumerate(inside[m]) if j != c])
                sil = np.repeat((per_cam[c][m].astype(np.uint8) * 255)[:, :, None], 3, axis=2)
                cells.append(_outline(sil, grid.project(c, others)))
            if poses is not None and rendered is None:
                cells += [_blank('no row in --poses')] * 2
            elif poses is not None:
                av = rendered[c]
                over = img.copy()
                over[av] = (0.45 * over[av] + 0.55 * np.array([255, 140, 0])).astype(np.uint8)
                cells += [over, residual_image(per_cam[c][KDE], av)]
            row = [cv2.resize(x, CELL, interpolation=cv2.INTER_NEAREST) for x in cells]
            for colour, width in (((0, 0, 0), 3), ((255, 255, 255), 1)):  # which camera's row
                cv2.putText(row[0], rig[c].name, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5,
                            colour, width, cv2.LINE_AA)
            rows.append(np.concatenate(row, axis=1))
        head = np.full((26, rows[0].shape[1], 3), 255, np.uint8)
        for i, t in enumerate(titles):
            text = f'frame {k}: {t}' if i == 0 else t
            scale = 0.5  # smaller where the text would run into the next column
            while cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)[0][0] > CELL[0] - 10:
                scale -= 0.05
            cv2.putText(head, text, (i * CELL[0] + 6, 18), cv2.FONT_HERSHEY_SIMPLEX, scale,
                        (0, 0, 0), 1, cv2.LINE_AA)
        blocks.append(np.concatenate([head] + rows, axis=0))
    fig = np.concatenate(blocks, axis=0)
    if not cv2.imwrite(str(path), cv2.cvtColor(fig, cv2.COLOR_RGB2BGR)):
        raise ProcessBagError(f'--figure {path}: cannot write a PNG there')


def main(argv=None) -> int:
    from silpose_ros.cli import standalone

    return standalone(PROG, __doc__, add_arguments, run, argv)


if __name__ == '__main__':
    sys.exit(main())
