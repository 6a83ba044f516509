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
Property-based fuzz tests of the parameter files and their values (issue 10).

The shipped config/*.yaml are mutated; reading them (:func:`read_param_files`), refusing unknown
keys and resolving each node's values must succeed or raise ParamFileError / ParameterError in one
line that names the file and the parameter, never another exception.
"""

from pathlib import Path

from fuzz_mutations import check_error, FUZZ, mutated, mutated_text
from hypothesis import given, settings, strategies as st
from silpose_ros.pipeline import params as P
import yaml


CONFIG = Path(__file__).resolve().parents[2] / 'config'
FILES = {p.name: yaml.safe_load(p.read_text()) for p in sorted(CONFIG.glob('*.yaml'))}
ERRORS = (P.ParamFileError, P.ParameterError)


def _read(path, keys=()):
    try:
        files = P.read_param_files([path])
        for node in P.NODES:
            files.values(node)
        files.refuse_unknown()
    except Exception as exc:  # noqa: B902 - the property: only the parameter errors, naming both
        check_error(exc, ERRORS, path, keys)


def test_shipped_files_resolve():
    files = P.read_param_files(sorted(CONFIG.glob('*.yaml')))
    files.refuse_unknown()
    for node in P.NODES:
        assert files.values(node)


@settings(FUZZ, max_examples=60)
@given(st.sampled_from(sorted(FILES)), st.data())
def test_mutated_param_file(tmp_path, name, data):
    spec, keys = mutated(data.draw, FILES[name], n_max=2)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(spec))
    _read(path, keys)


@FUZZ
@given(st.sampled_from(sorted(FILES)), st.data())
def test_mutated_param_text(tmp_path, name, data):
    path = tmp_path / name
    path.write_bytes(mutated_text(data.draw, (CONFIG / name).read_text()))
    _read(path)


@FUZZ
@given(st.sampled_from(sorted(FILES)), st.sampled_from([5, 0.5, True, None, '']))
def test_key_that_is_no_name(tmp_path, name, key):
    """A key that YAML reads as a number, true or null is an unknown parameter, named."""
    spec = FILES[name]
    node = next(iter(spec))
    spec = {node: {'ros__parameters': {**spec[node]['ros__parameters'], key: 1}}}
    path = tmp_path / name
    path.write_text(yaml.safe_dump(spec))
    _read(path)
    files = P.read_param_files([path])
    assert str(key) in ' '.join(files.unknown)


@FUZZ
@given(st.sampled_from(P.NODES), st.data())
def test_resolve_values(node, data):
    """Each parameter given a value of any type: resolved, or ParameterError naming it."""
    from fuzz_mutations import JUNK

    name = data.draw(st.sampled_from(sorted(P.for_node(node))))
    value = data.draw(JUNK)
    try:
        P.resolve(node, {name: value})
    except Exception as exc:  # noqa: B902 - the property: only ParameterError, naming it
        check_error(exc, P.ParameterError, f"parameter '{name}'")
