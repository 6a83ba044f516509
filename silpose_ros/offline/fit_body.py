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
``silpose fit-body``: fit the avatar's shape to the person in a rosbag2 recording.

The background is learnt as ``process-bag`` learns it; then ``--sets N`` sets spread evenly over
the rest of the recording (or over ``--range START:END`` seconds) are cut into silhouettes and
handed to :func:`silpose_ros.core.body_fit.fit_body`. The fitted avatar is written as an avatar
file (``-o person.yaml``) and its URDF beside it (``person.urdf``).
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys
import time

import numpy as np
from silpose_ros.core.body_fit_config import MIN_SETS  # the helps' number, without numba
from silpose_ros.offline.options import add_force_background
from silpose_ros.offline.settings import ProcessBagError
from silpose_ros.pipeline.presets import PARAMS_HELP

PROG = 'silpose fit-body'
DEFAULT_SETS = 10


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the command's options."""
    parser.add_argument('input', metavar='INPUT', help='rosbag2 directory, or a .db3 / .mcap file')
    parser.add_argument('-o', '--output', metavar='FILE', required=True,
                        help='avatar file to write (person.yaml); the URDF goes beside it')
    parser.add_argument('--params', metavar='FILE', action='append', default=[],
                        help='ROS 2 parameter file(s) with camera_sync: and/or estimator: '
                             f'sections as for process-bag, {PARAMS_HELP}')
    parser.add_argument('--allow-unknown-params', action='store_true',
                        help='go on when a node section of --params has a key that is no '
                             'parameter of its node (default: refuse it)')
    parser.add_argument('--cameras', nargs='+', metavar='CAM', help='cameras to use, in order')
    parser.add_argument('--resolution', help='working resolution of the fit, e.g. 320x240')
    add_fit_arguments(parser)
    bg = parser.add_argument_group('background (one of; as for process-bag)')
    bg.add_argument('--background-sets', type=int, metavar='N',
                    help='learn from the first N synchronised sets, which must show the empty '
                         "scene (default: camera_sync's background_frames from --params, else "
                         '10); the fit takes none of them')
    bg.add_argument('--background-range', metavar='START:END',
                    help="learn from the sets stamped START..END seconds after the bag's start")
    bg.add_argument('--background-dir', metavar='DIR',
                    help="load backgrounds (camera_sync's background_dir layouts: "
                         'DIR/<camera>/*.png, DIR/<camera>.npz, or one .npz)')
    # the empty-scene refusal names it: without it a recording with motion in its background
    # sets could not be fitted at all
    add_force_background(parser)
    parser.add_argument('--overwrite', action='store_true', help='replace an existing -o file')
    for name in ('mode', 'nover', 'nlimit', 'seed', 'restarts'):
        parser.set_defaults(**{name: None})


def add_fit_arguments(parser) -> None:
    """Add --sets, --range and --fit-rounds (shared with ``process-bag --fit-body``)."""
    g = parser.add_mutually_exclusive_group()
    g.add_argument('--sets', type=int, metavar='N', default=None,
                   help=f'fit on N sets spread over the recording (at least {MIN_SETS}, default '
                        f'{DEFAULT_SETS})')
    g.add_argument('--range', dest='fit_range', metavar='START:END',
                   help="fit on the sets stamped START..END s after the bag's start")
    parser.add_argument('--fit-rounds', type=int, default=2, metavar='N',
                        help='shape rounds after the height scan (default 2)')


def add_run_fit_arguments(parser) -> None:
    """Add ``--fit-body``, ``--fit-sets`` and ``--fit-rounds`` (process-bag, process-video)."""
    fit = parser.add_argument_group('body fit (silpose fit-body, first)')
    fit.add_argument(
        '--fit-body', action='store_true',
        help="fit the avatar's shape on the recording first (as silpose fit-body does), estimate "
        'every set with the fitted body and write it beside OUTPUT as OUTPUT.avatar.yaml and '
        'OUTPUT.avatar.urdf')
    fit.add_argument('--fit-sets', type=int, default=None, metavar='N',
                     help=f'fit on N sets spread over the recording (at least {MIN_SETS}, '
                          f'default {DEFAULT_SETS})')
    fit.add_argument('--fit-rounds', type=int, default=2, metavar='N',
                     help='shape rounds of the fit after its height scan (default 2)')


def check_fit_arguments(args) -> None:
    """Refuse, before any work, a bad --range, --sets or --fit-rounds (the fit's own names)."""
    from silpose_ros.offline.settings import parse_range

    if getattr(args, 'fit_range', None):
        parse_range(args.fit_range, '--range')
    if getattr(args, 'sets', None) is not None and args.sets < MIN_SETS:
        raise ProcessBagError(f'--sets must be >= {MIN_SETS}, got {args.sets}')
    if args.fit_rounds < 1:
        raise ProcessBagError(f'--fit-rounds must be >= 1, got {args.fit_rounds}')


def fit_from_bag(settings, bag, rig, model, backgrounds, skip_stamps, sets=None,
                 fit_range=None, rounds=2, say=print, prog=PROG):
    """
    Fit ``model`` to the recording; return the :class:`BodyFitResult`.

    Raises ProcessBagError for a recording too short, too few sets with a person or a person only
    partly in view.
    """
    from silpose_ros.offline.processor import decode_item
    from silpose_ros.offline.reader import find_camera_topics, SetReader
    from silpose_ros.offline.settings import parse_range

    ctopics = find_camera_topics(bag, rig.names, settings.image_topic)
    lo = hi = None
    if fit_range:
        a, b = parse_range(fit_range, '--range')
        lo, hi = int(a * 1e9), int(b * 1e9)

    def candidates(pick):
        reader = SetReader(bag, ctopics, rig, settings.slop, settings.queue_size, keep='msg')
        for s in reader.sets():
            rel = s.stamp - bag.start_ns
            if s.stamp in skip_stamps or (lo is not None and not lo <= rel <= hi):
                continue
            yield s

    where = (f'in the range {fit_range} (the bag spans {bag.duration_ns * 1e-9:.2f} s)'
             if fit_range else 'after the background sets')
    return fit_from_sets(settings, rig, model, backgrounds, candidates,
                         lambda mt, item: decode_item(bag.typestore, mt, item), sets, rounds,
                         where, say, prog)


def fit_from_sets(settings, rig, model, backgrounds, candidates, decode, sets=None, rounds=2,
                  where='after the background sets', say=print, prog=PROG):
    """
    Fit ``model`` on sets spread over ``candidates()`` (a bag's or videos'); the result.

    ``candidates(pick)`` yields the sets that may be taken (objects with ``stamp`` and ``items``),
    the same every call; ``pick`` is None when only the stamps are wanted (``items`` may then be
    None), else the stamps whose images are wanted. ``decode(msgtype, item)`` gives an image.
    ``prog`` starts every line ``say`` is given (the command the user ran).
    """
    from silpose_ros.core.body_fit import BodyFitConfig, BodyFitError, fit_body
    from silpose_ros.pipeline.body_fit_job import SetCollection
    from silpose_ros.pipeline.estimation import warm_kernels
    from silpose_ros.pipeline.silhouettes import SilhouetteStage

    fit = BodyFitConfig(rounds=rounds)
    want = DEFAULT_SETS if sets is None else int(sets)
    if want < fit.min_sets:
        raise ProcessBagError(f'--sets must be >= {fit.min_sets}, got {want}')
    stamps = [s.stamp for s in candidates(None)]
    if len(stamps) < fit.min_sets:
        raise ProcessBagError(
            f'recording too short for a body fit: {len(stamps)} synchronised sets {where}, need '
            f'at least {fit.min_sets}'
        )
    pick = {stamps[int(i)] for i in np.linspace(0, len(stamps) - 1, min(want, len(stamps)))}
    stage = SilhouetteStage(rig, settings.resolution, settings.background_params(),
                            settings.background_scale, threads=settings.workers)
    stage.use_models(backgrounds, 'learnt for the body fit')
    sets = SetCollection(rig.names)
    try:
        for s in candidates(pick):
            if s.stamp in pick:
                sets.add(stage.silhouettes([decode(mt, item) for mt, item in s.items]))
    finally:
        stage.close()
    why = sets.refusal(fit.min_sets, 'choose a --range where the whole body is seen')
    if why:
        raise ProcessBagError(why)
    sils = sets.sils
    say(f'{prog}: fitting the body on {len(sils)} sets at {settings.resolution[0]}x'
        f'{settings.resolution[1]}')
    warm_kernels(lambda text: say(f'{prog}: {text}'))
    try:
        return fit_body(rig, model, sils, settings.estimator_config(), fit,
                        progress=lambda text: say(f'{prog}: {text}'))
    except BodyFitError as exc:
        raise ProcessBagError(f'body fit refused: {exc}') from None


def fit_for_output(args, out: Path, inp, fit, prog: str):
    """
    ``--fit-body`` of process-bag and process-video: fit, write beside OUTPUT; (model, summary).

    ``fit()`` runs the fit and returns its result. With --resume an avatar file written by the
    interrupted run is reused, so every frame of OUTPUT has the same body.
    """
    from silpose_ros.core.avatar import AvatarError, AvatarModel
    from silpose_ros.offline.output_checks import fitted_body_path

    path = fitted_body_path(out)
    if args.resume and path.exists():
        try:
            fitted = AvatarModel.load(path)
        except AvatarError as exc:
            raise ProcessBagError(f'--resume: the fitted avatar {path}: {exc}') from None
        print(f'{prog}: resuming with the body fitted before, {path} (height '
              f'{fitted.height:.3f} m)', file=sys.stderr)
        return fitted, {'avatar_file': str(path), 'reused': True, 'height_m': fitted.height,
                        'shape': fitted.shape}
    t0 = time.monotonic()
    result = fit()
    yaml_path, urdf = write_body(result, path, inp)
    wall = time.monotonic() - t0  # the fit and the silhouettes of its sets
    shape = ', '.join(f'{k} {v:.3f}' for k, v in result.shape.items())
    print(f'{prog}: fitted body on {len(result.used)} sets ({wall:.1f} s): '
          f'summed residual {result.start_residual:.4f} -> {result.residual:.4f}; {shape}; wrote '
          f'{yaml_path} and {urdf}', file=sys.stderr)
    if result.at_bounds:
        print(f'{prog}: warning: at their bounds: {", ".join(result.at_bounds)}', file=sys.stderr)
    return result.model, {
        'avatar_file': str(yaml_path), 'urdf': str(urdf), 'reused': False,
        'sets': len(result.used), 'height_m': result.model.height, 'shape': result.shape,
        'start_residual': result.start_residual, 'residual': result.residual,
        'at_bounds': list(result.at_bounds), 'seconds': result.seconds, 'wall_seconds': wall,
    }


def write_body(result, path: Path, inp) -> tuple[Path, Path]:
    """Write the fitted avatar file and its URDF beside it; return both paths."""
    from silpose_ros.pipeline import body_fit_job

    return body_fit_job.write_body(result, path, f'fit-body on {inp}')


def run(args) -> int:
    try:
        return _run(args)
    except ProcessBagError as exc:
        print(f'{PROG}: error: {exc}', file=sys.stderr)
        return 1


def _run(args) -> int:
    from silpose_ros.bag import BagError, open_reader
    from silpose_ros.core.avatar import AvatarError, AvatarModel
    from silpose_ros.offline.processor import decode_item
    from silpose_ros.offline.reader import find_camera_topics, learn_background
    from silpose_ros.offline.settings import load_cameras, resolve_settings

    t0 = time.monotonic()
    out = Path(args.output)
    if out.suffix not in ('.yaml', '.yml'):
        raise ProcessBagError(f'-o {out}: the avatar file must end in .yaml')
    if out.exists() and not args.overwrite:
        raise ProcessBagError(f'{out} exists already; pass --overwrite to replace it')
    check_fit_arguments(args)
    settings, notes = resolve_settings(args)
    for n in notes:
        print(f'{PROG}: note: {n}', file=sys.stderr)
    rig = load_cameras(settings.rig_file, settings.cameras, settings.cameras_from,
                       settings.rig_from, prog=PROG)
    try:
        model = AvatarModel.load(settings.avatar_file, height=settings.body_height)
    except AvatarError as exc:
        raise ProcessBagError(f'avatar: {exc}') from None
    try:
        bag = open_reader(Path(args.input))
    except FileNotFoundError as exc:
        raise ProcessBagError(str(exc)) from None
    except BagError as exc:
        raise ProcessBagError(f'cannot read the input: {exc}') from None
    with bag:
        ctopics = find_camera_topics(bag, rig.names, settings.image_topic)
        models, bg_stamps, note = learn_background(
            settings, bag, ctopics, rig, lambda mt, item: decode_item(bag.typestore, mt, item))
        print(f'{PROG}: background {note}', file=sys.stderr)
        result = fit_from_bag(settings, bag, rig, model, models, bg_stamps, args.sets,
                              args.fit_range, args.fit_rounds,
                              say=lambda t: print(t, file=sys.stderr))
    yaml_path, urdf = write_body(result, out, args.input)
    print(f'{PROG}: summed residual {result.start_residual:.4f} -> {result.residual:.4f} '
          f'({result.seconds:.1f} s fit, {time.monotonic() - t0:.1f} s in all)')
    if result.at_bounds:
        print(f'{PROG}: warning: at their bounds: {", ".join(result.at_bounds)}', file=sys.stderr)
    print(f'wrote {yaml_path} and {urdf} (height {result.model.height:.3f} m, used as it is with '
          'body_height 0, the default)')
    return 0
