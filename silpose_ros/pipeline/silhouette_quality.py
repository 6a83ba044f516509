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
Silhouette quality on real footage, by the agreement between cameras.

ROS-free. Two silhouette methods per camera, learnt from the same empty-room frames:

- ``kde``: the package's background model (:class:`silpose_ros.core.extractor.SilhouetteExtractor`
  with camera_sync's parameters, clean-up included), what the estimator sees;
- ``median@T``: the per-pixel median of those frames and a threshold ``T`` on the RGB distance
  (:func:`silpose_ros.core.background_plate.median_difference`), no clean-up, for every ``T`` of a
  sweep, at the model's image size (``background_scale``); it goes through the same
  rectification and downscaling as the model's mask;
- ``median+clean@T``: the same with the model's clean-up (:func:`silpose_ros.core.background.
  clean_mask`, camera_sync's open/close, blob and hole settings), so the density model and the
  clean-up can be told apart.

Each frame's silhouettes are scored by :func:`silpose_ros.core.visual_hull.hull_agreement` (the
leave-one-out hull's IoU per camera); :func:`summarise` averages over frames and names the
baseline's best threshold per variant (by the mean leave-one-out IoU over cameras and frames,
so the baseline gets its most favourable setting).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from silpose_ros.core.background import BackgroundModel, clean_mask
from silpose_ros.core.background_plate import median_difference, median_plate
from silpose_ros.core.extractor import SilhouetteExtractor
from silpose_ros.core.visual_hull import hull_agreement


KDE = 'kde'
DEFAULT_THRESHOLDS = (10, 15, 20, 25, 30, 40, 50, 60, 80)


def median_name(threshold: float, clean: bool = False) -> str:
    return f'median{"+clean" if clean else ""}@{threshold:g}'


@dataclass
class CameraMethods:
    """One camera's two silhouette methods, learnt from its empty-room frames."""

    extractor: SilhouetteExtractor
    plate: np.ndarray  # at the model's size

    @classmethod
    def learn(cls, camera, resolution, params, frames, scale: float = 1.0) -> 'CameraMethods':
        w, h = resolution
        ex = SilhouetteExtractor(camera, w, h, BackgroundModel(camera.name, params), scale)
        ex.learn(frames, params)
        return cls(ex, median_plate([cls._small(ex, f) for f in frames]))

    @staticmethod
    def _small(ex, image):
        """Return ``image`` at the model's size (the area downscale the model's input gets)."""
        import cv2

        if tuple(ex.model_size) == (image.shape[1], image.shape[0]):
            return image
        return cv2.resize(image, tuple(ex.model_size), interpolation=cv2.INTER_AREA)

    def silhouettes(self, image: np.ndarray, thresholds) -> dict[str, np.ndarray]:
        """Return {method: bool (H, W) working-resolution silhouette} of one raw image."""
        out = {KDE: self.extractor.process(image) > 0}
        params = self.extractor.model_params(self.extractor.params)
        image = self._small(self.extractor, image)
        for t in thresholds:
            raw = median_difference(image, self.plate, t)
            out[median_name(t)] = self.extractor.downscale(raw) > 0
            out[median_name(t, True)] = self.extractor.downscale(clean_mask(raw, params)) > 0
        return out


def frame_scores(grid, per_camera: list[dict[str, np.ndarray]]) -> dict[str, list]:
    """Return {method: [CameraAgreement per camera]} for one frame's silhouettes."""
    return {m: hull_agreement(grid, [s[m] for s in per_camera]) for m in per_camera[0]}


def _mean(values) -> float:
    """Return the mean of the finite values (nan, without a warning, when there is none)."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else float('nan')


def summarise(records: list[dict[str, list]], names: list[str], thresholds) -> dict:
    """
    Average the frames' scores per method and camera; name the best median threshold.

    Returns {'methods': {method: {'cameras': {name: {...}}, 'mean_loo_iou': x}}, 'best_median':
    method, 'best_median_clean': method, 'frames': n}.
    """
    methods = {}
    for m in records[0]:
        cams = {}
        for c, name in enumerate(names):
            rows = [r[m][c] for r in records]
            cams[name] = {
                'loo_iou': _mean([a.loo_iou for a in rows]),
                'explained': _mean([a.explained for a in rows]),
                'silhouette_px': float(np.mean([a.silhouette_px for a in rows])),
                'loo_px': float(np.mean([a.loo_px for a in rows])),
            }
        methods[m] = {'cameras': cams,
                      'mean_loo_iou': float(np.mean([v['loo_iou'] for v in cams.values()]))}
    out = {'methods': methods, 'frames': len(records)}
    for key, clean in (('best_median', False), ('best_median_clean', True)):
        names_t = [median_name(t, clean) for t in thresholds]
        out[key] = max(names_t, key=lambda m: methods[m]['mean_loo_iou']) if names_t else None
    return out
