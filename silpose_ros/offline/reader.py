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
from silpose_ros.offline.settings import ProcessBagError, range_past_end, Settings


@dataclass
class CameraTopic:
    camera: str
    topic: str
    msgtype: str
    count: int


def find_camera_topics(bag, cameras, pattern: str, need: int | None = None) -> list[CameraTopic]:
    """
    Return the image topic of each camera.

    ``<pattern>`` (Image) or ``<pattern>/compressed`` (CompressedImage). A camera without one is
    refused, unless ``need`` is given and at least that many cameras have one (degraded sets: the
    others are left out of every set; the caller says so).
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
    if missing and (need is None or len(out) < min(need, len(cameras))):
        enough = '' if need is None else (
            f'; only {len(out)} of {len(cameras)} cameras have one and min_cameras is '
            f'{min(need, len(cameras))}')
        have = '; '.join(f'{n} [{t.msgtype}, {t.count} msgs]' for n, t in topics.items()) or 'none'
        raise ProcessBagError(
            f'{bag.path}: no image topic for camera(s) {"; ".join(missing)}. Topics in the bag: '
            f'{have}{enough}'
        )
    return out


class SetReader:
    """
    Image messages of the camera topics -> synchronised sets.

    With camera_sync's pre-sync checks. ``min_cameras`` None: complete sets only. Else degraded
    sets too, as the live nodes make them: a camera without an image of an instant (none in the
    recording, or one that cannot be deserialised) is left out of that set once the other cameras
    have passed it, and a camera without a topic (``ctopics`` lacks it) out of every set. Sets of
    two cameras or more are made; the processor skips those below ``min_cameras``. An image
    refused on its header (wrong size, unsupported encoding) is then paired as
    ``(REFUSED_ITEM, why)``, so the set says why the camera is missing. Sets hold one item per rig
    camera, None for a camera left out.
    """

    def __init__(
        self, bag, ctopics: list[CameraTopic], rig, slop: float, queue_size: int, keep: str,
        min_cameras: int | None = None,
    ):
        from silpose_ros.pipeline.sets import ApproximateTimeSynchronizer

        self.bag, self.ctopics, self.rig = bag, ctopics, rig
        self.keep = keep  # 'bytes' (send to worker processes) or 'msg'
        self.by_topic = {ct.topic: i for i, ct in enumerate(ctopics)}
        names = list(rig.names)
        self.rig_index = [names.index(ct.camera) for ct in ctopics]
        self.degraded = min_cameras is not None
        self.without_topic = [c for c in names if c not in {ct.camera for ct in ctopics}]
        # Degraded sets of two cameras or more are made, so that one below min_cameras is
        # skipped by the processor naming the cameras it lacked; a lone image is unmatched.
        self.sync = ApproximateTimeSynchronizer(
            [ct.camera for ct in ctopics], queue_size, slop, leave_out_passed=self.degraded,
            min_streams=2 if self.degraded else None)
        n = len(ctopics)
        self.received = [0] * n
        self.undecodable = [0] * n
        self.wrong_size = [0] * n
        self.examples: dict[str, str] = {}
        self.read_error: str | None = None

    def sets(self, start_ns=None, stop_ns=None):
        from silpose_ros.bag import BagError, IMAGE_TYPE
        from silpose_ros.core.stamps import stamp_to_ns
        from silpose_ros.offline.processor import REFUSED_ITEM
        from silpose_ros.pipeline.silhouettes import header_problem, UNSUPPORTED_ENCODING

        it = self.bag.messages(
            [ct.topic for ct in self.ctopics], start_ns=start_ns, stop_ns=stop_ns
        )
        while True:
            try:
                m = next(it)
            except StopIteration:
                yield from self._in_rig_order(self.sync.flush())
                return
            except BagError as exc:
                # Everything before the damage is good and has been handed out; say where reading
                # stopped.
                self.read_error = str(exc)
                yield from self._in_rig_order(self.sync.flush())
                return
            i = self.by_topic[m.topic]
            cam = self.rig[self.rig_index[i]]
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
                    if not self.degraded:
                        continue
                    item = (REFUSED_ITEM, f'{cause}: {text}')
                    yield from self._in_rig_order(
                        self.sync.add(i, stamp_to_ns(msg.header.stamp), item))
                    continue
            stamp = stamp_to_ns(msg.header.stamp)
            item = (m.msgtype, m.data if self.keep == 'bytes' else msg)
            yield from self._in_rig_order(self.sync.add(i, stamp, item))

    def _in_rig_order(self, sets):
        """Return the synchroniser's sets with a stamp and an item per rig camera (None: out)."""
        from silpose_ros.pipeline.sets import SyncSet

        if not self.without_topic and self.rig_index == list(range(len(self.rig_index))):
            yield from sets
            return
        for s in sets:
            stamps, items = [None] * len(self.rig), [None] * len(self.rig)
            for i, k in enumerate(self.rig_index):
                stamps[k], items[k] = s.stamps[i], s.items[i]
            yield SyncSet(s.stamp, tuple(stamps), tuple(items))

    def counters(self) -> dict:
        st = self.sync.stats
        names = [ct.camera for ct in self.ctopics]
        return {
            'images_read': dict(zip(names, self.received)),
            'images_undecodable': dict(zip(names, self.undecodable)),
            'images_wrong_size': dict(zip(names, self.wrong_size)),
            'images_unsynchronised': {r: sum(v) for r, v in st.dropped.items() if sum(v)}
            | ({'left_over': sum(self.sync.queued())} if sum(self.sync.queued()) else {}),
            'cameras_without_topic': list(self.without_topic),
        }


def learn_background(
    settings: Settings, bag, ctopics, rig, processor_for_decode
) -> tuple[list, set, str]:
    """(BackgroundModel per camera, stamps of the sets used, description)."""
    reader = SetReader(bag, ctopics, rig, settings.slop, settings.queue_size, keep='msg',
                       min_cameras=settings.min_cameras)
    limit = None
    if settings.background_range:
        a, b = settings.background_range
        if a * 1e9 > bag.duration_ns:  # refused before a whole bag is read for nothing
            n = min((ct.count for ct in ctopics), default=0)  # sets cannot outnumber these
            raise range_past_end(
                '--background-range', f'{a:g}:{b:g}',
                f'the bag has at most {n} sets over {bag.duration_ns * 1e-9:.3f} s',
                'images per camera: ' + ', '.join(f'{ct.camera} {ct.count}' for ct in ctopics))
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
    from silpose_ros.core.background import BackgroundModel
    from silpose_ros.pipeline.silhouettes import SilhouetteStage

    # A camera without an image topic (degraded sets) has no background: it is in no set.
    absent = set(getattr(reader, 'without_topic', ()))
    present = [k for k, c in enumerate(rig) if c.name not in absent]
    cams = rig.select([rig[k].name for k in present]) if absent else rig
    # Learnt through the stage camera_sync uses, so background_scale applies to learning too.
    stage = SilhouetteStage(
        cams,
        settings.resolution,
        settings.background_params(),
        settings.background_scale,
        threads=settings.workers,
    )
    try:
        if settings.background_dir:
            models, used, note = _load(settings, stage)
        else:
            models, used, note = _learn(settings, cams, _only(sets, present, absent), decode,
                                        what, limit, reader, detail, stage)
    finally:
        stage.close()
    if absent:
        learnt = dict(zip(present, models))
        models = [learnt.get(k) or BackgroundModel(c.name, settings.background_params())
                  for k, c in enumerate(rig)]
    return models, used, note


def _only(sets, present: list[int], absent):
    """Return ``sets`` with the items of the ``present`` cameras only (all when none is absent)."""
    from silpose_ros.pipeline.sets import SyncSet

    if not absent:
        return sets
    return lambda: (SyncSet(s.stamp, tuple(s.stamps[k] for k in present),
                            tuple(s.items[k] for k in present)) for s in sets())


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
        if any(item is None for item in s.items):  # a degraded set: the background takes full ones
            skipped += 1
            continue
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
            f'usable ({skipped} undecodable, of the wrong size or without a camera); images '
            'read per camera: '
            f'{c["images_read"]}, dropped by the synchroniser: {c["images_unsynchronised"]}'
            f'{detail}' + ''.join(f'; e.g. {v}' for v in reader.examples.values())
            + ('; a camera none of whose images can be used is left out with --cameras (the '
               'background takes whole sets)' if skipped else '')
        )
    note = f'learnt from {len(used)} sets ({what})' + (
        f'; {skipped} unusable sets skipped' if skipped else ''
    )
    reason = '' if settings.force_background else stage.not_empty_reason(frames)
    if reason:
        raise ProcessBagError(
            f'the background sets ({what}) do not show an empty scene: {reason}. The count is '
            "--background-sets N, else camera_sync's background_frames when a --params file "
            'sets it (the presets say 20), else 10. Choose sets of the empty room '
            '(--background-sets N, --background-range START:END or --background-dir), or pass '
            '--force-background to learn them anyway'
        )
    return stage.learn(frames, note), used, note
