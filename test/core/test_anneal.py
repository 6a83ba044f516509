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
The annealing schedule is the paper's.

Batching does not change the chain, and it finds global minima.
"""

import math

import numpy as np
import pytest
from silpose_ros.core.anneal import AnnealConfig, Annealer


def _box(d, lo=-5.0, hi=5.0):
    return np.full(d, lo), np.full(d, hi), np.full(d, 0.3)


def test_flat_energy_every_step_ends_after_nlimit_d_acceptances():
    d = 22
    lo, hi, st = _box(d)
    cfg = AnnealConfig(nover=2, nlimit=1, min_temperature_ratio=1e-3)
    res = Annealer(lambda p: np.zeros(len(p)), lo, hi, st, cfg).run(np.zeros(d))
    # dE = 0 is always accepted: each step stops after the first acceptance beyond nlimit * D = 22.
    assert all(s.accepted == 23 and s.evaluations == 23 for s in res.steps)
    # Never converges by acceptances; ends when T < 1e-3 T0, i.e. after the step at T0 * 0.9^66.
    assert not res.converged
    assert res.temperature_steps == math.ceil(math.log(1e-3) / math.log(0.9)) + 1
    temps = np.array([s.temperature for s in res.steps])
    np.testing.assert_allclose(temps[1:] / temps[:-1], 0.9)


def test_step_tests_at_most_nover_d_and_stop_below_fifth_of_nlimit_d():
    d = 22
    lo, hi, st = _box(d)
    # A sharp bowl at a tiny temperature: almost nothing worse is accepted.
    cfg = AnnealConfig(nover=5, nlimit=2, start_temperature=1e-9, random_move_probability=0.0)
    res = Annealer(lambda p: (p**2).sum(1), lo, hi, st, cfg).run(np.zeros(d))
    assert res.steps[0].evaluations == 5 * d  # full step: max tests per step
    assert res.steps[-1].accepted < 0.2 * 2 * d
    assert res.converged
    assert res.temperature_steps == len(res.steps)
    assert res.residual == 0.0


def test_accept_count_rule_uses_more_than():
    d = 10
    lo, hi, st = _box(d)
    cfg = AnnealConfig(nover=10, nlimit=2.5, min_temperature_ratio=0.5)
    res = Annealer(lambda p: np.zeros(len(p)), lo, hi, st, cfg).run(np.zeros(d))
    # more than 25 acceptances ends the step: 26
    assert res.steps[0].accepted == 26


def test_metropolis_acceptance_rate_matches_exp():
    # E = number of joints away from zero on a one-joint model: every move from 0 to a non-zero
    # value costs dE = 1 and every move back is free, so at temperature T the chain spends a
    # fraction exp(-1/T) / (1 + exp(-1/T)) of its time away from zero.
    lo, hi, st = np.array([-1.0]), np.array([1.0]), np.array([0.5])
    T = 1.0 / math.log(4.0)  # exp(-1/T) = 0.25

    def energy(p):
        return (np.abs(p[:, 0]) > 0.5).astype(float)

    cfg = AnnealConfig(
        nover=40000,
        nlimit=1e6,
        start_temperature=T,
        max_temperature_steps=1,
        random_move_probability=1.0,
    )
    res = Annealer(energy, lo, hi, st, cfg).run(np.zeros(1))
    # From a state with E = 0 half the uniform proposals cost 1 (accepted with 0.25), half are
    # free; from E = 1 half are free downhill moves: acceptance = 0.5 + 0.5 * 0.25 * P(E=0) ...
    # check the overall rate against the stationary value.
    p_away = 0.25 / 1.25
    expected = (1 - p_away) * (0.5 + 0.5 * 0.25) + p_away * 1.0
    rate = res.steps[0].accepted / res.steps[0].evaluations
    assert abs(rate - expected) < 0.02


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_batched_chain_identical_to_sequential(seed):
    d = 8
    lo, hi, st = _box(d)

    def rastrigin(p):
        return 10 * d + (p**2 - 10 * np.cos(2 * np.pi * p)).sum(1)

    results = []
    for batch in (1, 7, 64):
        cfg = AnnealConfig(nover=10, nlimit=2, seed=seed, max_batch=batch)
        results.append(Annealer(rastrigin, lo, hi, st, cfg).run(np.full(d, 3.0)))
    for r in results[1:]:
        assert r.evaluations == results[0].evaluations
        assert r.temperature_steps == results[0].temperature_steps
        np.testing.assert_array_equal(r.pose, results[0].pose)
        assert [t[0] for t in r.trace] == [t[0] for t in results[0].trace]
    assert results[2].computed_evaluations >= results[0].computed_evaluations


def test_seeded_runs_are_reproducible_and_seeds_differ():
    d = 6
    lo, hi, st = _box(d)
    f = lambda p: (p**2).sum(1) + np.sin(5 * p).sum(1)  # noqa: E731
    a = Annealer(f, lo, hi, st, AnnealConfig(seed=3)).run(np.ones(d))
    b = Annealer(f, lo, hi, st, AnnealConfig(seed=3)).run(np.ones(d))
    c = Annealer(f, lo, hi, st, AnnealConfig(seed=4)).run(np.ones(d))
    np.testing.assert_array_equal(a.pose, b.pose)
    assert a.evaluations == b.evaluations
    assert c.evaluations != a.evaluations or not np.array_equal(c.pose, a.pose)


def test_finds_global_minimum_of_rastrigin():
    # Rastrigin: ~10^d local minima, global minimum 0 at the origin; a local search from (4.5, ...)
    # stalls.
    d = 6
    lo, hi, st = _box(d, -5.12, 5.12)

    def rastrigin(p):
        return 10 * d + (p**2 - 10 * np.cos(2 * np.pi * p)).sum(1)

    found = 0
    for seed in range(5):
        cfg = AnnealConfig(nover=100, nlimit=10, seed=seed, step_scale=2.0)
        res = Annealer(rastrigin, lo, hi, st, cfg).run(np.full(d, 4.5))
        assert res.residual <= rastrigin(np.full((1, d), 4.5))[0]
        found += bool(np.all(np.abs(res.pose) < 0.1) and res.residual < 0.5)
    assert found >= 4


def test_trace_is_monotone_and_ends_at_result():
    d = 6
    lo, hi, st = _box(d)
    res = Annealer(lambda p: (p**2).sum(1), lo, hi, st, AnnealConfig()).run(np.full(d, 2.0))
    ev, r, poses = res.trace_arrays()
    assert np.all(np.diff(ev) > 0) and np.all(np.diff(r) < 0)
    assert r[-1] == res.residual and ev[-1] <= res.evaluations
    np.testing.assert_array_equal(poses[-1], res.pose)


@pytest.mark.parametrize(
    'field,value', [('nover', 0), ('cooling', 1.0), ('nlimit', -1), ('start_temperature', 0)]
)
def test_bad_config_names_the_parameter(field, value):
    with pytest.raises(ValueError, match=field):
        AnnealConfig(**{field: value}).validate()


def test_lockstep_chains_equal_separate_runs():
    d = 8
    lo, hi, st = _box(d)
    f = lambda p: (p**2).sum(1) + 3 * np.sin(3 * p).sum(1)  # noqa: E731
    an = Annealer(f, lo, hi, st, AnnealConfig(nover=5, nlimit=2))
    starts = [np.full(d, 2.0), np.full(d, -3.0), np.zeros(d)]
    together = an.run_many(starts, seeds=[5, 6, 7])
    for s, seed, r in zip(starts, [5, 6, 7], together):
        alone = Annealer(f, lo, hi, st, AnnealConfig(nover=5, nlimit=2, seed=seed)).run(s)
        np.testing.assert_array_equal(alone.pose, r.pose)
        assert (
            alone.evaluations == r.evaluations and alone.temperature_steps == r.temperature_steps
        )
