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
Where the motion benchmark's error comes from (``silpose bench --motion --search-check``).

An estimate is off for one of two reasons: the search missed a pose that fits the silhouettes
better (a search failure), or the poses near the truth fit them worse than the estimate (the
avatar, the silhouettes or Eq. 1 cannot tell). Per frame, the avatar's pose nearest the true
keypoints is fitted (``anatomy.fit_pose_to_keypoints``, from the estimate), one tracking frame
is searched from it (recovery checks off), and its residual is set against the estimate's.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from silpose_ros.core import anatomy
from silpose_ros.core.estimator import PoseEstimator

# A from-truth residual this much below the estimate's counts as a search failure; below that
# the two are the same fit.
FAILURE_MARGIN = 0.01


class SearchCheck:
    """Per frame of one run: the estimate against a search started at the truth."""

    def __init__(self, estimator: PoseEstimator):
        cfg = replace(estimator.config, recovery_residual_ratio=0.0, recovery_max_root_step=0.0,
                      recovery_max_joint_step=0.0, recovery_min_limb_support=0.0,
                      recovery_interval=0, edge_weight=0.0)
        self.model = estimator.model
        self.local = PoseEstimator(estimator.rig, estimator.model, cfg, estimator.evaluator)
        self.frames: list[dict] = []

    def check(self, silhouettes, estimate, truth: np.ndarray) -> None:
        """Add one frame: ``estimate`` of ``silhouettes`` against the true keypoints (12, 3)."""
        m = self.model
        fitted = anatomy.fit_pose_to_keypoints(m, estimate.pose, truth)
        self.local.reset()
        self.local.previous = fitted
        local = self.local.estimate(silhouettes, mode='tracking')
        ev = self.local.evaluator  # the estimate's own, with these silhouettes observed
        r_est, r_fit = (float(r) for r in ev.evaluate(np.stack([estimate.pose, fitted])))

        def cm(pose):
            return 100.0 * np.linalg.norm(anatomy.avatar_keypoints(m, pose[None])[0] - truth,
                                          axis=-1)

        self.frames.append({'estimate_residual': r_est, 'truth_fit_residual': r_fit,
                            'from_truth_residual': float(local.residual),
                            'estimate_cm': cm(estimate.pose), 'truth_fit_cm': cm(fitted),
                            'from_truth_cm': cm(local.pose)})

    def summary(self) -> dict:
        """Return the run's figures (the row's ``search_check``)."""
        f = self.frames
        missed = [x['from_truth_residual'] < (1 - FAILURE_MARGIN) * x['estimate_residual']
                  for x in f]

        def mean(key):
            return float(np.mean([x[key] for x in f]))

        def per_keypoint(key):
            return dict(zip(anatomy.KEYPOINTS,
                            np.mean([x[key] for x in f], axis=0).round(2).tolist()))

        return {'frames': len(f), 'search_failures': int(sum(missed)),
                'estimate_cm': float(np.mean([x['estimate_cm'].mean() for x in f])),
                'truth_fit_cm': float(np.mean([x['truth_fit_cm'].mean() for x in f])),
                'from_truth_cm': float(np.mean([x['from_truth_cm'].mean() for x in f])),
                'estimate_cm_on_failures': float(np.mean(
                    [x['estimate_cm'].mean() for x, m in zip(f, missed) if m])) if any(missed)
                else None,
                **{k: mean(k) for k in ('estimate_residual', 'truth_fit_residual',
                                        'from_truth_residual')},
                'per_keypoint_cm': {k: per_keypoint(k)
                                    for k in ('estimate_cm', 'from_truth_cm', 'truth_fit_cm')}}


def format_search_table(doc) -> str:
    """Return the title and Markdown table of the rows' ``search_check`` ('' when none has one)."""
    rows = [r for r in doc['results'] if r.get('search_check')]
    if not rows:
        return ''
    out = ['Where the error comes from (--search-check, first seed): the mean error of the '
           'estimate, of a search from the pose nearest the true keypoints, and of that pose (the '
           'truth fit); a search failure is a frame where the search from truth ends '
           f'{FAILURE_MARGIN:.0%} or more below the residual of the estimate',
           '| clip | body | rig | mode | avatar | estimate | search from truth | truth fit | '
           'search failures | estimate on those frames | '
           'residual: estimate / from truth / truth fit |',
           '|---|---|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        s = r['search_check']
        on = s['estimate_cm_on_failures']
        out.append(f'| {r["clip"]} | {r["body"]} | {r["rig"]} | {r["mode"]} | {r["avatar"]} | '
                   f'{s["estimate_cm"]:.1f} cm | {s["from_truth_cm"]:.1f} cm | '
                   f'{s["truth_fit_cm"]:.1f} cm | {s["search_failures"]} of {s["frames"]} | '
                   f'{"-" if on is None else f"{on:.1f} cm"} | {s["estimate_residual"]:.3f} / '
                   f'{s["from_truth_residual"]:.3f} / {s["truth_fit_residual"]:.3f} |')
    return '\n'.join(out)
