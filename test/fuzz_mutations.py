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
Mutations of valid input files for the parsers' property-based fuzz tests (hypothesis).

A test starts from a valid parsed file (a dict), mutates it (:func:`mutated`: a key dropped, a
value replaced by junk of the wrong type, NaN, inf, a huge or negative number, an empty or nested
list) or mutates its text (:func:`mutated_text`: truncated, bytes inserted, random bytes), and
checks with :func:`check_error` that the parser either succeeds or raises one of its user-facing
error types, whose one-line message names the file.
"""

import copy
import math

from hypothesis import HealthCheck, settings, strategies as st


FUZZ = settings(
    max_examples=100, deadline=None, derandomize=True, database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

_SCALARS = st.one_of(
    st.none(), st.booleans(),
    st.sampled_from([0, -1, 1, 3, 2 ** 31, -(2 ** 63), 10 ** 30]),
    st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, 1e308, -1e-308, 0.5]),
    st.integers(-10 ** 6, 10 ** 6), st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(['', 'x', 'nan', '3', '1e999', 'plumb_bob', '\u00e9\u2603', '[1, 2]']),
)
JUNK = st.recursive(
    _SCALARS,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4),
        st.dictionaries(st.sampled_from(['rows', 'cols', 'data', 'x', 'name', 'a']), inner,
                        max_size=3),
    ),
    max_leaves=6,
)


def _children(node):
    if isinstance(node, dict):
        return list(node)
    if isinstance(node, list):
        return list(range(len(node)))
    return []


def mutated(draw, spec, n_max=3):
    """
    Return (a deep copy of ``spec`` with 1..``n_max`` mutations, the keys of the paths changed).

    ``draw`` is hypothesis' ``data.draw``. Each mutation walks from the root to a random node and
    drops it, replaces it by junk, empties or truncates a list or appends junk to it.
    """
    spec = copy.deepcopy(spec)
    keys = []
    for _ in range(draw(st.integers(1, n_max))):
        node, path = spec, []
        while True:
            kids = _children(node)
            if not kids or (path and draw(st.integers(0, 3)) == 0):
                break
            key = draw(st.sampled_from(kids))
            path.append(key)
            if not _children(node[key]):
                break
            node = node[key]
        if not path:
            return draw(JUNK), []
        parent = spec
        for key in path[:-1]:
            parent = parent[key]
        last = path[-1]
        action = draw(st.sampled_from(['drop', 'junk', 'junk', 'empty', 'truncate', 'append']))
        value = parent[last]
        if action == 'drop' and isinstance(parent, dict):
            del parent[last]
        elif action == 'empty' and isinstance(value, (list, dict)):
            parent[last] = type(value)()
        elif action == 'truncate' and isinstance(value, list) and value:
            parent[last] = value[:draw(st.integers(0, len(value) - 1))]
        elif action == 'append' and isinstance(value, list):
            value.append(draw(JUNK))
        else:
            parent[last] = draw(JUNK)
        keys += [k for k in path if isinstance(k, str)]
    return spec, keys


def mutated_text(draw, text: str) -> bytes:
    """Return the bytes of ``text`` truncated, with bytes inserted or replaced, or random bytes."""
    data = text.encode()
    action = draw(st.sampled_from(['truncate', 'insert', 'replace', 'random']))
    if action == 'random':
        return draw(st.binary(max_size=200))
    at = draw(st.integers(0, len(data)))
    if action == 'truncate':
        return data[:at]
    junk = draw(st.one_of(st.binary(min_size=1, max_size=8),
                          st.sampled_from([b'\0', b':', b'- ', b'{', b'[', b'"', b'<', b'\xff',
                                           b'\n  ', b'&a', b'*b', b'!!python/object'])))
    if action == 'insert':
        return data[:at] + junk + data[at:]
    return data[:at] + junk + data[at + len(junk):]


def check_error(exc: BaseException, allowed, source, keys=()) -> None:
    """
    Fail unless ``exc`` is a user-facing error whose one-line message names ``source``.

    ``keys`` (the mutated fields) are what the message should name: when given, one of them, or
    a phrase about the whole file, must be in it.
    """
    text = str(exc)
    assert isinstance(exc, allowed), f'{type(exc).__name__} leaked: {text}'
    assert str(source) in text, f'the message does not name {source}: {text}'
    assert '\n' not in text, f'not one line: {text!r}'
    if keys:
        assert any(str(k) in text for k in keys) or any(
            w in text for w in WHOLE_FILE), f'names none of the fields {keys}: {text}'


# Messages about the file as a whole (no single field to name).
WHOLE_FILE = ('not valid YAML', 'not a text', 'at the top level', 'expected a mapping',
              'cannot see any part', 'must be unique', 'no camera sections',
              'not an OpenCV FileStorage', 'not valid TOML', 'not a Qualisys',
              'cannot tell which world axis is up', 'projects to', 'faces away',
              # a reference to what a changed field defined (the avatar's links, parts)
              'is not a link', 'is not a part', 'not defined by an earlier joint',
              'keypoints missing', 'defined twice')
