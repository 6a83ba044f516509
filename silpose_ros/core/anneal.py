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
Simulated annealing with the paper's schedule, evaluated in speculative batches.

No ROS here.

The schedule (paper section 3.1, DESIGN.md "Schedule"):
- the temperature falls by ``cooling`` (0.9) per temperature step;
- a step evaluates at most ``nover * D`` poses (D = degrees of freedom, 22 for the default avatar);
- a step ends early once more than ``nlimit * D`` moves were accepted;
- the run ends after a step with fewer than ``0.2 * nlimit * D`` acceptances (convergence), or once
  the temperature is effectively zero (below ``min_temperature_ratio`` times the start
  temperature), which is how the paper's nover = 50 rows end.
Acceptance is Metropolis: a worse move (dE > 0) is accepted with probability exp(-dE / T);
Boltzmann's k is folded into T. The best state ever evaluated is kept and returned.

The generator (paper: "either sets one of the joints to a random value or slightly changes one of
the joint rotations"): pick one joint uniformly; with probability ``random_move_probability`` set
it to a uniform value within its limits, otherwise add a normal change of standard deviation
``step_j * step_scale * s(T)`` where ``step_j`` is the joint's typical step from the model file and
``s(T) = max(min_step_factor, sqrt(T / T0))``, so moves get finer as the system cools. Values are
clipped to the joint limits.

Start temperature (the paper gives none): unless given, T0 is chosen so that a worse move of
average size is accepted with probability ``initial_acceptance`` (0.5) at the start pose: T0 =
-median(dE | dE > 0) / ln(0.5), with dE measured on ``2 * D`` generator moves from the start pose.
Those probe evaluations count in the totals.

Speculative batches (DESIGN.md): K proposals are drawn from the current state and evaluated
together; the first accepted one is taken and the rest discarded. Every proposal consumes the next
entry of one seeded random stream and is built from the state at the moment it would have been
drawn sequentially, so the chain — every accepted move, the result, the evaluation counts — is
identical to plain one-at-a-time annealing whatever K is; only the number of evaluations actually
computed (``computed_evaluations``) grows.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import time
from typing import Callable

import numpy as np


@dataclass
class AnnealConfig:
    nover: float = 10.0
    nlimit: float = 5.0
    cooling: float = 0.9
    start_temperature: float | None = None  # None: the automatic rule above
    initial_acceptance: float = 0.5
    random_move_probability: float = 0.2
    step_scale: float = 1.0
    min_step_factor: float = 0.1
    min_temperature_ratio: float = 1e-3
    max_temperature_steps: int = 500
    seed: int = 0
    max_batch: int = 64  # 1 = plain sequential evaluation

    def validate(self) -> 'AnnealConfig':
        checks = [
            ('nover', self.nover > 0, '> 0'),
            ('nlimit', self.nlimit > 0, '> 0'),
            ('cooling', 0 < self.cooling < 1, 'in (0, 1)'),
            ('initial_acceptance', 0 < self.initial_acceptance < 1, 'in (0, 1)'),
            ('random_move_probability', 0 <= self.random_move_probability <= 1, 'in [0, 1]'),
            ('step_scale', self.step_scale > 0, '> 0'),
            ('min_step_factor', 0 < self.min_step_factor <= 1, 'in (0, 1]'),
            ('min_temperature_ratio', 0 < self.min_temperature_ratio < 1, 'in (0, 1)'),
            ('max_temperature_steps', self.max_temperature_steps >= 1, '>= 1'),
            ('max_batch', self.max_batch >= 1, '>= 1'),
        ]
        for name, ok, rule in checks:
            if not ok:
                raise ValueError(
                    f'anneal parameter {name} must be {rule}, got {getattr(self, name)!r}'
                )
        if self.start_temperature is not None and not self.start_temperature > 0:
            raise ValueError(
                f'anneal parameter start_temperature must be > 0 or automatic, '
                f'got {self.start_temperature!r}'
            )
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
    evaluations: (
        int  # evaluations of the sequential chain (what the paper counts), probes included
    )
    computed_evaluations: int  # evaluations actually computed, speculative ones included
    temperature_steps: int
    start_temperature: float
    seconds: float
    converged: (
        bool  # True: ended by the acceptance criterion; False: temperature reached ~0 or step cap
    )
    steps: list[StepStats] = field(default_factory=list)
    # Every improvement of the best state: (evaluation index, residual, pose) — the data of the
    # paper's Fig. 2.
    trace: list[tuple[int, float, np.ndarray]] = field(default_factory=list)

    def trace_arrays(self):
        if not self.trace:
            return np.zeros(0, int), np.zeros(0), np.zeros((0, self.pose.size))
        ev, res, poses = zip(*self.trace)
        return np.array(ev), np.array(res), np.stack(poses)


class _RandomStream:
    """
    One random tuple per proposal, consumed strictly in order.

    So batching cannot change the chain.
    """

    def __init__(self, seed: int, dof: int, chunk: int = 512):
        self._rng = np.random.Generator(np.random.Philox(seed))
        self._dof = dof
        self._chunk = chunk
        self._buf = np.empty((0, 5))

    def peek(self, k: int) -> np.ndarray:
        while len(self._buf) < k:
            self._grow()
        return self._buf[:k]

    def _grow(self) -> None:
        # Always whole chunks, so the stream's content does not depend on how it is read.
        n = self._chunk
        fresh = np.empty((n, 5))
        fresh[:, 0] = self._rng.integers(0, self._dof, n)  # joint
        fresh[:, 1] = self._rng.random(n)  # random-value move?
        fresh[:, 2] = self._rng.random(n)  # uniform value within limits
        fresh[:, 3] = self._rng.standard_normal(n)  # small change
        fresh[:, 4] = self._rng.random(n)  # Metropolis draw
        self._buf = np.concatenate([self._buf, fresh])

    def consume(self, k: int) -> None:
        self._buf = self._buf[k:]


class Annealer:
    """
    Minimise ``energy(poses (K, D)) -> (K,)`` over a box ``[lower, upper]``.

    The schedule is the paper's.
    """

    def __init__(
        self, energy: Callable[[np.ndarray], np.ndarray], lower, upper, steps, config: AnnealConfig
    ):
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

    def auto_start_temperature(self, start) -> tuple[float, int]:
        """Return the automatic start temperature at ``start`` and the evaluations it took."""
        chain = _Chain(self, np.asarray(start, float), self.config.seed + 7919)
        chain.begin(float(self.energy(chain.state[None, :])[0]))
        probes = chain.probes()
        chain.set_probe_energies(probes, self.energy(probes))
        return chain.T0, len(probes) + 1

    def run(self, start, start_temperature: float | None = None) -> AnnealResult:
        """One chain from ``start``."""
        return self.run_many([start], start_temperature=start_temperature)[0]

    def run_many(
        self, starts, seeds=None, start_temperature: float | None = None
    ) -> list[AnnealResult]:
        """
        Run independent chains, one per start pose, in lockstep.

        Their proposals share one energy call.

        Each chain is exactly the chain ``run`` would produce alone with its seed (default:
        config.seed + i).
        """
        seeds = (
            [self.config.seed + i for i in range(len(starts))] if seeds is None else list(seeds)
        )
        t0 = time.perf_counter()
        chains = [_Chain(self, np.asarray(s, float), seed) for s, seed in zip(starts, seeds)]
        e0 = self.energy(np.stack([c.state for c in chains]))
        T0 = start_temperature if start_temperature is not None else self.config.start_temperature
        for c, e in zip(chains, e0):
            c.begin(float(e))
        if T0 is None:
            probes = [c.probes() for c in chains]
            energies = self.energy(np.concatenate(probes))
            offsets = np.cumsum([0] + [len(p) for p in probes])
            for i, c in enumerate(chains):
                c.set_probe_energies(probes[i], energies[offsets[i]:offsets[i + 1]])
        else:
            for c in chains:
                c.set_temperature(float(T0))
        active = list(chains)
        while active:
            props = [c.propose() for c in active]
            energies = self.energy(np.concatenate(props))
            offsets = np.cumsum([0] + [len(p) for p in props])
            for i, c in enumerate(active):
                c.decide(props[i], energies[offsets[i]:offsets[i + 1]])
            active = [c for c in active if not c.done]
        seconds = time.perf_counter() - t0
        return [c.result(seconds) for c in chains]


class _Chain:
    """One Metropolis chain under the paper's schedule, driven proposal batch by proposal batch."""

    def __init__(self, annealer: Annealer, start: np.ndarray, seed: int):
        self.a = annealer
        self.cfg = annealer.config
        self.state = np.clip(start, annealer.lower, annealer.upper)
        self.stream = _RandomStream(seed, annealer.dof)
        D = annealer.dof
        self.max_tests = max(1, int(round(self.cfg.nover * D)))
        self.accept_limit = self.cfg.nlimit * D
        self.stop_below = 0.2 * self.cfg.nlimit * D
        self.steps: list[StepStats] = []
        self.done = False
        self.converged = False
        self.recent_rate = 0.5
        self.tested = self.accepted = 0

    def begin(self, e: float) -> None:
        self.e = e
        self.evaluations = self.computed = 1
        self.best, self.best_e = self.state.copy(), e
        self.trace = [(1, e, self.state.copy())]

    def probes(self) -> np.ndarray:
        n = 2 * self.a.dof
        rnd = self.stream.peek(n).copy()
        rnd[:, 1] = (
            # small changes only: a random-value move's dE says nothing about the local landscape
            1.0
        )
        self.stream.consume(n)
        return self.a._proposals(self.state, rnd, 1.0)

    def set_probe_energies(self, probes: np.ndarray, energies: np.ndarray) -> None:
        de = energies - self.e
        worse = de[de > 0]
        scale = float(np.median(worse)) if worse.size else 1e-3
        self.evaluations += len(probes)
        self.computed += len(probes)
        i = int(np.argmin(de))
        if de[i] < 0:  # a probe that improved is a state seen: the best-state rule keeps it
            self.best, self.best_e = probes[i].copy(), float(energies[i])
            self.trace.append((self.evaluations, self.best_e, self.best.copy()))
        self.set_temperature(-scale / math.log(self.cfg.initial_acceptance))

    def set_temperature(self, T0: float) -> None:
        self.T0 = self.T = T0
        self.step_factor = 1.0

    def propose(self) -> np.ndarray:
        k = int(
            min(
                self.max_tests - self.tested,
                self.cfg.max_batch,
                max(1, round(1.0 / max(self.recent_rate, 1e-3))),
            )
        )
        self._rnd = self.stream.peek(k)
        return self.a._proposals(self.state, self._rnd, self.step_factor)

    def decide(self, props: np.ndarray, energies: np.ndarray) -> None:
        k = len(props)
        self.computed += k
        de = energies - self.e
        with np.errstate(over='ignore'):
            ok = (de <= 0) | (self._rnd[:, 4] < np.exp(-np.maximum(de, 0) / self.T))
        hit = np.flatnonzero(ok)
        used = int(hit[0]) + 1 if hit.size else k
        self.evaluations += used
        self.tested += used
        self.stream.consume(used)
        if hit.size:
            # Rejected proposals were worse than the current state, so only the accepted one can
            # beat the best.
            self.state, self.e = props[hit[0]].copy(), float(energies[hit[0]])
            self.accepted += 1
            if self.e < self.best_e:
                self.best, self.best_e = self.state.copy(), self.e
                self.trace.append((self.evaluations, self.e, self.state.copy()))
        self.recent_rate = 0.7 * self.recent_rate + 0.3 * ((1.0 if hit.size else 0.0) / used)
        if self.tested >= self.max_tests or self.accepted > self.accept_limit:
            self._end_step()

    def _end_step(self) -> None:
        cfg = self.cfg
        self.steps.append(StepStats(self.T, self.tested, self.accepted, self.best_e))
        if self.accepted < self.stop_below:
            self.converged = self.done = True
        elif (
            self.T < cfg.min_temperature_ratio * self.T0
            or len(self.steps) >= cfg.max_temperature_steps
        ):
            self.done = True
        else:
            self.T *= cfg.cooling
            self.step_factor = max(cfg.min_step_factor, math.sqrt(self.T / self.T0))
        self.tested = self.accepted = 0

    def result(self, seconds: float) -> AnnealResult:
        return AnnealResult(
            self.best,
            self.best_e,
            self.evaluations,
            self.computed,
            len(self.steps),
            self.T0,
            seconds,
            self.converged,
            self.steps,
            self.trace,
        )
