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
PoseEstimator: start pose from the silhouettes alone, chains, pruning, tracking, input checks.

The scene (three poses, seed 11, at 160x120) and the cheap schedule come from conftest.
"""

from dataclasses import replace

import numpy as np
import pytest
from silpose_ros.core.anneal_kernel import run_chains
from silpose_ros.core.avatar import AvatarModel
from silpose_ros.core.estimator import EstimatorConfig, PoseEstimator, SilhouetteMissing
from silpose_ros.core.raster import render_pose
from silpose_ros.core.start_poses import POSTURE_GROUPS, POSTURE_SWEEPS, PROTOTYPES


def test_locate_triangulates_the_person(scene, cheap_estimator):
    model, rig, truth, sils = scene
    est = PoseEstimator(rig, model, cheap_estimator)
    for q, s in zip(truth, sils):
        c = est.locate(s)
        assert np.hypot(c[0] - q[0], c[1] - q[1]) < 0.15


def test_start_poses_cost_and_shape(scene, cheap_estimator):
    model, rig, truth, sils = scene
    est = PoseEstimator(rig, model, replace(cheap_estimator, restarts=5, heading_candidates=8))
    est.evaluator.set_observation(sils[0])
    starts, cost = est.start_poses(sils[0])
    # the prototypes at 8 headings, then the posture search for the 5 starts: one evaluation each,
    # and per sweep every group's options plus the unchanged pose, with the 5 x 5 root offsets as
    # one more group
    per_sweep = 25 + 1 + sum(len(values) + 1 for _, values in POSTURE_GROUPS.values())
    assert (
        starts.shape == (5, model.dof)
        and cost == len(PROTOTYPES) * 8 + 5 + POSTURE_SWEEPS * 5 * per_sweep
    )
    assert np.all((starts >= model.lower) & (starts <= model.upper))
    assert (
        len({round(float(s[model.index('root_yaw')]), 6) for s in starts}) == 5
    )  # distinct headings


def test_posture_search_never_worsens_and_puts_a_wrong_limb_right(scene, cheap_estimator):
    model, rig, truth, sils = scene
    est = PoseEstimator(rig, model, cheap_estimator)
    q = truth[0].copy()
    for k, v in {
        'left_shoulder_pitch': 1.5,
        'left_shoulder_roll': 0.15,
        'left_elbow': 0.2,
    }.items():
        q[model.index(k)] = v  # the person's arm at one of the grid's options
    est.evaluator.set_observation(render_pose(rig.at_resolution((160, 120)), model, q))
    wrong = q.copy()
    wrong[model.index('left_shoulder_pitch')] = -0.5
    wrong[model.index('left_elbow')] = 2.0
    poses = np.stack([wrong, model.default_pose])
    before = est.evaluator.evaluate(poses)
    out, res, spent = est.refine_posture(poses, est.evaluator)
    np.testing.assert_allclose(est.evaluator.evaluate(out), res)
    assert np.all(res <= before) and res[0] < before[0]
    arm = [model.index(k) for k in ('left_shoulder_pitch', 'left_shoulder_roll', 'left_elbow')]
    np.testing.assert_allclose(out[0, arm], q[arm])  # the arm found its place
    assert spent > 2 * 40


def test_a_fit_facing_the_wrong_way_is_turned_round(scene, cheap_estimator, cheap_anneal):
    """
    The winner of the search faces away from the truth.

    The turned-round check scores the pose turned round and refines it, and the refinement ends far
    lower and near the truth.
    """
    from silpose_ros.core.anneal import Annealer
    from silpose_ros.core.anneal_kernel import Chains

    model, rig, truth, sils = scene
    est = PoseEstimator(rig, model, cheap_estimator)
    est.evaluator.set_observation(sils[0])
    away = model.turned_round(truth[0])
    winner = (
        Chains(
            est.evaluator,
            model.lower,
            model.upper,
            model.steps,
            cheap_anneal,
            away[None],
            start_temperature=1e-6,
        )
        .advance()
        .results()[0]
    )  # a local fit facing the wrong way
    annealer = Annealer(
        est.evaluator.evaluate, model.lower, model.upper, model.steps, cheap_anneal
    )
    run, spent = est._turned_round(winner, annealer, cheap_anneal, seed=99)
    assert run is not None and spent > 0
    assert run.residual < 0.9 * winner.residual
    yaw = model.index('root_yaw')
    assert abs((run.pose[yaw] - truth[0, yaw] + np.pi) % (2 * np.pi) - np.pi) < 0.5
    assert (
        model.positional_residual_cm(run.pose, truth[0])[0]
        < model.positional_residual_cm(winner.pose, truth[0])[0]
    )


def test_estimate_fits_better_than_its_start_and_counts_everything(scene, cheap_estimator):
    model, rig, truth, sils = scene
    est = PoseEstimator(
        rig, model, replace(cheap_estimator, restarts=4, survivors=2, prune_after_steps=5)
    )
    e = est.estimate(sils[0], truth=truth[0])
    start_res = est.evaluator.evaluate(e.start_pose[None])[0]
    assert e.residual < start_res
    assert e.positional_residual_cm is not None and e.positional_residual_cm < 60
    assert e.keypoints.shape == (12, 3)
    assert (
        e.evaluations > e.anneal.evaluations + len(PROTOTYPES) * 16 - 1
    )  # start search + other chains count


@pytest.mark.parametrize(
    'restarts,survivors,prune', [(4, 2, 5), (8, 2, 2)]
)  # one stage; 8 -> 4 -> 2
def test_pruned_winner_is_exactly_that_chains_full_run(
    scene, restarts, survivors, prune, cheap_estimator, cheap_anneal
):
    model, rig, truth, sils = scene
    cfg = replace(
        cheap_estimator,
        restarts=restarts,
        survivors=survivors,
        prune_after_steps=prune,
        turned_round_ratio=0,
    )
    est = PoseEstimator(rig, model, cfg)
    e = est.estimate(sils[1])
    starts, spent = est.start_poses(sils[1])
    full = run_chains(
        est.evaluator,
        model.lower,
        model.upper,
        model.steps,
        cheap_anneal,
        starts,
        seeds=[cheap_anneal.seed + i for i in range(restarts)],
    )
    assert any(np.array_equal(r.pose, e.pose) and r.residual == e.residual for r in full)
    # the pruned chains stopped early: fewer evaluations than every chain run in full, more than
    # the survivors'
    ranked = sorted(r.evaluations for r in full)
    assert spent + ranked[0] * survivors < e.evaluations < spent + sum(ranked)
    again = PoseEstimator(rig, model, cfg).estimate(sils[1])
    np.testing.assert_array_equal(again.pose, e.pose)  # seeded: reproducible


def test_tracking_starts_from_the_last_estimate_and_reset_forgets_it(scene, cheap_estimator):
    model, rig, truth, sils = scene
    # the recovery checks off: a fresh search that wins starts elsewhere (test_tracking.py)
    quiet = {'recovery_residual_ratio': 0, 'recovery_max_root_step': 0,
             'recovery_max_joint_step': 0, 'recovery_min_limb_support': 0}
    est = PoseEstimator(rig, model, replace(cheap_estimator, mode='tracking', restarts=2, **quiet))
    first = est.estimate(sils[2])
    second = est.estimate(sils[2])
    assert est.last_fresh is None
    np.testing.assert_array_equal(second.start_pose, first.pose)
    # the start temperature's probes, the posture search and the second chain beside the winner's
    # count too
    posture = 1 + POSTURE_SWEEPS * (25 + 1 + sum(len(v) + 1 for _, v in POSTURE_GROUPS.values()))
    assert second.evaluations > second.anneal.evaluations + posture + 2 * model.dof
    assert second.residual <= first.residual
    est.reset()
    assert est.previous is None


def test_bad_input_names_the_problem(scene, cheap_estimator):
    model, rig, truth, sils = scene
    est = PoseEstimator(rig, model, cheap_estimator)
    with pytest.raises(ValueError, match='expected 4 silhouettes'):
        est.estimate(sils[0][:3])
    with pytest.raises(ValueError, match='cam_front_left is 80x60, expected 160x120'):
        est.estimate([np.zeros((60, 80), bool)] + sils[0][1:])
    with pytest.raises(SilhouetteMissing, match='two cameras'):
        est.estimate([np.zeros((120, 160), bool)] * 4)
    with pytest.raises(ValueError, match='resolution cannot change'):
        est.reconfigure(resolution=(320, 240))
    est.reconfigure(nover=5)
    assert est.config.anneal.nover == 5
    with pytest.raises(ValueError, match='nlimit'):
        est.reconfigure(nlimit=-1)
    with pytest.raises(ValueError, match='mode'):
        EstimatorConfig(mode='fast').validate()
    with pytest.raises(
        ValueError, match=r'restarts \(21\) cannot exceed heading_candidates \(20\)'
    ):
        EstimatorConfig(restarts=21).validate()
    with pytest.raises(ValueError, match='turned_round_gain'):
        EstimatorConfig(turned_round_gain=1.5).validate()
    with pytest.raises(ValueError, match=r'4:3, width 80\.\.640 .*got 1000x750'):
        EstimatorConfig(resolution=(1000, 750)).validate()  # what the parameter's text says


def test_a_model_without_a_mirror_image_estimates_without_the_turned_round_check(
    scene, tmp_path, cheap_estimator
):
    """
    A custom avatar with one hip 5 mm off its mirror position.

    The estimator still runs (single mode), says why the turned-round check is off, and never calls
    it.
    """
    from importlib import resources

    import yaml

    model, rig, truth, sils = scene
    spec = yaml.safe_load((resources.files('silpose_ros') / 'data' / 'avatar.yaml').read_text())
    hip = next(j for j in spec['joints'] if j['name'] == 'right_hip_pitch')
    hip['origin'] = [0.0, -0.095, 0.0]
    path = tmp_path / 'lopsided.yaml'
    path.write_text(yaml.safe_dump(spec))
    lopsided = AvatarModel.load(path)
    est = PoseEstimator(rig, lopsided, replace(cheap_estimator, restarts=2))
    assert (
        'left_hip_pitch' in est.turned_round_problem
        and 'turned-round check is off' in est.turned_round_problem
    )
    e = est.estimate(sils[0], truth=truth[0])
    assert e.positional_residual_cm < 60


def test_the_posture_search_floor_rule_is_on_floor(scene):
    from silpose_ros.core.evaluator_kernels import forward_centers
    from silpose_ros.core.poses import on_floor

    model, rig, truth, sils = scene
    q = np.concatenate(
        [truth, np.stack([model.pose(left_knee=1.5, left_hip_pitch=1.0, root_z=0.6)])]
    )
    np.testing.assert_allclose(
        on_floor(model, q, lambda p: forward_centers(model, p)), on_floor(model, q), atol=1e-9
    )


def test_warmup_runs_every_kernel_without_error():
    """
    The nodes call it at start and only log a failure.

    So a broken warm-up would go unnoticed there.
    """
    from silpose_ros.core.estimator import warmup

    assert warmup() >= 0.0
