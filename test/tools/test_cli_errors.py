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

import pytest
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


def test_export_body_height_names_the_option_not_the_avatar_file(tmp_path, capsys):
    studio = tmp_path / 'studio'
    studio.mkdir()
    out = str(tmp_path / 'x.bvh')
    for bad in ('5', '-1', 'nan'):
        assert cli.main(['export', str(studio), out, '--body-height', bad]) == 1
        err = capsys.readouterr().err.strip()
        assert err.startswith(f'silpose export: error: --body-height {bad}: ') and (
            '0.8 .. 2.4 m' in err and 'avatar.yaml' not in err), err
    # 0 is the avatar file's own height, as for the parameter: on to the input
    assert cli.main(['export', str(studio), out, '--body-height', '0']) == 1
    assert 'not a rosbag2 directory' in capsys.readouterr().err
    assert not (tmp_path / 'x.bvh').exists()


def test_export_files_may_follow_an_option(monkeypatch, capsys):
    # `silpose export out --rate 25 walk.bvh` said 'silpose: error: unrecognized arguments:
    # walk.bvh': argparse ends a FILE ... list at the first option
    from silpose_ros.tools import export

    seen = []
    monkeypatch.setattr(export, 'run', lambda args: seen.append(args) or 0)
    argv = ['export', 'out', '--rate', '25', 'a.bvh', '-o', 'b.trc', 'c.csv', '--overwrite']
    assert cli.main(argv) == 0
    (args,) = seen
    assert (args.input, args.files, args.output, args.rate, args.overwrite) == (
        'out', ['a.bvh', 'c.csv'], ['b.trc'], 25.0, True)
    assert args.command == 'export'
    for bad, text in ((['export', 'out', '--bogus', 'a.bvh'], 'unrecognized arguments: --bogus'),
                      (['export'], 'the following arguments are required: INPUT\n'),
                      (['process-bag', 'a', 'b', 'c'],  # other commands parse as before
                       'silpose: error: unrecognized arguments: c')):
        with pytest.raises(SystemExit) as info:
            cli.main(bad)
        assert info.value.code == 2 and text in capsys.readouterr().err
