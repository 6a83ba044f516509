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
What one ``silpose process-bag`` run is to do.

The nodes' parameter files read through the one schema, the command-line options on top, and the
rig's cameras.
"""

from __future__ import annotations

from dataclasses import dataclass
import sys


PROG = 'silpose process-bag'
DEFAULT_BACKGROUND_SETS = 10


class ProcessBagError(RuntimeError):
    """
    A problem with the options, the parameter files, the input or the output.

    The message says which.
    """


# ================================================================================================
# parameters
def read_param_files(paths, allow_unknown: bool = False):
    """
    Read the nodes' parameter files through the schema (silpose_ros.pipeline.params).

    Later files win. A key in a node's section that is no parameter of it is refused unless
    ``allow_unknown`` (--allow-unknown-params), when it is only a note.
    """
    from silpose_ros.pipeline import params

    try:
        files = params.read_param_files(paths)
        if not allow_unknown:
            files.refuse_unknown()
        return files
    except params.ParamFileError as exc:
        raise ProcessBagError(f'--params {exc}') from None


@dataclass
class Settings:
    """Everything one run needs, after defaults < parameter files < command-line options."""

    sync: dict  # every camera_sync parameter (schema defaults filled in)
    est: dict  # every estimator parameter
    rig_file: str | None = None
    rig_from: str = ''  # the parameter file (and section) that set ``rig_file``
    cameras: list[str] | None = None  # None: every camera of the rig
    cameras_from: str = ''  # where ``cameras`` came from: a parameter file or '--cameras'
    resolution: tuple[int, int] = (160, 120)
    background_sets: int = DEFAULT_BACKGROUND_SETS
    background_range: tuple[float, float] | None = None
    background_dir: str | None = None
    force_background: bool = False

    # the nodes' parameters that the run reads, in the schema's types
    image_topic = property(lambda self: self.sync['image_topic'])
    silhouette_topic = property(lambda self: self.sync['silhouette_topic'])
    slop = property(lambda self: self.sync['slop'])
    queue_size = property(lambda self: self.sync['queue_size'])
    workers = property(lambda self: self.sync['workers'])
    background_scale = property(lambda self: self.sync['background_scale'])
    avatar_file = property(lambda self: self.est['avatar_file'] or None)
    # 0: the avatar file's own height (None for AvatarModel.load)
    body_height = property(lambda self: self.est['body_height'] or None)
    world_frame = property(lambda self: self.est['world_frame'])
    mode = property(lambda self: self.est['mode'])
    # fewest cameras a degraded set may have (one value for both nodes, as in silpose run)
    min_cameras = property(lambda self: self.est['min_cameras'])

    def estimator_config(self):
        from silpose_ros.pipeline import params

        return params.estimator_config(self.est)

    def background_params(self):
        from silpose_ros.pipeline import params

        return params.background_params(self.sync)


def parse_range(text: str, option: str = '--background-range', frames: bool = False):
    """
    Return (START, END) of a ``START:END`` option: seconds, or frame indices (ints).

    The one wording of process-bag's, fit-body's and process-video's ranges.
    """
    try:
        a, b = ((int if frames else float)(v) for v in text.split(':'))
    except ValueError:
        raise ProcessBagError(
            f'{option} must look like START:END in {"frame indices" if frames else "seconds"}, '
            f'got {text!r}'
        ) from None
    if not (0 <= a < b):
        raise ProcessBagError(f'{option} needs 0 <= START < END, got {text!r}')
    return a, b


def range_past_end(option: str, text: str, recording: str, detail: str) -> ProcessBagError:
    """
    Return the error for a ``START:END`` range that leaves fewer than 2 sets of the recording.

    ``recording`` says how long the input is (``the bag has ... sets``), ``detail`` whence.
    """
    return ProcessBagError(
        f'{option} {text} is past the end: {recording} ({detail}); give 0 <= START < END '
        'within it, 2 sets at least'
    )


def _agree(name: str, files, cli, empty=('', None)):
    """
    One value for a parameter both nodes declare, and the node whose section gave it.

    The command line wins (node None), else the files' sections must not contradict.
    """
    from silpose_ros.pipeline.params import CAMERA_SYNC, ESTIMATOR

    if cli is not None:
        return cli, None
    a, b = files.given[CAMERA_SYNC].get(name), files.given[ESTIMATOR].get(name)
    if a in empty:
        return b, ESTIMATOR
    if b in empty or b == a:
        return a, CAMERA_SYNC
    fa, fb = (_file_of(files, node, name) for node in (CAMERA_SYNC, ESTIMATOR))
    raise ProcessBagError(
        f'camera_sync.{name} ({a!r}, in {fa}) and estimator.{name} ({b!r}, in {fb}) differ in '
        f'the parameter files; make them agree or pass --{name.replace("_", "-")}'
    )


def _file_of(files, node: str, name: str) -> str:
    """Return the file that set ``node``'s ``name``, and its section if not the node's own."""
    path, section = files.sources[node][name], files.sections.get(node, {}).get(name, node)
    return path if section.strip('/').split('/')[-1] == node else f"{path}, section '{section}'"


def resolve_settings(args) -> tuple[Settings, list[str]]:
    from silpose_ros.core.cameras import parse_resolution
    from silpose_ros.pipeline import params

    files = read_param_files(args.params, getattr(args, 'allow_unknown_params', False))
    notes = list(files.notes)
    if files.unknown:
        notes.append(
            f'unknown parameters (no parameter of the node), ignored: {", ".join(files.unknown)}'
        )
    given_sync, given_est = files.given[params.CAMERA_SYNC], files.given[params.ESTIMATOR]
    shared = {}  # what both nodes declare must agree: one value for the whole run
    # what set each value, for its error: the file and section, or the option
    where = {node: files.labels(node) for node in params.NODES}
    for name, cli in (
        ('rig_file', None),
        ('cameras', args.cameras),
        ('resolution', args.resolution),
        ('min_cameras', getattr(args, 'min_cameras', None)),
    ):
        value, node = _agree(name, files, cli, empty=('', None, []))
        if value not in ('', None, []):
            shared[name] = list(value) if name == 'cameras' else value
            label = where[node][name] if node else f'--{name.replace("_", "-")}'
            for labels in where.values():
                labels[name] = label
    cli = {
        k: getattr(args, k)
        for k in ('mode', 'nover', 'nlimit', 'seed', 'restarts')
        if getattr(args, k) is not None
    }
    where[params.ESTIMATOR].update({k: f'--{k}' for k in cli})
    try:
        sync = params.resolve(params.CAMERA_SYNC, {**given_sync, **shared},
                              where=where[params.CAMERA_SYNC])
        est = params.resolve(params.ESTIMATOR, {**given_est, **shared, **cli},
                             where=where[params.ESTIMATOR])
        s = Settings(
            sync,
            est,
            rig_file=sync['rig_file'] or None,
            rig_from=where[params.CAMERA_SYNC].get('rig_file', ''),
            cameras=shared.get('cameras'),
            cameras_from=_cameras_from(args, files),
            resolution=parse_resolution(sync['resolution']),
        )
        s.background_params()
        s.estimator_config()
    except params.ParameterError as exc:
        raise ProcessBagError(str(exc)) from None
    chosen = [
        o
        for o in ('background_sets', 'background_range', 'background_dir')
        if getattr(args, o) is not None
    ]
    if len(chosen) > 1:
        raise ProcessBagError(
            'give only one of --background-sets, --background-range, --background-dir'
        )
    # camera_sync's default (20) is for a live capture; offline the empty stretch at a bag's start
    # is shorter
    s.background_sets = (
        sync['background_frames'] if 'background_frames' in given_sync else DEFAULT_BACKGROUND_SETS
    )
    if args.background_sets is not None:
        s.background_sets = args.background_sets
    if args.background_range is not None:
        s.background_range = parse_range(args.background_range)
    elif args.background_dir is not None:
        s.background_dir = args.background_dir
    elif args.background_sets is None and sync['background_dir']:
        s.background_dir = sync['background_dir']
    s.force_background = bool(getattr(args, 'force_background', False))
    if s.background_sets < 2 and not (s.background_range or s.background_dir):
        raise ProcessBagError(
            f'--background-sets must be >= 2 (bandwidths come from consecutive frames), '
            f'got {s.background_sets}'
        )
    return s, notes


def _cameras_from(args, files) -> str:
    """Return where the run's ``cameras`` came from: '--cameras', a parameter file or ''."""
    from silpose_ros.pipeline import params

    if args.cameras:
        return '--cameras'
    for node in (params.ESTIMATOR, params.CAMERA_SYNC):
        where = files.sources.get(node, {}).get('cameras')
        if where and files.given[node].get('cameras'):
            return where
    return ''


def load_cameras(rig_file: str | None, names: list[str] | None, cameras_from: str = '',
                 rig_from: str = '', rig_option: str = 'rig_file',
                 prog: str | None = 'silpose'):
    """
    Return the rig of ``rig_file`` (None: the default rig), only ``names`` if given.

    A rig file that cannot be loaded is named with what set it: the parameter file
    (``rig_from``) and the parameter, or the option that stands in for it (``rig_option``).
    Cameras that are not the rig's are refused naming them, where they came from
    (``cameras_from``: '--cameras' or the parameter file) and what to do. What is suspect about
    the cameras used (one far out of the rig) is a warning on stderr after ``prog``; None says
    nothing (a worker, or a second load of the rig the command has already warned about).
    """
    rig = _load_cameras(rig_file, names, cameras_from, rig_from, rig_option)
    for text in rig.warnings if prog else ():
        print(f'{prog}: warning: {text}', file=sys.stderr)
    return rig


def _load_cameras(rig_file, names, cameras_from, rig_from, rig_option):
    from silpose_ros.core.calibration import CalibrationError
    from silpose_ros.core.cameras import load_rig

    try:
        rig = load_rig(rig_file)
    except CalibrationError as exc:
        where = f'{rig_from}: ' if rig_from else ''
        raise ProcessBagError(f'{where}{rig_option}: {exc}') from None
    if not names:
        return rig
    try:
        return rig.select(names)
    except ValueError as exc:
        if cameras_from == '--cameras':
            raise ProcessBagError(
                f'--cameras: {exc}; give names of the rig, or leave --cameras out to use all the '
                "rig's cameras"
            ) from None
        where = f' (set in {cameras_from})' if cameras_from else ''
        raise ProcessBagError(
            f'cameras{where}: {exc}; set cameras to names of the rig, or remove the cameras line '
            "to use all the rig's cameras"
        ) from None
