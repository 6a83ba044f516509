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
Property-based fuzz tests of the avatar file loader (issue 10).

The shipped avatar is mutated; :meth:`AvatarModel.load` must load it or raise AvatarError in one
line that names the file and the field, never another exception.
"""

from importlib import resources

from fuzz_mutations import check_error, FUZZ, mutated, mutated_text
from hypothesis import given, strategies as st
from silpose_ros.core.avatar import AvatarError, AvatarModel
import yaml


AVATAR = yaml.safe_load((resources.files('silpose_ros') / 'data' / 'avatar.yaml').read_text())


def _load(path, keys=()):
    try:
        AvatarModel.load(path)
    except Exception as exc:  # noqa: B902 - the property: only AvatarError, naming the file
        check_error(exc, AvatarError, path, keys)


def test_valid_file_loads(tmp_path):
    (tmp_path / 'avatar.yaml').write_text(yaml.safe_dump(AVATAR))
    assert AvatarModel.load(tmp_path / 'avatar.yaml').dof == AvatarModel.load().dof


@FUZZ
@given(st.data())
def test_mutated_avatar(tmp_path, data):
    spec, keys = mutated(data.draw, AVATAR)
    path = tmp_path / 'avatar.yaml'
    path.write_text(yaml.safe_dump(spec))
    _load(path, keys)


@FUZZ
@given(st.data())
def test_mutated_avatar_text(tmp_path, data):
    path = tmp_path / 'avatar.yaml'
    path.write_bytes(mutated_text(data.draw, yaml.safe_dump(AVATAR)))
    _load(path)
