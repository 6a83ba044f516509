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
``process-video --write-images BAG``: the video frames as a camera bag, for ``silpose play``.

Every set the run reads goes to ``<camera>/image_raw`` (the nodes' ``image_topic``), stamped as in
the output, at the calibration size (after ``--fit-size``), so camera_sync sees what process-video
saw. A background learnt from separate videos is saved as ``BAG.background.npz`` (one stack per
camera), which camera_sync loads as its ``background_dir``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from silpose_ros.offline.settings import ProcessBagError


class ImageBag:
    """The camera bag ``--write-images`` writes while the run reads the videos."""

    def __init__(self, path: Path, rig, settings, args, inputs, out: Path, prog: str):
        from silpose_ros.bag import (
            BagError, BagWriter, COMPRESSED_TYPE, IMAGE_TYPE, make_qos, overlaps_input
        )

        self.path, self.rig, self.prog = path, rig, prog
        self.jpeg = args.image_format == 'jpeg'
        real = path.resolve()
        if real == out.resolve() or _within(real, out.resolve()) or _within(out.resolve(), real):
            raise ProcessBagError(f'--write-images {path} must lie beside OUTPUT {out}, not in it')
        for inp in inputs:
            if overlaps_input(real, Path(inp).resolve()):
                raise ProcessBagError(f'refusing to write --write-images {path}: it lies in the '
                                      f'input {inp}')
        self.npz = path.with_name(path.name + '.background.npz')
        overwrite = args.overwrite or args.resume
        if path.exists() and not overwrite:
            raise ProcessBagError(
                f'--write-images {path} exists already; pass --overwrite to replace it'
            )
        self.topics = []
        try:
            self.writer = BagWriter(path, args.storage or 'sqlite3', overwrite=overwrite,
                                    inputs=inputs)
        except BagError as exc:
            raise ProcessBagError(f'--write-images: {exc}') from None
        for cam in rig:
            topic = '/' + settings.image_topic.format(camera=cam.name).lstrip('/')
            topic += '/compressed' if self.jpeg else ''
            self.writer.add_topic(topic, COMPRESSED_TYPE if self.jpeg else IMAGE_TYPE,
                                  qos=[make_qos(reliable=True, depth=10)])
            self.topics.append(topic)
        self.sets = 0
        self.background_frames = 0

    def write(self, s) -> None:
        from silpose_ros.bag import compressed_image_msg, image_msg

        for cam, topic, item in zip(self.rig, self.topics, s.items):
            if item is None:  # its video has ended: no image, as in a recording without it
                continue
            img = item[1]
            msg = (compressed_image_msg(img, s.stamp, cam.frame_id) if self.jpeg
                   else image_msg(img, s.stamp, cam.frame_id))
            self.writer.write(topic, s.stamp, msg)
        self.sets += 1

    def tap(self, reader):
        """Return ``reader`` with every set it hands out also written to the bag."""
        return _Tap(reader, self)

    def write_background(self, videos, fps: float, n: int) -> None:
        from silpose_ros.offline.video_reader import VideoSetReader

        stacks = [[] for _ in videos]
        for s in VideoSetReader(videos, fps, 0, limit=n).sets():
            for lst, (_, img) in zip(stacks, s.items):
                lst.append(img)
        tmp = self.npz.with_name(self.npz.name + '.partial.npz')
        np.savez_compressed(tmp, **{v.camera: np.stack(st) for v, st in zip(videos, stacks)})
        tmp.replace(self.npz)
        self.background_frames = len(stacks[0])

    def close(self) -> None:
        self.writer.close()
        print(f'{self.prog}: wrote {self.sets} image sets to {self.path}'
              + (f' and {self.background_frames} background frames per camera to {self.npz} '
                 f'(camera_sync: -p background_dir:={self.npz})' if self.background_frames
                 else ''))

    def describe(self) -> dict:
        return {'path': str(self.path), 'sets': self.sets, 'topics': self.topics,
                'background_npz': str(self.npz) if self.background_frames else None}


class _Tap:
    """A reader whose sets are also written to the image bag."""

    def __init__(self, reader, images: ImageBag):
        self.reader, self.images = reader, images

    def sets(self):
        for s in self.reader.sets():
            self.images.write(s)
            yield s

    def __getattr__(self, name):
        return getattr(self.reader, name)


def _within(a: Path, b: Path) -> bool:
    return a == b or b in a.parents
