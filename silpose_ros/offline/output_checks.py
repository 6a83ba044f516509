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
The checks of ``silpose process-bag``'s output paths, made before any work.

OUTPUT, --csv, --json and the fitted avatar must not lie in INPUT, nor replace a file unless
--overwrite (or --resume) says so.
"""

from __future__ import annotations

from pathlib import Path

from silpose_ros.offline.settings import ProcessBagError


def check_new_files(paths, overwrite: bool, error: type[Exception] = ProcessBagError) -> None:
    """
    Refuse, before any work, an output file that is a directory or would replace a file.

    ``paths`` are (option, path) pairs (option '' for a positional or -o output named by its
    path alone); an existing file is replaced only with ``overwrite`` (--overwrite). ``error`` is
    the caller's exception class.
    """
    for option, path in paths:
        if path is None:
            continue
        label = f'{option} {path}' if option else str(path)
        if Path(path).is_dir():
            raise error(f'{label} is a directory; give a file name')
        if Path(path).exists() and not overwrite:
            raise error(f'{label} exists already; pass --overwrite to replace it')


def check_side_outputs(args, inp: Path, out: Path) -> None:
    """
    Refuse a --csv or --json file inside INPUT or OUTPUT, or one that would replace a file.

    An existing file is replaced only with --overwrite, or with --resume (which continues it).
    """
    from silpose_ros.bag import overlaps_input

    for option, value in (('--csv', args.csv), ('--json', args.json)):
        if not value:
            continue
        path = Path(value).resolve()
        if overlaps_input(path, inp.resolve()):
            raise ProcessBagError(
                f'refusing to write {option} {value}: it lies in the input {inp}'
            )
        if path == out.resolve() or out.resolve() in path.parents:
            raise ProcessBagError(
                f'refusing to write {option} {value} inside the output bag {out}; put it beside it'
            )
        if path.is_dir():
            raise ProcessBagError(f'{option} {value} is a directory; give a file name')
        if path.exists() and not (args.overwrite or args.resume):
            raise ProcessBagError(
                f'{option} {value} exists already; pass --overwrite to replace it'
            )


FITTED_BODY = '.avatar.yaml'  # the suffix --fit-body adds to OUTPUT's name


def fitted_body_path(out: Path) -> Path:
    """Return where ``--fit-body`` writes the fitted avatar: OUTPUT.avatar.yaml beside OUTPUT."""
    return out.with_name(out.name + FITTED_BODY)


def check_fit_outputs(args, inp: Path, out: Path) -> None:
    """
    Refuse, before any work, a fitted avatar file that would land in INPUT or replace a file.

    --overwrite replaces it; with --resume an existing one is reused (the resumed frames were
    estimated with it).
    """
    from silpose_ros.bag import overlaps_input
    from silpose_ros.offline.fit_body import MIN_SETS

    if not args.fit_body:
        if args.fit_sets is not None:
            raise ProcessBagError('--fit-sets needs --fit-body')
        return
    if args.fit_sets is not None and args.fit_sets < MIN_SETS:
        raise ProcessBagError(f'--fit-sets must be >= {MIN_SETS}, got {args.fit_sets}')
    if args.fit_rounds < 1:
        raise ProcessBagError(f'--fit-rounds must be >= 1, got {args.fit_rounds}')
    yaml_path = fitted_body_path(out)
    for path in (yaml_path, yaml_path.with_suffix('.urdf')):
        if overlaps_input(path.resolve(), inp.resolve()):
            raise ProcessBagError(f'refusing to write {path}: it lies in the input {inp}')
        if path.is_dir():
            raise ProcessBagError(f'{path} is a directory; the fitted avatar goes there')
        if path.exists() and not (args.overwrite or args.resume):
            raise ProcessBagError(
                f'{path} exists already (a fitted avatar); pass --overwrite to replace it'
            )


def check_output_location(inp: Path, out: Path) -> None:
    """
    Refuse, before any work, an OUTPUT that is, holds or lies inside INPUT.

    (whatever --overwrite says); the rule is silpose_ros.bag's (beside a bare .db3/.mcap is fine),
    on the paths with links resolved.
    """
    from silpose_ros.bag import overlaps_input

    if overlaps_input(out.resolve(), inp.resolve()):
        raise ProcessBagError(
            f'refusing to write {out}: it would overwrite or write into the input {inp}'
        )
