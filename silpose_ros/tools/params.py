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
``silpose params``.

The nodes' parameters, from the one schema (:mod:`silpose_ros.pipeline.params`).

    silpose params                      # every parameter: node(s), type, default, allowed values,
    live or not silpose params --write-config DIR   # (re)write DIR/camera_sync.yaml,
    estimator.yaml, preset_*.yaml silpose params --check DIR          # exit 1 if the files in DIR
    are not the generated ones

The files in ``config/`` are generated: change the schema, then run
``silpose params --write-config config``.
"""

from __future__ import annotations

from pathlib import Path
import sys


def add_arguments(parser):
    parser.add_argument(
        '--write-config', metavar='DIR', help='write the generated parameter files into DIR'
    )
    parser.add_argument(
        '--check', metavar='DIR', help='compare the parameter files in DIR with the generated ones'
    )


def run(args) -> int:
    from silpose_ros.pipeline import params

    if args.write_config:
        for path in params.write_config(args.write_config):
            print(f'wrote {path}')
        return 0
    if args.check:
        stale = [
            name
            for name, text in params.config_files().items()
            if not (Path(args.check) / name).is_file()
            or (Path(args.check) / name).read_text() != text
        ]
        for name in stale:
            sys.stderr.write(
                f'silpose params: {Path(args.check) / name} is not the generated file; run '
                f'silpose params --write-config {args.check}\n'
            )
        return 1 if stale else 0
    print(f'{"node":<22} {"parameter":<28} {"type":<5} {"default":<22} {"allowed":<24} '
          f'{"changes":<9} what it does')
    for p in params.PARAMETERS:
        shown = params.default(p.nodes[0], p.name)
        print(
            f'{"/".join(p.nodes):<22} {p.name:<28} {p.type.__name__:<5} {str(shown):<22} '
            f'{p.allowed():<24} {"live" if p.live else "read-only":<9} {p.text}'
        )
    return 0
