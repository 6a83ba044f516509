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
The per-set silhouette step that camera_sync and ``silpose process-bag`` share.

The checks on an image's header before it is synchronised, the background (captured from sets,
learnt from frames or loaded from files), and decoded camera images -> working-resolution
silhouettes. ROS-free.

Background states: ``missing`` (no silhouettes yet), ``capturing`` (the next sets are collected; an
older background, if any, stays in use meanwhile) and ``ready``.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
import threading
from typing import Sequence

import numpy as np
from silpose_ros.core import images
from silpose_ros.core.background import BackgroundModel, BackgroundParams
from silpose_ros.core.background_files import load_camera_backgrounds
from silpose_ros.core.empty_scene import not_empty_reason
from silpose_ros.core.extractor import SilhouetteExtractor, silhouettes_from_images


MISSING, CAPTURING, READY = 'missing', 'capturing', 'ready'
# Why an image is refused before synchronisation (the counters' keys).
UNSUPPORTED_ENCODING, WRONG_SIZE = 'unsupported_encoding', 'wrong_size'


@dataclass
class SetOutcome:
    """What became of one set: silhouettes (uint8 0/255 per camera), or None with the reason."""

    silhouettes: list | None
    reason: str = ''  # 'no_background' when there are no silhouettes
    captured: int = 0  # > 0: this set completed a background capture of that many sets
    refused: str = ''  # why the capture this set completed was refused (the scene was not empty)


def header_problem(cam, width: int, height: int, encoding: str) -> tuple[str, str] | None:
    """
    (cause, text) when an image of camera ``cam`` cannot be used, judged from its header alone.

    Else None. The check camera_sync makes before synchronisation, and process-bag on every image
    it reads.
    """
    if not images.is_supported(encoding):
        return UNSUPPORTED_ENCODING, (
            f"unsupported image encoding '{encoding}' (supported: "
            f'{", ".join(images.SUPPORTED_ENCODINGS)}); skipping these images'
        )
    if (width, height) != (cam.width, cam.height):
        return WRONG_SIZE, (
            f'camera {cam.name}: image is {width}x{height}, the calibration expects '
            f'{cam.width}x{cam.height}; skipping these images'
        )
    return None


def decode_message(cam, msg, compressed: bool) -> np.ndarray | None:
    """
    Return the pixels of camera ``cam``'s image message (None: the camera is missing).

    A compressed one (jpeg/png) must decode to the calibrated size, else CorruptImage.
    """
    if msg is None:
        return None
    if not compressed:
        return images.image_msg_to_array(msg)
    img = images.decode_compressed(msg.format, msg.data)
    if img.shape[:2] != (cam.height, cam.width):
        raise images.CorruptImage(
            f'camera {cam.name}: compressed image is {img.shape[1]}x{img.shape[0]}, the '
            f'calibration expects {cam.width}x{cam.height}')
    return img


class SilhouetteStage:
    """
    Extractors for the cameras of one rig, their background, and a small thread pool.

    The pool works on the cameras of a set (numba, numpy and OpenCV release the GIL).
    """

    def __init__(
        self,
        cameras: Sequence,
        resolution: tuple[int, int],
        params: BackgroundParams,
        scale: float = 1.0,
        threads: int = 1,
    ):
        self.cameras = list(cameras)
        self.width, self.height = (int(v) for v in resolution)
        self.params = params
        self.extractors = [
            SilhouetteExtractor(c, self.width, self.height, BackgroundModel(c.name, params), scale)
            for c in self.cameras
        ]
        self._pool = (
            ThreadPoolExecutor(threads, thread_name_prefix='silhouettes') if threads > 1 else None
        )
        self._lock = threading.Lock()
        self.state = MISSING
        self.source = ''
        # Learning a background with a person in it spoils the run: a capture is checked first.
        self.force_background = False
        self.last_refusal = ''
        self._have_background = False
        self._capture: list[list[np.ndarray]] | None = None
        self._capture_target = 0
        self._pending_params: BackgroundParams | None = None

    def set_cameras(self, cameras: Sequence, background_dir: str = '') -> None:
        """
        Use these cameras (the intrinsics from camera_info) from the next set.

        Their extractors start without a background: call it before one is captured, and give
        ``background_dir`` to load one (a failure shows as ``last_refusal``).
        """
        self.cameras = list(cameras)
        self.extractors = [
            SilhouetteExtractor(
                c, self.width, self.height, BackgroundModel(c.name, self.params), e.scale)
            for c, e in zip(self.cameras, self.extractors)
        ]
        if background_dir:
            try:
                self.load(background_dir)
            except ValueError as exc:  # BackgroundError
                self.last_refusal = f'background_dir: {exc}'

    def map(self, fn, items):  # noqa: A003 (a method: the builtin stays usable inside)
        return list(self._pool.map(fn, items) if self._pool else map(fn, items))

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)

    # ------------------------------------------------------------------------------- before
    # synchronisation
    def check_header(
        self, i: int, width: int, height: int, encoding: str
    ) -> tuple[str, str] | None:
        """
        (cause, text) when camera ``i``'s image cannot be used, judged from its header alone.

        Else None.
        """
        return header_problem(self.cameras[i], width, height, encoding)

    # ------------------------------------------------------------------------------- background
    @property
    def has_background(self) -> bool:
        return self._have_background

    def capture_progress(self) -> tuple[int, int] | None:
        """Return (sets collected, sets wanted) while capturing, else None."""
        with self._lock:
            if self._capture is None:
                return None
            return len(self._capture[0]), self._capture_target

    def start_capture(self, n_sets: int) -> bool:
        """
        Collect the next ``n_sets`` sets as the background.

        False if a capture is already running.
        """
        with self._lock:
            if self._capture is not None:
                return False
            self._capture = [[] for _ in self.cameras]
            self._capture_target = int(n_sets)
            self.state = CAPTURING
            return True

    def set_params(self, params: BackgroundParams) -> None:
        """
        Take new clean-up and threshold settings.

        They apply from the next set (a worker may be mid-set now).
        """
        with self._lock:
            self.params = params
            self._pending_params = params

    def learn(
        self, frames_per_camera: Sequence[Sequence[np.ndarray]], source: str
    ) -> list[BackgroundModel]:
        """Learn every camera's background from its frames (checked against its calibration)."""
        params = self.params
        models = self.map(
            lambda a: a[0].learn(a[1], params), list(zip(self.extractors, frames_per_camera))
        )
        with self._lock:
            self._have_background = True
            self.state = READY
            self.source = source
        return models

    def not_empty_reason(self, frames_per_camera) -> str:
        """Say why these frames would not make a background ('' when the scene looks empty)."""
        previous = None
        if self._have_background:
            previous = [lambda img, ex=ex: ex.process(img) > 0 for ex in self.extractors]
        return not_empty_reason(frames_per_camera, [c.name for c in self.cameras], previous)

    def load(self, path: str) -> None:
        """
        Learn from background files under ``path`` (see :func:`load_camera_backgrounds`).

        Raises BackgroundError.
        """
        shapes = {c.name: (c.height, c.width) for c in self.cameras}
        stacks = load_camera_backgrounds(path, [c.name for c in self.cameras], shapes)
        self.learn([stacks[c.name] for c in self.cameras], f'loaded from {path}')

    def use_models(self, models: Sequence[BackgroundModel], source: str) -> None:
        """Take backgrounds learnt elsewhere (another process's, or a resumed run's)."""
        for ex, m in zip(self.extractors, models):
            ex.model = m
        with self._lock:
            self._have_background = True
            self.state = READY
            self.source = source

    # ------------------------------------------------------------------------------- per set
    def silhouettes(self, frames: Sequence[np.ndarray]) -> list[np.ndarray]:
        """
        Turn the decoded images of one set, in camera order, into silhouettes.

        A camera missing from the set (None) stays None. BackgroundSizeError names a wrong size.
        """
        present = [k for k, img in enumerate(frames) if img is not None]
        for k in present:
            self.extractors[k].check_size(frames[k])
        sils = silhouettes_from_images(
            [self.extractors[k] for k in present], [frames[k] for k in present], self.map)
        out: list = [None] * len(frames)
        for k, sil in zip(present, sils):
            out[k] = sil
        return out

    def process(self, frames: Sequence[np.ndarray]) -> SetOutcome:
        """
        One set as camera_sync meets it.

        Collected while capturing, silhouettes once a background exists; a camera missing from
        the set (None) gives None, and a set with a missing camera is not captured.

        The set that completes a first capture is an empty scene like the sets before it, so it
        gives no silhouettes (it would only hand the estimator an empty set); a re-capture keeps
        the old background in use.
        """
        with self._lock:
            pending, self._pending_params = self._pending_params, None
            capture = self._capture
        if pending is not None:
            for ex in self.extractors:
                ex.set_params(pending)
        captured = 0
        if capture is not None and all(f is not None for f in frames):  # full sets only
            for lst, f in zip(capture, frames):
                lst.append(np.array(f, copy=True))  # a decoded array may view the message buffer
            if len(capture[0]) >= self._capture_target:
                first = not self._have_background
                with self._lock:
                    self._capture = None
                reason = '' if self.force_background else self.not_empty_reason(capture)
                if reason:
                    with self._lock:
                        self.state = READY if self._have_background else MISSING
                        self.last_refusal = reason
                    if not self._have_background:
                        return SetOutcome(None, 'no_background', refused=reason)
                    return SetOutcome(self.silhouettes(frames), refused=reason)
                self.learn(capture, f'captured {len(capture[0])} sets')
                self.last_refusal = ''
                captured = len(capture[0])
                if first:
                    return SetOutcome(None, 'no_background', captured)
        if not self._have_background:
            return SetOutcome(None, 'no_background')
        return SetOutcome(self.silhouettes(frames), captured=captured)
