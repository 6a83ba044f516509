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

import contextlib
from dataclasses import dataclass, field, replace
import time

import numpy as np
from silpose_ros.core.anneal import AnnealConfig, Annealer, AnnealResult
from silpose_ros.core.anneal_kernel import Chains
from silpose_ros.core.avatar import AvatarError, AvatarModel
from silpose_ros.core.cameras import parse_resolution, Rig, working_resolution
from silpose_ros.core.edge_refine import refine_result
from silpose_ros.core.evaluator import SilhouetteEvaluator
from silpose_ros.core.poses import on_floor
from silpose_ros.core.start_poses import PROTOTYPES, START_RESOLUTION, StartPoses
from silpose_ros.core.tracking import Tracking


MODES = ('single', 'tracking')
RECOVERY_REFERENCES = ('search', 'median')


@dataclass
class EstimatorConfig:
    resolution: tuple[int, int] = (160, 120)
    anneal: AnnealConfig = field(default_factory=AnnealConfig)
    mode: str = 'single'
    heading_candidates: int = 20
    restarts: int = 20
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
    # half the automatic rule's start temperature: at a tenth the tracking chains were nearly
    # greedy and lagged a turn or a step, compensating with the spine and arms, and the fresh
    # searches that then ran won 86 % of the time (README "Tracking mode")
    tracking_temperature_factor: float = 0.5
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
    recovery_residual_ratio: float = 1.1
    recovery_reference: str = 'search'
    recovery_window: int = 5
    recovery_max_root_step: float = 0.3
    recovery_max_joint_step: float = 1.0
    recovery_min_limb_support: float = 0.5
    recovery_interval: int = 0
    recovery_restarts: int = 0
    recovery_margin: float = 0.05
    edge_weight: float = 0.0  # > 0 with edge maps: Eq. 1 + this x the edge term (edge_refine)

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
        self.resolution = working_resolution(self.resolution)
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


class PoseEstimator(StartPoses, Tracking):
    """
    Estimate avatar poses from sets of silhouettes of a rig at the working resolution.

    The start-pose search is :class:`~silpose_ros.core.start_poses.StartPoses`, tracking mode and
    its recovery checks :class:`~silpose_ros.core.tracking.Tracking`.
    """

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
        self.last_recovery, self.last_fresh = '', None  # last_fresh: (trigger, won) of this frame
        # estimating from some cameras (a set with cameras missing): see cameras()
        self._views: dict = {}
        self._used: tuple | None = None
        self._in_view = False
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

    # ------------------------------------------------------------------ estimation
    def estimate(
        self, silhouettes, truth: np.ndarray | None = None, mode: str | None = None, edges=None
    ) -> Estimate:
        """
        Estimate the pose for one set of silhouettes.

        (one boolean mask per camera, working resolution). None for a camera missing from the set:
        the pose is then estimated from the cameras present only (see :meth:`cameras`). ``edges``:
        edge distance maps per camera (edge_cue), used only when ``edge_weight`` > 0.
        """
        if not self._in_view:
            used = tuple(i for i, s in enumerate(silhouettes) if s is not None)
            if self._used is not None and used != self._used:
                self._floor = None  # residuals over other cameras do not compare
            self._used = used
            if len(used) < len(silhouettes) and len(silhouettes) == len(self.rig):
                with self.cameras(used):
                    return self.estimate([silhouettes[i] for i in used], truth, mode,
                                         None if edges is None else [edges[i] for i in used])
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
        self.last_recovery, self.last_fresh = '', None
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
        if edges is not None and cfg.edge_weight > 0:  # the output only: the track goes on as is
            result, n = refine_result(self.evaluator, self.model, result, edges, cfg.edge_weight)
            extra, computed_extra = extra + n, computed_extra + n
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
            result.computed_evaluations + computed_extra,
            result.temperature_steps,
            result.start_temperature,
            time.perf_counter() - t0,
            mode,
            result,
            pos,
        )

    @contextlib.contextmanager
    def cameras(self, indices):
        """
        Estimate from the rig's cameras ``indices`` alone while inside, then from all again.

        Their rig and evaluators are kept per subset (built once, the body in use swapped in);
        the tracking state goes on across a change of cameras, but :meth:`estimate` restarts
        the residual floor then, since residuals over other cameras do not compare.
        """
        key = tuple(int(i) for i in indices)
        if not key:
            raise SilhouetteMissing('no camera in the set')
        full = (self.rig, self.evaluator, self._coarse)
        views = self._views
        if key not in views:
            if not isinstance(self.evaluator, SilhouetteEvaluator):
                raise ValueError('estimating from some cameras needs the built-in evaluator')
            rig = replace(self.rig, cameras=tuple(self.rig[i] for i in key))
            views[key] = (rig, SilhouetteEvaluator(rig, self.model, self.evaluator.threads), None)
        self.rig, self.evaluator, self._coarse = views[key]
        for ev in (self.evaluator, self._coarse):
            if ev is not None and ev.model is not self.model:
                ev.use_model(self.model)
        self._in_view = True
        try:
            yield self
        finally:
            views[key] = (self.rig, self.evaluator, self._coarse)
            self.rig, self.evaluator, self._coarse = full
            self._in_view = False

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

    def _search(self, silhouettes, turned_round: bool = True, restarts: int | None = None,
                also: np.ndarray | None = None):
        """
        Search from the silhouettes alone: single mode's path.

        Start poses, posture search, chains with successive halving, and (``turned_round``) the
        turned-round check; ``restarts`` chains (None: the configured number). Returns (result,
        start pose, evaluations and computed evaluations outside the result's own chain, each
        counted once: an evaluation outside any chain is computed too). ``also``: more start
        poses, each one more chain after the silhouettes' own (whose seeds stay as they were).
        """
        cfg = self.config
        anneal_cfg = cfg.anneal
        starts, extra = self.start_poses(silhouettes, restarts)
        if also is not None:
            starts = np.concatenate([starts, np.atleast_2d(also)])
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
        # `extra` so far is outside any chain (start poses, the turned-round check): computed as
        # counted. The other chains add their own counts to each.
        computed_extra = extra + (
            sum(r.computed_evaluations for r in runs + runs_trial) - result.computed_evaluations
        )
        extra += sum(r.evaluations for r in runs + runs_trial) - result.evaluations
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
