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
Parameter and rig files a new user gets wrong: one line naming the file, the key and the fix.

Every run here stops before the (missing) input is read.
"""

from pathlib import Path

import pytest
from rig_fixtures import qca_text, RIG
from silpose_ros.cli import main


REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def cam01_rig(tmp_path, capsys):
    qca = tmp_path / 'Calib.qca.txt'
    qca.write_text(qca_text(RIG))
    rig = tmp_path / 'rig.yaml'
    assert main(['rig', 'import', 'qualisys', str(qca), '-o', str(rig)]) == 0
    capsys.readouterr()
    return rig


def _fit_body(tmp_path, *extra):
    return main(['fit-body', str(tmp_path / 'no_bag'), '-o', str(tmp_path / 'p.yaml'), *extra])


def _one_line(capsys) -> str:
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and 'Traceback' not in err, err
    return err.strip()


def test_a_preset_with_another_rig_uses_all_its_cameras(cam01_rig, tmp_path, capsys):
    mine = tmp_path / 'mine.yaml'
    mine.write_text(f'/**:\n  ros__parameters:\n    rig_file: "{cam01_rig}"\n')
    preset = REPO / 'config' / 'preset_balanced.yaml'
    assert _fit_body(tmp_path, '--params', str(preset), '--params', str(mine)) == 1
    err = _one_line(capsys)
    assert 'no_bag' in err and 'cameras' not in err  # it got as far as the input


def test_cameras_not_in_the_rig_name_them_their_file_and_the_fix(cam01_rig, tmp_path, capsys):
    mine = tmp_path / 'mine.yaml'
    mine.write_text(f'/**:\n  ros__parameters:\n    rig_file: "{cam01_rig}"\n'
                    '    cameras: [cam_01, cam_front_left, cam_02]\n')
    assert _fit_body(tmp_path, '--params', str(mine)) == 1
    err = _one_line(capsys)
    assert (f'cameras (set in {mine}): cam_front_left is not in the rig (its cameras: cam_01, '
            'cam_02, cam_03, cam_04); ') in err, err
    assert 'set cameras to names of the rig, or remove the cameras line' in err
    assert _fit_body(tmp_path, '--params', str(mine), '--cameras', 'cam_09', 'cam_08') == 1
    err = _one_line(capsys)
    assert '--cameras: cam_09, cam_08 are not in the rig (its cameras: cam_01' in err, err
    assert 'leave --cameras out' in err


def test_a_relative_rig_file_names_its_parameter_file_and_the_path_tried(
        cam01_rig, tmp_path, capsys, monkeypatch):
    """rig_file: rig.yaml in a parameter file is read from the folder you run in (README)."""
    mine = tmp_path / 'mine.yaml'
    mine.write_text('/**:\n  ros__parameters:\n    rig_file: rig.yaml\n')
    (tmp_path / 'elsewhere').mkdir()
    monkeypatch.chdir(tmp_path / 'elsewhere')
    assert _fit_body(tmp_path, '--params', str(mine)) == 1
    err = _one_line(capsys)
    assert err.startswith(f'silpose fit-body: error: {mine}: /**: ') and (
        f'rig_file: rig.yaml: no such rig file: {Path.cwd() / "rig.yaml"} (a relative path is '
        'taken from the folder you run in)') in err, err
    assert 'camera_sync' not in err, err  # the file has no such section
    monkeypatch.chdir(tmp_path)  # the rig file's folder: it loads, and the run gets to the input
    assert _fit_body(tmp_path, '--params', str(mine)) == 1
    assert 'no_bag' in _one_line(capsys)


@pytest.mark.parametrize('which', ['rig', 'params'])
def test_malformed_yaml_is_one_line_file_line_col(which, tmp_path, capsys):
    broken = tmp_path / 'broken.yaml'
    broken.write_text('cameras:\n  - name: a\n    pose: {position: [0, 0, 1]\n')
    params = broken
    if which == 'rig':
        params = tmp_path / 'mine.yaml'
        params.write_text(f'/**:\n  ros__parameters:\n    rig_file: "{broken}"\n')
    rc = _fit_body(tmp_path, '--params', str(params))
    err = _one_line(capsys)
    assert rc == 1 and f'{broken}:4:1: not valid YAML: ' in err, err
    assert '<unicode string>' not in err and '(while parsing a flow mapping at 3:11)' in err


def test_a_typo_in_a_node_section_stops_the_offline_tools(tmp_path, capsys):
    typo = tmp_path / 'typo.yaml'
    typo.write_text('estimator:\n  ros__parameters:\n    restartz: 4\n'
                    'robot_state_publisher:\n  ros__parameters:\n    publish_frequency: 5.0\n')
    want = (f"--params {typo}: section 'estimator': unknown parameter 'restartz' (did you mean "
            'restarts?); correct the key, or pass --allow-unknown-params to ignore it')
    wildcard = tmp_path / 'all.yaml'  # /** is read by every node: other nodes' keys are no error
    wildcard.write_text('/**:\n  ros__parameters:\n    robot_description: x\n')
    assert main(['fit-body', str(tmp_path / 'no_bag'), '-o', str(tmp_path / 'p.yaml'),
                 '--params', str(wildcard)]) == 1
    assert 'note: unknown parameters' in capsys.readouterr().err
    for cmd in (['fit-body', str(tmp_path / 'no_bag'), '-o', str(tmp_path / 'p.yaml')],
                ['process-bag', str(tmp_path / 'no_bag'), str(tmp_path / 'out')],
                ['process-video', str(tmp_path / 'no_videos'), str(tmp_path / 'out')]):
        assert main([*cmd, '--params', str(typo)]) == 1, cmd
        err = _one_line(capsys)
        assert want in err and 'robot_state_publisher' not in err, err
        main([*cmd, '--params', str(typo), '--allow-unknown-params'])
        err = capsys.readouterr().err
        assert 'note: unknown parameters' in err and 'estimator.restartz' in err, err
    from silpose_ros.tools import demo

    args = [None] * 4
    with pytest.raises(ValueError, match="section 'estimator': unknown parameter 'restartz'"):
        demo._node_parameters(_demo_args(typo, False, *args))
    assert demo._node_parameters(_demo_args(typo, True, *args))['estimator'] == {}
    assert 'unknown parameter estimator.restartz' in capsys.readouterr().err


def _demo_args(path, allow, mode, resolution, nover, nlimit):
    import argparse

    return argparse.Namespace(params=[str(path)], allow_unknown_params=allow, mode=mode,
                              resolution=resolution, nover=nover, nlimit=nlimit)


def test_silpose_run_checks_the_file_the_same_way(tmp_path):
    from silpose_ros.ros.launcher import check_params

    typo = tmp_path / 'typo.yaml'
    typo.write_text('estimator:\n  ros__parameters:\n    restartz: 4\n')
    assert "section 'estimator': unknown parameter 'restartz'" in check_params(typo)
    assert check_params(typo, allow_unknown=True) == ''  # the nodes then warn and run
    broken = tmp_path / 'broken.yaml'
    broken.write_text('estimator:\n  ros__parameters:\n    nover: [3\n')
    assert check_params(broken).startswith(f'{broken}:4:1: not valid YAML: ')  # no RCLError


def _process_bag(tmp_path, *extra):
    return main(['process-bag', str(tmp_path / 'no_bag'), str(tmp_path / 'out'), *extra])


def _param_file(path, node, text):
    path.write_text(f'{node}:\n  ros__parameters:\n    {text}\n')
    return path


@pytest.mark.parametrize('value', ['100x100', '1000x750', '60x45', '7x5000'])
def test_a_resolution_out_of_range_names_its_file_and_section(tmp_path, capsys, value):
    """README "Resolution": 4:3, width 80..640; set under estimator:, named so."""
    other = _param_file(tmp_path / 'a.yaml', 'camera_sync', 'slop: 0.02')
    bad = _param_file(tmp_path / 'r.yaml', 'estimator', f'resolution: "{value}"')
    for cmd in (['process-bag', str(tmp_path / 'no_bag'), str(tmp_path / 'out')],
                ['fit-body', str(tmp_path / 'no_bag'), '-o', str(tmp_path / 'p.yaml')]):
        assert main([*cmd, '--params', str(other), '--params', str(bad)]) == 1
        err = _one_line(capsys)
        assert (f"error: {bad}: estimator: parameter 'resolution': resolution must be 4:3, width "
                f'80..640') in err and f'got {value}' in err, err
        assert 'camera_sync' not in err and str(other) not in err, err
    assert _process_bag(tmp_path, '--resolution', value) == 1
    assert "error: --resolution: parameter 'resolution': resolution must be 4:3" in _one_line(
        capsys)


def test_a_bad_value_names_the_file_that_set_it_once(tmp_path, capsys):
    a = _param_file(tmp_path / 'a.yaml', 'estimator', 'nover: 3')
    prange = _param_file(tmp_path / 'prange.yaml', 'estimator', 'nover: -3')
    assert _process_bag(tmp_path, '--params', str(a), '--params', str(prange)) == 1
    err = _one_line(capsys)
    assert f"error: {prange}: estimator: parameter 'nover' = -3 is out of range" in err, err
    assert err.count(str(prange)) == 1 and str(a) not in err
    assert _process_bag(tmp_path, '--params', str(a), '--nover', '-3') == 1  # the option's
    assert "error: --nover: parameter 'nover' = -3" in _one_line(capsys)
    sync = _param_file(tmp_path / 's.yaml', 'camera_sync', 'resolution: "320x240"')
    est = _param_file(tmp_path / 'e.yaml', 'estimator', 'resolution: "160x120"')
    assert _process_bag(tmp_path, '--params', str(sync), '--params', str(est)) == 1
    err = _one_line(capsys)
    assert (f"camera_sync.resolution ('320x240', in {sync}) and estimator.resolution "
            f"('160x120', in {est}) differ") in err, err


def test_a_value_from_the_wildcard_section_names_that_section(tmp_path, capsys):
    """A value set under /** was reported as camera_sync's, a section the file did not have."""
    wild = tmp_path / 'studio.yaml'
    wild.write_text('/**:\n  ros__parameters:\n    resolution: "100x100"\n')
    assert _process_bag(tmp_path, '--params', str(wild)) == 1
    err = _one_line(capsys)
    assert f"error: {wild}: /**: parameter 'resolution': resolution must be 4:3" in err, err
    assert 'camera_sync' not in err and 'estimator' not in err, err
    both = tmp_path / 'both.yaml'
    both.write_text('/**:\n  ros__parameters:\n    resolution: "320x240"\n'
                    'estimator:\n  ros__parameters:\n    resolution: "160x120"\n')
    assert _process_bag(tmp_path, '--params', str(both)) == 1
    assert (f"camera_sync.resolution ('320x240', in {both}, section '/**') and "
            f"estimator.resolution ('160x120', in {both}) differ") in _one_line(capsys)


def test_silpose_run_names_the_file_of_a_bad_value_once(tmp_path):
    from silpose_ros.ros.launcher import check_params

    bad = _param_file(tmp_path / 'int.yaml', 'estimator', 'body_height: 2')
    problem = check_params(bad)
    assert problem.startswith(f"{bad}: estimator: parameter 'body_height' = 2 has the wrong type")
    assert problem.count(str(bad)) == 1, problem


def test_every_command_takes_a_preset_by_name_from_any_directory(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # config/ is not here
    for cmd in (['process-bag', 'no_bag', 'out'], ['process-video', 'no_videos', 'out'],
                ['fit-body', 'no_bag', '-o', 'p.yaml']):
        assert main([*cmd, '--params', 'balanced', '--params', 'accurate']) == 1, cmd
        err = _one_line(capsys)
        assert 'no_' in err and 'parameter file' not in err, err  # it got as far as the input
        assert main([*cmd, '--params', 'balancd']) == 1
        err = _one_line(capsys)
        assert ('error: --params balancd: no such parameter file, and no preset (the presets: '
                'fast, balanced, accurate, live); looked for balancd') in err, err
        assert 'config' not in err, err  # a name that is no preset's is no shipped file
    # silpose run says it as the offline tools do: it named no --params before
    assert main(['run', '--params', 'balancd']) == 2
    assert _one_line(capsys) == (
        'silpose run: error: --params balancd: no such parameter file, and no preset (the '
        'presets: fast, balanced, accurate, live); looked for balancd')
    from silpose_ros.pipeline.presets import find_param_file
    from silpose_ros.ros.launcher import check_params

    assert check_params(find_param_file('balanced')) == ''  # what silpose run starts with
    bad = _param_file(tmp_path / 'bad.yaml', 'estimator', 'nover: -3')
    assert main(['run', '--params', str(bad)]) == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]  # after a discovery warning, if any
    assert last.startswith(f"silpose run: error: {bad}: estimator: parameter 'nover' = -3"), last
