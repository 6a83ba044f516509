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
The command-line options ``silpose process-bag`` and ``silpose process-video`` share.

Parameter files, cameras, estimation overrides, jobs, outputs and progress: one definition, so the
two commands take the same options with the same meaning.
"""

from __future__ import annotations

import argparse

from silpose_ros.pipeline.presets import PARAMS_HELP


def add_run_options(parser: argparse.ArgumentParser) -> None:
    """--params, --cameras, --storage."""
    parser.add_argument(
        '--params',
        metavar='FILE',
        action='append',
        default=[],
        help="ROS 2 parameter file with camera_sync: and/or estimator: sections (the nodes' "
        f'files, e.g. config/camera_sync.yaml), {PARAMS_HELP}; repeatable, later files win',
    )
    parser.add_argument(
        '--allow-unknown-params',
        action='store_true',
        help='go on when a camera_sync: or estimator: section of --params has a key that is no '
        'parameter of its node (default: refuse it, naming the closest parameter)',
    )
    parser.add_argument(
        '--cameras',
        nargs='+',
        metavar='CAM',
        help='cameras to use, in order (default: the '
        "parameter files' cameras, else all cameras of the rig)",
    )
    parser.add_argument(
        '--storage', choices=('sqlite3', 'mcap'),
        help="output format (default: the input bag's; sqlite3 for process-video)",
    )


def add_force_background(parser: argparse.ArgumentParser) -> None:
    """--force-background."""
    parser.add_argument(
        '--force-background',
        action='store_true',
        help='learn the background sets even when they do not look like an empty scene (motion '
        'between the frames); without it such sets are refused with the reason',
    )


def add_estimation_options(parser: argparse.ArgumentParser) -> None:
    """Add the estimation overrides of the parameter files, and --jobs."""
    est = parser.add_argument_group('estimation (override the parameter files)')
    est.add_argument(
        '--mode',
        choices=('single', 'tracking'),
        help='single: every set from the silhouettes alone (the paper; parallel with --jobs); '
        "tracking: start from the previous estimate, in order (the estimator node's default)",
    )
    est.add_argument('--resolution', help='working resolution, e.g. 160x120')
    est.add_argument(
        '--nover',
        type=int,
        help='evaluations per temperature step / DOF (an integer, as in the parameter files)',
    )
    est.add_argument(
        '--nlimit', type=int, help='accepted moves that end a step / DOF (an integer)'
    )
    est.add_argument('--restarts', type=int, help='annealing chains per set (single mode)')
    est.add_argument(
        '--seed', type=int, help='annealing seed (every set uses it: results are reproducible)'
    )
    est.add_argument(
        '--min-cameras', type=int, metavar='N',
        help='fewest cameras a set may be estimated from when cameras are missing from it (the '
        "nodes' min_cameras, default 3; capped at the rig's count); sets with fewer are skipped",
    )
    parser.add_argument(
        '--jobs',
        type=int,
        default=1,
        metavar='N',
        help='worker processes in single mode (0: one per CPU); tracking runs in order. One '
        'process already runs its annealing chains on every core (numba threads), so more '
        'processes pay off only with more cores than chains',
    )
    add_cluster_options(parser)


def add_cluster_options(parser: argparse.ArgumentParser) -> None:
    """--cluster, --segment-length, --segment-overlap, --stitch-tolerance."""
    from silpose_ros.offline import segments

    dist = parser.add_argument_group(
        'beyond one machine (the results do not depend on the number of workers)')
    dist.add_argument(
        '--cluster', metavar='ADDRESS',
        help='estimate on the workers of a running Dask distributed cluster, e.g. '
        'tcp://10.0.0.5:8786 (needs the package distributed; README "Scaling out"): the sets in '
        'single mode, the segments in tracking mode; the output is the one a local run writes',
    )
    dist.add_argument(
        '--segment-length', type=int, metavar='N',
        help='tracking: cut the recording into segments of N sets, each started from a fresh '
        'search and stitched where they overlap, so they run in parallel (--jobs, --cluster); '
        f'default with --cluster {segments.DEFAULT_LENGTH}, else one unbroken track',
    )
    dist.add_argument(
        '--segment-overlap', type=int, metavar='N',
        help='tracking segments: sets each segment starts before its own, estimated by both '
        f'and compared (default {segments.DEFAULT_OVERLAP}, or half a shorter --segment-length; '
        'less than the length)',
    )
    dist.add_argument(
        '--stitch-tolerance', type=float, default=segments.DEFAULT_TOLERANCE_CM, metavar='CM',
        help='tracking segments agree at a stitch when their keypoints lie this close on average '
        f'(default {segments.DEFAULT_TOLERANCE_CM:g} cm); else the summary says so and the lower '
        'residual wins the overlap',
    )


def add_output_options(parser: argparse.ArgumentParser):
    """--silhouettes, --residual-images, --csv, --json, --export, --overwrite, --resume."""
    out = parser.add_argument_group('output')
    out.add_argument('--silhouettes', action='store_true', help='also write /silhouettes/<camera>')
    out.add_argument(
        '--residual-images', action='store_true', help='also write /estimator/residual_image'
    )
    out.add_argument(
        '--csv',
        metavar='FILE',
        help='one row per estimated set: stamp_ns, joints, keypoints, residual, ... (units in '
        'the column names)',
    )
    out.add_argument('--json', metavar='FILE', help='write the summary as JSON')
    out.add_argument(
        '--export', metavar='FILE', action='append', default=[],
        help='also write the motion to FILE.bvh, .trc or .c3d, the format from the extension '
        '(repeatable; a CSV is --csv; README "Export": axes, units, frames without an estimate)',
    )
    out.add_argument('--overwrite', action='store_true',
                     help='replace an existing OUTPUT bag and --csv, --json, --export files')
    out.add_argument(
        '--resume',
        action='store_true',
        help='continue an interrupted OUTPUT: keep its complete frames, compute the rest',
    )
    return out


def add_progress_options(parser: argparse.ArgumentParser) -> None:
    """--log-every, --quiet."""
    parser.add_argument(
        '--log-every',
        type=int,
        default=50,
        metavar='N',
        help='without a terminal, log progress every N sets (default 50)',
    )
    parser.add_argument('--quiet', action='store_true', help='no progress output')
