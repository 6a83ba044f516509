"""Pose estimation from one set of silhouettes: start pose, annealing, result. No ROS here.

``PoseEstimator`` is what the estimator node, ``silpose process-bag`` and ``silpose bench`` all run.

Start pose (``single`` mode, the paper's protocol: nothing is known about the person but the silhouettes):
1. the centroid of each camera's silhouette is back-projected to a ray; the point closest to all rays (least
   squares) gives the person's place on the floor and the height of their centre, which sets root_z relative to
   the default stance (a crouching person's centre is lower);
2. the model's default pose is tried there at ``heading_candidates`` evenly spaced headings and the best
   silhouette match is kept. These evaluations count in the totals.
``tracking`` mode starts from the previous estimate instead, with its own start temperature and step scale.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from .anneal import AnnealConfig, Annealer, AnnealResult
from .avatar import AvatarModel
from .cameras import Rig, parse_resolution

MODES = ("single", "tracking")


@dataclass
class EstimatorConfig:
    resolution: tuple[int, int] = (160, 120)
    anneal: AnnealConfig = field(default_factory=AnnealConfig)
    mode: str = "single"
    heading_candidates: int = 8
    tracking_start_temperature: float | None = None  # None: automatic rule, scaled by the factor below
    tracking_temperature_factor: float = 0.1
    tracking_step_scale: float = 0.4
    min_silhouette_pixels: int = 20

    def validate(self) -> "EstimatorConfig":
        self.resolution = parse_resolution(self.resolution)
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        if self.heading_candidates < 1:
            raise ValueError(f"heading_candidates must be >= 1, got {self.heading_candidates}")
        if self.tracking_start_temperature is not None and self.tracking_start_temperature <= 0:
            raise ValueError("tracking_start_temperature must be > 0 or automatic")
        if not 0 < self.tracking_step_scale:
            raise ValueError("tracking_step_scale must be > 0")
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
        """(evaluation index, silhouette residual, positional residual cm or None) for every improvement."""
        ev, res, poses = self.anneal.trace_arrays()
        pos = model.positional_residual_cm(poses, np.broadcast_to(truth, poses.shape)) if truth is not None else None
        return ev, res, pos


class SilhouetteMissing(ValueError):
    """Raised when a set of silhouettes is too empty to estimate a pose from."""


class PoseEstimator:
    """Estimate avatar poses from sets of silhouettes of a rig at the working resolution."""

    def __init__(self, rig: Rig, model: AvatarModel, config: EstimatorConfig | None = None, evaluator=None):
        from .evaluator import SilhouetteEvaluator
        self.config = (config or EstimatorConfig()).validate()
        self.model = model
        self.rig = rig.at_resolution(self.config.resolution)
        self.evaluator = evaluator or SilhouetteEvaluator(self.rig, model)
        self.previous: np.ndarray | None = None

    def reconfigure(self, **changes) -> None:
        """Change annealing or estimator settings; they apply from the next frame."""
        anneal_fields = AnnealConfig.__dataclass_fields__
        a = {k: v for k, v in changes.items() if k in anneal_fields}
        e = {k: v for k, v in changes.items() if k not in anneal_fields}
        new = replace(self.config, anneal=replace(self.config.anneal, **a), **e)
        if tuple(parse_resolution(new.resolution)) != tuple(self.config.resolution):
            raise ValueError("the resolution cannot change on a running estimator; create a new one")
        self.config = new.validate()

    def reset(self) -> None:
        self.previous = None

    # ------------------------------------------------------------------ start pose
    def locate(self, silhouettes) -> np.ndarray:
        """Triangulate the silhouettes' centroids: the least-squares point closest to all centroid rays."""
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
            raise SilhouetteMissing(f"need a silhouette of at least {self.config.min_silhouette_pixels} pixels in "
                                    f"two cameras to locate the person, got {used}")
        return np.linalg.solve(A, b)

    def _default_centroid_height(self) -> float:
        kin = self.model.forward(self.model.default_pose)
        c = kin.centers[0]
        w = (self.model.radii ** 2).mean(axis=1) * (np.linalg.norm(c[:, 1] - c[:, 0], axis=1) + self.model.radii.mean(axis=1))
        return float((c.mean(axis=1)[:, 2] * w).sum() / w.sum())

    def start_pose(self, silhouettes) -> tuple[np.ndarray, int]:
        """A start pose derived from the silhouettes alone, and the number of evaluations it cost."""
        m = self.model
        centre = self.locate(silhouettes)
        q = m.default_pose.copy()
        iz = m.index("root_z")
        q[m.index("root_x")], q[m.index("root_y")] = centre[0], centre[1]
        q[iz] = q[iz] + centre[2] - self._default_centroid_height()
        n = self.config.heading_candidates
        cands = np.repeat(q[None], n, axis=0)
        cands[:, m.index("root_yaw")] = -np.pi + 2 * np.pi * (np.arange(n) + 0.5) / n
        cands = m.clip(cands)
        res = self.evaluator.evaluate(cands)
        return cands[int(np.argmin(res))], n

    # ------------------------------------------------------------------ estimation
    def estimate(self, silhouettes, truth: np.ndarray | None = None, mode: str | None = None) -> Estimate:
        """Estimate the pose for one set of silhouettes (one boolean mask per camera, working resolution)."""
        t0 = time.perf_counter()
        cfg = self.config
        mode = mode or cfg.mode
        if len(silhouettes) != len(self.rig):
            raise ValueError(f"expected {len(self.rig)} silhouettes (cameras {', '.join(self.rig.names)}), "
                             f"got {len(silhouettes)}")
        w, h = cfg.resolution
        for cam, s in zip(self.rig, silhouettes):
            if s.shape[:2] != (h, w):
                raise ValueError(f"silhouette of camera {cam.name} is {s.shape[1]}x{s.shape[0]}, expected {w}x{h}")
        self.evaluator.set_observation(silhouettes)
        anneal_cfg = cfg.anneal
        T0 = None
        if mode == "tracking" and self.previous is not None:
            start, extra = self.previous.copy(), 0
            anneal_cfg = replace(anneal_cfg, step_scale=anneal_cfg.step_scale * cfg.tracking_step_scale)
            T0 = cfg.tracking_start_temperature
        else:
            start, extra = self.start_pose(silhouettes)
        annealer = Annealer(self.evaluator.evaluate, self.model.lower, self.model.upper, self.model.steps, anneal_cfg)
        if mode == "tracking" and self.previous is not None and T0 is None:
            T0, extra = annealer.auto_start_temperature(start)
            T0 *= cfg.tracking_temperature_factor
        result = annealer.run(start, start_temperature=T0)
        self.previous = result.pose.copy()
        kp = self.model.keypoints_of(result.pose)[0]
        pos = float(self.model.positional_residual_cm(result.pose, truth)[0]) if truth is not None else None
        return Estimate(result.pose, result.residual, kp, start, result.evaluations + extra,
                        result.computed_evaluations + extra, result.temperature_steps, result.start_temperature,
                        time.perf_counter() - t0, mode, result, pos)
