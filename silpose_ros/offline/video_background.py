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
``process-video --background-median`` and ``--roi``: footage without an empty-room plate.

``--background-median START:END[:STEP]`` takes every STEP-th set of START..END-1 of the recording,
in which the person moves, builds a per-camera plate as their temporal median
(:func:`silpose_ros.core.background_plate.median_plate`) and learns the kernel density model from
those frames with the person's pixels replaced by the plate's. Those sets are estimated as well:
they are not frames of an empty room. Where the person stays in one place in most of the frames
the plate holds the person there, and the silhouette misses it: the run says so.

``--roi FILE`` puts the plate (that one, or the median of the learnt background frames) outside
each camera's region of interest in every frame read, so bystanders there never make foreground.
"""

from __future__ import annotations

import numpy as np
from silpose_ros.offline.processor import ARRAY_ITEM
from silpose_ros.offline.settings import ProcessBagError


def parse_median(text: str) -> tuple[int, int, int]:
    """Return (START, END, STEP) of ``--background-median START:END[:STEP]`` (frame indices)."""
    try:
        vals = [int(v) for v in text.split(':')]
    except ValueError:
        vals = []
    if len(vals) == 2:
        vals.append(1)
    if len(vals) != 3:
        raise ProcessBagError(
            f'--background-median must look like START:END or START:END:STEP in frame indices, '
            f'got {text!r}')
    a, b, step = vals
    if step < 1 or a < 0 or len(range(a, b, step)) < 3:
        raise ProcessBagError(
            f'--background-median {text}: needs STEP >= 1, START >= 0 and at least 3 sets')
    return a, b, step


def load_masks(path, rig) -> list:
    """Return the ``--roi`` mask per rig camera (None where the whole image is kept)."""
    from silpose_ros.core.background_plate import load_roi, roi_mask, RoiError

    try:
        roi = load_roi(path, rig.names)
    except RoiError as exc:
        raise ProcessBagError(f'--roi: {exc}') from None
    return [roi_mask(roi[c.name], c.width, c.height) if c.name in roi else None for c in rig]


def plates_of(models, rig) -> list[np.ndarray]:
    """Return per camera the median of a learnt model's frames, at the camera's size."""
    import cv2

    out = []
    for m, cam in zip(models, rig):
        if m.frames is None:
            raise ProcessBagError(f'--roi: {cam.name}: the background in use keeps no frames')
        plate = np.median(m.frames, axis=0).round().astype(np.uint8)
        if plate.shape[:2] != (cam.height, cam.width):
            plate = cv2.resize(plate, (cam.width, cam.height), interpolation=cv2.INTER_LINEAR)
        out.append(plate)
    return out


class RoiReader:
    """A set reader whose frames have the plate outside each camera's region of interest."""

    def __init__(self, reader, masks, plates):
        self.reader, self.masks, self.plates = reader, masks, plates

    def __getattr__(self, name):
        return getattr(self.reader, name)

    def sets(self):
        from silpose_ros.core.background_plate import apply_roi

        for s in self.reader.sets():
            if s.items is not None:
                # an item None: a camera whose video ended, left out of a degraded set
                s.items = tuple(
                    it if it is None or m is None or it[0] != ARRAY_ITEM else
                    (it[0], apply_roi(it[1], m, p))
                    for it, m, p in zip(s.items, self.masks, self.plates))
            yield s


def learn_median(settings, rig, reader, rng, masks, learn):
    """
    Learn the background from the plate of sets ``rng`` = (START, END, STEP) of ``reader``.

    ``learn(sets, what)`` is the front end's learning (the empty-scene guard included), handed the
    person-free frames. Return (models, plates, note).
    """
    from silpose_ros.core.background_plate import median_plate, person_free_frames

    a, b, step = rng
    frames = [[] for _ in rig]
    for s in reader.sets():
        if s.index >= b:
            break
        if s.index < a or (s.index - a) % step or s.items is None:
            continue
        for lst, (_, img) in zip(frames, s.items):
            lst.append(np.asarray(img))
    if len(frames[0]) < 3:
        raise ProcessBagError(f'--background-median {a}:{b}:{step}: the recording gave '
                              f'{len(frames[0])} of those sets, need at least 3')
    plates, clean, parts = [], [], []
    for cam, lst, m in zip(rig, frames, masks):
        plate = median_plate(lst)
        if m is not None:
            lst = [np.where(m[..., None] if f.ndim == 3 else m, f, plate) for f in lst]
        free, moved = person_free_frames(lst, plate)
        plates.append(plate)
        clean.append(free)
        parts.append(f'{cam.name} {100 * moved:.1f} %')
    del frames

    class _Set:

        def __init__(self, k, items):
            self.index = self.stamp = k
            self.items = items

    def sets():
        for k in range(len(clean[0])):
            yield _Set(k, tuple((ARRAY_ITEM, c[k]) for c in clean))

    what = (f'the per-pixel median of sets {a}..{b - 1} step {step} of the recording, where the '
            f'person moves; pixels unlike it replaced: {", ".join(parts)}')
    models, _, note = learn(sets, what)
    return models, plates, note + ('; these sets are estimated too (not an empty room: where '
                                   'the person stays put, the plate holds the person)')
