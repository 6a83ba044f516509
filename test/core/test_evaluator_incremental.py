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
The incremental evaluation gives the full evaluation's counts and residual exactly.

Over random one-joint proposals, accepted or rejected at random, as the chains make them.
"""

from dataclasses import replace

import numpy as np
import pytest
from silpose_ros.core import evaluator_incremental as incr
from silpose_ros.core.cameras import default_rig, Rig
from silpose_ros.core.evaluator import SilhouetteEvaluator
from silpose_ros.core.evaluator_kernels import forward_centers, model_arrays
from silpose_ros.core.poses import sample_poses
from silpose_ros.core.raster import render_pose


def _skewed(base):
    """Skew and fx != fy in one camera, a camera of half the size in another."""
    cams = list(base.cameras)
    K = cams[0].K.copy()
    K[0, 0] *= 1.3
    K[0, 1] = 25.0
    cams[0] = replace(cams[0], K=K)
    cams[2] = cams[2].scaled(base.cameras[2].width // 2, base.cameras[2].height // 2)
    return Rig(tuple(cams), base.volume, base.source)


def _counts(ev, pose, observed):
    masks = ev.spans_masks(pose)
    ns = sum(int(m.sum()) for m in masks)
    nrs = sum(int((m & (o != 0)).sum()) for m, o in zip(masks, observed))
    return ns, nrs


def _chain_state(model, rig, seed):
    """Return an evaluator on one seeded pose's silhouettes and a chain's state at another."""
    truth = sample_poses(model, default_rig(), 2, seed=seed)
    ev = SilhouetteEvaluator(rig, model)
    observed = render_pose(rig, model, truth[0])
    ev.set_observation(observed)
    a = ev.kernel_arguments()
    st = incr.scratch(a[0], a[2], len(rig), ev._hmax)
    q = truth[1].copy()
    assert incr.build(q, *a, st) == ev.evaluate_one(q)
    return ev, observed, a, st, q


def _proposal(model, rng, q, p_random):
    """Joint j and the pose with it moved: a step, or with ``p_random`` anywhere in its range."""
    j = int(rng.integers(0, model.dof))
    p = q.copy()
    if rng.random() < p_random:
        p[j] = rng.uniform(model.lower[j], model.upper[j])
    else:
        p[j] = np.clip(p[j] + rng.normal() * model.steps[j], model.lower[j], model.upper[j])
    return j, p


def test_subtrees_follow_the_kinematic_tree(model):
    m = model_arrays(model)
    sub, nsub = incr.subtrees(m['jint'], m['plink'])
    names = model.joint_names
    links = [p.link for p in model.parts]
    assert nsub[names.index('root_x')] == len(model.parts)
    elbow = names.index('left_elbow')
    assert sorted(links[k] for k in sub[elbow, :nsub[elbow]]) == ['left_forearm'] * nsub[elbow]
    knee = names.index('right_knee')
    assert {links[k] for k in sub[knee, :nsub[knee]]} == {'right_shin'}
    assert nsub[names.index('spine_pitch')] < len(model.parts)


@pytest.mark.parametrize(
    'rig_name, proposals',
    [('160x120', 400), ('640x480', 150), ('skewed', 300)],
)
def test_incremental_counts_equal_the_full_evaluation(model, rig_name, proposals):
    rig = _skewed(default_rig((160, 120))) if rig_name == 'skewed' else default_rig(
        tuple(int(v) for v in rig_name.split('x'))
    )
    ev, observed, a, st, q = _chain_state(model, rig, 13)
    assert incr.counts(st, False) == _counts(ev, q, observed)
    rng = np.random.default_rng(len(rig_name))
    changed = accepted = 0
    for i in range(proposals):
        j, p = _proposal(model, rng, q, 0.2)
        rebuild = bool(rng.random() < 0.3)  # either way, for any joint
        e = incr.propose(p, j, *a, st, rebuild)
        assert e == ev.evaluate_one(p), (i, model.joint_names[j], rebuild)
        if i % 10 == 0:  # the counts themselves, against the painted coverage
            assert incr.counts(st, True) == _counts(ev, p, observed)
        changed += incr.counts(st, True) != incr.counts(st, False)
        if rng.random() < 0.4:
            incr.commit(j, st)
            q = p
            accepted += 1  # otherwise rejected: nothing to undo
        if i % 25 == 0:
            assert incr.counts(st, False) == _counts(ev, q, observed)
    # The walk must have moved the silhouette and adopted proposals, or it tested little.
    assert changed > proposals // 2
    assert accepted > proposals // 4


def test_subtree_kinematics_equal_the_full_kinematics_bit_for_bit(model):
    """The proposal's frames come from the current pose's parent frame: the same floats."""
    ev, observed, a, st, q = _chain_state(model, default_rig((80, 60)), 3)
    sub, nsub = st[14], st[15]
    rng = np.random.default_rng(7)
    for _ in range(300):
        j, p = _proposal(model, rng, q, 0.3)
        incr.propose(p, j, *a, st, False)
        want = forward_centers(model, p)[0]
        moved = sub[j, :nsub[j]]
        np.testing.assert_array_equal(st[23][moved], want[moved])
        if rng.random() < 0.5:
            incr.commit(j, st)
            q = p
        np.testing.assert_array_equal(st[20], forward_centers(model, q)[0])


def test_score_and_commit_rebuild_root_moves(model):
    ev, observed, a, st, q = _chain_state(model, default_rig((160, 120)), 5)
    rng = np.random.default_rng(2)
    rebuilt = 0
    for _ in range(150):
        j, p = _proposal(model, rng, q, 0.3)
        assert incr.score(p, j, *a, st) == ev.evaluate_one(p)
        rebuilt += int(incr.rebuilds(j, st))
        if rng.random() < 0.5:
            incr.commit(j, st)
            q = p
        assert incr.counts(st, False) == _counts(ev, q, observed)
        np.testing.assert_array_equal(st[20], forward_centers(model, q)[0])
    assert 10 < rebuilt < 100  # both ways were taken
    names = model.joint_names
    assert incr.rebuilds(names.index('root_yaw'), st)
    assert not incr.rebuilds(names.index('spine_pitch'), st)


def test_build_replaces_any_previous_state(model):
    """A chain resumed at another pose rebuilds from whatever state it held."""
    ev, observed, a, st, q = _chain_state(model, default_rig((160, 120)), 9)
    other = sample_poses(model, default_rig(), 3, seed=11)[2]
    assert incr.build(other, *a, st) == ev.evaluate_one(other)
    assert incr.counts(st, False) == _counts(ev, other, observed)
    assert incr.build(q, *a, st) == ev.evaluate_one(q)
    assert incr.counts(st, False) == _counts(ev, q, observed)
