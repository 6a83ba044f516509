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
The edge cue: distance maps, the edge term against numpy, its refinement, and edge_weight 0.

The scene (three poses at 160x120) and the cheap schedule come from conftest.
"""

from dataclasses import replace
import itertools

import numpy as np
import pytest
from silpose_ros.core import edge_refine
from silpose_ros.core.avatar import AvatarModel
from silpose_ros.core.cameras import load_rig
from silpose_ros.core.edge_cue import edge_distance_map, EdgeTerm, from_mono8, to_mono8
from silpose_ros.core.estimator import PoseEstimator
from silpose_ros.core.evaluator import SilhouetteEvaluator
from silpose_ros.core.evaluator_kernels import _paint, model_arrays


def _part_masks(evaluator, model, pose):
    """(P, C, H, W) bool: each part painted alone by the evaluator's rasterisation."""
    arr = model_arrays(model)
    cams, dims = evaluator._cams, evaluator._dims
    out = []
    for k in range(len(model.parts)):
        m = np.zeros((len(dims), int(dims[:, 1].max()), int(dims[:, 0].max())), np.uint8)
        _paint(pose, arr['jint'], arr['jflt'], arr['plink'][k:k + 1], arr['pflt'][k:k + 1],
               arr['rad'][k:k + 1], cams, dims, m)
        out.append(m > 0)
    return np.array(out)


def _reference_term(evaluator, model, pose, maps):
    """Numpy: the maps at the first and last covered column of every part's every row."""
    total, count = 0.0, 0
    for part in _part_masks(evaluator, model, pose):
        for c, mask in enumerate(part):
            for y in np.flatnonzero(mask.any(axis=1)):
                xs = np.flatnonzero(mask[y])
                total += maps[c][y, xs[0]] + maps[c][y, xs[-1]]
                count += 2
    return total / count


@pytest.mark.parametrize('size', [(160, 120), (320, 240)])
def test_edge_term_matches_numpy_on_a_posed_avatar(scene, size):
    model, rig, truth, sils = scene
    ev = SilhouetteEvaluator(rig.at_resolution(size), model, threads=1)
    ev.set_observation([np.zeros((size[1], size[0]), bool)] * len(rig))
    rng = np.random.default_rng(3)
    maps = [rng.random((size[1], size[0])) for _ in range(len(rig))]
    term = EdgeTerm(ev, maps)
    got = term(truth)
    want = [_reference_term(ev, model, q, maps) for q in truth]
    np.testing.assert_allclose(got, want, rtol=1e-12)
    # maps at twice the evaluator's resolution: the cameras are scaled to the maps
    if size == (160, 120):
        big = [np.kron(m, np.ones((2, 2))) for m in maps]
        ev2 = SilhouetteEvaluator(rig.at_resolution((320, 240)), model, threads=1)
        want2 = [_reference_term(ev2, model, q, big) for q in truth]
        np.testing.assert_allclose(EdgeTerm(ev, big)(truth), want2, rtol=1e-12)
    assert np.isnan(term(np.full((1, model.dof), np.nan)))[0]
    with pytest.raises(ValueError, match='edge maps'):
        EdgeTerm(ev, maps[:1])


def test_edge_distance_map_keeps_edges_inside_the_silhouette():
    img = np.full((60, 80, 3), 40, np.uint8)
    img[:, 40:] = 200  # a vertical edge at column 40, through and beyond the silhouette
    img[:, :8] = 120  # an edge at column 8, far outside it
    sil = np.zeros((60, 80), bool)
    sil[10:50, 30:50] = True
    d = edge_distance_map(img, sil, clip_px=6)
    assert d.dtype == np.float32 and d.shape == (60, 80)
    assert d[30, 39:41].min() == 0.0  # on the edge
    assert abs(d[30, 36] - 3 / 6) < 0.05 or abs(d[30, 37] - 3 / 6) < 0.05
    assert d[30, 8] == 1.0 and d[30, 20] == 1.0  # the outside edge does not count
    d2 = edge_distance_map(img, sil, size=(160, 120), clip_px=6)
    assert d2.shape == (120, 160) and d2[60, 79:81].min() == 0.0
    assert np.all(edge_distance_map(np.full((60, 80), 90, np.uint8), sil) == 1.0)
    np.testing.assert_allclose(from_mono8(to_mono8(d)), d, atol=0.5 / 255 + 1e-7)


def test_edge_weight_zero_is_exactly_eq1(scene, cheap_estimator):
    model, rig, truth, sils = scene
    maps = [np.zeros(s.shape) for s in sils[0]]
    poses = {}
    for name, w, edges in (('plain', 0.0, None), ('zero weight', 0.0, maps),
                           ('no maps', 0.5, None), ('on', 0.5, maps)):
        est = PoseEstimator(rig, model, replace(cheap_estimator, edge_weight=w))
        out = [est.estimate(s, mode='tracking', edges=edges) for s in sils[:2]]
        poses[name] = (np.stack([e.pose for e in out]), [e.evaluations for e in out])
    for name in ('zero weight', 'no maps'):
        assert np.array_equal(poses[name][0], poses['plain'][0])  # bit for bit
        assert poses[name][1] == poses['plain'][1]
    # with a weight and maps the refinement runs (and counts its evaluations)
    assert all(a > b for a, b in zip(poses['on'][1], poses['plain'][1]))


def test_edges_place_an_arm_the_silhouette_cannot():
    """One camera sees the right forearm folded in front of the trunk, inside its silhouette."""
    model = AvatarModel.load(None)
    full = load_rig(None).at_resolution((160, 120))
    cam = full[0]
    centre = -np.asarray(cam.R).T @ np.asarray(cam.t)
    rig = replace(full, cameras=(cam,))
    ev = SilhouetteEvaluator(rig, model, threads=1)
    q = np.asarray(model.default_pose, float).copy()
    q[model.index('root_yaw')] = np.arctan2(centre[1], centre[0])  # facing the camera
    names = ('shoulder_pitch', 'shoulder_roll', 'shoulder_yaw', 'elbow')
    cols = [model.index(f'right_{n}') for n in names]
    truth = q.copy()
    truth[cols] = [0.5, 0.0, -0.87, 2.0]
    sil = ev.spans_masks(truth)[0]
    ev.set_observation([sil])
    # the colour image: background, body (shirt) and the right arm (skin) painted over it
    parts = _part_masks(ev, model, truth)[:, 0]
    arm = np.array([p.name.startswith('right_') and p.name[6:] in ('upper_arm', 'forearm', 'hand')
                    for p in model.parts])
    img = np.full(sil.shape, 30, np.uint8)
    img[parts[~arm].any(axis=0)] = 90
    img[parts[arm].any(axis=0)] = 200
    maps = [edge_distance_map(img, sil)]
    grid = np.array(list(itertools.product(np.linspace(-0.5, 2.0, 11), np.linspace(-0.3, 0.6, 4),
                                           np.linspace(-1.3, 1.3, 7), np.linspace(0, 2.5, 11))))
    Q = np.repeat(q[None], len(grid), axis=0)
    Q[:, cols] = grid
    hand = model.keypoint_names.index('right_hand')
    off = 100 * np.linalg.norm(model.keypoints_of(Q)[:, hand] - model.keypoints_of(truth)[0, hand],
                               axis=1)
    flat = np.flatnonzero(ev.evaluate(Q) == 0.0)
    # the silhouette cannot tell these apart: residual 0, hands up to 30 cm apart
    assert len(flat) >= 10 and off[flat].max() > 25
    edge = EdgeTerm(ev, maps)(Q[flat])
    assert off[flat][np.argmin(edge)] < 10 < np.median(off[flat])
    wrong = Q[flat][np.argmax(off[flat])]
    without, res0, _ = edge_refine.refine(ev, model, wrong, maps, 1e-9)
    with_edges, res1, spent = edge_refine.refine(ev, model, wrong, maps, 2.0)

    def hand_off(p):
        return 100 * np.linalg.norm(model.keypoints_of(p[None])[0, hand]
                                    - model.keypoints_of(truth)[0, hand])

    assert res0 == res1 == 0.0 and spent > 1200
    assert hand_off(without) == pytest.approx(off[flat].max())  # Eq. 1 alone: nothing to gain
    assert hand_off(with_edges) < off[flat].max() - 5


def test_edge_maps_of_a_set_and_the_estimation_stage_passes_them(scene, cheap_estimator):
    from silpose_ros.core.edge_cue import edge_maps
    from silpose_ros.pipeline.estimation import EstimationStage

    model, rig, truth, sils = scene
    cams = list(rig.cameras)
    rng = np.random.default_rng(5)
    frames = [rng.integers(0, 255, (c.height, c.width, 3), dtype=np.uint8) for c in cams]
    frames[1] = None  # a camera missing from the set
    maps = edge_maps(cams, frames, sils[0])
    assert maps[1] is None
    np.testing.assert_array_equal(maps[0], edge_distance_map(frames[0], sils[0][0], cams[0]))
    assert maps[0].shape == sils[0][0].shape
    spent = {}
    for w in (0.0, 0.5):
        config = replace(cheap_estimator, edge_weight=w)
        stage = EstimationStage(PoseEstimator(rig, model, config))
        full = [np.zeros(s.shape, np.float32) for s in sils[0]]
        spent[w] = stage.estimate(sils[0], edges=full).evaluations
    assert spent[0.5] > spent[0.0] + 1000  # the refinement ran, through the stage


def test_a_distorted_camera_is_rectified_at_the_maps_size():
    """Downscale, then rectify at 160x120 (as the silhouettes): the full-size pass, near enough."""
    import cv2
    from silpose_ros.tools.bench_sync import _distorted_default_rig

    cam = _distorted_default_rig().cameras[0]
    rng = np.random.default_rng(2)
    img = cv2.GaussianBlur(rng.integers(0, 255, (cam.height, cam.width, 3), np.uint8), (0, 0), 6)
    img[150:350, 250:400] = (230, 60, 40)
    sil = np.zeros((120, 160), np.uint8)
    sil[20:100, 40:120] = 255
    d = edge_distance_map(img, sil, cam)
    small = cv2.resize(img, (160, 120), interpolation=cv2.INTER_AREA)
    np.testing.assert_array_equal(edge_distance_map(small, sil, cam), d)  # one path either way
    big = cv2.resize(cam.rectify(img, interpolation=cv2.INTER_LINEAR), (160, 120),
                     interpolation=cv2.INTER_AREA)  # the camera-resolution rectification
    assert np.abs(edge_distance_map(big, sil) - d).mean() < 0.02
    assert d.min() == 0.0 and (d < 1).mean() > 0.05
