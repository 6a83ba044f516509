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
Calibration boards: geometry, frames from videos or image folders, corner detection.

No ROS here. A :class:`Board` (checkerboard) is counted in inner corners (``cols`` x ``rows``, as
OpenCV counts them) with its square size in metres; its corners lie at ``(i * square, j * square,
0)``, the board's x along its ``cols`` corners. :func:`detect_corners` finds them in a grey image;
when the board is small and seen at a grazing angle (a board on the floor), it finds the board's
white outline, looks at it face on through a homography and maps the corners back.

A :class:`CharucoBoard` is counted in squares (OpenCV's ``cv2.aruco.CharucoBoard``), with square
and marker sizes in metres and an ArUco dictionary; its markers name each corner, so a view that
shows part of the board counts. Both boards answer :meth:`detect` with the corners found and their
board coordinates, which is all intrinsics calibration needs.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from silpose_ros.core.calibration import CalibrationError


IMAGE_SUFFIXES = ('.png', '.jpg', '.jpeg', '.bmp', '.tif', '.tiff', '.pgm', '.ppm')


@dataclass(frozen=True)
class Board:
    """A checkerboard: inner corners ``cols`` x ``rows``, squares of ``square`` metres."""

    cols: int
    rows: int
    square: float

    @property
    def pattern(self) -> tuple[int, int]:
        return self.cols, self.rows

    @property
    def label(self) -> str:
        return f'{self.cols}x{self.rows} board'

    def detect(self, gray: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Return (board points (N, 3) m, image points (N, 2) px) of a view, or None."""
        corners = detect_corners(gray, self)
        return None if corners is None else (self.object_points(), corners)

    def object_points(self) -> np.ndarray:
        """Return the corners (rows * cols, 3) in the board frame, row by row, metres."""
        j, i = np.mgrid[0:self.rows, 0:self.cols]
        return np.stack([i.ravel(), j.ravel(), np.zeros(i.size)], axis=1) * self.square

    @classmethod
    def parse(cls, text: str, square: float) -> 'Board':
        """'8x6' (inner corners) and the square size in metres."""
        try:
            cols, rows = (int(v) for v in text.lower().split('x'))
        except ValueError:
            raise CalibrationError(
                f"--board must be inner corners like '8x6', got {text!r}"
            ) from None
        if cols < 2 or rows < 2 or not square > 0:
            raise CalibrationError(
                f'board needs at least 2x2 inner corners and a positive square size, got '
                f'{text} and {square} m'
            )
        return cls(cols, rows, float(square))

    @classmethod
    def from_file(cls, path: str | Path) -> 'Board':
        """Read an OpenCV FileStorage board file (CheckerBoardWidth/Height, SquareSize in mm)."""
        import cv2

        path = Path(path)
        if not path.is_file():
            raise CalibrationError(f'{path}: no such board file')
        try:
            fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
        except (cv2.error, SystemError):
            raise CalibrationError(f'{path}: not an OpenCV FileStorage board file') from None
        try:
            values = {}
            for key in ('CheckerBoardWidth', 'CheckerBoardHeight', 'CheckerBoardSquareSize'):
                node = fs.getNode(key)
                if node.empty() or not node.isReal() and not node.isInt():
                    raise CalibrationError(f"{path}: field '{key}' is missing or not a number")
                values[key] = node.real()
        finally:
            fs.release()
        return cls.parse(
            f"{int(values['CheckerBoardWidth'])}x{int(values['CheckerBoardHeight'])}",
            values['CheckerBoardSquareSize'] / 1000.0,
        )


CHARUCO_MIN_CORNERS = 6  # fewer corners in a view say little about the lens


@dataclass(frozen=True)
class CharucoBoard:
    """
    A ChArUco board: ``squares_x`` x ``squares_y`` squares of ``square`` m, ``marker`` m markers.

    ``dictionary`` is an OpenCV ArUco dictionary name (``DICT_5X5_100``, ...; the ``DICT_`` may
    be left out). The board's corners are OpenCV's ``getChessboardCorners()``: the inner corners,
    ``(squares_x - 1) * (squares_y - 1)`` of them.
    """

    squares_x: int
    squares_y: int
    square: float
    marker: float
    dictionary: str = 'DICT_5X5_100'

    @property
    def label(self) -> str:
        return f'{self.squares_x}x{self.squares_y} ChArUco board ({self.dictionary})'

    @classmethod
    def parse(cls, text: str, square: float | None, marker: float | None,
              dictionary: str) -> 'CharucoBoard':
        """'7x5' (squares), square and marker sizes in metres, a dictionary name."""
        import cv2

        if not hasattr(getattr(cv2, 'aruco', None), 'CharucoDetector'):
            raise CalibrationError(
                f'ChArUco boards need OpenCV >= 4.7 (cv2.aruco.CharucoDetector); this is OpenCV '
                f'{cv2.__version__} (pip install opencv-python-headless, as .ci/requirements.txt)'
            )
        try:
            sx, sy = (int(v) for v in text.lower().split('x'))
        except (ValueError, AttributeError):
            raise CalibrationError(
                f"--charuco must be squares like '7x5', got {text!r}"
            ) from None
        if sx < 2 or sy < 2 or sx * sy < 6:
            raise CalibrationError(f'--charuco needs at least 3x2 squares, got {text}')
        if square is None or marker is None or not 0 < marker < square:
            raise CalibrationError(
                '--charuco needs --square M and --marker M with 0 < marker < square, got '
                f'square {square} and marker {marker}'
            )
        name = str(dictionary).upper()
        name = name if name.startswith('DICT_') else 'DICT_' + name
        if not isinstance(getattr(cv2.aruco, name, None), int):
            known = sorted(n for n in dir(cv2.aruco) if n.startswith('DICT_') and n.isupper())
            raise CalibrationError(
                f'--dictionary must be an OpenCV ArUco dictionary ({", ".join(known)}), got '
                f'{dictionary!r}'
            )
        board = cls(sx, sy, float(square), float(marker), name)
        if board.corner_count() > 0 and len(board.cv_board().getIds()) > board.dictionary_size():
            raise CalibrationError(
                f'{name} holds {board.dictionary_size()} markers; a {sx}x{sy} board needs '
                f'{len(board.cv_board().getIds())}'
            )
        return board

    def dictionary_size(self) -> int:
        import cv2

        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return int(d.bytesList.shape[0])

    def corner_count(self) -> int:
        return (self.squares_x - 1) * (self.squares_y - 1)

    def cv_board(self):
        """Return the ``cv2.aruco.CharucoBoard``."""
        import cv2

        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard((self.squares_x, self.squares_y), self.square,
                                      self.marker, d)

    def object_points(self) -> np.ndarray:
        """Return the inner corners (N, 3) in the board frame, metres, in id order."""
        return np.asarray(self.cv_board().getChessboardCorners(), np.float64).reshape(-1, 3)

    def detect(self, gray: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Return (board points (N, 3) m, image points (N, 2) px) of the corners seen, or None."""
        import cv2

        board = self.cv_board()
        corners, ids, _, _ = cv2.aruco.CharucoDetector(board).detectBoard(gray)
        if ids is None or len(ids) < CHARUCO_MIN_CORNERS:
            return None
        obj = self.object_points()[np.asarray(ids).reshape(-1)]
        if len(np.unique(obj[:, 0])) < 2 or len(np.unique(obj[:, 1])) < 2:
            return None  # corners on one line of the board: no view of a plane
        return obj, np.asarray(corners, np.float64).reshape(-1, 2)


def read_frames(source: str | Path, step: int = 1, max_frames: int | None = None):
    """
    Yield (index, grey image) from a video file or a folder of images (sorted by name).

    CalibrationError names the source when it cannot be read or holds no frames.
    """
    import cv2

    source = Path(source)
    count = 0
    if source.is_dir():
        files = sorted(p for p in source.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise CalibrationError(f'{source}: no images ({", ".join(IMAGE_SUFFIXES)})')
        for k, f in enumerate(files[::step]):
            img = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
            if img is None:
                raise CalibrationError(f'{f}: not a readable image')
            yield k * step, img
            count += 1
            if max_frames is not None and count >= max_frames:
                return
        return
    if not source.is_file():
        raise CalibrationError(f'{source}: no such video file or image folder')
    cap = cv2.VideoCapture(str(source))
    try:
        if not cap.isOpened():
            raise CalibrationError(f'{source}: not a video OpenCV can decode')
        k = 0
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            if k % step == 0:
                yield k, (cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY) if frame.ndim == 3 else frame)
                count += 1
                if max_frames is not None and count >= max_frames:
                    break
            k += 1
    finally:
        cap.release()
    if count == 0:
        raise CalibrationError(f'{source}: not a video OpenCV can decode (no frames)')


def median_frame(source, step: int = 4, max_frames: int = 40) -> np.ndarray:
    """Return the per-pixel median of frames of a static view (compression noise averaged out)."""
    frames = [img for _, img in read_frames(source, step, max_frames)]
    return np.median(np.stack(frames), axis=0).astype(np.uint8)


def _refine(gray, corners):
    import cv2

    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 0.01)
    return cv2.cornerSubPix(
        gray, corners.reshape(-1, 1, 2).astype(np.float32), (3, 3), (-1, -1), criteria
    ).reshape(-1, 2)


def _find(gray, pattern):
    import cv2

    ok, corners = cv2.findChessboardCornersSB(gray, pattern, cv2.CALIB_CB_EXHAUSTIVE)
    if ok:
        return corners.reshape(-1, 2)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    ok, corners = cv2.findChessboardCorners(gray, pattern, flags)
    return corners.reshape(-1, 2) if ok else None


def _board_outlines(gray):
    """Quadrilaterals of bright, convex regions with dark holes: candidate board outlines."""
    import cv2

    _, bw = cv2.threshold(gray, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    contours, hierarchy = cv2.findContours(bw, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    found = []
    for k, c in enumerate(contours):
        if hierarchy[0][k][3] != -1 or cv2.contourArea(c) < 200:
            continue
        hull = cv2.convexHull(c)
        if cv2.contourArea(c) < 0.9 * cv2.contourArea(hull):
            continue
        quad = cv2.approxPolyDP(hull, 0.04 * cv2.arcLength(hull, True), True)
        if len(quad) != 4:
            continue
        holes, child = 0, hierarchy[0][k][2]
        while child != -1:
            holes += cv2.contourArea(contours[child]) > 3
            child = hierarchy[0][child][0]
        if holes >= 4:
            found.append((holes, quad.reshape(4, 2).astype(np.float32)))
    return [q for _, q in sorted(found, key=lambda h: -h[0])]


def detect_corners(gray: np.ndarray, board: Board) -> np.ndarray | None:
    """Return the board's inner corners (rows * cols, 2) in pixels, or None when not found."""
    import cv2

    corners = _find(gray, board.pattern)
    if corners is not None:
        return _refine(gray, corners)
    for quad in _board_outlines(gray):
        for w, h in ((540, 420), (420, 540)):
            for margin in (0.1, 0.2):
                mw, mh = margin * w, margin * h
                dst = np.float32([[mw, mh], [w - mw, mh], [w - mw, h - mh], [mw, h - mh]])
                H = cv2.getPerspectiveTransform(quad, dst)
                face_on = cv2.warpPerspective(
                    gray, H, (w, h), flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REPLICATE
                )
                corners = _find(face_on, board.pattern)
                if corners is not None:
                    back = cv2.perspectiveTransform(
                        corners.reshape(-1, 1, 2).astype(np.float64), np.linalg.inv(H)
                    )
                    return _refine(gray, back)
    return None
