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
The compiled chain is the reference annealer with the silhouette energy.

Same chain, same numbers.
"""

import numpy as np
import pytest
from silpose_ros.core import evaluator_incremental as incr
from silpose_ros.core.anneal import AnnealConfig, Annealer
from silpose_ros.core.anneal_kernel import Chains, run_chains, step_cap
from silpose_ros.core.cameras import default_rig
from silpose_ros.core.evaluator import SilhouetteEvaluator
from silpose_ros.core.poses import sample_poses


@pytest.fixture(scope='module')
def scene(model):
    """Not conftest's scene: the evaluator's own spans as the observation, at 80x60."""
    rig = default_rig((80, 60))
    ev = SilhouetteEvaluator(rig, model)
    truth = sample_poses(model, default_rig(), 2, seed=4)
    ev.set_observation(ev.spans_masks(truth[0]))
    return model, ev, truth


@pytest.mark.parametrize(
    'cfg',
    [
        AnnealConfig(nover=2, nlimit=1, seed=3),
        AnnealConfig(
            nover=5, nlimit=2, seed=9, start_temperature=0.01, random_move_probability=0.3
        ),
    ],
)
def test_compiled_chain_equals_reference(scene, cfg):
    model, ev, truth = scene
    start = model.default_pose.copy()
    start[:2] = truth[0, :2]
    ref = Annealer(ev.evaluate, model.lower, model.upper, model.steps, cfg).run(start)
    fast = run_chains(ev, model.lower, model.upper, model.steps, cfg, [start])[0]
    assert fast.evaluations == ref.evaluations
    assert fast.temperature_steps == ref.temperature_steps
    assert fast.converged == ref.converged
    assert fast.start_temperature == pytest.approx(ref.start_temperature, rel=1e-12)
    np.testing.assert_array_equal(fast.pose, ref.pose)
    assert fast.residual == ref.residual
    assert [t[0] for t in fast.trace] == [t[0] for t in ref.trace]
    assert [
        (s.tested if hasattr(s, 'tested') else s.evaluations, s.accepted) for s in fast.steps
    ] == [(s.evaluations, s.accepted) for s in ref.steps]


def test_parallel_chains_equal_single_chains(scene):
    model, ev, truth = scene
    cfg = AnnealConfig(nover=2, nlimit=1)
    starts = np.repeat(model.default_pose[None], 3, 0)
    starts[:, :2] = truth[0, :2]
    starts[:, 3] = [0.0, 2.0, -2.0]
    together = run_chains(ev, model.lower, model.upper, model.steps, cfg, starts, seeds=[1, 2, 3])
    for s, seed, r in zip(starts, [1, 2, 3], together):
        alone = run_chains(ev, model.lower, model.upper, model.steps, cfg, [s], seeds=[seed])[0]
        np.testing.assert_array_equal(alone.pose, r.pose)
        assert alone.evaluations == r.evaluations


def test_step_cap_follows_the_temperature_floor():
    assert step_cap(AnnealConfig(min_temperature_ratio=1e-3)) == 67
    assert step_cap(AnnealConfig(max_temperature_steps=10)) == 10


def _same_chains(a, b):
    """Assert the same chains: poses, residuals, counts, steps and traces."""
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.pose, y.pose)
        assert (x.residual, x.evaluations, x.temperature_steps, x.converged) == (
            y.residual,
            y.evaluations,
            y.temperature_steps,
            y.converged,
        )
        assert x.start_temperature == y.start_temperature
        assert [(s.temperature, s.evaluations, s.accepted, s.best_residual) for s in x.steps] == [
            (s.temperature, s.evaluations, s.accepted, s.best_residual) for s in y.steps
        ]
        assert [(t[0], t[1]) for t in x.trace] == [(t[0], t[1]) for t in y.trace]


@pytest.mark.parametrize('pauses', [(1,), (3, 7), (1, 2, 3, 40)])
def test_chains_run_in_stages_equal_one_uninterrupted_run(scene, pauses):
    model, ev, truth = scene
    cfg = AnnealConfig(nover=2, nlimit=1, seed=5)
    starts = np.repeat(model.default_pose[None], 3, 0)
    starts[:, :2] = truth[0, :2]
    starts[:, 3] = [0.5, 2.5, -1.5]
    whole = run_chains(ev, model.lower, model.upper, model.steps, cfg, starts)
    staged = Chains(ev, model.lower, model.upper, model.steps, cfg, starts)
    for k in pauses:
        staged.advance(steps=k)
        assert all(r.temperature_steps <= k for r in staged.results())
    staged.advance(chains=[2]).advance(chains=[0, 1])  # the rest, one alone and two together
    _same_chains(whole, staged.results())


def test_chains_refuse_bad_use(scene):
    model, ev, truth = scene
    cfg = AnnealConfig(nover=2, nlimit=1)
    chains = Chains(ev, model.lower, model.upper, model.steps, cfg, [model.default_pose] * 2)
    assert np.isnan(chains.best_residuals()).all()
    with pytest.raises(RuntimeError, match='chain 0 has not run'):
        chains.results()
    with pytest.raises(IndexError, match='0..1'):
        chains.advance(chains=[2])
    with pytest.raises(ValueError, match='2 starts but 1 seeds'):
        Chains(ev, model.lower, model.upper, model.steps, cfg, [model.default_pose] * 2, seeds=[1])


@pytest.mark.parametrize('resolution', [(80, 60), (160, 120), (640, 480)])
def test_incremental_scoring_gives_the_same_chains(model, resolution):
    """Incremental proposals on or off: the same moves accepted, poses, counts and traces."""
    rig = default_rig(resolution)
    ev = SilhouetteEvaluator(rig, model)
    truth = sample_poses(model, default_rig(), 4, seed=21)
    ev.set_observation(ev.spans_masks(truth[0]))
    starts = truth[1:].copy()
    starts[:, :2] = truth[0, :2]
    cfg = AnnealConfig(nover=2, nlimit=1, seed=8, random_move_probability=0.2)
    args = (ev, model.lower, model.upper, model.steps, cfg, starts)
    full = run_chains(*args, incremental=False)
    _same_chains(full, run_chains(*args, incremental=True))
    staged = Chains(*args, incremental=True)
    staged.advance(steps=2).advance(steps=5).advance(chains=[1]).advance()
    _same_chains(full, staged.results())
    assert sum(s.accepted for r in full for s in r.steps) > 50  # the chains did move


def test_incremental_chains_follow_a_new_observation(model):
    """A new observation between two stages: the incremental chains count against it too."""
    rig = default_rig((160, 120))
    truth = sample_poses(model, default_rig(), 4, seed=6)
    starts = truth[2:].copy()
    starts[:, :2] = truth[0, :2]
    cfg = AnnealConfig(nover=2, nlimit=1, seed=3)
    got = []
    for way in (False, True):
        ev = SilhouetteEvaluator(rig, model)
        ev.set_observation(ev.spans_masks(truth[0]))
        chains = Chains(ev, model.lower, model.upper, model.steps, cfg, starts, incremental=way)
        chains.advance(steps=3)
        ev.set_observation(ev.spans_masks(truth[1]))
        got.append(chains.advance().results())
    _same_chains(*got)


def test_incremental_scoring_falls_back_to_full_beyond_its_limits(model):
    """Images wider than its packed row entries hold: the chains score in full, as without it."""
    rig = default_rig().scaled(4200, 40)
    ev = SilhouetteEvaluator(rig, model)
    truth = sample_poses(model, default_rig(), 2, seed=2)
    ev.set_observation(ev.spans_masks(truth[0]))
    args = ev.kernel_arguments()
    assert not incr.supports(args[6], args[2])
    starts = truth[1:].copy()
    starts[:, :2] = truth[0, :2]
    cfg = AnnealConfig(nover=1, nlimit=1, seed=4)
    args = (ev, model.lower, model.upper, model.steps, cfg, starts)
    _same_chains(run_chains(*args, incremental=False), run_chains(*args, incremental=True))
