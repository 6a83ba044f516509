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
Benchmark of camera_sync's per-set work, without a ROS graph.

For four 640x480 colour images, decode the rgb8 message data, subtract the background, rectify and
downscale to the working resolution.

    silpose bench-sync [--sets 40] [--resolution 160x120] [--workers 2] [--backend auto]
                       [--scale 0] [--refine-band 2] [--rig RIG.yaml] [--quality FRAMES]
                       [--json FILE]

The scene is synthetic: a textured background with sensor noise and a person-sized bright ellipse
with a cast shadow (about 12 % of each image foreground). Unless ``--rig`` is given, the built-in
rig gets mild barrel distortion so rectification really remaps (the built-in calibration is
distortion-free, and rectifying it would be free). "Per set" is what the node's worker does for one
synchronised set; "parallel" runs the cameras of a set on ``--workers`` threads as the node does.
"CPU per set" is the process CPU time of one set after another, beside the same for the coarse
mask alone (``refine_band`` 0) and for the camera-resolution path (``background_scale`` 1) in the
same run, and the IoU of each path's silhouettes with the latter's. ``--quality N`` also scores
each path's silhouettes against exact masks of N rendered frames of the demo scene
(:func:`run_quality`).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
import json
import os
import pickle
import platform
import sys
import time

import numpy as np
from silpose_ros.core import images
from silpose_ros.core.background import BackgroundModel, BackgroundParams
from silpose_ros.core.cameras import load_rig, rig_from_dict, working_resolution
from silpose_ros.core.extractor import SilhouetteExtractor
from silpose_ros.pipeline.edges import edge_images


RATE_HZ = 30.0


def _distorted_default_rig():
    from importlib import resources

    import yaml

    spec = yaml.safe_load(
        (resources.files('silpose_ros') / 'data' / 'default_rig.yaml').read_text()
    )
    for cam in spec['cameras']:
        info = dict(cam['camera_info'])
        info['distortion_coefficients'] = {
            'rows': 1,
            'cols': 5,
            'data': [-0.12, 0.03, 0.0, 0.0, 0.0],
        }
        cam['camera_info'] = info
    return rig_from_dict(spec, 'default rig with barrel distortion')


def _scene(cam, n_frames, rng):
    import cv2

    h, w = cam.height, cam.width
    yy, xx = np.mgrid[0:h, 0:w]
    base = np.stack([60 + 120 * xx / w, 80 + 80 * yy / h, 120 + 0 * xx], -1).astype(np.float32)
    base += cv2.GaussianBlur(rng.normal(0, 12, (h, w, 3)).astype(np.float32), (0, 0), 1.5)

    def noisy(img):
        return np.clip(img + rng.normal(0, 3, img.shape).astype(np.float32), 0, 255).astype(
            np.uint8
        )

    frames = np.stack([noisy(base) for _ in range(n_frames)])
    person = np.zeros((h, w), np.uint8)
    cv2.ellipse(person, (w // 2, h // 2), (w // 12, int(h * 0.33)), 0, 0, 360, 1, -1)
    scene = base.copy()
    scene[int(h * 0.8):int(h * 0.88), w // 2:int(w * 0.8)] *= 0.6  # cast shadow on the floor
    scene[person.astype(bool)] = (200, 70, 60)
    return frames, noisy(scene)


def _extractors(rig, scenes, width, height, backend, scale, refine_band=0):
    """Return (extractors learnt from the scenes' empty frames, learning s per camera)."""
    out, learn_s = [], 0.0
    for cam, (frames, _) in zip(rig, scenes):
        model = BackgroundModel(cam.name, backend=backend, refine_band=refine_band)
        ex = SilhouetteExtractor(cam, width, height, model, scale)
        t0 = time.perf_counter()
        ex.learn(frames)
        learn_s += (time.perf_counter() - t0) / len(rig)
        out.append(ex)
    return out, learn_s


def _iou(a, b) -> float:
    return float(sum(int(((x > 0) & (y > 0)).sum()) for x, y in zip(a, b))
                 / max(1, sum(int(((x > 0) | (y > 0)).sum()) for x, y in zip(a, b))))


def run_bench(
    n_sets: int = 40,
    resolution: str = '160x120',
    workers: int = 2,
    backend: str = 'auto',
    rig_file: str | None = None,
    n_frames: int = 20,
    seed: int = 0,
    scale: float = 0.0,
    refine_band: int = 2,
) -> dict:
    rig = load_rig(rig_file) if rig_file else _distorted_default_rig()
    width, height = working_resolution(resolution)
    rng = np.random.default_rng(seed)
    scenes = [_scene(cam, n_frames, rng) for cam in rig]
    extractors, learn_s = _extractors(rig, scenes, width, height, backend, scale, refine_band)
    refine = extractors[0].refine
    msgs = [images.encode_image(person, 'rgb8') for _, person in scenes]

    def one(ex, f):
        img = images.decode_image(f.height, f.width, f.encoding, f.step, f.data, f.is_bigendian)
        return ex.process(img)

    # warm-up: JIT compilation (numba caches it on disk), rectification maps, thread start
    for ex, f in zip(extractors, msgs):
        one(ex, f)
    decoded = [
        ex._to_model_size(images.decode_image(f.height, f.width, f.encoding, f.step, f.data))
        for ex, f in zip(extractors, msgs)
    ]
    # the model that judges the model-size image (the coarse one when refining)
    model = extractors[0].coarse_model() if refine else extractors[0].model

    def timed(fn, repeats):
        """
        (median, min) in ms.

        The median is what to expect, the minimum what an idle machine gives.
        """
        out = []
        for _ in range(repeats):
            t = time.perf_counter()
            fn()
            out.append(time.perf_counter() - t)
        return 1e3 * float(np.median(out)), 1e3 * float(np.min(out))

    def cpu_per_set(*paths):
        """
        Process CPU time per set of each path, ms, one set after another on this thread.

        The paths take turns, a few sets each, so a change in the machine's load falls on all.
        """
        spent, rounds = [0.0] * len(paths), max(1, n_sets // 4)
        for _ in range(rounds):
            for k, exs in enumerate(paths):
                t = time.process_time()
                for _ in range(4):
                    for ex, f in zip(exs, msgs):
                        one(ex, f)
                spent[k] += time.process_time() - t
        return [1e3 * v / (4 * rounds) for v in spent]

    reps = max(5, n_sets)
    # the camera-resolution path (background_scale 1) in the same run, as the baseline, and the
    # coarse mask alone (refine_band 0) beside a coarse-to-fine run
    full, _ = (extractors, 0) if extractors[0].scale == 1.0 else _extractors(
        rig, scenes, width, height, backend, 1.0)
    coarse = _extractors(rig, scenes, width, height, backend, scale)[0] if refine else None
    for exs in (full, coarse or []):
        for ex, f in zip(exs, msgs):
            one(ex, f)  # warm-up
    # The coarse mask alone takes turns with the coarse-to-fine path; the camera-resolution path
    # runs on its own, since its models (ten times the memory) would push theirs out of the cache.
    cpu_ms, *cpu_coarse_ms = cpu_per_set(extractors, *([coarse] if refine else []))
    cpu_coarse_ms = cpu_coarse_ms[0] if refine else None
    cpu_full_ms = cpu_per_set(full)[0] if full is not extractors else cpu_ms
    # what camera_sync adds while the estimator wants edge maps (edge_weight > 0): the same
    # decoded images and silhouettes, one set after another
    frames = [images.decode_image(f.height, f.width, f.encoding, f.step, f.data) for f in msgs]
    sils = [one(ex, f) for ex, f in zip(extractors, msgs)]
    edge_images(list(rig.cameras), frames, sils)  # warm-up: the resampled rectification maps
    t = time.process_time()
    for _ in range(n_sets):
        edge_images(list(rig.cameras), frames, sils)
    cpu_edges_ms = 1e3 * (time.process_time() - t) / n_sets
    sils_full = [one(ex, f) for ex, f in zip(full, msgs)]
    agreement = _iou([one(ex, f) for ex, f in zip(extractors, msgs)], sils_full)
    agreement_coarse = _iou([one(ex, f) for ex, f in zip(coarse, msgs)], sils_full) if refine \
        else None
    shrink_ms, _ = timed(lambda: extractors[0]._to_model_size(
        images.decode_image(msgs[0].height, msgs[0].width, 'rgb8', msgs[0].step, msgs[0].data)),
        reps)
    load = os.getloadavg()[0] if hasattr(os, 'getloadavg') else float('nan')
    fg_ms, fg_min = timed(lambda: model.foreground(decoded[0]), reps)
    seg_ms, seg_min = timed(lambda: model.segment(decoded[0]), reps)
    empty = model.frames[-1]
    empty_ms, empty_min = timed(lambda: model.segment(empty), reps)
    frame0 = images.decode_image(msgs[0].height, msgs[0].width, 'rgb8', msgs[0].step, msgs[0].data)
    # the coarse-to-fine path's extra: the coarse mask's band, then the rim at camera resolution
    fine_ms, fine_min = timed(lambda: extractors[0].coverage(frame0), reps) if refine else (
        None, None)
    decode_ms, _ = timed(
        lambda: images.decode_image(
            msgs[0].height, msgs[0].width, 'rgb8', msgs[0].step, msgs[0].data
        ),
        reps,
    )
    mask = model.segment(decoded[0])
    post_ms, _ = timed(lambda: extractors[0].downscale(mask), reps)
    seq_ms, seq_min = timed(lambda: [one(ex, f) for ex, f in zip(extractors, msgs)], n_sets)
    with ThreadPoolExecutor(max_workers=workers) as pool:
        list(pool.map(one, extractors, msgs))
        par_ms, par_min = timed(lambda: list(pool.map(one, extractors, msgs)), n_sets)
    budget = 1e3 / RATE_HZ
    # one camera's background: what camera_sync holds, and what process-bag sends each --jobs
    # worker (the coarse model is learnt again there from the fine one)
    held = extractors[0].model.nbytes + (extractors[0].coarse_model().nbytes if refine else 0)
    sent = len(pickle.dumps(extractors[0].model, protocol=pickle.HIGHEST_PROTOCOL))
    return {
        'load_average_1min': load,
        'kde_ms_per_image_min': fg_min,
        'background_subtraction_ms_per_image_min': seg_min,
        'background_subtraction_ms_per_empty_image': empty_ms,
        'background_subtraction_ms_per_empty_image_min': empty_min,
        'ms_per_set_sequential_min': seq_min,
        'ms_per_set_parallel_min': par_min,
        'cameras': len(rig),
        'camera_size': f'{rig[0].width}x{rig[0].height}',
        'channels': 3,
        'resolution': f'{width}x{height}',
        'backend': extractors[0].model.backend,
        'background_frames': n_frames,
        'background_scale': scale,
        'refine_band': refine_band if refine else 0,
        'model_size': '%dx%d' % extractors[0].model_size,
        'foreground_fraction': float(mask.mean()),
        'workers': workers,
        'sets': n_sets,
        'cpu_count': os.cpu_count(),
        'machine': platform.processor() or platform.machine(),
        'learn_ms_per_camera': 1e3 * learn_s,
        'model_mb_per_camera': held / 1e6,
        'model_pickle_mb_per_camera': sent / 1e6,
        'decode_ms_per_image': decode_ms,
        'kde_ms_per_image': fg_ms,
        'background_subtraction_ms_per_image': seg_ms,
        'rectify_downscale_ms_per_image': post_ms,
        'ms_per_set_sequential': seq_ms,
        'ms_per_set_parallel': par_ms,
        'area_downscale_ms_per_image': shrink_ms,
        'coarse_to_fine_ms_per_image': fine_ms,
        'coarse_to_fine_ms_per_image_min': fine_min,
        'cpu_ms_per_set': cpu_ms,
        'cpu_ms_per_set_edge_maps': cpu_edges_ms,
        'cpu_ms_per_set_camera_resolution': cpu_full_ms,
        'cpu_ms_per_set_coarse_only': cpu_coarse_ms,
        'iou_vs_camera_resolution': agreement,
        'iou_coarse_only_vs_camera_resolution': agreement_coarse,
        'budget_ms_per_set_at_30hz': budget,
        'keeps_up_with_30hz': bool(par_ms < budget),
    }


def format_table(r: dict) -> str:
    rows = [
        ('decode rgb8 (ms/image)', r['decode_ms_per_image'], None),
        ('area downscale to the model size (ms/image)', r['area_downscale_ms_per_image'], None),
        ('KDE + shadow test (ms/image)', r['kde_ms_per_image'], r['kde_ms_per_image_min']),
        (
            'background subtraction incl. clean-up (ms/image)',
            r['background_subtraction_ms_per_image'],
            r['background_subtraction_ms_per_image_min'],
        ),
        (
            '  same, empty scene (ms/image)',
            r['background_subtraction_ms_per_empty_image'],
            r['background_subtraction_ms_per_empty_image_min'],
        ),
        ('rectify + downscale (ms/image)', r['rectify_downscale_ms_per_image'], None),
    ]
    if r['refine_band']:
        rows.append(('coarse mask + its rim at camera resolution (ms/image)',
                     r['coarse_to_fine_ms_per_image'], r['coarse_to_fine_ms_per_image_min']))
    rows += [
        (
            f'per set of {r["cameras"]}, sequential (ms)',
            r['ms_per_set_sequential'],
            r['ms_per_set_sequential_min'],
        ),
        (
            f'per set of {r["cameras"]}, {r["workers"]} threads (ms)',
            r['ms_per_set_parallel'],
            r['ms_per_set_parallel_min'],
        ),
    ]
    w = max(len(k) for k, *_ in rows)
    lines = [
        f'camera_sync per-set benchmark: {r["cameras"]} x {r["camera_size"]} colour -> '
        f'{r["resolution"]}, '
        f'{r["backend"]} backend, model at {r["model_size"]}, {r["background_frames"]} background '
        'frames, '
        f'{100 * r["foreground_fraction"]:.0f} % foreground, {r["cpu_count"]} CPUs'
    ]
    lines.append(f'  {"":<{w}}  {"median":>8}  {"min":>8}')
    lines += [f'  {k:<{w}}  {v:8.2f}  {"" if m is None else f"{m:8.2f}"}' for k, v, m in rows]
    fine = (f', its rim re-decided at {r["camera_size"]}: refine_band {r["refine_band"]}'
            if r['refine_band'] else '')
    coarse = (f'; {r["cpu_ms_per_set_coarse_only"]:.2f} with the coarse mask alone (refine_band 0)'
              if r['refine_band'] else '')
    lines.append(f'  CPU per set, same run: {r["cpu_ms_per_set"]:.2f} core-ms (model at '
                 f'{r["model_size"]}{fine}){coarse}; '
                 f'{r["cpu_ms_per_set_camera_resolution"]:.2f} with the model at '
                 f'{r["camera_size"]} (background_scale 1)')
    lines.append(f'  background model per camera: {r["model_mb_per_camera"]:.1f} MB '
                 f'(pickled for a --jobs worker: {r["model_pickle_mb_per_camera"]:.1f} MB), '
                 f'learnt in {r["learn_ms_per_camera"]:.0f} ms')
    lines.append(f'  edge maps (published while subscribed, for edge_weight > 0): '
                 f'{r["cpu_ms_per_set_edge_maps"]:.2f} core-ms per set more')
    lines.append(f'  silhouettes vs the background_scale 1 path: IoU '
                 f'{r["iou_vs_camera_resolution"]:.3f}' + (
                     f' (refine_band 0: {r["iou_coarse_only_vs_camera_resolution"]:.3f})'
                     if r['refine_band'] else ''))
    lines.append(f'  load average during the run: {r["load_average_1min"]:.2f}')
    verdict = 'keeps up with' if r['keeps_up_with_30hz'] else 'does NOT keep up with'
    # the verdict uses the median with the node's thread count
    lines.append(f'  {verdict} 30 Hz (budget {r["budget_ms_per_set_at_30hz"]:.1f} ms per set)')
    return '\n'.join(lines)


def add_arguments(ap) -> None:
    ap.add_argument('--sets', type=int, default=40, help='timed sets (default 40)')
    ap.add_argument('--resolution', default='160x120', help='working resolution (default 160x120)')
    ap.add_argument(
        '--workers',
        type=int,
        default=2,
        help="threads per set, as the node's 'workers' (default 2)",
    )
    ap.add_argument('--backend', default='auto', choices=['auto', 'numba', 'numpy'])
    ap.add_argument('--frames', type=int, default=20, help='background frames (default 20)')
    ap.add_argument(
        '--scale',
        type=float,
        default=0.0,
        help="background model scale, as the node's 'background_scale' (default 0: the "
        'working resolution; 1: the camera resolution)',
    )
    ap.add_argument('--refine-band', type=int, default=2,
                    help="as the node's 'refine_band' (default 2; 0: the coarse mask alone)")
    ap.add_argument(
        '--rig', default=None, help='rig YAML (default: built-in rig with mild distortion)'
    )
    ap.add_argument('--quality', type=int, default=0, metavar='FRAMES',
                    help='also score the silhouettes of each path against exact masks of this '
                    'many rendered frames of the demo scene (needs EGL; default 0: off)')
    ap.add_argument('--json', default=None, metavar='FILE', help='also write the numbers as JSON')


QUALITY_PATHS = {  # name: (background_scale, edge_coverage, refine_band)
    'background_scale 0, refine_band 2 (default)': (0.0, 0.4, 2),
    'background_scale 0, refine_band 0': (0.0, 0.4, 0),
    'background_scale 0, edge_coverage 0, refine_band 0': (0.0, 0.0, 0),
    'background_scale 1, edge_coverage 0 (the old default)': (1.0, 0.0, 0),
}


def run_quality(n_frames: int = 20, resolution: str = '160x120', seed: int = 1) -> dict:
    """
    Score each camera_sync path (:data:`QUALITY_PATHS`) by its IoU with exact masks of the demo.

    The room and the walking avatar are rendered with sensor noise (sim/scene.py), the exact
    masks with the mesh renderer (sim/render.py) and area-downscaled like camera_sync's.
    """
    from silpose_ros.core.avatar import AvatarModel
    from silpose_ros.core.cameras import default_rig, downscale_mask
    from silpose_ros.sim.render import Renderer
    from silpose_ros.sim.scene import room_images
    from silpose_ros.tools.demo_motion import demo_motion

    rig, model = default_rig(), AvatarModel.load()
    width, height = working_resolution(resolution)
    rng = np.random.default_rng(seed)
    empty = [room_images(rig, None, rng, model=model) for _ in range(20)]
    poses = demo_motion(model, rig, n_frames, seed=seed)
    scenes = [room_images(rig, q, rng, model=model) for q in poses]
    with Renderer(rig, model) as ren:
        truth = [[downscale_mask(m, width, height) for m in ren.silhouettes(q)] for q in poses]
    out = {}
    for name, (scale, edge, band) in QUALITY_PATHS.items():
        params = BackgroundParams(edge_coverage=edge, refine_band=band)
        exs = [SilhouetteExtractor(c, width, height, BackgroundModel(c.name, params), scale)
               for c in rig]
        for k, ex in enumerate(exs):
            ex.learn([f[k] for f in empty], params)
        ious, sizes = [], []
        for imgs, tr in zip(scenes, truth):
            sils = [ex.process(img) for ex, img in zip(exs, imgs)]
            ious.append(_iou(sils, tr))
            sizes.append(sum(int((s > 0).sum()) for s in sils) / sum(int(t.sum()) for t in tr))
        out[name] = {'iou_mean': float(np.mean(ious)), 'iou_min': float(np.min(ious)),
                     'size_vs_truth': float(np.mean(sizes))}
    return {'frames': n_frames, 'resolution': resolution, 'paths': out}


def format_quality(q: dict) -> str:
    lines = [f'silhouettes against exact masks of the demo scene ({q["frames"]} frames, '
             f'{q["resolution"]}, 4 cameras):']
    w = max(len(k) for k in q['paths'])
    lines.append(f'  {"path":<{w}}  {"IoU mean":>8}  {"IoU min":>8}  {"size/truth":>10}')
    for k, v in q['paths'].items():
        lines.append(f'  {k:<{w}}  {v["iou_mean"]:8.3f}  {v["iou_min"]:8.3f}  '
                     f'{v["size_vs_truth"]:10.3f}')
    return '\n'.join(lines)


def run(a) -> int:
    try:
        working_resolution(a.resolution)
    except ValueError as exc:
        sys.stderr.write(f'silpose bench-sync: --resolution: {exc}\n')
        return 2
    r = run_bench(a.sets, a.resolution, a.workers, a.backend, a.rig, a.frames, scale=a.scale,
                  refine_band=a.refine_band)
    sys.stdout.write(format_table(r) + '\n')
    if a.quality:
        r['quality'] = run_quality(a.quality, a.resolution)
        sys.stdout.write(format_quality(r['quality']) + '\n')
    if a.json:
        with open(a.json, 'w') as fh:
            json.dump(r, fh, indent=2)
    return 0


def main(argv=None) -> int:
    from silpose_ros.cli import standalone

    return standalone('silpose bench-sync', __doc__, add_arguments, run, argv)


if __name__ == '__main__':
    raise SystemExit(main())
