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
The presets: Table 1's schedules (and the live one) for both nodes, and where their files are.

No ROS here. :data:`PRESETS` gives each preset's values where they differ from the defaults;
``silpose params --write-config config`` writes them as ``config/preset_<name>.yaml``, which the
package installs in ``share/silpose_ros/config``. Every ``--params`` (``silpose run``,
process-bag, process-video, fit-body, demo, bench, silhouette-quality) takes a file or a preset's
name, through :func:`find_param_file`.
"""

from __future__ import annotations

from pathlib import Path
import sys


PACKAGE = 'silpose_ros'

# Table 1's rows (README): the presets differ from the defaults in these values only.
PRESETS = {
    'fast': (
        'Table 1 row 3 (160x120, nover 2, nlimit 1): the cheapest schedule, live tracking.',
        {'resolution': '160x120', 'nover': 2, 'nlimit': 1},
    ),
    'balanced': (
        'Table 1 row 11 (160x120, nover 10, nlimit 5): good accuracy at interactive rates.',
        {'resolution': '160x120', 'nover': 10, 'nlimit': 5},
    ),
    'accurate': (
        "Table 1 row 14 (320x240, nover 50, nlimit 5): the paper's most accurate schedule at a "
        'size '
        'a CPU affords (row 13, 640x480, is 2-4x slower again).',
        {'resolution': '320x240', 'nover': 50, 'nlimit': 5},
    ),
    'live': (
        'tracking at 30 Hz on two cores (issue 13): 160x120, nover 3, nlimit 2, no swap check, '
        'fresh searches of 4 chains; see README "Live at 30 Hz".',
        {'resolution': '160x120', 'nover': 3, 'nlimit': 2, 'tracking_swap_check': False,
         'recovery_restarts': 4},
    ),
}
# What every --params help says after 'parameter file(s) ...', so each names the presets.
PARAMS_HELP = f'or a preset by name ({", ".join(PRESETS)}), from any directory'


def share_dirs() -> list[Path]:
    """
    Where this package's share/ files may be.

    The ament index, the Python prefix, the source tree.
    """
    dirs = []
    try:
        from ament_index_python.packages import get_package_share_directory

        dirs.append(Path(get_package_share_directory(PACKAGE)))
    except Exception:  # noqa: BLE001 - not a ROS install, or the package is not in its index
        pass
    dirs.append(Path(sys.prefix) / 'share' / PACKAGE)
    dirs.append(Path(__file__).resolve().parents[2])  # source checkout / editable install
    return dirs


def preset_of(value) -> str | None:
    """
    Return the preset a ``--params`` value names (``balanced``, ``preset_balanced.yaml``), or None.

    None for a file that exists where it is given: that is the user's file, whatever its name.
    """
    value = str(value)
    if Path(value).expanduser().is_file():
        return None
    for name in PRESETS:
        if value in (name, f'preset_{name}.yaml'):
            return name
    return None


def find_param_file(value) -> Path:
    """
    Return the parameter file a ``--params`` value names: a path, else a preset's file.

    A preset's name (``balanced``) or its file's name (``preset_balanced.yaml``) is looked for in
    ``config/`` of :func:`share_dirs`, so it works from any directory. Any other value is only
    that path: a bare ``estimator.yaml`` missing here is not the shipped defaults, which would
    run without a word about the file the user meant. FileNotFoundError lists the presets and
    where it looked.
    """
    value = str(value)
    p = Path(value).expanduser()
    if p.is_file():
        return p
    preset, tried = preset_of(value), []
    if preset is not None:
        for d in share_dirs():
            cand = d / 'config' / f'preset_{preset}.yaml'
            tried.append(str(cand))
            if cand.is_file():
                return cand
    looked = list(dict.fromkeys([str(p)] + tried))  # an absolute path is the same in every dir
    raise FileNotFoundError(
        f'{value}: no such parameter file, and no preset (the presets: {", ".join(PRESETS)}); '
        f'looked for {", ".join(looked)}'
    )
