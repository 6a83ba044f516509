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
What camera_sync reports: its counters, its /diagnostics entries and its watchdog warnings.

ROS-free: it reads a :class:`~silpose_ros.pipeline.silhouettes.SilhouetteStage`, a
:class:`~silpose_ros.pipeline.health.Health`, the
:class:`~silpose_ros.pipeline.sets.SyncStats` of the synchroniser and the per-camera counts of
images refused by their header (cause -> list per camera); the node turns the results into
messages and logs.
"""

from __future__ import annotations

from typing import Callable, Sequence

from silpose_ros.pipeline import health
from silpose_ros.pipeline.sets import DROP_REASONS
from silpose_ros.pipeline.silhouettes import CAPTURING, MISSING


SET_DROP_REASONS = ('worker_busy', 'no_background', 'processing_error', 'corrupt_image')


def counters(stage, hl: health.Health, stats, bad: dict, intake=None) -> dict:
    """
    Return the counters of camera_sync as a dict.

    ``bad`` maps a header cause ('unsupported_encoding', 'wrong_size') to counts per camera;
    ``intake`` (a :class:`~silpose_ros.pipeline.sync_input.SetIntake`) gives the clock offsets and
    the cameras left out of the newest set.
    """
    t = hl.totals
    times = hl.times()
    names = stats.names
    return {
        'received': dict(zip(names, hl.received_counts())),
        'unsupported_encoding': dict(zip(names, bad['unsupported_encoding'])),
        'wrong_size': dict(zip(names, bad['wrong_size'])),
        'sets_synchronised': t['sets_synchronised'],
        'sets_published': t['sets_published'],
        'sets_with_edge_maps': t['edge_sets_published'],  # only while edge_topic is subscribed
        'sets_dropped': {k: t[k] for k in SET_DROP_REASONS if t[k]},
        'messages_dropped': {r: sum(stats.dropped[r]) for r in DROP_REASONS},
        'out_of_order': dict(zip(names, stats.out_of_order)),
        'time_per_set_ms': 1e3 * sum(times) / len(times) if times else float('nan'),
        'background': stage.state,
        'capture_progress': (stage.capture_progress() or (None,))[0],
        'errors': hl.errors(),
        'sets_degraded': t['sets_degraded'],
        'dropped_by_camera': {
            n: {r: stats.dropped[r][i] for r in DROP_REASONS if stats.dropped[r][i]}
            for i, n in enumerate(names)},
        'clock_offset_ms': dict(zip(names, intake.offset_texts())) if intake else {},
        'offset_warnings': intake.offset_warnings() if intake else [],
        # frames missing from each camera's stamps (lost on the way, or never sent)
        'frames_lost': dict(zip(names, intake.gaps.lost)) if intake else {},
        'loss_warnings': intake.loss_warnings() if intake else [],
        'missing': [names[k] for k in intake.last_missing] if intake else [],
        'absent': [names[k] for k in intake.sync.absent()] if intake else [],
        'min_cameras': intake.sync.min_streams if intake else len(names),
    }


def statuses(
    node_name: str, stage, hl: health.Health, window: health.Window, c: dict
) -> list[health.Status]:
    """
    Return the /diagnostics entries: the synchronisation one, then one per cause of failure.

    ``c`` is what :func:`counters` returned, ``window`` what happened since the last report.
    WARN without a background, with a silent camera or when the output falls under half the
    input; ERROR when sets failed in ``window`` or images arrive and nothing is published.
    """
    w = window
    values = [('background', c['background'] + (f' ({stage.source})' if stage.source else ''))]
    if stage.last_refusal:
        values.append(('last background capture refused', stage.last_refusal))
    progress = stage.capture_progress()
    if progress is not None:
        values.append(('background capture', f'{progress[0]}/{progress[1]} sets'))
    for i, (cam, r) in enumerate(zip(hl.streams, w.stream_rates)):
        values.append((f'input rate {cam} (Hz)', f'{r:.2f}'))
        values.append((f'clock offset {cam} (ms)', c.get('clock_offset_ms', {}).get(cam, 'n/a')))
        drops = {**c.get('dropped_by_camera', {}).get(cam, {}),
                 **{k: c[k][cam] for k in ('unsupported_encoding', 'wrong_size') if c[k][cam]}}
        values.append((f'images dropped {cam}',
                       ', '.join(f'{k} {v}' for k, v in sorted(drops.items())) or 'none'))
        if cam in c.get('frames_lost', {}):
            values.append((f'frames lost on the way {cam}', str(c['frames_lost'][cam])))
    set_rate = w.rate('sets_published')
    values += [
        ('set rate (Hz)', f'{set_rate:.2f}'),
        ('sets synchronised', str(c['sets_synchronised'])),
        ('sets published', str(c['sets_published'])),
        ('sets with edge maps published', str(c.get('sets_with_edge_maps', 0))),
        ('sets dropped', str(sum(c['sets_dropped'].values()))),
        ('sets with cameras missing', str(c.get('sets_degraded', 0))),
        ('cameras missing', ', '.join(c.get('missing', [])) or 'none'),
    ]
    values += [(f'sets dropped: {k}', str(v)) for k, v in sorted(c['sets_dropped'].items())]
    values += [(f'images dropped: {k}', str(v)) for k, v in c['messages_dropped'].items() if v]
    values += [
        ('images with unsupported encoding', str(sum(c['unsupported_encoding'].values()))),
        ('images with wrong size', str(sum(c['wrong_size'].values()))),
        ('images out of order', str(sum(c['out_of_order'].values()))),
        *hl.time_values('set'),
    ]
    silent = [hl.streams[i] for i in hl.silent()]
    input_rate = max(w.stream_rates, default=0.0)
    flow = health.flow_status(input_rate, set_rate, 'images', 'silhouette sets')
    problems = degraded_texts(c, silent, len(hl.streams))
    capturing = stage.state == CAPTURING and not stage.has_background
    if stage.state == MISSING:
        level, text = health.WARN, 'no background: call ~/capture_background'
    elif w.errors:
        level, text = (
            health.ERROR,
            f'{sum(w.errors.values())} sets failed, see the entries by cause',
        )
    elif flow is not None and flow[0] == health.ERROR and not capturing:
        level, text = health.ERROR, '; '.join([flow[1], *problems])
    elif problems:
        level, text = health.WARN, '; '.join(problems)
    elif capturing:
        level, text = health.OK, 'capturing the background'
    elif flow is not None:
        level, text = flow
    else:
        level, text = health.OK, f'publishing silhouettes at {set_rate:.1f} Hz'
    return [
        health.Status(level, f'{node_name}: synchronisation', text, values),
        *hl.error_statuses(node_name, w),
    ]


def degraded_texts(c: dict, silent: Sequence[str], n: int) -> list[str]:
    """
    Return what keeps camera_sync from a full rig: silent cameras, cameras left out, clocks off.

    ``c`` is what :func:`counters` returned; ``n`` the rig's camera count.
    """
    out = [f'no images from {", ".join(silent)}'] if silent else []
    absent = [cam for cam in c.get('absent', []) if cam not in silent]
    missing = c.get('missing', [])
    if n - len(c.get('absent', [])) < c.get('min_cameras', n):
        out.append(f"fewer than min_cameras ({c['min_cameras']}) cameras deliver, no sets")
    elif missing:
        out.append(f'degraded: sets from {n - len(missing)} of {n} cameras, '
                   f'without {", ".join(missing)}')
    elif absent:
        out.append(f'left out of the sets: {", ".join(absent)}')
    return out + c.get('offset_warnings', []) + c.get('loss_warnings', [])


class Watchdog:
    """
    The warnings of camera_sync's watchdog, each once per increase of its count.

    Busy worker (sets dropped), images dropped without a set, out-of-order stamps per camera.
    The silent-topic warning needs the ROS graph and stays in the node.
    """

    def __init__(self, topics: Sequence[str], slop: float):
        self.topics = list(topics)  # the input topic of each camera
        self.slop = float(slop)
        self._last_busy = 0
        self._last_unmatched = 0
        self._last_ooo = [0] * len(self.topics)

    def check(self, hl: health.Health, stats, intake=None) -> list[tuple]:
        """
        Return the (key, text) warnings whose count rose since the last call.

        With ``intake``, also every camera whose clock is off by over half the slop, and the
        cameras left out of the newest set.
        """
        out = [(('offset', text.split()[0]), text) for text in
               (intake.offset_warnings() if intake else [])]
        out += [(('lost', text.split()[0]), text) for text in
                (intake.loss_warnings() if intake else [])]
        missing = [stats.names[k] for k in intake.last_missing] if intake else []
        if missing:
            out.append(('degraded', f'publishing sets without {", ".join(missing)}: from '
                        f'{len(stats.names) - len(missing)} of {len(stats.names)} cameras'))
        busy = hl.totals['worker_busy']
        if busy > self._last_busy:
            times = hl.times()[-30:]
            mean = f'{1e3 * sum(times) / len(times):.1f} ms per set' if times else (
                'no set finished yet'
            )
            out.append((
                'busy',
                f'processing does not keep up: {busy} synchronised sets dropped so far '
                f"({mean}); lower the camera rate or the resolution, raise 'workers', or "
                f"set 'max_samples'",
            ))
            self._last_busy = busy
        unmatched, queue_full = sum(stats.dropped['unmatched']), sum(stats.dropped['queue_full'])
        if unmatched + queue_full > self._last_unmatched:
            out.append((
                'unmatched',
                f'{unmatched + queue_full} images dropped without a set so far ({unmatched} with '
                f'no partner within slop {self.slop:g} s, {queue_full} waiting too long); '
                f'per camera: {stats.dropped_by_stream()}',
            ))
            self._last_unmatched = unmatched + queue_full
        late = stats.dropped['late']
        for i, (name, topic) in enumerate(zip(stats.names, self.topics)):
            bad = stats.out_of_order[i] + late[i]
            if bad > self._last_ooo[i]:
                out.append((
                    ('ooo', name),
                    f'{topic}: {bad} images with out-of-order stamps so far '
                    f'({late[i]} too late to use)',
                ))
                self._last_ooo[i] = bad
        return out

    def silent(self, hl: health.Health, details: Callable[[int], str]) -> list[tuple]:
        """
        Return the ('silent', text) warning when cameras are silent, else nothing.

        ``details(i)`` says what the ROS graph knows about the topic of camera ``i``; it is asked
        only for cameras never heard of.
        """
        silent = hl.silent()
        if not silent:
            return []
        received = hl.received_counts()
        found = [details(i) for i in silent if received[i] == 0]
        return [(
            'silent',
            f'no images for {hl.silent_after:g} s on: '
            f'{", ".join(self.topics[i] for i in silent)}'
            + ('. ' + ' | '.join(found) if found else ''),
        )]


def startup_text(values: dict, stage, names: Sequence[str]) -> str:
    """Return the info line camera_sync logs once it runs (``values``: its parameters)."""
    source = f' ({stage.source})' if stage.source else ''
    return (
        f"cameras {', '.join(names)}; input '{values['image_topic']}', output "
        f"'{values['silhouette_topic']}' at {stage.width}x{stage.height}; "
        f"slop {values['slop']} s, queue {values['queue_size']}; "
        f'background: {stage.state}{source}; {stage.extractors[0].model.backend} backend'
    )


def refused_text(reason: str, has_background: bool) -> str:
    """Return the warning about a background capture refused because the scene is not empty."""
    kept = 'the old background stays in use' if has_background else 'none yet'
    return (
        f'background capture refused, the scene is not empty: {reason} ({kept}); clear the scene '
        'and call ~/capture_background again, or set background_force: true to learn it anyway'
    )


def no_background_text(node_fqn: str, stage=None) -> str:
    """
    Return the warning that no silhouettes come out for want of a background.

    ``stage``: the silhouette stage, whose ``last_refusal`` says why a ``background_dir`` given
    for the cameras camera_info brought could not be loaded; the warning then names that, not
    the parameter as a cure (it is set already).
    """
    service = (f'call the service {node_fqn}/capture_background (std_srvs/Trigger) with the '
               'scene empty')
    failed = getattr(stage, 'last_refusal', '')
    if failed.startswith('background_dir'):
        return f'no background yet, so no silhouettes: {failed}; fix the file, or {service}'
    return (f'no background yet, so no silhouettes: {service}, or set background_dir or '
            'learn_background_on_start')


def capture_answer(started: int | None, progress: tuple | None) -> tuple[bool, str]:
    """
    Return (success, message) of ~/capture_background.

    ``started`` is the number of sets a new capture learns from, None when one already runs
    (``progress``: sets collected, sets wanted).
    """
    if started is None:
        done, target = progress or (0, 0)
        return False, f'already capturing the background: {done}/{target} sets'
    return True, (
        f'capturing the background from the next {started} synchronised sets; keep the scene '
        'empty (progress on /diagnostics)'
    )
