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
The per-set work of ``silpose process-bag``.

Decode a synchronised set, cut its silhouettes
(:class:`~silpose_ros.pipeline.silhouettes.SilhouetteStage`) and estimate the pose
(:class:`~silpose_ros.pipeline.estimation.EstimationStage`), the very stages the live nodes run.
One processor per process; ``--jobs`` starts worker processes that build their own from a picklable
:class:`ProcessorSpec`.
"""

from __future__ import annotations

from dataclasses import dataclass
import signal
import sys
import time

import numpy as np
from silpose_ros.offline.settings import load_cameras, PROG
from silpose_ros.pipeline.estimation import (
    EstimationStage,
    FAILED,
    NO_PERSON,
    TOO_FEW_CAMERAS,
)
from silpose_ros.pipeline.silhouettes import SilhouetteStage


SET_SKIP_REASONS = (NO_PERSON, TOO_FEW_CAMERAS, FAILED)
# An item that is already an image array (RGB or mono), as the video reader hands them out.
ARRAY_ITEM = 'silpose/array'
# An image refused on its header before synchronisation: (REFUSED_ITEM, why), the set degraded.
REFUSED_ITEM = 'silpose/refused'
NO_IMAGE = 'no image of this instant in the recording'


# ================================================================================================
# per set
@dataclass
class SetTask:
    index: int
    stamp_ns: int
    # per camera: (msgtype, serialised CDR bytes or an already deserialised message)
    items: tuple


@dataclass
class FrameResult:
    index: int
    stamp_ns: int
    status: str  # 'ok' or one of SET_SKIP_REASONS
    detail: str = ''
    pose: np.ndarray | None = None
    residual: float = float('nan')
    keypoints: np.ndarray | None = None
    evaluations: int = 0
    seconds: float = 0.0  # the estimator's own time
    set_seconds: float = 0.0  # decode + silhouettes + estimate
    silhouettes: list | None = None
    residual_image: np.ndarray | None = None
    missing: dict | None = None  # camera -> why it is not in the set (a degraded set); None: none
    fresh_search: tuple | None = None  # tracking: (trigger, won) of a fresh search on this set


@dataclass
class ProcessorSpec:
    """What a worker process needs to build its own processor (picklable)."""

    rig_file: str | None
    cameras: list[str]
    resolution: tuple[int, int]
    background_scale: float
    avatar_file: str | None
    body_height: float | None
    config: object  # EstimatorConfig
    backgrounds: list  # BackgroundModel per camera, learnt
    store: str  # rosbags typestore name of the input bag
    threads: int | None  # numba threads per process (None: numba's default, for a single process)
    camera_threads: int  # threads for the cameras of one set
    silhouettes: bool
    residual_image: bool
    previous: np.ndarray | None = None  # tracking: the pose to continue from (resume)
    # the rig and avatar, loaded (--cluster: its workers need not have the files); None: the files
    rig: object = None
    model: object = None
    min_cameras: int | None = None  # fewest cameras a degraded set may have (None: every camera)


class SetProcessor:
    """Decode -> silhouettes -> estimate for one synchronised set; one per process."""

    def __init__(self, spec: ProcessorSpec):
        from rosbags.typesys import get_typestore, Stores
        from silpose_ros.core.avatar import AvatarModel
        from silpose_ros.core.estimator import PoseEstimator
        from silpose_ros.core.evaluator import SilhouetteEvaluator

        self.spec = spec
        # the command warned about the rig when it loaded it; each worker would say it again
        rig = spec.rig or load_cameras(spec.rig_file, spec.cameras, prog=None)
        self.model = spec.model or AvatarModel.load(spec.avatar_file, height=spec.body_height)
        self.silhouettes = SilhouetteStage(
            rig,
            spec.resolution,
            spec.backgrounds[0].params if spec.backgrounds else None,
            spec.background_scale,
            threads=spec.camera_threads,
        )
        self.silhouettes.use_models(spec.backgrounds, 'learnt by process-bag')
        evaluator = SilhouetteEvaluator(
            rig.at_resolution(spec.resolution), self.model, threads=spec.threads
        )
        self.estimation = EstimationStage(
            PoseEstimator(rig, self.model, spec.config, evaluator=evaluator),
            len(rig) if spec.min_cameras is None else spec.min_cameras,
        )
        problem = self.estimation.estimator.turned_round_problem
        if problem:
            print(f'{PROG}: warning: {problem}', file=sys.stderr)
        if spec.previous is not None:
            self.estimation.estimator.previous = np.array(spec.previous, dtype=np.float64)
        self.typestore = get_typestore(Stores[spec.store])

    def decode(self, msgtype: str, item) -> np.ndarray:
        return decode_item(self.typestore, msgtype, item)

    def process(self, task: SetTask) -> FrameResult:
        from silpose_ros.bag import ImageDecodeError
        from silpose_ros.core.background import BackgroundSizeError
        from silpose_ros.core.edge_cue import edge_maps

        t0 = time.perf_counter()
        r = FrameResult(task.index, task.stamp_ns, 'ok')
        try:
            # A camera without a usable image is left out of the set, as the live nodes do.
            missing = {}
            frames = []
            for cam, it in zip(self.silhouettes.cameras, task.items):
                frame = None
                if it is None:
                    missing[cam.name] = NO_IMAGE
                elif it[0] == REFUSED_ITEM:
                    missing[cam.name] = it[1]
                else:
                    try:
                        frame = self.decode(*it)
                    except ImageDecodeError as exc:
                        missing[cam.name] = f'undecodable: {exc}'
                frames.append(frame)
            try:
                sils = self.silhouettes.silhouettes(frames)
            except BackgroundSizeError:
                sils = self._silhouettes_one_by_one(frames, missing)
            r.missing = missing or None
            if self.spec.silhouettes:
                r.silhouettes = sils
            edges = (edge_maps(self.silhouettes.cameras, frames, sils)
                     if self.estimation.config.edge_weight > 0 else None)
            e = self.estimation.estimate(sils, residual_image=self.spec.residual_image,
                                         edges=edges)
            if not e.ok:
                # NO_PERSON is 'no_silhouette', FAILED is 'error'
                r.status, r.detail = e.status, e.detail
                if e.cause == TOO_FEW_CAMERAS:
                    r.status = TOO_FEW_CAMERAS
                    r.detail += '; ' + '; '.join(f'{c}: {why}' for c, why in missing.items())
                return r
            r.pose, r.residual, r.keypoints = e.pose, e.residual, e.keypoints
            r.evaluations, r.seconds, r.residual_image = e.evaluations, e.seconds, e.residual_image
            r.fresh_search = e.fresh_search
            return r
        except Exception as exc:  # noqa: BLE001 - one bad set must not end a long batch
            r.status, r.detail = 'error', f'{type(exc).__name__}: {exc}'
            return r
        finally:
            r.set_seconds = time.perf_counter() - t0

    def _silhouettes_one_by_one(self, frames, missing: dict) -> list:
        """Return the set's silhouettes, a camera whose image has the wrong size left out."""
        from silpose_ros.core.background import BackgroundSizeError

        sils = []
        for cam, img in zip(self.silhouettes.cameras, frames):
            one = [None] * len(frames)
            one[len(sils)] = img
            try:
                sils.append(self.silhouettes.silhouettes(one)[len(sils)])
            except BackgroundSizeError as exc:
                sils.append(None)
                missing[cam.name] = f'wrong_size: {exc}'
        return sils


def decode_item(typestore, msgtype: str, item) -> np.ndarray:
    """
    Return an Image / CompressedImage (serialised or deserialised) -> array.

    Raises bag.ImageDecodeError.
    """
    from silpose_ros.bag import (
        compressed_to_array,
        COMPRESSED_TYPE,
        image_to_array,
        ImageDecodeError,
    )

    if msgtype == ARRAY_ITEM:
        return item
    if msgtype == REFUSED_ITEM:
        raise ImageDecodeError(item)
    msg = item
    if isinstance(item, (bytes, bytearray, memoryview)):
        try:
            msg = typestore.deserialize_cdr(item, msgtype)
        except Exception as exc:  # noqa: BLE001 - any malformed CDR
            raise ImageDecodeError(f'cannot deserialise: {exc}') from exc
    if msgtype == COMPRESSED_TYPE:
        return compressed_to_array(msg)
    return image_to_array(msg)


_WORKER: SetProcessor | None = None


def worker_init(spec: ProcessorSpec) -> None:
    global _WORKER
    # Ctrl-C reaches the whole process group; the parent decides what happens, workers just finish
    # their frame.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # The processes share the cores: more threads each (numba's evaluator and chain kernels,
    # OpenCV) would only oversubscribe them.
    try:
        import cv2

        cv2.setNumThreads(1)
    except ImportError:  # pragma: no cover
        pass
    if spec.threads:
        import numba

        numba.set_num_threads(max(1, min(spec.threads, numba.config.NUMBA_NUM_THREADS)))
    _WORKER = SetProcessor(spec)


def worker_run(task: SetTask) -> FrameResult:
    return _WORKER.process(task)
