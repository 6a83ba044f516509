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
The edge refinement: Eq. 1 plus ``edge_weight`` times the edge term, after the search.

The search (single mode's chains or tracking's) minimises Eq. 1 alone, exactly as without edges.
When ``edge_weight`` > 0 and the set comes with edge maps (:mod:`silpose_ros.core.edge_cue`),
its result is refined on ``E = residual + edge_weight * edge`` in two stages, each of batches
through the silhouette evaluator and :class:`~silpose_ros.core.edge_cue.EdgeTerm`:

1. **Arm grid.** Each arm in turn (left, then right, the rest of the body held) tries every
   combination of :data:`ARM_GRID` (shoulder pitch x roll x yaw x elbow, 600 poses) and keeps the
   best, if it lowers E. An arm misplaced in front of the trunk is a coordinated change of all
   four joints, which single-joint moves do not find.
2. **Coordinate descent** over the limb joints: every round tries each of :data:`LIMB_JOINTS`
   moved by each of :data:`STEPS` (both signs, clipped to the joint's limits) in one batch, keeps
   the single best move if it lowers E, and stops when none does or after ``rounds``.

All evaluations count in the estimate's totals.
"""

import dataclasses
import itertools

import numpy as np
from silpose_ros.core.edge_cue import EdgeTerm

# The joints the refinement moves: arms (what silhouettes cannot place in front of the trunk),
# then legs.
LIMB_JOINTS = (
    'left_shoulder_pitch', 'left_shoulder_roll', 'left_shoulder_yaw', 'left_elbow',
    'right_shoulder_pitch', 'right_shoulder_roll', 'right_shoulder_yaw', 'right_elbow',
    'left_hip_pitch', 'left_hip_roll', 'left_knee', 'right_hip_pitch', 'right_hip_roll',
    'right_knee',
)
STEPS = (0.6, 0.3, 0.15, 0.05)  # rad
ROUNDS = 25
# rad: shoulder pitch, roll, yaw, elbow (clipped to the avatar's limits)
ARM_GRID = ((-0.8, -0.2, 0.4, 1.0, 1.6, 2.2, 2.8, 3.0), (-0.2, 0.4, 1.0, 1.6, 2.4),
            (-0.9, 0.0, 0.9), (0.0, 0.6, 1.2, 1.8, 2.4))
ARMS = (('left_shoulder_pitch', 'left_shoulder_roll', 'left_shoulder_yaw', 'left_elbow'),
        ('right_shoulder_pitch', 'right_shoulder_roll', 'right_shoulder_yaw', 'right_elbow'))


def energy(evaluator, term: EdgeTerm, poses: np.ndarray, weight: float):
    """Return (E, residual) (N,) of poses: Eq. 1 plus ``weight`` times the edge term."""
    res = evaluator.evaluate(poses)
    return res + weight * term(poses), res


def refine(evaluator, model, pose: np.ndarray, maps, weight: float, rounds: int = ROUNDS,
           steps=STEPS):
    """
    Return (pose, residual, evaluations) after the edge refinement of ``pose``.

    ``maps``: one edge distance map per evaluator camera (float [0, 1] or mono8).
    """
    dist = EdgeTerm(evaluator, maps)
    joints = [model.joint_names.index(n) for n in LIMB_JOINTS if n in model.joint_names]
    lower, upper = np.asarray(model.lower, float), np.asarray(model.upper, float)
    deltas = np.array([s * sign for s in steps for sign in (1.0, -1.0)])
    q = np.asarray(pose, dtype=np.float64).copy()
    e, res = energy(evaluator, dist, q[None], weight)
    best_e, best_res = float(e[0]), float(res[0])
    evaluations = 1
    combos = np.array(list(itertools.product(*ARM_GRID)))
    for arm in ARMS:
        if not all(n in model.joint_names for n in arm):
            continue
        cols = [model.joint_names.index(n) for n in arm]
        cand = np.repeat(q[None], len(combos), axis=0)
        cand[:, cols] = np.clip(combos, lower[cols], upper[cols])
        e, res = energy(evaluator, dist, cand, weight)
        evaluations += len(cand)
        i = int(np.argmin(e))
        if e[i] < best_e - 1e-9:
            q, best_e, best_res = cand[i].copy(), float(e[i]), float(res[i])
    for _ in range(rounds):
        cand = np.repeat(q[None], len(joints) * len(deltas), axis=0)
        rows = np.arange(len(cand))
        cols = np.repeat(joints, len(deltas))
        cand[rows, cols] = np.clip(q[cols] + np.tile(deltas, len(joints)), lower[cols],
                                   upper[cols])
        e, res = energy(evaluator, dist, cand, weight)
        evaluations += len(cand)
        i = int(np.argmin(e))
        if not e[i] < best_e - 1e-9:
            break
        q, best_e, best_res = cand[i].copy(), float(e[i]), float(res[i])
    return q, best_res, evaluations


def refine_result(evaluator, model, result, maps, weight: float):
    """Return (the anneal result with the refined pose and its residual, evaluations spent)."""
    pose, residual, n = refine(evaluator, model, result.pose, maps, weight)
    return dataclasses.replace(result, pose=pose, residual=residual), n
