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
"""

from __future__ import annotations

import json
import sys
import time
from typing import Iterable, Sequence

import numba
import numpy as np
from silpose_ros.core.avatar import AvatarModel
from silpose_ros.core.cameras import default_rig, parse_resolution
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
        w, h = parse_resolution(res)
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


def format_rows(rows: list[dict]) -> str:
    """Return the rows of :func:`measure` as a fixed-width text table."""
    head = (
        f'{"method":<13} {"resolution":>10} {"cams":>4} {"batch":>6} '
        f'{"poses/s":>11} {"us/call":>10} {"speedup":>8}'
    )
    out = [head, '-' * len(head)]
    for r in rows:
        sp = f'{r["speedup"]:.0f}x' if 'speedup' in r else ''
        out.append(
            f'{r["method"]:<13} {str(r["width"]) + "x" + str(r["height"]):>10} {r["cameras"]:>4} '
            f'{r["batch"]:>6} {r["poses_per_s"]:>11,.0f} {r["us_per_call"]:>10.1f} {sp:>8}'
        )
    return '\n'.join(out)


format_table = format_rows


def add_arguments(p) -> None:
    p.add_argument('--resolutions', nargs='+', default=list(DEFAULT_RESOLUTIONS), metavar='WxH')
    p.add_argument('--batch', nargs='+', type=int, default=list(DEFAULT_BATCHES), metavar='N')
    p.add_argument('--seconds', type=float, default=1.0, help='time per table row (default 1.0)')
    p.add_argument(
        '--no-baseline', action='store_true', help='skip the (slow) numpy reference rows'
    )
    p.add_argument('--json', metavar='FILE', help="also write the rows as JSON ('-' for stdout)")


def run(a) -> int:
    try:
        rows = measure(a.resolutions, a.batch, a.seconds, baseline=not a.no_baseline)
    except ValueError as exc:
        print(f'silpose bench-evaluator: {exc}', file=sys.stderr)
        return 2
    print(format_rows(rows))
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
