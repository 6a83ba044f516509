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

"""One camera's path from a raw image to a working-resolution silhouette (background model)."""

from __future__ import annotations

from dataclasses import replace
from typing import Sequence

import numpy as np
from silpose_ros.core.background import (
    BackgroundError,
    BackgroundModel,
    BackgroundParams,
    BackgroundSizeError,
)


class SilhouetteExtractor:
    """
    One camera's path from a raw image to a working-resolution silhouette.

    Background subtraction on the raw image, rectification of the mask (``Camera.rectify``,
    bilinear so partial coverage survives), area downscaling (cv2.INTER_AREA) and a 50 % threshold.
    Output: uint8 0/255, (height, width).

    ``scale`` < 1 runs the background model on area-downscaled images (learning and segmenting
    alike) and rectifies the mask at that smaller size, with the rectification maps resampled to
    it, before the area downscale to the working resolution: about 1/scale^2 times cheaper, and
    nothing runs at the camera's resolution but the first area downscale. The opening and
    closing sizes are given in camera pixels and scaled with it (to the nearest odd size; 1 is
    off), so they cover the same part of the scene at every scale; the model gets those scaled
    sizes. ``scale`` 0 means the working resolution itself (``width`` / the camera's width): one
    area downscale, the model, one remap. 1 keeps the model at the camera's resolution and
    rectifies the mask there.
    """

    def __init__(
        self,
        camera,
        width: int,
        height: int,
        model: BackgroundModel | None = None,
        scale: float = 1.0,
    ):
        if not (scale == 0 or 0.05 <= scale <= 1.0):
            raise BackgroundError(
                f'{camera.name}: background scale must be 0 (the working resolution) or in '
                f'[0.05, 1], got {scale}'
            )
        self.camera = camera
        self.width, self.height = int(width), int(height)
        self.scale = float(scale) if scale else min(1.0, self.width / camera.width)
        self.model_size = (
            max(1, round(camera.width * self.scale)),
            max(1, round(camera.height * self.scale)),
        )
        self.params = model.params if model is not None else BackgroundParams()
        self.model = model or BackgroundModel(camera.name, self.model_params(self.params))

    def model_params(self, params: BackgroundParams) -> BackgroundParams:
        """Return ``params`` with the opening and closing sizes scaled to the model's size."""
        if self.scale == 1.0:
            return params

        def odd(size):  # the nearest odd size: an even element shifts the mask
            return 2 * round((size * self.scale - 1) / 2) + 1 if size > 1 else size

        return replace(params, open_size=odd(params.open_size), close_size=odd(params.close_size))

    def set_params(self, params: BackgroundParams) -> None:
        """Take new parameters (camera pixels) for the model in use; see model_params."""
        self.params = params
        self.model.set_params(self.model_params(params))

    def check_size(self, image: np.ndarray) -> None:
        h, w = image.shape[:2]
        if (w, h) != (self.camera.width, self.camera.height):
            raise BackgroundSizeError(
                f'{self.camera.name}: image is {w}x{h}, the calibration expects '
                f'{self.camera.width}x{self.camera.height}'
            )

    def _to_model_size(self, image: np.ndarray) -> np.ndarray:
        if self.scale == 1.0:
            return image
        import cv2

        return cv2.resize(image, self.model_size, interpolation=cv2.INTER_AREA)

    def learn(self, frames, params: BackgroundParams | None = None) -> BackgroundModel:
        """
        Learn a new model from raw camera frames (checked against the calibration).

        Returns it, and uses it.
        """
        frames = list(frames) if not isinstance(frames, np.ndarray) else frames
        for f in frames:
            self.check_size(np.asarray(f))
        self.params = params or self.params
        model = BackgroundModel(self.camera.name, self.model_params(self.params))
        model.learn([self._to_model_size(np.asarray(f)) for f in frames])
        self.model = model
        return model

    def process(self, image: np.ndarray) -> np.ndarray:
        self.check_size(image)
        mask = self.model.segment(self._to_model_size(image))
        return self.downscale(mask)

    def _model_maps(self):
        """
        Rectification maps at the model's size, in the model image's pixel coordinates.

        None when the camera needs no rectification (``RawCalibration.maps_at``).
        """
        raw = self.camera.raw
        if raw is None or raw.is_identity():
            return None
        return raw.maps_at(*self.model_size)

    def downscale(self, mask: np.ndarray) -> np.ndarray:
        import cv2

        m8 = np.where(mask, np.uint8(255), np.uint8(0))
        if self.scale < 1.0:
            # rectify at the model's size: no pass at the camera's resolution
            maps = self._model_maps()
            if maps is not None:
                m8 = cv2.remap(m8, maps[0], maps[1], cv2.INTER_LINEAR)
            if m8.shape[1] != self.width or m8.shape[0] != self.height:
                inter = cv2.INTER_AREA if m8.shape[1] > self.width else cv2.INTER_LINEAR
                m8 = cv2.resize(m8, (self.width, self.height), interpolation=inter)
            return np.where(m8 >= 128, np.uint8(255), np.uint8(0))
        if m8.shape[:2] != (self.camera.height, self.camera.width):
            m8 = cv2.resize(
                m8, (self.camera.width, self.camera.height), interpolation=cv2.INTER_LINEAR
            )
        rect = self.camera.rectify(m8, interpolation=cv2.INTER_LINEAR)
        if rect.shape[1] != self.width or rect.shape[0] != self.height:
            rect = cv2.resize(rect, (self.width, self.height), interpolation=cv2.INTER_AREA)
        return np.where(rect >= 128, np.uint8(255), np.uint8(0))


def silhouettes_from_images(
    extractors: Sequence[SilhouetteExtractor], images: Sequence[np.ndarray], map_fn=map
) -> list[np.ndarray]:
    """
    One synchronised set of decoded camera images -> working-resolution silhouettes.

    (uint8 0/255), in the extractors' camera order: background subtraction, rectification and
    downscaling per camera (:meth:`SilhouetteExtractor.process`). The per-set step of camera_sync's
    worker and of ``silpose process-bag``; ``map_fn`` may be a thread pool's map, since numba,
    numpy and OpenCV release the GIL.
    """
    return list(map_fn(lambda pair: pair[0].process(pair[1]), zip(extractors, images)))
