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
The report of ``silpose demo`` (:mod:`silpose_ros.tools.demo`): summary, tables and figure.

The summary of a run's per-frame records and its printout, the ``--bench`` table, and the figure
like the paper's Fig. 1 (rows: cameras; columns: colour image, silhouette, estimated avatar over
the image, residual image).
"""

import numpy as np


CELL = (320, 240)  # figure cell size


def summarise(records, frames, mode, resolution, nover, nlimit, motion_seconds, sync_ms) -> dict:
    """
    Return the summary of a run: error, residual, speed.

    ``records``: the per-frame records of the frames estimated out of ``frames``; ``sync_ms``:
    camera_sync's median time per set.
    """
    err = np.array([r['error_cm'] for r in records])
    res = np.array([r['residual'] for r in records if r['residual'] is not None])
    secs = np.array([r['frame_seconds'] for r in records if r['frame_seconds'] is not None])
    evals = np.array([r['evaluations'] for r in records if r['evaluations'] is not None])
    # the first frame of tracking mode has no previous pose and searches like single mode
    track = secs[1:] if (mode == 'tracking' and len(secs) > 1) else secs
    return {
        'frames': frames,
        'frames_estimated': len(records),
        'mode': mode,
        'resolution': f'{resolution[0]}x{resolution[1]}',
        'nover': nover,
        'nlimit': nlimit,
        'error_cm_mean': float(err.mean()),
        'error_cm_median': float(np.median(err)),
        'error_cm_max': float(err.max()),
        'residual_mean': float(res.mean()) if res.size else None,
        'seconds_per_frame_mean': float(secs.mean()) if secs.size else None,
        'estimator_fps': float(1.0 / secs.mean()) if secs.size else None,
        'estimator_fps_after_first': float(1.0 / track.mean()) if track.size else None,
        'pipeline_fps': len(records) / motion_seconds
        if motion_seconds > 0
        else None,
        'evaluations_per_frame': float(evals.mean()) if evals.size else None,
        'evaluations_per_second': float(evals.sum() / secs.sum())
        if secs.size and secs.sum() > 0
        else None,
        'camera_sync_ms_per_set': sync_ms,
    }


def print_summary(s, figure):
    def f(v, fmt):
        return 'n/a' if v is None else format(v, fmt)

    print(
        f'summary: {s["frames_estimated"]}/{s["frames"]} frames estimated ({s["mode"]}, '
        f'{s["resolution"]}, '
        f'nover {s["nover"]}, nlimit {s["nlimit"]})'
    )
    print(
        f'  positional error  mean {s["error_cm_mean"]:.2f} cm, median '
        f'{s["error_cm_median"]:.2f} cm, '
        f'max {s["error_cm_max"]:.2f} cm'
    )
    print(f'  silhouette residual mean {f(s["residual_mean"], ".4f")}')
    print(
        f'  estimator {f(s["estimator_fps"], ".2f")} fps '
        f'({f(s["seconds_per_frame_mean"], ".3f")} s per '
        f'frame; {f(s["estimator_fps_after_first"], ".2f")} fps after the first), '
        f'{f(s["evaluations_per_second"], ".0f")} evaluations/s'
    )
    print(
        f'  pipeline {f(s["pipeline_fps"], ".2f")} fps end to end (rendering, camera_sync '
        f'{f(s["camera_sync_ms_per_set"], ".1f")} ms per set median, estimation); total '
        f'{s["wall_seconds"]:.1f} s'
    )
    if figure:
        print(f'wrote {figure}')


def print_bench(b, s):
    c = b['camera_sync']
    rows = [
        (
            'camera_sync',
            f'{c["cameras"]} x {c["camera_resolution"]} rgb8 -> {c["output_resolution"]} @ 30 '
            'Hz',
            f'{c["ms_per_set_mean"]:.1f} ms/set (p95 {c["ms_per_set_p95"]:.1f}); '
            f'{c["sets_published"]}/'
            f'{c["sets_sent"]} sets; keeps up: {"yes" if c["keeps_up"] else "no"}',
        ),
        (
            'estimator',
            f'{s["mode"]} {s["resolution"]} nover {s["nover"]} nlimit {s["nlimit"]}',
            f'{s["estimator_fps_after_first"] or float("nan"):.2f} fps, error mean '
            f'{s["error_cm_mean"]:.2f} cm / '
            f'median {s["error_cm_median"]:.2f} cm, '
            f'{s["evaluations_per_second"] or float("nan"):.0f} eval/s',
        ),
    ]
    w0, w1 = max(len(r[0]) for r in rows), max(len(r[1]) for r in rows)
    print(f'\n{"stage":<{w0}}  {"workload":<{w1}}  result')
    for r in rows:
        print(f'{r[0]:<{w0}}  {r[1]:<{w1}}  {r[2]}')


def compose_figure(imgs, sils, over, resid, avatar_masks, resolution, caption) -> np.ndarray:
    """
    Return the Fig. 1-like composite (RGB): one row per camera, four columns, titles and a caption.

    Columns: the colour image, the silhouette, the estimated avatar over the image (``over``) and
    the residual image, cut from ``resid`` (the estimator's residual image topic, cameras side by
    side 2 px apart) or, where that gave nothing, computed from the silhouette and the avatar's
    masks (``avatar_masks()``, per camera). ``sils`` may be None or hold None for a camera.
    """
    import cv2
    from silpose_ros.core.residual import residual_image

    w, h = resolution
    rows = []
    for c in range(len(imgs)):
        sil = sils[c] if sils is not None and sils[c] is not None else np.zeros((h, w), bool)
        if resid is not None:
            res_img = resid[:, c * (w + 2):c * (w + 2) + w]
        else:  # the residual image topic gave nothing: compute the same picture here
            res_img = residual_image(sil, avatar_masks()[c])
        cells = [
            imgs[c],
            np.repeat((sil.astype(np.uint8) * 255)[:, :, None], 3, axis=2),
            over[c],
            res_img,
        ]
        interp = [cv2.INTER_AREA, cv2.INTER_NEAREST, cv2.INTER_AREA, cv2.INTER_NEAREST]
        rows.append(
            np.concatenate(
                [
                    cv2.resize(np.ascontiguousarray(x), CELL, interpolation=i)
                    for x, i in zip(cells, interp)
                ],
                axis=1,
            )
        )
    body = np.concatenate(rows, axis=0)
    header = np.full((36, body.shape[1], 3), 255, np.uint8)
    titles = ('(a) camera image', '(b) silhouette', '(c) estimated avatar', '(d) residual')
    for i, t in enumerate(titles):
        cv2.putText(
            header,
            t,
            (i * CELL[0] + 10, 25),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.65,
            (0, 0, 0),
            1,
            cv2.LINE_AA,
        )
    footer = np.full((30, body.shape[1], 3), 255, np.uint8)
    cv2.putText(
        footer,
        caption,
        (10, 20),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.5,
        (0, 0, 0),
        1,
        cv2.LINE_AA,
    )
    return np.concatenate([header, body, footer], axis=0)
