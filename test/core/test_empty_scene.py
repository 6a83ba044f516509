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

"""The empty-scene check that guards background learning: motion, and the background in use."""

import numpy as np
from silpose_ros.core.empty_scene import moving_fraction, not_empty_reason


def _frames(n, person_at=None, seed=0, noise=3.0):
    rng = np.random.default_rng(seed)
    base = np.clip(120 + rng.normal(0, 20, (480, 640, 3)), 0, 255)
    out = []
    for k in range(n):
        f = np.clip(base + rng.normal(0, noise, base.shape), 0, 255)
        if person_at is not None:
            x = person_at(k)
            f[160:360, x:x + 60] = (240, 230, 220)
        out.append(f.astype(np.uint8))
    return out


def test_an_empty_noisy_room_does_not_move():
    assert moving_fraction(_frames(6, noise=4.0)) == 0.0
    assert not_empty_reason([_frames(6)], ['cam']) == ''


def test_a_person_walking_through_is_found_and_named():
    walking = _frames(6, person_at=lambda k: 100 + 40 * k)
    assert moving_fraction(walking) > 0.01
    reason = not_empty_reason([_frames(6), walking], ['cam_a', 'cam_b'])
    assert (
        reason.startswith('cam_b: ') and 'moves between frames' in reason and 'cam_a' not in reason
    )


def test_a_person_standing_still_is_found_against_the_background_in_use():
    still = _frames(6, person_at=lambda k: 300)
    assert moving_fraction(still) == 0.0  # motion alone cannot see them

    def previous(img):
        """Call foreground what is far from the room's grey, as a learnt background would."""
        return np.abs(img.astype(int) - 120).max(axis=-1) > 90

    reason = not_empty_reason([still], ['cam'], previous=[previous])
    assert 'differs from the background in use' in reason
    assert not_empty_reason([still], ['cam']) == ''  # with no background in use, nothing can tell
