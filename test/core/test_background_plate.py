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

"""The median plate, person-free frames and regions of interest (core/background_plate)."""

import numpy as np
import pytest
from silpose_ros.core import background_plate as bp


def _frames():
    rng = np.random.default_rng(0)
    room = rng.integers(0, 200, (40, 60, 3), dtype=np.uint8)
    frames = []
    for k in range(5):
        f = room.copy()
        f[10:20, 5 + 10 * k:15 + 10 * k] = 255  # a square that moves
        frames.append(f)
    return room, frames


def test_median_plate_loses_what_moves_and_frames_lose_the_person():
    room, frames = _frames()
    plate = bp.median_plate(frames)
    assert np.array_equal(plate, room)
    free, moved = bp.person_free_frames(frames, plate, grow=1)
    assert all(np.array_equal(f, room) for f in free)
    assert 0.04 < moved < 0.1
    with pytest.raises(ValueError):
        bp.median_plate(frames[:2])


def test_roi_keep_exclude_and_errors(tmp_path):
    p = tmp_path / 'roi.yaml'
    p.write_text('a:\n  keep:\n    - rect: [0, 0, 29, 39]\n  exclude:\n    - polygon: '
                 '[[0, 0], [9, 0], [9, 9], [0, 9]]\nb:\n  exclude:\n    - rect: [50, 0, 59, 39]\n')
    roi = bp.load_roi(p, ['a', 'b', 'c'])
    a, b = bp.roi_mask(roi['a'], 60, 40), bp.roi_mask(roi['b'], 60, 40)
    assert a[20, 20] and not a[20, 40] and not a[5, 5]
    assert b[20, 20] and not b[20, 55]
    room, frames = _frames()
    out = bp.apply_roi(frames[0], b, room)
    assert np.array_equal(out[:, 50:], room[:, 50:])
    assert np.array_equal(out[:, :50], frames[0][:, :50])
    for text, words in (('z:\n  keep: []\n', 'not in the rig'),
                        ('a:\n  keep:\n    - rect: [1, 2]\n', 'a.keep[0].rect'),
                        ('a:\n  keep:\n    - circle: 3\n', 'a.keep[0]'),
                        ('a: 3\n', 'expected keep')):
        p.write_text(text)
        with pytest.raises(bp.RoiError, match=words.replace('[', r'\[').replace(']', r'\]')):
            bp.load_roi(p, ['a'])
