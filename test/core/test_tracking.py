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
Tracking mode: the left/right checks, failure detection and recovery, the new parameters.

Rendered silhouettes of the conftest scene (three poses, seed 11, 160x120), the cheap schedule.
"""

from dataclasses import replace

import numpy as np
import pytest
from silpose_ros.core.estimator import EstimatorConfig, PoseEstimator, RECOVERY_REFERENCES
from silpose_ros.pipeline import params


def _tracker(scene, cheap_estimator, **changes):
    model, rig, truth, sils = scene
    cfg = replace(cheap_estimator, mode='tracking', restarts=4, heading_candidates=8, **changes)
    return PoseEstimator(rig, model, cfg)


def test_swapping_a_limb_pair_twice_gives_the_pose_back(scene, cheap_estimator):
    model, _, truth, _ = scene
    est = _tracker(scene, cheap_estimator)
    for pair in ('arms', 'legs'):
        swapped = est.swapped(truth[0], pair)
        assert not np.allclose(swapped, truth[0])
        np.testing.assert_allclose(est.swapped(swapped, pair), truth[0])
    legs = est.swapped(truth[0], 'legs')
    i, j = model.index('left_knee'), model.index('right_knee')
    assert legs[i] == truth[0][j] and legs[j] == truth[0][i]


@pytest.fixture(scope='module')
def stride(make_scene, model):
    """Render a stride with one arm reaching forward: left and right differ in both pairs."""
    from silpose_ros.core.poses import on_floor

    q = model.pose(root_x=0.2, root_y=-0.1, root_yaw=0.6, left_hip_pitch=0.7,
                   right_hip_pitch=-0.3, right_knee=0.7, left_shoulder_pitch=1.5,
                   left_elbow=0.4, right_shoulder_roll=0.6)
    return make_scene(on_floor(model, q[None]))


@pytest.mark.parametrize('wrong', ['legs_swapped', 'arms_swapped', 'far_off'])
def test_a_wrong_tracking_state_is_recovered_within_one_frame(stride, cheap_estimator, wrong):
    model, _, truth, sils = stride
    q = truth[0]
    est = _tracker(stride, cheap_estimator)
    state = {
        'legs_swapped': est.swapped(q, 'legs'),
        'arms_swapped': est.swapped(q, 'arms'),
        'far_off': model.clip(q + np.eye(model.dof)[model.index('root_x')] * 0.8),
    }[wrong]
    est.previous = state
    wrong_cm = float(model.positional_residual_cm(state, q)[0])
    e = est.estimate(sils[0], truth=q)
    assert wrong_cm > 10.0
    # far off, the search from the silhouettes alone does what single mode does (cheap schedule)
    limit = 10.0 if wrong == 'far_off' else 6.0
    assert e.positional_residual_cm < limit, (wrong, e.positional_residual_cm, est.last_recovery)
    if wrong == 'far_off':
        # nothing near the old state fits: the root's jump triggers the search from the silhouettes
        assert est.recoveries == 1 and 'root moved' in est.last_recovery
        assert est.last_fresh == ('root_step', 'won' in est.last_recovery)


def test_a_steady_sequence_triggers_no_fresh_search(scene, cheap_estimator):
    model, rig, truth, sils = scene
    est = _tracker(scene, cheap_estimator)
    first = est.estimate(sils[1], truth=truth[1])
    for _ in range(4):
        e = est.estimate(sils[1], truth=truth[1])
        assert est.last_recovery == '' and est.last_fresh is None
    assert est.recoveries == 0
    assert e.positional_residual_cm <= first.positional_residual_cm + 1.0
    support = est.limb_support(e.pose, sils[1])
    assert set(support) == {'left_arm', 'right_arm', 'left_leg', 'right_leg'}
    assert min(support.values()) > 0.6


def test_the_residual_reference_does_not_creep(scene, cheap_estimator):
    model, rig, truth, sils = scene
    q = truth[1]
    for reference, expect in (('median', ''), ('search', 'residual')):
        est = _tracker(scene, cheap_estimator, recovery_reference=reference,
                       recovery_residual_ratio=1.25)
        # a drift of 10 % a frame since the last fresh search (residual 1.0): the median of the
        # recent frames (1.3; 1.6 < 1.25 x 1.3) follows it, the lowest residual since that search
        # does not
        est.previous, est._floor = q.copy(), 1.0
        est._history = [(q.copy(), r) for r in (1.1, 1.2, 1.3, 1.4, 1.5)]
        assert est._failure(q, 1.6, sils[1])[0] == expect, reference


def test_one_hard_frame_triggers_once_not_for_the_following_frames(scene, cheap_estimator):
    model, rig, truth, sils = scene
    # the cheap schedule's chains wander by about a radian on a wrist or an ankle: the joint
    # step check is off here, the residual's reference is what is tested
    est = _tracker(scene, cheap_estimator, recovery_max_joint_step=0.0)
    est.estimate(sils[1])
    est.estimate(sils[1])
    # the person is elsewhere in another pose: one fresh search, and it wins
    est.estimate(sils[0], truth=truth[0])
    assert est.recoveries == 1 and 'won' in est.last_recovery, est.last_recovery
    assert est.last_fresh == ('residual', True)
    for _ in range(3):
        e = est.estimate(sils[0], truth=truth[0])
        assert est.last_recovery == ''
    assert est.recoveries == 1
    assert e.positional_residual_cm < 10.0


def test_the_margin_keeps_a_nearby_tracking_result(scene, cheap_estimator):
    model, rig, truth, sils = scene
    # a fresh search every frame: with the widest margin it never replaces the tracking result
    est = _tracker(scene, cheap_estimator, recovery_interval=1, recovery_margin=0.49)
    for _ in range(4):
        est.estimate(sils[1])
        assert est.last_recovery in ('', 'periodic (1 frames); fresh search lost')
        assert est.last_fresh in (None, ('periodic', False))
    assert est.recoveries == 3 and est.recovered == 0


def test_the_periodic_check_and_the_limb_support_check(scene, cheap_estimator):
    model, rig, truth, sils = scene
    est = _tracker(scene, cheap_estimator, recovery_interval=2)
    for _ in range(5):
        est.estimate(sils[1])
    assert est.recoveries == 2 and 'periodic' in est.last_recovery
    # limbs where the images show nobody have no support
    empty = [np.zeros_like(s) for s in sils[1]]
    assert est.limb_support(truth[1], empty)['left_arm'] == 0.0


def test_recovery_parameters_in_the_schema():
    by_name = {p.name: p for p in params.PARAMETERS}
    expect = {
        'tracking_swap_check': (bool, None),
        'tracking_velocity_prior': (float, (0.0, 2.0)),
        'recovery_residual_ratio': (float, (0.0, 100.0)),
        'recovery_window': (int, (1, 1000)),
        'recovery_max_root_step': (float, (0.0, 10.0)),
        'recovery_max_joint_step': (float, (0.0, 10.0)),
        'recovery_min_limb_support': (float, (0.0, 1.0)),
        'recovery_interval': (int, (0, 100000)),
        'recovery_restarts': (int, (0, 64)),
        'recovery_margin': (float, (0.0, 0.49)),
        'recovery_reference': (str, None),
    }
    defaults = EstimatorConfig()
    for name, (type_, rng) in expect.items():
        p = by_name[name]
        assert (p.type, p.range, p.live) == (type_, rng, True), name
        assert p.field == f'EstimatorConfig.{name}'
        assert p.default == getattr(defaults, name)
        if rng is not None:
            assert params.check(p, rng[1] + 1) != ''
            assert params.check(p, type_(rng[0])) == ''
    assert by_name['recovery_reference'].choices == RECOVERY_REFERENCES
    cfg = params.estimator_config({'recovery_interval': 7, 'recovery_residual_ratio': 1.5})
    assert (cfg.recovery_interval, cfg.recovery_residual_ratio) == (7, 1.5)
    for bad in ({'recovery_min_limb_support': 1.5}, {'recovery_window': 0},
                {'recovery_max_root_step': -1.0}, {'recovery_reference': 'mean'},
                {'recovery_margin': 0.5}):
        with pytest.raises(ValueError):
            EstimatorConfig(**bad).validate()


@pytest.mark.parametrize('mode', ['single', 'tracking'])
def test_each_evaluation_is_counted_once(scene, cheap_estimator, mode):
    """The chains compute exactly what they count: no losing chain is counted twice (issue 13)."""
    model, rig, truth, sils = scene
    # every recovery check on, and one that always fires: the fresh search's counts are added too
    est = _tracker(scene, cheap_estimator, recovery_interval=1)
    estimates = [est.estimate(s, mode=mode) for s in sils]
    assert mode == 'single' or est.recoveries == len(sils) - 1
    for e in estimates:
        assert e.evaluations > 0
        assert e.computed_evaluations == e.evaluations


def test_a_fresh_search_in_tracking_also_starts_from_the_last_pose(scene, cheap_estimator):
    """The last pose is one more chain of tracking's fresh search, so it cannot end worse."""
    model, rig, truth, sils = scene
    est = _tracker(scene, cheap_estimator)
    est.evaluator.set_observation(sils[0])
    at_truth = est.evaluator.evaluate_one(truth[0])
    plain = est._search(sils[0])[0]
    with_last = est._search(sils[0], also=truth[0])[0]
    assert with_last.residual <= at_truth + 1e-12
    assert with_last.residual <= plain.residual + 1e-12
