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

"""The visual hull's agreement score on exact silhouettes of a ball, with faults put in."""

import numpy as np
import pytest
from silpose_ros.core.background_plate import median_difference
from silpose_ros.core.cameras import default_rig
from silpose_ros.core.raster import render_masks
from silpose_ros.core.visual_hull import auto_voxel, hull_agreement, HullGrid, iou


RIG = default_rig().scaled(160, 120)
LOWER, UPPER = [-1.0, -1.0, 0.3], [1.0, 1.0, 1.7]
CENTRE, RADIUS = np.array([0.1, -0.2, 1.0]), 0.35


def _ball_masks():
    return render_masks(RIG, np.array([[CENTRE, CENTRE]]), np.array([[RADIUS, RADIUS]]))


@pytest.fixture(scope='module')
def grid():
    return HullGrid.build(list(RIG), LOWER, UPPER)


def test_the_voxel_spans_under_a_pixel_where_it_is_nearest(grid):
    assert grid.voxel == pytest.approx(auto_voxel(list(RIG), LOWER, UPPER))
    for cam in RIG:
        near = cam.world_to_camera(np.array(LOWER))[2]
        assert cam.K[0, 0] * grid.voxel / near < 1.0
    # one voxel lands on one pixel, where the camera projects its centre
    one = np.zeros(grid.index[0].size, bool)
    k = np.flatnonzero(grid.index[0] < 160 * 120)[1234]  # a voxel camera 0 sees
    one[k] = True
    hit = grid.project(0, one)
    assert hit.sum() == 1 and np.flatnonzero(hit.ravel())[0] == grid.index[0][k]


def test_exact_silhouettes_agree_and_the_hull_holds_the_ball(grid):
    masks = _ball_masks()
    scores = hull_agreement(grid, masks)
    for s, m in zip(scores, masks):
        assert s.silhouette_px == m.sum() > 100
        assert s.explained > 0.97  # the hull of exact silhouettes covers each of them
        assert 0.75 < s.loo_iou < 1.0  # three views carve a little more than the ball
    inside = np.logical_and.reduce([grid.inside(c, m) for c, m in enumerate(masks)])
    ijk = np.floor((CENTRE - np.array(LOWER)) / grid.voxel).astype(int)
    assert inside[np.ravel_multi_index(tuple(ijk), grid.shape)]


def test_a_false_blob_costs_its_own_camera_only_and_a_hole_costs_everyone(grid):
    masks = _ball_masks()
    clean = hull_agreement(grid, masks)
    blob = [m.copy() for m in masks]
    blob[0][5:35, 5:45] = True  # foreground that no other camera sees
    got = hull_agreement(grid, blob)
    c = clean[0]
    inter = c.loo_iou * (c.loo_px + c.silhouette_px) / (1 + c.loo_iou)  # IoU = i / (a + b - i)
    expected = inter / (c.loo_px + blob[0].sum() - inter)  # the same overlap, a larger union
    assert got[0].loo_iou == pytest.approx(expected, rel=0.02) and got[0].loo_iou < 0.7
    for a, b in zip(got[1:], clean[1:]):
        assert a.loo_iou == pytest.approx(b.loo_iou)  # the blob carves nothing in their hulls
    holed = [m.copy() for m in masks]
    rows = np.flatnonzero(holed[1].any(axis=1))
    holed[1][rows[len(rows) // 2]:] = False  # the lower half of the ball missing in camera 1
    got = hull_agreement(grid, holed)
    assert got[1].loo_iou < 0.6 * clean[1].loo_iou  # its own view of half a ball
    assert all(a.loo_iou < b.loo_iou - 0.01 for a, b in zip(got, clean))  # it carves theirs


def test_iou_and_the_median_difference():
    a = np.zeros((4, 4), bool)
    assert np.isnan(iou(a, a))
    b = a.copy()
    a[0, :2] = b[0, 1:3] = True
    assert iou(a, b) == pytest.approx(1 / 3)
    plate = np.full((2, 2, 3), 100, np.uint8)
    img = plate.copy()
    img[0, 0] = (130, 140, 100)  # distance 50
    img[1, 1] = (120, 100, 100)  # distance 20
    np.testing.assert_array_equal(median_difference(img, plate, 30),
                                  [[True, False], [False, False]])
    assert median_difference(img, plate, 10).sum() == 2
    with pytest.raises(ValueError, match=r'the grid was built for \(120, 160\)'):
        HullGrid.build(list(RIG), LOWER, UPPER, voxel=0.2).inside(0, np.zeros((10, 10), bool))
