"""The annealing chain compiled with the silhouette energy: the paper's schedule without Python in the loop.

:class:`silpose_ros.anneal.Annealer` is the reference: generic energy, speculative batches, readable. For the
silhouette residual the per-proposal Python work (building a batch, calling the evaluator, bookkeeping) costs
more than evaluating the pose, so this module runs whole chains inside numba: proposal, forward kinematics,
span evaluation and the Metropolis decision in one compiled loop, several chains in parallel over numba's
threads. It consumes the very same random stream as the reference (``_RandomStream`` tuples in order) and
applies the same arithmetic in the same order, so a chain gives the same poses, residuals, evaluation counts and
trace as :meth:`Annealer.run` with the evaluator as energy (test/test_anneal_kernel.py holds them equal).
"""
from __future__ import annotations

import math
import time

import numpy as np
from numba import njit, prange

from .anneal import AnnealConfig, AnnealResult, StepStats, _RandomStream
from .evaluator import SilhouetteEvaluator, _residual, _scratch

MAX_TRACE = 8192


@njit(cache=True, nogil=True)
def _chain(start, rnd, lower, upper, steps, fpar, ipar, jint, jflt, plink, pflt, rad, cams, dims, pref, nr,
           best_out, stats, trace, counts, temps):
    """One chain. fpar = (p_random, step_scale, min_step_factor, cooling, min_ratio, initial_acceptance, T0 or
    <= 0 for automatic, accept_limit, stop_below); ipar = (max_tests, max_steps).
    counts out = (evaluations, steps, trace entries, converged, cursor); temps out = (T0,)."""
    D = start.shape[0]
    Rl, pl, cen, buf, fl, fr = _scratch(jint, plink, pref.shape[1])
    p_random, step_scale, min_step_factor, cooling, min_ratio, p0, T0, accept_limit, stop_below = (
        fpar[0], fpar[1], fpar[2], fpar[3], fpar[4], fpar[5], fpar[6], fpar[7], fpar[8])
    max_tests, max_steps = ipar[0], ipar[1]
    state = np.empty(D)
    for i in range(D):
        state[i] = min(max(start[i], lower[i]), upper[i])
    prop = state.copy()
    e = _residual(state, jint, jflt, plink, pflt, rad, cams, dims, pref, nr, Rl, pl, cen, buf, fl, fr)
    evaluations = 1
    best_e = e
    best_out[:] = state
    ntr = 0
    trace[0, 0] = 1
    trace[0, 1] = e
    trace[0, 2:] = state
    ntr = 1
    cursor = 0
    nrnd = rnd.shape[0]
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
            de[k] = _residual(prop, jint, jflt, plink, pflt, rad, cams, dims, pref, nr, Rl, pl, cen, buf, fl, fr) - e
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
    temps[0] = T0
    T = T0
    step_factor = 1.0
    nsteps = 0
    converged = 0
    while True:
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
            en = _residual(state, jint, jflt, plink, pflt, rad, cams, dims, pref, nr, Rl, pl, cen, buf, fl, fr)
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
            break
        if T < min_ratio * T0 or nsteps >= max_steps or cursor >= nrnd:
            break
        T *= cooling
        step_factor = max(min_step_factor, math.sqrt(T / T0))
    counts[0] = evaluations
    counts[1] = nsteps
    counts[2] = ntr
    counts[3] = converged
    counts[4] = cursor
    return best_e


@njit(cache=True, parallel=True, nogil=True)
def _chains(starts, rnds, lower, upper, steps, fpar, ipar, jint, jflt, plink, pflt, rad, cams, dims, pref, nr,
            best, stats, trace, counts, temps):
    for c in prange(starts.shape[0]):
        temps[c, 1] = _chain(starts[c], rnds[c], lower, upper, steps, fpar, ipar, jint, jflt, plink, pflt, rad, cams,
                             dims, pref, nr, best[c], stats[c], trace[c], counts[c], temps[c])


def step_cap(config: AnnealConfig) -> int:
    """The most temperature steps a run can take: the step cap, or where T falls below min_temperature_ratio."""
    by_temperature = math.ceil(math.log(config.min_temperature_ratio) / math.log(config.cooling)) + 1
    return int(min(config.max_temperature_steps, by_temperature))


def run_chains(evaluator: SilhouetteEvaluator, lower, upper, steps, config: AnnealConfig, starts, seeds=None,
               start_temperature: float | None = None) -> list[AnnealResult]:
    """Compiled twin of :meth:`Annealer.run_many` for the silhouette energy of ``evaluator``."""
    cfg = config.validate()
    starts = np.ascontiguousarray(np.atleast_2d(starts), dtype=np.float64)
    n, D = starts.shape
    seeds = [cfg.seed + i for i in range(n)] if seeds is None else list(seeds)
    obs = evaluator._obs
    if obs is None:
        raise RuntimeError("run_chains: call evaluator.set_observation(masks) first")
    max_tests = max(1, int(round(cfg.nover * D)))
    max_steps = step_cap(cfg)
    T0 = start_temperature if start_temperature is not None else cfg.start_temperature
    need = 2 * D + max_tests * max_steps
    t0 = time.perf_counter()
    rnds = np.empty((n, need, 5))
    for c, seed in enumerate(seeds):
        rnds[c] = _RandomStream(seed, D).peek(need)
        if T0 is None:
            rnds[c, :2 * D, 1] = 1.0
    fpar = np.array([cfg.random_move_probability, cfg.step_scale, cfg.min_step_factor, cfg.cooling,
                     cfg.min_temperature_ratio, cfg.initial_acceptance, -1.0 if T0 is None else float(T0),
                     cfg.nlimit * D, 0.2 * cfg.nlimit * D])
    ipar = np.array([max_tests, max_steps], dtype=np.int64)
    best = np.empty((n, D))
    stats = np.empty((n, max_steps, 4))
    trace = np.empty((n, MAX_TRACE, D + 2))
    counts = np.zeros((n, 5), dtype=np.int64)
    temps = np.empty((n, 2))  # T0, best residual
    m = evaluator._m
    args = (starts, rnds, np.asarray(lower, float), np.asarray(upper, float), np.asarray(steps, float), fpar, ipar,
            m["jint"], m["jflt"], m["plink"], m["pflt"], m["rad"], evaluator._cams, evaluator._dims, obs[0],
            obs[1], best, stats, trace, counts, temps)
    if n > 1:
        _chains(*args)
    else:
        temps[0, 1] = _chain(starts[0], rnds[0], *args[2:16], best[0], stats[0], trace[0], counts[0], temps[0])
    seconds = time.perf_counter() - t0
    results = []
    for c in range(n):
        ev, ns, ntr, conv = (int(v) for v in counts[c, :4])
        step_list = [StepStats(float(s[0]), int(s[1]), int(s[2]), float(s[3])) for s in stats[c, :ns]]
        tr = [(int(t[0]), float(t[1]), t[2:].copy()) for t in trace[c, :ntr]]
        results.append(AnnealResult(best[c].copy(), float(temps[c, 1]), ev, ev, ns, float(temps[c, 0]), seconds, bool(conv),
                                    step_list, tr))
    return results
