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
``silpose bench``.

The paper's Table 1 (and Fig. 2) reproduced in simulation, side by side with the paper.

Protocol (paper section 4, DESIGN.md): ground-truth silhouettes of a fixed, seeded set of plausible
poses are rendered at 640x480 in the default rig (four cameras in the corners of an 8 m x 4 m
room), downscaled to each row's working resolution, and estimated from the silhouettes alone
(``PoseEstimator`` in ``single`` mode: the start pose is derived from the silhouettes, the truth is
used only to score the result). For each row of Table 1 (image size, nover, nlimit) it reports the
paper's columns — max tests per temperature step, execution time per frame, temperature steps,
silhouette residual, positional residual (cm) — plus evaluations per frame and per second, and the
paper's numbers beside ours.
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time

import numpy as np
from silpose_ros.core.anneal import AnnealConfig
from silpose_ros.core.avatar import AvatarModel
from silpose_ros.core.cameras import default_rig, downscale_mask
from silpose_ros.core.estimator import EstimatorConfig, PoseEstimator
from silpose_ros.core.poses import sample_poses


# Paper, Table 1: (width, height, nover, nlimit, max tests per step, seconds, temperature steps,
# silhouette residual, positional residual cm). Measured on a 3.07 GHz Core i7 with a GeForce GTX
# 470.
PAPER_TABLE1 = [
    (640, 480, 2, 1, 44, 15.55, 32, 0.2180, 11.53),
    (320, 240, 2, 1, 44, 6.79, 28, 0.2368, 11.92),
    (160, 120, 2, 1, 44, 6.26, 22, 0.2582, 14.06),
    (80, 60, 2, 1, 44, 5.50, 21, 0.2833, 16.15),
    (640, 480, 5, 2, 110, 42.79, 31, 0.1724, 7.32),
    (320, 240, 5, 2, 110, 15.24, 30, 0.1878, 7.20),
    (160, 120, 5, 2, 110, 11.83, 22, 0.2113, 9.46),
    (80, 60, 5, 2, 110, 9.62, 13, 0.2407, 13.56),
    (640, 480, 10, 5, 220, 69.17, 25, 0.1322, 3.54),
    (320, 240, 10, 5, 220, 31.28, 22, 0.1635, 5.96),
    (160, 120, 10, 5, 220, 24.68, 18, 0.1873, 7.67),
    (80, 60, 10, 5, 220, 17.13, 14, 0.2369, 12.17),
    (640, 480, 50, 5, 1100, 1022.20, 74, 0.0941, 2.30),
    (320, 240, 50, 5, 1100, 567.65, 74, 0.1105, 2.78),
    (160, 120, 50, 5, 1100, 430.81, 74, 0.1458, 3.74),
    (80, 60, 50, 5, 1100, 311.35, 74, 0.1974, 9.80),
]
QUICK_ROWS = (
    1,
    3,
    4,
    11,
)  # 1-based row numbers: the cheap schedule at three sizes and the balanced 160x120 row
FIG2_ROW = 9  # the paper's Fig. 2: 640x480, nover = 10, nlimit = 5


def add_arguments(parser):
    parser.add_argument(
        '--rows',
        default='all',
        help='comma-separated 1-based rows of Table 1 (default: all 16), e.g. 1,5,9',
    )
    parser.add_argument('--frames', type=int, default=20, help='poses per row (default 20)')
    parser.add_argument(
        '--seed', type=int, default=2011, help='seed of the pose set and the annealing'
    )
    parser.add_argument(
        '--quick',
        action='store_true',
        help=f'a CI-sized subset: rows {",".join(map(str, QUICK_ROWS))}, 5 frames',
    )
    parser.add_argument(
        '--truth-renderer',
        choices=('auto', 'gl', 'exact'),
        default='auto',
        help='ground truth from the OpenGL mesh renderer or the exact CPU ray caster '
        '(auto: OpenGL when an EGL context can be made)',
    )
    parser.add_argument('--json', metavar='FILE',
                        help='write every number of the run to FILE as JSON')
    parser.add_argument(
        '--figure',
        metavar='PNG',
        default='silpose_fig2.png',
        help='where to write Fig. 2 (silhouette and positional residual over the improvements '
        "of one run); '' to skip",
    )
    parser.add_argument(
        '--evaluator', action='store_true', help='also time the pose evaluator at every size'
    )
    parser.add_argument(
        '--motion',
        action='store_true',
        help='instead of Table 1: accuracy on real mocap clips and bodies that are not the avatar '
        '(silpose_ros/tools/bench_motion.py; its options below)',
    )
    from silpose_ros.tools import bench_motion
    bench_motion.add_arguments(parser)
    parser.add_argument(
        '--soak',
        action='store_true',
        help='instead of Table 1: camera_sync and the estimator replay a recording for --minutes; '
        'RSS, drops by cause and exceptions (silpose_ros/tools/bench_soak.py; its options below)',
    )
    from silpose_ros.tools import bench_soak
    bench_soak.add_arguments(parser)
    parser.add_argument(
        '--live', action='store_true',
        help='instead: four 640x480 streams at --rate (30) Hz through camera_sync and the '
        'estimator for --minutes (5) or --seconds: rate, drops, latency, CPU per stage '
        '(silpose_ros/tools/bench_live.py; its options below)')
    from silpose_ros.tools import bench_live
    bench_live.add_arguments(parser)
    parser.add_argument(
        '--qos', action='store_true',
        help='instead: images lost per image QoS pairing (best effort / reliable publishers and '
        'subscriptions, shared memory and UDP) on this host (silpose_ros/tools/bench_qos.py)')
    from silpose_ros.tools import bench_qos
    bench_qos.add_arguments(parser)


def _truth_silhouettes(rig, model, poses, which):
    """640x480 ground-truth masks per pose, and the name of the renderer that made them."""
    if which in ('auto', 'gl'):
        try:
            from silpose_ros.sim.render import Renderer

            renderer = Renderer(rig, model)
            return [renderer.silhouettes(q) for q in poses], 'opengl'
        except Exception as exc:  # noqa: BLE001 - any failure to get a GL context falls back below
            if which == 'gl':
                raise SystemExit(f'silpose bench: the OpenGL renderer is unavailable: {exc}')
            print(
                f'note: OpenGL renderer unavailable ({exc}); using the exact CPU ray caster',
                file=sys.stderr,
            )
    from silpose_ros.core.raster import render_pose

    return [render_pose(rig, model, q) for q in poses], 'exact-cpu'


def _parse_rows(text, quick):
    if quick and text == 'all':
        return list(QUICK_ROWS)
    if text == 'all':
        return list(range(1, len(PAPER_TABLE1) + 1))
    try:
        rows = [int(r) for r in text.split(',') if r.strip()]
    except ValueError:
        raise SystemExit(
            f'silpose bench: --rows must be numbers 1..16 separated by commas, got {text!r}'
        )
    bad = [r for r in rows if not 1 <= r <= len(PAPER_TABLE1)]
    if bad:
        raise SystemExit(f'silpose bench: --rows must be within 1..16, got {bad}')
    return rows


def run_rows(rows, frames, seed, truth_renderer='auto', progress=None):
    """
    Run the protocol.

    Returns (row dicts, Fig. 2 run (estimate, truth, model) or None, truth renderer name).
    """
    model = AvatarModel.load()
    rig = default_rig()
    poses = sample_poses(model, rig, frames, seed=seed)
    truth, renderer = _truth_silhouettes(rig, model, poses, truth_renderer)
    out_rows, fig2 = [], None
    for r in rows:
        w, h, nover, nlimit, p_tests, p_sec, p_steps, p_sil, p_pos = PAPER_TABLE1[r - 1]
        observed = [[downscale_mask(m, w, h) for m in masks] for masks in truth]
        est = PoseEstimator(
            rig,
            model,
            EstimatorConfig(
                resolution=(w, h), anneal=AnnealConfig(nover=nover, nlimit=nlimit, seed=seed)
            ),
        )
        est.estimate(observed[0])  # compile (or load the compiled kernels) outside the timing
        records = []
        for i, (q, sil) in enumerate(zip(poses, observed)):
            e = est.estimate(sil, truth=q, mode='single')
            records.append(e)
            if r == FIG2_ROW and i == 0:
                fig2 = (e, q, model)
            if progress:
                progress(
                    f'row {r:2d} {w}x{h} nover={nover} nlimit={nlimit} frame '
                    f'{i + 1}/{len(poses)}: '
                    f'{e.seconds:.3f} s, residual {e.residual:.4f}, '
                    f'{e.positional_residual_cm:.2f} cm'
                )
        secs = np.array([e.seconds for e in records])
        evals = np.array([e.evaluations for e in records])
        computed = np.array([e.computed_evaluations for e in records])
        pos = np.array([e.positional_residual_cm for e in records])
        out_rows.append(
            {
                'row': r,
                'width': w,
                'height': h,
                'nover': nover,
                'nlimit': nlimit,
                'max_tests_per_step': int(round(nover * model.dof)),
                'frames': len(records),
                'seconds': float(secs.mean()),
                'seconds_max': float(secs.max()),
                'temperature_steps': float(np.mean([e.temperature_steps for e in records])),
                'silhouette_residual': float(np.mean([e.residual for e in records])),
                'positional_residual_cm': float(pos.mean()),
                'positional_residual_cm_median': float(np.median(pos)),
                'positional_residual_cm_max': float(pos.max()),
                'evaluations': float(evals.mean()),
                'computed_evaluations': float(computed.mean()),
                'evaluations_per_s': float(evals.sum() / secs.sum()),
                'paper': {
                    'max_tests_per_step': p_tests,
                    'seconds': p_sec,
                    'temperature_steps': p_steps,
                    'silhouette_residual': p_sil,
                    'positional_residual_cm': p_pos,
                },
                'speedup_vs_paper': float(p_sec / secs.mean()),
                'as_accurate_as_paper': bool(pos.mean() <= p_pos),
            }
        )
    return out_rows, fig2, renderer


def format_table(rows) -> str:
    head = (
        'row',
        'size',
        'nover',
        'nlimit',
        'tests/step',
        'time s (paper)',
        'speedup',
        'T steps (paper)',
        'sil. res. (paper)',
        'pos. cm (paper)',
        'evals/frame',
        'evals/s',
    )
    lines = [' | '.join(head), ' | '.join('---' for _ in head)]
    for r in rows:
        p = r['paper']
        lines.append(
            ' | '.join(
                [
                    str(r['row']),
                    f'{r["width"]}x{r["height"]}',
                    str(r['nover']),
                    str(r['nlimit']),
                    str(r['max_tests_per_step']),
                    f'{r["seconds"]:.3f} ({p["seconds"]:.2f})',
                    f'{r["speedup_vs_paper"]:.0f}x',
                    f'{r["temperature_steps"]:.1f} ({p["temperature_steps"]})',
                    f'{r["silhouette_residual"]:.4f} ({p["silhouette_residual"]:.4f})',
                    f'{r["positional_residual_cm"]:.2f} ({p["positional_residual_cm"]:.2f})',
                    f'{r["evaluations"]:.0f}',
                    f'{r["evaluations_per_s"]:.0f}',
                ]
            )
        )
    return '\n'.join(lines)


def write_fig2(path, estimate, truth, model):
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    ev, res, pos = estimate.trace(model, truth)
    fig, ax = plt.subplots(figsize=(8, 4.2))
    idx = np.arange(len(res))
    ax.plot(idx, res, color='black', label='silhouette residual')
    ax.set_xlabel('found improvement (silhouette residual) number')
    ax.set_ylabel('silhouette residual (Eq. 1)')
    ax2 = ax.twinx()
    ax2.plot(idx, pos, color='red', label='positional residual')
    ax2.set_ylabel('positional residual [cm]', color='red')
    ax.set_title(
        f"Fig. 2 reproduced: 640x480, nover=10, nlimit=5 — the winning chain's "
        f'{estimate.anneal.evaluations} evaluations\n({estimate.evaluations} for the frame in '
        'all, '
        f'{estimate.seconds:.2f} s; final error {pos[-1]:.1f} cm)',
        fontsize=10,
    )
    fig.legend(loc='upper right', bbox_to_anchor=(0.88, 0.88))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run(args) -> int:
    if getattr(args, 'motion', False):
        from silpose_ros.tools import bench_motion
        return bench_motion.run(args)
    if getattr(args, 'soak', False):
        from silpose_ros.tools import bench_soak
        return bench_soak.run(args)
    if getattr(args, 'live', False):
        from silpose_ros.tools import bench_live
        return bench_live.run(args)
    if getattr(args, 'qos', False):
        from silpose_ros.tools import bench_qos
        return bench_qos.run(args)
    rows = _parse_rows(args.rows, args.quick)
    frames = 5 if args.quick and args.frames == 20 else args.frames
    if frames < 1:
        raise SystemExit('silpose bench: --frames must be >= 1')
    if args.figure and FIG2_ROW not in rows:
        print(
            f'note: Fig. 2 uses row {FIG2_ROW}, which is not selected; no figure written',
            file=sys.stderr,
        )
    tty = sys.stderr.isatty()
    t0 = time.perf_counter()
    result_rows, fig2, renderer = run_rows(
        rows,
        frames,
        args.seed,
        args.truth_renderer,
        progress=(lambda s: print('\r' + s[:150].ljust(150), end='', file=sys.stderr, flush=True))
        if tty
        else None,
    )
    if tty:
        print(file=sys.stderr)
    print(
        f'Table 1 in simulation: {frames} poses per row, ground truth rendered at 640x480 by the '
        f'{renderer} '
        f'renderer, 4 cameras; ours (paper), time per frame on this machine '
        f'({platform.processor() or platform.machine()}, {os.cpu_count()} cores)'
    )
    print(format_table(result_rows))
    evaluator_rows = None
    if args.evaluator:
        from silpose_ros.tools.bench_evaluator import format_rows, measure

        evaluator_rows = measure([(80, 60), (160, 120), (320, 240), (640, 480)])
        print('\nEvaluator throughput (4 cameras):')
        print(format_rows(evaluator_rows))
    print(f'\ntotal {time.perf_counter() - t0:.1f} s')
    if args.figure and fig2 is not None:
        write_fig2(args.figure, *fig2)
        print(f'wrote Fig. 2 to {args.figure}')
    if args.json:
        doc = {
            'command': 'silpose bench',
            'frames': frames,
            'seed': args.seed,
            'truth_renderer': renderer,
            'cpu_count': os.cpu_count(),
            'machine': platform.machine(),
            'rows': result_rows,
            'evaluator': evaluator_rows,
        }
        with open(args.json, 'w') as f:
            json.dump(doc, f, indent=2)
        print(f'wrote {args.json}')
    return 0
