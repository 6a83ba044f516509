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
``silpose process-bag``: estimate poses for a whole rosbag2 recording offline, without a ROS graph.

Pipeline per synchronised image set, the same stages the live nodes run (``offline.processor``):
  decode (``bag.image_to_array`` / ``compressed_to_array``, i.e. ``images.decode_image``) ->
  ``pipeline.silhouettes.SilhouetteStage`` (background subtraction, rectification, downscaling:
  camera_sync's per-set step) -> ``pipeline.estimation.EstimationStage`` (the estimator node's).
Sets are formed by
``pipeline.sets.ApproximateTimeSynchronizer`` with camera_sync's ``slop`` and ``queue_size``, fed
in the bag's log-time order (the order a live subscription sees). Raw images with an unsupported
encoding or a size that differs from the calibration are refused before synchronisation, as
camera_sync refuses them. A set without a camera's usable image (none of that instant, refused,
undecodable, or no topic for the camera) is estimated from the others when ``min_cameras``
remain (degraded, the missing cameras named), else skipped as ``too_few_cameras``.

Background: the first ``--background-sets`` synchronised sets (default: camera_sync's
``background_frames`` when a parameter file sets it, else 10) are taken as the empty scene and not
estimated; or the sets stamped within ``--background-range START:END`` (seconds after the bag's
first message); or ``--background-dir`` (camera_sync's ``background_dir`` layouts). Estimation is
deterministic: every set uses the configured seed, so results do not depend on ``--jobs`` (single
mode) and a resumed run writes what an uninterrupted one would (tracking continues from the last
pose in OUTPUT).

Parameters: ``--params`` takes the nodes' own files (``config/camera_sync.yaml``,
``config/estimator.yaml``, the ``config/preset_*.yaml`` presets); their ``camera_sync`` and
``estimator`` sections are read and live-only keys (queues, timers, QoS) ignored. They are read,
checked and turned into the core's configurations by the one schema the nodes declare their
parameters from (:mod:`silpose_ros.pipeline.params`), so a file gives the same estimates here as in
the nodes, and a key that is no parameter of its node is reported by name. Without a file the
nodes' defaults apply, including ``mode: tracking`` and ``restarts: 12``; options such as
``--mode`` and ``--nover`` override the files.

Output (a new rosbag2, Jazzy definitions and type hashes), every message with log time = the set's
stamp and, where the type has a header, header.stamp = the set's stamp:
  /joint_states                sensor_msgs/JointState (the avatar's joint names, rad / m; frame_id
  world_frame) /estimator/residual          std_msgs/Float64 (silhouette residual, 1 - IoU)
  /estimator/keypoints         visualization_msgs/MarkerArray, the estimator node's layout (a
  sphere per
                               keypoint, ns = its name; a LINE_LIST ns 'skeleton'), in world_frame
  /estimator/residual_image    sensor_msgs/Image rgb8, cameras side by side (--residual-images)
  /silhouettes/<camera>        sensor_msgs/Image mono8 0/255 at the working resolution, frame_id
  the camera's
                               optical frame (--silhouettes; also for sets without a person)
A set without a person (fewer than two cameras with a silhouette) is skipped; in tracking mode the
next set then starts from the silhouettes alone, as in the node.

Interruption: SIGINT/SIGTERM finish the frames already being computed, write them and close the bag
(exit 130). The writer flushes only between frames (every second), so a SIGKILL loses at most the
last second; an MCAP output then needs ``bag.repair`` (``--resume`` does it). ``--resume`` keeps
every complete frame of OUTPUT, recomputes the rest and swaps the finished bag in (see ``Resume``).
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
from silpose_ros.offline.progress import Progress  # noqa: F401 - pb.Progress, for the tests
from silpose_ros.offline.reader import find_camera_topics, learn_background, SetReader
from silpose_ros.offline.settings import (
    DEFAULT_BACKGROUND_SETS,
    load_cameras,
    ProcessBagError,
    PROG,
    resolve_settings,
)
from silpose_ros.offline.signals import SignalGuard


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        'input', metavar='INPUT', help='rosbag2 directory, or a bare .db3 / .mcap file'
    )
    parser.add_argument(
        'output',
        metavar='OUTPUT',
        help='rosbag2 directory to write (must not exist; see --overwrite, --resume)',
    )
    add_run_options(parser)
    bg = parser.add_argument_group('background (one of)')
    bg.add_argument(
        '--background-sets',
        type=int,
        metavar='N',
        help='learn from the first N synchronised sets, which must show the empty scene '
        '(default: '
        f"camera_sync's background_frames from --params, else {DEFAULT_BACKGROUND_SETS}); these "
        'sets are not estimated',
    )
    bg.add_argument(
        '--background-range',
        metavar='START:END',
        help="learn from the sets stamped START..END seconds after the bag's first message",
    )
    bg.add_argument(
        '--background-dir',
        metavar='DIR',
        help="load backgrounds (camera_sync's background_dir "
        'layouts: DIR/<camera>/*.png, DIR/<camera>.npz, or one .npz)',
    )
    add_force_background(parser)
    add_estimation_options(parser)
    add_output_options(parser)
    add_run_fit_arguments(parser)
    add_progress_options(parser)


def _err(text: str) -> None:
    print(f'{PROG}: error: {text}', file=sys.stderr)


def run(args) -> int:
    with SignalGuard() as guard:
        try:
            return _run(args, guard)
        except ProcessBagError as exc:
            _err(str(exc))
            return 1
        except KeyboardInterrupt as exc:
            print(
                f'{PROG}: interrupted ({exc or "SIGINT"}) before any frame was written',
                file=sys.stderr,
            )
            return 130


def _run(args, guard) -> int:
    from silpose_ros.bag import BagError, open_reader
    from silpose_ros.core.avatar import AvatarError, AvatarModel

    t_start = time.monotonic()
    settings, notes = resolve_settings(args)
    for n in notes:
        print(f'{PROG}: note: {n}', file=sys.stderr)
    inp, out = Path(args.input), Path(args.output)
    if args.overwrite and args.resume:
        raise ProcessBagError('--overwrite and --resume exclude each other')
    check_output_location(inp, out)
    check_side_outputs(args, inp, out)
    check_fit_outputs(args, inp, out)
    args.export_targets = check_exports(args.export, inp, out, args.overwrite or args.resume)
    if out.exists() and not (args.overwrite or args.resume):
        raise ProcessBagError(
            f'{out} exists already; pass --overwrite to replace it or --resume to continue it'
        )
    jobs = prepare_workers(args, settings.mode, lambda t: print(f'{PROG}: {t}', file=sys.stderr))
    rig = load_cameras(settings.rig_file, settings.cameras, settings.cameras_from,
                       settings.rig_from, prog=PROG)
    try:
        model = AvatarModel.load(settings.avatar_file, height=settings.body_height)
    except AvatarError as exc:
        raise ProcessBagError(f'avatar: {exc}') from None
    try:
        bag = open_reader(inp)
    except FileNotFoundError as exc:
        raise ProcessBagError(str(exc)) from None
    except BagError as exc:  # its advice to run silpose repair says that repair makes a copy
        raise ProcessBagError(f'cannot read the input: {exc}') from None
    with bag:
        return _process(args, guard, settings, rig, model, bag, inp, out, jobs, t_start)


def _process(args, guard, settings, rig, model, bag, inp, out, jobs, t_start) -> int:
    for w in bag.warnings:
        print(f'{PROG}: warning: input: {w}', file=sys.stderr)
    ctopics = find_camera_topics(bag, rig.names, settings.image_topic, settings.min_cameras)
    lacking = [c for c in rig.names if c not in {ct.camera for ct in ctopics}]
    if lacking:
        print(f'{PROG}: warning: input: no image topic for {", ".join(lacking)}: every set is '
              f'estimated from the other {len(ctopics)} cameras (min_cameras '
              f'{settings.min_cameras})', file=sys.stderr)
    config = settings.estimator_config()
    spec = ProcessorSpec(
        settings.rig_file,
        rig.names,
        settings.resolution,
        settings.background_scale,
        settings.avatar_file,
        settings.body_height,
        config,
        [],
        bag.store_name.name,
        None if jobs == 1 else max(1, (os.cpu_count() or 1) // jobs),
        settings.workers if jobs == 1 else 1,
        args.silhouettes,
        args.residual_images,
        min_cameras=settings.min_cameras,
    )
    t_bg = time.monotonic()
    models, bg_stamps, bg_note = learn_background(
        settings, bag, ctopics, rig, lambda mt, item: decode_item(bag.typestore, mt, item)
    )
    bg_seconds = time.monotonic() - t_bg
    print(f'{PROG}: background {bg_note} ({bg_seconds:.1f} s)', file=sys.stderr)
    spec.backgrounds = models
    body_fit = None
    if args.fit_body:
        model, body_fit = _fit_body(args, settings, bag, rig, model, models, bg_stamps, inp, out)
        spec.avatar_file, spec.body_height = body_fit['avatar_file'], None

    topics = output_topics(rig, settings, args.silhouettes, args.residual_images)
    upper = min(
        (ct.count for ct in ctopics), default=0
    )  # sets cannot outnumber the sparsest camera's images
    summary = process_sets(
        args, guard, settings, rig, model, bag,
        lambda done: SetReader(bag, ctopics, rig, settings.slop, settings.queue_size,
                               keep='bytes' if jobs > 1 or args.cluster else 'msg',
                               min_cameras=settings.min_cameras),
        spec, topics, (bg_stamps, bg_note, bg_seconds), inp, out, jobs, t_start, upper,
    )
    if body_fit is not None:
        summary['body_fit'] = body_fit
    return finish(args, summary)


def _fit_body(args, settings, bag, rig, model, backgrounds, bg_stamps, inp: Path, out: Path):
    """Fit the body on the recording (``silpose fit-body``'s fit), write it beside OUTPUT."""
    from silpose_ros.offline.fit_body import fit_for_output, fit_from_bag

    return fit_for_output(args, out, inp, lambda: fit_from_bag(
        settings, bag, rig, model, backgrounds, bg_stamps, args.fit_sets, None, args.fit_rounds,
        say=lambda t: print(t, file=sys.stderr) if not args.quiet else None, prog=PROG,
    ), PROG)


def main(argv=None) -> int:
    from silpose_ros.cli import standalone

    return standalone('process_bag', __doc__, add_arguments, run, argv)


if __name__ == '__main__':
    sys.exit(main())
