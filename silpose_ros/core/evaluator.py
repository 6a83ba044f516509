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
The fast silhouette evaluator: the annealer's hot loop.

numba on the CPU; no masks, no OpenGL.

For a batch of poses it returns the pooled silhouette residual ``|r XOR s| / |r OR s|`` (the
reading of Eq. 1 in :func:`silpose_ros.core.residual.silhouette_residual`) against the observed
silhouettes set with :meth:`SilhouetteEvaluator.set_observation`. Method (DESIGN.md, "What
measurements here showed"):

1. Forward kinematics inside numba from flat arrays taken from the
   :class:`~silpose_ros.core.avatar.AvatarModel` (the same arithmetic as ``AvatarModel.forward``; a
   test holds them equal to 1e-9).
2. Per camera, each tapered capsule's two spheres are projected to discs. **Approximation:** a
   sphere of radius ``r`` at camera-frame depth ``z`` becomes the disc centred at the projection of
   the sphere centre with radius ``f r / z``. The exact outline is an ellipse, stretched away from
   the principal point by about ``1/cos`` of the viewing angle and slightly shifted outwards. The
   disc always lies inside that ellipse, so the evaluator never covers a pixel the exact silhouette
   lacks; against the pixel-exact :mod:`silpose_ros.core.raster`, with plausible poses in the
   default rig, it misses 0.6-1.0 % of the silhouette area on average and at most about 2 %
   (residuals differ by 0.002-0.003 on average, at most 0.02; see test/test_evaluator.py). The
   capsule's outline is then taken as the convex hull of the two discs (exact for the true
   ellipses, since perspective maps the hull of the spheres to the hull of their outlines). A part
   with a sphere closer than ``ZNEAR`` to the camera plane (or behind it) is skipped in that
   camera: its outline is unbounded there, and skipping keeps the residual finite and defined.
3. For every image row the hull covers one interval: the union of the two disc chords and the
   points where the row meets the two outer tangent segments (or just the bigger disc when one disc
   contains the other). A pixel is covered iff its centre is inside: columns
   ``ceil(xl)..floor(xr)`` of rows ``ceil(ymin)..floor(ymax)``, clipped to the image. The intervals
   of all parts in a row are sorted and merged.
4. ``|s|`` is the sum of merged interval lengths, ``|r AND s|`` comes from per-row prefix sums of
   the observed mask, and ``|r|`` is known once per observation; the residual is pooled over all
   cameras.

Cameras with skew or ``fx != fy`` are handled: the hull is computed in isotropic coordinates in
which rows stay rows, then mapped to columns by an affine function per row.

Batches of at least ``PARALLEL_MIN_BATCH`` poses may be split over numba's threads; per range of
batch sizes the evaluator times both ways and keeps the faster (see ``_ThreadChoice``), because on
busy cores a thread team can stall for a scheduler time slice. Results are bit-identical either
way.

Compiled functions are cached on disk (numba ``cache=True``), so only the first import on a machine
pays the compile (a few seconds); :func:`warmup` triggers it up front.
"""

from __future__ import annotations

import threading
import time
from typing import Sequence

import numba
import numpy as np
from silpose_ros.core.avatar import AvatarModel
from silpose_ros.core.cameras import Rig
from silpose_ros.core.evaluator_kernels import (
    _evaluate_parallel,
    _evaluate_serial,
    _paint,
    camera_arrays,
    forward_centers,
    model_arrays,
)

# Below this many poses one thread does the work: starting the thread team costs more than it
# saves.
PARALLEL_MIN_BATCH = 4


# ----------------------------------------------------------------------------------------------
# API
class _ThreadChoice:
    """
    Serial or parallel for one range of batch sizes: whichever was faster per pose lately.

    A thread team only pays off when all its threads get a core at once. On a machine whose cores
    are busy with other processes a worker can wait a whole scheduler time slice (milliseconds)
    while the caller waits for it at the closing barrier, which turns a 100 us batch into 7 ms
    (measured on the shared 2-core development machine). Both ways give identical results, so
    timing them and probing the slower one now and then, with exponential back-off, keeps small
    batches fast on a quiet machine and on a busy one.
    """

    def __init__(self):
        self.cost = [None, None]  # recent seconds per pose: [serial, parallel]
        self.backoff = 8
        self.wait = 8

    def pick(self) -> bool:
        if self.cost[1] is None:
            return True
        if self.cost[0] is None:
            return False
        winner = self.cost[1] < self.cost[0]
        self.wait -= 1
        if self.wait <= 0:
            self.wait = self.backoff
            return not winner
        return winner

    def record(self, parallel: bool, seconds_per_pose: float) -> None:
        c = self.cost[parallel]
        before = None if None in self.cost else self.cost[1] < self.cost[0]
        if c is None or (parallel != before and seconds_per_pose < self.cost[before]):
            # Good news about the slower way (the machine got quiet) is believed at once; if it was
            # luck, the next slow calls of the new winner are large enough to turn the average back
            # within a call or two.
            self.cost[parallel] = seconds_per_pose
        else:
            self.cost[parallel] = 0.75 * c + 0.25 * seconds_per_pose
        if None in self.cost:
            return
        winner = self.cost[1] < self.cost[0]
        if winner != before:
            self.backoff = self.wait = 8
        elif parallel != winner:  # a probe of the slower way that stayed slower
            self.backoff = min(2 * self.backoff, 1024)
            self.wait = self.backoff


class SilhouetteEvaluator:
    """
    Pooled silhouette residuals of many poses against one set of observed silhouettes.

    ``rig`` must already be at the working resolution (any size, any number of cameras). Call
    :meth:`set_observation` once per frame, then :meth:`evaluate` as often as needed. Thread safe
    for concurrent ``evaluate`` calls on one observation (``set_observation`` swaps in new arrays
    atomically).
    """

    def __init__(self, rig: Rig, model: AvatarModel, threads: int | None = None):
        """
        ``threads``: the most threads one evaluate() call uses.

        (None: numba's current setting; 1: always on the caller's thread, e.g. when several
        evaluators run side by side or the cores are busy).
        """
        if threads is not None and int(threads) < 1:
            raise ValueError(f'threads must be None or >= 1, got {threads}')
        self.threads = None if threads is None else int(threads)
        self.rig = rig
        self.model = model
        self.dof = model.dof
        self._m = model_arrays(model)
        self._cams, self._dims = camera_arrays(rig)
        self._hmax = int(self._dims[:, 1].max())
        self._wmax = int(self._dims[:, 0].max())
        # (row prefix sums (C, Hmax, Wmax + 1), |r|), replaced as one object so a concurrent
        # evaluate() never pairs the prefix sums of one frame with the area of another.
        self._obs: tuple[np.ndarray, int] | None = None
        self._parallel_lock = threading.Lock()
        self._choices: dict[int, _ThreadChoice] = {}  # by batch size bit length

    # -------------------------------------------------------------- observation
    def set_observation(self, masks: Sequence[np.ndarray]) -> None:
        """Observed silhouettes: one (H, W) mask per camera (bool or uint8, non-zero = person)."""
        if len(masks) != len(self.rig):
            raise ValueError(
                f'set_observation: expected {len(self.rig)} masks (one per camera), got '
                f'{len(masks)}'
            )
        pref = np.zeros((len(self.rig), self._hmax, self._wmax + 1), dtype=np.int32)
        for i, (m, (w, h)) in enumerate(zip(masks, self._dims)):
            a = np.asarray(m)
            if a.shape != (h, w):
                raise ValueError(
                    f'set_observation: mask {i} ({self.rig[i].name}) must be {h}x{w} (H x W) like '
                    f'its camera, got shape {a.shape}'
                )
            np.cumsum(a != 0, axis=1, dtype=np.int32, out=pref[i, :h, 1:w + 1])
        nr = int(
            sum(int(pref[i, :h, w].sum(dtype=np.int64)) for i, (w, h) in enumerate(self._dims))
        )
        self._obs = (pref, nr)

    @property
    def has_observation(self) -> bool:
        return self._obs is not None

    def kernel_arguments(self) -> tuple:
        """
        (jint, jflt, plink, pflt, rad, cams, dims, pref, nr).

        What :func:`residual_kernel` takes besides the pose and its scratch memory, for compiled
        callers such as the annealing chains.
        """
        if self._obs is None:
            raise RuntimeError('call set_observation(masks) first')
        m = self._m
        return (
            m['jint'],
            m['jflt'],
            m['plink'],
            m['pflt'],
            m['rad'],
            self._cams,
            self._dims,
            *self._obs,
        )

    @property
    def observed_area(self) -> int:
        """|r|: observed silhouette pixels over all cameras."""
        return 0 if self._obs is None else self._obs[1]

    # -------------------------------------------------------------- evaluation
    def _poses(self, poses) -> np.ndarray:
        Q = np.asarray(poses, dtype=np.float64)
        if Q.ndim == 1:
            Q = Q[None]
        if Q.ndim != 2 or Q.shape[1] != self.dof:
            raise ValueError(f'poses must have shape (N, {self.dof}), got {np.shape(poses)}')
        return np.ascontiguousarray(Q)

    def _not_finite(self, Q):
        i, j = np.argwhere(~np.isfinite(Q))[0]
        return ValueError(
            f'poses must be finite; pose {i}, joint {self.model.joint_names[j]!r} is {Q[i, j]}'
        )

    def evaluate(self, poses: np.ndarray) -> np.ndarray:
        """
        Residuals (N,) float64 in [0, 1] of poses (N, D).

        0 where neither observation nor avatar covers a pixel.
        """
        obs = self._obs
        if obs is None:
            raise RuntimeError('evaluate: call set_observation(masks) first')
        Q = self._poses(poses)
        n = Q.shape[0]
        out = np.empty(n)
        m = self._m
        args = (
            Q,
            m['jint'],
            m['jflt'],
            m['plink'],
            m['pflt'],
            m['rad'],
            self._cams,
            self._dims,
            obs[0],
            obs[1],
            out,
        )
        if n < PARALLEL_MIN_BATCH or self.threads == 1:
            bad = _evaluate_serial(*args)
        else:
            bad = self._evaluate_batch(args, n)
        if bad:
            raise self._not_finite(Q)
        return out

    def _evaluate_batch(self, args, n) -> int:
        current = numba.get_num_threads()
        threads = (
            current if self.threads is None else min(self.threads, numba.config.NUMBA_NUM_THREADS)
        )
        if threads <= 1:
            return _evaluate_serial(*args)
        choice = self._choices.get(n.bit_length())
        if choice is None:
            choice = self._choices.setdefault(n.bit_length(), _ThreadChoice())
        # The lock keeps two Python threads from launching thread teams at once (the workqueue
        # layer aborts on that); a caller that finds it taken simply computes on its own thread.
        parallel = choice.pick() and self._parallel_lock.acquire(blocking=False)
        t0 = time.perf_counter()
        if parallel:
            try:
                if threads != current:
                    numba.set_num_threads(threads)  # per calling thread in numba; restored below
                try:
                    bad = _evaluate_parallel(*args, min(threads, n))
                finally:
                    if threads != current:
                        numba.set_num_threads(current)
            finally:
                self._parallel_lock.release()
        else:
            bad = _evaluate_serial(*args)
        choice.record(parallel, (time.perf_counter() - t0) / n)
        return bad

    def evaluate_one(self, pose: np.ndarray) -> float:
        return float(self.evaluate(np.asarray(pose, dtype=np.float64).reshape(1, -1))[0])

    def use_model(self, model: AvatarModel) -> None:
        """
        Evaluate poses of another body from now on (the same joints, another shape).

        Only the model's small arrays are rebuilt; the observation stays.
        """
        if model.dof != self.dof:
            raise ValueError(f'use_model: expected a model of {self.dof} joints, got {model.dof}')
        self._m = model_arrays(model)
        self.model = model

    __call__ = evaluate

    # -------------------------------------------------------------- inspection
    def spans_masks(self, pose: np.ndarray) -> list[np.ndarray]:
        """
        Return the coverage evaluate() counts for one pose, as one (H, W) bool mask per camera.

        (tests, figures).
        """
        q = self._poses(pose)
        if q.shape[0] != 1:
            raise ValueError(
                f'spans_masks takes one pose of shape ({self.dof},), got shape {np.shape(pose)}'
            )
        masks = np.zeros((len(self.rig), self._hmax, self._wmax), dtype=np.uint8)
        m = self._m
        _paint(
            q[0],
            m['jint'],
            m['jflt'],
            m['plink'],
            m['pflt'],
            m['rad'],
            self._cams,
            self._dims,
            masks,
        )
        return [masks[i, :h, :w].astype(bool) for i, (w, h) in enumerate(self._dims)]


def warmup() -> None:
    """
    Compile (or load from the on-disk cache) every kernel now, on a tiny problem.

    Instead of at first use.
    """
    from silpose_ros.core.cameras import default_rig

    model = AvatarModel.load()
    ev = SilhouetteEvaluator(default_rig((80, 60)), model)
    ev.set_observation([np.zeros((60, 80), bool)] * len(ev.rig))
    q = np.repeat(model.default_pose[None], max(PARALLEL_MIN_BATCH, 2), axis=0)
    ev.evaluate(q[:1])
    ev.evaluate(q)
    ev.spans_masks(q[0])
    forward_centers(ev._m, q[:1])
