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
The avatar's shape parameters: the fittable body dimensions of a model file.

Parsing the ``shape`` list of a model file, the stretches and radius factors a shape applies to
the nominal geometry, and the YAML dumper that
:meth:`silpose_ros.core.avatar.AvatarModel.to_yaml` writes with.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import yaml


@dataclass(frozen=True)
class Stretch:
    """A piecewise-linear stretch of one link frame along one axis (a segment's length)."""

    link: str
    axis: int  # 0, 1, 2: x, y, z
    start: float  # nominal coordinates along the axis (before the height scaling)
    end: float
    mirror: bool  # also the mirrored span (-start, -end): a width about the midline


@dataclass(frozen=True)
class ShapeParameter:
    """
    One fittable dimension of the body.

    ``height`` is the body's height in metres; every other parameter is a factor on the nominal
    geometry of the file (1 = as given): a segment length (its ``stretches``) or the radii of a
    group of parts (``radii``, part names).
    """

    name: str
    default: float
    lower: float
    upper: float
    stretches: tuple = ()
    radii: tuple = ()


SHAPE_AXES = {'x': 0, 'y': 1, 'z': 2}
DEFAULT_SHAPE_BOUNDS = (0.75, 1.25)  # factors: +-25 % of the file's geometry
# metres: the body heights an avatar (and every height option and parameter) accepts
HEIGHT_RANGE = (0.8, 2.4)


class _FlowDumper(yaml.SafeDumper):
    """Write numbers and short lists like the hand-written avatar file does."""


def _float_representer(dumper, value):
    return dumper.represent_scalar('tag:yaml.org,2002:float', repr(float(value)))


_FlowDumper.add_representer(float, _float_representer)
_FlowDumper.add_representer(np.float64, _float_representer)


def _rounded(value: float) -> float:
    return float(f'{float(value):.6g}')


def _shape_entries(spec: dict) -> list:
    # Imported here: avatar imports this module, and AvatarError is avatar's.
    from silpose_ros.core.avatar import AvatarError

    entries = spec.get('shape') or []
    if not isinstance(entries, list):
        raise AvatarError('shape: expected a list of shape parameters')
    return entries


def _expanded_names(entry: dict) -> list[str]:
    """Return the parameter names of one ``shape`` entry (two for an asymmetric left/right)."""
    name = str(entry['name'])
    if entry.get('symmetric', True) or '{side}' not in repr(entry):
        return [name]
    return [f'left_{name}', f'right_{name}']


def _substitute(entry: dict, side: str) -> dict:
    def sub(v):
        if isinstance(v, str):
            return v.replace('{side}', side)
        if isinstance(v, list):
            return [sub(x) for x in v]
        if isinstance(v, dict):
            return {k: sub(x) for k, x in v.items()}
        return v
    return sub(dict(entry))


def _parse_shape(spec: dict, nominal_height: float, where: str):
    """Return (ShapeParameter tuple, {name: file value}) of a model file's ``shape`` list."""
    from silpose_ros.core.avatar import AvatarError

    params, values = [], {}
    try:
        entries = _shape_entries(spec)
    except AvatarError as exc:
        raise AvatarError(f'{where}: {exc}') from None
    for i, entry in enumerate(entries):
        try:
            _parse_entry(entry, i, where, nominal_height, params, values)
        except AvatarError:
            raise
        except (TypeError, ValueError, KeyError, AttributeError) as exc:
            # what the checks below leave: a stretch or radius entry of the wrong type
            raise AvatarError(
                f"{where}: shape[{i}]: field 'stretch' or 'radius' is malformed "
                f'({type(exc).__name__}: {exc})'
            ) from None
    if 'height' not in values:  # every model has a height: nominal_height unless told
        params.insert(0, ShapeParameter('height', nominal_height, *HEIGHT_RANGE))
        values['height'] = nominal_height
    return tuple(params), values


def _finite(value, where: str, field: str) -> float:
    """Return ``value`` as a finite float; AvatarError names ``field`` otherwise."""
    from silpose_ros.core.avatar import AvatarError

    try:
        number = float(value)
    except (TypeError, ValueError, OverflowError):
        raise AvatarError(f"{where}: field '{field}' must be a number, got {value!r}") from None
    if not np.isfinite(number):
        raise AvatarError(f"{where}: field '{field}' must be finite, got {value!r}")
    return number


def _parse_entry(entry, i: int, where: str, nominal_height: float, params: list, values: dict):
    """Add the shape parameter(s) of the ``shape`` list's entry ``i`` to params and values."""
    from silpose_ros.core.avatar import AvatarError

    sw = f'{where}: shape[{i}]'
    if not isinstance(entry, dict) or 'name' not in entry:
        raise AvatarError(f'{sw}: expected a mapping with a name')
    names = _expanded_names(entry)
    for side, name in zip(('left', 'right') if len(names) == 2 else (None,), names):
        e = _substitute(entry, side) if side else entry
        sw = f'{where}: shape parameter {name!r}'
        is_height = name == 'height'
        default = _finite(e.get('value', nominal_height if is_height else 1.0), sw, 'value')
        bounds = e.get('bounds', HEIGHT_RANGE if is_height else DEFAULT_SHAPE_BOUNDS)
        if not isinstance(bounds, (list, tuple)) or len(bounds) != 2:
            raise AvatarError(f"{sw}: field 'bounds' must be [lower, upper], got {bounds!r}")
        lo, hi = (_finite(v, sw, 'bounds') for v in bounds)
        if not (0 < lo <= hi):
            raise AvatarError(
                f'{sw}: bounds must satisfy 0 < lower <= upper, got [{lo}, {hi}]'
            )
        stretches = []
        for st in e.get('stretch', []) if not is_height else []:
            try:
                span = [float(v) for v in st['span']]
                axis = SHAPE_AXES[st.get('axis', 'z')]
                links = st['link'] if isinstance(st['link'], list) else [st['link']]
            except (KeyError, TypeError, ValueError) as exc:
                raise AvatarError(
                    f'{sw}: a stretch needs link, axis (x, y or z) and span [start, end] '
                    f'({exc})'
                ) from None
            if len(span) != 2 or span[0] == span[1]:
                raise AvatarError(f'{sw}: span must be [start, end] with start != end')
            mirror = bool(st.get('mirror', False))
            for link in links:
                for sl in (['left', 'right'] if '{side}' in link else [None]):
                    stretches.append(Stretch(link.replace('{side}', sl) if sl else link, axis,
                                             span[0], span[1], mirror))
        radii = []
        for part in e.get('radius', []) if not is_height else []:
            for sl in (['left', 'right'] if '{side}' in part else [None]):
                radii.append(part.replace('{side}', sl) if sl else part)
        if name in values:
            raise AvatarError(f'{sw}: declared twice')
        params.append(ShapeParameter(name, default, lo, hi, tuple(stretches), tuple(radii)))
        values[name] = default


def _shape_maps(params, values):
    """
    Return (stretch(link, point) -> point, {part: radius factor}) for these shape values.

    Stretches add up: each moves a nominal point by its own displacement. A factor of exactly 1
    changes nothing, so the file's geometry is reproduced bit for bit.
    """
    active = [(st, values[p.name]) for p in params for st in p.stretches
              if values[p.name] != 1.0 and p.name != 'height']
    by_link: dict = {}
    for st, f in active:
        by_link.setdefault(st.link, []).append((st, f))
    radius = {}
    for p in params:
        if p.name != 'height' and values[p.name] != 1.0:
            for part in p.radii:
                radius[part] = radius.get(part, 1.0) * values[p.name]

    def stretch(link: str, point: np.ndarray) -> np.ndarray:
        todo = by_link.get(link)
        if not todo:
            return point
        out = np.array(point, dtype=float)
        for st, f in todo:
            t = point[st.axis]
            spans = [(st.start, st.end)] + ([(-st.start, -st.end)] if st.mirror else [])
            for s0, s1 in spans:
                u = (t - s0) / (s1 - s0)
                if u > 1.0:
                    out[st.axis] += (s1 - s0) * (f - 1.0)
                elif u > 0.0:
                    out[st.axis] += (t - s0) * (f - 1.0)
        return out

    return stretch, radius


def _shaped_end(end: np.ndarray, link: str, stretch, radius_factor) -> np.ndarray:
    out = np.empty(4)
    out[:3] = stretch(link, end[:3])
    out[3] = end[3] * radius_factor if radius_factor is not None else end[3]
    return out
