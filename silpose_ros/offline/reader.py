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
A recording's camera images -> synchronised sets, with camera_sync's checks before synchronisation.

And the background learnt from the recording's first (empty) sets.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from silpose_ros.offline.settings import ProcessBagError, Settings


@dataclass
class CameraTopic:
    camera: str
    topic: str
    msgtype: str
    count: int


def find_camera_topics(bag, cameras, pattern: str) -> list[CameraTopic]:
    """
    Return the image topic of each camera.

    ``<pattern>`` (Image) or ``<pattern>/compressed`` (CompressedImage).
    """
    from silpose_ros.bag import COMPRESSED_TYPE, IMAGE_TYPE

    topics = bag.topics
    out, missing = [], []
    for cam in cameras:
        base = '/' + pattern.format(camera=cam).lstrip('/')
        wanted = ((base, IMAGE_TYPE), (base + '/compressed', COMPRESSED_TYPE))
        hit = next(((n, t) for n, t in wanted if n in topics and topics[n].msgtype == t), None)
        if hit is None:
            wrong = [f'{n} is {topics[n].msgtype}' for n, _ in wanted if n in topics]
            missing.append(
                f'{cam} (looked for {base} [Image] or {base}/compressed [CompressedImage]'
                + (f'; {", ".join(wrong)}' if wrong else '')
                + ')'
            )
            continue
        out.append(CameraTopic(cam, hit[0], hit[1], topics[hit[0]].count))
    if missing:
        have = '; '.join(f'{n} [{t.msgtype}, {t.count} msgs]' for n, t in topics.items()) or 'none'
        raise ProcessBagError(
            f'{bag.path}: no image topic for camera(s) {"; ".join(missing)}. Topics in the bag: '
            f'{have}'
        )
    return out


class SetReader:
    """
    Image messages of the camera topics -> synchronised sets.

    With camera_sync's pre-sync checks.
    """

    def __init__(
        self, bag, ctopics: list[CameraTopic], rig, slop: float, queue_size: int, keep: str
    ):
        from silpose_ros.pipeline.sets import ApproximateTimeSynchronizer

        self.bag, self.ctopics, self.rig = bag, ctopics, rig
        self.keep = keep  # 'bytes' (send to worker processes) or 'msg'
        self.by_topic = {ct.topic: i for i, ct in enumerate(ctopics)}
        self.sync = ApproximateTimeSynchronizer([ct.camera for ct in ctopics], queue_size, slop)
        n = len(ctopics)
        self.received = [0] * n
        self.undecodable = [0] * n
        self.wrong_size = [0] * n
        self.examples: dict[str, str] = {}
        self.read_error: str | None = None

    def sets(self, start_ns=None, stop_ns=None):
        from silpose_ros.bag import BagError, IMAGE_TYPE
        from silpose_ros.core.stamps import stamp_to_ns
        from silpose_ros.pipeline.silhouettes import header_problem, UNSUPPORTED_ENCODING

        it = self.bag.messages(
            [ct.topic for ct in self.ctopics], start_ns=start_ns, stop_ns=stop_ns
        )
        while True:
            try:
                m = next(it)
            except StopIteration:
                return
            except BagError as exc:
                # Everything before the damage is good and has been handed out; say where reading
                # stopped.
                self.read_error = str(exc)
                return
            i = self.by_topic[m.topic]
            cam = self.rig[i]
            self.received[i] += 1
            try:
                msg = self.bag.typestore.deserialize_cdr(m.data, m.msgtype)
            except Exception as exc:  # noqa: BLE001
                self.undecodable[i] += 1
                self.examples.setdefault(
                    'undecodable',
                    f'{m.topic} at log time {m.log_time_ns}: cannot deserialise ({exc})',
                )
                continue
            if m.msgtype == IMAGE_TYPE:
                problem = header_problem(cam, msg.width, msg.height, str(msg.encoding))
                if problem is not None:
                    cause, text = problem
                    counter = (
                        self.undecodable if cause == UNSUPPORTED_ENCODING else self.wrong_size
                    )
                    counter[i] += 1
                    key = 'undecodable' if cause == UNSUPPORTED_ENCODING else 'wrong_size'
                    self.examples.setdefault(key, f'{m.topic}: {text}')
                    continue
            stamp = stamp_to_ns(msg.header.stamp)
            item = (m.msgtype, m.data if self.keep == 'bytes' else msg)
            yield from self.sync.add(i, stamp, item)

    def counters(self) -> dict:
        st = self.sync.stats
        names = [ct.camera for ct in self.ctopics]
        return {
            'images_read': dict(zip(names, self.received)),
            'images_undecodable': dict(zip(names, self.undecodable)),
            'images_wrong_size': dict(zip(names, self.wrong_size)),
            'images_unsynchronised': {r: sum(v) for r, v in st.dropped.items() if sum(v)}
            | ({'left_over': sum(self.sync.queued())} if sum(self.sync.queued()) else {}),
        }


def learn_background(
    settings: Settings, bag, ctopics, rig, processor_for_decode
) -> tuple[list, set, str]:
    """(BackgroundModel per camera, stamps of the sets used, description)."""
    reader = SetReader(bag, ctopics, rig, settings.slop, settings.queue_size, keep='msg')
    limit = None
    if settings.background_range:
        a, b = settings.background_range
        lo, hi = bag.start_ns + int(a * 1e9), bag.start_ns + int(b * 1e9)
        what = f"the sets stamped {a:g}..{b:g} s after the bag's start"

        def sets():
            # Log times trail stamps by the transport delay; read a margin around the window and
            # select by stamp. A first image may be stamped a little before its log time, i.e.
            # before the bag "starts".
            for s in reader.sets(start_ns=max(0, lo - 2_000_000_000), stop_ns=hi + 2_000_000_000):
                rel = max(0, s.stamp - bag.start_ns)
                if rel < lo - bag.start_ns:
                    continue
                if rel > hi - bag.start_ns:
                    break
                yield s
    else:
        what = f'the first {settings.background_sets} synchronised sets'
        limit = settings.background_sets
        sets = reader.sets
    return learn_background_from(
        settings, rig, sets, processor_for_decode, what, limit, reader,
        f' (slop {settings.slop} s)',
    )


def learn_background_from(
    settings: Settings, rig, sets, decode, what: str, limit, reader, detail: str = ''
) -> tuple[list, set, str]:
    """
    Learn the background from ``sets()`` (at most ``limit``), or load ``--background-dir``.

    Return (BackgroundModel per camera, stamps of the sets used, description). ``reader`` gives
    the counters for the message when too few sets are usable; ``detail`` adds to it. Sets of a
    person are refused by camera_sync's empty-scene check unless ``--force-background``.
    """
    from silpose_ros.pipeline.silhouettes import SilhouetteStage

    # Learnt through the stage camera_sync uses, so background_scale applies to learning too.
    stage = SilhouetteStage(
        rig,
        settings.resolution,
        settings.background_params(),
        settings.background_scale,
        threads=settings.workers,
    )
    try:
        if settings.background_dir:
            return _load(settings, stage)
        return _learn(settings, rig, sets, decode, what, limit, reader, detail, stage)
    finally:
        stage.close()


def _load(settings, stage):
    from silpose_ros.core.background import BackgroundError

    try:
        stage.load(settings.background_dir)
    except BackgroundError as exc:
        raise ProcessBagError(f'--background-dir: {exc}') from None
    return (
        [ex.model for ex in stage.extractors],
        set(),
        f'loaded from {settings.background_dir}',
    )


def _learn(settings, rig, sets, decode, what, limit, reader, detail, stage):
    frames: list[list[np.ndarray]] = [[] for _ in rig]
    used: set[int] = set()
    skipped = 0
    for s in sets():
        try:
            imgs = [decode(mt, item) for mt, item in s.items]
        except ValueError:
            skipped += 1
            continue
        if any(img.shape[:2] != (c.height, c.width) for img, c in zip(imgs, rig)):
            skipped += 1
            continue
        for lst, img in zip(frames, imgs):
            lst.append(np.array(img, copy=True))
        used.add(s.stamp)
        if limit is not None and len(used) >= limit:
            break
    if reader.read_error and len(used) < 2:
        raise ProcessBagError(f'reading the background sets failed: {reader.read_error}')
    if len(used) < 2:
        c = reader.counters()
        raise ProcessBagError(
            f'the background needs at least 2 synchronised sets from {what}, found {len(used)} '
            f'usable ({skipped} undecodable or of the wrong size); images read per camera: '
            f'{c["images_read"]}, dropped by the synchroniser: {c["images_unsynchronised"]}'
            f'{detail}'
        )
    note = f'learnt from {len(used)} sets ({what})' + (
        f'; {skipped} unusable sets skipped' if skipped else ''
    )
    reason = '' if settings.force_background else stage.not_empty_reason(frames)
    if reason:
        raise ProcessBagError(
            f'the background sets ({what}) do not show an empty scene: {reason}. The count is '
            "camera_sync's background_frames when a --params file sets it (the presets say 20), "
            'else 10. Choose sets of the empty room (--background-sets N, --background-range '
            'START:END or --background-dir), or pass --force-background to learn them anyway'
        )
    return stage.learn(frames, note), used, note
