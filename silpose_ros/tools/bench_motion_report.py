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
The tables and the summary of ``silpose bench --motion`` (:mod:`silpose_ros.tools.bench_motion`).

The per-split means of a benchmark's rows, the markdown tables of its results and body fits, and
the summary lines.
"""

import numpy as np
from silpose_ros.tools.bench_motion import DEV, EXTRA, HELD_OUT


def summarise(results) -> list[dict]:
    """Return the mean of the per-row means per split, mode and avatar (default or fitted)."""
    out = []
    keys = sorted({(r['split'], r['mode'], r.get('avatar', 'default')) for r in results
                   if r.get('mean_cm') is not None})
    for split, mode, avatar in keys:
        rows = [r for r in results
                if (r['split'], r['mode'], r.get('avatar', 'default')) == (split, mode, avatar)
                and r.get('mean_cm') is not None]
        out.append({'split': split, 'mode': mode, 'avatar': avatar, 'rows': len(rows),
                    'mean_cm': float(np.mean([r['mean_cm'] for r in rows])),
                    'median_cm': float(np.median([r['median_cm'] for r in rows])),
                    'max_cm': float(np.max([r['max_cm'] for r in rows])),
                    'segment_error_mean_abs_cm': float(np.mean(
                        [r['segment_error_mean_abs_cm'] for r in rows]))})
    return out


def format_table(doc) -> str:
    """Return the markdown table: clip x body x rig (x avatar), then mean / median / max cm."""
    modes = doc['modes']
    fitted = any(r.get('avatar') == 'fitted' for r in doc['results'])
    both = {'single', 'tracking'} <= set(modes)
    head = ['split', 'clip', 'body', 'rig'] + (['avatar'] if fitted else []) + \
        [f'{m} mean / median / max cm' for m in modes] + \
        (['tracking − single cm'] if both else []) + ['segments cm', 'sil. IoU']
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    rows = {}
    for r in doc['results']:
        key = (r['split'], r['clip'], r['body'], r['rig'], r.get('avatar', 'default'))
        rows.setdefault(key, {})[r['mode']] = r
    order = {DEV: 0, HELD_OUT: 1, EXTRA: 2, 'mixed': 3}
    for key in sorted(rows, key=lambda k: (order[k[0]], k[1], k[2], k[3], k[4] != 'default')):
        by_mode = rows[key]
        cells = list(key if fitted else key[:4])
        for m in modes:
            r = by_mode.get(m)
            if r is None or r.get('mean_cm') is None:
                cells.append('—')
            else:
                miss = f' ({r["missed"]} missed)' if r['missed'] else ''
                cells.append(f'{r["mean_cm"]:.1f} / {r["median_cm"]:.1f} / '
                             f'{r["max_cm"]:.1f}{miss}')
        if both:
            s, t = by_mode.get('single'), by_mode.get('tracking')
            if s and t and s.get('mean_cm') is not None and t.get('mean_cm') is not None:
                d = t['mean_cm'] - s['mean_cm']
                cells.append(f'{d:+.1f}' + (' **worse**' if d > 0 else ''))
            else:
                cells.append('—')
        any_row = next(iter(by_mode.values()))
        cells += [f'{any_row["segment_error_mean_abs_cm"]:.1f}',
                  f'{any_row["silhouette_iou"]:.3f}']
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def format_fit_table(doc) -> str:
    """
    Return the markdown table of the body fits: per body and rig, before -> after the fit.

    Segment-length error of the avatar against the body (cm, mean absolute) and the mean keypoint
    error over the body's clips per mode (cm), the default body against the fitted one.
    """
    modes = doc['modes']
    head = ['split', 'body', 'rig', 'segments cm'] + [f'{m} cm' for m in modes] + ['fit s']
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    order = {DEV: 0, HELD_OUT: 1, EXTRA: 2}
    for f in sorted(doc.get('fits', []), key=lambda f: (order[f['split']], f['body'], f['rig'])):
        cells = [f['split'], f['body'], f['rig']]
        if 'error' in f:
            lines.append('| ' + ' | '.join(cells + [f'fit refused: {f["error"]}']) + ' |')
            continue
        cells.append(f'{f["segment_error_before_mean_abs_cm"]:.1f} → '
                     f'{f["segment_error_after_mean_abs_cm"]:.1f}')
        for m in modes:
            means = []
            for avatar in ('default', 'fitted'):
                got = [r['mean_cm'] for r in doc['results']
                       if (r['body'], r['rig'], r['mode'], r.get('avatar')) ==
                       (f['body'], f['rig'], m, avatar) and r.get('mean_cm') is not None]
                means.append(f'{np.mean(got):.1f}' if got else '—')
            cells.append(' → '.join(means))
        cells.append(f'{f["seconds"]:.0f}')
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def tracking_against_single(results) -> list[dict]:
    """
    Return, per split and avatar, the runs where tracking's mean is above single mode's.

    With the differences (tracking - single, cm) of every run that has both modes, and of each
    seed when the rows ran several (``seed_means_cm``).
    """
    pairs = {}
    for r in results:
        if r.get('mean_cm') is not None and r['mode'] in ('single', 'tracking'):
            key = (r['split'], r.get('avatar', 'default'), r['clip'], r['body'], r['rig'])
            pairs.setdefault(key, {})[r['mode']] = r
    out = {}
    for (split, avatar, *_), both in pairs.items():
        if len(both) < 2:
            continue
        entry = out.setdefault((split, avatar), {'split': split, 'avatar': avatar, 'runs': 0,
                                                 'differences_cm': [], 'seed_differences_cm': []})
        entry['runs'] += 1
        s, t = both['single'], both['tracking']
        entry['differences_cm'].append(t['mean_cm'] - s['mean_cm'])
        seeds = zip(s.get('seed_means_cm', []), t.get('seed_means_cm', []))
        entry['seed_differences_cm'] += [b - a for a, b in seeds]
    for entry in out.values():
        entry['worse'] = sum(d > 0 for d in entry['differences_cm'])
    return list(out.values())


def format_summary(doc) -> str:
    lines = []
    for c in tracking_against_single(doc['results']):
        d = np.array(c['differences_cm'])
        worse = d[d > 0]
        line = (f'{c["split"]:8s} {c["avatar"]:7s}: tracking worse than single mode on '
                f'{c["worse"]} of {c["runs"]} runs')
        if len(worse):
            line += f' (by {worse.min():.2f}-{worse.max():.2f} cm)'
        line += f'; tracking - single {d.mean():+.2f} cm on average'
        seeds = np.array(c['seed_differences_cm'])
        if len(seeds) > len(d):
            line += (f'; per seed, tracking worse in {int((seeds > 0).sum())} of {len(seeds)} '
                     'run-seeds')
        lines.append(line)
    for s in doc['summary']:
        lines.append(f'{s["split"]:8s} {s["mode"]:8s} {s.get("avatar", "default"):7s}: mean '
                     f'{s["mean_cm"]:.1f} cm over '
                     f'{s["rows"]} '
                     f'clip/body/rig runs (median of medians {s["median_cm"]:.1f}, worst frame '
                     f'{s["max_cm"]:.1f}); avatar segment lengths off by '
                     f'{s["segment_error_mean_abs_cm"]:.1f} '
                     'cm on average')
    return '\n'.join(lines)
