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
Body fitting: the avatar's shape parameters fitted to one person over K sets of silhouettes.

No ROS here. The score is the Eq. 1 residual summed over the sets. Round 0 estimates every set in
single mode (the paper's search from the silhouettes alone) with the start body. The shape is
then searched with the poses re-estimated for every candidate shape:

1. **height**, the one parameter that scales every segment: a scan over +-``height_range`` of the
   start height, then a finer one around the best;
2. **rounds** of coordinate descent over the other parameters (segment lengths, widths, radii),
   each tried one step up and one down against the current value, the best of the three kept and
   a winning step followed on while it wins (``line_steps``); then the height one small step
   either way. The step halves every round.

A candidate shape is scored with every set's pose *re-estimated*: tracking mode (recovery off)
from the last pose, its lowest point kept at the same height (a longer leg lifts the pelvis rather
than pushing the feet into the floor). The poses follow the shape, so the search does not stall
where poses held from the start body compensate for its wrong lengths (a held pose of a 1.75 m
body sits best in a 1.75 m body). The current value is re-estimated in the same way as its
neighbours, so a step wins on the shape alone and not because its poses had one more refinement.
Every estimate uses the estimator's fixed seeds, so the candidates share their random numbers.

Each set has its own estimator, and a new shape only swaps its model's small arrays
(``use_model``), a few microseconds. A fit whose final summed residual is not below the first
round's (the start body) is refused.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import time
from typing import Callable, Sequence

import numpy as np
from silpose_ros.core.avatar import AvatarModel
from silpose_ros.core.body_fit_config import BodyFitConfig
from silpose_ros.core.cameras import Rig
from silpose_ros.core.estimator import EstimatorConfig, PoseEstimator, SilhouetteMissing
from silpose_ros.core.evaluator_kernels import forward_centers, model_arrays


# Parameters also moved together, as one limb.
_GROUPS = (('thigh', 'shin'), ('upper_arm', 'forearm'))


class BodyFitError(ValueError):
    """A fit that cannot be made or is refused; the message says why."""


@dataclass
class BodyFitResult:
    """A fitted body, its poses, and the summed residual after each step."""

    model: AvatarModel
    start_model: AvatarModel
    poses: np.ndarray  # (K, D) the last poses, one per set used
    residuals: np.ndarray  # (K,) per set, with the fitted body
    history: list = field(default_factory=list)  # (label, summed residual) per step
    start_residual: float = 0.0  # summed over the sets, default body (first round)
    residual: float = 0.0  # summed, fitted body
    at_bounds: list = field(default_factory=list)  # parameters that ended on a bound
    seconds: float = 0.0
    used: list = field(default_factory=list)  # indices of the sets used
    estimates: int = 0  # pose estimates made (one per set and candidate shape)

    @property
    def shape(self) -> dict:
        return self.model.shape


def _anchored(old: AvatarModel, new: AvatarModel, poses: np.ndarray) -> np.ndarray:
    """Return the poses with root_z moved so each body's lowest point keeps its height."""
    iz = old.index('root_z')

    def bottom(model):
        c = forward_centers(model_arrays(model), poses)
        return (c[..., 2] - model.radii[None]).reshape(len(poses), -1).min(axis=1)

    out = np.array(poses, dtype=np.float64, copy=True)
    out[:, iz] += bottom(old) - bottom(new)
    return new.clip(out)


class _Poses:
    """
    The K sets' poses re-estimated for a candidate shape; their summed residual scores it.

    One estimator per set keeps that set's observation, so a candidate only swaps the model's
    arrays. Recovery is off: a fresh search would make the score of a shape depend on a search's
    luck rather than on the shape.
    """

    def __init__(self, rig: Rig, model: AvatarModel, config: EstimatorConfig, sets):
        local = replace(config, recovery_residual_ratio=0.0, recovery_max_root_step=0.0,
                        recovery_max_joint_step=0.0, recovery_min_limb_support=0.0,
                        recovery_interval=0)
        self.estimators = []
        for sil in sets:
            est = PoseEstimator(rig, model, local)
            est.evaluator.set_observation(sil)
            self.estimators.append(est)
        self.sets = list(sets)
        self.count = 0

    def score(self, old: AvatarModel, model: AvatarModel, poses: np.ndarray):
        """Return (summed residual, per-set residuals, poses) of ``model`` from ``old``'s poses."""
        held = _anchored(old, model, poses)
        out = held.copy()
        res = np.empty(len(held))
        for k, (est, sil) in enumerate(zip(self.estimators, self.sets)):
            est.model = model
            est.evaluator.use_model(model)
            est._arrays = None  # the limb-support check's cached arrays belong to the old shape
            est.reset()
            est.previous = held[k].copy()
            e = est.estimate(sil, mode='tracking')
            r_held = est.evaluator.evaluate_one(held[k])
            if e.residual < r_held:
                out[k], res[k] = e.pose, e.residual
            else:
                res[k] = r_held
            self.count += 1
        return float(res.sum()), res, out


def fit_body(
    rig: Rig,
    model: AvatarModel,
    sets: Sequence[Sequence[np.ndarray]],
    config: EstimatorConfig | None = None,
    fit: BodyFitConfig | None = None,
    progress: Callable[[str], None] | None = None,
) -> BodyFitResult:
    """
    Fit ``model``'s shape parameters to the person seen in ``sets``.

    ``sets``: K sets of silhouettes (one mask per camera, at ``config.resolution``), ideally spread
    over a recording in which the person moves. Sets without a person in two cameras are skipped.
    Raises :class:`BodyFitError` for too few usable sets or a fit that does not lower the summed
    residual. ``progress`` gets one line per step.
    """
    t0 = time.perf_counter()
    config = (config or EstimatorConfig()).validate()
    fit = (fit or BodyFitConfig()).validate()
    say = progress or (lambda text: None)
    bounds = model.shape_bounds()
    names = list(fit.parameters) if fit.parameters is not None else list(bounds)
    unknown = [n for n in names if n not in bounds]
    if unknown:
        raise BodyFitError(
            f'unknown shape parameters {", ".join(unknown)}; the avatar declares '
            f'{", ".join(bounds)}'
        )
    h0 = model.height
    lo = {n: bounds[n][0] for n in names}
    hi = {n: bounds[n][1] for n in names}
    if 'height' in names:
        lo['height'] = max(lo['height'], h0 * (1 - fit.height_range))
        hi['height'] = min(hi['height'], h0 * (1 + fit.height_range))

    # Round 0: single mode with the start body.
    est = PoseEstimator(rig, model, config)
    poses, used, skipped = [], [], []
    for k, sil in enumerate(sets):
        try:
            e = est.estimate(sil, mode='single')
        except SilhouetteMissing as exc:
            skipped.append(f'set {k}: {exc}')
            continue
        poses.append(e.pose)
        used.append(k)
    if len(used) < fit.min_sets:
        raise BodyFitError(
            f'too few sets with a person: {len(used)} of {len(sets)} usable, need at least '
            f'{fit.min_sets}' + (f' ({skipped[0]})' if skipped else '')
        )
    poses = np.array(poses)
    search = _Poses(rig, model, config, [sets[k] for k in used])
    start = float(sum(e.evaluator.evaluate_one(q) for e, q in zip(search.estimators, poses)))
    history = [('poses, start body (single mode)', start)]
    say(f'round 0: poses with the start body: summed residual {start:.4f} over {len(used)} sets')

    def best_of(current, moves, poses):
        """Return the best (total, residuals, poses, model) of ``current`` and its variants."""
        best = search.score(current, current, poses) + (current,)
        for move in moves:
            # rounded to what an avatar file keeps, so the saved body is the fitted one
            values = {n: round(min(hi[n], max(lo[n], v)), 4) for n, v in move.items()}
            if all(abs(v - current.shape[n]) < 1e-12 for n, v in values.items()):
                continue
            cand = current.with_shape({n: float(v) for n, v in values.items()})
            got = search.score(current, cand, poses)
            if got[0] < best[0]:
                best = got + (cand,)
        return best

    current = model
    if 'height' in names:
        coarse = fit.height_step * h0
        n = int(round(fit.height_range / fit.height_step))
        for label, delta, count in (('height scan', coarse, n), ('height, finer', coarse / 3, 1)):
            hc = current.height
            total, res, poses, current = best_of(
                current, [{'height': hc + i * delta} for i in range(-count, count + 1) if i],
                poses)
            history.append((f'{label}: {current.height:.3f} m', total))
            say(f'{label}: height {current.height:.3f} m, summed residual {total:.4f}')
    # Whole limbs first, then each parameter: alone, the first of a limb's segments tried would
    # take up the whole limb's error (silhouettes show a limb's length better than its joint).
    others = [n for n in names if n != 'height']
    directions = [[n for n in group if n in others] for group in _GROUPS]
    directions = [d for d in directions if len(d) > 1] + [[n] for n in others]
    step = fit.step
    for rnd in range(1, fit.rounds + 1):
        for group in directions:
            v0 = {n: current.shape[n] for n in group}

            def moved(sign, base):
                return {n: base.shape[n] + sign * step for n in group}

            total, res, poses, current = best_of(current, [moved(1, current),
                                                           moved(-1, current)], poses)
            # A step that won is followed on in its direction while it keeps winning.
            sign = float(np.sign(current.shape[group[0]] - v0[group[0]]))
            for _ in range(fit.line_steps if sign else 0):
                was = current
                total, res, poses, current = best_of(current, [moved(sign, current)], poses)
                if current is was:
                    break
        if 'height' in names:
            hc = current.height
            total, res, poses, current = best_of(
                current, [{'height': hc - step / 4 * h0}, {'height': hc + step / 4 * h0}], poses)
        history.append((f'round {rnd}: shape (step {step:.3f})', total))
        say(f'round {rnd}: shape with the poses re-estimated (step {step:.3f}): summed residual '
            f'{total:.4f}; ' + ', '.join(f'{n} {current.shape[n]:.3f}' for n in names))
        step = max(fit.min_step, 0.5 * step)
    final = float(res.sum())
    if not final < start:
        raise BodyFitError(
            f'the fit did not lower the summed residual ({final:.4f} against {start:.4f} with '
            'the start body); the body is left as it was'
        )
    shape = current.shape
    edge = [n for n in names if min(shape[n] - lo[n], hi[n] - shape[n]) < 1e-9]
    return BodyFitResult(current, model, poses, res, history, start, final, edge,
                         time.perf_counter() - t0, used, search.count)
