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
What ``silpose process-bag`` reports at its end: the summary, its exit code and its text.

The summary is printed by :func:`print_summary` and written as ``--json``.
"""

from __future__ import annotations

from dataclasses import asdict

import numpy as np
from silpose_ros.core.tracking import TRIGGERS
from silpose_ros.offline.processor import SET_SKIP_REASONS
from silpose_ros.offline.settings import PROG
from silpose_ros.pipeline.estimation_report import fresh_searches_text


# Exit codes: 0 only when at least one set was estimated and nothing failed. 1 is a refusal or an
# error before any set was processed (a bad option, input or output), 2 argparse's usage error.
EXIT_CODES = {
    'ok': 0,
    'nothing_estimated': 3,
    'finished_with_errors': 4,
    'interrupted': 130,
}


def count_missing(counts, examples: dict, r) -> None:
    """
    Count the cameras a set lacked (``r.missing``), and a degraded set: estimated without them.

    Into ``counts`` (``degraded``, ``without:<camera>``); the first degraded set is the example.
    """
    if not r.missing:
        return
    for cam in r.missing:
        counts[f'without:{cam}'] += 1
    if r.status == 'ok':
        counts['degraded'] += 1
        examples.setdefault('degraded', f'set stamped {r.stamp_ns}: without ' + '; '.join(
            f'{c} ({why})' for c, why in r.missing.items()))


def count_fresh_search(counts, r) -> None:
    """Count a set that tracking searched afresh (``r.fresh_search``), by the check that failed."""
    if r.status == 'ok' and r.fresh_search:
        trigger, won = r.fresh_search
        counts['fresh'] += 1
        counts[f'fresh:{trigger}'] += 1
        counts['fresh_won'] += bool(won)


def fresh_searches_line(f: dict, estimated: int) -> str:
    """Say on how many of the ``estimated`` sets tracking searched afresh (``fresh_searches``)."""
    line = f'fresh searches on {f["sets"]} of {estimated} sets'
    # with none, there is nothing kept and no check to name
    return line + (f' ({fresh_searches_text(f["kept"], f["by_trigger"])})' if f['sets'] else '')


def build_summary(
    args,
    settings,
    bag,
    out,
    storage,
    jobs,
    counts,
    residuals,
    reader,
    examples,
    bg_note,
    bg_seconds,
    n_bg,
    main_seconds,
    total_seconds,
    state,
    resume,
    topics,
    emitted,
) -> dict:
    c = reader.counters()
    est = counts['estimated']
    # After the first frame, workers are started and kernels loaded: the rate a long recording
    # sees.
    steady = (
        (len(emitted) - 1) / (emitted[-1] - emitted[0])
        if len(emitted) > 2 and emitted[-1] > emitted[0]
        else None
    )
    if state['interrupted']:
        status = 'interrupted'
    elif state['error'] or counts['error']:
        status = 'finished_with_errors'
    elif not est and not (resume and resume.estimated):
        # a resumed output whose frames were all estimated before is done, not empty
        status = 'nothing_estimated'
    else:
        status = 'ok'
    return {
        'input': str(bag.path),
        'output': str(out),
        'storage': storage,
        'status': status,
        'exit_code': EXIT_CODES[status],
        'error': state['error'],
        'interrupted_by': state['interrupted'],
        'mode': settings.mode,
        'jobs': jobs,
        'resolution': list(settings.resolution),
        'anneal': asdict(settings.estimator_config().anneal),
        'restarts': settings.estimator_config().restarts,
        'background': bg_note,
        'background_sets': n_bg,
        'background_seconds': bg_seconds,
        'sets_synchronised': counts['sets'],
        'sets_estimated': est,
        # estimated from fewer cameras than the rig's (min_cameras or more)
        'degraded_sets': counts['degraded'],
        # per camera: processed sets (estimated or skipped) it was missing from
        'sets_without_camera': {
            cam: counts[f'without:{cam}']
            for cam in [*c['images_read'], *c.get('cameras_without_topic', [])]
            if counts[f'without:{cam}']
        },
        'degraded_example': examples.get('degraded'),
        # tracking mode: the sets searched afresh because the tracked pose looked lost
        'fresh_searches': {
            'sets': counts['fresh'], 'kept': counts['fresh_won'],
            'by_trigger': {k: counts[f'fresh:{k}'] for k in TRIGGERS if counts[f'fresh:{k}']},
        } if settings.mode == 'tracking' else None,
        'sets_already_done': counts['already_done'],
        # estimated after the output's last flush when its disk filled up: in no file
        'sets_lost_to_full_disk': counts['lost_to_full_disk'],
        # read and synchronised, but an interruption or error came first
        'sets_unprocessed': counts['sets']
        - counts['background']
        - counts['already_done']
        - est
        - sum(counts[k] for k in SET_SKIP_REASONS),
        'sets_skipped': {k: counts[k] for k in SET_SKIP_REASONS if counts[k]},
        'skip_examples': {k: v for k, v in {**reader.examples, **examples}.items()
                          if k != 'degraded'},
        **c,
        'mean_residual': float(np.mean(residuals)) if residuals else None,
        'seconds': main_seconds,
        'total_seconds': total_seconds,
        'sets_per_second': est / main_seconds if main_seconds > 0 else None,
        'first_frame_seconds': emitted[0] if emitted else None,
        'steady_sets_per_second': steady,
        'resume': (
            {
                'kept_frames': len(resume.done),
                'dropped_partial': resume.dropped_partial,
                'repaired': resume.repaired,
            }
            if resume
            else None
        ),
        'topics': topics,
    }


def _all_background(s: dict) -> str:
    """Say why nothing was estimated when the background took every set of the recording."""
    n = s['sets_synchronised']
    if s['status'] != 'nothing_estimated' or not n or s['background_sets'] != n:
        return ''
    return (f': the background took all {n} synchronised sets of the recording, none was left '
            'to estimate; learn it from fewer (--background-sets N) or elsewhere '
            '(--background-range, --background-dir)')


def _nobody_seen(s: dict) -> str:
    """Say what most often hides the person when no set of the recording showed one."""
    skipped = s['sets_skipped']
    if s['status'] != 'nothing_estimated' or list(skipped) != ['no_silhouette'] \
            or not s['background_sets']:
        return ''
    # a person seated or standing still through the background sets passes the empty-scene
    # check, is learnt as background and is then cut out of every set
    return (f': no set showed a person (no silhouette in all {skipped["no_silhouette"]}); was '
            f'the person in view in the {s["background_sets"]} background sets? Learn it from '
            'frames of the empty scene (--background-range, --background-dir)')


def print_summary(s: dict, prog: str = PROG) -> None:
    lines = [
        f'{prog}: {s["status"].replace("_", " ")} (exit code {s["exit_code"]})'
        + (f' ({s["error"]})' if s['error'] else '')
        + _all_background(s)
        + _nobody_seen(s)
        + (
            f' by {s["interrupted_by"]}; the output holds every frame finished so far'
            if s['interrupted_by']
            else ''
        ),
        f'  input     {s["input"]}',
        f'  output    {s["output"]} ({s["storage"]})',
        *([f'  body      {s["body_fit"]["avatar_file"]} (height {s["body_fit"]["height_m"]:.3f} m'
           + (', fitted before)' if s['body_fit']['reused'] else ', fitted on the recording)')]
          if s.get('body_fit') else []),
        f'  images    read {sum(s["images_read"].values())}, undecodable '
        f'{sum(s["images_undecodable"].values())}, wrong size '
        f'{sum(s["images_wrong_size"].values())}, '
        f'unsynchronised {sum(s["images_unsynchronised"].values())}'
        + (
            ' (' + ', '.join(f'{k} {v}' for k, v in s['images_unsynchronised'].items()) + ')'
            if s['images_unsynchronised']
            else ''
        ),
        f'  sets      {s["sets_synchronised"]} synchronised: {s["background_sets"]} background, '
        + (f'{s["sets_already_done"]} already in the output, ' if s['resume'] else '')
        + f'{s["sets_estimated"]} estimated'
        + (f' ({s["degraded_sets"]} degraded, from fewer cameras)' if s.get('degraded_sets')
           else '')
        + f', {sum(s["sets_skipped"].values())} skipped'
        + (
            ' ('
            + ', '.join(f'{k.replace("_", " ")} {v}' for k, v in s['sets_skipped'].items())
            + ')'
            if s['sets_skipped']
            else ''
        )
        + (f', {s["sets_unprocessed"]} not processed' if s['sets_unprocessed'] else '')
        + (f' ({s["sets_lost_to_full_disk"]} of them estimated but lost with the full disk)'
           if s.get('sets_lost_to_full_disk') else ''),
    ]
    for k, v in s['skip_examples'].items():
        lines.append(f'            e.g. {k.replace("_", " ")}: {v}')
    if s.get('sets_without_camera'):
        lines.append('  missing   sets without ' + ', '.join(
            f'{c} {n}' for c, n in s['sets_without_camera'].items())
            + (f' (no image topic for {", ".join(s["cameras_without_topic"])})'
               if s.get('cameras_without_topic') else ''))
    if s.get('degraded_example'):
        lines.append(f'            e.g. degraded: {s["degraded_example"]}')
    if s.get('fresh_searches') is not None:
        fresh = fresh_searches_line(s['fresh_searches'], s['sets_estimated'])
        lines.append(f'  tracking  {fresh}')
    mr = s['mean_residual']
    rate = s['sets_per_second']
    lines.append(
        f'  residual  mean {mr:.4f}' if mr is not None else '  residual  n/a (nothing estimated)'
    )
    fit_s = (s.get('body_fit') or {}).get('wall_seconds')
    lines.append(
        f'  time      {s["total_seconds"]:.1f} s (background {s["background_seconds"]:.1f} s, '
        + (f'body fit {fit_s:.1f} s, ' if fit_s is not None else '') + 'estimation '
        f'{s["seconds"]:.1f} s'
        + (f', {rate:.2f} sets/s with {s["jobs"]} job(s))' if rate else ')')
    )
    if s['steady_sets_per_second']:
        lines.append(
            f'            first set after {s["first_frame_seconds"]:.1f} s, then '
            f'{s["steady_sets_per_second"]:.2f} sets/s'
        )
    print('\n'.join(lines))
