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
Checkerboard images rendered through a pinhole camera (for the calibration tests).

The board is a plane; a homography from its texture to the image renders it exactly.
"""

import cv2
import numpy as np


PX = 20  # texture pixels per square


def board_texture(board):
    """Return a grey texture of the board (one white square of border) and its px -> m scale."""
    n_x, n_y = board.cols + 1, board.rows + 1
    tex = np.full(((n_y + 2) * PX, (n_x + 2) * PX), 255, np.uint8)
    for j in range(n_y):
        for i in range(n_x):
            if (i + j) % 2 == 0:
                tex[(j + 1) * PX:(j + 2) * PX, (i + 1) * PX:(i + 2) * PX] = 0
    # texture pixel centre (u, v) -> board metres; the first inner corner is at (2 PX, 2 PX)
    s = board.square / PX
    S = np.array([[s, 0, -2 * PX * s + 0.5 * s], [0, s, -2 * PX * s + 0.5 * s], [0, 0, 1.0]])
    return tex, S


def render_texture(tex, S, K, R, t, size, background=110):
    """Render a plane's texture (``S``: texture px -> plane metres) seen by x_cam = R X + t."""
    H = K @ np.column_stack([R[:, 0], R[:, 1], t]) @ S
    w, h = size
    img = cv2.warpPerspective(tex, H, (w, h), flags=cv2.INTER_AREA,
                              borderMode=cv2.BORDER_CONSTANT, borderValue=background)
    mask = cv2.warpPerspective(np.ones_like(tex), H, (w, h), flags=cv2.INTER_NEAREST)
    img[mask == 0] = background
    return img


def render_board(board, K, R, t, size, background=110):
    """Render the board (in its frame, z = 0) seen by a camera x_cam = R X + t, grey uint8."""
    tex, S = board_texture(board)
    return render_texture(tex, S, K, R, t, size, background)


def true_corners(board, K, R, t):
    uv = cv2.projectPoints(board.object_points(), cv2.Rodrigues(R)[0], t, K, None)[0]
    return uv.reshape(-1, 2)


def board_views(board, K, size, n=12, seed=0):
    """Poses of a board held in front of a camera, tilted every way (for intrinsics)."""
    rng = np.random.default_rng(seed)
    centre = board.object_points().mean(axis=0)
    poses = []
    for _ in range(n):
        rvec = np.array([np.pi, 0.0, 0.0]) + rng.uniform(-0.5, 0.5, 3)
        R = cv2.Rodrigues(rvec)[0]
        t = np.array([rng.uniform(-0.15, 0.15), rng.uniform(-0.1, 0.1), rng.uniform(0.9, 1.4)])
        poses.append((R, t - R @ centre))
    return poses


CHARUCO_PX = 40  # texture pixels per ChArUco square


def render_charuco(board, K, R, t, size, background=110):
    """Render a ChArUco board (core.board.CharucoBoard, z = 0) seen by x_cam = R X + t, grey."""
    margin = CHARUCO_PX // 2
    w_tex = board.squares_x * CHARUCO_PX + 2 * margin
    h_tex = board.squares_y * CHARUCO_PX + 2 * margin
    tex = board.cv_board().generateImage((w_tex, h_tex), marginSize=margin, borderBits=1)
    # texture pixel centre (u, v) -> board metres: the board's origin is its top-left corner
    s = board.square / CHARUCO_PX
    S = np.array([[s, 0, (0.5 - margin) * s], [0, s, (0.5 - margin) * s], [0, 0, 1.0]])
    return render_texture(tex, S, K, R, t, size, background)


def charuco_views(board, n=12, seed=0):
    """Poses of a ChArUco board held in front of a camera, tilted every way."""
    rng = np.random.default_rng(seed)
    centre = board.object_points().mean(axis=0)
    poses = []
    for _ in range(n):
        rvec = rng.uniform(-0.5, 0.5, 3)
        R = cv2.Rodrigues(rvec)[0]
        t = np.array([rng.uniform(-0.1, 0.1), rng.uniform(-0.08, 0.08), rng.uniform(0.6, 0.9)])
        poses.append((R, t - R @ centre))
    return poses
