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
The silpose command: one entry point, one subcommand per job.

Each subcommand lives in its own module with ``add_arguments(parser)`` and ``run(args) -> int``;
modules are imported only when their subcommand runs, so ``silpose bench`` never loads rclpy. The
same two functions give a module its stand-alone ``main`` (:func:`standalone`): what ``python -m``
and the console scripts for ``ros2 run`` call. A module with ``INTERMIXED = True`` (a positional
list, ``FILE ...``) is parsed with options between its positionals: argparse's plain parsing ends
such a list at the first option and refuses what follows.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys


SUBCOMMANDS = {
    # name: (module, one-line help)
    'demo': (
        'silpose_ros.tools.demo',
        'live demo: simulated cameras -> camera_sync -> estimator over DDS',
    ),
    'bench': (
        'silpose_ros.tools.bench',
        "reproduce the paper's Table 1 in simulation (and time the evaluator)",
    ),
    'run': (
        'silpose_ros.ros.launcher',
        'start camera_sync and estimator from a parameter file (no ros2 launch needed)',
    ),
    'process-bag': (
        'silpose_ros.offline.process_bag',
        'estimate poses for a whole rosbag2 recording offline',
    ),
    'process-video': (
        'silpose_ros.offline.process_video',
        'estimate poses for one video file per camera offline (as process-bag does for a bag)',
    ),
    'fit-body': (
        'silpose_ros.offline.fit_body',
        "fit the avatar's shape to the person in a rosbag2 recording",
    ),
    'export': (
        'silpose_ros.tools.export',
        'write the motion of a process-bag result as BVH, TRC, C3D or CSV',
    ),
    'record': ('silpose_ros.bag.record', 'record topics of the live graph into a rosbag2'),
    'play': ('silpose_ros.bag.play', 'play a rosbag2 with its original timing and /clock'),
    'repair': (
        'silpose_ros.bag.repair_command',
        'make a rosbag2 whose writer was killed readable',
    ),
    'urdf': ('silpose_ros.tools.urdf', "write the avatar's URDF (joint names = JointState names)"),
    'params': (
        'silpose_ros.tools.params',
        "list the nodes' parameters; write config/ from the schema",
    ),
    'bench-evaluator': (
        'silpose_ros.tools.bench_evaluator',
        'poses per second of the silhouette evaluator against the numpy reference',
    ),
    'bench-sync': (
        'silpose_ros.tools.bench_sync',
        "camera_sync's time per set of four 640x480 images",
    ),
    'rig': (
        'silpose_ros.tools.rig',
        'import a rig calibration made by another tool (OpenCV, Pose2Sim/anipose, Qualisys)',
    ),
    'compare-trc': (
        'silpose_ros.tools.compare_trc',
        'mean distance per keypoint of a --csv result to a reference .trc (matched frames, axes)',
    ),
    'calibrate': (
        'silpose_ros.tools.calibrate',
        'calibrate a rig: intrinsics from checkerboard views, extrinsics from a floor board',
    ),
    'silhouette-quality': (
        'silpose_ros.tools.silhouette_quality',
        'background model vs a median baseline on footage, by the visual hull of the cameras',
    ),
}


def split_ros_args(argv) -> tuple[list[str], list[str]]:
    """
    (our arguments, ROS arguments): everything from ``--ros-args`` on belongs to ROS.

    Keep it away from argparse.
    """
    argv = list(argv)
    if '--ros-args' in argv:
        i = argv.index('--ros-args')
        return argv[:i], argv[i:]
    return argv, []


def standalone(prog: str, doc: str, add_arguments, run, argv=None) -> int:
    """
    Run a subcommand on its own (``python -m silpose_ros.bag.play``, a console script).

    Arguments after ``--ros-args`` go to ROS as ``args.ros_args``.
    """
    parser = argparse.ArgumentParser(prog=prog, description=doc.strip().splitlines()[0])
    add_arguments(parser)
    argv, ros_args = split_ros_args(sys.argv[1:] if argv is None else argv)
    intermixed = getattr(sys.modules.get(add_arguments.__module__), 'INTERMIXED', False)
    args = _parse(parser, argv, parser if intermixed else None, argv)
    args.ros_args = ros_args
    return _run(prog, run, args)


def _parse(parser, argv, intermixed, own_argv):
    """
    Return ``parser``'s arguments of ``argv``.

    Where some are left over and the command takes a ``FILE ...`` list (``intermixed``, its
    parser; ``own_argv``, its arguments), they are parsed with options between the files.
    """
    args, extra = parser.parse_known_args(argv)
    if extra and intermixed is not None:  # FILE ... after an option
        return intermixed.parse_intermixed_args(own_argv)
    if extra:
        parser.parse_args(argv)  # says what it did not recognise, and exits
    return args


def _run(prog: str, run, args) -> int:
    """Run a command; a bad file or value the user gave ends in one line that names it."""
    try:
        return int(run(args) or 0)
    except BrokenPipeError:  # the output went into `head` or a closed pager: not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except Exception as exc:  # noqa: BLE001 - user-error kinds are caught, the rest re-raised
        if not isinstance(exc, _user_errors()):
            raise
        print(f'{prog}: error: {exc}', file=sys.stderr)
        return 1


def _user_errors() -> tuple:
    """Return the exception classes that mean a bad input, not a bug (imported when needed)."""
    from silpose_ros.core.avatar import AvatarError
    from silpose_ros.core.background import BackgroundError
    from silpose_ros.core.calibration import CalibrationError
    from silpose_ros.pipeline.params import ParameterError, ParamFileError

    return (AvatarError, BackgroundError, CalibrationError, ParameterError, ParamFileError)


def main(argv=None) -> int:
    argv, ros_args = split_ros_args(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(prog='silpose', description=__doc__.strip().splitlines()[0])
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    # Only the chosen subcommand's module is imported (a bench never pays for rclpy's import).
    chosen = next((a for a in argv if not a.startswith('-')), None)
    intermixed = None
    for name, (module, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(_module=module, command=name)
        if name == chosen:
            mod = importlib.import_module(module)
            mod.add_arguments(p)
            intermixed = p if getattr(mod, 'INTERMIXED', False) else None
    own = argv[argv.index(chosen) + 1:] if intermixed is not None else argv
    args = _parse(parser, argv, intermixed, own)
    if not getattr(args, 'command', None):
        parser.print_help()
        return 2
    args.ros_args = ros_args
    return _run(f'silpose {args.command}', importlib.import_module(args._module).run, args)


if __name__ == '__main__':
    sys.exit(main())
