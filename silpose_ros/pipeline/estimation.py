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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from silpose_ros.core.estimator import PoseEstimator, SilhouetteMissing
from silpose_ros.core.residual import residual_image, tile


OK = 'ok'
NO_PERSON = 'no_silhouette'
FAILED = 'error'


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

    @property
    def ok(self) -> bool:
        return self.status == OK


class EstimationStage:
    """One :class:`PoseEstimator` and what a front end does around it for every set."""

    def __init__(self, estimator: PoseEstimator):
        self.estimator = estimator

    @property
    def config(self):
        return self.estimator.config

    def reconfigure(self, **changes) -> None:
        self.estimator.reconfigure(**changes)

    def reset(self) -> None:
        self.estimator.reset()

    def estimate(self, masks, residual_image: bool = False) -> EstimationResult:
        """
        ``masks``: one boolean.

        (or 0/non-zero) silhouette per camera at the working resolution.
        """
        masks = [np.asarray(m) != 0 for m in masks]
        try:
            e = self.estimator.estimate(masks)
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
        )
        if residual_image:
            r.residual_image = self.residual_image(masks, e.pose)
        return r

    def residual_image(self, masks, pose) -> np.ndarray:
        rendered = self.estimator.evaluator.spans_masks(pose)
        return tile([residual_image(np.asarray(o) != 0, s) for o, s in zip(masks, rendered)])
