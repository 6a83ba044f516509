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
Background subtraction for silhouettes.

The non-parametric kernel density model of Elgammal, Harwood & Davis, "Non-parametric Model for
Background Subtraction" (ECCV 2000). No ROS here.

Model (per pixel, learnt from N frames of the empty scene, in the order given, so "consecutive"
means consecutive in that order):

- Density of a new value x_t (C channels, channels independent, Gaussian kernel per channel)::

      Pr(x_t) = 1/N * sum_i prod_j 1/sqrt(2 pi sigma_j^2) * exp(-(x_tj - x_ij)^2 / (2 sigma_j^2))

- Bandwidth per pixel and channel from the median absolute deviation m of consecutive samples
  (``|x_i - x_i+1|`` is distributed N(0, 2 sigma^2)): ``sigma = m / (0.68 * sqrt(2))``, clamped to
  ``[min_sigma, max_sigma]`` (8-bit intensity units) so a perfectly still pixel does not get a zero
  bandwidth.
- Foreground when ``Pr(x_t) < threshold ** C``. ``threshold`` is given per channel (the C-th root
  of the paper's global threshold) so the same value suits mono and colour images.
- Shadow suppression (colour images only), Elgammal et al.'s chromaticity model: with
  s = R + G + B, r = R / s, g = G / s (scaled by 255 to share units with intensities), a
  foreground pixel is relabelled background (shadow or mild highlight) when::

      1/N * sum_i K_r(r_t - r_i) K_g(g_t - g_i) * [min_ratio <= s_t / s_i <= max_ratio]
          >= shadow_threshold ** 2

  (``min_ratio`` / ``max_ratio`` are ``shadow_min_ratio`` / ``shadow_max_ratio``)

  i.e. its chromaticity matches a background sample whose brightness differs only by a plausible
  factor. Mono images have no chromaticity, so this step is skipped for them (a ratio-only test
  would erase every object darker than the background).
- Partly covered pixels (``edge_coverage``): a pixel on the rim of the raw foreground (one with a
  background pixel among its 8 neighbours) whose colour distance from the per-pixel mean of the
  samples is below ``edge_coverage`` times the largest such distance among its foreground
  neighbours is relabelled background. A pixel covered by a fraction a of the person has the
  colour ``a f + (1 - a) b``, at a distance ``a |f - b|`` from the background's, and the density
  test takes it for foreground from a few per cent of cover on: at a reduced resolution (pixels
  of 4x4 camera pixels) that widens every silhouette by about half a pixel all round. This keeps
  the rim pixels that are about half covered, as the area downscale of a full-resolution mask
  does. 0 turns it off.
- Clean-up, in this order: morphological opening (``open_size``), closing (``close_size``), removal
  of connected components smaller than ``min_blob_fraction`` of the image, keeping the
  ``max_components`` largest, filling holes smaller than ``max_hole_fraction`` of the image (larger
  holes are real, e.g. between an arm and the body).

Speed: the sum is evaluated sample by sample and stops as soon as the partial sum reaches the
threshold (the terms are positive, so the decision is exact); most background pixels stop after the
first sample, so the cost is dominated by the foreground. With numba (a dependency of the package)
the loop runs per pixel without the GIL; without numba, the numpy backend evaluates sample by
sample over the still-undecided pixels. ``max_samples`` uses an evenly spaced subset of the learnt
frames per pixel when even that is too slow. Clearly foreign colours skip the samples altogether:
the distance to the per-pixel box of sample values bounds every kernel from above. Bandwidths are
stored as one of 256 log-spaced levels between the clamps (1.2 % apart by default), a byte per
pixel and channel. :func:`warm_up` compiles the numba kernel ahead of the first image.

Memory: a model keeps the samples and per-pixel tables in the one layout its backend reads (numba
pixel by pixel, numpy plane by plane), samples as bytes whenever the learnt frames hold 8-bit
integer values (float32 otherwise; the kernels convert as they read), and the shadow test's
tables only where that test runs. The learnt frames are not kept beside the samples when these
give them back exactly (8- and 16-bit frames, all of them sampled): :attr:`BackgroundModel.frames`
rebuilds them. At 640x480 with 20 frames that is 112 bytes a pixel in colour with numba (34 MB;
129 with numpy) and 24 in mono (35), against 254 and 138 when both layouts and the frames were
kept.

Colour channel order does not matter to the model (the shadow test uses the first two channels'
chromaticity, which is as good as any two); images.decode_image always gives RGB.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
import math
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
from silpose_ros.core.background_clean import clean_mask
from silpose_ros.core.background_kernels import (
    as_8bit_units,
    bytes_if_exact,
    chroma,
    coverage_numpy,
    frames_from_units,
    HAVE_NUMBA,
    segment_numba,
    segment_numpy,
    stack_cp,
    to_cp,
)


IMAGE_SUFFIXES = ('.png', '.jpg', '.jpeg', '.bmp', '.pgm', '.ppm', '.tif', '.tiff')
_SQRT_2PI = math.sqrt(2.0 * math.pi)
_ZERO = np.zeros(1, np.int64)


class BackgroundError(ValueError):
    """A background that cannot be learnt, loaded or applied; the message says which and why."""


class BackgroundSizeError(BackgroundError):
    """An image whose size or channel count differs from the learnt background."""


@dataclass(frozen=True)
class BackgroundParams:
    threshold: float = (
        2e-3  # per-channel density threshold (8-bit units^-1); foreground below threshold**C
    )
    min_sigma: float = 2.0  # kernel bandwidth clamp, 8-bit intensity units
    max_sigma: float = 40.0
    max_samples: int = 0  # 0: all learnt frames; else an evenly spaced subset per pixel (faster)
    shadow_suppression: bool = True
    shadow_threshold: float = 2e-3  # per-channel density threshold of the chromaticity model
    shadow_min_ratio: float = 0.5  # brightness ratio s_t / s_i accepted as shadow ...
    shadow_max_ratio: float = 1.1  # ... or mild highlight
    min_chroma_sigma: float = 1.0  # chromaticity bandwidth clamp (chromaticity * 255)
    open_size: int = 3  # px at the image's own size; 0 or 1 disables
    close_size: int = 7
    min_blob_fraction: float = 5e-4  # of the image area
    max_components: int = 3  # 0: keep all
    max_hole_fraction: float = 2e-3  # of the image area; 0 disables hole filling
    edge_coverage: float = 0.4  # rim pixels less covered than this fraction: background (0: off)
    refine_band: int = 2  # SilhouetteExtractor's coarse-to-fine band, model pixels (0: off)
    backend: str = 'auto'  # 'auto' | 'numba' | 'numpy'

    def validated(self) -> 'BackgroundParams':
        def rng(name, lo, hi):
            v = getattr(self, name)
            if not (lo <= v <= hi):
                raise BackgroundError(f"parameter '{name}' must be in [{lo}, {hi}], got {v}")

        rng('threshold', 1e-30, 1.0)
        rng('shadow_threshold', 1e-30, 1.0)
        rng('min_sigma', 0.01, 255.0)
        rng('max_sigma', self.min_sigma, 1000.0)
        rng('min_chroma_sigma', 0.01, 255.0)
        rng('max_samples', 0, 100000)
        rng('shadow_min_ratio', 0.0, 1.0)
        rng('shadow_max_ratio', 1.0, 10.0)
        rng('open_size', 0, 101)
        rng('close_size', 0, 101)
        rng('min_blob_fraction', 0.0, 1.0)
        rng('max_components', 0, 100000)
        rng('max_hole_fraction', 0.0, 1.0)
        rng('edge_coverage', 0.0, 1.0)
        rng('refine_band', 0, 16)
        if self.backend not in ('auto', 'numba', 'numpy'):
            raise BackgroundError(
                f"parameter 'backend' must be 'auto', 'numba' or 'numpy', got {self.backend!r}"
            )
        if self.backend == 'numba' and not HAVE_NUMBA:
            raise BackgroundError("parameter 'backend' is 'numba' but numba is not installed")
        return self

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))


def _sigma_levels(lo: float, hi: float) -> np.ndarray:
    return np.exp(np.linspace(math.log(lo), math.log(hi), 256)).astype(np.float32)


def describe_shape(shape) -> str:
    h, w = shape[:2]
    c = shape[2] if len(shape) == 3 else 1
    return f'{w}x{h} {"mono" if c == 1 else f"{c}-channel"}'


# ------------------------------------------------------------------------------------------ the
# model
class BackgroundModel:
    """
    Per-pixel kernel density background model.

    ``learn(frames)`` then ``segment(image) -> bool mask``.
    """

    def __init__(self, name: str = '', params: BackgroundParams | None = None, **overrides):
        self.name = name
        self.params = replace(params or BackgroundParams(), **overrides).validated()
        # (N, H, W[, C]) as learnt, only when the samples cannot give them back (see frames)
        self._frames: np.ndarray | None = None
        self._frames_dtype = None
        self._samples: np.ndarray | None = None  # uint8 or float32 8-bit units, layout: _fit
        self._shape: tuple[int, ...] | None = None
        self._n_frames = 0
        self._sidx = None
        self._mean = None  # edge_coverage's per-pixel sample mean (C, P), made on first use

    # ------------------------------------------------------------------ state
    @property
    def ready(self) -> bool:
        return self._samples is not None

    @property
    def shape(self) -> tuple[int, ...] | None:
        """(H, W) or (H, W, C) of the images this model accepts."""
        return self._shape

    @property
    def n_frames(self) -> int:
        return self._n_frames

    @property
    def frames(self) -> np.ndarray | None:
        """
        Return the learnt stack (N, H, W[, C]) in its own dtype.

        Rebuilt from the samples (a new array each time) unless it had to be kept.
        """
        if self._frames is not None or self._samples is None:
            return self._frames
        per_pixel = self._samples.transpose((1, 0, 2) if self._pixel_major else (0, 2, 1))
        units = np.ascontiguousarray(per_pixel)  # (N, P, C)
        return frames_from_units(units, self._frames_dtype).reshape((-1,) + self._shape)

    @property
    def nbytes(self) -> int:
        """Return the bytes of the arrays this model holds (what a --jobs worker is sent)."""
        return sum(v.nbytes for v in vars(self).values() if isinstance(v, np.ndarray))

    def _planes(self) -> np.ndarray:
        """Return the samples as (N, C, P), a view."""
        return self._samples.transpose(1, 2, 0) if self._pixel_major else self._samples

    @property
    def sigma(self) -> np.ndarray | None:
        """Per-pixel, per-channel kernel bandwidth (H, W, C), 8-bit units."""
        if self._sidx is None:
            return None
        h, w = self._shape[:2]
        return self._levels[self._sidx].reshape(h, w, -1)

    @property
    def backend(self) -> str:
        b = self.params.backend
        return ('numba' if HAVE_NUMBA else 'numpy') if b == 'auto' else b

    def set_params(self, params: BackgroundParams | None = None, **overrides) -> None:
        """Change parameters; thresholds and bandwidth clamps re-derive from the learnt frames."""
        self.params = replace(params or self.params, **overrides).validated()
        if self._samples is not None:
            self._fit(self.frames)

    def _where(self) -> str:
        return f'{self.name}: ' if self.name else ''

    # ------------------------------------------------------------------ learning
    def learn(
        self, frames: np.ndarray | Sequence[np.ndarray] | Iterable[np.ndarray]
    ) -> 'BackgroundModel':
        """
        Learn from N >= 2 frames of the empty scene, all of one size.

        (N, H, W) or (N, H, W, C).
        """
        if isinstance(frames, np.ndarray):
            stack = frames
        else:
            frames = list(frames)
            if not frames:
                raise BackgroundError(f'{self._where()}no background frames given')
            first = np.asarray(frames[0]).shape
            for i, f in enumerate(frames):
                if np.asarray(f).shape != first:
                    raise BackgroundSizeError(
                        f'{self._where()}background frame {i} is '
                        f'{describe_shape(np.asarray(f).shape)}, expected {describe_shape(first)} '
                        f'like frame 0'
                    )
            stack = np.stack([np.asarray(f) for f in frames])
        if stack.ndim not in (3, 4) or (stack.ndim == 4 and stack.shape[3] not in (1, 3, 4)):
            raise BackgroundError(
                f'{self._where()}background frames must be (N, H, W) or (N, H, W, C), '
                f'got shape {stack.shape}'
            )
        if stack.ndim == 4 and stack.shape[3] == 4:
            stack = stack[..., :3]  # alpha carries no scene information
        if stack.ndim == 4 and stack.shape[3] == 1:
            stack = stack[..., 0]
        if stack.shape[0] < 2:
            raise BackgroundError(
                f'{self._where()}need at least 2 background frames (bandwidths come from '
                f'consecutive frames), got {stack.shape[0]}'
            )
        self._fit(np.ascontiguousarray(stack))
        return self

    def _fit(self, stack: np.ndarray) -> None:
        p = self.params
        n_all = stack.shape[0]
        units = bytes_if_exact(as_8bit_units(stack))
        samples = stack_cp(units)  # (N, C, P)
        # Bandwidths use all consecutive pairs, even when only a subset of samples is evaluated.
        diffs = np.abs(
            np.diff(
                samples.astype(np.float32)
                if samples.dtype != np.uint8
                else samples.astype(np.int16),
                axis=0,
            )
        )
        m = np.median(diffs, axis=0).astype(np.float32)
        sigma = np.clip(m / np.float32(0.68 * math.sqrt(2.0)), p.min_sigma, p.max_sigma).astype(
            np.float32
        )
        # Bandwidths are kept as one of 256 log-spaced levels (1.2 % apart for the default clamp):
        # a byte per pixel and channel instead of float arrays, which is most of the memory a
        # background pixel reads.
        levels = _sigma_levels(p.min_sigma, p.max_sigma)
        span = math.log(p.max_sigma / p.min_sigma)
        if span > 0:
            sidx = np.rint(np.log(sigma / np.float32(p.min_sigma)) * np.float32(255.0 / span))
        else:
            sidx = np.zeros_like(sigma)
        sidx = np.clip(sidx, 0, 255).astype(np.uint8)
        sigma = levels[sidx]
        if p.max_samples and p.max_samples < n_all:
            pick = np.unique(np.linspace(0, n_all - 1, p.max_samples).round().astype(int))
            samples = samples[pick]
        n, c, npx = samples.shape
        self._shadow = bool(p.shadow_suppression and c == 3)  # mono has no chromaticity
        for name in ('_first', '_klut', '_llut', '_log_t0', '_k', '_target', '_log_target'):
            self.__dict__.pop(name, None)  # the other backend's, from an earlier fit
        self._pixel_major = self.backend == 'numba'
        # Only the layout the backend reads is kept: numpy works plane by plane (N, C, P), numba
        # pixel by pixel (P, N, C), where one pixel's samples are contiguous so a pixel decided
        # after one sample touches one cache line.
        pm = self._pixel_major

        def layout(a, pixel_major_axes):
            return np.ascontiguousarray(a.transpose(pixel_major_axes)) if pm else a

        self._samples = layout(samples, (2, 0, 1))
        self._sidx = np.ascontiguousarray(sidx.T)  # (P, C): numba's, and sigma's
        self._levels = levels
        # Pr < thr^C  <=>  sum_i exp(-e_i) < N thr^C prod_j (sqrt(2 pi) sigma_j)
        if pm:  # the kernel sums the thresholds' logarithms from these per pixel
            self._first = np.ascontiguousarray(samples[0].T)
            self._klut = (0.5 / (levels * levels)).astype(np.float32)
            self._llut = np.log(_SQRT_2PI * levels.astype(np.float64))
            self._log_t0 = math.log(n) + c * math.log(p.threshold)
        else:
            self._k = (0.5 / (sigma * sigma)).astype(np.float32)
            log_t = (
                math.log(n)
                + c * math.log(p.threshold)
                + np.log(_SQRT_2PI * sigma.astype(np.float64)).sum(0)
            )
            self._target = np.exp(log_t).astype(np.float32)
            self._log_target = (-log_t).astype(np.float32)
        self._log_n = np.float32(math.log(n))
        box = np.stack([samples.min(axis=0), samples.max(axis=0)])  # (2, C, P)
        if self._shadow:
            r, g, bright = chroma(samples)
            cbox = np.stack([r.min(0), r.max(0), g.min(0), g.max(0), bright.min(0), bright.max(0)])
            cd = np.stack([np.abs(np.diff(r, axis=0)), np.abs(np.diff(g, axis=0))], axis=1)
            del r, g, bright
            mc = np.median(cd, axis=0) if cd.shape[0] else np.zeros((2, npx), np.float32)
            sc = np.clip(mc / np.float32(0.68 * math.sqrt(2.0)), p.min_chroma_sigma, None).astype(
                np.float32
            )
            kc = (0.5 / (sc * sc)).astype(np.float32)
            log_ts = (
                math.log(n)
                + 2 * math.log(p.shadow_threshold)
                + np.log(_SQRT_2PI * sc.astype(np.float64)).sum(0)
            )
            self._target_s = np.exp(log_ts).astype(np.float32)
            self._log_target_s = (-log_ts).astype(np.float32)
        else:  # no shadow test reads them (new parameters fit again)
            kc, cbox = np.zeros((2, 0), np.float32), np.zeros((6, 0), np.float32)
            self._target_s = self._log_target_s = np.zeros(0, np.float32)
        self._box = layout(box, (2, 0, 1))
        self._kc = layout(kc, (1, 0))
        self._cbox = layout(cbox.astype(np.float32), (1, 0))
        self._mean = None
        self._shape = stack.shape[1:]
        self._n_frames = n_all
        self._frames_dtype = stack.dtype
        # The frames are kept only when the samples cannot give them back exactly.
        rebuilt = stack.dtype in (np.uint8, np.uint16) and n == n_all
        if rebuilt and stack.dtype == np.uint16:
            rebuilt = np.array_equal(frames_from_units(samples, stack.dtype), stack_cp(stack))
        self._frames = None if rebuilt else stack

    def _sample_mean(self) -> np.ndarray:
        """Return the per-pixel mean of the samples (C, P), float32, kept from the first call."""
        if self._mean is None:
            planes = self._planes()
            mean = np.empty(planes.shape[1:], np.float32)
            # A slice of pixels at a time, as contiguous float32 planes: the sums run in the same
            # order as over the whole, without a float copy of all the samples.
            for a in range(0, mean.shape[1], 1 << 15):
                cut = np.ascontiguousarray(planes[:, :, a:a + (1 << 15)], dtype=np.float32)
                mean[:, a:a + (1 << 15)] = cut.mean(axis=0)
            self._mean = mean
        return self._mean

    def __getstate__(self) -> dict:
        """Leave edge_coverage's mean out of a pickle (--jobs workers): it is made again."""
        state = dict(self.__dict__)
        state['_mean'] = None
        return state

    # ------------------------------------------------------------------ applying
    def _check(self, image: np.ndarray) -> np.ndarray:
        if not self.ready:
            raise BackgroundError(f'{self._where()}no background learnt yet')
        img = np.asarray(image)
        if img.ndim == 3 and img.shape[2] == 4 and len(self._shape) == 3:
            img = img[..., :3]
        if img.ndim == 3 and img.shape[2] == 1:
            img = img[..., 0]
        if img.shape != self._shape:
            raise BackgroundSizeError(
                f'{self._where()}image is {describe_shape(img.shape)}, the background model '
                f'expects {describe_shape(self._shape)}'
            )
        return img

    def foreground(self, image: np.ndarray) -> np.ndarray:
        """Raw per-pixel decision (density below threshold, shadows removed), before clean-up."""
        return self._decide(image).reshape(self._shape[:2])

    def block_coverage(self, image: np.ndarray, ys, xs, by, bx) -> np.ndarray:
        """
        Return the fraction of :meth:`foreground` pixels in each listed block (B,) float32.

        Only those blocks' pixels are decided. The blocks tile the image: ``ys`` (rows + 1) and
        ``xs`` (columns + 1) are the grid's edges in pixels, from 0 to the height and width;
        block b is grid row ``by[b]``, column ``bx[b]``.
        """
        h, w = self._check(image).shape[:2]
        ys, xs = (np.asarray(v, np.int64) for v in (ys, xs))
        by, bx = (np.asarray(v, np.int64).ravel() for v in (by, bx))
        for name, edges, size, pick in (('ys', ys, h, by), ('xs', xs, w, bx)):
            cells = edges.size - 1
            if (edges.ndim != 1 or cells < 1 or edges[0] != 0 or edges[-1] != size
                    or (edges[1:] < edges[:-1]).any()
                    or (pick.size and (pick.min() < 0 or pick.max() >= cells))):
                raise BackgroundError(
                    f'{self._where()}block_coverage: {name} must rise from 0 to {size} and the '
                    f'blocks must lie inside its {max(edges.size - 1, 0)} cells')
        if by.size != bx.size:
            raise BackgroundError(f'{self._where()}block_coverage: {by.size} rows, {bx.size} cols')
        return self._decide(image, (ys, xs, by, bx))

    def _decide(self, image: np.ndarray, blocks=None) -> np.ndarray:
        """Return every pixel's decision (P,) bool, or the ``blocks``' foreground fractions."""
        img = self._check(image)
        p = self.params
        samples = self._samples
        c, shadow = 1 if len(self._shape) == 2 else self._shape[2], self._shadow
        lo, hi = np.float32(p.shadow_min_ratio), np.float32(p.shadow_max_ratio)
        # A float image against byte samples, or the other way round, is fine: the kernels read
        # every value as float32, which holds 8-bit integers exactly.
        units = as_8bit_units(img)
        grid = blocks or (np.array([0, img.shape[0]]), np.array([0, img.shape[1]]), _ZERO, _ZERO)
        if self._pixel_major:  # the whole image is one block
            out, hits = np.empty(img.shape[0] * img.shape[1], bool), np.empty(grid[2].size, int)
            segment_numba(*grid, units.reshape(-1, c), self._first, samples, self._sidx,
                          self._klut, self._llut, self._log_t0, self._box, shadow, self._kc,
                          self._target_s, self._log_target_s, self._cbox, lo, hi, self._log_n,
                          out, hits)
            if blocks is None:
                return out
        else:
            args = (to_cp(units), samples, self._k, self._target, self._log_target, self._box,
                    shadow, self._kc, self._target_s, self._log_target_s, self._cbox, lo, hi,
                    self._log_n)
            if blocks is None:
                return segment_numpy(*args)
            hits = coverage_numpy(*blocks, *args)
        ys, xs, by, bx = blocks
        return (hits / np.maximum((ys[by + 1] - ys[by]) * (xs[bx + 1] - xs[bx]), 1)).astype(
            np.float32)

    def segment(self, image: np.ndarray, with_raw: bool = False):
        """
        Foreground mask (bool, H x W) after shadow suppression, edge coverage and clean-up.

        ``with_raw``: (mask, :meth:`foreground`'s raw decisions).
        """
        raw = self.foreground(image)
        fg = self._covered(self._check(image), raw) if self.params.edge_coverage > 0 else raw
        mask = clean_mask(fg, self.params)
        return (mask, raw) if with_raw else mask

    def _covered(self, img: np.ndarray, fg: np.ndarray) -> np.ndarray:
        """Drop the rim pixels of ``fg`` that are less than edge_coverage covered (module doc)."""
        import cv2

        h, w = self._shape[:2]
        d2 = np.square(to_cp(as_8bit_units(img)).astype(np.float32) - self._sample_mean()).sum(0)
        dist = np.sqrt(d2).reshape(h, w) * fg
        kernel = np.ones((3, 3), np.uint8)
        rim = fg & ~cv2.erode(fg.astype(np.uint8), kernel, borderValue=1).astype(bool)
        thin = rim & (dist < np.float32(self.params.edge_coverage) * cv2.dilate(dist, kernel))
        return fg & ~thin

    def density(self, image: np.ndarray) -> np.ndarray:
        """
        Return the full kernel density estimate Pr(x_t) per pixel (H, W), float64, all samples.

        For inspection.
        """
        img = self._check(image)
        x = to_cp(as_8bit_units(img)).astype(np.float64)
        s = self._planes().astype(np.float64)
        sig = self._levels[self._sidx].T.astype(np.float64)
        z = (x[None] - s) / sig[None]
        kern = np.exp(-0.5 * z * z) / (_SQRT_2PI * sig[None])
        return kern.prod(axis=1).mean(axis=0).reshape(self._shape[:2])

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> None:
        """
        Save the learnt frames (an .npz, or a directory of PNGs).

        :meth:`from_file` learns them again.
        """
        if not self.ready:
            raise BackgroundError(f'{self._where()}nothing to save: no background learnt yet')
        from silpose_ros.core.background_files import (
            save_frames,
        )  # the files' module imports this one

        save_frames(path, self.frames)

    @classmethod
    def from_file(
        cls, path: str | Path, name: str = '', params: BackgroundParams | None = None, **overrides
    ) -> 'BackgroundModel':
        from silpose_ros.core.background_files import load_frames

        return cls(name, params, **overrides).learn(load_frames(path))

    def params_dict(self) -> dict:
        return asdict(self.params)


def warm_up() -> None:
    """
    Compile (or load from numba's cache) the kernel for 8-bit images.

    So the first real image is not late.
    """
    tiny = np.random.default_rng(0).integers(0, 255, (3, 4, 4, 3), dtype=np.uint8)
    BackgroundModel().learn(tiny).segment(tiny[0])
