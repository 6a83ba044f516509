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
Write and read OpenSim's marker trajectory files (``.trc``) of the avatar's keypoints.

No ROS here. The file is OpenSim's tab-separated layout: ``PathFileType 4 (X/Y/Z) <name>``; the
keys ``DataRate CameraRate NumFrames NumMarkers Units OrigDataRate OrigDataStartFrame
OrigNumFrames`` and their values; the marker names (each over its three columns); ``X1 Y1 Z1 ...``;
a blank line; then ``Frame#`` (from 1), ``Time`` (s from the first frame) and the coordinates.

Axes are OpenSim's ground frame, y up: OpenSim's (X, Y, Z) = REP 103's (x, z, -y), i.e. X forward,
Y up, Z to the right. Units are metres (``Units m``) unless asked otherwise (``mm``). A frame
without an estimate has empty cells, which OpenSim reads as missing markers (NaN).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from silpose_ros.core.export_motion import ExportError

# OpenSim's (X, Y, Z) from REP 103's (x, y, z): X = x (forward), Y = z (up), Z = -y (right).
REP_TO_OPENSIM = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
UNITS = {'m': 1.0, 'mm': 1000.0}


@dataclass
class Trc:
    """A read TRC file: points in the file's axes and units, NaN where a cell is empty."""

    rate_hz: float
    units: str
    names: list
    frame_numbers: np.ndarray  # (F,) int
    times_s: np.ndarray  # (F,)
    points: np.ndarray  # (F, M, 3)
    header: dict


def trc_text(names, points: np.ndarray, rate_hz: float, units: str = 'm',
             file_name: str = 'motion.trc') -> str:
    """
    Return the TRC file of ``points`` (F, M, 3): REP 103 world coordinates in metres, NaN = none.

    Frame i is at i / ``rate_hz`` seconds.
    """
    if units not in UNITS:
        raise ExportError(f'TRC units must be one of {", ".join(UNITS)}, got {units!r}')
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 3 or pts.shape[1:] != (len(names), 3):
        raise ExportError(f'points must be (frames, {len(names)}, 3), got {pts.shape}')
    pts = pts @ REP_TO_OPENSIM.T * UNITS[units]
    n, m = pts.shape[:2]
    digits = 6 if units == 'm' else 3
    rate = f'{rate_hz:.6g}'
    lines = [
        f'PathFileType\t4\t(X/Y/Z)\t{file_name}',
        'DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame'
        '\tOrigNumFrames',
        f'{rate}\t{rate}\t{n}\t{m}\t{units}\t{rate}\t1\t{n}',
        'Frame#\tTime\t' + '\t'.join(f'{k}\t\t' for k in names),
        '\t\t' + '\t'.join(f'X{i}\tY{i}\tZ{i}' for i in range(1, m + 1)),
        '',
    ]
    for f in range(n):
        cells = [str(f + 1), f'{f / rate_hz:.6f}']
        cells += ['' if not np.isfinite(v) else f'{v:.{digits}f}' for v in pts[f].reshape(-1)]
        lines.append('\t'.join(cells))
    return '\n'.join(lines) + '\n'


def parse_trc(text: str, source: str = '<trc>') -> Trc:
    """Parse a TRC file as OpenSim's TRCFileAdapter does (empty cells are NaN)."""
    lines = text.splitlines()
    if len(lines) < 5 or not lines[0].startswith('PathFileType'):
        raise ExportError(f'{source}: not a TRC file (no PathFileType line)')
    header = dict(zip(lines[1].split('\t'), lines[2].split('\t')))
    try:
        rate = float(header['DataRate'])
        m = int(header['NumMarkers'])
        n = int(header['NumFrames'])
        units = header['Units']
    except (KeyError, ValueError) as exc:
        raise ExportError(f'{source}: bad header ({exc})') from None
    names = [c for c in lines[3].split('\t')[2:] if c]
    if len(names) != m:
        raise ExportError(f'{source}: NumMarkers {m} but {len(names)} marker names')
    rows = [ln.split('\t') for ln in lines[5:] if ln.strip()]
    if len(rows) != n:
        raise ExportError(f'{source}: NumFrames {n} but {len(rows)} rows')
    pts = np.full((n, m, 3), np.nan)
    frames, times = np.zeros(n, dtype=int), np.zeros(n)
    for i, row in enumerate(rows):
        row = row + [''] * (2 + 3 * m - len(row))
        frames[i], times[i] = int(row[0]), float(row[1])
        pts[i] = np.array([float(c) if c.strip() else np.nan for c in row[2:2 + 3 * m]]).reshape(
            m, 3)
    return Trc(rate, units, names, frames, times, pts, header)
