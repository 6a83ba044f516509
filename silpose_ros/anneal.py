"""Simulated annealing with the paper's schedule, evaluated in speculative batches. No ROS here.

The schedule (paper section 3.1, DESIGN.md "Schedule"):
- the temperature falls by ``cooling`` (0.9) per temperature step;
- a step evaluates at most ``nover * D`` poses (D = degrees of freedom, 22 for the default avatar);
- a step ends early once more than ``nlimit * D`` moves were accepted;
- the run ends after a step with fewer than ``0.2 * nlimit * D`` acceptances (convergence), or once the
  temperature is effectively zero (below ``min_temperature_ratio`` times the start temperature), which is how the
  paper's nover = 50 rows end.
Acceptance is Metropolis: a worse move (dE > 0) is accepted with probability exp(-dE / T); Boltzmann's k is folded
into T. The best state ever evaluated is kept and returned.

The generator (paper: "either sets one of the joints to a random value or slightly changes one of the joint
rotations"): pick one joint uniformly; with probability ``random_move_probability`` set it to a uniform value
within its limits, otherwise add a normal change of standard deviation ``step_j * step_scale * s(T)`` where
``step_j`` is the joint's typical step from the model file and ``s(T) = max(min_step_factor, sqrt(T / T0))``, so
moves get finer as the system cools. Values are clipped to the joint limits.

Start temperature (the paper gives none): unless given, T0 is chosen so that a worse move of average size is
accepted with probability ``initial_acceptance`` (0.8) at the start pose: T0 = -mean(dE | dE > 0) / ln(0.8),
with dE measured on ``2 * D`` generator moves from the start pose. Those probe evaluations count in the totals.

Speculative batches (DESIGN.md): K proposals are drawn from the current state and evaluated together; the first
accepted one is taken and the rest discarded. Every proposal consumes the next entry of one seeded random stream
and is built from the state at the moment it would have been drawn sequentially, so the chain — every accepted
move, the result, the evaluation counts — is identical to plain one-at-a-time annealing whatever K is; only the
number of evaluations actually computed (``computed_evaluations``) grows.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np


@dataclass
class AnnealConfig:
    nover: float = 10.0
    nlimit: float = 5.0
    cooling: float = 0.9
    start_temperature: float | None = None  # None: the automatic rule above
    initial_acceptance: float = 0.8
    random_move_probability: float = 0.1
    step_scale: float = 1.0
    min_step_factor: float = 0.1
    min_temperature_ratio: float = 1e-3
    max_temperature_steps: int = 500
    seed: int = 0
    max_batch: int = 64  # 1 = plain sequential evaluation

    def validate(self) -> "AnnealConfig":
        checks = [
            ("nover", self.nover > 0, "> 0"), ("nlimit", self.nlimit > 0, "> 0"),
            ("cooling", 0 < self.cooling < 1, "in (0, 1)"),
            ("initial_acceptance", 0 < self.initial_acceptance < 1, "in (0, 1)"),
            ("random_move_probability", 0 <= self.random_move_probability <= 1, "in [0, 1]"),
            ("step_scale", self.step_scale > 0, "> 0"),
            ("min_step_factor", 0 < self.min_step_factor <= 1, "in (0, 1]"),
            ("min_temperature_ratio", 0 < self.min_temperature_ratio < 1, "in (0, 1)"),
            ("max_temperature_steps", self.max_temperature_steps >= 1, ">= 1"),
            ("max_batch", self.max_batch >= 1, ">= 1"),
        ]
        for name, ok, rule in checks:
            if not ok:
                raise ValueError(f"anneal parameter {name} must be {rule}, got {getattr(self, name)!r}")
        if self.start_temperature is not None and not self.start_temperature > 0:
            raise ValueError(f"anneal parameter start_temperature must be > 0 or automatic, "
                             f"got {self.start_temperature!r}")
        return self


@dataclass
class StepStats:
    temperature: float
    evaluations: int
    accepted: int
    best_residual: float


@dataclass
class AnnealResult:
    pose: np.ndarray
    residual: float
    evaluations: int  # evaluations of the sequential chain (what the paper counts), probes included
    computed_evaluations: int  # evaluations actually computed, speculative ones included
    temperature_steps: int
    start_temperature: float
    seconds: float
    converged: bool  # True: ended by the acceptance criterion; False: temperature reached ~0 or step cap
    steps: list[StepStats] = field(default_factory=list)
    # Every improvement of the best state: (evaluation index, residual, pose) — the data of the paper's Fig. 2.
    trace: list[tuple[int, float, np.ndarray]] = field(default_factory=list)

    def trace_arrays(self):
        if not self.trace:
            return np.zeros(0, int), np.zeros(0), np.zeros((0, self.pose.size))
        ev, res, poses = zip(*self.trace)
        return np.array(ev), np.array(res), np.stack(poses)


class _RandomStream:
    """One random tuple per proposal, consumed strictly in order, so batching cannot change the chain."""

    def __init__(self, seed: int, dof: int, chunk: int = 512):
        self._rng = np.random.Generator(np.random.Philox(seed))
        self._dof = dof
        self._chunk = chunk
        self._buf = np.empty((0, 5))

    def peek(self, k: int) -> np.ndarray:
        if len(self._buf) < k:
            n = max(self._chunk, k)
            fresh = np.empty((n, 5))
            fresh[:, 0] = self._rng.integers(0, self._dof, n)  # joint
            fresh[:, 1] = self._rng.random(n)  # random-value move?
            fresh[:, 2] = self._rng.random(n)  # uniform value within limits
            fresh[:, 3] = self._rng.standard_normal(n)  # small change
            fresh[:, 4] = self._rng.random(n)  # Metropolis draw
            self._buf = np.concatenate([self._buf, fresh])
        return self._buf[:k]

    def consume(self, k: int) -> None:
        self._buf = self._buf[k:]


class Annealer:
    """Minimise ``energy(poses (K, D)) -> (K,)`` over a box ``[lower, upper]`` with the paper's schedule."""

    def __init__(self, energy: Callable[[np.ndarray], np.ndarray], lower, upper, steps, config: AnnealConfig):
        self.energy = energy
        self.lower = np.asarray(lower, float)
        self.upper = np.asarray(upper, float)
        self.steps = np.asarray(steps, float)
        self.config = config.validate()
        self.dof = self.lower.size

    def _proposals(self, state, rnd, step_factor):
        k = len(rnd)
        props = np.repeat(state[None, :], k, axis=0)
        j = rnd[:, 0].astype(np.intp)
        rows = np.arange(k)
        lo, hi = self.lower[j], self.upper[j]
        random_move = rnd[:, 1] < self.config.random_move_probability
        small = state[j] + rnd[:, 3] * self.steps[j] * self.config.step_scale * step_factor
        props[rows, j] = np.clip(np.where(random_move, lo + rnd[:, 2] * (hi - lo), small), lo, hi)
        return props

    def _probe_temperature(self, state, e, stream):
        n = 2 * self.dof
        probes = self._proposals(state, stream.peek(n), 1.0)
        stream.consume(n)
        de = self.energy(probes) - e
        worse = de[de > 0]
        scale = float(worse.mean()) if worse.size else 1e-3
        return -scale / math.log(self.config.initial_acceptance), probes, de

    def auto_start_temperature(self, start) -> tuple[float, int]:
        """The automatic start temperature at ``start`` and the evaluations it took."""
        state = np.clip(np.asarray(start, float), self.lower, self.upper)
        e = float(self.energy(state[None, :])[0])
        T0, probes, _ = self._probe_temperature(state, e, _RandomStream(self.config.seed + 7919, self.dof))
        return T0, len(probes) + 1

    def run(self, start, start_temperature: float | None = None) -> AnnealResult:
        cfg = self.config
        t_start = time.perf_counter()
        D = self.dof
        state = np.clip(np.asarray(start, float), self.lower, self.upper)
        e = float(self.energy(state[None, :])[0])
        evaluations = computed = 1
        best, best_e = state.copy(), e
        trace = [(1, e, state.copy())]
        stream = _RandomStream(cfg.seed, D)

        T0 = start_temperature if start_temperature is not None else cfg.start_temperature
        if T0 is None:
            T0, probes, de = self._probe_temperature(state, e, stream)
            evaluations += len(probes)
            computed += len(probes)
            i = int(np.argmin(de))
            if de[i] < 0:  # a probe that improved is a state seen: the best-state rule keeps it
                best, best_e = probes[i].copy(), float(e + de[i])
                trace.append((evaluations, best_e, best.copy()))
        T0 = float(T0)

        max_tests = int(round(cfg.nover * D))
        accept_limit = cfg.nlimit * D
        stop_below = 0.2 * cfg.nlimit * D
        T = T0
        steps: list[StepStats] = []
        converged = False
        recent_rate = 0.5
        while True:
            step_factor = max(cfg.min_step_factor, math.sqrt(T / T0))
            tested = accepted = 0
            while tested < max_tests and accepted <= accept_limit:
                k = int(min(max_tests - tested, cfg.max_batch, max(1, round(1.0 / max(recent_rate, 1e-3)))))
                rnd = stream.peek(k)
                props = self._proposals(state, rnd, step_factor)
                energies = self.energy(props)
                computed += k
                de = energies - e
                with np.errstate(over="ignore"):
                    ok = (de <= 0) | (rnd[:, 4] < np.exp(-np.maximum(de, 0) / T))
                hit = np.flatnonzero(ok)
                used = int(hit[0]) + 1 if hit.size else k
                evaluations += used
                tested += used
                stream.consume(used)
                if hit.size:
                    # Rejected proposals were worse than the current state, so only the accepted one can beat
                    # the best state.
                    state, e = props[hit[0]].copy(), float(energies[hit[0]])
                    accepted += 1
                    if e < best_e:
                        best, best_e = state.copy(), e
                        trace.append((evaluations, e, state.copy()))
                recent_rate = 0.7 * recent_rate + 0.3 * ((1.0 if hit.size else 0.0) / used)
            steps.append(StepStats(T, tested, accepted, best_e))
            if accepted < stop_below:
                converged = True
                break
            if T < cfg.min_temperature_ratio * T0 or len(steps) >= cfg.max_temperature_steps:
                break
            T *= cfg.cooling
        return AnnealResult(best, best_e, evaluations, computed, len(steps), T0, time.perf_counter() - t_start,
                            converged, steps, trace)
