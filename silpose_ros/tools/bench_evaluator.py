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
Throughput of the silhouette evaluator, with the numpy reference measured in the same run.

``measure()`` returns table rows; ``silpose bench --evaluator`` prints them, and so does
``silpose bench-evaluator [--json FILE]``.

Each row: ``method`` ("numba_spans" the fast evaluator, "numpy_raster" the reference path: the
exact :mod:`silpose_ros.core.raster` masks scored by
:func:`silpose_ros.core.residual.silhouette_residual`), ``width``, ``height``, ``cameras``,
``batch`` (poses per call), ``poses_per_s``, ``us_per_call`` (mean wall time of one call),
``threads`` (numba threads) and, for the fast rows, ``speedup`` over the reference at the same
resolution. Rates are those of the fastest of several timing windows per row (see ``_timed``). The
poses are seeded plausible poses (:func:`silpose_ros.core.poses.sample_poses`) scored against the
exact silhouettes of one of them, which is what the annealer sees near convergence.

``--chains`` (:func:`measure_chains`) times proposals inside the compiled annealing chains instead,
scored in full and incrementally (:mod:`silpose_ros.core.evaluator_incremental`), the two
interleaved in one process, and checks that both give the same chains. ``--table1 ROWS`` runs
rows of ``silpose bench`` (Table 1) both ways, alternating per row (:func:`measure_table1`).
"""

from __future__ import annotations

import json
import sys
import time
from typing import Iterable, Sequence

import numba
import numpy as np
from silpose_ros.core.anneal import AnnealConfig
from silpose_ros.core.anneal_kernel import run_chains
from silpose_ros.core.avatar import AvatarModel
from silpose_ros.core.cameras import default_rig, working_resolution
from silpose_ros.core.evaluator import SilhouetteEvaluator, warmup
from silpose_ros.core.poses import sample_poses
from silpose_ros.core.raster import render_pose
from silpose_ros.core.residual import silhouette_residual


DEFAULT_RESOLUTIONS = ('80x60', '160x120', '320x240', '640x480')
DEFAULT_BATCHES = (4096, 64, 16, 1)


def _timed(fn, seconds: float, windows: int = 5) -> tuple[int, float]:
    """
    Call fn for about ``seconds`` split into ``windows`` windows.

    Return (calls, elapsed) of the fastest window.

    The best window, not the mean: other load on a shared machine only ever slows a window down, so
    the fastest one is the closest to what the code itself costs.
    """
    best = None
    for _ in range(max(1, windows)):
        calls = 0
        t0 = time.perf_counter()
        while True:
            fn()
            calls += 1
            elapsed = time.perf_counter() - t0
            if elapsed >= seconds / windows:
                break
        if best is None or calls / elapsed > best[0] / best[1]:
            best = (calls, elapsed)
    return best


def measure(
    resolutions: Iterable = DEFAULT_RESOLUTIONS,
    batch: int | Sequence[int] = DEFAULT_BATCHES,
    seconds: float = 1.0,
    rig=None,
    model: AvatarModel | None = None,
    baseline: bool = True,
    seed: int = 0,
) -> list[dict]:
    """
    Measure poses/s of the fast evaluator for every resolution x batch size.

    Plus the numpy reference once per resolution.

    ``rig`` defaults to the built-in 4-camera rig; ``seconds`` is the time spent per row.
    """
    model = model or AvatarModel.load()
    base_rig = rig if rig is not None else default_rig()
    batches = [int(batch)] if np.isscalar(batch) else [int(b) for b in batch]
    if not batches or min(batches) < 1:
        raise ValueError(f'batch sizes must be positive integers, got {batch!r}')
    warmup()
    rows = []
    for res in resolutions:
        w, h = working_resolution(res)
        r = base_rig.at_resolution((w, h))
        pool = sample_poses(model, r, 64, seed=seed)
        ev = SilhouetteEvaluator(r, model)
        observed = render_pose(r, model, pool[0])
        ev.set_observation(observed)
        rng = np.random.default_rng(seed)
        base_pps = None
        if baseline:
            it = iter(range(10**9))

            def ref():
                q = pool[next(it) % len(pool)]
                silhouette_residual(observed, render_pose(r, model, q))

            calls, el = _timed(ref, seconds)
            base_pps = calls / el
            rows.append(
                {
                    'method': 'numpy_raster',
                    'width': w,
                    'height': h,
                    'cameras': len(r),
                    'batch': 1,
                    'poses_per_s': base_pps,
                    'us_per_call': 1e6 * el / calls,
                    'threads': 1,
                }
            )
        for b in batches:
            Q = pool[rng.integers(0, len(pool), b)]
            ev.evaluate(Q)
            calls, el = _timed(lambda: ev.evaluate(Q), seconds)
            pps = calls * b / el
            row = {
                'method': 'numba_spans',
                'width': w,
                'height': h,
                'cameras': len(r),
                'batch': b,
                'poses_per_s': pps,
                'us_per_call': 1e6 * el / calls,
                'threads': numba.get_num_threads(),
            }
            if base_pps:
                row['speedup'] = pps / base_pps
            rows.append(row)
    return rows


def measure_chains(
    resolutions: Iterable = ('160x120', '640x480'),
    rounds: int = 3,
    chains: int = 8,
    nover: float = 5,
    nlimit: float = 2,
    seed: int = 0,
    model: AvatarModel | None = None,
) -> list[dict]:
    """
    Proposals/s inside the annealing chains, full against incremental scoring.

    Per resolution ``chains`` chains (from seeded plausible poses moved onto the observed one's
    position) anneal against the exact silhouettes of one pose to their end, ``rounds`` times each
    way, the two ways alternating so that both see the same machine load. Each row: ``width``,
    ``height``, ``chains``, ``proposals`` (per round), ``full_per_s``, ``incremental_per_s`` and
    their ``ratio`` (wall clock, chains on numba's threads), the same per CPU second of this
    process (``full_per_cpu_s``, ``incremental_per_cpu_s``, ``cpu_ratio``: less sensitive to
    other load on a shared machine) and ``identical`` (same poses, residuals and evaluation counts
    both ways).
    """
    model = model or AvatarModel.load()
    warmup()
    cfg = AnnealConfig(nover=nover, nlimit=nlimit, seed=seed)
    rows = []
    for res in resolutions:
        w, h = working_resolution(res)
        r = default_rig().at_resolution((w, h))
        truth = sample_poses(model, default_rig(), chains + 1, seed=seed + 3)
        ev = SilhouetteEvaluator(r, model)
        ev.set_observation(render_pose(r, model, truth[0]))
        starts = truth[1:].copy()
        starts[:, :2] = truth[0, :2]
        args = (ev, model.lower, model.upper, model.steps, cfg, starts)
        first = {way: run_chains(*args, incremental=way) for way in (False, True)}  # compile
        spent = {False: 0.0, True: 0.0}
        cpu = {False: 0.0, True: 0.0}
        done = {False: 0, True: 0}
        for _ in range(max(1, rounds)):
            for way in (False, True):
                t0, c0 = time.perf_counter(), time.process_time()
                out = run_chains(*args, incremental=way)
                spent[way] += time.perf_counter() - t0
                cpu[way] += time.process_time() - c0
                done[way] += sum(x.evaluations for x in out)
        same = all(
            np.array_equal(a.pose, b.pose)
            and a.residual == b.residual
            and a.evaluations == b.evaluations
            for a, b in zip(first[False], first[True])
        )
        full, incr = done[False] / spent[False], done[True] / spent[True]
        full_cpu, incr_cpu = done[False] / cpu[False], done[True] / cpu[True]
        rows.append(
            {
                'width': w,
                'height': h,
                'chains': len(starts),
                'proposals': done[False] // max(1, rounds),
                'full_per_s': full,
                'incremental_per_s': incr,
                'ratio': incr / full,
                'full_per_cpu_s': full_cpu,
                'incremental_per_cpu_s': incr_cpu,
                'cpu_ratio': incr_cpu / full_cpu,
                'identical': bool(same),
            }
        )
    return rows


def measure_table1(rows: Sequence[int], frames: int = 5, seed: int = 2011) -> list[dict]:
    """
    Rows of Table 1 (``silpose bench``) with the chains scoring in full and incrementally.

    For each row the two runs follow each other. Each result: ``row``, ``width``, ``height``,
    ``frames``, ``seconds_full``, ``seconds_incremental`` (mean per frame), ``ratio``,
    ``speedup_vs_paper_full``, ``speedup_vs_paper_incremental`` and ``identical`` (the same
    residuals, positional errors and evaluation counts).
    """
    from silpose_ros.core import anneal_kernel
    from silpose_ros.tools.bench import run_rows

    saved = anneal_kernel.INCREMENTAL
    out = []
    try:
        for r in rows:
            got = {}
            for way in (False, True):
                anneal_kernel.INCREMENTAL = way
                got[way] = run_rows([int(r)], frames, seed)[0][0]
            a, b = got[False], got[True]
            keys = ('silhouette_residual', 'positional_residual_cm', 'evaluations')
            out.append(
                {
                    'row': a['row'],
                    'width': a['width'],
                    'height': a['height'],
                    'frames': a['frames'],
                    'seconds_full': a['seconds'],
                    'seconds_incremental': b['seconds'],
                    'ratio': a['seconds'] / b['seconds'],
                    'speedup_vs_paper_full': a['speedup_vs_paper'],
                    'speedup_vs_paper_incremental': b['speedup_vs_paper'],
                    'positional_residual_cm': b['positional_residual_cm'],
                    'identical': all(a[k] == b[k] for k in keys),
                }
            )
    finally:
        anneal_kernel.INCREMENTAL = saved
    return out


def _table(head: str, lines: Iterable[str]) -> str:
    return '\n'.join([head, '-' * len(head), *lines])


def format_table1_rows(rows: list[dict]) -> str:
    """Return the rows of :func:`measure_table1` as a fixed-width text table."""
    head = (
        f'{"row":>3} {"resolution":>10} {"frames":>6} {"s/frame full":>12} {"s/frame incr":>12} '
        f'{"ratio":>6} {"vs paper full":>13} {"vs paper incr":>13} {"cm":>6} {"identical":>9}'
    )
    return _table(
        head,
        (
            f'{r["row"]:>3} {str(r["width"]) + "x" + str(r["height"]):>10} {r["frames"]:>6} '
            f'{r["seconds_full"]:>12.3f} {r["seconds_incremental"]:>12.3f} {r["ratio"]:>5.2f}x '
            f'{r["speedup_vs_paper_full"]:>12.0f}x {r["speedup_vs_paper_incremental"]:>12.0f}x '
            f'{r["positional_residual_cm"]:>6.2f} {"yes" if r["identical"] else "NO":>9}'
            for r in rows
        ),
    )


def format_chain_rows(rows: list[dict]) -> str:
    """Return the rows of :func:`measure_chains` as a fixed-width text table."""
    head = (
        f'{"resolution":>10} {"chains":>6} {"proposals":>9} {"full/s":>10} '
        f'{"incremental/s":>13} {"ratio":>6} {"full/cpu-s":>10} {"incr/cpu-s":>10} '
        f'{"ratio":>6} {"identical":>9}'
    )
    return _table(
        head,
        (
            f'{str(r["width"]) + "x" + str(r["height"]):>10} {r["chains"]:>6} '
            f'{r["proposals"]:>9} {r["full_per_s"]:>10,.0f} {r["incremental_per_s"]:>13,.0f} '
            f'{r["ratio"]:>5.2f}x {r["full_per_cpu_s"]:>10,.0f} '
            f'{r["incremental_per_cpu_s"]:>10,.0f} '
            f'{r["cpu_ratio"]:>5.2f}x {"yes" if r["identical"] else "NO":>9}'
            for r in rows
        ),
    )


def format_rows(rows: list[dict]) -> str:
    """Return the rows of :func:`measure` as a fixed-width text table."""
    head = (
        f'{"method":<13} {"resolution":>10} {"cams":>4} {"batch":>6} '
        f'{"poses/s":>11} {"us/call":>10} {"speedup":>8}'
    )
    return _table(
        head,
        (
            f'{r["method"]:<13} {str(r["width"]) + "x" + str(r["height"]):>10} {r["cameras"]:>4} '
            f'{r["batch"]:>6} {r["poses_per_s"]:>11,.0f} {r["us_per_call"]:>10.1f} '
            f'{format(r["speedup"], ".0f") + "x" if "speedup" in r else "":>8}'
            for r in rows
        ),
    )


format_table = format_rows


def add_arguments(p) -> None:
    p.add_argument('--resolutions', nargs='+', default=list(DEFAULT_RESOLUTIONS), metavar='WxH')
    p.add_argument('--batch', nargs='+', type=int, default=list(DEFAULT_BATCHES), metavar='N')
    p.add_argument('--seconds', type=float, default=1.0, help='time per table row (default 1.0)')
    p.add_argument(
        '--no-baseline', action='store_true', help='skip the (slow) numpy reference rows'
    )
    p.add_argument('--json', metavar='FILE', help="also write the rows as JSON ('-' for stdout)")
    p.add_argument(
        '--chains',
        action='store_true',
        help='time proposals inside the annealing chains, full against incremental scoring '
        '(default resolutions 160x120 and 640x480)',
    )
    p.add_argument(
        '--rounds', type=int, default=3, help='--chains: runs per way and resolution (default 3)'
    )
    p.add_argument(
        '--table1',
        metavar='ROWS',
        help='run these rows of Table 1 (e.g. 1,5,11) with full and incremental chains',
    )
    p.add_argument('--frames', type=int, default=5, help='--table1: poses per row (default 5)')


def run(a) -> int:
    try:
        if a.table1:
            rows = measure_table1([int(r) for r in a.table1.split(',') if r.strip()], a.frames)
        elif a.chains:
            res = a.resolutions
            if list(res) == list(DEFAULT_RESOLUTIONS):
                res = ['160x120', '640x480']
            rows = measure_chains(res, a.rounds)
        else:
            rows = measure(a.resolutions, a.batch, a.seconds, baseline=not a.no_baseline)
    except ValueError as exc:
        print(f'silpose bench-evaluator: {exc}', file=sys.stderr)
        return 2
    if a.table1:
        print(format_table1_rows(rows))
    else:
        print(format_chain_rows(rows) if a.chains else format_rows(rows))
    if a.json:
        text = json.dumps(rows, indent=2)
        if a.json == '-':
            print(text)
        else:
            with open(a.json, 'w') as f:
                f.write(text + '\n')
    return 0


def main(argv=None) -> int:
    from silpose_ros.cli import standalone

    return standalone('silpose bench-evaluator', __doc__, add_arguments, run, argv)


if __name__ == '__main__':
    sys.exit(main())
