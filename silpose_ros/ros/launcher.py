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
``silpose run``.

camera_sync and estimator in one process from one parameter file, where ``ros2 launch`` is not
available (pip installs of the ROS 2 PyPI wheels).

    silpose run [--params FILE|fast|balanced|accurate] [--cameras CAM ...] [--ros-args ...]

``--params`` takes a parameter file with ``camera_sync:`` and ``estimator:`` sections, or the name
of a preset shipped in ``share/silpose_ros/config/preset_<name>.yaml`` (default: balanced), found
as every command's ``--params`` finds it (:mod:`silpose_ros.pipeline.presets`). The
file goes to rclpy as ``--params-file``, so everything after ``--ros-args``
(``-p estimator:nover:=20``, remappings, ``use_sim_time``, ``--log-level``) works as for
``ros2 run``; its ``-p`` and ``--params-file`` are checked with the file before the nodes start
(:mod:`silpose_ros.pipeline.ros_args`), so a bad one is named as typed, not as the file's.
``--cameras`` overrides both nodes' cameras. Both nodes spin on one
MultiThreadedExecutor until Ctrl-C. robot_state_publisher is not part of the ROS PyPI wheels;
``silpose urdf`` writes the avatar's URDF for tools that want it.
"""

from __future__ import annotations

from pathlib import Path
import sys

from silpose_ros.pipeline.presets import find_param_file, PARAMS_HELP


def _read_params(path: Path, cameras, ros_args):
    """
    Return what sets the nodes' parameters: the files and the ``-p`` of ``ros_args``.

    (the files: ``path`` and every ``--params-file`` in ``ros_args``, in that order; those
    ``--params-file`` paths; the overrides; {node: ({name: value}, {name: the argument that set
    it})} of the ``-p`` and ``--cameras``, which win over the files).
    """
    from silpose_ros.pipeline import params, ros_args as arguments

    paths, overrides = arguments.parse(ros_args)
    for given in paths:  # rcl reads the path as given: no preset by name here
        if not Path(given).is_file():
            raise params.ParamFileError(f'--ros-args --params-file {given}: no such file')
    files = params.read_param_files([path, *paths])
    per_node = {}
    for node in params.NODES:
        values, labels = arguments.for_nodes(overrides, node)
        if cameras:
            values['cameras'], labels['cameras'] = list(cameras), '--cameras'
        per_node[node] = (values, labels)
    return files, paths, overrides, per_node


def check_params(path: Path, cameras=None, allow_unknown: bool = False, ros_args=()) -> str:
    """
    Read the file and the ``--ros-args`` through the parameter schema before any node starts.

    A bad value gives one line that names where it was set (the file and its section, or the
    ``-p`` argument) and the parameter ('' if all is usable), and so does an unknown key in a
    node's section or an unknown ``-p`` name unless ``allow_unknown`` (--allow-unknown-params;
    the nodes then warn about it by name and run).
    """
    from silpose_ros.pipeline import params, ros_args as arguments

    try:
        files, _, overrides, per_node = _read_params(path, cameras, ros_args)
        if not allow_unknown:
            files.refuse_unknown()
            unknown = arguments.unknown(overrides)
            if unknown:
                raise params.ParameterError(
                    '; '.join(unknown) + '; correct the name, or pass --allow-unknown-params to '
                    'ignore it')
        for node in params.NODES:
            files.values(node, *per_node[node])
    except (params.ParamFileError, params.ParameterError) as exc:
        return str(exc)  # each names the file or the argument
    return ''


def _origin(exc, path: Path, cameras, ros_args) -> str:
    """
    Return where the value a node refused was set, to start its message with.

    (a file and section, a ``-p``, ``--cameras``; the files and the ``-p`` arguments when the
    error names no one parameter, as a conflict between two does).
    """
    from silpose_ros.pipeline import params

    files, paths, overrides, per_node = _read_params(path, cameras, ros_args)
    nodes = [exc.node] if getattr(exc, 'node', '') in params.NODES else list(params.NODES)
    for node in nodes:
        label = {**files.labels(node), **per_node[node][1]}.get(getattr(exc, 'parameter', ''))
        if label:
            return f'{label}: '
    args = [f'--params-file {p}' for p in paths] + [f'-p {o.arg}' for o in overrides]
    return f'{path}, --ros-args {" ".join(args)}: ' if args else f'{path}: '


def add_arguments(parser):
    parser.add_argument(
        '--params',
        default='balanced',
        help=f'parameter file, {PARAMS_HELP} (default balanced)',
    )
    parser.add_argument(
        '--cameras',
        nargs='+',
        default=None,
        metavar='CAM',
        help="cameras to use, in order (default: the parameter file's, else the rig's)",
    )
    parser.add_argument('--allow-unknown-params', action='store_true',
                        help="run although a node's section of --params has an unknown key")
    parser.add_argument('--threads', type=int, default=4, help='executor threads (default 4)')


def run(args) -> int:
    try:
        params = find_param_file(args.params)
    except FileNotFoundError as exc:  # worded as the offline tools' (offline/settings.py)
        sys.stderr.write(f'silpose run: error: --params {exc}\n')
        return 2
    from silpose_ros.ros.security import discovery_warning

    exposed = discovery_warning()
    if exposed:
        sys.stderr.write(f'silpose run: warning: {exposed}\n')
    ros_args = list(getattr(args, 'ros_args', []) or [])
    problem = check_params(params, args.cameras, args.allow_unknown_params, ros_args)
    if problem:
        sys.stderr.write(f'silpose run: error: {problem}\n')
        return 2
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.parameter import Parameter
    from silpose_ros.pipeline.params import NODES, ParameterError
    from silpose_ros.ros import parameters
    from silpose_ros.ros.camera_sync_node import CameraSyncNode
    from silpose_ros.ros.common import enable_stack_dumps, spin, spin_until_shutdown
    from silpose_ros.ros.estimator_node import EstimatorNode

    enable_stack_dumps()

    # rcl skips argv[0]; a later --params-file or -p in the user's --ros-args overrides the file's
    # values. A -p without a node reaches both nodes: neither warns of the other's parameters.
    parameters.HOSTED_WITH = tuple(NODES)
    rclpy.init(args=['silpose', '--ros-args', '--params-file', str(params), *ros_args[1:]])
    overrides = (
        [Parameter('cameras', Parameter.Type.STRING_ARRAY, list(args.cameras))]
        if args.cameras
        else []
    )
    nodes, executors = [], []

    def start():
        try:
            nodes.append(CameraSyncNode(parameter_overrides=overrides))
            nodes.append(EstimatorNode(parameter_overrides=overrides))
        except (ValueError, ParameterException) as exc:  # what check_params cannot see: a rig
            where = _origin(exc, params, args.cameras, ros_args)
            raise ParameterError(f'{where}{exc}') from None
        nodes[-1].get_logger().info(f'parameters from {params}')
        executors.append(MultiThreadedExecutor(num_threads=max(2, args.threads)))
        for n in nodes:
            executors[0].add_node(n)
        spin(executors[0])  # past rclpy's race with image_qos auto's replaced subscriptions

    try:
        return spin_until_shutdown(start, 'silpose_run')
    finally:
        for executor in executors:
            executor.shutdown(timeout_sec=5.0)
        for n in reversed(nodes):
            n.destroy_node()
        rclpy.try_shutdown()
