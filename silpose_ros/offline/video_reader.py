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
Video files, one per camera -> synchronised sets: the input source of ``silpose process-video``.

Beside :class:`~silpose_ros.offline.reader.SetReader` (a bag's topics), with the same interface, so
the one processor and the one run (:mod:`silpose_ros.offline.batch`) serve both. Frames are
decoded by OpenCV's FFmpeg backend (whatever it reads: mp4, avi, mkv, mov, ...), turned RGB and
paired by index: set ``k`` takes frame ``k + offset`` of every camera and is stamped
``start + k / fps``. A video whose size is not its camera's calibration size is refused, or
padded / cropped or scaled to it on request (:func:`fit_frame`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from silpose_ros.core.cameras import DEFAULT_RIG_SOURCE
from silpose_ros.offline.processor import ARRAY_ITEM
from silpose_ros.offline.settings import ProcessBagError


VIDEO_EXTENSIONS = (
    '.avi', '.mp4', '.mov', '.mkv', '.m4v', '.webm', '.mpg', '.mpeg', '.wmv', '.flv', '.ts',
    '.mts', '.ogv', '.mjpeg', '.mjpg', '.h264', '.hevc', '.y4m', '.3gp',
)
FIT_SIZES = ('pad', 'scale')


@dataclass
class CameraVideo:
    """One camera's video: what :func:`open_video` found in it."""

    camera: str
    path: Path
    width: int  # of the decoded frames (after the file's rotation metadata)
    height: int
    fps: float  # the container's rate (0: unknown)
    frames: int  # the container's frame count (may be off by a few, or 0)
    offset: int = 0  # set k takes frame k + offset
    fit: str | None = None  # None (sizes agree), 'pad' or 'scale'
    target: tuple[int, int] = (0, 0)  # calibration width, height


@dataclass
class VideoSet:
    index: int
    stamp: int
    items: tuple | None  # per camera (ARRAY_ITEM, RGB array); None when not decoded (skipped)


def parse_pairs(values, option: str) -> dict[str, str]:
    """``['cam=FILE', ...]`` -> {cam: FILE}; a malformed or repeated pair is refused."""
    out: dict[str, str] = {}
    for v in values or ():
        cam, sep, rest = v.partition('=')
        if not sep or not cam or not rest:
            raise ProcessBagError(f'{option} wants CAMERA=VALUE, got {v!r}')
        if cam in out:
            raise ProcessBagError(f'{option}: camera {cam} given twice')
        out[cam] = rest
    return out


def _videos_in(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir()
                  if p.is_file() and p.suffix.lower() in VIDEO_EXTENSIONS)


def _renamed_hint(folder: Path | None, cameras, missing, rig_source: str) -> str:
    """
    Say where the rig's camera names come from when none of them has a video.

    The usual causes: no rig_file (the built-in rig's names), or a calibration tool that named
    the cameras otherwise (Pose2Sim's cam_01 for cam01.mp4).
    """
    if folder is None or not folder.is_dir() or len(missing) != len(cameras):
        return ''
    if rig_source == DEFAULT_RIG_SOURCE:
        return ("; these are the built-in rig's cameras: set rig_file (in a --params file) to "
                'your rig file')
    stems = [p.stem for p in _videos_in(folder)] or sorted(
        p.name for p in folder.iterdir() if p.is_dir() and _videos_in(p))
    if len(stems) != len(cameras):
        return ''
    of = f'{rig_source} names them otherwise' if rig_source else 'the rig names them otherwise'
    return (f'; {of}: name them after the files with `silpose rig import ... --names '
            f'{" ".join(stems)}` (in the calibration\'s camera order)')


def find_videos(
    folder: Path | None, cameras, pairs: dict[str, str], role: str, rig_source: str = '',
    option: str | None = None,
) -> dict:
    """
    Return {camera: video file} for every camera, or raise naming what is missing.

    ``pairs`` (``option`` cam=FILE, e.g. ``--video``) win; else in ``folder``: ``<cam>.<ext>``, or
    ``<cam>/<role>.<ext>``, or (for the recording) the one video of ``<cam>/`` that is not a
    background. ``role`` is 'video' or 'background'. ``option`` is the caller's option that
    names a camera's file, None when it reads the folder only: the errors suggest what the
    command accepts.
    """
    unknown = sorted(set(pairs) - set(cameras))
    if unknown:
        raise ProcessBagError(
            f'{option} names camera(s) {", ".join(unknown)}, which the rig does not have (its '
            f'cameras: {", ".join(cameras)})'
        )
    out, missing = {}, []
    for cam in cameras:
        if cam in pairs:
            out[cam] = Path(pairs[cam])
            continue
        hit = None
        if folder is not None and folder.is_dir():
            flat = [p for p in _videos_in(folder) if p.stem == cam]
            sub = folder / cam
            inner = _videos_in(sub) if sub.is_dir() else []
            named = [p for p in inner if p.stem == role]
            others = [p for p in inner if p.stem != 'background']
            if len(flat) == 1:
                hit = flat[0]
            elif named:
                hit = named[0]
            elif role == 'video' and len(others) == 1:
                hit = others[0]
            elif role == 'video' and len(others) > 1:
                raise ProcessBagError(
                    f'camera {cam}: {sub} holds several videos '
                    f'({", ".join(p.name for p in others)}); name one video.<ext>'
                    + (f' or pass {option} {cam}=FILE' if option else '')
                )
        if hit is None:
            missing.append(cam)
        else:
            out[cam] = hit
    if missing:
        where = f'in {folder}' if folder is not None else 'anywhere (no folder given)'
        have = (', '.join(p.name for p in sorted(folder.iterdir())) or 'nothing'
                if folder is not None and folder.is_dir() else 'no such folder')
        label = 'video file' if role == 'video' else 'background video'
        raise ProcessBagError(
            f'no {label} for camera(s) {", ".join(missing)} {where}: looked for '
            f'<camera>.<ext> and <camera>/{role}.<ext> (ext one of '
            f'{" ".join(VIDEO_EXTENSIONS[:4])} ...); there: {have}. '
            + (f'Pass {option} CAMERA=FILE' if option else
               'Put them there so named (this command reads only the folder)')
            + _renamed_hint(folder, cameras, missing, rig_source)
        )
    return out


def open_video(camera: str, path: Path):
    """Open a video and decode its first frame; raise naming camera and file when it cannot."""
    import cv2

    if not path.exists():
        raise ProcessBagError(f'camera {camera}: {path} does not exist')
    if path.is_dir():
        raise ProcessBagError(f'camera {camera}: {path} is a folder, not a video file')
    cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    ok, frame = (cap.read() if cap.isOpened() else (False, None))
    if not ok or frame is None:
        cap.release()
        raise ProcessBagError(
            f'camera {camera}: {path} cannot be read as a video (OpenCV/FFmpeg decodes no frame '
            'from it)'
        )
    return cap, frame


def probe(camera: str, path: Path) -> CameraVideo:
    import cv2

    cap, frame = open_video(camera, path)
    try:
        fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
    finally:
        cap.release()
    h, w = frame.shape[:2]
    return CameraVideo(camera, path, w, h, fps if np.isfinite(fps) else 0.0, max(0, count))


def check_size(v: CameraVideo, cam, fit: str | None) -> str | None:
    """
    Compare a video's size with its camera's calibration; return a note, or raise.

    Without ``fit`` a difference is refused naming camera, file and both sizes. 'pad' pads
    (or crops) at the right and bottom, keeping every pixel where the calibration has it: right
    when an encoder cut the sensor's image to a multiple of 8 or 16 (1088 -> 1080). 'scale'
    resizes to the calibration size: right for a recording at another resolution of the same
    camera; refused when the aspect ratios differ by more than 1 %.
    """
    v.target = (cam.width, cam.height)
    if (v.width, v.height) == v.target:
        return None
    sizes = (f'camera {v.camera}: {v.path} is {v.width}x{v.height}, its calibration '
             f'{cam.width}x{cam.height}')
    if fit is None:
        raise ProcessBagError(
            f'{sizes}. Pass --fit-size pad (pad or crop at the right and bottom: the pixels '
            'stay where the calibration has them, e.g. an encoder that cut 1088 to 1080) or '
            '--fit-size scale (resize: the same camera recorded at another resolution), or '
            'give a calibration of this size'
        )
    if fit == 'scale':
        ra, rb = v.width / v.height, cam.width / cam.height
        if abs(ra / rb - 1) > 0.01:
            raise ProcessBagError(
                f'{sizes}: --fit-size scale would stretch it (aspect {ra:.4f} vs {rb:.4f}); '
                'use --fit-size pad or a calibration of this size'
            )
        v.fit = 'scale'
        return f'{sizes}: scaled to the calibration size'
    v.fit = 'pad'
    dw, dh = cam.width - v.width, cam.height - v.height
    what = ', '.join(
        f'{"padded" if d > 0 else "cropped"} {abs(d)} px at the {side}'
        for d, side in ((dw, 'right'), (dh, 'bottom')) if d
    )
    return f'{sizes}: {what} (pixel coordinates kept)'


def fit_frame(img: np.ndarray, v: CameraVideo) -> np.ndarray:
    """Return a decoded frame at its camera's calibration size (see :func:`check_size`)."""
    import cv2

    w, h = v.target
    if v.fit is None or img.shape[:2] == (h, w):
        return img
    if v.fit == 'scale':
        return cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
    img = img[:h, :w]
    ph, pw = h - img.shape[0], w - img.shape[1]
    if ph or pw:
        img = cv2.copyMakeBorder(img, 0, ph, 0, pw, cv2.BORDER_CONSTANT, value=0)
    return img


def frame_rate(videos, fps: float | None) -> tuple[float, str]:
    """Return the one frame rate of the run (``--fps``, else the files', which must agree)."""
    if fps is not None:
        if not (np.isfinite(fps) and fps > 0):
            raise ProcessBagError(f'--fps must be > 0, got {fps}')
        return fps, f'{fps:g} fps (--fps)'
    rates = {v.camera: v.fps for v in videos}
    if any(r <= 0 for r in rates.values()):
        bad = ', '.join(f'{c} ({v.path})' for c, v in zip(rates, videos) if v.fps <= 0)
        raise ProcessBagError(f'no frame rate in the video of {bad}; pass --fps')
    lo, hi = min(rates.values()), max(rates.values())
    if hi - lo > 1e-3 * hi:
        raise ProcessBagError(
            'the videos have different frame rates ('
            + ', '.join(f'{c} {r:g}' for c, r in rates.items())
            + ' fps); pairing by index needs one rate: pass --fps'
        )
    return lo, f'{lo:g} fps (from the files)'


class VideoSetReader:
    """
    Video files -> sets paired by index; the interface of ``reader.SetReader``.

    ``skip``: stamps whose sets are passed over without decoding (``cv2.grab``): a resumed run's
    frames, the background sets. ``limit``: at most that many sets. ``min_cameras`` None: the sets
    end where the first video ends. Else a camera whose video ends (or stops decoding) is left out
    of the later sets (its item None: degraded sets) while ``min_cameras`` videos go on.
    """

    def __init__(self, videos: list[CameraVideo], fps: float, start_ns: int = 0,
                 skip=frozenset(), limit: int | None = None, min_cameras: int | None = None):
        self.videos, self.fps, self.start_ns = videos, fps, start_ns
        self.skip, self.limit = skip, limit
        n = len(videos)
        self.need = n if min_cameras is None else max(1, min(int(min_cameras), n))
        self.received = [0] * n
        self.undecodable = [0] * n
        self.wrong_size = [0] * n
        self.left_over = 0
        self.examples: dict[str, str] = {}
        self.read_error: str | None = None
        self.path = videos[0].path.parent if videos else Path('.')

    @property
    def first(self) -> int:
        """Return the index of the first set: every camera has a frame k + offset >= 0."""
        return max([0] + [-v.offset for v in self.videos])

    def stamp(self, k: int) -> int:
        return self.start_ns + int(round(k * 1e9 / self.fps))

    def count(self) -> int:
        """Return how many sets the containers' frame counts promise (0 when unknown)."""
        if any(v.frames <= 0 for v in self.videos):
            return 0
        # the sets go on while ``need`` videos have frames
        n = sorted((v.frames - v.offset for v in self.videos), reverse=True)[self.need - 1]
        n -= self.first
        return max(0, n if self.limit is None else min(n, self.limit))

    def sets(self):
        import cv2

        caps = []
        try:
            for v in self.videos:
                caps.append(cv2.VideoCapture(str(v.path), cv2.CAP_FFMPEG))
                if not caps[-1].isOpened():
                    self.read_error = f'{v.camera}: {v.path} cannot be opened any more'
                    return
            for i, (v, cap) in enumerate(zip(self.videos, caps)):
                for _ in range(self.first + v.offset):
                    if not cap.grab():
                        self.read_error = (
                            f'{v.camera}: {v.path} ends before its offset ({v.offset} frames)'
                        )
                        return
            k = self.first
            ended: set[int] = set()
            while self.limit is None or k - self.first < self.limit:
                stamp = self.stamp(k)
                decode = stamp not in self.skip
                frames = []
                for i, (v, cap) in enumerate(zip(self.videos, caps)):
                    if i in ended:
                        frames.append(None)
                        continue
                    ok = cap.grab()
                    img = None
                    if ok and decode:
                        ok, img = cap.retrieve()
                    if not ok:
                        ended.add(i)
                        if len(self.videos) - len(ended) < self.need:
                            self._note_end(i, k)
                            # the cameras after this one may have ended here too (the
                            # studio's four videos all stop 2 frames short of their headers):
                            # one grab tells, so that neither their frames are counted as
                            # left over nor their ends go unnamed
                            for j in range(i + 1, len(caps)):
                                if j not in ended and not caps[j].grab():
                                    ended.add(j)
                                    self._note_end(j, k)
                            self._ended(k, ended)
                            return
                        self._note_end(i, k)
                        frames.append(None)
                        continue
                    self.received[i] += 1
                    frames.append(None if img is None
                                  else fit_frame(cv2.cvtColor(img, cv2.COLOR_BGR2RGB), v))
                items = tuple(None if f is None else (ARRAY_ITEM, f) for f in frames) if decode \
                    else None
                yield VideoSet(k, stamp, items)
                k += 1
        finally:
            for cap in caps:
                cap.release()

    def _ended(self, k: int, ended) -> None:
        """Too few cameras have a frame for set k: the run ends there; count what is left."""
        # the frames the other cameras still have from frame k on (by their headers' count, read
        # or not): never paired into a set
        for j, w in enumerate(self.videos):
            if j not in ended and w.frames:
                self.left_over += max(0, w.frames - (k + w.offset))

    def _note_end(self, i: int, k: int) -> None:
        """Say when camera i's video gave fewer frames than its header promised (every one)."""
        v = self.videos[i]
        got = k + v.offset
        if v.frames and got < v.frames - 1:
            text = f'{v.camera}: {v.path} gave {got} frames, its header says {v.frames}'
            old = self.examples.get('video_ended')
            self.examples['video_ended'] = f'{old}; {text}' if old else text

    def counters(self) -> dict:
        names = [v.camera for v in self.videos]
        return {
            'images_read': dict(zip(names, self.received)),
            'images_undecodable': dict(zip(names, self.undecodable)),
            'images_wrong_size': dict(zip(names, self.wrong_size)),
            'images_unsynchronised': {'left_over': self.left_over} if self.left_over else {},
        }
