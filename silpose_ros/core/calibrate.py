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
Calibrating a rig here: intrinsics from checkerboard views, extrinsics from a board on the floor.

No ROS here.

- :func:`calibrate_intrinsics`: ``cv2.calibrateCamera`` over the frames where the board is found;
  the result is a camera_calibration_parsers mapping, what ``cameracalibrator`` writes.
- :func:`calibrate_extrinsics`: the board lies on the floor and is the world (origin at its first
  corner, x along its ``cols`` corners, z up). Per camera, ``cv2.solvePnP``; then a joint
  refinement of all camera poses together with the board's corners (each free to move, held to the
  printed grid by a prior of ``sigma`` metres), so every camera's view of every corner counts.

A board whose inner-corner counts add up to an even number (8x6 here) looks the same turned by
180 degrees, so one board cannot tell a camera's view of it from the view turned round. Of the two
corner orderings that put the camera above the floor, the one nearest a prior pose is taken (a
previous calibration), else the first; ``flips`` turns named cameras round.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from silpose_ros.core.board import Board, read_frames
from silpose_ros.core.calibration import CalibrationError


@dataclass
class IntrinsicsResult:
    """A camera's intrinsics from checkerboard views."""

    K: np.ndarray
    D: np.ndarray
    width: int
    height: int
    rms: float  # px, cv2.calibrateCamera's reprojection RMS
    views: int  # frames used
    frames: int  # frames looked at


def calibrate_intrinsics(source, board, step: int = 1, max_views: int = 40,
                         max_frames: int | None = None, frames=None) -> IntrinsicsResult:
    """
    Return K and plumb_bob distortion from the frames of ``source`` that show the board.

    ``board`` is a :class:`Board` or a :class:`CharucoBoard`. ``frames`` (an iterable of (index,
    grey image)) replaces reading ``source`` (a video or an image folder), which then only names
    the source in errors: a bag's frames come this way.
    """
    import cv2

    found, looked, size = [], 0, None
    for _, gray in (frames if frames is not None else read_frames(source, step, max_frames)):
        looked += 1
        if size is not None and gray.shape[::-1] != size:
            raise CalibrationError(
                f'{source}: frame {looked - 1} is {gray.shape[1]}x{gray.shape[0]}, the first '
                f'was {size[0]}x{size[1]}; one camera, one size'
            )
        size = gray.shape[::-1]
        view = board.detect(gray)
        if view is not None:
            found.append((view[0].astype(np.float32), view[1].astype(np.float32)))
    if len(found) < 3:
        raise CalibrationError(
            f'{source}: the {board.label} was found in {len(found)} of '
            f'{looked} frames; intrinsics need at least 3 views'
        )
    if len(found) > max_views:
        found = [found[i] for i in np.linspace(0, len(found) - 1, max_views).round().astype(int)]
    obj, img = [f[0] for f in found], [f[1].reshape(-1, 1, 2) for f in found]
    rms, K, D, _, _ = cv2.calibrateCamera(obj, img, size, None, None)
    return IntrinsicsResult(K, D.reshape(-1)[:5], int(size[0]), int(size[1]), float(rms),
                            len(found), looked)


@dataclass
class BoardView:
    """One camera's view of the board on the floor, with its intrinsics."""

    name: str
    corners: np.ndarray  # (rows * cols, 2) px, in detection order
    K: np.ndarray
    D: np.ndarray
    width: int
    height: int
    prior: np.ndarray | None = None  # a previous camera centre (m), to choose the ordering


@dataclass
class CameraPose:
    """A camera's pose in the board's world and how well it fits."""

    name: str
    R: np.ndarray
    t: np.ndarray
    pnp_rms: float  # px, the nominal board after solvePnP
    rms: float = float('nan')  # px, after the joint refinement
    ordering: str = ''

    @property
    def position(self) -> np.ndarray:
        return -self.R.T @ self.t


@dataclass
class ExtrinsicsResult:
    cameras: list[CameraPose]
    board_points: np.ndarray  # refined corners (m)
    board_shift_mm: float  # largest corner move from the printed grid
    notes: list[str] = field(default_factory=list)


ORDERINGS = ('as detected', 'rows reversed', 'columns reversed', 'turned 180 degrees')


def _reorder(corners, board, which):
    grid = corners.reshape(board.rows, board.cols, 2)
    if which in (1, 3):
        grid = grid[::-1]
    if which in (2, 3):
        grid = grid[:, ::-1]
    return grid.reshape(-1, 2)


def _rms(obj, img, R, t, K, D):
    import cv2

    uv = cv2.projectPoints(obj, cv2.Rodrigues(R)[0], t, K, D)[0].reshape(-1, 2)
    return float(np.sqrt(np.mean(np.sum((uv - img) ** 2, axis=1))))


def pose_candidates(view: BoardView, board: Board) -> list[tuple[CameraPose, np.ndarray]]:
    """
    Return solvePnP's poses for the corner orderings that put the camera above the floor.

    Two orderings do (turned 180 degrees from each other); each comes with the corners in board
    order, the first as detected.
    """
    import cv2

    obj = board.object_points()
    cands = []
    for which in range(4):
        img = _reorder(view.corners, board, which).astype(np.float64)
        ok, rvec, tvec = cv2.solvePnP(obj, img, view.K, view.D, flags=cv2.SOLVEPNP_IPPE)
        if not ok:
            continue
        rvec, tvec = cv2.solvePnPRefineLM(obj, img, view.K, view.D, rvec, tvec)
        R = cv2.Rodrigues(rvec)[0]
        t = tvec.reshape(3)
        if (-R.T @ t)[2] <= 0:
            continue
        pose = CameraPose(view.name, R, t, _rms(obj, img, R, t, view.K, view.D),
                          ordering=ORDERINGS[which])
        cands.append((pose, img))
    if not cands:
        raise CalibrationError(f"camera '{view.name}': solvePnP found no pose above the board")
    return cands


def board_frames(board: Board) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """
    Return the 8 right-handed frames another tool may have put on the same board.

    Origin at any corner, x along either edge: (label, A, b) with X_other = A @ X_ours + b.
    """
    lx, ly = (board.cols - 1) * board.square, (board.rows - 1) * board.square
    ex, ey = np.eye(3)[0], np.eye(3)[1]
    frames = []
    for ox, oy in ((0, 0), (lx, 0), (0, ly), (lx, ly)):
        sx = ex if ox == 0 else -ex
        sy = ey if oy == 0 else -ey
        origin = np.array([ox, oy, 0.0])
        for x, y in ((sx, sy), (sy, sx)):
            A = np.stack([x, y, np.cross(x, y)])
            label = (f'origin at corner ({ox:.3f}, {oy:.3f}) m, x along '
                     f"{'+-'[int(x.sum() < 0)]}{'xy'[int(abs(x[1]) > 0.5)]}, z "
                     f"{'up' if A[2, 2] > 0 else 'down'}")
            frames.append((label, A, -A @ origin))
    return frames


def match_board_frame(board: Board, ours, theirs):
    """
    Return the board frame (label, A, b) that maps our camera centres nearest to ``theirs``.

    ``ours`` is a list per camera of candidate centres (or one centre); also returns the index of
    the nearest candidate per camera and each camera's distance after the mapping.
    """
    ours = [np.atleast_2d(o) for o in ours]
    best = None
    for label, A, b in board_frames(board):
        picks, dists = [], []
        for cands, ref in zip(ours, theirs):
            d = np.linalg.norm(cands @ A.T + b - ref, axis=1)
            picks.append(int(np.argmin(d)))
            dists.append(float(d.min()))
        if best is None or sum(dists) < sum(best[3]):
            best = ((label, A, b), picks, None, dists)
    return best[0], best[1], best[3]


def _project(X, rvec, tvec, K, D):
    import cv2

    uv, J = cv2.projectPoints(X, rvec, tvec, K, D)
    return uv.reshape(-1, 2), J[:, :6]


def refine_jointly(views, poses, images, board: Board, sigma: float = 0.002, iterations: int = 30):
    """
    Refine all camera poses and the board's corners together (Levenberg-Marquardt).

    Residuals: every camera's reprojection of every corner (px), and each corner's move from the
    printed grid divided by ``sigma`` (so a move of sigma costs as much as one pixel).
    """
    import cv2

    X0 = board.object_points()
    n, m = len(X0), len(views)
    params = np.concatenate(
        [np.concatenate([cv2.Rodrigues(p.R)[0].reshape(3), p.t]) for p in poses]
        + [np.zeros(3 * n)]
    )

    def evaluate(p, jacobian):
        d = p[6 * m:].reshape(n, 3)
        X = X0 + d
        res = []
        J = np.zeros((2 * n * m + 3 * n, 6 * m + 3 * n)) if jacobian else None
        for c, (v, img) in enumerate(zip(views, images)):
            rvec, tvec = p[6 * c:6 * c + 3], p[6 * c + 3:6 * c + 6]
            uv, Jc = _project(X, rvec, tvec, v.K, v.D)
            res.append((uv - img).reshape(-1))
            if jacobian:
                rows = slice(2 * n * c, 2 * n * (c + 1))
                J[rows, 6 * c:6 * c + 6] = Jc
                eps = 1e-6
                for a in range(3):
                    Xa = X.copy()
                    Xa[:, a] += eps
                    dudx = (_project(Xa, rvec, tvec, v.K, v.D)[0] - uv) / eps  # (n, 2)
                    for k in range(n):
                        J[2 * n * c + 2 * k:2 * n * c + 2 * k + 2, 6 * m + 3 * k + a] = dudx[k]
        res.append(d.reshape(-1) / sigma)
        if jacobian:
            J[2 * n * m:, 6 * m:] = np.eye(3 * n) / sigma
        return np.concatenate(res), J

    lam = 1e-3
    r, J = evaluate(params, True)
    cost = r @ r
    for _ in range(iterations):
        A = J.T @ J
        g = J.T @ r
        step = np.linalg.solve(A + lam * np.diag(np.diag(A) + 1e-9), -g)
        trial = params + step
        r2, _ = evaluate(trial, False)
        if r2 @ r2 < cost:
            params, lam = trial, lam * 0.3
            r, J = evaluate(params, True)
            improvement = cost - r @ r
            cost = r @ r
            if improvement < 1e-10 * max(cost, 1.0):
                break
        else:
            lam *= 10.0
            if lam > 1e8:
                break
    X = X0 + params[6 * m:].reshape(n, 3)
    refined = []
    for c, (v, img, p) in enumerate(zip(views, images, poses)):
        R = cv2.Rodrigues(params[6 * c:6 * c + 3])[0]
        t = params[6 * c + 3:6 * c + 6].copy()
        refined.append(CameraPose(p.name, R, t, p.pnp_rms, _rms(X, img, R, t, v.K, v.D),
                                  p.ordering))
    return refined, X


def calibrate_extrinsics(views: list[BoardView], board: Board, flips=(), sigma: float = 0.002):
    """
    Return every camera's pose in the board's world: solvePnP each, then refine jointly.

    When every view has a prior centre (a previous calibration, in whichever frame it put on
    the board), each camera's ordering is the one that agrees with it, and the poses are given in
    the prior's frame.
    """
    cands = [pose_candidates(v, board) for v in views]
    notes = []
    frame = None
    if all(v.prior is not None for v in views):
        frame, picks, _ = match_board_frame(
            board, [[p.position for p, _ in c] for c in cands], [v.prior for v in views]
        )
        notes.append('world: the frame the prior calibration put on the board; board ordering '
                     'per camera: the one agreeing with the prior poses')
    else:
        picks = [0] * len(views)
        notes.append('world: the board, origin at its first corner, x along its rows, z up')
        notes.append('board ordering per camera: as detected (no prior poses); a camera whose '
                     'view is turned round needs --flip')
    poses, images = [], []
    for v, c, k in zip(views, cands, picks):
        if v.name in flips and len(c) > 1:
            k = 1 - k
        pose, img = c[k]
        poses.append(pose)
        images.append(img)
        flipped = ', flipped' if v.name in flips else ''
        notes.append(f'{v.name}: board corners {pose.ordering}{flipped}')
    refined, X = refine_jointly(views, poses, images, board, sigma)
    shift = float(np.max(np.linalg.norm(X - board.object_points(), axis=1)) * 1000.0)
    if frame is not None:
        # the world of the prior calibration: X_prior = A @ X_board + b
        _, A, b = frame
        for p in refined:
            p.R = p.R @ A.T
            p.t = p.t - p.R @ b
        X = X @ A.T + b
    return ExtrinsicsResult(refined, X, shift, notes)
