"""PoseEstimator: start pose from the silhouettes alone, chains, pruning, tracking, input checks."""
import numpy as np
import pytest

from silpose_ros.anneal import AnnealConfig
from silpose_ros.anneal_kernel import run_chains
from silpose_ros.avatar import AvatarModel
from silpose_ros.cameras import default_rig
from silpose_ros.estimator import PROTOTYPES, EstimatorConfig, PoseEstimator, SilhouetteMissing
from silpose_ros.poses import sample_poses
from silpose_ros.raster import render_pose

CHEAP = AnnealConfig(nover=2, nlimit=1, seed=3)


@pytest.fixture(scope="module")
def scene():
    model = AvatarModel.load()
    rig = default_rig()
    truth = sample_poses(model, rig, 3, seed=11)
    small = rig.at_resolution((160, 120))
    sils = [render_pose(small, model, q) for q in truth]
    return model, rig, truth, sils


def test_locate_triangulates_the_person(scene):
    model, rig, truth, sils = scene
    est = PoseEstimator(rig, model, EstimatorConfig(anneal=CHEAP))
    for q, s in zip(truth, sils):
        c = est.locate(s)
        assert np.hypot(c[0] - q[0], c[1] - q[1]) < 0.15


def test_start_poses_cost_and_shape(scene):
    model, rig, truth, sils = scene
    est = PoseEstimator(rig, model, EstimatorConfig(anneal=CHEAP, restarts=5, heading_candidates=8))
    est.evaluator.set_observation(sils[0])
    starts, cost = est.start_poses(sils[0])
    assert starts.shape == (5, model.dof) and cost == len(PROTOTYPES) * 8
    assert np.all((starts >= model.lower) & (starts <= model.upper))
    assert len({round(float(s[model.index("root_yaw")]), 6) for s in starts}) == 5  # distinct headings


def test_estimate_fits_better_than_its_start_and_counts_everything(scene):
    model, rig, truth, sils = scene
    est = PoseEstimator(rig, model, EstimatorConfig(anneal=CHEAP, restarts=4, survivors=2, prune_after_steps=5))
    e = est.estimate(sils[0], truth=truth[0])
    start_res = est.evaluator.evaluate(e.start_pose[None])[0]
    assert e.residual < start_res
    assert e.positional_residual_cm is not None and e.positional_residual_cm < 60
    assert e.keypoints.shape == (12, 3)
    assert e.evaluations > e.anneal.evaluations + len(PROTOTYPES) * 16 - 1  # start search + other chains count


def test_pruned_winner_is_exactly_that_chains_full_run(scene):
    model, rig, truth, sils = scene
    cfg = EstimatorConfig(anneal=CHEAP, restarts=4, survivors=2, prune_after_steps=5)
    est = PoseEstimator(rig, model, cfg)
    e = est.estimate(sils[1])
    starts, _ = est.start_poses(sils[1])
    full = run_chains(est.evaluator, model.lower, model.upper, model.steps, CHEAP, starts,
                      seeds=[CHEAP.seed + i for i in range(4)])
    assert any(np.array_equal(r.pose, e.pose) and r.residual == e.residual for r in full)
    again = PoseEstimator(rig, model, cfg).estimate(sils[1])
    np.testing.assert_array_equal(again.pose, e.pose)  # seeded: reproducible


def test_tracking_starts_from_the_last_estimate_and_reset_forgets_it(scene):
    model, rig, truth, sils = scene
    est = PoseEstimator(rig, model, EstimatorConfig(anneal=CHEAP, mode="tracking", restarts=2))
    first = est.estimate(sils[2])
    second = est.estimate(sils[2])
    np.testing.assert_array_equal(second.start_pose, first.pose)
    assert second.residual <= first.residual
    est.reset()
    assert est.previous is None


def test_bad_input_names_the_problem(scene):
    model, rig, truth, sils = scene
    est = PoseEstimator(rig, model, EstimatorConfig(anneal=CHEAP))
    with pytest.raises(ValueError, match="expected 4 silhouettes"):
        est.estimate(sils[0][:3])
    with pytest.raises(ValueError, match="cam_front_left is 80x60, expected 160x120"):
        est.estimate([np.zeros((60, 80), bool)] + sils[0][1:])
    with pytest.raises(SilhouetteMissing, match="two cameras"):
        est.estimate([np.zeros((120, 160), bool)] * 4)
    with pytest.raises(ValueError, match="resolution cannot change"):
        est.reconfigure(resolution=(320, 240))
    est.reconfigure(nover=5)
    assert est.config.anneal.nover == 5
    with pytest.raises(ValueError, match="nlimit"):
        est.reconfigure(nlimit=-1)
    with pytest.raises(ValueError, match="mode"):
        EstimatorConfig(mode="fast").validate()
