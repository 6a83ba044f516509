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
``silpose process-video``: ``silpose process-bag`` on one video file per camera.

The same parameters, stages, outputs, progress, ``--resume`` and exit codes as process-bag
(:mod:`silpose_ros.offline.batch` runs both); only the source of sets differs
(:mod:`silpose_ros.offline.video_reader`). INPUT is a folder with ``<camera>.<ext>`` or
``<camera>/video.<ext>`` per rig camera; ``--video CAM=FILE`` names a file instead. Set ``k``
pairs frame ``k + offset`` of every camera (``--offset CAM=N``) and is stamped
``--start-time + k / fps`` (the files' rate, or ``--fps``).

Background (one of): ``--background-video`` (a separate empty-room video per camera, ``CAM=FILE``
or a folder; ``INPUT/<camera>/background.<ext>`` is taken by itself), ``--background-range
START:END`` (sets START..END-1 of the recording, not estimated), ``--background-dir`` (files), else
the first ``--background-sets`` sets of the recording. ``--write-images BAG`` also writes the
frames as a camera bag for ``silpose play`` (and a learnt background video as
``BAG.background.npz``, camera_sync's ``background_dir``).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import sys
import time

from silpose_ros.offline.batch import finish, process_sets
from silpose_ros.offline.dispatch import prepare_workers
from silpose_ros.offline.export import check_exports
from silpose_ros.offline.fit_body import add_run_fit_arguments
from silpose_ros.offline.options import (
    add_estimation_options,
    add_force_background,
    add_output_options,
    add_progress_options,
    add_run_options,
)
from silpose_ros.offline.output import output_topics
from silpose_ros.offline.output_checks import (
    check_fit_outputs,
    check_output_location,
    check_side_outputs,
)
from silpose_ros.offline.processor import decode_item, ProcessorSpec
from silpose_ros.offline.reader import learn_background_from
from silpose_ros.offline.settings import (
    DEFAULT_BACKGROUND_SETS,
    load_cameras,
    parse_range,
    ProcessBagError,
    range_past_end,
    resolve_settings,
)
from silpose_ros.offline.signals import SignalGuard
from silpose_ros.offline.video_background import (
    learn_median,
    load_masks,
    parse_median,
    plates_of,
    RoiReader,
)
from silpose_ros.offline.video_reader import (
    check_size,
    find_videos,
    FIT_SIZES,
    frame_rate,
    parse_pairs,
    probe,
    VideoSetReader,
)


PROG = 'silpose process-video'
STORE = 'ROS2_JAZZY'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        'input', metavar='INPUT',
        help='folder with one video per rig camera: <camera>.<ext> or <camera>/video.<ext> '
        "(anything OpenCV's FFmpeg backend decodes); '-' when --video names every camera",
    )
    parser.add_argument(
        'output', metavar='OUTPUT',
        help='rosbag2 directory to write (must not exist; see --overwrite, --resume)',
    )
    vid = parser.add_argument_group('videos')
    vid.add_argument('--video', metavar='CAM=FILE', action='append', default=[],
                     help="a camera's video (repeatable; wins over INPUT's)")
    vid.add_argument('--offset', metavar='CAM=N', action='append', default=[],
                     help="set k takes frame k + N of CAM's video (default 0; repeatable)")
    vid.add_argument('--fps', type=float,
                     help="frame rate (default: the files', which must agree)")
    vid.add_argument('--start-time', type=float, default=0.0, metavar='SECONDS',
                     help='stamp of set 0 (default 0); set k is stamped START + k / fps')
    vid.add_argument('--frames', type=int, metavar='N',
                     help='read only the first N sets of the recording (default: all)')
    vid.add_argument('--fit-size', choices=FIT_SIZES,
                     help="a video whose size is not its calibration's: pad (or crop) at the "
                     'right and bottom, or scale to it (default: refuse, naming both sizes)')
    vid.add_argument('--write-images', metavar='BAG',
                     help='also write the frames as <camera>/image_raw to a camera bag, for '
                     'silpose play; a background video goes to BAG.background.npz')
    vid.add_argument('--image-format', choices=('raw', 'jpeg'), default='raw',
                     help='--write-images as sensor_msgs/Image (what camera_sync subscribes; '
                     'default) or CompressedImage jpeg (smaller; process-bag reads it)')
    add_run_options(parser)
    bg = parser.add_argument_group('background (one of)')
    bg.add_argument('--background-video', metavar='CAM=FILE|DIR', action='append', default=[],
                    help='a separate video of the empty room per camera: CAM=FILE pairs, or a '
                    'folder with <camera>.<ext> or <camera>/background.<ext> (default: '
                    'INPUT/<camera>/background.<ext> when every camera has one)')
    bg.add_argument('--background-sets', type=int, metavar='N',
                    help='learn from the first N frames of the background videos, or, without '
                    'them, the first N sets of the recording (not estimated); default: '
                    "camera_sync's background_frames from --params, else "
                    f'{DEFAULT_BACKGROUND_SETS}')
    bg.add_argument('--background-range', metavar='START:END',
                    help='learn from sets START..END-1 of the recording (frame indices; not '
                    'estimated)')
    bg.add_argument('--background-dir', metavar='DIR',
                    help="load backgrounds (camera_sync's background_dir layouts)")
    bg.add_argument('--background-median', metavar='START:END[:STEP]',
                    help='no empty room: a plate from the per-pixel median of every STEP-th set '
                    'of START..END-1 of the recording, where the person moves; those sets are '
                    'estimated too, and where the person stays put the plate holds them')
    bg.add_argument('--roi', metavar='FILE',
                    help='regions of interest per camera (YAML: camera: {keep: [...], exclude: '
                    '[...]} of rect: [x0, y0, x1, y1] or polygon: [[x, y], ...]); outside them '
                    'nothing is foreground')
    add_force_background(parser)
    add_estimation_options(parser)
    add_output_options(parser)
    add_run_fit_arguments(parser)
    add_progress_options(parser)


def run(args) -> int:
    with SignalGuard() as guard:
        try:
            return _run(args, guard)
        except ProcessBagError as exc:
            print(f'{PROG}: error: {exc}', file=sys.stderr)
            return 1
        except KeyboardInterrupt as exc:
            print(f'{PROG}: interrupted ({exc or "SIGINT"}) before any frame was written',
                  file=sys.stderr)
            return 130


def _say(text: str) -> None:
    print(f'{PROG}: {text}', file=sys.stderr)


def _frame_range(text: str | None) -> tuple[int, int] | None:
    if text is None:
        return None
    a, b = parse_range(text, frames=True)
    if b - a < 2:
        raise ProcessBagError(f'--background-range {text} holds one set; the background needs '
                              'at least 2')
    return a, b


def _check_lengths(videos, frames_range, range_text) -> None:
    """
    Refuse offsets and a --background-range the videos' frame counts leave no frames for.

    Before any decoding: found later they cost a whole pass over the videos, or an empty output.
    A container that gives no frame count is found out by the reading, as before.
    """
    if any(v.frames <= 0 for v in videos):
        return
    reader = VideoSetReader(videos, 1.0)
    first = reader.first
    offsets = ' '.join(f'--offset {v.camera}={v.offset}' for v in videos if v.offset)
    for v in videos:
        if first + v.offset >= v.frames:
            raise ProcessBagError(
                f'{offsets} leaves camera {v.camera} no frame to estimate: set {first}, the '
                f'first, would take its frame {first + v.offset}, and {v.path} has {v.frames} '
                'frames'
            )
    total = reader.count()
    if frames_range and frames_range[0] > first + total - 2:
        raise range_past_end(
            '--background-range', range_text, f'the recording has {total} frames',
            "the containers' frame counts: " + ', '.join(
                f'{v.camera} {v.frames}' + (f' from frame {v.offset}' if v.offset else '')
                for v in videos))


def _check_frames_left(videos, frames, frames_range, range_text) -> None:
    """Refuse a --frames whose sets all lie in --background-range: nothing would be estimated."""
    if frames is None or not frames_range:
        return
    first = VideoSetReader(videos, 1.0).first
    a, b = frames_range
    if a <= first and first + frames <= b:
        raise ProcessBagError(
            f'--frames {frames} reads sets {first}..{first + frames - 1}, all in '
            f'--background-range {range_text}, which are learnt, not estimated: nothing would '
            f'be estimated; give --frames {b - first + 1} or more'
        )


def _videos(args, rig, inp: Path | None, pairs, offsets, role):
    files = find_videos(inp, rig.names, pairs, role, rig.source,
                        '--video' if role == 'video' else '--background-video')
    videos, notes = [], []
    for cam in rig:
        v = probe(cam.name, files[cam.name])
        v.offset = offsets.get(cam.name, 0)
        note = check_size(v, cam, args.fit_size)
        if note:
            notes.append(note)
        videos.append(v)
    return videos, notes


def _background_videos(args, rig, inp):
    """Return the --background-video pairs, a folder, or INPUT's <camera>/background.<ext>."""
    values = list(args.background_video)
    if len(values) == 1 and '=' not in values[0]:
        return {}, Path(values[0])
    if values:
        return parse_pairs(values, '--background-video'), None
    if inp is not None and all(
        any(p.stem == 'background' for p in (inp / c).glob('background.*')) for c in rig.names
    ):
        return {}, inp
    return None, None


def _run(args, guard) -> int:
    from silpose_ros.core.avatar import AvatarError, AvatarModel

    t_start = time.monotonic()
    range_text = args.background_range
    frames_range = _frame_range(range_text)
    bg_pairs = None
    chosen = [o for o in ('background_video', 'background_range', 'background_dir',
                          'background_median') if getattr(args, o)]
    if len(chosen) > 1:
        raise ProcessBagError('give only one of --background-video, --background-range, '
                              '--background-dir, --background-median')
    median = parse_median(args.background_median) if args.background_median else None
    args.background_range = None  # frames here, not seconds: handled below
    settings, notes = resolve_settings(args)
    for n in notes:
        _say(f'note: {n}')
    inp = None if args.input == '-' else Path(args.input)
    out = Path(args.output)
    if inp is not None and not inp.is_dir():
        raise ProcessBagError(
            f'INPUT {inp} is not a folder' + (' (it does not exist)' if not inp.exists() else
                                              '; name the videos with --video CAM=FILE')
        )
    if args.overwrite and args.resume:
        raise ProcessBagError('--overwrite and --resume exclude each other')
    rig = load_cameras(settings.rig_file, settings.cameras, settings.cameras_from,
                       settings.rig_from, prog=PROG)
    pairs = parse_pairs(args.video, '--video')
    offsets = {}
    for cam, n in parse_pairs(args.offset, '--offset').items():
        try:
            offsets[cam] = int(n)
        except ValueError:
            raise ProcessBagError(f'--offset {cam}={n}: N must be an integer') from None
    bad = sorted(set(offsets) - set(rig.names))
    if bad:
        raise ProcessBagError(f'--offset names camera(s) {", ".join(bad)} not in the rig')
    videos, size_notes = _videos(args, rig, inp, pairs, offsets, 'video')
    for v in videos:
        check_output_location(v.path, out)
        check_side_outputs(args, v.path, out)
    if inp is not None:
        check_output_location(inp, out)
        check_side_outputs(args, inp, out)
    for where in [inp] * bool(inp) + [v.path for v in videos]:
        check_fit_outputs(args, where, out)
    for where in [inp] * bool(inp) + [v.path for v in videos]:
        args.export_targets = check_exports(args.export, where, out,
                                            args.overwrite or args.resume)
    if out.exists() and not (args.overwrite or args.resume):
        raise ProcessBagError(
            f'{out} exists already; pass --overwrite to replace it or --resume to continue it'
        )
    for n in size_notes:
        _say(f'note: {n}')
    if args.frames is not None and args.frames < 1:
        raise ProcessBagError(f'--frames must be >= 1, got {args.frames}')
    _check_lengths(videos, frames_range, range_text)
    _check_frames_left(videos, args.frames, frames_range, range_text)
    fps, fps_note = frame_rate(videos, args.fps)
    start_ns = int(round(args.start_time * 1e9))
    if start_ns < 0:
        raise ProcessBagError(f'--start-time must be >= 0, got {args.start_time}')
    _say(f'{len(videos)} videos, {fps_note}, set k stamped {args.start_time:g} s + k / fps'
         + ''.join(f'; {v.camera} offset {v.offset}' for v in videos if v.offset))
    if not settings.background_dir and not frames_range and not median:
        bg_pairs, bg_folder = _background_videos(args, rig, inp)
    masks = load_masks(args.roi, rig) if args.roi else None
    jobs = prepare_workers(args, settings.mode, _say)
    try:
        model = AvatarModel.load(settings.avatar_file, height=settings.body_height)
    except AvatarError as exc:
        raise ProcessBagError(f'avatar: {exc}') from None

    t_bg = time.monotonic()
    decode = lambda mt, item: decode_item(None, mt, item)  # noqa: E731
    bg_videos = plates = None
    if median:
        models, plates, bg_note = learn_median(
            settings, rig, VideoSetReader(videos, fps, start_ns), median,
            masks or [None] * len(rig),
            lambda sets, what: learn_background_from(settings, rig, sets, decode, what, None,
                                                     VideoSetReader(videos, fps, start_ns)))
        bg_stamps = set()
    elif bg_pairs is not None:
        bg_videos, bg_size_notes = _videos(args, rig, bg_folder, bg_pairs, {}, 'background')
        for n in bg_size_notes:
            _say(f'note: background {n}')
        bg_reader = VideoSetReader(bg_videos, fps, 0, limit=settings.background_sets)
        what = (f'the first {settings.background_sets} frames of the background videos '
                f'({", ".join(f"{v.camera}/{v.path.name}" for v in bg_videos)})')
        models, _, bg_note = learn_background_from(
            settings, rig, bg_reader.sets, decode, what, settings.background_sets, bg_reader)
        bg_stamps = set()
    else:
        bg_reader = VideoSetReader(videos, fps, start_ns)
        if frames_range:
            a, b = frames_range
            what = f'sets {a}..{b - 1} of the recording'

            def sets():
                for s in bg_reader.sets():
                    if s.index >= b:
                        break
                    if s.index >= a:
                        yield s
            limit = None
        else:
            what = f'the first {settings.background_sets} sets of the recording'
            sets, limit = bg_reader.sets, settings.background_sets
        models, bg_stamps, bg_note = learn_background_from(
            settings, rig, sets, decode, what, limit, bg_reader)
    bg_seconds = time.monotonic() - t_bg
    _say(f'background {bg_note} ({bg_seconds:.1f} s)')
    if masks is not None:
        plates = plates or plates_of(models, rig)
        _say(f'--roi {args.roi}: the background plate is put in every frame outside each '
             "camera's keep regions and inside its exclude regions")

    def read(skip=frozenset(), limit=args.frames, degraded=True):
        # degraded: a camera whose video ends is left out of the later sets (min_cameras)
        reader = VideoSetReader(videos, fps, start_ns, skip=skip, limit=limit,
                                min_cameras=settings.min_cameras if degraded else None)
        return reader if masks is None else RoiReader(reader, masks, plates)

    spec = ProcessorSpec(
        settings.rig_file, rig.names, settings.resolution, settings.background_scale,
        settings.avatar_file, settings.body_height, settings.estimator_config(), models, STORE,
        None if jobs == 1 else max(1, (os.cpu_count() or 1) // jobs),
        settings.workers if jobs == 1 else 1, args.silhouettes, args.residual_images,
        min_cameras=settings.min_cameras,
    )
    body_fit = None
    if args.fit_body:
        model, body_fit = _fit_body(args, settings, rig, model, models, bg_stamps, read,
                                    inp or videos[0].path, out)
        spec.avatar_file, spec.body_height = body_fit['avatar_file'], None
    source = VideoSource(inp or videos[0].path.parent, args.storage or 'sqlite3')
    images = None
    if args.write_images:
        from silpose_ros.offline.video_images import ImageBag

        images = ImageBag(Path(args.write_images), rig, settings, args, [inp] if inp else
                          [v.path for v in videos], out, prog=PROG)
        if bg_videos is not None:
            images.write_background(bg_videos, fps, settings.background_sets)

    def make_reader(done):
        skip = set() if images else set(done) | set(bg_stamps)
        reader = read(skip)
        return images.tap(reader) if images else reader

    topics = output_topics(rig, settings, args.silhouettes, args.residual_images)
    probe_reader = VideoSetReader(videos, fps, start_ns, limit=args.frames,
                                  min_cameras=settings.min_cameras)
    try:
        summary = process_sets(
            args, guard, settings, rig, model, source, make_reader, spec, topics,
            (bg_stamps, bg_note, bg_seconds), inp or videos[0].path, out, jobs, t_start,
            probe_reader.count(), prog=PROG,
        )
    finally:
        if images:
            images.close()
    if body_fit is not None:
        summary['body_fit'] = body_fit
    summary['videos'] = {v.camera: {'file': str(v.path), 'size': [v.width, v.height],
                                    'offset': v.offset, 'fit': v.fit} for v in videos}
    summary['fps'] = fps
    summary['start_time_s'] = args.start_time
    if size_notes:
        summary['size_notes'] = size_notes
    if images:
        summary['images_bag'] = images.describe()
    return finish(args, summary, PROG)


class _Except:
    """The stamps to skip: all but ``pick`` (None: all)."""

    def __init__(self, pick, skip):
        self.pick, self.skip = pick, skip

    def __contains__(self, stamp) -> bool:
        return stamp in self.skip or self.pick is None or stamp not in self.pick


def _fit_body(args, settings, rig, model, backgrounds, bg_stamps, read, inp, out):
    """``--fit-body``: the fit of process-bag and fit-body, on the sets of the videos."""
    from silpose_ros.offline.fit_body import fit_for_output, fit_from_sets

    def candidates(pick):
        for s in read(_Except(pick, bg_stamps), degraded=False).sets():  # whole sets
            if s.stamp not in bg_stamps:
                yield s

    return fit_for_output(args, out, inp, lambda: fit_from_sets(
        settings, rig, model, backgrounds, candidates,
        lambda mt, item: decode_item(None, mt, item), args.fit_sets, args.fit_rounds,
        say=lambda t: None if args.quiet else print(t, file=sys.stderr), prog=PROG), PROG)


class VideoSource:
    """What the shared run needs of its input: a path, the default output format, warnings."""

    def __init__(self, path: Path, storage: str):
        self.path, self.storage, self.warnings = path, storage, []


def main(argv=None) -> int:
    from silpose_ros.cli import standalone

    return standalone('process_video', __doc__, add_arguments, run, argv)


if __name__ == '__main__':
    sys.exit(main())
