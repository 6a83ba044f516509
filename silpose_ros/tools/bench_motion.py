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
``silpose bench --motion``: accuracy on real motion and on bodies that are not the avatar.

Real mocap clips (``../shared/data/mocap``: CMU subject 131 and Bandai Namco BVH) pose bodies of
other proportions and another surface (``silpose_ros.core.anatomy``,
``silpose_ros.sim.body_mesh``). Each frame is rendered into scene.py's room as colour images with
sensor noise, cut by camera_sync's own background model (learnt from empty-room images; the
camera_sync parameters of the preset) and downscaled to the working resolution. The estimator
(default avatar, the balanced preset) runs frame by frame in single and in tracking mode. Scores:
the 12 anatomical keypoints of ``anatomy.KEYPOINTS``, defined alike on both sides. Clips and bodies
are split into a development set and a held-out set, fixed here.
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass, replace
from importlib import resources
import json
import os
from pathlib import Path
import platform
import sys
import time

import numpy as np

from silpose_ros.core import anatomy
from silpose_ros.core.avatar import AvatarModel
from silpose_ros.core.bvh import load_bvh
from silpose_ros.core.cameras import downscale_mask, load_rig, working_resolution
from silpose_ros.core.edge_cue import edge_distance_map
from silpose_ros.core.estimator import PoseEstimator, SilhouetteMissing
from silpose_ros.pipeline import params
from silpose_ros.pipeline.presets import PARAMS_HELP
from silpose_ros.tools.bench_motion_check import format_search_table, SearchCheck

DATA_DIR = Path(__file__).resolve().parents[2].parent / 'shared' / 'data' / 'mocap'
DEV, HELD_OUT, EXTRA = 'dev', 'held-out', 'extra'


@dataclass(frozen=True)
class Clip:
    """A mocap clip of the catalogue: its file under the data folder, metres per unit and split."""

    name: str
    path: str
    scale: float
    split: str
    what: str


CLIPS = {c.name: c for c in (
    Clip('walk', 'bandai_namco/dataset-1_walk_normal_001.bvh', 0.01, DEV, 'Bandai Namco walk'),
    Clip('hop', 'cmu/bvh_cgspeed/scaled_131_03.bvh', 1.0, DEV, 'CMU 131_03 start-hop-stop'),
    Clip('kick', 'bandai_namco/dataset-1_kick_normal_001.bvh', 0.01, DEV, 'Bandai Namco kick'),
    Clip('run', 'bandai_namco/dataset-1_run_normal_001.bvh', 0.01, HELD_OUT,
         'Bandai Namco run (0.8 s)'),
    Clip('dance', 'bandai_namco/dataset-1_dance-short_normal_001.bvh', 0.01, HELD_OUT,
         'Bandai Namco dance'),
    Clip('bow', 'bandai_namco/dataset-1_bow_normal_001.bvh', 0.01, HELD_OUT, 'Bandai Namco bow'),
    Clip('cmu_walk', 'cmu/bvh_cgspeed/scaled_131_01.bvh', 1.0, EXTRA,
         'CMU 131_01 start-walk-stop'),
    Clip('punch', 'bandai_namco/dataset-1_punch_normal_001.bvh', 0.01, EXTRA,
         'Bandai Namco punch'),
    Clip('byebye', 'bandai_namco/dataset-1_byebye_normal_001.bvh', 0.01, EXTRA,
         'Bandai Namco wave'),
)}

# Bodies: stature, segment factors against the avatar's proportions (anatomy.make_body), girth,
# clothes.
_BODY = anatomy.make_body
BODIES = {b.name: (split, b) for split, b in (
    (DEV, _BODY('short_stocky', 1.58, {'leg': 0.91, 'trunk': 1.08, 'upper_arm': 0.95,
                                       'forearm': 0.92, 'shoulder_width': 1.06, 'hip_width': 1.12},
                girth=1.15, head=1.05, clothing='green')),
    (DEV, _BODY('tall_slim', 1.92, {'leg': 1.10, 'trunk': 0.92, 'upper_arm': 1.06, 'forearm': 1.10,
                                    'shoulder_width': 0.90, 'hip_width': 0.92},
                girth=0.88, head=0.95, clothing='yellow')),
    (DEV, _BODY('broad', 1.74, {'leg': 0.97, 'trunk': 1.04, 'upper_arm': 0.87, 'forearm': 0.95,
                                'shoulder_width': 1.14, 'hip_width': 1.0},
                girth=1.06, clothing='default')),
    (HELD_OUT, _BODY('long_legs', 1.86, {'leg': 1.14, 'trunk': 0.88, 'upper_arm': 1.0,
                                         'forearm': 1.04, 'shoulder_width': 0.92,
                                         'hip_width': 0.87},
                     girth=0.95, clothing='purple')),
    (HELD_OUT, _BODY('long_arms', 1.64, {'leg': 0.95, 'trunk': 1.05, 'upper_arm': 1.13,
                                         'forearm': 1.10, 'shoulder_width': 0.86,
                                         'hip_width': 1.15},
                     girth=1.0, head=1.04, clothing='teal')),
)}
RIGS = {'default': None, 'mixed': 'bench_rig_mixed.yaml'}
MODES = ('single', 'tracking')
QUICK = {'clips': ['walk'], 'bodies': ['broad'], 'rigs': ['default'], 'frames': 6}
DEFAULT_FRAMES = 30
DEFAULT_RATE = 15.0  # Hz: a clip's frames are taken at about this rate (stride = fps / rate)
FIT_CLIP, FIT_SETS, FIT_ROUNDS = 'walk', 8, 2  # --fit-body: sets spread over a dev clip


def add_arguments(parser):
    """Add the motion benchmark's options (to ``silpose bench``, or to a parser of its own)."""
    g = parser.add_argument_group('motion benchmark (--motion)')
    g.add_argument('--clips', default='dev,held-out',
                   help=f'clips or splits, comma-separated: {", ".join(CLIPS)}, dev, held-out, '
                        'all (default dev,held-out)')
    g.add_argument('--bodies', default='dev,held-out',
                   help=f'bodies or splits: {", ".join(BODIES)}, dev, held-out (default both '
                        'splits; a clip runs with the bodies of its own split)')
    g.add_argument('--rigs', default='default,mixed',
                   help=f'rigs: {", ".join(RIGS)} (default both)')
    g.add_argument('--modes', default='single,tracking',
                   help='estimator modes (default single,tracking)')
    g.add_argument('--clip-frames', type=int, default=None,
                   help=f'frames per clip (default {DEFAULT_FRAMES}): the window where the joints '
                        'move most')
    g.add_argument('--stride', type=int, default=None,
                   help='take every STRIDE-th frame of a clip (default: about '
                        f'{DEFAULT_RATE:g} frames/s)')
    g.add_argument('--resolution', default=None,
                   help="working resolution (default: the preset's, 160x120)")
    g.add_argument('--params', action='append', metavar='FILE',
                   help=f'parameter files for camera_sync and the estimator, {PARAMS_HELP} '
                        '(default: the balanced preset; --live: the live one)')
    g.add_argument('--allow-unknown-params', action='store_true',
                   help='go on when a node section of --params has an unknown key')
    g.add_argument('--avatar', metavar='FILE',
                   help='avatar file for the estimator (default: the built-in)')
    g.add_argument('--avatar-height', default=None,
                   help="body height of the avatar, m, or 'truth' for each body's stature "
                        "(default: the parameter body_height; 0: the avatar file's own height)")
    g.add_argument('--silhouettes', choices=('background', 'exact'), default='background',
                   help='cut by the background model from colour images (default), or the exact '
                        'rendered masks (no segmentation error)')
    g.add_argument('--all-pairs', action='store_true',
                   help='run every chosen clip with every chosen body (default: each body with '
                        'the clips of its own split)')
    g.add_argument('--fit-body', action='store_true',
                   help='also fit the body first (silpose_ros.core.body_fit) per body and rig, on '
                        '--fit-sets frames spread over --fit-clip with the silhouettes of the '
                        'benchmark, and run every clip with the fitted body too')
    g.add_argument('--fitted-only', action='store_true',
                   help='with --fit-body: run the clips with the fitted bodies only, not also '
                        'with the default body')
    g.add_argument('--fit-clip', default=FIT_CLIP,
                   help=f'the clip the fit sees (default {FIT_CLIP}, a development clip)')
    g.add_argument('--fit-sets', type=int, default=FIT_SETS,
                   help=f'sets the fit sees, spread over the clip (default {FIT_SETS})')
    g.add_argument('--fit-rounds', type=int, default=FIT_ROUNDS,
                   help=f'shape rounds after the height scan (default {FIT_ROUNDS})')
    g.add_argument('--edge-weight', type=float, default=None,
                   help='the estimator parameter edge_weight (the edge cue of the colour images; '
                        "default: the preset's, 0)")
    g.add_argument('--seeds', type=int, default=1,
                   help='annealing seeds per run (the parameter seed, seed + 1, ...): each row is '
                        'the mean over them, with the mean of each seed in the JSON (default 1); '
                        'one seed differs from another by tenths of a cm per run, so compare '
                        'modes over several')
    g.add_argument('--search-check', action='store_true',
                   help='also tell search failures from model failures: per frame (first seed), '
                        'search from the pose nearest the true keypoints and compare residuals '
                        '(a keypoint fit and one tracking frame more per frame)')
    g.add_argument('--data', metavar='DIR', default=str(DATA_DIR),
                   help='the mocap folder (default ../shared/data/mocap)')


def _select(text: str, catalogue, splits: dict, what: str) -> list[str]:
    out = []
    for item in (t.strip() for t in text.split(',') if t.strip()):
        if item == 'all':
            out += [n for n in catalogue if splits[n] != EXTRA]
        elif item in (DEV, HELD_OUT, EXTRA):
            out += [n for n in catalogue if splits[n] == item]
        elif item in catalogue:
            out.append(item)
        else:
            raise SystemExit(f'silpose bench --motion: unknown {what} {item!r}; known: '
                             f'{", ".join(catalogue)}')
    return list(dict.fromkeys(out))


def load_clip(clip: Clip, data_dir, frames: int, stride: int | None):
    """
    Return the motion source of a clip's window, or the reason it cannot be had.

    The window is the ``frames`` frames (every ``stride``-th) where the source's joints move most.
    """
    path = Path(data_dir) / clip.path
    if not path.is_file():
        return None, f'{path} is absent (the mocap data folder is not here)'
    bvh = load_bvh(path)
    stride = stride or max(1, round(bvh.fps / DEFAULT_RATE))
    src = anatomy.source_from_bvh(bvh, clip.scale, frames=slice(0, None, stride))
    n = len(src['left_hip'])
    moving = np.stack([v for v in src.values() if v is not None], axis=1)
    speed = np.linalg.norm(np.diff(moving, axis=0), axis=-1).mean(axis=1)
    count = min(frames, n)
    if count > 1:
        sums = np.convolve(speed, np.ones(count - 1), mode='valid')
    else:
        sums = np.zeros(n)
    start = int(np.argmax(sums)) if count > 1 else 0
    window = {k: (None if v is None else v[start:start + count]) for k, v in src.items()}
    # The pelvis travel along the room's long axis (its principal direction), centred in the room.
    hips = 0.5 * (window['left_hip'] + window['right_hip'])[:, :2]
    cov = np.cov((hips - hips.mean(axis=0)).T) if count > 2 else np.eye(2)
    major = np.linalg.eigh(cov)[1][:, -1]
    heading = -float(np.arctan2(major[1], major[0]))
    info = {'file': str(path), 'fps': bvh.fps, 'stride': stride, 'start_frame': start * stride,
            'frames': count, 'seconds': count * stride / bvh.fps, 'heading': heading}
    return (window, info), ''


class Scene:
    """One rig's renderers and background models: colour images of a body, cut into silhouettes."""

    def __init__(self, rig, resolution, camera_values: dict, seed: int):
        from silpose_ros.sim.mesh_render import MeshMasks, MeshScene
        self._classes = (MeshMasks, MeshScene)
        self.rig = rig
        self.resolution = resolution
        self.camera_values = camera_values
        self.seed = seed
        self._body = None

    def use_body(self, mesh):
        """Make renderers for this body's mesh; learn the background from the empty room (once)."""
        from silpose_ros.core.extractor import SilhouetteExtractor
        masks_cls, scene_cls = self._classes
        if self._body is not None:
            for r in self._body:
                r.release()
        scene = scene_cls(self.rig, mesh.triangles, mesh.colors)
        masks = masks_cls(self.rig, mesh.triangles, mesh.vertex_count, ctx=scene.ctx)
        self._body = (masks, scene)
        if not hasattr(self, 'extractors'):
            w, h = self.resolution
            bg = params.background_params(self.camera_values)
            n = int(self.camera_values['background_frames'])
            empty = [scene.render(None, rng=self.seed + 1000 + i) for i in range(n)]
            scale = float(self.camera_values['background_scale'])
            self.extractors = [SilhouetteExtractor(c, w, h, scale=scale) for c in self.rig.cameras]
            for i, ex in enumerate(self.extractors):
                ex.learn([e[i] for e in empty], bg)

    def silhouettes(self, mesh, vertices, frame: int, how: str):
        """Return (silhouettes at the working resolution, exact masks there) of one frame."""
        from silpose_ros.sim.body_mesh import vertex_normals
        masks, scene = self._body
        w, h = self.resolution
        exact = [downscale_mask(m, w, h) for m in masks.masks(vertices)]
        self.edges = None  # the edge distance maps of the colour images (edge_cue), if any
        if how == 'exact':
            return exact, exact
        images = scene.render(vertices, vertex_normals(vertices, mesh.triangles),
                              rng=self.seed + frame)
        sil = [ex.process(im) > 0 for ex, im in zip(self.extractors, images)]
        self.edges = [edge_distance_map(im, s, cam)
                      for im, s, cam in zip(images, sil, self.rig.cameras)]
        return sil, exact

    def release(self):
        for r in self._body or ():
            r.release()
        self._body = None


def _stats(errors: np.ndarray) -> dict:
    """Score (F, 12) keypoint errors, cm: the per-frame mean (positional residual) over frames."""
    per_frame = errors.mean(axis=1)
    return {'mean_cm': float(per_frame.mean()), 'median_cm': float(np.median(per_frame)),
            'max_cm': float(per_frame.max()), 'worst_keypoint_cm': float(errors.max()),
            'per_keypoint_cm': dict(zip(anatomy.KEYPOINTS, map(float, errors.mean(axis=0)))),
            'per_frame_cm': [float(v) for v in per_frame]}


def run_benchmark(clips, bodies, rigs, modes, frames=DEFAULT_FRAMES, stride=None, resolution=None,
                  param_files=None, overrides=None, avatar_file=None, avatar_height=None,
                  silhouettes='background', data_dir=DATA_DIR, seed=0, all_pairs=False,
                  progress=None, fit=None, seeds=1, search_check=False) -> dict:
    """
    Run the benchmark; return every number (the ``--json`` document less the command line).

    A body runs the clips of its own split (and the extra clips), or every clip with ``all_pairs``.
    ``fit`` (``{'clip', 'sets', 'rounds', 'fitted_only'}``): also fit each body per rig on
    ``sets`` frames spread over ``clip`` and run every clip with the fitted body as well (rows
    ``avatar: fitted``), or only with it (``fitted_only``). ``seeds``: each estimate is run
    with that many annealing seeds, and a row's statistics pool their frames. ``search_check``:
    each row also gets ``search_check`` (:mod:`~silpose_ros.tools.bench_motion_check`, first seed).
    """
    files = params.read_param_files(param_files or [])
    preset = {} if param_files else dict(params.PRESETS['balanced'][1])
    est_values = files.values('estimator', {**preset, **(overrides or {})})
    if resolution:
        est_values['resolution'] = resolution
    cam_values = files.values('camera_sync', {'resolution': est_values['resolution']})
    config = params.estimator_config(est_values)
    res = tuple(config.resolution)
    out = {'resolution': f'{res[0]}x{res[1]}', 'silhouettes': silhouettes, 'modes': list(modes),
           'avatar_file': avatar_file or 'silpose_ros/data/avatar.yaml', 'estimator': est_values,
           'clips': {}, 'bodies': {}, 'rigs': {}, 'skipped': [], 'results': []}
    windows = {}
    fit_window = None
    if fit:
        out['fits'] = []
        got, reason = load_clip(CLIPS[fit['clip']], data_dir, max(frames, fit['sets']), stride)
        if got is None:
            raise SystemExit(f'silpose bench --motion: the fit clip {fit["clip"]}: {reason}')
        fit_window = got
    for name in clips:
        clip = CLIPS[name]
        got, reason = load_clip(clip, data_dir, frames, stride)
        if got is None:
            out['skipped'].append({'clip': name, 'reason': reason})
            if progress:
                progress(f'skipping clip {name}: {reason}', True)
            continue
        windows[name] = got[0]
        out['clips'][name] = {'split': clip.split, 'what': clip.what, **got[1]}
    for name in bodies:
        split, body = BODIES[name]
        out['bodies'][name] = {'split': split, 'stature_m': body.stature, 'girth': body.girth,
                               'segments_m': body.segments()}
    t_all = time.perf_counter()
    for rig_name in rigs:
        rig_file = RIGS[rig_name]
        rig_path = None if rig_file is None else resources.files('silpose_ros') / 'data' / rig_file
        rig = load_rig(rig_path)
        out['rigs'][rig_name] = {'file': rig_file or 'silpose_ros/data/default_rig.yaml',
                                 'cameras': rig.names}
        scene = Scene(rig, res, cam_values, seed)
        for body_name in bodies:
            split, body = BODIES[body_name]
            todo = [c for c in windows if all_pairs or CLIPS[c].split in (split, EXTRA)]
            if not todo:
                continue
            from silpose_ros.sim.body_mesh import BodyMesh
            mesh = BodyMesh(body)
            scene.use_body(mesh)
            # --avatar-height, else the parameter body_height; 0 or None: the file's own height
            height = est_values['body_height'] if avatar_height is None else avatar_height
            height = body.stature if height == 'truth' else (height or None)
            model = AvatarModel.load(avatar_file, height=height)
            seg_truth = body.segments()

            def seg_error(m):
                seg = anatomy.avatar_segments(m)
                return {k: 100.0 * (seg[k] - seg_truth[k]) for k in anatomy.SEGMENTS}

            avatars = [('default', model, seg_error(model))]
            if fit:
                fitted = _fit(fit, fit_window, body, body_name, split, rig, rig_name, model,
                              config, scene, mesh, silhouettes, seg_error, out, progress)
                if fitted is not None:
                    avatars.append(('fitted', fitted, seg_error(fitted)))
                if fit.get('fitted_only'):
                    avatars = avatars[1:]
            for clip_name in todo:
                info = out['clips'][clip_name]
                posed = anatomy.retarget(body, windows[clip_name], heading=info['heading'])
                truth = posed.keypoints()
                verts = mesh.vertices(posed)
                t0 = time.perf_counter()
                sets, ious, edge_sets = [], [], []
                for f in range(len(verts)):
                    sil, exact = scene.silhouettes(mesh, verts[f], f, silhouettes)
                    sets.append(sil)
                    edge_sets.append(scene.edges)
                    inter = sum(int(np.count_nonzero(a & b)) for a, b in zip(sil, exact))
                    union = sum(int(np.count_nonzero(a | b)) for a, b in zip(sil, exact))
                    ious.append(inter / max(union, 1))
                t_images = time.perf_counter() - t0
                for (avatar, model, seg_err), mode in ((a, m) for a in avatars for m in modes):
                    errors, residuals, secs, missed, seed_means = [], [], [], 0, []
                    checker = None  # the first seed's, kept for the row after the other seeds
                    for k in range(seeds):
                        anneal = replace(config.anneal, seed=config.anneal.seed + k)
                        est = PoseEstimator(rig, model, replace(config, anneal=anneal))
                        if search_check and k == 0:
                            checker = SearchCheck(est)
                        first = len(errors)
                        for f, sil in enumerate(sets):
                            try:
                                e = est.estimate(sil, mode=mode, edges=edge_sets[f])
                            except SilhouetteMissing:
                                missed += k == 0  # the same frames for every seed
                                continue
                            kp = anatomy.avatar_keypoints(model, e.pose)[0]
                            errors.append(100.0 * np.linalg.norm(kp - truth[f], axis=-1))
                            if checker is not None and k == 0:
                                checker.check(sil, e, truth[f])
                            residuals.append(e.residual)
                            secs.append(e.seconds)
                        if len(errors) > first:
                            seed_means.append(float(np.mean(errors[first:])))
                    row = {'clip': clip_name, 'body': body_name, 'rig': rig_name, 'mode': mode,
                           'avatar': avatar,
                           'split': split if CLIPS[clip_name].split == split else 'mixed',
                           'frames': len(sets), 'missed': missed, 'seeds': seeds,
                           'seed_means_cm': seed_means,
                           'silhouette_residual': float(np.mean(residuals)) if residuals else None,
                           'silhouette_iou': float(np.mean(ious)),
                           'seconds_per_frame': float(np.mean(secs)) if secs else None,
                           'estimation_seconds': float(np.sum(secs)), 'image_seconds': t_images,
                           'segment_error_cm': seg_err,
                           'segment_error_mean_abs_cm': float(np.mean(np.abs(
                               list(seg_err.values()))))}
                    row.update(_stats(np.array(errors)) if errors else {'mean_cm': None})
                    if checker is not None and checker.frames:
                        row['search_check'] = checker.summary()
                    out['results'].append(row)
                    if progress and errors:
                        progress(f'{clip_name:6s} {body_name:12s} {rig_name:7s} {mode:8s} '
                                 f'{avatar:7s} '
                                 f'{row["mean_cm"]:6.1f} cm mean, {row["median_cm"]:6.1f} median, '
                                 f'{row["max_cm"]:6.1f} max; {row["seconds_per_frame"]:.2f} '
                                 's/frame', False)
        scene.release()
    out['seconds'] = time.perf_counter() - t_all
    from silpose_ros.tools.bench_motion_report import (  # it imports this module
        summarise, tracking_against_single)

    out['summary'] = summarise(out['results'])
    out['tracking_against_single'] = tracking_against_single(out['results'])
    return out


def _fit(fit, window, body, body_name, split, rig, rig_name, model, config, scene, mesh,
         silhouettes, seg_error, out, progress):
    """Fit ``model`` to the body on sets spread over the fit clip; return it (None if refused)."""
    from silpose_ros.core.body_fit import BodyFitConfig, BodyFitError, fit_body

    frames, info = window
    posed = anatomy.retarget(body, frames, heading=info['heading'])
    verts = mesh.vertices(posed)
    # spread over the clip's window, as process-bag spreads them over a recording
    picked = np.unique(np.linspace(0, len(verts) - 1, fit['sets']).round().astype(int))
    sets = [scene.silhouettes(mesh, verts[f], f, silhouettes)[0] for f in picked]
    before = seg_error(model)
    entry = {'body': body_name, 'split': split, 'rig': rig_name, 'clip': fit['clip'],
             'sets': len(sets), 'rounds': fit['rounds'],
             'segment_error_before_cm': before,
             'segment_error_before_mean_abs_cm': float(np.mean(np.abs(list(before.values()))))}
    try:
        result = fit_body(rig, model, sets, config, BodyFitConfig(rounds=fit['rounds']))
    except BodyFitError as exc:
        entry['error'] = str(exc)
        out['fits'].append(entry)
        if progress:
            progress(f'fit {body_name} {rig_name}: refused: {exc}', True)
        return None
    after = seg_error(result.model)
    entry.update(seconds=result.seconds, shape=result.shape, height_m=result.model.height,
                 start_residual=result.start_residual, residual=result.residual,
                 at_bounds=list(result.at_bounds), segment_error_after_cm=after,
                 segment_error_after_mean_abs_cm=float(np.mean(np.abs(list(after.values())))))
    out['fits'].append(entry)
    if progress:
        progress(f'fit {body_name:12s} {rig_name:7s}: segments off by '
                 f'{entry["segment_error_before_mean_abs_cm"]:.1f} -> '
                 f'{entry["segment_error_after_mean_abs_cm"]:.1f} cm; {result.seconds:.1f} s',
                 False)
    return result.model


def run(args) -> int:
    quick = getattr(args, 'quick', False)
    clip_text = QUICK['clips'][0] if quick and args.clips == 'dev,held-out' else args.clips
    clips = _select(clip_text, CLIPS, {n: c.split for n, c in CLIPS.items()}, 'clip')
    body_text = QUICK['bodies'][0] if quick and args.bodies == 'dev,held-out' else args.bodies
    bodies = _select(body_text, BODIES, {n: s for n, (s, _) in BODIES.items()}, 'body')
    rigs = [r.strip() for r in (QUICK['rigs'][0] if quick and args.rigs == 'default,mixed'
                                else args.rigs).split(',') if r.strip()]
    modes = [m.strip() for m in args.modes.split(',') if m.strip()]
    for r in rigs:
        if r not in RIGS:
            raise SystemExit(f'silpose bench --motion: unknown rig {r!r}; known: '
                             f'{", ".join(RIGS)}')
    for m in modes:
        if m not in MODES:
            raise SystemExit(f'silpose bench --motion: unknown mode {m!r}; known: '
                             f'{", ".join(MODES)}')
    frames = args.clip_frames or (QUICK['frames'] if quick else DEFAULT_FRAMES)
    if args.seeds < 1:
        raise SystemExit(f'silpose bench --motion: --seeds must be >= 1, got {args.seeds}')
    if frames < 1 or (args.stride is not None and args.stride < 1):
        raise SystemExit('silpose bench --motion: --clip-frames and --stride must be >= 1')
    height = args.avatar_height
    if height not in (None, 'truth'):
        try:
            height = float(height)
        except ValueError:
            raise SystemExit("silpose bench --motion: --avatar-height must be metres or 'truth', "
                             f'got {height!r}')
    if args.resolution:
        try:
            working_resolution(args.resolution)
        except ValueError as exc:
            raise SystemExit(f'silpose bench --motion: --resolution: {exc}') from None
    if not args.allow_unknown_params:
        try:
            params.read_param_files(args.params or []).refuse_unknown()
        except params.ParamFileError as exc:
            raise SystemExit(f'silpose bench --motion: {exc}') from None
    fit = None
    if args.fit_body:
        if args.fit_clip not in CLIPS:
            raise SystemExit(f'silpose bench --motion: unknown --fit-clip {args.fit_clip!r}; '
                             f'known: {", ".join(CLIPS)}')
        if args.fit_sets < 5 or args.fit_rounds < 1:
            raise SystemExit('silpose bench --motion: --fit-sets must be >= 5 and --fit-rounds '
                             '>= 1')
        fit = {'clip': args.fit_clip, 'sets': args.fit_sets, 'rounds': args.fit_rounds,
               'fitted_only': args.fitted_only}
    elif args.fitted_only:
        raise SystemExit('silpose bench --motion: --fitted-only needs --fit-body')

    def progress(text, warn):
        print(('note: ' if warn else '') + text, file=sys.stderr if warn else sys.stdout,
              flush=True)

    from silpose_ros.tools.bench_motion_report import (  # it imports this module
        format_fit_table, format_summary, format_table)

    t0 = time.perf_counter()
    doc = run_benchmark(clips, bodies, rigs, modes, frames, args.stride, args.resolution,
                        args.params, None if args.edge_weight is None else
                        {'edge_weight': args.edge_weight}, avatar_file=args.avatar,
                        avatar_height=height,
                        silhouettes=args.silhouettes, data_dir=args.data, seed=args.seed,
                        all_pairs=args.all_pairs, progress=progress, fit=fit,
                        seeds=args.seeds, search_check=args.search_check)
    total = time.perf_counter() - t0
    if not doc['results']:
        print('silpose bench --motion: nothing was measured (every clip was skipped)',
              file=sys.stderr)
    else:
        print(f'\nAccuracy on other bodies: {doc["resolution"]}, silhouettes '
              f'{doc["silhouettes"]}, '
              f'{len(doc["clips"])} clips, {len(doc["bodies"])} bodies, {len(doc["rigs"])} rigs '
              f'({platform.processor() or platform.machine()}, {os.cpu_count()} cores)')
        print(format_table(doc))
        print(format_summary(doc))
        if doc.get('fits'):
            print(f'\nBody fits on {fit["sets"]} frames spread over {fit["clip"]} '
                  f'({fit["rounds"]} rounds): before -> after')
            print(format_fit_table(doc))
        if format_search_table(doc):
            print('\n' + format_search_table(doc))
    print(f'\ntotal {total:.1f} s')
    if args.json:
        doc.update(command='silpose bench --motion', argv=sys.argv[1:], total_seconds=total,
                   cpu_count=os.cpu_count(), machine=platform.machine())
        with open(args.json, 'w') as f:
            json.dump(doc, f, indent=2)
        print(f'wrote {args.json}')
    return 0


def main(argv=None) -> int:
    from silpose_ros.cli import standalone

    def add(parser: argparse.ArgumentParser):
        parser.add_argument('--quick', action='store_true',
                            help='one clip, one body, one rig, 6 frames')
        parser.add_argument('--seed', type=int, default=0, help='seed of the camera noise')
        parser.add_argument('--json', metavar='FILE', help='write every number to FILE')
        add_arguments(parser)
    return standalone('silpose bench --motion', __doc__, add, run, argv)


if __name__ == '__main__':
    sys.exit(main())
