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
The body fit's schedule, apart from the fit: the command-line helps read it without numba (~1 s).

:mod:`silpose_ros.core.body_fit` is the fit itself.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence


MIN_SETS = 5  # fewer sets with a person are refused: the least --sets / --fit-sets


@dataclass
class BodyFitConfig:
    """The fit's schedule."""

    rounds: int = 2  # coordinate-descent rounds over the shape, after the height scan
    step: float = 0.06  # the first step of a factor (halved every round)
    min_step: float = 0.01
    parameters: Sequence[str] | None = None  # the shape parameters fitted (default: all)
    height_range: float = 0.16  # the height scan covers +-this fraction of the start height
    height_step: float = 0.04  # the coarse scan's step, a fraction of the start height
    min_sets: int = MIN_SETS
    line_steps: int = 3  # further steps of a parameter in the direction that won, while they win

    def validate(self) -> 'BodyFitConfig':
        if self.rounds < 1:
            raise ValueError('rounds must be >= 1')
        if not 0 < self.min_step <= self.step:
            raise ValueError('steps must satisfy 0 < min_step <= step')
        if not 0 < self.height_step <= self.height_range < 1:
            raise ValueError('the height scan needs 0 < height_step <= height_range < 1')
        if self.min_sets < 1:
            raise ValueError('min_sets must be >= 1')
        return self
