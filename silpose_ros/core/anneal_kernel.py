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
The annealing chain compiled with the silhouette energy.

The paper's schedule without Python in the loop.

:class:`silpose_ros.core.anneal.Annealer` is the reference: generic energy, speculative batches,
readable. For the silhouette residual the per-proposal Python work (building a batch, calling the
evaluator, bookkeeping) costs more than evaluating the pose, so this module runs whole chains
inside numba: proposal, forward kinematics, span evaluation and the Metropolis decision in one
compiled loop, several chains in parallel over numba's threads. It consumes the very same random
stream as the reference (``_RandomStream`` tuples in order) and applies the same arithmetic in the
same order, so a chain gives the same poses, residuals, evaluation counts and trace as
:meth:`Annealer.run` with the evaluator as energy (test/test_anneal_kernel.py holds them equal).
"""

from __future__ import annotations

import math
import time

from numba import njit, prange
import numpy as np
from silpose_ros.core import evaluator_incremental as incr
from silpose_ros.core.anneal import _RandomStream, AnnealConfig, AnnealResult, StepStats
from silpose_ros.core.evaluator import SilhouetteEvaluator
from silpose_ros.core.evaluator_kernels import kernel_scratch, residual_kernel


MAX_TRACE = 8192

# Score proposals incrementally (evaluator_incremental: only the moved parts' rows again) unless a
# caller asks otherwise; the chains are the same bit for bit either way (test_anneal_kernel.py).
INCREMENTAL = True


# Per-chain state kept between calls, so a chain can be paused after some temperature steps and
# resumed exactly.
_F_E, _F_BEST, _F_T, _F_T0, _F_STEP = 0, 1, 2, 3, 4  # float state
_I_EVALS, _I_STEPS, _I_TRACE, _I_CONVERGED, _I_CURSOR, _I_PHASE = 0, 1, 2, 3, 4, 5  # int state
_FRESH, _RUNNING, _DONE = 0, 1, 2


@njit(cache=True, nogil=True)
def _advance(
    start,
    rnd,
    lower,
    upper,
    steps,
    fpar,
    ipar,
    pause_at,
    jint,
    jflt,
    plink,
    pflt,
    rad,
    cams,
    dims,
    pref,
    nr,
    state,
    best_out,
    stats,
    trace,
    fst,
    ist,
):
    """
    Run one chain until it ends or has done ``pause_at`` temperature steps.

    a later call resumes it where it stopped, so any sequence of calls gives the very chain of one
    uninterrupted call.

    fpar = (p_random, step_scale, min_step_factor, cooling, min_ratio, initial_acceptance, T0 or <=
    0 for automatic, accept_limit, stop_below); ipar = (max_tests, max_steps, incremental: 1 to
    score proposals with :mod:`~silpose_ros.core.evaluator_incremental`, 0 in full; the same
    numbers either way). ``state``,
    ``best_out``, ``stats``, ``trace``, ``fst`` (e, best e, T, T0, step factor) and ``ist``
    (evaluations, steps, trace entries, converged, cursor, phase) persist between calls.
    """
    if ist[_I_PHASE] == _DONE:
        return
    D = start.shape[0]
    Rl, pl, cen, buf, fl, fr = kernel_scratch(jint, plink, pref.shape[1])
    inc = ipar[2] != 0 and incr.supports(dims, plink)
    st = incr.scratch(jint, plink, cams.shape[0], pref.shape[1] if inc else 1)
    p_random, step_scale, min_step_factor, cooling, min_ratio, p0, T0, accept_limit, stop_below = (
        fpar[0],
        fpar[1],
        fpar[2],
        fpar[3],
        fpar[4],
        fpar[5],
        fpar[6],
        fpar[7],
        fpar[8],
    )
    max_tests, max_steps = ipar[0], ipar[1]
    nrnd = rnd.shape[0]
    if ist[_I_PHASE] == _FRESH:
        for i in range(D):
            state[i] = min(max(start[i], lower[i]), upper[i])
        prop = state.copy()
        if inc:
            e = incr.build(state, jint, jflt, plink, pflt, rad, cams, dims, pref, nr, st)
        else:
            e = residual_kernel(
                state, jint, jflt, plink, pflt, rad, cams, dims, pref, nr, Rl, pl, cen, buf, fl, fr
            )
        evaluations = 1
        best_e = e
        best_out[:] = state
        trace[0, 0] = 1
        trace[0, 1] = e
        trace[0, 2:] = state
        ntr = 1
        cursor = 0
        if T0 <= 0.0:
            n = 2 * D
            de = np.empty(n)
            probes = np.empty((n, D))
            for k in range(n):
                j = int(rnd[k, 0])
                prop[:] = state
                v = state[j] + rnd[k, 3] * steps[j] * step_scale * 1.0
                prop[j] = min(max(v, lower[j]), upper[j])
                probes[k] = prop
                if inc:
                    en = incr.score(
                        prop, j, jint, jflt, plink, pflt, rad, cams, dims, pref, nr, st
                    )
                else:
                    en = residual_kernel(
                        prop,
                        jint,
                        jflt,
                        plink,
                        pflt,
                        rad,
                        cams,
                        dims,
                        pref,
                        nr,
                        Rl,
                        pl,
                        cen,
                        buf,
                        fl,
                        fr,
                    )
                de[k] = en - e
            cursor = n
            npos = 0
            for k in range(n):
                if de[k] > 0:
                    npos += 1
            if npos > 0:
                worse = np.empty(npos)
                m = 0
                for k in range(n):
                    if de[k] > 0:
                        worse[m] = de[k]
                        m += 1
                scale = np.median(worse)
            else:
                scale = 1e-3
            evaluations += n
            kbest = int(np.argmin(de))
            if de[kbest] < 0:
                best_out[:] = probes[kbest]
                best_e = e + de[kbest]
                trace[ntr, 0] = evaluations
                trace[ntr, 1] = best_e
                trace[ntr, 2:] = probes[kbest]
                ntr += 1
            T0 = -scale / math.log(p0)
        T = T0
        step_factor = 1.0
        nsteps = 0
        converged = 0
    else:
        if inc:
            incr.build(state, jint, jflt, plink, pflt, rad, cams, dims, pref, nr, st)
        e, best_e, T, T0, step_factor = (
            fst[_F_E],
            fst[_F_BEST],
            fst[_F_T],
            fst[_F_T0],
            fst[_F_STEP],
        )
        evaluations, nsteps, ntr, converged, cursor = (
            ist[_I_EVALS],
            ist[_I_STEPS],
            ist[_I_TRACE],
            ist[_I_CONVERGED],
            ist[_I_CURSOR],
        )
    phase = _RUNNING
    while nsteps < pause_at:
        tested = 0
        accepted = 0
        while tested < max_tests and accepted <= accept_limit and cursor < nrnd:
            j = int(rnd[cursor, 0])
            lo = lower[j]
            hi = upper[j]
            if rnd[cursor, 1] < p_random:
                v = lo + rnd[cursor, 2] * (hi - lo)
            else:
                v = state[j] + rnd[cursor, 3] * steps[j] * step_scale * step_factor
            old = state[j]
            state[j] = min(max(v, lo), hi)
            if inc:
                en = incr.score(
                    state, j, jint, jflt, plink, pflt, rad, cams, dims, pref, nr, st
                )
            else:
                en = residual_kernel(
                    state, jint, jflt, plink, pflt, rad, cams, dims, pref, nr, Rl, pl, cen, buf,
                    fl, fr,
                )
            d = en - e
            ok = d <= 0.0
            if not ok:
                ok = rnd[cursor, 4] < math.exp(-max(d, 0.0) / T)
            cursor += 1
            evaluations += 1
            tested += 1
            if ok:
                e = en
                accepted += 1
                if inc:
                    incr.commit(j, st)
                if e < best_e:
                    best_e = e
                    best_out[:] = state
                    if ntr < trace.shape[0]:
                        trace[ntr, 0] = evaluations
                        trace[ntr, 1] = e
                        trace[ntr, 2:] = state
                        ntr += 1
            else:
                state[j] = old
        stats[nsteps, 0] = T
        stats[nsteps, 1] = tested
        stats[nsteps, 2] = accepted
        stats[nsteps, 3] = best_e
        nsteps += 1
        if accepted < stop_below:
            converged = 1
            phase = _DONE
            break
        if T < min_ratio * T0 or nsteps >= max_steps or cursor >= nrnd:
            phase = _DONE
            break
        T *= cooling
        step_factor = max(min_step_factor, math.sqrt(T / T0))
    fst[_F_E], fst[_F_BEST], fst[_F_T], fst[_F_T0], fst[_F_STEP] = e, best_e, T, T0, step_factor
    ist[_I_EVALS], ist[_I_STEPS], ist[_I_TRACE], ist[_I_CONVERGED], ist[_I_CURSOR] = (
        evaluations,
        nsteps,
        ntr,
        converged,
        cursor,
    )
    ist[_I_PHASE] = phase


@njit(cache=True, parallel=True, nogil=True)
def _advance_many(
    which,
    starts,
    rnds,
    lower,
    upper,
    steps,
    fpar,
    ipar,
    pause_at,
    jint,
    jflt,
    plink,
    pflt,
    rad,
    cams,
    dims,
    pref,
    nr,
    state,
    best,
    stats,
    trace,
    fst,
    ist,
):
    for i in prange(which.shape[0]):
        c = which[i]
        _advance(
            starts[c],
            rnds[c],
            lower,
            upper,
            steps,
            fpar,
            ipar,
            pause_at,
            jint,
            jflt,
            plink,
            pflt,
            rad,
            cams,
            dims,
            pref,
            nr,
            state[c],
            best[c],
            stats[c],
            trace[c],
            fst[c],
            ist[c],
        )


def step_cap(config: AnnealConfig) -> int:
    """
    Return the most temperature steps a run can take.

    The step cap, or where T falls below min_temperature_ratio.
    """
    by_temperature = (
        math.ceil(math.log(config.min_temperature_ratio) / math.log(config.cooling)) + 1
    )
    return int(min(config.max_temperature_steps, by_temperature))


# Memory the random streams of one frame's chains may take (each chain pre-draws every proposal it
# can make: 5 float64 per test, nover * DOF tests per step, up to step_cap steps).
STREAM_BUDGET_BYTES = 1 << 30


def stream_bytes(config: AnnealConfig, dof: int, chains: int) -> int:
    """Return the bytes the random streams of ``chains`` chains take for this schedule."""
    tests = max(1, int(round(config.nover * dof)))
    return int(chains) * (2 * dof + tests * step_cap(config)) * 5 * 8


class Chains:
    """
    Annealing chains of one silhouette energy, advanced together over numba's threads.

    Each chain is the compiled twin of :meth:`Annealer.run` with its own seed.

    They can be run in stages: ``advance(steps=k)`` runs every chain to its k-th temperature step,
    ``advance(chains=keep)`` runs the chosen ones on to their end. A chain run in stages is the
    very chain of one uninterrupted run (its random stream is consumed in order and its state
    kept), so pruning to the leaders after a few steps costs nothing for the leaders' repeat.
    """

    def __init__(
        self,
        evaluator: SilhouetteEvaluator,
        lower,
        upper,
        steps,
        config: AnnealConfig,
        starts,
        seeds=None,
        start_temperature: float | None = None,
        incremental: bool | None = None,
    ):
        cfg = config.validate()
        self.starts = np.ascontiguousarray(np.atleast_2d(starts), dtype=np.float64)
        n, D = self.starts.shape
        self.seeds = [cfg.seed + i for i in range(n)] if seeds is None else list(seeds)
        if len(self.seeds) != n:
            raise ValueError(f'{n} starts but {len(self.seeds)} seeds')
        if not evaluator.has_observation:
            raise RuntimeError('Chains: call evaluator.set_observation(masks) first')
        self._ev = evaluator
        self._bounds = (
            np.asarray(lower, float),
            np.asarray(upper, float),
            np.asarray(steps, float),
        )
        self._max_tests = max(1, int(round(cfg.nover * D)))
        self._max_steps = step_cap(cfg)
        self._auto_t0 = start_temperature is None and cfg.start_temperature is None
        T0 = start_temperature if start_temperature is not None else cfg.start_temperature
        self._fpar = np.array(
            [
                cfg.random_move_probability,
                cfg.step_scale,
                cfg.min_step_factor,
                cfg.cooling,
                cfg.min_temperature_ratio,
                cfg.initial_acceptance,
                -1.0 if T0 is None else float(T0),
                cfg.nlimit * D,
                0.2 * cfg.nlimit * D,
            ]
        )
        self.incremental = INCREMENTAL if incremental is None else bool(incremental)
        self._ipar = np.array(
            [self._max_tests, self._max_steps, int(self.incremental)], dtype=np.int64
        )
        self._streams = [_RandomStream(seed, D) for seed in self.seeds]
        self._rnds = np.empty((n, 2 * D + self._max_tests * self._max_steps, 5))
        self._filled = np.zeros(n, dtype=np.int64)
        self._state = np.empty((n, D))
        self._best = np.empty((n, D))
        self._stats = np.empty((n, self._max_steps, 4))
        self._trace = np.empty((n, MAX_TRACE, D + 2))
        self._fst = np.zeros((n, 5))
        self._ist = np.zeros((n, 6), dtype=np.int64)
        self._seconds = np.zeros(n)

    def __len__(self) -> int:
        return len(self.starts)

    def advance(self, steps: int | None = None, chains=None) -> 'Chains':
        """
        Run ``chains`` (indices; default all) on.

        Each runs until it has done ``steps`` temperature steps in all, or to its end
        (``steps=None``).

        Chains that have ended stay as they are.
        """
        n, D = self.starts.shape
        which = (
            np.arange(n, dtype=np.int64)
            if chains is None
            else np.asarray(chains, dtype=np.int64).ravel()
        )
        if which.size and (which.min() < 0 or which.max() >= n):
            raise IndexError(f'chain indices must be in 0..{n - 1}, got {which.tolist()}')
        pause = self._max_steps if steps is None else int(min(max(steps, 1), self._max_steps))
        rows = min(
            self._rnds.shape[1], 2 * D + self._max_tests * pause
        )  # the most a chain can consume by then
        for c in which:
            if self._filled[c] < rows:
                self._rnds[c, self._filled[c]:rows] = self._streams[c].peek(rows)[
                    self._filled[c]:
                ]
                if self._auto_t0 and self._filled[c] == 0:
                    self._rnds[c, : 2 * D, 1] = 1.0
                self._filled[c] = rows
        lower, upper, stp = self._bounds
        args = (
            self._rnds,
            lower,
            upper,
            stp,
            self._fpar,
            self._ipar,
            pause,
            *self._ev.kernel_arguments(),
        )
        t0 = time.perf_counter()
        if which.size > 1:
            _advance_many(
                which,
                self.starts,
                *args,
                self._state,
                self._best,
                self._stats,
                self._trace,
                self._fst,
                self._ist,
            )
        elif which.size == 1:
            c = int(which[0])
            _advance(
                self.starts[c],
                self._rnds[c],
                *args[1:],
                self._state[c],
                self._best[c],
                self._stats[c],
                self._trace[c],
                self._fst[c],
                self._ist[c],
            )
        self._seconds[which] += time.perf_counter() - t0
        return self

    def best_residuals(self) -> np.ndarray:
        """Return the lowest residual each chain has found so far (nan for a chain not started)."""
        return np.where(self._ist[:, _I_PHASE] == _FRESH, np.nan, self._fst[:, _F_BEST])

    def results(self, chains=None) -> list[AnnealResult]:
        """One :class:`AnnealResult` per chain (indices; default all), as far as each has run."""
        which = (
            range(len(self)) if chains is None else [int(c) for c in np.asarray(chains).ravel()]
        )
        out = []
        for c in which:
            if self._ist[c, _I_PHASE] == _FRESH:
                raise RuntimeError(f'chain {c} has not run yet')
            ev, ns, ntr, conv = (int(v) for v in self._ist[c, :4])
            step_list = [
                StepStats(float(s[0]), int(s[1]), int(s[2]), float(s[3]))
                for s in self._stats[c, :ns]
            ]
            tr = [(int(t[0]), float(t[1]), t[2:].copy()) for t in self._trace[c, :ntr]]
            out.append(
                AnnealResult(
                    self._best[c].copy(),
                    float(self._fst[c, _F_BEST]),
                    ev,
                    ev,
                    ns,
                    float(self._fst[c, _F_T0]),
                    float(self._seconds[c]),
                    bool(conv),
                    step_list,
                    tr,
                )
            )
        return out


def run_chains(
    evaluator: SilhouetteEvaluator,
    lower,
    upper,
    steps,
    config: AnnealConfig,
    starts,
    seeds=None,
    start_temperature: float | None = None,
    incremental: bool | None = None,
) -> list[AnnealResult]:
    """
    Compiled twin of :meth:`Annealer.run_many` for the silhouette energy of ``evaluator``.

    Every chain to its end in one go. ``incremental``: score proposals incrementally (None: the
    module's ``INCREMENTAL``); the results are the same either way.
    """
    return (
        Chains(
            evaluator, lower, upper, steps, config, starts, seeds, start_temperature, incremental
        )
        .advance()
        .results()
    )
