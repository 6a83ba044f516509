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
What ``silpose process-bag`` writes.

The output bag's topics and frames, the CSV rows, and the resume of an interrupted output.

Besides the estimator's topics the bag holds what TF and a 3D view need, as the live nodes publish
it: ``/tf_static`` (once, at the first frame written: ``world -> <camera>_optical_frame`` for every
rig camera), ``/robot_description`` (once: the URDF of the body in use, the fitted one with
``--fit-body``), both offered transient local so a player latches them, and ``/tf`` per estimated
set (the avatar's link transforms, as the estimator's ``publish_tf``).
"""

from __future__ import annotations

import collections
import csv
import os
from pathlib import Path
import shutil
import sys

import numpy as np
from silpose_ros.core.tf_frames import camera_transforms, link_transforms
from silpose_ros.offline import export
from silpose_ros.offline.processor import FrameResult
from silpose_ros.offline.settings import ProcessBagError, PROG, Settings


JOINT_STATES = '/joint_states'
RESIDUAL = '/estimator/residual'
KEYPOINTS = '/estimator/keypoints'
RESIDUAL_IMAGE = '/estimator/residual_image'
TF = '/tf'
TF_STATIC = '/tf_static'
ROBOT_DESCRIPTION = '/robot_description'
STATIC_TOPICS = (TF_STATIC, ROBOT_DESCRIPTION)  # once per bag, not per frame
ESTIMATE_TOPICS = (JOINT_STATES, TF, RESIDUAL, KEYPOINTS, RESIDUAL_IMAGE)


def output_topics(
    rig, settings: Settings, silhouettes: bool, residual_images: bool
) -> dict[str, str]:
    from silpose_ros.bag import IMAGE_TYPE, STRING_TYPE, TF_TYPE

    t = {
        TF_STATIC: TF_TYPE,
        ROBOT_DESCRIPTION: STRING_TYPE,
        JOINT_STATES: 'sensor_msgs/msg/JointState',
        TF: TF_TYPE,
        RESIDUAL: 'std_msgs/msg/Float64',
        KEYPOINTS: 'visualization_msgs/msg/MarkerArray',
    }
    if residual_images:
        t[RESIDUAL_IMAGE] = IMAGE_TYPE
    if silhouettes:
        for c in rig:
            t[silhouette_topic(settings, c.name)] = IMAGE_TYPE
    return t


def silhouette_topic(settings: Settings, camera: str) -> str:
    return '/' + settings.silhouette_topic.format(camera=camera).lstrip('/')


def topic_qos(name: str):
    """Return the QoS a new output offers ``name`` with: transient local for the static ones."""
    from silpose_ros.bag import make_qos

    return [make_qos(transient_local=True, depth=1)] if name in STATIC_TOPICS else None


def write_static(writer, stamp_ns: int, model, rig, settings: Settings) -> None:
    """Write ``/tf_static`` (the rig's camera frames) and ``/robot_description``, once."""
    from silpose_ros.bag import string_msg, tf_msg

    cams = camera_transforms(rig, settings.world_frame)
    writer.write(TF_STATIC, stamp_ns, tf_msg(cams, stamp_ns))
    writer.write(ROBOT_DESCRIPTION, stamp_ns, string_msg(model.to_urdf()))


def write_frame(writer, r: FrameResult, model, rig, settings: Settings) -> None:
    """Estimated frames: joint_states first, silhouettes last (``Resume`` relies on the order)."""
    from silpose_ros.bag import float64_msg, image_msg, joint_state_msg, keypoint_markers, tf_msg

    t = r.stamp_ns
    frame = settings.world_frame
    if r.status == 'ok':
        writer.write(JOINT_STATES, t, joint_state_msg(model.joint_names, r.pose, t, frame))
        writer.write(TF, t, tf_msg(link_transforms(model, r.pose, frame), t))
        writer.write(RESIDUAL, t, float64_msg(r.residual))
        writer.write(KEYPOINTS, t, keypoint_markers(model.keypoint_names, r.keypoints, t, frame))
        if r.residual_image is not None:
            writer.write(RESIDUAL_IMAGE, t, image_msg(r.residual_image, t, frame))
    if r.silhouettes is not None:
        for cam, sil in zip(rig, r.silhouettes):
            # a camera missing from a degraded set: a 0x0 image, as camera_sync publishes it
            sil = np.zeros((0, 0), np.uint8) if sil is None else sil
            writer.write(silhouette_topic(settings, cam.name), t, image_msg(sil, t, cam.frame_id))


def csv_columns(model) -> list[str]:
    """Return the --csv columns: ``stamp_ns`` (the key), then values with their units."""
    return export.csv_columns(model)


def csv_row(r: FrameResult, avatar: str = '') -> list[str]:
    return export.csv_values(r.stamp_ns, r.pose, r.keypoints, repr(float(r.residual)),
                             str(r.evaluations), f'{r.seconds:.6f}', ' '.join(r.missing or ()),
                             avatar)


class Resume:
    """
    What an interrupted OUTPUT already holds.

    A frame is complete when every topic this run writes for it is there: estimated frames have
    joint_states, tf, residual, keypoints (and the residual image and silhouettes when those were
    asked for); a frame without a person has only its silhouettes. Because joint_states is written
    first and silhouettes last, a frame cut off half-way can never pass for either kind. Complete
    frames are copied into a new bag next to OUTPUT, the rest is computed again, and the new bag
    replaces OUTPUT at the end (or on Ctrl-C): the old OUTPUT stays intact until then, so a kill
    during a resumed run loses only that run's progress. ``/tf_static`` and ``/robot_description``
    are not copied: the resumed run writes them once again, with the body it uses.
    """

    def __init__(self, out: Path, expected_topics: dict[str, str], storage_opt: str | None):
        from silpose_ros.bag import BagError, open_reader, repair

        self.out = out
        self.tmp = out.with_name(out.name + '.resume-tmp')
        self.old = out.with_name(out.name + '.resume-old')
        self.notes: list[str] = []
        if not out.exists() and self.old.exists():
            os.replace(self.old, out)  # killed between the two renames of the swap
            self.notes.append(f'restored {out} from {self.old.name}')
        if self.tmp.exists():
            shutil.rmtree(self.tmp)
        self.repaired = False
        try:
            bag = open_reader(out)
            if bag.warnings:
                bag.close()
                raise BagError('; '.join(bag.warnings))
        except BagError as exc:
            try:
                repair(out)
            except BagError as exc2:
                raise ProcessBagError(
                    f'--resume: {out} cannot be read ({exc}) nor repaired ({exc2})'
                ) from None
            self.repaired = True
            self.notes.append(f'repaired {out} (its writer was killed)')
            bag = open_reader(out)
        self.bag = bag
        self.storage = bag.storage
        if storage_opt and storage_opt != self.storage:
            bag.close()
            raise ProcessBagError(
                f'--resume: {out} is a {self.storage} bag, --storage asks for {storage_opt}'
            )
        have = {n: t.msgtype for n, t in bag.topics.items()}
        if have != expected_topics:
            bag.close()
            extra = sorted(set(have) - set(expected_topics))
            lack = sorted(set(expected_topics) - set(have))
            raise ProcessBagError(
                f'--resume: {out} was written with other options (topics there and not asked for '
                'now: '
                f'{", ".join(extra) or "none"}; asked for and not there: '
                f'{", ".join(lack) or "none"}); resume with '
                'the same --silhouettes / --residual-images / --cameras, or start again with '
                '--overwrite'
            )
        self.qos = {n: list(t.qos) for n, t in bag.topics.items()}
        present: dict[int, set] = collections.defaultdict(set)
        last_pose = None
        for m in bag.messages():
            if m.topic not in STATIC_TOPICS:
                present[m.log_time_ns].add(m.topic)
        sil_topics = {
            t for t in expected_topics if t not in ESTIMATE_TOPICS and t not in STATIC_TOPICS
        }
        est_topics = set(expected_topics) - set(STATIC_TOPICS)
        self.done: set[int] = set()
        self.estimated: set[int] = set()
        for stamp, topics in present.items():
            if JOINT_STATES in topics:
                ok = est_topics <= topics
                if ok:
                    self.estimated.add(stamp)
            else:
                ok = bool(sil_topics) and topics == sil_topics
            if ok:
                self.done.add(stamp)
        self.dropped_partial = len(present) - len(self.done)
        self.first_stamp = min(present) if present else None  # where /tf_static goes again
        if self.estimated:
            last = max(self.estimated)
            for m in bag.messages([JOINT_STATES], start_ns=last, stop_ns=last + 1, decode=True):
                last_pose = np.asarray(m.msg.position, dtype=np.float64)
        self.last_pose = last_pose

    def copy_into(self, writer) -> int:
        n = 0
        for m in self.bag.messages():
            if m.log_time_ns in self.done and m.topic not in STATIC_TOPICS:
                writer.write_raw(m.topic, m.log_time_ns, m.data)
                n += 1
        return n

    def swap(self) -> None:
        self.bag.close()
        os.replace(self.out, self.old)
        os.replace(self.tmp, self.out)
        shutil.rmtree(self.old, ignore_errors=True)


def write_atomically(path: Path, text: str) -> None:
    """Write ``text`` to a temporary name beside ``path``, then move it into place."""
    tmp = path.with_name(path.name + '.partial')
    tmp.write_text(text)
    os.replace(tmp, path)


class CsvOutput:
    """
    The ``--csv`` rows, written under a temporary name and moved into place when closed.

    A run that is killed leaves ``<name>.partial``, which ``--resume`` reads its rows back from.
    ``avatar_file``: the body the rows are estimated with (None: the built-in avatar).
    """

    def __init__(self, path: Path, model, resume, avatar_file=None):
        self.path = path
        self.tmp = path.with_name(path.name + '.partial')
        self._avatar = export.avatar_column(avatar_file)
        cols = csv_columns(model)
        kept = []
        old = self.path if self.path.exists() else self.tmp
        if resume is not None and old.exists():
            with old.open(newline='') as fh:
                rows = list(csv.reader(fh))
            if rows and rows[0] in (cols, cols[:-1]):
                # one written before the avatar_file column: its rows are this run's body too
                tail = [] if rows[0] == cols else [self._avatar]
                kept = [
                    r + tail
                    for r in rows[1:]
                    if len(r) == len(rows[0]) and r[0].isdigit()
                    and int(r[0]) in resume.estimated
                ]
            else:
                print(
                    f'{PROG}: warning: {old} has other columns; its old rows are dropped',
                    file=sys.stderr,
                )
            if len(kept) < len(resume.estimated):
                print(
                    f'{PROG}: warning: {old} lacks {len(resume.estimated) - len(kept)} of the '
                    'frames already in the bag (they are not estimated again)',
                    file=sys.stderr,
                )
        self._fh = self.tmp.open('w', newline='')
        self._writer = csv.writer(self._fh)
        self._writer.writerow(cols)
        self._writer.writerows(kept)
        self._fh.flush()

    def write(self, r: FrameResult) -> None:
        self._writer.writerow(csv_row(r, self._avatar))
        self._fh.flush()

    def close(self, keep_partial: bool = False) -> None:
        """Move the rows into place (``keep_partial``: leave them in ``<name>.partial``)."""
        try:
            self._fh.close()
        except OSError:
            if not keep_partial:
                raise
        if not keep_partial:
            os.replace(self.tmp, self.path)


def open_output(args, topics, inp: Path, out: Path, bag):
    """
    (Resume or None, storage, writer).

    a new output, or a resumed one (its complete frames are kept).
    """
    from silpose_ros.bag import BagError, BagWriter

    resume = None
    if args.resume and (out.exists() or out.with_name(out.name + '.resume-old').exists()):
        resume = Resume(out, topics, args.storage)
        for n in resume.notes:
            print(f'{PROG}: note: {n}', file=sys.stderr)
        storage = resume.storage
        print(
            f'{PROG}: resuming: {len(resume.done)} complete frames in {out}'
            + (
                f', {resume.dropped_partial} incomplete ones dropped'
                if resume.dropped_partial
                else ''
            ),
            file=sys.stderr,
        )
    else:
        if args.resume:
            print(f'{PROG}: note: {out} does not exist; starting afresh', file=sys.stderr)
        storage = args.storage or bag.storage
    target = resume.tmp if resume else out
    try:
        writer = BagWriter(
            target, storage, overwrite=args.overwrite, inputs=[inp], flush_interval_s=-1
        )
    except BagError as exc:
        if resume:
            resume.bag.close()
        raise ProcessBagError(str(exc)) from None
    return resume, storage, writer
