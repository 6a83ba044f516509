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
The fast evaluator against the numpy reference: FK, coverage, counting, residuals, edge cases.

Accuracy of the disc approximation (measured with seeded plausible poses against the pixel-exact
raster, 4 cameras of the default rig at f = 560 px for 640x480, 16-40 poses per resolution and
seed): the evaluator's coverage is always inside the exact silhouette (a disc of radius f r / z
about the projected centre lies inside the sphere's true elliptical outline, which is stretched by
about 1/cos of the viewing angle), and it misses on average 0.6-1.0 % of the silhouette area, at
most 2.0 % for one pose. Residual differences against the exact reference were 0.002-0.003 on
average and at most 0.020 (the worst pose: with the exact masks as observation, the residual at the
true pose equals the missed fraction). With the earlier f = 400 px rig (wider views, larger viewing
angles) the worst case was 2.7 %. The tolerances below leave head-room over those numbers.
"""

from dataclasses import replace
import threading

import numpy as np
import pytest
from silpose_ros.core import evaluator, evaluator_kernels, raster, residual
from silpose_ros.core.avatar import AvatarModel
from silpose_ros.core.cameras import default_rig, look_at_rotation, Rig
from silpose_ros.core.evaluator import SilhouetteEvaluator
from silpose_ros.core.poses import sample_poses


TOL_RESIDUAL_MAX = 0.04  # |evaluator - exact reference| for any one pose
TOL_RESIDUAL_MEAN = 0.006
TOL_MISSED_MAX = 0.04  # exact-only pixels / exact silhouette area, any one pose
TOL_MISSED_MEAN = 0.015
TOL_EXTRA = 0.001  # evaluator-only pixels / exact area: boundary ties only

RESOLUTIONS = {(80, 60): 16, (160, 120): 12, (640, 480): 6}


@pytest.fixture(scope='module', autouse=True)
def compiled():
    evaluator.warmup()


def _coverage_errors(ev, rig, model, q):
    """
    Return (missed, extra) pixel fractions of the evaluator's coverage vs the exact raster.

    Pooled over cameras.
    """
    exact = raster.render_pose(rig, model, q)
    spans = ev.spans_masks(q)
    area = sum(int(e.sum()) for e in exact)
    missed = sum(int((e & ~s).sum()) for e, s in zip(exact, spans))
    extra = sum(int((s & ~e).sum()) for e, s in zip(exact, spans))
    return missed / max(area, 1), extra / max(area, 1)


def _check_against_raster(rig, model, poses, seed=0):
    """
    Residual and coverage agreement with the exact reference.

    Observation = exact masks of each pose, candidates = that pose, two perturbations of it and
    another pose (what the annealer compares).
    """
    ev = SilhouetteEvaluator(rig, model)
    rng = np.random.default_rng(seed)
    dres, missed, extra = [], [], []
    for j, q in enumerate(poses):
        obs = raster.render_pose(rig, model, q)
        ev.set_observation(obs)
        cands = np.vstack(
            [
                q,
                model.clip(q + rng.normal(0.0, 1.0, (2, model.dof)) * model.steps),
                poses[(j + 1) % len(poses)],
            ]
        )
        got = ev.evaluate(cands)
        want = np.array(
            [residual.silhouette_residual(obs, raster.render_pose(rig, model, c)) for c in cands]
        )
        dres.extend(np.abs(got - want))
        m, e = _coverage_errors(ev, rig, model, q)
        missed.append(m)
        extra.append(e)
    dres, missed, extra = map(np.asarray, (dres, missed, extra))
    assert dres.max() < TOL_RESIDUAL_MAX, (
        f'max |delta residual| {dres.max():.4f}, expected < {TOL_RESIDUAL_MAX}'
    )
    assert dres.mean() < TOL_RESIDUAL_MEAN, f'mean |delta residual| {dres.mean():.4f}'
    assert missed.max() < TOL_MISSED_MAX, (
        f'missed area fraction {missed.max():.4f}, expected < {TOL_MISSED_MAX}'
    )
    assert missed.mean() < TOL_MISSED_MEAN, f'mean missed area fraction {missed.mean():.4f}'
    assert extra.max() <= TOL_EXTRA, (
        f'evaluator covers pixels outside the exact silhouette: {extra.max():.4f}'
    )
    return dres, missed


# ----------------------------------------------------------------------------------------------
# kinematics
def test_fk_matches_avatar_forward(model):
    rng = np.random.default_rng(1)
    Q = rng.uniform(model.lower, model.upper, (200, model.dof))
    Q[0] = model.default_pose
    got = evaluator_kernels.forward_centers(model, Q)
    want = model.forward(Q).centers
    assert got.shape == want.shape
    assert np.abs(got - want).max() < 1e-9


def test_fk_matches_for_another_body_height():
    tall = AvatarModel.load(height=2.0)
    Q = np.random.default_rng(2).uniform(tall.lower, tall.upper, (20, tall.dof))
    got = evaluator_kernels.forward_centers(tall, Q)
    assert np.abs(got - tall.forward(Q).centers).max() < 1e-9


# ----------------------------------------------------------------------------------------------
# accuracy
@pytest.mark.parametrize('resolution', list(RESOLUTIONS))
def test_agrees_with_exact_raster(model, resolution):
    rig = default_rig(resolution)
    poses = sample_poses(model, rig, RESOLUTIONS[resolution], seed=11)
    _check_against_raster(rig, model, poses)


@pytest.mark.parametrize('resolution', [(80, 60), (160, 120), (640, 480)])
def test_counting_is_exact_given_the_coverage(model, resolution):
    """
    evaluate() counts exactly the pixels spans_masks() paints.

    Merging and prefix sums lose nothing.
    """
    rig = default_rig(resolution)
    poses = sample_poses(model, rig, 8, seed=5)
    ev = SilhouetteEvaluator(rig, model)
    rng = np.random.default_rng(0)
    obs = raster.render_pose(rig, model, poses[0])
    obs[1] = obs[1] | (rng.random(obs[1].shape) < 0.05)  # noise, also outside the person
    ev.set_observation([o.astype(np.uint8) * 255 for o in obs])
    assert ev.observed_area == sum(int(o.sum()) for o in obs)
    got = ev.evaluate(poses)
    want = [residual.silhouette_residual(obs, ev.spans_masks(q)) for q in poses]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_own_coverage_gives_zero(model):
    rig = default_rig((160, 120))
    ev = SilhouetteEvaluator(rig, model)
    for q in sample_poses(model, rig, 6, seed=3):
        ev.set_observation(ev.spans_masks(q))
        assert ev.evaluate_one(q) == 0.0


def test_residual_in_unit_interval_for_wild_poses(model):
    rig = default_rig((80, 60))
    ev = SilhouetteEvaluator(rig, model)
    ev.set_observation(raster.render_pose(rig, model, model.default_pose))
    Q = np.random.default_rng(4).uniform(model.lower, model.upper, (500, model.dof))
    r = ev.evaluate(Q)
    assert np.all(np.isfinite(r)) and r.min() >= 0.0 and r.max() <= 1.0
    assert r.max() == 1.0  # some are out of every view, or away from the observed person


def test_empty_observation(model):
    rig = default_rig((80, 60))
    ev = SilhouetteEvaluator(rig, model)
    ev.set_observation([np.zeros((60, 80), bool)] * 4)
    assert ev.observed_area == 0
    assert np.all(ev.evaluate(sample_poses(model, rig, 4, seed=0)) == 1.0)
    # Nothing observed and nothing rendered: the union is empty, the residual is 0.
    cam = rig[0]
    R = look_at_rotation(cam.position, 2 * cam.position, up=(0, 0, 1)).T  # looking out of the room
    away = Rig((replace(cam, R=R, t=-R @ cam.position),))
    ev_away = SilhouetteEvaluator(away, model)
    ev_away.set_observation([np.zeros((60, 80), np.uint8)])
    assert ev_away.evaluate_one(model.default_pose) == 0.0
    assert not ev_away.spans_masks(model.default_pose)[0].any()


def test_batch_equals_one_by_one(model):
    rig = default_rig((160, 120))
    ev = SilhouetteEvaluator(rig, model)
    poses = sample_poses(model, rig, 40, seed=8)
    ev.set_observation(raster.render_pose(rig, model, poses[0]))
    rng = np.random.default_rng(1)
    Q = model.clip(
        poses[rng.integers(0, 40, 301)] + rng.normal(0, 1, (301, model.dof)) * model.steps
    )
    one = np.array([ev.evaluate_one(q) for q in Q])
    for n in (1, evaluator.PARALLEL_MIN_BATCH - 1, evaluator.PARALLEL_MIN_BATCH, 37, 301):
        assert np.array_equal(ev.evaluate(Q[:n]), one[:n]), f'batch of {n} differs from one-by-one'
    assert ev(Q[:3]).shape == (3,)


def test_concurrent_callers_get_the_same_answers(model):
    rig = default_rig((80, 60))
    ev = SilhouetteEvaluator(rig, model)
    poses = sample_poses(model, rig, 8, seed=2)
    ev.set_observation(raster.render_pose(rig, model, poses[0]))
    Q = np.repeat(poses, 32, axis=0)
    want = ev.evaluate(Q)
    results = [None] * 4

    def work(i):
        results[i] = [ev.evaluate(Q) for _ in range(5)]

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for res in results:
        for r in res:
            assert np.array_equal(r, want)


# ----------------------------------------------------------------------------------------------
# geometry cases
def _zoomed(rig, factor):
    cams = []
    for c in rig:
        K = c.K.copy()
        K[0, 0] *= factor
        K[1, 1] *= factor
        cams.append(replace(c, K=K))
    return Rig(tuple(cams), rig.volume, rig.source)


def test_partly_out_of_view(model):
    base = default_rig((160, 120))
    poses = sample_poses(model, base, 6, seed=21)
    rig = _zoomed(base, 2.5)  # the person overflows the image borders
    cut = 0
    for q in poses:
        for m in raster.render_pose(rig, model, q):
            cut += bool(m[0].any() or m[-1].any() or m[:, 0].any() or m[:, -1].any())
    assert cut >= len(poses), 'expected silhouettes cut by the image border'
    _check_against_raster(rig, model, poses)


def test_general_intrinsics_and_mixed_sizes(model):
    """Skew, fx != fy, and cameras of different sizes in one rig."""
    base = default_rig((160, 120))
    cams = list(base.cameras)
    K = cams[0].K.copy()
    K[0, 0] *= 1.3
    K[0, 1] = 25.0
    cams[0] = replace(cams[0], K=K)
    cams[2] = cams[2].scaled(80, 60)
    rig = Rig(tuple(cams), base.volume, base.source)
    poses = sample_poses(model, base, 6, seed=4)
    _check_against_raster(rig, model, poses)
    ev = SilhouetteEvaluator(rig, model)
    assert [m.shape for m in ev.spans_masks(poses[0])] == [
        (120, 160),
        (120, 160),
        (60, 80),
        (120, 160),
    ]


def test_parts_near_or_behind_the_camera_are_skipped_safely(model):
    rig = default_rig((80, 60))
    q = model.pose(root_x=3.3, root_y=1.6, root_yaw=0.6)
    kin = model.forward(q[None])
    cam = rig[0]
    # Put the camera inside the chest, looking along the body: some parts straddle its camera
    # plane.
    chest = kin.centers[0, 2].mean(axis=0)
    R = look_at_rotation(chest, chest + np.array([0.0, 0.0, -1.0]), up=(1, 0, 0)).T
    inside = Rig((replace(cam, R=R, t=-R @ chest),) + rig.cameras[1:])
    ev = SilhouetteEvaluator(inside, model)
    obs = raster.render_pose(inside, model, q)
    ev.set_observation(obs)
    r = ev.evaluate(np.stack([q, model.default_pose]))
    assert np.all(np.isfinite(r)) and np.all((0 <= r) & (r <= 1))
    masks = ev.spans_masks(q)
    assert not masks[
        0
    ].all()  # the chest, around the camera, is skipped rather than filling the view
    assert masks[0].any()  # the legs below, wholly in front, still show


# ----------------------------------------------------------------------------------------------
# API
def test_errors_name_what_is_wrong(model):
    rig = default_rig((80, 60))
    ev = SilhouetteEvaluator(rig, model)
    with pytest.raises(RuntimeError, match='set_observation'):
        ev.evaluate(model.default_pose)
    with pytest.raises(ValueError, match='expected 4 masks'):
        ev.set_observation([np.zeros((60, 80))] * 3)
    with pytest.raises(ValueError, match=r'must be 60x80 .* got shape \(80, 60\)'):
        ev.set_observation([np.zeros((80, 60))] * 4)
    ev.set_observation([np.zeros((60, 80))] * 4)
    with pytest.raises(ValueError, match=rf'shape \(N, {model.dof}\)'):
        ev.evaluate(np.zeros((3, model.dof + 1)))
    with pytest.raises(ValueError, match='one pose'):
        ev.spans_masks(np.zeros((2, model.dof)))
    bad = replace(rig[0], K=np.array([[400.0, 0, 40], [3.0, 400, 30], [0, 0, 1]]))
    with pytest.raises(ValueError, match='upper triangular'):
        SilhouetteEvaluator(Rig((bad,)), model)


def test_bench_measure_rows(model):
    from silpose_ros.tools.bench_evaluator import format_rows, measure

    rows = measure(['80x60'], [1, 16], seconds=0.05)
    methods = [r['method'] for r in rows]
    assert methods == ['numpy_raster', 'numba_spans', 'numba_spans']
    for r in rows:
        assert {'width', 'height', 'cameras', 'batch', 'poses_per_s', 'us_per_call'} <= set(r)
        assert r['poses_per_s'] > 0 and (r['width'], r['height'], r['cameras']) == (80, 60, 4)
    assert rows[1]['speedup'] > 1
    assert 'numba_spans' in format_rows(rows)


def test_non_finite_poses_and_threads_argument(model):
    rig = default_rig((80, 60))
    ev = SilhouetteEvaluator(rig, model, threads=1)
    ev.set_observation(raster.render_pose(rig, model, model.default_pose))
    q = np.repeat(model.default_pose[None], 20, axis=0)
    ev2 = SilhouetteEvaluator(rig, model, threads=2)
    ev2.set_observation(raster.render_pose(rig, model, model.default_pose))
    assert np.array_equal(ev.evaluate(q), ev2.evaluate(q))
    with pytest.raises(ValueError, match='pose 0, joint .root_x. is inf'):
        ev2.evaluate(np.where(np.arange(model.dof) == 0, np.inf, q))
    q[3, model.index('left_elbow')] = np.nan
    with pytest.raises(ValueError, match="pose 3, joint 'left_elbow' is nan"):
        ev.evaluate(q)
    with pytest.raises(ValueError, match='threads must be None or >= 1, got 0'):
        SilhouetteEvaluator(rig, model, threads=0)


def test_thread_choice_prefers_the_faster_way_and_probes_with_back_off():
    c = evaluator._ThreadChoice()
    assert c.pick() is True  # nothing known: try the team first
    c.record(True, 5e-3)  # a busy machine: the team waited for a time slice
    assert c.pick() is False
    c.record(False, 1e-4)
    picks = []
    for _ in range(200):
        p = c.pick()
        picks.append(p)
        c.record(p, 5e-3 if p else 1e-4)
    probes = [i for i, p in enumerate(picks) if p]
    assert 2 <= len(probes) <= 6  # 8, 16, 32, 64, ... calls apart
    assert all(b - a >= 8 for a, b in zip(probes, probes[1:]))
    # The machine becomes quiet: the next probe wins and the team is used from then on.
    picks = []
    for _ in range(1100):
        p = c.pick()
        picks.append(p)
        c.record(p, 5e-5 if p else 1e-4)
    assert picks[-50:].count(True) >= 40
    # Busy again: a couple of slow team calls and the caller's thread takes over.
    for _ in range(3):
        p = c.pick()
        c.record(p, 5e-3 if p else 1e-4)
    assert [c.pick() for _ in range(5)].count(False) >= 4


def _disc_hull_mask(X, Y, R, W, H):
    """
    Pixel centres inside the convex hull of discs (X[i], Y[i], R[i]), i = 0, 1.

    Min over t of |p - c(t)| - r(t) <= 0, the 2-D form of the raster's closed-form test.
    """
    yy, xx = np.mgrid[0:H, 0:W].astype(float)
    wx, wy = xx - X[0], yy - Y[0]
    dx, dy, dr = X[1] - X[0], Y[1] - Y[0], R[1] - R[0]
    a = dx * dx + dy * dy
    b = -(wx * dx + wy * dy)
    c = wx * wx + wy * wy

    def g(t):
        return np.sqrt(np.maximum(a * t * t + 2 * b * t + c, 0.0)) - (R[0] + dr * t)

    best = np.minimum(g(0.0), g(1.0))
    k = a - dr * dr
    if k > 1e-12:
        ts = np.clip((-b + dr * np.sqrt(np.maximum(a * c - b * b, 0.0) / k)) / a, 0.0, 1.0)
        best = np.minimum(best, g(ts))
    return best, best <= 0.0


def test_spans_are_the_hull_of_the_two_discs():
    """
    Check the scanline code against an independent per-pixel test of the same disc geometry.

    With disc edges put on pixel rows and columns (rounding cases), discs inside each other, and
    discs cut by the image border.
    """
    W, H, f = 64, 48, 100.0
    cam = np.zeros(18)
    cam[0] = cam[4] = cam[8] = 1.0  # R = I, t = 0
    cam[12], cam[13], cam[14], cam[15] = f, 23.5, 31.5, 1.0  # fy, cy, cx, A = fx / fy (B = Cc = 0)
    z = 10.0  # X = f x / z + cx, radius f r / z
    rng = np.random.default_rng(7)
    buf = np.zeros((H, 2), np.int64)
    fl, fr = np.empty(H), np.empty(H)
    mismatched = 0
    for trial in range(400):
        R = rng.uniform(0.5, 9.0, 2)
        X = rng.uniform(-10, W + 10, 2)
        Y = rng.uniform(-10, H + 10, 2)
        if trial % 4 == 0:
            Y[0] = np.round(Y[0]) + R[0]  # top of disc 0 exactly on a row
            X[1] = np.round(X[1]) - R[1]  # right end of disc 1 exactly on a column
        if trial % 4 == 1:
            X[1], Y[1], R[1] = X[0] + 0.3 * R[0], Y[0], 0.5 * R[0]  # disc 1 inside disc 0
        cen = np.array([[[(X[i] - 31.5) * z / f, (Y[i] - 23.5) * z / f, z] for i in range(2)]])
        rad = (R * z / f)[None]
        y0, y1 = evaluator_kernels._camera_rows(cen, rad, cam, W, H, buf, fl, fr)
        got = np.zeros((H, W), bool)
        for iy in range(max(y0, 0), min(y1, H - 1) + 1):
            for j in range(1, buf[iy, 0] + 1):
                got[iy, buf[iy, j] >> 32:(buf[iy, j] & 0xFFFFFFFF) + 1] = True
            buf[iy, 0] = 0
        margin, want = _disc_hull_mask(X, Y, R, W, H)
        bad = got != want
        # Only pixel centres on the outline itself (to rounding) may go either way.
        assert np.all(np.abs(margin[bad]) < 1e-6), (
            f'trial {trial}: {bad.sum()} pixels differ off the outline'
        )
        mismatched += int(bad.sum())
    assert mismatched <= 10
