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
Export estimated motion to BVH, TRC, C3D and CSV (``process-bag --export``, ``silpose export``).

The format comes from the file's extension. Files are checked before any work (not in the input,
not inside the output bag, no existing file without --overwrite) and written under
``<name>.partial``, then moved into place. The motion goes on a uniform frame grid
(:func:`silpose_ros.core.export_motion.to_grid`); a frame without an estimate holds the last pose
in BVH (which has no way to say "missing"), has blank cells in TRC and invalid points (residual
-1) in C3D.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np
from silpose_ros.core.export_bvh import bvh_text
from silpose_ros.core.export_c3d import c3d_available, NEEDS, write_c3d
from silpose_ros.core.export_motion import ExportError, held, Motion, to_grid
from silpose_ros.core.export_trc import trc_text
from silpose_ros.core.stamps import NS_PER_S
from silpose_ros.offline.settings import ProcessBagError

FORMATS = {'.bvh': 'bvh', '.trc': 'trc', '.c3d': 'c3d', '.csv': 'csv'}
EMPTY_FRAMES = {
    'bvh': 'hold the last estimated pose (the first one before it)',
    'trc': 'have blank cells (missing markers)',
    'c3d': 'have invalid points (residual -1)',
    'csv': 'have no row',
}
AXES = {
    'bvh': 'y up, cm (REP 103 x, y, z -> BVH z, x, y)',
    'trc': 'OpenSim ground: X forward, Y up, Z right; m',
    'c3d': 'REP 103 world, z up; mm',
    'csv': 'REP 103 world, z up; m, rad, ns',
}
JOINT_STATES = '/joint_states'
KEYPOINT_TOLERANCE = 1e-5  # m: a --csv holds its keypoints to 1 um, its joint values exactly


def export_format(path: Path, formats=('bvh', 'trc', 'c3d'), option: str = '--export') -> str:
    fmt = FORMATS.get(path.suffix.lower())
    if fmt == 'csv' and fmt not in formats:  # process-bag's own --csv writes every column
        raise ProcessBagError(
            f'{option} {path}: a CSV is written with --csv {path} (one row per estimated set); '
            f'{option} takes ' + ', '.join(f'.{f}' for f in formats)
        )
    if fmt not in formats:
        raise ProcessBagError(
            f'{option} {path}: the extension says no format; use '
            + ', '.join(f'.{f}' for f in formats)
        )
    return fmt


def check_exports(paths, inp: Path, out: Path | None, overwrite: bool,
                  formats=('bvh', 'trc', 'c3d'), option: str = '--export',
                  forced: str | None = None) -> list:
    """
    Return [(path, format)] for the export files, or refuse one before any work.

    ``forced``: the format of every file, whatever its extension. Refused: an unknown extension,
    a file in INPUT or inside the output bag, a directory, the same file twice, an existing file
    without --overwrite, a .c3d without the c3d package.
    """
    from silpose_ros.bag import overlaps_input

    targets, seen = [], set()
    for value in paths:
        path = Path(value)
        fmt = forced or export_format(path, formats, option)
        real = path.resolve()
        if overlaps_input(real, inp.resolve()):
            raise ProcessBagError(
                f'refusing to write {option} {value}: it lies in the input {inp}'
            )
        if out is not None and (real == out.resolve() or out.resolve() in real.parents):
            raise ProcessBagError(
                f'refusing to write {option} {value} inside the output bag {out}; put it beside it'
            )
        if path.is_dir():
            raise ProcessBagError(f'{option} {value} is a directory; give a file name')
        if real in seen:
            raise ProcessBagError(f'{option} {value} is given twice')
        if path.exists() and not overwrite:
            raise ProcessBagError(
                f'{option} {value} exists already; pass --overwrite to replace it'
            )
        if fmt == 'c3d' and not c3d_available():
            raise ProcessBagError(f'{option} {value}: {NEEDS}')
        seen.add(real)
        targets.append((path, fmt))
    return targets


def write_exports(targets, motion: Motion, model, rate_hz: float | None = None,
                  residuals: dict | None = None, avatar_file=None) -> list[dict]:
    """
    Write every (path, format) of ``targets``; return one report per file.

    ``residuals``: stamp -> residual, for the CSV's residual column; ``avatar_file``: the file
    of ``model`` (None: the built-in avatar), for its avatar_file column.
    """
    grid = to_grid(motion, rate_hz)
    filled, n_held = held(grid.poses)
    points = model.keypoints_of(filled)
    points[grid.empty] = np.nan
    reports = []
    for path, fmt in targets:
        tmp = path.with_name(path.name + '.partial')
        try:
            if fmt == 'bvh':
                tmp.write_text(bvh_text(model, filled, grid.frame_time))
            elif fmt == 'trc':
                tmp.write_text(trc_text(model.keypoint_names, points, grid.rate_hz,
                                        file_name=path.name))
            elif fmt == 'c3d':
                write_c3d(tmp, model.keypoint_names, points, grid.rate_hz)
            else:
                _write_csv(tmp, motion, model, residuals or {}, avatar_column(avatar_file))
            os.replace(tmp, path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        frames = int(motion.valid.sum()) if fmt == 'csv' else grid.frames
        reports.append({
            'file': str(path), 'format': fmt, 'frames': frames,
            'estimated': int((~grid.empty).sum()), 'empty': int(grid.empty.sum()),
            'rate_hz': grid.rate_hz, 'start_ns': grid.start_ns,
            'empty_frames': EMPTY_FRAMES[fmt], 'axes_units': AXES[fmt], 'notes': grid.notes,
        })
    return reports


def report_line(r: dict) -> str:
    empty = f'; {r["empty"]} empty frames {r["empty_frames"]}' if r['empty'] else ''
    if r['format'] == 'csv':
        return f'wrote {r["file"]}: {r["frames"]} rows'
    return (f'wrote {r["file"]} ({r["format"].upper()}, {r["axes_units"]}): {r["frames"]} frames '
            f'at {r["rate_hz"]:.6g} Hz{empty}')


def csv_columns(model) -> list[str]:
    """Return the CSV's columns: integer-ns key first, unit suffixes on every value."""
    cols = ['stamp_ns', 'stamp_s']
    cols += [f'{j.name}_{"m" if j.type == "prismatic" else "rad"}' for j in model.joints]
    for k in model.keypoint_names:
        cols += [f'{k}_x_m', f'{k}_y_m', f'{k}_z_m']
    # cameras_missing: the cameras a degraded set lacked, space-separated ('' for a full set);
    # avatar_file: the body the rows were estimated with (avatar_column), so that an export of a
    # CSV moved away from its output bag and OUTPUT.avatar.yaml still finds that body
    return cols + ['residual', 'evaluations', 'compute_s', 'cameras_missing', 'avatar_file']


def avatar_column(avatar_file) -> str:
    """Return the CSV's avatar_file value: the file as an absolute path, '' for the built-in."""
    return str(Path(avatar_file).resolve()) if avatar_file else ''


def stamp_seconds(ns: int) -> str:
    """Return ``ns`` as exact decimal seconds (no float rounding: 9 digits after the point)."""
    sign, ns = ('-', -int(ns)) if ns < 0 else ('', int(ns))
    return f'{sign}{ns // NS_PER_S}.{ns % NS_PER_S:09d}'


def csv_values(stamp_ns: int, pose, keypoints, residual='', evaluations='', seconds='',
               missing='', avatar='') -> list:
    row = [str(int(stamp_ns)), stamp_seconds(stamp_ns)]
    row += [repr(float(v)) for v in pose]
    row += [f'{float(v):.6f}' for v in np.asarray(keypoints).reshape(-1)]
    return row + [residual, evaluations, seconds, missing, avatar]


def _write_csv(path: Path, motion: Motion, model, residuals: dict, avatar: str) -> None:
    ok = motion.valid
    kps = model.keypoints_of(motion.poses[ok]) if ok.any() else []
    with path.open('w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(csv_columns(model))
        for s, q, kp in zip(motion.stamps_ns[ok], motion.poses[ok], kps):
            res = residuals.get(int(s))
            w.writerow(csv_values(int(s), q, kp, '' if res is None else repr(float(res)),
                                  avatar=avatar))


def motion_from_bag(path: Path, model, extra_stamps=()) -> tuple[Motion, dict]:
    """
    Return (the motion of an output bag's /joint_states, residual per stamp).

    ``extra_stamps``: stamps of sets without an estimate (empty frames).
    """
    from silpose_ros.bag import BagError, open_reader

    frames = [(s, None) for s in extra_stamps]
    residuals = {}
    try:
        with open_reader(path) as bag:
            if JOINT_STATES not in bag.topics:
                raise ExportError(f'{path} has no {JOINT_STATES} (is it an output of '
                                  'silpose process-bag?)')
            for m in bag.messages([JOINT_STATES], decode=True):
                frames.append((m.log_time_ns, _by_name(list(m.msg.name), m.msg.position, model,
                                                       f'{path} {JOINT_STATES}')))
            if '/estimator/residual' in bag.topics:
                for m in bag.messages(['/estimator/residual'], decode=True):
                    residuals[m.log_time_ns] = float(m.msg.data)
    except BagError as exc:
        raise ExportError(f'cannot read {path}: {exc}') from None
    return Motion.from_frames(model.dof, frames), residuals


class ResultsCsv:
    """A ``--csv`` of process-bag / process-video, read once: its path, header and rows."""

    def __init__(self, path: Path, head: list, rows: list):
        self.path, self.head, self.rows = path, head, rows

    @property
    def avatar_file(self) -> str | None:
        """Return the body its rows name (avatar_file column; None: the built-in or unsaid)."""
        if 'avatar_file' not in self.head:
            return None  # written before the column was
        col = self.head.index('avatar_file')
        return next((r[col] for r in self.rows if len(r) > col and r[col]), None)


# a row stamped further than this (in frames) from a frame is on another clock or rate
GRID_TOLERANCE = 0.1


def csv_rate(stamps) -> float | None:
    """Return a CSV's row rate, Hz, from its median stamp interval (None: under two rows)."""
    gaps = np.diff(np.unique(np.asarray(stamps, dtype=float)))
    return float(1.0 / np.median(gaps)) if gaps.size else None


def off_grid(stamps, rate: float) -> tuple[int, float, str]:
    """
    Return the rows between the frames of ``rate`` Hz: (count, largest offset, spacing in words).

    Frame k is at k / rate s; rows may skip frames (every 5th frame is on the grid). The offset
    is in frames; the words are ``'its rows are 16.67 ms apart (60 Hz) and '``, or ''.
    """
    t = np.asarray(stamps, dtype=float) * rate
    off = np.abs(t - np.round(t))
    bad = int(np.sum(off > GRID_TOLERANCE))
    ours = csv_rate(stamps) if bad else None
    apart = f'its rows are {1000 / ours:.4g} ms apart ({ours:.4g} Hz) and ' if ours else ''
    return bad, float(off.max()) if off.size else 0.0, apart


def read_results_csv(path) -> ResultsCsv:
    """Return the CSV at ``path`` parsed; the one reader of it each run passes on."""
    path = Path(path)
    with path.open(newline='') as fh:
        rows = list(csv.reader(fh))
    if not rows or 'stamp_ns' not in rows[0]:
        raise ExportError(f'{path}: no stamp_ns column (not a --csv of process-bag or '
                          'process-video)')
    return ResultsCsv(path, rows[0], rows[1:])


def _joint_columns(head: list, model) -> list:
    """Return each joint's column in ``head`` (None where it has none; old unit-less too)."""
    cols = []
    for j in model.joints:
        unit = 'm' if j.type == 'prismatic' else 'rad'
        name = next((c for c in (f'{j.name}_{unit}', j.name) if c in head), None)
        cols.append(None if name is None else head.index(name))
    return cols


def motion_from_csv(table: ResultsCsv, model) -> tuple[Motion, dict]:
    """Return (the motion of a ``--csv`` file, residual per stamp); old unit-less headers too."""
    path, head, rows = table.path, table.head, table.rows
    cols = _joint_columns(head, model)
    if None in cols:
        raise ExportError(f'{path}: no column for joint {model.joints[cols.index(None)].name!r}; '
                          'pass the avatar the motion was estimated with (--avatar)')
    key, res = head.index('stamp_ns'), head.index('residual') if 'residual' in head else None
    frames, residuals = [], {}
    for n, row in enumerate(rows, start=2):
        try:
            stamp = int(row[key])
            frames.append((stamp, [float(row[c]) for c in cols]))
            if res is not None and row[res]:
                residuals[stamp] = float(row[res])
        except (ValueError, IndexError):
            raise ExportError(f'{path}:{n}: not a row of numbers') from None
    return Motion.from_frames(model.dof, frames), residuals


def csv_motion(path, avatar=None, height: float | None = None, use: str = 'the files',
               height_option: str | None = '--body-height'):
    """
    Return (model, avatar file, notes, Motion, residuals) of a results CSV, read once.

    The body as :func:`motion_avatar` finds it; OSError, ExportError and AvatarError name the file.
    """
    table = read_results_csv(path)
    model, found, notes = motion_avatar(table, avatar, height, use, height_option)
    motion, residuals = motion_from_csv(table, model)
    return model, found, notes, motion, residuals


def csv_keypoint_gap(table: ResultsCsv, model, rows_checked: int = 200) -> float | None:
    """
    Return how far (m) the CSV's own keypoint columns lie from ``model``'s at its joint values.

    None: the CSV has no keypoint columns, so it cannot tell; inf: ``model`` lacks its joints or
    keypoints. Up to ``rows_checked`` rows, spread over the file.
    """
    head, rows = table.head, table.rows
    names = [f'{k}_{a}_m' for k in model.keypoint_names for a in 'xyz']
    cols = _joint_columns(head, model)
    joints = {head[c] for c in cols if c is not None}
    if not any(c.endswith('_x_m') and c not in joints for c in head):
        return None  # joint values only (root_x_m is a joint)
    if None in cols or any(n not in head for n in names):
        return float('inf')
    kcols = [head.index(n) for n in names]
    poses, points = [], []
    for row in rows[::max(1, -(-len(rows) // rows_checked))]:
        try:
            poses.append([float(row[c]) for c in cols])
            points.append([float(row[c]) for c in kcols])
        except (ValueError, IndexError):
            continue  # motion_from_csv names the bad row
    if not poses:
        return None
    got = model.keypoints_of(np.array(poses)).reshape(len(poses), -1)
    return float(np.max(np.abs(got - np.array(points))))


def motion_avatar(inp, avatar=None, height: float | None = None, use: str = 'the files',
                  height_option: str | None = '--body-height'):
    """
    Return (the avatar INPUT's motion was estimated with, its file or None, [(level, text)]).

    ``inp``: an output bag's path, or a :class:`ResultsCsv` (read once, by the caller, who goes
    on to :func:`motion_from_csv` with it).

    The one rule (README, "Export"): ``avatar`` (and ``height``) when given; else, for an output
    bag, the fitted body ``--fit-body`` wrote beside it (OUTPUT.avatar.yaml); for a ``--csv``,
    the first that reproduces the CSV's own keypoint columns of: the body its avatar_file column
    names (or a file of that name beside the CSV, moved with it), the built-in avatar, a fitted
    body in the CSV's folder (``*.avatar.yaml``). A CSV whose keypoints the avatar used does not
    reproduce, or whose named body is not found, gets a warning: ``use`` would not be its body.
    ``use``: what the caller makes with the body ('the files', 'the comparison', 'the figure');
    ``height_option``: how its user gives a body height (None: not at all), for the warning.
    """
    from silpose_ros.core.avatar import AvatarModel
    from silpose_ros.offline.output_checks import fitted_body_path

    if not isinstance(inp, ResultsCsv):
        if avatar is None and fitted_body_path(inp).exists():
            avatar = fitted_body_path(inp)
            return (AvatarModel.load(avatar, height=height), avatar,
                    [('note', f'using the fitted body beside the bag, {avatar}')])
        return AvatarModel.load(avatar, height=height), avatar, []
    model = AvatarModel.load(avatar, height=height)
    if avatar is None:
        return _csv_body(inp, model, height, use, height_option)
    gap = csv_keypoint_gap(inp, model)
    if gap is None or gap <= KEYPOINT_TOLERANCE:
        return model, avatar, []
    scaled = f' (scaled to {height:g} m)' if height else ''
    return model, avatar, [('warning', (
        f"{inp.path}'s keypoints {_off(gap)} {avatar}'s{scaled} at its joint values: its rows "
        f'were estimated with another body, and this one is used for {use}'))]


def _csv_body(table: ResultsCsv, builtin, height, use: str, height_option):
    """Return motion_avatar's answer for a CSV without ``--avatar``; ``builtin``: that body."""
    from silpose_ros.core.avatar import AvatarError, AvatarModel
    from silpose_ros.offline.output_checks import FITTED_BODY

    inp, named = table.path, table.avatar_file
    places = []
    if named:  # where it was written, else moved along with the CSV
        where = Path(named) if Path(named).is_absolute() else inp.parent / named
        # absolute: a CSV given as 'run.csv' beside its body would name that file twice
        places = list(dict.fromkeys([where, inp.parent.absolute() / where.name]))
    missing = [p for p in places if not p.is_file()]
    gone = (f'which is not there (looked for {" and ".join(map(str, missing))})'
            if len(missing) == len(places) else 'which does not give its keypoints')

    def using(path):
        why = (f'it reproduces the keypoints of {inp}' if path not in places else
               f'the body {inp} names (avatar_file)' if path == places[0] else
               f'{inp} names {named} (avatar_file), and this is the file of that name beside it')
        return [('note', f'using the fitted body {path}: {why}')]

    gap = csv_keypoint_gap(table, builtin)
    if gap is None:  # no keypoint columns to tell the body by: the name, else the built-in
        found = next((p for p in places if p not in missing), None)
        if found is not None:
            return AvatarModel.load(found, height=height), found, using(found)
        if not named:
            return builtin, None, []
    elif not named and gap <= KEYPOINT_TOLERANCE:
        return builtin, None, []
    else:
        fitted = sorted(p for p in inp.parent.glob('*' + FITTED_BODY) if p not in places)
        for path in places + [None] + fitted:
            try:
                body = builtin if path is None else AvatarModel.load(path, height=height)
                if csv_keypoint_gap(table, body) > KEYPOINT_TOLERANCE:
                    continue
            except (AvatarError, ExportError, OSError):
                continue
            if path is None:
                return builtin, None, [('note', (
                    f'{inp} names the body {named} (avatar_file), {gone}, but the built-in '
                    'avatar gives its keypoints: it is used'))]
            return body, path, using(path)
    scaled = f' (scaled to {height:g} m)' if height else ''
    # a run of the built-in avatar at another body_height differs from it only by its height
    other = (f', or the body height the run used ({height_option}'
             + (f'; {height:g} m is not it)' if height else ')')) if height_option else ''
    if named:
        return builtin, None, [('warning', (
            f'{inp} was estimated with the body {named} (its avatar_file column), {gone}; the '
            f'built-in one{scaled} is used for {use}, with other proportions. Give that body: '
            f'--avatar FILE (process-bag --fit-body writes it beside its output bag as '
            f'OUTPUT{FITTED_BODY}){other}'))]
    return builtin, None, [('warning', (
        f"{inp}'s keypoints {_off(gap)} the built-in avatar's{scaled} at its joint values and "
        f'no fitted body {inp.parent / ("*" + FITTED_BODY)} reproduces them: its rows were '
        f'estimated with another body; the built-in one{scaled} is used for {use}. Give the '
        f'body: --avatar OUTPUT.avatar.yaml (what process-bag --fit-body wrote){other}'))]


def _off(metres: float) -> str:
    return f'are up to {metres * 1000:.1f} mm off' if np.isfinite(metres) else 'do not match'


def _by_name(names: list, values, model, where: str) -> np.ndarray:
    missing = [n for n in model.joint_names if n not in names]
    if missing:
        raise ExportError(f'{where}: the avatar has joints the messages lack '
                          f'({", ".join(missing)}); pass the avatar the motion was estimated '
                          'with (--avatar)')
    return np.array([values[names.index(n)] for n in model.joint_names], dtype=np.float64)


def export_output(targets, out: Path, model, no_estimate, state: dict, say) -> list[dict]:
    """
    Write ``process-bag --export`` files from the finished OUTPUT bag; return their reports.

    ``no_estimate``: stamps of the sets this run found without an estimate. A failure is put in
    ``state['error']`` (the bag stays as written).
    """
    if not targets:
        return []
    try:
        motion, _ = motion_from_bag(out, model, no_estimate)
        reports = write_exports(targets, motion, model)
    except (ExportError, OSError) as exc:
        if 'no estimated frame' in str(exc):
            say(f'note: no --export written: {exc}')
            return []
        state['error'] = state['error'] or f'--export: {exc}'
        return []
    for r in reports:
        say(report_line(r))
        for n in r['notes']:
            say(f'note: {r["file"]}: {n}')
    return reports
