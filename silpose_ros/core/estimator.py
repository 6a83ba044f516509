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
Pose estimation from one set of silhouettes: start pose, annealing, result.

No ROS here.

``PoseEstimator`` is what the estimator node, ``silpose process-bag`` and ``silpose bench`` all
run.

Start pose (``single`` mode, the paper's protocol: nothing is known about the person but the
silhouettes):
1. the centroid of each camera's silhouette is back-projected to a ray; the point closest to all
   rays (least squares) gives the person's place on the floor;
2. prototype stances (every combination of 6 arm, 6 leg and 2 trunk postures; feet on the floor)
   are tried there at ``heading_candidates`` evenly spaced headings, ranked on silhouettes
   downscaled to ``START_RESOLUTION``; the best stance of each heading, for the ``restarts`` best
   headings, is refined by the posture search (:meth:`PoseEstimator.refine_posture`: block
   coordinate descent over the root's offset, the trunk, each arm and each leg) and starts one
   independent annealing chain, each exactly the paper's annealing with its own seed;
3. with ``prune_after_steps`` = k > 0, successive halving: all chains run k temperature steps, the
   better half (lowest residual so far) runs on to 2k, the better half of those to 4k, and so on
   until ``survivors`` are left, which run to their end. Each chain resumes where it paused, so a
   result is exactly that chain's uninterrupted run. The chain with the lowest silhouette residual
   wins;
4. in single mode, that winner turned round (front and back swapped, ``AvatarModel.turned_round``:
   what silhouettes tell apart worst) gets the posture search, and is refined by one short chain
   when it comes within ``turned_round_ratio`` of the winner; the refinement replaces the winner
   only when it ends below ``turned_round_gain`` times the winner's residual.
All these evaluations count in the totals. ``restarts = 1`` with ``turned_round_ratio = 0`` is
closest to the paper's single run (its start still gets the posture search). ``tracking`` mode
starts from the previous estimate instead, with its own start temperature and step scale: one chain
from the previous pose and one from it after the posture search (which re-finds a limb the last
frames lost), side by side on two cores.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import itertools
import time

import numpy as np
from silpose_ros.core.anneal import AnnealConfig, Annealer, AnnealResult
from silpose_ros.core.anneal_kernel import Chains
from silpose_ros.core.avatar import AvatarError, AvatarModel
from silpose_ros.core.cameras import downscale_mask, parse_resolution, Rig
from silpose_ros.core.evaluator import SilhouetteEvaluator
from silpose_ros.core.evaluator_kernels import forward_centers, model_arrays
from silpose_ros.core.poses import on_floor


# Prototype stances for the start-pose search: every combination of a few arm, leg and trunk
# postures (joint values on top of the model's default pose). Each costs one evaluation per heading
# candidate.
_ARMS = {
    'down': {},
    'out': {'left_shoulder_roll': 1.5, 'right_shoulder_roll': 1.5},
    'forward': {'left_shoulder_pitch': 1.5, 'right_shoulder_pitch': 1.5},
    'left_reach': {'left_shoulder_pitch': 1.6, 'left_elbow': 0.3},
    'right_reach': {'right_shoulder_pitch': 1.6, 'right_elbow': 0.3},
    'up': {'left_shoulder_pitch': 2.6, 'right_shoulder_pitch': 2.6},
}
_LEGS = {
    'stand': {},
    'left_stride': {'left_hip_pitch': 0.45, 'right_hip_pitch': -0.25, 'right_knee': 0.4},
    'right_stride': {'right_hip_pitch': 0.45, 'left_hip_pitch': -0.25, 'left_knee': 0.4},
    'crouch': {'left_hip_pitch': 1.2, 'right_hip_pitch': 1.2, 'left_knee': 1.6, 'right_knee': 1.6},
    'left_lift': {'left_hip_pitch': 0.9, 'left_knee': 1.2},
    'right_lift': {'right_hip_pitch': 0.9, 'right_knee': 1.2},
}
_TRUNK = {'upright': {}, 'bent': {'spine_pitch': 0.7}}
PROTOTYPES = {
    f'{a}/{lg}/{t}': {**av, **lv, **tv}
    for a, av in _ARMS.items()
    for lg, lv in _LEGS.items()
    for t, tv in _TRUNK.items()
}

# Posture search after the prototypes: each group's joints take every combination of these values
# in turn, the rest of the body held, and the best is kept (block coordinate descent). Arms and
# legs move independently here, which the symmetric prototypes cannot, and the root's offsets
# correct the centroid, which lies off the pelvis whenever the trunk bends or the arms reach out.
_ROOT_OFFSETS = (-0.16, -0.08, 0.0, 0.08, 0.16)  # metres, in x and in y
_ARM_VALUES = {
    'shoulder_pitch': (-0.5, 0.0, 0.8, 1.5, 2.4),
    'shoulder_roll': (0.15, 0.8, 1.5),
    'elbow': (0.2, 1.2, 2.0),
}
_LEG_VALUES = {'hip_pitch': (-0.3, 0.0, 0.5, 1.1), 'knee': (0.1, 0.8, 1.6)}
_TRUNK_VALUES = {'spine_pitch': (0.0, 0.3, 0.6, 0.9)}
POSTURE_SWEEPS = 2


def _grid(values: dict, prefix: str = '') -> tuple[list[str], np.ndarray]:
    names = [prefix + k for k in values]
    return names, np.array(list(itertools.product(*values.values())), dtype=float)


# group -> (joint names, (options, joints) values); legs move the root height (feet on floor)
POSTURE_GROUPS = {
    'trunk': _grid(_TRUNK_VALUES),
    'left_arm': _grid(_ARM_VALUES, 'left_'),
    'right_arm': _grid(_ARM_VALUES, 'right_'),
    'left_leg': _grid(_LEG_VALUES, 'left_'),
    'right_leg': _grid(_LEG_VALUES, 'right_'),
}

MODES = ('single', 'tracking')
RECOVERY_REFERENCES = ('search', 'median')
START_RESOLUTION = (80, 60)


@dataclass
class EstimatorConfig:
    resolution: tuple[int, int] = (160, 120)
    anneal: AnnealConfig = field(default_factory=AnnealConfig)
    mode: str = 'single'
    heading_candidates: int = 16
    restarts: int = 12
    prune_after_steps: int = 6
    survivors: int = 2
    # single mode: the winner turned round (AvatarModel.turned_round) is refined by one short
    # low-temperature chain when its residual is within turned_round_ratio of the winner's (0 =
    # never), and replaces the winner when it ends below turned_round_gain times the winner's
    # residual: a clear gain, not a coin toss between two poor fits
    turned_round_ratio: float = 1.3
    turned_round_gain: float = 0.9
    tracking_start_temperature: float | None = (
        None  # None: automatic rule, scaled by the factor below
    )
    tracking_temperature_factor: float = 0.1
    tracking_step_scale: float = 0.4
    min_silhouette_pixels: int = 20
    # tracking: every frame, chain 2 starts from the best of the previous pose, its arms and its
    # legs swapped left <-> right and it turned round (each after the posture search)
    tracking_swap_check: bool = True
    # tracking: the previous pose plus this factor x the last frame's motion is one more candidate
    # for chain 2's start (0 = off)
    tracking_velocity_prior: float = 0.0
    # tracking: a fresh search from the silhouettes alone (single mode's path) runs when the result
    # looks lost. Lost: residual above recovery_residual_ratio x the reference (recovery_reference
    # 'search': the lowest residual since the last fresh search, that search's included, which
    # does not creep up with a slow drift; 'median': the median of the last recovery_window
    # frames); the root moving more than recovery_max_root_step m or a joint more than
    # recovery_max_joint_step rad in one frame; a limb with less than recovery_min_limb_support of
    # its points on a silhouette; recovery_interval frames since the last search. 0 turns each
    # check off. The fresh search runs recovery_restarts chains (0 = restarts). The fresh
    # result replaces the tracking result only when its residual is below (1 -
    # recovery_margin) x the tracking result's, and (1 - 2 x recovery_margin) x when the fresh
    # pose jumps from the last pose beyond the root or joint step limits and further than the
    # tracking result: single mode's own rare failures are not imported.
    recovery_residual_ratio: float = 1.25
    recovery_reference: str = 'search'
    recovery_window: int = 5
    recovery_max_root_step: float = 0.3
    recovery_max_joint_step: float = 1.0
    recovery_min_limb_support: float = 0.5
    recovery_interval: int = 0
    recovery_restarts: int = 0
    recovery_margin: float = 0.05

    def check_budget(self, dof: int) -> None:
        """
        Refuse a schedule whose chains cannot run: their random streams would pass the budget.

        ``nover`` 10000 needed 7 GB and never finished its first frame; 1e9 asked for 643 TiB.
        """
        from silpose_ros.core.anneal_kernel import STREAM_BUDGET_BYTES, stream_bytes

        chains = self.restarts + 2  # a frame's search, plus tracking's two chains
        need = stream_bytes(self.anneal, dof, chains)
        if need > STREAM_BUDGET_BYTES:
            per = stream_bytes(self.anneal, dof, 1) / max(1.0, self.anneal.nover)
            most = int(STREAM_BUDGET_BYTES / (chains * per))
            raise ValueError(
                f'nover {self.anneal.nover:g} with {self.restarts} restarts needs '
                f'{need / 2**30:.1f} GiB for the annealing chains, beyond the budget of '
                f'{STREAM_BUDGET_BYTES / 2**30:.0f} GiB: use nover <= {most} (or fewer restarts, '
                'or a larger min_temperature_ratio / smaller max_temperature_steps)'
            )

    def validate(self) -> 'EstimatorConfig':
        self.resolution = parse_resolution(self.resolution)
        if self.mode not in MODES:
            raise ValueError(f'mode must be one of {", ".join(MODES)}, got {self.mode!r}')
        if self.heading_candidates < 1:
            raise ValueError(f'heading_candidates must be >= 1, got {self.heading_candidates}')
        if self.restarts < 1:
            raise ValueError(f'restarts must be >= 1, got {self.restarts}')
        if self.restarts > self.heading_candidates:
            raise ValueError(
                f'restarts ({self.restarts}) cannot exceed heading_candidates '
                f'({self.heading_candidates}): every chain starts at a heading of its own'
            )
        if self.prune_after_steps < 0 or self.survivors < 1:
            raise ValueError(
                f'prune_after_steps must be >= 0 and survivors >= 1, got {self.prune_after_steps} '
                f'and {self.survivors}'
            )
        if not self.turned_round_ratio >= 0:
            raise ValueError(
                f'turned_round_ratio must be >= 0 (0: off), got {self.turned_round_ratio}'
            )
        if not 0 < self.turned_round_gain <= 1:
            raise ValueError(f'turned_round_gain must be in (0, 1], got {self.turned_round_gain}')
        if self.tracking_start_temperature is not None and self.tracking_start_temperature <= 0:
            raise ValueError('tracking_start_temperature must be > 0 or automatic')
        if not 0 < self.tracking_step_scale:
            raise ValueError('tracking_step_scale must be > 0')
        for name in ('recovery_residual_ratio', 'recovery_max_root_step',
                     'recovery_max_joint_step', 'recovery_min_limb_support'):
            if not getattr(self, name) >= 0:
                raise ValueError(f'{name} must be >= 0 (0: off), got {getattr(self, name)}')
        if not self.recovery_min_limb_support <= 1:
            raise ValueError(
                'recovery_min_limb_support must be in [0, 1], got '
                f'{self.recovery_min_limb_support}'
            )
        if self.recovery_reference not in RECOVERY_REFERENCES:
            raise ValueError(
                f'recovery_reference must be one of {", ".join(RECOVERY_REFERENCES)}, got '
                f'{self.recovery_reference!r}'
            )
        if not 0 <= self.recovery_margin < 0.5:
            raise ValueError(f'recovery_margin must be in [0, 0.5), got {self.recovery_margin}')
        if self.recovery_restarts < 0:
            raise ValueError(f'recovery_restarts must be >= 0, got {self.recovery_restarts}')
        if self.recovery_window < 1 or self.recovery_interval < 0:
            raise ValueError(
                f'recovery_window must be >= 1 and recovery_interval >= 0, got '
                f'{self.recovery_window} and {self.recovery_interval}'
            )
        self.anneal.validate()
        return self


@dataclass
class Estimate:
    pose: np.ndarray
    residual: float
    keypoints: np.ndarray  # (12, 3) world
    start_pose: np.ndarray
    evaluations: int
    computed_evaluations: int
    temperature_steps: int
    start_temperature: float
    seconds: float
    mode: str
    anneal: AnnealResult
    positional_residual_cm: float | None = None  # only when the truth was given

    def trace(self, model: AvatarModel, truth: np.ndarray | None = None):
        """
        Return the improvements of the last run.

        One (evaluation index, silhouette residual, positional residual cm or None) per
        improvement.
        """
        ev, res, poses = self.anneal.trace_arrays()
        pos = (
            model.positional_residual_cm(poses, np.broadcast_to(truth, poses.shape))
            if truth is not None
            else None
        )
        return ev, res, pos


class SilhouetteMissing(ValueError):
    """Raised when a set of silhouettes is too empty to estimate a pose from."""


class PoseEstimator:
    """Estimate avatar poses from sets of silhouettes of a rig at the working resolution."""

    def __init__(
        self, rig: Rig, model: AvatarModel, config: EstimatorConfig | None = None, evaluator=None
    ):
        self.config = (config or EstimatorConfig()).validate()
        self.config.check_budget(model.dof)
        self.model = model
        self.rig = rig.at_resolution(self.config.resolution)
        self.evaluator = evaluator or SilhouetteEvaluator(self.rig, model)
        self.previous: np.ndarray | None = None
        self._prototypes = on_floor(
            model, np.stack([model.pose(**values) for values in PROTOTYPES.values()])
        )
        self._coarse = None
        self._groups = None
        self._pairs = self._limbs = self._arrays = None
        # tracking: the recent (pose, residual)s, frames since the last search from the
        # silhouettes alone, fresh searches run and won, and why the last one ran
        self._history: list = []
        self._since_search = 0
        # tracking: the lowest residual since the last fresh search (that search's included)
        self._floor: float | None = None
        self.recoveries = self.recovered = 0
        self.last_recovery = ''
        # A model without an exact mirror image cannot be turned round: the check is then skipped,
        # and the reason kept for the caller to report (the estimator node logs it).
        try:
            model.turned_round(model.default_pose)
            self.turned_round_problem = ''
        except AvatarError as exc:
            self.turned_round_problem = f'{exc}; the turned-round check is off'

    def reconfigure(self, **changes) -> None:
        """Change annealing or estimator settings; they apply from the next frame."""
        anneal_fields = AnnealConfig.__dataclass_fields__
        a = {k: v for k, v in changes.items() if k in anneal_fields}
        e = {k: v for k, v in changes.items() if k not in anneal_fields}
        new = replace(self.config, anneal=replace(self.config.anneal, **a), **e)
        if tuple(parse_resolution(new.resolution)) != tuple(self.config.resolution):
            raise ValueError(
                'the resolution cannot change on a running estimator; create a new one'
            )
        new = new.validate()
        new.check_budget(self.model.dof)
        self.config = new

    def reset(self) -> None:
        self.previous = None
        self._history = []
        self._since_search = 0
        self._floor = None

    # ------------------------------------------------------------------ start pose
    def _start_evaluator(self, silhouettes):
        """
        Rank start candidates at a coarse resolution.

        a prototype never matches thin limbs, and at fine resolutions the ranking then hangs on a
        few pixels of the trunk; coarse silhouettes rank by gross shape.
        """
        w, h = START_RESOLUTION
        if self.config.resolution[0] <= w:
            return self.evaluator
        if self._coarse is None:
            self._coarse = SilhouetteEvaluator(self.rig.at_resolution((w, h)), self.model)
        self._coarse.set_observation([downscale_mask(s, w, h) for s in silhouettes])
        return self._coarse

    def locate(self, silhouettes) -> np.ndarray:
        """
        Triangulate the silhouettes' centroids.

        The least-squares point closest to all centroid rays.
        """
        A = np.zeros((3, 3))
        b = np.zeros(3)
        used = 0
        for cam, mask in zip(self.rig, silhouettes):
            vs, us = np.nonzero(mask)
            if len(us) < self.config.min_silhouette_pixels:
                continue
            d = cam.R.T @ np.linalg.solve(cam.K, np.array([us.mean(), vs.mean(), 1.0]))
            d /= np.linalg.norm(d)
            P = np.eye(3) - np.outer(d, d)
            A += P
            b += P @ cam.position
            used += 1
        if used < 2:
            raise SilhouetteMissing(
                f'need a silhouette of at least {self.config.min_silhouette_pixels} pixels in '
                f'two cameras to locate the person, got {used}'
            )
        return np.linalg.solve(A, b)

    def start_poses(self, silhouettes, count: int | None = None) -> tuple[np.ndarray, int]:
        """
        Return start poses derived from the silhouettes alone, best first.

        And the evaluations they cost.
        """
        m = self.model
        count = self.config.restarts if count is None else count
        centre = self.locate(silhouettes)
        protos = self._prototypes
        n = self.config.heading_candidates
        headings = -np.pi + 2 * np.pi * (np.arange(n) + 0.5) / n
        cands = np.repeat(protos, n, axis=0)
        cands[:, m.index('root_x')], cands[:, m.index('root_y')] = centre[0], centre[1]
        cands[:, m.index('root_yaw')] = np.tile(headings, len(protos))
        cands = m.clip(cands)
        res = self._start_evaluator(silhouettes).evaluate(cands).reshape(len(protos), n)
        # One start per heading (its best prototype), so that chains explore distinct headings: a
        # silhouette barely tells front from back, and a chain rarely turns a person round by
        # itself.
        best_proto = np.argmin(res, axis=0)
        per_heading = cands.reshape(len(protos), n, -1)[best_proto, np.arange(n)]
        order = np.argsort(res[best_proto, np.arange(n)], kind='stable')
        starts, res_starts, spent = self.refine_posture(
            per_heading[order[:count]], self._start_evaluator(silhouettes)
        )
        order = np.argsort(res_starts, kind='stable')
        return starts[order], len(cands) + spent

    def refine_posture(self, poses: np.ndarray, evaluator) -> tuple[np.ndarray, np.ndarray, int]:
        """
        Block coordinate descent over ``POSTURE_GROUPS`` and the root's offsets, all poses at once.

        ``POSTURE_SWEEPS`` times, each group tries all its options with the rest of the body held
        and keeps the best (the current values are among the candidates, so nothing gets worse).

        Returns (poses, residuals, evaluations).
        """
        m = self.model
        out = m.clip(np.array(poses, dtype=float))
        S = len(out)
        if self._groups is None:
            arrays = model_arrays(m)
            self._fk = lambda q: forward_centers(arrays, q)
            ix, iy = m.index('root_x'), m.index('root_y')
            offsets = np.zeros((len(_ROOT_OFFSETS) ** 2, m.dof))
            offsets[:, [ix, iy]] = list(itertools.product(_ROOT_OFFSETS, _ROOT_OFFSETS))
            self._groups = [(None, offsets, False)] + [
                (np.array([m.index(j) for j in names]), values, 'leg' in g)
                for g, (names, values) in POSTURE_GROUPS.items()
            ]
        spent = 0
        best = evaluator.evaluate(out)
        spent += S
        for _ in range(POSTURE_SWEEPS):
            for joints, values, feet in self._groups:
                G = len(values)
                cands = np.repeat(out[:, None], G + 1, axis=1)  # option G: unchanged
                if joints is None:
                    cands[:, :G] += values[None]
                else:
                    cands[:, :G, joints] = values[None]
                # the changed options only: "unchanged" must stay the very pose, off the floor or
                # not
                if feet:
                    cands[:, :G] = on_floor(m, cands[:, :G].reshape(S * G, -1), self._fk).reshape(
                        S, G, -1
                    )
                cands = m.clip(cands.reshape(S * (G + 1), -1))
                r = evaluator.evaluate(cands).reshape(S, G + 1)
                spent += S * (G + 1)
                pick = np.argmin(r, axis=1)
                out = cands.reshape(S, G + 1, -1)[np.arange(S), pick]
                best = r[np.arange(S), pick]
        return out, best, spent

    # ------------------------------------------------------------------ estimation
    def estimate(
        self, silhouettes, truth: np.ndarray | None = None, mode: str | None = None
    ) -> Estimate:
        """
        Estimate the pose for one set of silhouettes.

        (one boolean mask per camera, working resolution).
        """
        t0 = time.perf_counter()
        cfg = self.config
        mode = mode or cfg.mode
        if len(silhouettes) != len(self.rig):
            raise ValueError(
                f'expected {len(self.rig)} silhouettes (cameras {", ".join(self.rig.names)}), '
                f'got {len(silhouettes)}'
            )
        w, h = cfg.resolution
        for cam, s in zip(self.rig, silhouettes):
            if s.shape[:2] != (h, w):
                raise ValueError(
                    f'silhouette of camera {cam.name} is {s.shape[1]}x{s.shape[0]}, expected '
                    f'{w}x{h}'
                )
        need = cfg.min_silhouette_pixels
        seen = sum(int(np.count_nonzero(s)) >= need for s in silhouettes)
        if seen < 2:
            # Also in tracking mode: annealing against empty images would only drift from a stale
            # pose.
            raise SilhouetteMissing(
                f'need a silhouette of at least {need} pixels in two cameras to locate the '
                f'person, got {seen}'
            )
        self.evaluator.set_observation(silhouettes)
        self.last_recovery = ''
        if mode == 'tracking' and self.previous is not None:
            result, start, extra, computed_extra = self._track(silhouettes)
        else:
            result, start, extra, computed_extra = self._search(silhouettes)
            self._history, self._since_search = [], 0
        if mode == 'tracking':
            self._floor = (
                result.residual
                if self._since_search == 0 or self._floor is None
                else min(self._floor, result.residual)
            )
            self._history = (self._history + [(result.pose.copy(), result.residual)])[
                -max(2, cfg.recovery_window):
            ]
        self.previous = result.pose.copy()
        kp = self.model.keypoints_of(result.pose)[0]
        pos = (
            float(self.model.positional_residual_cm(result.pose, truth)[0])
            if truth is not None
            else None
        )
        return Estimate(
            result.pose,
            result.residual,
            kp,
            start,
            result.evaluations + extra,
            result.computed_evaluations + extra + computed_extra,
            result.temperature_steps,
            result.start_temperature,
            time.perf_counter() - t0,
            mode,
            result,
            pos,
        )

    def _annealer(self, anneal_cfg: AnnealConfig) -> Annealer:
        m = self.model
        return Annealer(self.evaluator.evaluate, m.lower, m.upper, m.steps, anneal_cfg)

    def _run_chains(self, starts, anneal_cfg: AnnealConfig, T0, annealer: Annealer):
        """
        Run one chain per start pose, with successive halving.

        Returns (the runs that went to their end, the runs pruned on the way).
        """
        cfg = self.config
        if not isinstance(self.evaluator, SilhouetteEvaluator):
            return annealer.run_many(list(starts), start_temperature=T0), []
        chains = Chains(
            self.evaluator,
            self.model.lower,
            self.model.upper,
            self.model.steps,
            anneal_cfg,
            starts,
            seeds=[anneal_cfg.seed + i for i in range(len(starts))],
            start_temperature=T0,
        )
        keep = np.arange(len(chains))
        at = cfg.prune_after_steps
        # Successive halving: the chains still running go to `at` steps, the better half (by
        # the lowest residual found so far) goes on, `at` doubles, until `survivors` are left;
        # they run to their end. A chain resumes where it paused, so each result is exactly
        # that chain's uninterrupted run and no step is paid twice.
        while at and len(keep) > cfg.survivors:
            chains.advance(steps=at, chains=keep)
            n = max(cfg.survivors, (len(keep) + 1) // 2)
            keep = keep[np.argsort(chains.best_residuals()[keep], kind='stable')[:n]]
            at *= 2
        runs_trial = chains.results(np.setdiff1d(np.arange(len(chains)), keep))
        runs = chains.advance(chains=keep).results(keep)
        return runs, runs_trial

    def _search(self, silhouettes, turned_round: bool = True, restarts: int | None = None):
        """
        Search from the silhouettes alone: single mode's path.

        Start poses, posture search, chains with successive halving, and (``turned_round``) the
        turned-round check; ``restarts`` chains (None: the configured number). Returns (result,
        start pose, evaluations and computed evaluations outside the result's own chain).
        """
        cfg = self.config
        anneal_cfg = cfg.anneal
        starts, extra = self.start_poses(silhouettes, restarts)
        start = starts[0]
        annealer = self._annealer(anneal_cfg)
        runs, runs_trial = self._run_chains(starts, anneal_cfg, None, annealer)
        result = min(runs, key=lambda r: r.residual)
        if (
            turned_round
            and cfg.turned_round_ratio > 0
            and not self.turned_round_problem
            and isinstance(self.evaluator, SilhouetteEvaluator)
        ):
            turned, n = self._turned_round(
                result, annealer, anneal_cfg, seed=anneal_cfg.seed + len(starts)
            )
            extra += n
            if turned is not None:
                runs.append(turned)
                if turned.residual < cfg.turned_round_gain * result.residual:
                    result, start = turned, turned.trace[0][2]
        extra += sum(r.evaluations for r in runs + runs_trial) - result.evaluations
        computed_extra = (
            sum(r.computed_evaluations for r in runs + runs_trial) - result.computed_evaluations
        )
        return result, start, extra, computed_extra

    # ------------------------------------------------------------------ tracking
    def swapped(self, poses: np.ndarray, pair: str) -> np.ndarray:
        """
        Return poses with the joint values of one limb pair swapped left <-> right.

        ``pair`` is ``'arms'`` or ``'legs'``: each left joint takes its right twin's value and the
        other way round, the rest of the body held (the avatar's twins share their limits and sign
        conventions: a positive roll lifts either arm sideways). What a tracker gets wrong when
        the legs cross or the arms pass each other in a silhouette.
        """
        q = np.array(poses, dtype=float, copy=True)
        if self._pairs is None:
            names = self.model.joint_names
            pairs = {'arms': [], 'legs': []}
            for j, name in enumerate(names):
                twin = 'right_' + name[len('left_'):]
                if name.startswith('left_') and twin in names:
                    limb = 'legs' if ('hip' in name or 'knee' in name) else 'arms'
                    pairs[limb].append((j, self.model.index(twin)))
            self._pairs = {k: np.array(v) for k, v in pairs.items()}
        left, right = self._pairs[pair].T
        out = q.copy()
        out[..., left], out[..., right] = q[..., right], q[..., left]
        return self.model.clip(out)

    def limb_support(self, pose: np.ndarray, silhouettes) -> dict[str, float]:
        """
        Return, per limb, the share of its points that fall on a silhouette.

        Points along each part's axis of the limb (upper arm and forearm, thigh and shin),
        projected into every camera that sees them; 0 when no point lands on any silhouette (the
        limb is where the images show nobody).
        """
        if self._limbs is None:
            limbs = {}
            for i, p in enumerate(self.model.parts):
                side = p.link.split('_')[0]
                if side in ('left', 'right'):
                    kind = 'leg' if p.link.endswith(('thigh', 'shin')) else 'arm'
                    limbs.setdefault(f'{side}_{kind}', []).append(i)
            self._limbs = limbs
        arrays = model_arrays(self.model) if self._arrays is None else self._arrays
        self._arrays = arrays
        centres = forward_centers(arrays, pose[None])[0]  # (P, 2, 3)
        t = np.linspace(0.0, 1.0, 5)[:, None]
        out = {}
        for limb, parts in self._limbs.items():
            pts = np.concatenate([(1 - t) * centres[i, 0] + t * centres[i, 1] for i in parts])
            hit = seen = 0
            for cam, mask in zip(self.rig, silhouettes):
                uv, z = cam.project(pts)
                u, v = np.round(uv[:, 0]).astype(int), np.round(uv[:, 1]).astype(int)
                ok = (z > 0) & (u >= 0) & (v >= 0) & (u < mask.shape[1]) & (v < mask.shape[0])
                seen += int(ok.sum())
                hit += int(np.count_nonzero(mask[v[ok], u[ok]]))
            out[limb] = hit / seen if seen else 1.0
        return out

    def _failure(self, pose: np.ndarray, residual: float, silhouettes) -> str:
        """
        Return why a tracking result looks lost ('' when it does not).

        A residual jump against the recent frames, an implausible root or joint velocity, a limb
        without silhouette support, or the periodic check falling due.
        """
        cfg = self.config
        recent = [r for _, r in self._history]
        ref = None
        if cfg.recovery_reference == 'median' and recent:
            ref = float(np.median(recent))
        elif cfg.recovery_reference == 'search':
            ref = self._floor
        if cfg.recovery_residual_ratio > 0 and ref is not None:
            if residual > cfg.recovery_residual_ratio * ref:
                return f'residual {residual:.3f} > {cfg.recovery_residual_ratio:g} x {ref:.3f}'
        prev = self._history[-1][0] if self._history else self.previous
        why = self._jump(pose, prev)
        if why:
            return why
        if cfg.recovery_min_limb_support > 0:
            support = self.limb_support(pose, silhouettes)
            worst = min(support, key=support.get)
            if support[worst] < cfg.recovery_min_limb_support:
                return f'{worst} has {support[worst]:.0%} silhouette support'
        if cfg.recovery_interval > 0 and self._since_search + 1 >= cfg.recovery_interval:
            return f'periodic ({cfg.recovery_interval} frames)'
        return ''

    def _jump_size(self, pose: np.ndarray, prev: np.ndarray) -> float:
        """Return the largest root and joint step from the last pose, in units of its limit."""
        cfg = self.config
        m = self.model
        size = 0.0
        if cfg.recovery_max_root_step > 0:
            ix, iy, iz = m.index('root_x'), m.index('root_y'), m.index('root_z')
            step = float(np.linalg.norm(pose[[ix, iy, iz]] - prev[[ix, iy, iz]]))
            size = step / cfg.recovery_max_root_step
        if cfg.recovery_max_joint_step > 0:
            joints = np.array([not n.startswith('root_') or n == 'root_yaw'
                               for n in m.joint_names])
            step = float(np.abs(pose - prev)[joints].max())
            size = max(size, step / cfg.recovery_max_joint_step)
        return size

    def _jump(self, pose: np.ndarray, prev: np.ndarray) -> str:
        """Return how a pose jumps from the last one beyond the step limits ('' if it does not)."""
        cfg = self.config
        m = self.model
        if cfg.recovery_max_root_step > 0:
            ix, iy, iz = m.index('root_x'), m.index('root_y'), m.index('root_z')
            step = float(np.linalg.norm(pose[[ix, iy, iz]] - prev[[ix, iy, iz]]))
            if step > cfg.recovery_max_root_step:
                return f'root moved {step:.2f} m'
        if cfg.recovery_max_joint_step > 0:
            joints = np.array([not n.startswith('root_') or n == 'root_yaw'
                               for n in m.joint_names])
            d = np.abs(pose - prev)[joints]
            if float(d.max()) > cfg.recovery_max_joint_step:
                return f'a joint moved {float(d.max()):.2f} rad'
        return ''

    def _track(self, silhouettes):
        """
        Track from the previous estimate; search afresh when the result looks lost.

        Returns what :meth:`_search` returns.
        """
        cfg = self.config
        prev = self.previous.copy()
        anneal_cfg = replace(
            cfg.anneal, step_scale=cfg.anneal.step_scale * cfg.tracking_step_scale
        )
        # Chain 1 starts from the previous pose; chain 2 from the best of the previous pose and
        # (tracking_swap_check) its limb pairs swapped and it turned round, each after the posture
        # search (which also re-finds a limb the last frames lost). On two cores they run side by
        # side.
        cands = [prev]
        if cfg.tracking_velocity_prior > 0 and len(self._history) >= 2:
            # motion prior: the last frame's motion carried on (damped)
            velocity = prev - self._history[-2][0]
            cands.append(self.model.clip(prev + cfg.tracking_velocity_prior * velocity))
        if cfg.tracking_swap_check and not self.turned_round_problem:
            cands += [self.swapped(prev, 'arms'), self.swapped(prev, 'legs'),
                      self.model.turned_round(prev)]
        refined, res, extra = self.refine_posture(np.stack(cands), self.evaluator)
        best = int(np.argmin(res))
        starts = np.stack([prev, refined[best]])
        annealer = self._annealer(anneal_cfg)
        T0 = cfg.tracking_start_temperature
        if T0 is None:
            T0, n = annealer.auto_start_temperature(prev)
            extra += n
            T0 *= cfg.tracking_temperature_factor
        runs, runs_trial = self._run_chains(starts, anneal_cfg, T0, annealer)
        result = min(runs, key=lambda r: r.residual)
        start = prev
        extra += sum(r.evaluations for r in runs + runs_trial) - result.evaluations
        computed_extra = (
            sum(r.computed_evaluations for r in runs + runs_trial) - result.computed_evaluations
        )
        why = self._failure(result.pose, result.residual, silhouettes)
        self._since_search += 1
        if why:
            self._since_search = 0
            fresh, f_start, f_extra, f_computed = self._search(
                silhouettes,
                restarts=min(cfg.recovery_restarts, cfg.heading_candidates) or None,
            )
            self.recoveries += 1
            extra += fresh.evaluations + f_extra
            computed_extra += fresh.computed_evaluations + f_computed
            # A margin before the fresh result replaces the tracking one, twice that when the
            # fresh pose jumps from the last pose beyond the step limits and further than the
            # tracking result: a fresh search is single mode, with single mode's own rare
            # failures (a body turned round, legs crossed).
            margin = cfg.recovery_margin
            if self._jump_size(fresh.pose, prev) > max(1.0, self._jump_size(result.pose, prev)):
                margin *= 2
            won = fresh.residual < (1 - margin) * result.residual
            self.last_recovery = f'{why}; fresh search {"won" if won else "lost"}'
            if won:
                self.recovered += 1
                extra += result.evaluations - fresh.evaluations
                computed_extra += result.computed_evaluations - fresh.computed_evaluations
                result, start = fresh, f_start
        return result, start, extra, computed_extra

    def _turned_round(
        self, winner: AnnealResult, annealer: Annealer, anneal_cfg: AnnealConfig, seed: int
    ):
        """
        Try the winner turned round.

        Front and back are what silhouettes tell apart worst, and a chain seldom turns a person
        round by itself. So the winner turned round is scored (after the posture search); if it
        comes within ``turned_round_ratio`` of the winner, one chain refines it from there, at the
        tracking mode's lower start temperature and finer steps (it starts near a fit). Returns
        (that chain's result or None, the evaluations spent outside it).
        """
        cfg = self.config
        # Elbows and knees cannot bend the other way, so the turned pose's limbs get the posture
        # search first.
        turned, res, spent = self.refine_posture(
            self.model.turned_round(winner.pose)[None], self.evaluator
        )
        pose = turned[0]
        if float(res[0]) > cfg.turned_round_ratio * winner.residual:
            return None, spent
        T0, n = annealer.auto_start_temperature(pose)
        if cfg.tracking_start_temperature is None:
            T0 *= cfg.tracking_temperature_factor
        else:
            T0 = cfg.tracking_start_temperature
        refine = replace(anneal_cfg, step_scale=anneal_cfg.step_scale * cfg.tracking_step_scale)
        run = (
            Chains(
                self.evaluator,
                self.model.lower,
                self.model.upper,
                self.model.steps,
                refine,
                pose[None],
                seeds=[seed],
                start_temperature=T0,
            )
            .advance()
            .results()[0]
        )
        return run, spent + n


def warmup() -> float:
    """
    Compile (or load from numba's on-disk cache) every kernel a pose estimate runs.

    The evaluator's, and the compiled annealing chains for one and for several chains. A tiny
    problem, a fraction of a second once cached; the first time after an install it is the whole
    compile (tens of seconds on a small CPU). Returns the seconds it took.
    """
    from silpose_ros.core.cameras import default_rig
    from silpose_ros.core.evaluator import warmup as warmup_evaluator
    from silpose_ros.core.raster import render_pose

    t0 = time.perf_counter()
    warmup_evaluator()
    model = AvatarModel.load()
    rig = default_rig()
    cfg = EstimatorConfig(
        resolution=START_RESOLUTION,
        anneal=AnnealConfig(nover=0.5, nlimit=0.5, seed=0, max_temperature_steps=2),
        restarts=3,
        heading_candidates=3,
        prune_after_steps=1,
        survivors=2,
    )
    est = PoseEstimator(rig, model, cfg)
    est.estimate(render_pose(rig.at_resolution(START_RESOLUTION), model, model.default_pose))
    est.estimate(
        render_pose(rig.at_resolution(START_RESOLUTION), model, model.default_pose),
        mode='tracking',
    )
    return time.perf_counter() - t0
