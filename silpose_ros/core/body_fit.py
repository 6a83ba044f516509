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

No ROS here. The fit alternates two steps on the Eq. 1 residual summed over the sets:

1. **poses** with the current shape, per set: single mode (the paper's search from the
   silhouettes alone) in the first round, then tracking mode from the previous round's pose;
2. **shape** with the poses held: coordinate descent over the shape vector (each parameter tried
   one step up and one down, the best kept; the step halves every sweep), within each parameter's
   bounds. While the shape changes, every pose keeps its lowest point at the same height (a longer
   leg lifts the pelvis instead of pushing the feet into the floor) and may take a few small
   single-joint moves to follow the new shape.

The sets' residuals are evaluated by one :class:`SilhouetteEvaluator` per set, which keeps its
observation; a new shape only swaps the model's small arrays (``use_model``), a few microseconds.
A fit whose final summed residual is not below the first round's (the default body) is refused.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import time
from typing import Callable, Sequence

import numpy as np
from silpose_ros.core.avatar import AvatarModel
from silpose_ros.core.cameras import Rig
from silpose_ros.core.estimator import EstimatorConfig, PoseEstimator, SilhouetteMissing
from silpose_ros.core.evaluator import SilhouetteEvaluator
from silpose_ros.core.evaluator_kernels import forward_centers, model_arrays

# The single-joint moves that let a held pose follow a shape change, as a fraction of each joint's
# annealing step (avatar.yaml `step`).
_MOVE = 0.3


class BodyFitError(ValueError):
    """A fit that cannot be made or is refused; the message says why."""


@dataclass
class BodyFitConfig:
    """The fit's schedule."""

    rounds: int = 3  # shape update + pose refinement, after the first pose round
    sweeps: int = 2  # coordinate-descent sweeps per shape update
    step: float = 0.06  # the first step of a factor (height: this times the height)
    min_step: float = 0.01
    parameters: Sequence[str] | None = None  # the shape parameters fitted (default: all)
    height_range: float = 0.2  # the height stays within +-this fraction of the start height
    min_sets: int = 5  # fewer sets with a person are refused
    adapt: int = 4  # greedy single-joint moves per pose and shape candidate

    def validate(self) -> 'BodyFitConfig':
        if self.rounds < 1 or self.sweeps < 1:
            raise ValueError('rounds and sweeps must be >= 1')
        if not 0 < self.min_step <= self.step:
            raise ValueError('steps must satisfy 0 < min_step <= step')
        if self.min_sets < 1:
            raise ValueError('min_sets must be >= 1')
        return self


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


class _Sets:
    """K observations, one evaluator each; the summed residual of poses under a shape."""

    def __init__(self, rig: Rig, model: AvatarModel, sets):
        self.evaluators = []
        for sil in sets:
            ev = SilhouetteEvaluator(rig, model)
            ev.set_observation(sil)
            self.evaluators.append(ev)

    def residuals(self, model: AvatarModel, poses: np.ndarray, adapt: int = 0):
        """
        Return (per-set residuals, the poses that gave them).

        ``adapt`` > 0: each pose first takes up to that many greedy single-joint moves (each joint
        one small step either way, the best move kept): the poses are held, but may follow the
        shape a little, as a longer thigh wants a slightly other knee.
        """
        out = np.empty(len(poses))
        best = np.array(poses, dtype=np.float64, copy=True)
        d = self._deltas(model)
        for k, ev in enumerate(self.evaluators):
            ev.use_model(model)
            r0 = ev.evaluate_one(best[k])
            for _ in range(adapt):
                cands = model.clip(best[k][None] + d)
                r = ev.evaluate(cands)
                i = int(np.argmin(r))
                if not r[i] < r0:
                    break
                r0, best[k] = float(r[i]), cands[i]
            out[k] = r0
        return out, best

    def _deltas(self, model: AvatarModel) -> np.ndarray:
        """Return the single-joint moves of the adaptation (2 D, D): +-a third of each step."""
        step = _MOVE * model.steps
        return np.concatenate([np.diag(step), -np.diag(step)])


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
    rig_w = rig.at_resolution(config.resolution)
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
    obs = _Sets(rig_w, model, [sets[k] for k in used])
    res, _ = obs.residuals(model, poses)
    start = float(res.sum())
    history = [('poses, start body (single mode)', start)]
    say(f'round 0: poses with the start body: summed residual {start:.4f} over {len(used)} sets')

    current = model
    step = fit.step
    for rnd in range(1, fit.rounds + 1):
        # Shape update, poses held (anchored to the floor, each adapting a few single-joint moves).
        shape = current.shape
        r, poses = obs.residuals(current, poses, adapt=fit.adapt)  # the same footing as a move
        total = float(r.sum())
        for _ in range(fit.sweeps):
            for name in names:
                scale = h0 if name == 'height' else 1.0
                best = None
                for sign in (1.0, -1.0):
                    v = min(hi[name], max(lo[name], shape[name] + sign * step * scale))
                    if v == shape[name]:
                        continue
                    cand = current.with_shape({name: v})
                    moved = _anchored(current, cand, poses)
                    r, q = obs.residuals(cand, moved, adapt=fit.adapt)
                    if r.sum() < total and (best is None or r.sum() < best[0]):
                        best = (float(r.sum()), cand, q)
                if best is not None:
                    total, current, poses = best
                    shape = current.shape
            step = max(fit.min_step, 0.5 * step)
        history.append((f'round {rnd}: shape, poses held', total))
        say(f'round {rnd}: shape update (poses held): summed residual {total:.4f}')
        # Pose refinement with the new shape: tracking mode from the held poses.
        est = PoseEstimator(rig, current, config)
        held, _ = obs.residuals(current, poses)
        refined = poses.copy()
        for i, k in enumerate(used):
            est.previous = poses[i].copy()
            try:
                e = est.estimate(sets[k], mode='tracking')
            except SilhouetteMissing:
                continue
            if e.residual < held[i]:
                refined[i] = e.pose
        poses = refined
        total, poses = _total(obs, current, poses)
        history.append((f'round {rnd}: poses refined', total))
        say(f'round {rnd}: poses refined (tracking mode): summed residual {total:.4f}; shape '
            + ', '.join(f'{n} {v:.3f}' for n, v in current.shape.items() if n in names))
    res, _ = obs.residuals(current, poses)
    final = float(res.sum())
    if not final < start:
        raise BodyFitError(
            f'the fit did not lower the summed residual ({final:.4f} against {start:.4f} with '
            'the start body); the body is left as it was'
        )
    shape = current.shape
    edge = [n for n in names if min(shape[n] - lo[n], hi[n] - shape[n]) < 1e-9]
    return BodyFitResult(current, model, poses, res, history, start, final, edge,
                         time.perf_counter() - t0, used)


def _total(obs: _Sets, model: AvatarModel, poses: np.ndarray):
    r, q = obs.residuals(model, poses)
    return float(r.sum()), q
