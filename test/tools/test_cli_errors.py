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

"""A bad file or value given to a silpose command: one line that names it, not a traceback."""

from silpose_ros import cli


def test_a_binary_avatar_file_is_one_line_naming_it(tmp_path, capsys):
    bad = tmp_path / 'person.yaml'
    bad.write_bytes(bytes(range(128, 256)) * 3)
    assert cli.main(['urdf', '--avatar', str(bad)]) == 1
    err = capsys.readouterr().err
    assert err.startswith('silpose urdf: error: ') and 'person.yaml: not a text avatar file' in err
    assert 'Traceback' not in err


def test_urdf_height_names_the_option(capsys):
    assert cli.main(['urdf', '--height', '-1']) == 2
    assert '--height must be 0 or 0.8 .. 2.4 m, got -1' in capsys.readouterr().err
