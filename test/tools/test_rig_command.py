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

"""silpose rig import: writes a rig file that loads; bad input is one line naming the file."""

from dataclasses import replace
import json

from rig_fixtures import opencv_files, qca_text, RIG, write_filestorage
from silpose_ros import cli
from silpose_ros.core.cameras import load_rig


def test_rig_import_writes_a_rig_that_loads(tmp_path, capsys):
    files = [str(f) for f in opencv_files(tmp_path)]
    out = tmp_path / 'rig.yaml'
    rc = cli.main(['rig', 'import', 'opencv', *files, '-o', str(out), '--names', 'a,b,c,d',
                   '--json', str(tmp_path / 'rig.json'), '--calibration-dir',
                   str(tmp_path / 'cams')])
    assert rc == 0, capsys.readouterr().err
    rig = load_rig(out)
    assert rig.names == ['a', 'b', 'c', 'd']
    assert 'calibration: cams/a.yaml' in out.read_text()
    summary = json.loads((tmp_path / 'rig.json').read_text())
    assert [c['name'] for c in summary['cameras']] == ['a', 'b', 'c', 'd']
    assert 'capture volume' in capsys.readouterr().out


def test_rig_import_qualisys(tmp_path, capsys):
    path = tmp_path / 'Calib.qca.txt'
    path.write_text(qca_text(RIG))
    out = tmp_path / 'rig.yaml'
    assert cli.main(['rig', 'import', 'qualisys', str(path), '-o', str(out)]) == 0
    assert load_rig(out).names == ['cam_01', 'cam_02', 'cam_03', 'cam_04']


def test_bad_input_is_one_line_naming_file_and_field(tmp_path, capsys):
    files = opencv_files(tmp_path)
    files[0].write_bytes(bytes(range(256)) * 8)
    rc = cli.main(['rig', 'import', 'opencv', *map(str, files), '-o', str(tmp_path / 'r.yaml')])
    err = capsys.readouterr().err
    assert rc == 1 and 'Traceback' not in err and len(err.strip().splitlines()) == 1
    assert err.startswith('silpose rig: error: ') and 'cam1/config.xml: not an OpenCV' in err
    path = tmp_path / 'Calib.toml'
    path.write_text('[cam_01]\nsize = [640, 480]\nmatrix = [[1, 0]]\n')
    rc = cli.main(['rig', 'import', 'toml', str(path), '-o', str(tmp_path / 'r.yaml')])
    err = capsys.readouterr().err
    assert rc == 1 and len(err.strip().splitlines()) == 1
    assert "Calib.toml: camera 'cam_01': field 'rotation' is missing" in err
    assert not (tmp_path / 'r.yaml').exists()


def test_rig_import_refuses_an_existing_file_unless_overwrite(tmp_path, capsys):
    path = tmp_path / 'Calib.qca.txt'
    path.write_text(qca_text(RIG))
    out = tmp_path / 'rig.yaml'
    out.write_text('old\n')
    rc = cli.main(['rig', 'import', 'qualisys', str(path), '-o', str(out)])
    err = capsys.readouterr().err
    assert rc == 1 and len(err.strip().splitlines()) == 1
    assert f'-o {out} exists already; pass --overwrite to replace it' in err
    assert out.read_text() == 'old\n'
    assert cli.main(['rig', 'import', 'qualisys', str(path), '-o', str(out), '--overwrite']) == 0
    assert load_rig(out).names == ['cam_01', 'cam_02', 'cam_03', 'cam_04']
    assert sorted(p.name for p in tmp_path.iterdir()) == ['Calib.qca.txt', 'rig.yaml']


def test_rig_import_in_a_wrong_unit_exits_1_naming_the_unit_and_writes_nothing(tmp_path, capsys):
    files = [str(f) for f in opencv_files(tmp_path)]  # mm
    out = tmp_path / 'rig.yaml'
    rc = cli.main(['rig', 'import', 'opencv', *files, '-o', str(out), '--units', 'm'])
    err = capsys.readouterr().err
    assert rc == 1 and len(err.strip().splitlines()) == 1, err
    assert 'not a mocap rig' in err and '--units mm gives cameras 8.68 m apart' in err
    assert not out.exists() and list(tmp_path.glob('rig*')) == []


def test_one_camera_far_out_is_a_warning_in_the_import_and_in_process_bag(tmp_path, capsys):
    files = opencv_files(tmp_path)
    cam = RIG[0]
    write_filestorage(files[0], replace(cam, t=cam.t * [1.0, 1.0, 8.0]))  # 35 m back, aimed in
    out = tmp_path / 'rig.yaml'
    assert cli.main(['rig', 'import', 'opencv', *map(str, files), '-o', str(out)]) == 0
    err = capsys.readouterr().err
    assert err.startswith(f"silpose rig: warning: {files[0]}: camera 'cam1': the camera is "
                          '39.6 m from the point the other cameras look at'), err
    # the rig file loads (the nodes log the same warning), and an offline run says it
    params = tmp_path / 'params.yaml'
    params.write_text(f'/**:\n  ros__parameters:\n    rig_file: "{out}"\n')
    assert cli.main(['process-bag', str(tmp_path / 'no_bag'), str(tmp_path / 'o'),
                     '--params', str(params)]) == 1
    err = capsys.readouterr().err
    assert (f"silpose process-bag: warning: {out}: camera 'cam1': the camera is 39.6 m from "
            in err) and 'no_bag' in err.splitlines()[-1], err
