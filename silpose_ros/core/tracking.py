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
Tracking mode of :class:`~silpose_ros.core.estimator.PoseEstimator`.

Start from the previous estimate, check whether the result looks lost (a residual jump, an
implausible step, a limb without silhouette support, the periodic check), and search afresh when
it does. The previous pose with its limb pairs swapped is among the tracking start candidates.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from silpose_ros.core.evaluator_kernels import forward_centers, model_arrays

# The checks that start a fresh search, in the order they are made (an estimator's last_fresh)
TRIGGERS = ('residual', 'root_step', 'joint_step', 'limb_support', 'periodic')


class Tracking:
    """
    Tracking and its recovery checks, a part of :class:`~silpose_ros.core.estimator.PoseEstimator`.

    Uses the estimator's ``model``, ``rig``, ``config``, ``evaluator``, ``previous``, its
    tracking state and its ``refine_posture``, ``_annealer``, ``_run_chains`` and ``_search``.
    """

    def swapped(self, poses: np.ndarray, pair: str) -> np.ndarray:
        """
        Return poses with the joint values of one limb pair swapped left <-> right.

        ``pair`` is ``'arms'`` or ``'legs'``: each left joint takes its right twin's value and the
        other way round, the rest of the body held (the avatar's twins share their limits and sign
        conventions: a positive roll lifts either arm sideways). What a tracker gets wrong when
        the legs cross or the arms pass each other in a silhouette.
        """
        q = np.array(poses, dtype=float, copy=True)
        if self._pairs is None:
            names = self.model.joint_names
            pairs = {'arms': [], 'legs': []}
            for j, name in enumerate(names):
                twin = 'right_' + name[len('left_'):]
                if name.startswith('left_') and twin in names:
                    limb = 'legs' if ('hip' in name or 'knee' in name) else 'arms'
                    pairs[limb].append((j, self.model.index(twin)))
            self._pairs = {k: np.array(v) for k, v in pairs.items()}
        left, right = self._pairs[pair].T
        out = q.copy()
        out[..., left], out[..., right] = q[..., right], q[..., left]
        return self.model.clip(out)

    def limb_support(self, pose: np.ndarray, silhouettes) -> dict[str, float]:
        """
        Return, per limb, the share of its points that fall on a silhouette.

        Points along each part's axis of the limb (upper arm and forearm, thigh and shin),
        projected into every camera that sees them; 0 when no point lands on any silhouette (the
        limb is where the images show nobody).
        """
        if self._limbs is None:
            limbs = {}
            for i, p in enumerate(self.model.parts):
                side = p.link.split('_')[0]
                if side in ('left', 'right'):
                    kind = 'leg' if p.link.endswith(('thigh', 'shin')) else 'arm'
                    limbs.setdefault(f'{side}_{kind}', []).append(i)
            self._limbs = limbs
        arrays = model_arrays(self.model) if self._arrays is None else self._arrays
        self._arrays = arrays
        centres = forward_centers(arrays, pose[None])[0]  # (P, 2, 3)
        t = np.linspace(0.0, 1.0, 5)[:, None]
        out = {}
        for limb, parts in self._limbs.items():
            pts = np.concatenate([(1 - t) * centres[i, 0] + t * centres[i, 1] for i in parts])
            hit = seen = 0
            for cam, mask in zip(self.rig, silhouettes):
                uv, z = cam.project(pts)
                u, v = np.round(uv[:, 0]).astype(int), np.round(uv[:, 1]).astype(int)
                ok = (z > 0) & (u >= 0) & (v >= 0) & (u < mask.shape[1]) & (v < mask.shape[0])
                seen += int(ok.sum())
                hit += int(np.count_nonzero(mask[v[ok], u[ok]]))
            out[limb] = hit / seen if seen else 1.0
        return out

    def _failure(self, pose: np.ndarray, residual: float, silhouettes) -> tuple[str, str]:
        """
        Return the check a tracking result fails (``TRIGGERS``) and why; ('', '') if none.

        A residual jump against the recent frames, an implausible root or joint velocity, a limb
        without silhouette support, or the periodic check falling due.
        """
        cfg = self.config
        recent = [r for _, r in self._history]
        ref = None
        if cfg.recovery_reference == 'median' and recent:
            ref = float(np.median(recent))
        elif cfg.recovery_reference == 'search':
            ref = self._floor
        if cfg.recovery_residual_ratio > 0 and ref is not None:
            if residual > cfg.recovery_residual_ratio * ref:
                return 'residual', (f'residual {residual:.3f} > '
                                    f'{cfg.recovery_residual_ratio:g} x {ref:.3f}')
        prev = self._history[-1][0] if self._history else self.previous
        trigger, why = self._jump(pose, prev)
        if why:
            return trigger, why
        if cfg.recovery_min_limb_support > 0:
            support = self.limb_support(pose, silhouettes)
            worst = min(support, key=support.get)
            if support[worst] < cfg.recovery_min_limb_support:
                return 'limb_support', f'{worst} has {support[worst]:.0%} silhouette support'
        if cfg.recovery_interval > 0 and self._since_search + 1 >= cfg.recovery_interval:
            return 'periodic', f'periodic ({cfg.recovery_interval} frames)'
        return '', ''

    def _jump_size(self, pose: np.ndarray, prev: np.ndarray) -> float:
        """Return the largest root and joint step from the last pose, in units of its limit."""
        cfg = self.config
        m = self.model
        size = 0.0
        if cfg.recovery_max_root_step > 0:
            ix, iy, iz = m.index('root_x'), m.index('root_y'), m.index('root_z')
            step = float(np.linalg.norm(pose[[ix, iy, iz]] - prev[[ix, iy, iz]]))
            size = step / cfg.recovery_max_root_step
        if cfg.recovery_max_joint_step > 0:
            joints = np.array([not n.startswith('root_') or n == 'root_yaw'
                               for n in m.joint_names])
            step = float(np.abs(pose - prev)[joints].max())
            size = max(size, step / cfg.recovery_max_joint_step)
        return size

    def _jump(self, pose: np.ndarray, prev: np.ndarray) -> tuple[str, str]:
        """Return the step limit a pose passes from the last one, and how; ('', '') if none."""
        cfg = self.config
        m = self.model
        if cfg.recovery_max_root_step > 0:
            ix, iy, iz = m.index('root_x'), m.index('root_y'), m.index('root_z')
            step = float(np.linalg.norm(pose[[ix, iy, iz]] - prev[[ix, iy, iz]]))
            if step > cfg.recovery_max_root_step:
                return 'root_step', f'root moved {step:.2f} m'
        if cfg.recovery_max_joint_step > 0:
            joints = np.array([not n.startswith('root_') or n == 'root_yaw'
                               for n in m.joint_names])
            d = np.where(joints, np.abs(pose - prev), 0.0)
            j = int(np.argmax(d))
            if float(d[j]) > cfg.recovery_max_joint_step:
                return 'joint_step', f'{m.joint_names[j]} moved {float(d[j]):.2f} rad'
        return '', ''

    def _track(self, silhouettes):
        """
        Track from the previous estimate; search afresh when the result looks lost.

        Returns what :meth:`_search` returns.
        """
        cfg = self.config
        prev = self.previous.copy()
        anneal_cfg = replace(
            cfg.anneal, step_scale=cfg.anneal.step_scale * cfg.tracking_step_scale
        )
        # Chain 1 starts from the previous pose; chain 2 from the best of the previous pose and
        # (tracking_swap_check) its limb pairs swapped and it turned round, each after the posture
        # search (which also re-finds a limb the last frames lost). On two cores they run side by
        # side.
        cands = [prev]
        if cfg.tracking_velocity_prior > 0 and len(self._history) >= 2:
            # motion prior: the last frame's motion carried on (damped)
            velocity = prev - self._history[-2][0]
            cands.append(self.model.clip(prev + cfg.tracking_velocity_prior * velocity))
        if cfg.tracking_swap_check and not self.turned_round_problem:
            cands += [self.swapped(prev, 'arms'), self.swapped(prev, 'legs'),
                      self.model.turned_round(prev)]
        refined, res, extra = self.refine_posture(np.stack(cands), self.evaluator)
        best = int(np.argmin(res))
        starts = np.stack([prev, refined[best]])
        annealer = self._annealer(anneal_cfg)
        T0 = cfg.tracking_start_temperature
        if T0 is None:
            T0, n = annealer.auto_start_temperature(prev)
            extra += n
            T0 *= cfg.tracking_temperature_factor
        runs, runs_trial = self._run_chains(starts, anneal_cfg, T0, annealer)
        result = min(runs, key=lambda r: r.residual)
        start = prev
        computed_extra = extra + (  # the posture search and the temperature rule: computed
            sum(r.computed_evaluations for r in runs + runs_trial) - result.computed_evaluations
        )
        extra += sum(r.evaluations for r in runs + runs_trial) - result.evaluations
        trigger, why = self._failure(result.pose, result.residual, silhouettes)
        self._since_search += 1
        if why:
            self._since_search = 0
            # The last pose and the best of its candidates (limbs swapped, turned round, after
            # the posture search) are two more chains of the fresh search, at single mode's
            # temperature and steps: a fast turn or swing the tracking chains could not follow is
            # then found near the track, rather than only from the silhouettes, whose best fit may
            # face the other way. The second chain: 4.14 against 4.32 cm over two seeds on the
            # motion benchmark (fitted bodies, tracking), both seeds lower.
            fresh, f_start, f_extra, f_computed = self._search(
                silhouettes,
                restarts=min(cfg.recovery_restarts, cfg.heading_candidates) or None,
                also=np.stack([prev, refined[best]]),
            )
            self.recoveries += 1
            extra += fresh.evaluations + f_extra
            computed_extra += fresh.computed_evaluations + f_computed
            # A margin before the fresh result replaces the tracking one, twice that when the
            # fresh pose jumps from the last pose beyond the step limits and further than the
            # tracking result: a fresh search is single mode, with single mode's own rare
            # failures (a body turned round, legs crossed).
            margin = cfg.recovery_margin
            if self._jump_size(fresh.pose, prev) > max(1.0, self._jump_size(result.pose, prev)):
                margin *= 2
            won = fresh.residual < (1 - margin) * result.residual
            self.last_recovery = f'{why}; fresh search {"won" if won else "lost"}'
            self.last_fresh = (trigger, bool(won))
            if won:
                self.recovered += 1
                extra += result.evaluations - fresh.evaluations
                computed_extra += result.computed_evaluations - fresh.computed_evaluations
                result, start = fresh, f_start
        return result, start, extra, computed_extra
