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
Background stacks on disk.

An ``.npz`` or a folder of images per camera, in camera_sync's ``background_dir`` layouts. Every
error names the file, the camera and the size expected against the size found.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Sequence
import zipfile
import zlib

import numpy as np
from silpose_ros.core.background import (
    BackgroundError,
    BackgroundSizeError,
    describe_shape,
    IMAGE_SUFFIXES,
)


def save_frames(path: str | Path, frames: np.ndarray) -> None:
    """
    Write a background stack.

    ``*.npz`` (array 'frames', colour RGB) or a directory of ``frame_NNNN.png``.
    """
    import cv2

    path = Path(path)
    frames = np.asarray(frames)
    if path.suffix == '.npz':
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, frames=frames)
        return
    path.mkdir(parents=True, exist_ok=True)
    for i, f in enumerate(frames):
        img = f[..., ::-1] if f.ndim == 3 else f  # RGB -> OpenCV's BGR
        if not cv2.imwrite(str(path / f'frame_{i:04d}.png'), np.ascontiguousarray(img)):
            raise BackgroundError(f'{path / f"frame_{i:04d}.png"}: cannot write image')


# numpy's own test for an .npz: a zip archive, or an empty one
_ZIP_MAGIC = (b'PK\x03\x04', b'PK\x05\x06')


def read_npz(
    path: Path, choose: Callable[[list[str]], list[str]], where: str = ''
) -> dict[str, np.ndarray]:
    """
    Read the arrays that ``choose`` picks from the archive's names; never unpickle.

    A damaged, truncated or foreign file is a BackgroundError naming the file, like one of the
    wrong size, so the tools print one line and camera_sync reports it instead of dying in a
    traceback (or repeating numpy's advice to allow pickles).
    """
    bad = f'{where}{path}: not a background .npz written by silpose or numpy.savez'
    try:
        with open(path, 'rb') as f:
            magic = f.read(4)
    except OSError as exc:
        raise BackgroundError(f'{where}{path}: cannot read ({exc.strerror or exc})') from None
    if not magic.startswith(_ZIP_MAGIC):
        raise BackgroundError(f'{bad} ({"an empty file" if not magic else "not a zip archive"})')
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in choose(list(z.keys()))}
    except BackgroundError:
        raise
    except zipfile.BadZipFile as exc:
        raise BackgroundError(f'{bad} (truncated or damaged zip archive: {exc})') from None
    except ValueError as exc:
        pickled = 'pickle' in str(exc)  # an object array: numpy would advise allow_pickle
        why = 'holds pickled Python objects, which silpose never loads' if pickled else str(exc)
        raise BackgroundError(f'{bad} ({why})') from None
    except (OSError, EOFError, zlib.error) as exc:
        raise BackgroundError(f'{bad} (damaged data: {exc})') from None


def load_frames(
    path: str | Path, expected_shape: tuple[int, ...] | None = None, name: str = ''
) -> np.ndarray:
    """
    Read a background stack.

    An ``.npz`` (array 'frames' or its only array) or a directory of images (sorted by file name;
    colour is returned RGB). All frames must have one size (and ``expected_shape``'s width and
    height when given); errors name the file, the expected and the found size.
    """
    import cv2

    path = Path(path)
    where = f'{name}: ' if name else ''
    if path.is_file() and path.suffix == '.npz':
        def frames_key(keys):
            if 'frames' in keys or len(keys) == 1:
                return ['frames' if 'frames' in keys else keys[0]]
            raise BackgroundError(f"{where}{path}: expected an array 'frames', found {keys}")

        stack = next(iter(read_npz(path, frames_key, where).values()))
        if stack.ndim not in (3, 4):
            raise BackgroundError(
                f'{where}{path}: frames must be (N, H, W) or (N, H, W, C), got {stack.shape}'
            )
        if expected_shape is not None and tuple(stack.shape[1:3]) != tuple(expected_shape[:2]):
            raise BackgroundSizeError(
                f'{where}{path}: frames are {describe_shape(stack.shape[1:])}, expected '
                f'{expected_shape[1]}x{expected_shape[0]}'
            )
        return stack
    if not path.is_dir():
        raise BackgroundError(f'{where}{path}: no such background directory or .npz file')
    files = sorted(f for f in path.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise BackgroundError(f'{where}{path}: no background images ({", ".join(IMAGE_SUFFIXES)})')
    out, first = [], None
    for f in files:
        img = cv2.imread(str(f), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise BackgroundError(f'{where}{f}: cannot read image')
        if img.ndim == 3:
            img = cv2.cvtColor(img, cv2.COLOR_BGRA2RGB if img.shape[2] == 4 else cv2.COLOR_BGR2RGB)
        if first is None:
            first = f
            if expected_shape is not None and img.shape[:2] != tuple(expected_shape[:2]):
                raise BackgroundSizeError(
                    f'{where}{f}: image is {describe_shape(img.shape)}, expected '
                    f'{expected_shape[1]}x{expected_shape[0]}'
                )
        elif img.shape != out[0].shape:
            raise BackgroundSizeError(
                f'{where}{f}: image is {describe_shape(img.shape)}, expected '
                f'{describe_shape(out[0].shape)} like {first.name}'
            )
        out.append(img)
    return np.stack(out)


def find_camera_backgrounds(root: str | Path, names: Sequence[str]) -> dict[str, Path]:
    """
    Where each camera's background stack lives under ``root``.

    ``<root>/<camera>/`` (images), ``<root>/<camera>.npz``, or ``root`` itself an .npz holding one
    array per camera name (then ``root`` for every camera: its arrays are checked when read).
    """
    root = Path(root)
    found, missing = {}, []
    if root.is_file() and root.suffix == '.npz':
        return {n: root for n in names}
    if root.is_file():
        raise BackgroundError(
            f'{root}: a file but not an .npz (expected <dir>/<camera>/*.png, <dir>/<camera>.npz '
            f'or one .npz with an array per camera)'
        )
    for n in names:
        if (root / n).is_dir():
            found[n] = root / n
        elif (root / f'{n}.npz').is_file():
            found[n] = root / f'{n}.npz'
        else:
            missing.append(n)
    if missing:
        raise BackgroundError(
            f'{root}: no background for camera(s) {", ".join(missing)} '
            f'(expected <dir>/<camera>/*.png or <dir>/<camera>.npz)'
        )
    return found


def load_camera_backgrounds(
    root: str | Path, names: Sequence[str], shapes: dict[str, tuple[int, ...]] | None = None
) -> dict[str, np.ndarray]:
    """
    Background stacks for several cameras.

    (see :func:`find_camera_backgrounds` for the layouts).
    """
    root = Path(root)
    shapes = shapes or {}
    if root.is_file() and root.suffix == '.npz':
        def camera_keys(keys):
            missing = [n for n in names if n not in keys]
            if missing:
                raise BackgroundError(
                    f'{root}: no array for camera(s) {", ".join(missing)}; found {keys}'
                )
            return list(names)

        out = read_npz(root, camera_keys)
        for n, stack in out.items():
            exp = shapes.get(n)
            if exp is not None and tuple(stack.shape[1:3]) != tuple(exp[:2]):
                raise BackgroundSizeError(
                    f'{n}: {root}: frames are {describe_shape(stack.shape[1:])}, expected '
                    f'{exp[1]}x{exp[0]}'
                )
        return out
    return {
        n: load_frames(p, shapes.get(n), n)
        for n, p in find_camera_backgrounds(root, names).items()
    }


# ------------------------------------------------------------------------------------------ per
# camera
