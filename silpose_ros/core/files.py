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

"""Reading the YAML files users hand us, with errors that name the file and what is wrong."""

from __future__ import annotations

from pathlib import Path

import yaml


def read_yaml(path: str | Path, what: str, error: type[Exception]):
    """
    Return the parsed content of the YAML file ``path``.

    ``error`` (the caller's exception class) is raised naming the file when it cannot be read, is
    not text, or is not valid YAML; ``what`` says which kind of file it should have been.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise error(f'{path}: cannot read {what} ({exc.strerror or exc})') from None
    except UnicodeDecodeError as exc:
        raise error(f'{path}: not a text {what} ({exc.reason} at byte {exc.start})') from None
    return parse_yaml(text, str(path), error)


def parse_yaml(text: str, source: str, error: type[Exception]):
    """
    Return the parsed YAML ``text``; ``error`` names ``source`` when it is not valid YAML.

    The message is one line, 'FILE:LINE:COL: not valid YAML: <problem> (<context> at LINE:COL)'.
    """
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise error(yaml_error_text(exc, source)) from None


def yaml_error_text(exc: Exception, source: str) -> str:
    """Return PyYAML's error ``exc`` as one line: 'FILE:LINE:COL: not valid YAML: problem'."""
    mark = getattr(exc, 'problem_mark', None)
    problem = getattr(exc, 'problem', None)
    if mark is None or not problem:
        return f'{source}: not valid YAML: {" ".join(str(exc).split())}'
    text = f'{source}:{mark.line + 1}:{mark.column + 1}: not valid YAML: {problem}'
    context, at = getattr(exc, 'context', None), getattr(exc, 'context_mark', None)
    if context:
        where = f' at {at.line + 1}:{at.column + 1}' if at is not None else ''
        text += f' ({context}{where})'
    return text
