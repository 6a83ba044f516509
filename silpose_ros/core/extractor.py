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
    clean_mask,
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

    Coarse to fine (``refine_band`` > 0 with ``scale`` < 1, the default): the model is learnt at
    the camera's resolution, and a coarse twin from the same frames area-downscaled to the model
    size. The coarse model finds the person; the camera-resolution model then decides only the
    camera pixels of the coarse pixels near its silhouette: within ``refine_band`` pixels inside
    its rim, one outside, and the same around what the coarse density test took for foreground
    where that joins the mask's largest blob (a thin limb whose coarse pixels blend it with the
    background is often dropped by edge_coverage or the blob filter, but not missed by the test
    itself; around other blobs it would grow false foreground). Such a pixel's value is the
    fraction of its block that the fine test finds foreground, the coarse silhouette's other
    pixels are 1 and the rest 0; that soft map is rectified at the model size and thresholded at
    a half, as the camera-resolution path's mask is after its area downscale. The fine decisions
    get no morphology (measured: opening, closing and hole filling at the camera's resolution add
    false foreground) and no edge_coverage (their real coverage replaces it); the blob filter
    (min_blob_fraction, max_components) runs once more on the result at the model size, and what
    it drops is 0.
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
        self.refine = self._refines(self.params)
        # block edges of the model's pixels in camera pixels, for the coarse-to-fine path
        self._ys, self._xs = (
            np.rint(np.arange(n + 1) * size / n).astype(np.int64)
            for n, size in zip(self.model_size[::-1], (camera.height, camera.width))
        )
        self._coarse = self._coarse_of = self._blobs = None
        self.model = model or BackgroundModel(camera.name, self.model_params(self.params))

    def _refines(self, params: BackgroundParams) -> bool:
        return self.scale < 1.0 and params.refine_band > 0

    def model_params(self, params: BackgroundParams) -> BackgroundParams:
        """Return ``params`` with the opening and closing sizes scaled to the model's size."""
        if self.scale == 1.0:
            return params

        def odd(size):  # the nearest odd size: an even element shifts the mask
            return 2 * round((size * self.scale - 1) / 2) + 1 if size > 1 else size

        return replace(params, open_size=odd(params.open_size), close_size=odd(params.close_size))

    def set_params(self, params: BackgroundParams) -> None:
        """Take new parameters (camera pixels) for the model in use; see model_params."""
        if self._refines(params) != self.refine:
            raise BackgroundError(
                f"{self.camera.name}: 'refine_band' can go to or from 0 only with a new "
                f'background (the coarse-to-fine path learns it at the camera resolution)')
        self.params = params
        self.model.set_params(params if self.refine else self.model_params(params))
        self._coarse_of = None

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
        self.refine = self._refines(self.params)
        if self.refine:
            model = BackgroundModel(self.camera.name, self.params).learn(frames)
        else:
            model = BackgroundModel(self.camera.name, self.model_params(self.params))
            model.learn([self._to_model_size(np.asarray(f)) for f in frames])
        self.model = model
        if self.refine:
            self.coarse_model()  # now, so the first image is not late
        return model

    def coarse_model(self) -> BackgroundModel:
        """
        Return the coarse-to-fine path's model at the model size.

        Learnt from the camera-resolution model's frames, area-downscaled; again whenever that
        model or the parameters change (also a model set from outside, e.g. a worker's).
        """
        if self._coarse_of is not self.model:
            model = self.model
            size = (self.camera.height, self.camera.width)
            if not model.ready or model.shape[:2] != size:
                raise BackgroundSizeError(
                    f'{self.camera.name}: refine_band > 0 needs a background learnt at the '
                    f'camera resolution {size[1]}x{size[0]}, '
                    + (f'this one is {model.shape[1]}x{model.shape[0]}' if model.ready
                       else 'none is learnt yet'))
            self._coarse = BackgroundModel(self.camera.name, self.model_params(model.params))
            self._coarse.learn([self._to_model_size(f) for f in model.frames])
            self._coarse_of = model
            # the coarse clean-up's blob filter alone, for the result
            self._blobs = replace(self._coarse.params, open_size=0, close_size=0,
                                  max_hole_fraction=0.0)
        return self._coarse

    def process(self, image: np.ndarray) -> np.ndarray:
        self.check_size(image)
        if self.refine:
            return self._rectified(self.coverage(image))
        mask = self.model.segment(self._to_model_size(image))
        return self.downscale(mask)

    def coverage(self, image: np.ndarray) -> np.ndarray:
        """
        Return the coarse-to-fine path's silhouette at the model size, uint8 coverage 0..255.

        Before rectification (see the class doc).
        """
        import cv2

        coarse = self.coarse_model()
        mask, raw = coarse.segment(self._to_model_size(image), with_raw=True)
        side = 2 * self.params.refine_band + 1
        k3 = np.ones((3, 3), np.uint8)
        inner = cv2.erode(mask.view(np.uint8), np.ones((side, side), np.uint8))
        # What the coarse test took for foreground and the clean-up dropped (a thin limb) is looked
        # at again where it joins the mask's largest blob, the person: around a false blob
        # elsewhere (floor clutter) it would only let that grow.
        n, labels = cv2.connectedComponents((mask | raw).view(np.uint8), connectivity=8)
        area = np.bincount(labels[mask], minlength=n)
        near = mask | (labels == area.argmax()) if area.any() else mask
        by, bx = np.nonzero(cv2.dilate(near.view(np.uint8), k3) > inner)
        soft = inner * np.uint8(255)
        if by.size == 0:
            return soft
        frac = self.model.block_coverage(image, self._ys, self._xs, by, bx)
        soft[by, bx] = np.rint(frac * np.float32(255.0)).astype(np.uint8)
        # The blob filter again: a speck of sensor or JPEG noise among the coarse test's
        # candidates is a whole block's worth of fine foreground, which the coarse mask dropped.
        keep = cv2.dilate(clean_mask(soft >= 128, self._blobs).view(np.uint8), k3)
        soft[keep == 0] = 0
        return soft

    def _model_maps(self):
        """
        Rectification maps at the model's size, in the model image's pixel coordinates.

        None when the camera needs no rectification (``RawCalibration.maps_at``).
        """
        raw = self.camera.raw
        if raw is None or raw.is_identity():
            return None
        return raw.maps_at(*self.model_size)

    def _rectified(self, m8: np.ndarray) -> np.ndarray:
        """Rectify a uint8 map at the model's size (no pass at the camera's), resize, threshold."""
        import cv2

        maps = self._model_maps()
        if maps is not None:
            m8 = cv2.remap(m8, maps[0], maps[1], cv2.INTER_LINEAR)
        if m8.shape[1] != self.width or m8.shape[0] != self.height:
            inter = cv2.INTER_AREA if m8.shape[1] > self.width else cv2.INTER_LINEAR
            m8 = cv2.resize(m8, (self.width, self.height), interpolation=inter)
        return np.where(m8 >= 128, np.uint8(255), np.uint8(0))

    def downscale(self, mask: np.ndarray) -> np.ndarray:
        import cv2

        m8 = np.where(mask, np.uint8(255), np.uint8(0))
        if self.scale < 1.0:
            return self._rectified(m8)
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
