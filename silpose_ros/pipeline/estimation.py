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
The per-set estimation step that the estimator node and ``silpose process-bag`` share.

One set of silhouettes in, one :class:`EstimationResult` out. ROS-free.

It owns what both front ends must do alike: a set with nobody in view drops the tracking state
(tracking a person who left would start from a stale place), any other failure of one set is a
result with its cause rather than an exception that ends a worker or a batch, and the residual
image is drawn only when asked for.

A camera missing from a set (its silhouette None; camera_sync sends a 0x0 image) is left out of
the estimate, which then uses the cameras present, as long as there are ``min_cameras`` of them
(capped at the rig's count); the result names the cameras it lacked (:func:`residual_context`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from silpose_ros.core.estimator import PoseEstimator, SilhouetteMissing
from silpose_ros.core.residual import residual_image, tile
from silpose_ros.pipeline import health


OK = 'ok'
NO_PERSON = 'no_silhouette'
FAILED = 'error'
TOO_FEW_CAMERAS = 'too_few_cameras'  # the cause of a set with fewer than min_cameras


@dataclass
class EstimationResult:
    status: str  # OK, NO_PERSON or FAILED
    detail: str = ''  # why, when not OK
    cause: str = ''  # the failure's kind (an exception's type name), for counting per cause
    pose: np.ndarray | None = None
    residual: float = float('nan')
    keypoints: np.ndarray | None = None
    evaluations: int = 0
    temperature_steps: int = 0  # the winning chain's
    seconds: float = 0.0  # the estimator's own time
    residual_image: np.ndarray | None = None  # rgb8, the cameras tiled left to right
    missing: tuple = ()  # the names of the cameras missing from the set, not evaluated
    # tracking mode: (the check that failed, core.tracking.TRIGGERS; whether the fresh search's
    # pose was kept) when this set was searched afresh, else None
    fresh_search: tuple | None = None

    @property
    def ok(self) -> bool:
        return self.status == OK


class EstimationStage:
    """One :class:`PoseEstimator` and what a front end does around it for every set."""

    def __init__(self, estimator: PoseEstimator, min_cameras: int = 2):
        self.estimator = estimator
        self.min_cameras = int(min_cameras)

    @property
    def config(self):
        return self.estimator.config

    def reconfigure(self, **changes) -> None:
        self.estimator.reconfigure(**changes)

    def reset(self) -> None:
        self.estimator.reset()

    def estimate(self, masks, residual_image: bool = False, edges=None) -> EstimationResult:
        """
        ``masks``: one boolean.

        (or 0/non-zero) silhouette per camera at the working resolution; None: missing.
        ``edges``: the set's edge distance maps (core.edge_cue), for ``edge_weight`` > 0.
        """
        masks = [None if m is None else np.asarray(m) != 0 for m in masks]
        names = self.estimator.rig.names
        missing = tuple(n for n, m in zip(names, masks) if m is None)
        need = min(self.min_cameras, len(names))
        if len(names) - len(missing) < need:
            return EstimationResult(
                FAILED, f'{len(names) - len(missing)} of {len(names)} cameras in the set (without '
                f'{", ".join(missing)}); min_cameras is {need}', TOO_FEW_CAMERAS, missing=missing)
        try:
            e = self.estimator.estimate(masks, edges=edges)
        except SilhouetteMissing as exc:
            self.estimator.reset()
            return EstimationResult(NO_PERSON, str(exc), 'SilhouetteMissing')
        # one bad set must not end a live worker or a long batch
        except Exception as exc:  # noqa: BLE001
            return EstimationResult(FAILED, f'{type(exc).__name__}: {exc}', type(exc).__name__)
        r = EstimationResult(
            OK,
            pose=e.pose,
            residual=float(e.residual),
            keypoints=e.keypoints,
            evaluations=int(e.evaluations),
            temperature_steps=int(e.temperature_steps),
            seconds=float(e.seconds),
            missing=missing,
            fresh_search=self.estimator.last_fresh,
        )
        if residual_image:
            r.residual_image = self.residual_image(masks, e.pose)
        return r

    def residual_image(self, masks, pose) -> np.ndarray:
        """Return the cameras' residual images tiled; a missing camera's tile is plain grey."""
        rendered = self.estimator.evaluator.spans_masks(pose)
        return tile([
            np.full(s.shape + (3,), 96, np.uint8) if o is None
            else residual_image(np.asarray(o) != 0, s) for o, s in zip(masks, rendered)])


def residual_context(result: EstimationResult, cameras) -> health.Status:
    """
    Return what a published residual was computed over, as one diagnostics entry.

    OK from every camera, WARN when cameras were missing (degraded: the residual pools fewer
    views, so it does not compare with a full set's).
    """
    used = [c for c in cameras if c not in result.missing]
    values = [('residual', f'{result.residual:.6f}'), ('cameras used', ', '.join(used)),
              ('cameras missing', ', '.join(result.missing) or 'none')]
    if result.missing:
        return health.Status(health.WARN, 'estimator: residual', f'degraded: from {len(used)} of '
                             f'{len(cameras)} cameras, without {", ".join(result.missing)}',
                             values)
    return health.Status(health.OK, 'estimator: residual', f'from all {len(cameras)} cameras',
                         values)


def warm_kernels(say, patience: float = 2.0) -> None:
    """Compile or load the estimator's kernels; ``say`` so when they take over `patience` s."""
    # a first run after an install or an update compiles them for tens of seconds, unseen: the
    # demo's first frame, or process-video's first set, seemed to hang for a minute
    import threading
    import time

    from silpose_ros.core import estimator

    def warm():
        try:
            estimator.warmup()
        except Exception:  # noqa: BLE001 - only a head start: the first estimate meets the
            pass  # same failure where its errors are handled and named

    t0, job = time.perf_counter(), threading.Thread(target=warm, daemon=True)
    job.start()
    job.join(patience)  # loaded from numba's disk cache well before 2 s
    if job.is_alive():
        say("compiling the estimator's kernels (the first run after an install or an update; "
            'numba keeps them on disk for later runs)')
        job.join()
        say(f'compiled them in {time.perf_counter() - t0:.0f} s')
