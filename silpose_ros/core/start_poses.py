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
The start-pose search of :class:`~silpose_ros.core.estimator.PoseEstimator`.

Prototype stances ranked on coarse silhouettes, then the posture search (block coordinate
descent over the root's offset, the trunk, each arm and each leg); the module doc of
:mod:`silpose_ros.core.estimator` describes where they come in.
"""

from __future__ import annotations

import itertools

import numpy as np
from silpose_ros.core.cameras import downscale_mask
from silpose_ros.core.evaluator import SilhouetteEvaluator
from silpose_ros.core.evaluator_kernels import forward_centers, model_arrays
from silpose_ros.core.poses import on_floor


# Prototype stances for the start-pose search: every combination of a few arm, leg and trunk
# postures (joint values on top of the model's default pose). Each costs one evaluation per heading
# candidate.
_ARMS = {
    'down': {},
    'out': {'left_shoulder_roll': 1.5, 'right_shoulder_roll': 1.5},
    'forward': {'left_shoulder_pitch': 1.5, 'right_shoulder_pitch': 1.5},
    'left_reach': {'left_shoulder_pitch': 1.6, 'left_elbow': 0.3},
    'right_reach': {'right_shoulder_pitch': 1.6, 'right_elbow': 0.3},
    'up': {'left_shoulder_pitch': 2.6, 'right_shoulder_pitch': 2.6},
}
_LEGS = {
    'stand': {},
    'left_stride': {'left_hip_pitch': 0.45, 'right_hip_pitch': -0.25, 'right_knee': 0.4},
    'right_stride': {'right_hip_pitch': 0.45, 'left_hip_pitch': -0.25, 'left_knee': 0.4},
    'crouch': {'left_hip_pitch': 1.2, 'right_hip_pitch': 1.2, 'left_knee': 1.6, 'right_knee': 1.6},
    'left_lift': {'left_hip_pitch': 0.9, 'left_knee': 1.2},
    'right_lift': {'right_hip_pitch': 0.9, 'right_knee': 1.2},
}
_TRUNK = {'upright': {}, 'bent': {'spine_pitch': 0.7}}
PROTOTYPES = {
    f'{a}/{lg}/{t}': {**av, **lv, **tv}
    for a, av in _ARMS.items()
    for lg, lv in _LEGS.items()
    for t, tv in _TRUNK.items()
}

# Posture search after the prototypes: each group's joints take every combination of these values
# in turn, the rest of the body held, and the best is kept (block coordinate descent). Arms and
# legs move independently here, which the symmetric prototypes cannot, and the root's offsets
# correct the centroid, which lies off the pelvis whenever the trunk bends or the arms reach out.
_ROOT_OFFSETS = (-0.16, -0.08, 0.0, 0.08, 0.16)  # metres, in x and in y
_ARM_VALUES = {
    'shoulder_pitch': (-0.5, 0.0, 0.8, 1.5, 2.4),
    'shoulder_roll': (0.15, 0.8, 1.5),
    'elbow': (0.2, 1.2, 2.0),
}
_LEG_VALUES = {'hip_pitch': (-0.3, 0.0, 0.5, 1.1), 'knee': (0.1, 0.8, 1.6)}
_TRUNK_VALUES = {'spine_pitch': (0.0, 0.3, 0.6, 0.9)}
POSTURE_SWEEPS = 2


def _grid(values: dict, prefix: str = '') -> tuple[list[str], np.ndarray]:
    names = [prefix + k for k in values]
    return names, np.array(list(itertools.product(*values.values())), dtype=float)


# group -> (joint names, (options, joints) values); legs move the root height (feet on floor)
POSTURE_GROUPS = {
    'trunk': _grid(_TRUNK_VALUES),
    'left_arm': _grid(_ARM_VALUES, 'left_'),
    'right_arm': _grid(_ARM_VALUES, 'right_'),
    'left_leg': _grid(_LEG_VALUES, 'left_'),
    'right_leg': _grid(_LEG_VALUES, 'right_'),
}

START_RESOLUTION = (80, 60)


class StartPoses:
    """
    The start-pose search, a part of :class:`~silpose_ros.core.estimator.PoseEstimator`.

    Uses the estimator's ``model``, ``rig``, ``config``, ``evaluator``, ``locate`` and its
    ``_prototypes``, ``_coarse``, ``_groups`` and ``_fk``.
    """

    def _start_evaluator(self, silhouettes):
        """
        Rank start candidates at a coarse resolution.

        a prototype never matches thin limbs, and at fine resolutions the ranking then hangs on a
        few pixels of the trunk; coarse silhouettes rank by gross shape.
        """
        w, h = START_RESOLUTION
        if self.config.resolution[0] <= w:
            return self.evaluator
        if self._coarse is None:
            self._coarse = SilhouetteEvaluator(self.rig.at_resolution((w, h)), self.model)
        self._coarse.set_observation([downscale_mask(s, w, h) for s in silhouettes])
        return self._coarse

    def start_poses(self, silhouettes, count: int | None = None) -> tuple[np.ndarray, int]:
        """
        Return start poses derived from the silhouettes alone, best first.

        And the evaluations they cost.
        """
        m = self.model
        count = self.config.restarts if count is None else count
        centre = self.locate(silhouettes)
        protos = self._prototypes
        n = self.config.heading_candidates
        headings = -np.pi + 2 * np.pi * (np.arange(n) + 0.5) / n
        cands = np.repeat(protos, n, axis=0)
        cands[:, m.index('root_x')], cands[:, m.index('root_y')] = centre[0], centre[1]
        cands[:, m.index('root_yaw')] = np.tile(headings, len(protos))
        cands = m.clip(cands)
        res = self._start_evaluator(silhouettes).evaluate(cands).reshape(len(protos), n)
        # One start per heading (its best prototype), so that chains explore distinct headings: a
        # silhouette barely tells front from back, and a chain rarely turns a person round by
        # itself.
        best_proto = np.argmin(res, axis=0)
        per_heading = cands.reshape(len(protos), n, -1)[best_proto, np.arange(n)]
        order = np.argsort(res[best_proto, np.arange(n)], kind='stable')
        starts, res_starts, spent = self.refine_posture(
            per_heading[order[:count]], self._start_evaluator(silhouettes)
        )
        order = np.argsort(res_starts, kind='stable')
        return starts[order], len(cands) + spent

    def refine_posture(self, poses: np.ndarray, evaluator) -> tuple[np.ndarray, np.ndarray, int]:
        """
        Block coordinate descent over ``POSTURE_GROUPS`` and the root's offsets, all poses at once.

        ``POSTURE_SWEEPS`` times, each group tries all its options with the rest of the body held
        and keeps the best (the current values are among the candidates, so nothing gets worse).

        Returns (poses, residuals, evaluations).
        """
        m = self.model
        out = m.clip(np.array(poses, dtype=float))
        S = len(out)
        if self._groups is None:
            arrays = model_arrays(m)
            self._fk = lambda q: forward_centers(arrays, q)
            ix, iy = m.index('root_x'), m.index('root_y')
            offsets = np.zeros((len(_ROOT_OFFSETS) ** 2, m.dof))
            offsets[:, [ix, iy]] = list(itertools.product(_ROOT_OFFSETS, _ROOT_OFFSETS))
            self._groups = [(None, offsets, False)] + [
                (np.array([m.index(j) for j in names]), values, 'leg' in g)
                for g, (names, values) in POSTURE_GROUPS.items()
            ]
        spent = 0
        best = evaluator.evaluate(out)
        spent += S
        for _ in range(POSTURE_SWEEPS):
            for joints, values, feet in self._groups:
                G = len(values)
                cands = np.repeat(out[:, None], G + 1, axis=1)  # option G: unchanged
                if joints is None:
                    cands[:, :G] += values[None]
                else:
                    cands[:, :G, joints] = values[None]
                # the changed options only: "unchanged" must stay the very pose, off the floor or
                # not
                if feet:
                    cands[:, :G] = on_floor(m, cands[:, :G].reshape(S * G, -1), self._fk).reshape(
                        S, G, -1
                    )
                cands = m.clip(cands.reshape(S * (G + 1), -1))
                r = evaluator.evaluate(cands).reshape(S, G + 1)
                spent += S * (G + 1)
                pick = np.argmin(r, axis=1)
                out = cands.reshape(S, G + 1, -1)[np.arange(S), pick]
                best = r[np.arange(S), pick]
        return out, best, spent
