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
process-bag --export and silpose export, end to end on a synthetic recording.

A set without a person among the estimated ones: BVH holds the pose before it, TRC leaves it blank,
C3D marks it invalid. The files agree with the output bag's /joint_states, whether written by
process-bag or afterwards from the bag or the CSV; the data-protection refusals of --csv apply.
"""

import csv
import json
import shutil

import bag_fixtures
import numpy as np
from process_bag_scene import params_file, PERIOD, person_stamps, render
import pytest
from silpose_ros import bag as b
from silpose_ros.cli import main as silpose
from silpose_ros.core.bvh import load_bvh
from silpose_ros.core.export_bvh import skeleton
from silpose_ros.core.export_c3d import c3d_available, read_c3d
from silpose_ros.core.export_trc import parse_trc, REP_TO_OPENSIM
from silpose_ros.core.poses import sample_poses
from silpose_ros.offline import process_bag as pb

C3D = c3d_available()  # the C3D parts need the c3d package (.ci/requirements.txt has it)


@pytest.fixture(scope='module')
def recording(world, tmp_path_factory):
    model, rig = world
    p = sample_poses(model, rig, 3, seed=3)
    frames = render(world, [p[0], None, p[1], p[2]])  # the second set shows nobody
    root = tmp_path_factory.mktemp('export_in')
    return bag_fixtures.write_camera_bag(root / 'in', frames, storage='sqlite3'), frames


@pytest.fixture(scope='module')
def processed(recording, tmp_path_factory):
    bag, frames = recording
    d = tmp_path_factory.mktemp('export_out')
    argv = [str(bag), str(d / 'out'), '--params', str(params_file(d)), '--quiet',
            '--csv', str(d / 'f.csv'), '--json', str(d / 's.json'),
            '--export', str(d / 'm.bvh'), '--export', str(d / 'm.trc')]
    argv += ['--export', str(d / 'm.c3d')] if C3D else []
    assert pb.main(argv) == 0
    return d, person_stamps(frames)


def _joint_states(out, model):
    with b.open_reader(out) as r:
        msgs = list(r.messages(['/joint_states'], decode=True))
    assert all(list(m.msg.name) == model.joint_names for m in msgs)
    return [m.log_time_ns for m in msgs], np.array([m.msg.position for m in msgs])


def test_process_bag_export_files(processed, world, capsys):
    d, stamps = processed
    model, _ = world
    got, q = _joint_states(d / 'out', model)
    assert got == [stamps[0]] + stamps[2:]  # the set without a person has no estimate
    summary = json.loads((d / 's.json').read_text())
    assert [e['format'] for e in summary['exports']] == ['bvh', 'trc'] + ['c3d'] * C3D
    assert all(e['frames'] == 4 and e['empty'] == 1 and e['rate_hz'] == pytest.approx(25)
               for e in summary['exports'])
    assert not list(d.glob('*.partial'))
    # BVH: 4 frames at 25 Hz; the empty one holds the pose before it
    bvh = load_bvh(d / 'm.bvh')
    assert bvh.frames == 4 and bvh.frame_time == pytest.approx(PERIOD * 1e-9)
    np.testing.assert_array_equal(bvh.motion[1], bvh.motion[0])
    pos, _ = bvh.forward(scale=0.01)
    kin = model.forward(q)
    for s in skeleton(model):
        np.testing.assert_allclose(pos[[0, 2, 3], bvh.index(s.name)], kin.link_positions[s.link],
                                   atol=1e-6)
    # TRC: metres in OpenSim's y-up axes, the empty frame blank
    trc = parse_trc((d / 'm.trc').read_text())
    assert trc.frame_numbers.tolist() == [1, 2, 3, 4] and trc.units == 'm'
    np.testing.assert_allclose(trc.times_s, [0, 0.04, 0.08, 0.12])
    assert np.isnan(trc.points[1]).all()
    np.testing.assert_allclose(trc.points[[0, 2, 3]] @ REP_TO_OPENSIM, kin.keypoints, atol=2e-6)
    # C3D: mm, z up, the empty frame's points invalid
    if not C3D:
        pytest.skip('no c3d package: C3D export not checked')
    labels, rate, units, pts = read_c3d(d / 'm.c3d')
    assert labels == model.keypoint_names and rate == 25.0 and units == 'mm'
    assert np.isnan(pts[1]).all()
    np.testing.assert_allclose(pts[[0, 2, 3]], 1000 * kin.keypoints, atol=1e-3)


def test_silpose_export_from_the_bag_and_the_csv(processed, tmp_path, capsys):
    d, _ = processed
    files = [tmp_path / f'b.{x}' for x in ('bvh', 'trc', 'csv') + ('c3d',) * C3D]
    assert silpose(['export', str(d / 'out'), *map(str, files)]) == 0
    err = capsys.readouterr().err
    assert 'hold the last estimated pose' in err and 'blank cells' in err
    # the same files as process-bag wrote: the lost set is a gap of the 25 Hz grid
    assert (tmp_path / 'b.bvh').read_text() == (d / 'm.bvh').read_text()
    assert (tmp_path / 'b.trc').read_text().split('\n', 1)[1] == \
        (d / 'm.trc').read_text().split('\n', 1)[1]
    assert (tmp_path / 'b.csv').read_text().splitlines()[0] == \
        (d / 'f.csv').read_text().splitlines()[0]
    if C3D:
        np.testing.assert_array_equal(read_c3d(tmp_path / 'b.c3d')[3], read_c3d(d / 'm.c3d')[3])
    assert silpose(['export', str(d / 'f.csv'), '-o', str(tmp_path / 'c.bvh')]) == 0
    assert (tmp_path / 'c.bvh').read_text() == (d / 'm.bvh').read_text()
    assert silpose(['export', str(d / 'out'), str(tmp_path / 'x.txt'), '--format', 'trc']) == 0
    assert (tmp_path / 'x.txt').read_text().split('\n', 1)[1] == \
        (d / 'm.trc').read_text().split('\n', 1)[1]


def test_export_refusals(recording, processed, tmp_path, capsys):
    bag, _ = recording
    d, _ = processed
    params = str(params_file(tmp_path))
    cases = [
        (str(bag / 'x.bvh'), 'lies in the input'),
        (str(tmp_path / 'o' / 'x.bvh'), 'inside the output bag'),
        (str(d / 'm.bvh'), 'exists already'),
        (str(tmp_path / 'x.fbx'), 'use .bvh, .trc, .c3d'),
        # silpose export writes a .csv; process-bag has its own --csv, with every column
        (str(tmp_path / 'x.csv'), f'a CSV is written with --csv {tmp_path / "x.csv"} (one row'),
        (str(tmp_path), 'the extension says no format'),
    ]
    for target, why in cases:
        rc = pb.main([str(bag), str(tmp_path / 'o'), '--params', params, '--export', target])
        assert rc == 1 and why in capsys.readouterr().err, target
        assert not (tmp_path / 'o').exists()  # refused before any work
    rc = pb.main([str(bag), str(tmp_path / 'o'), '--params', params, '--export',
                  str(tmp_path / 'a.bvh'), '--export', str(tmp_path / 'a.bvh')])
    assert rc == 1 and 'given twice' in capsys.readouterr().err
    # silpose export: the same rules, and --overwrite replaces
    assert silpose(['export', str(d / 'out'), str(d / 'out' / 'x.bvh')]) == 1
    assert 'lies in the input' in capsys.readouterr().err
    assert silpose(['export', str(d / 'out'), str(d / 'm.bvh')]) == 1
    assert 'exists already' in capsys.readouterr().err
    assert silpose(['export', str(d / 'f.csv'), str(d / 'f.csv'), '--overwrite']) == 1
    assert 'lies in the input' in capsys.readouterr().err
    assert silpose(['export', str(d / 'out')]) == 2
    assert silpose(['export', str(bag), str(tmp_path / 'y.bvh')]) == 1
    assert 'no /joint_states' in capsys.readouterr().err
    keep = tmp_path / 'keep.bvh'
    keep.write_text('mine')
    assert silpose(['export', str(d / 'out'), str(keep), '--overwrite']) == 0
    assert keep.read_text() == (d / 'm.bvh').read_text()


def test_silpose_export_takes_the_fitted_body_beside_the_bag(processed, world, tmp_path, capsys):
    d, _ = processed
    model, _ = world
    shutil.copytree(d / 'out', tmp_path / 'out')
    fitted = model.with_shape(thigh=1.2, shin=1.1)
    fitted.save(tmp_path / 'out.avatar.yaml')
    assert silpose(['export', str(tmp_path / 'out'), str(tmp_path / 'f.bvh')]) == 0
    assert 'using the fitted body beside the bag' in capsys.readouterr().err
    _, q = _joint_states(tmp_path / 'out', model)
    bvh = load_bvh(tmp_path / 'f.bvh')
    pos, _ = bvh.forward(scale=0.01)
    kin = fitted.forward(q)
    np.testing.assert_allclose(pos[[0, 2, 3], bvh.index('left_shin')],
                               kin.link_positions['left_shin'], atol=1e-6)
    assert (tmp_path / 'f.bvh').read_text() != (d / 'm.bvh').read_text()
    # an --avatar that cannot be read is refused, by name
    assert silpose(['export', str(tmp_path / 'out'), str(tmp_path / 'g.bvh'), '--avatar',
                    str(tmp_path / 'builtin.yaml')]) == 1
    assert 'builtin.yaml' in capsys.readouterr().err


def test_a_csv_moved_away_from_its_output_names_the_body_it_was_estimated_with(
        processed, world, tmp_path, capsys):
    d, _ = processed
    model, _ = world
    shutil.copytree(d / 'out', tmp_path / 'out')
    fitted = tmp_path / 'out.avatar.yaml'
    model.with_shape(thigh=1.2, shin=1.1).save(fitted)
    assert silpose(['export', str(tmp_path / 'out'), str(tmp_path / 'bag.bvh')]) == 0
    # the CSV written (or moved) elsewhere: its avatar_file column names the body
    (tmp_path / 'elsewhere').mkdir()
    moved = tmp_path / 'elsewhere' / 'run.csv'
    assert silpose(['export', str(tmp_path / 'out'), str(moved)]) == 0
    with open(moved, newline='') as fh:
        rows = list(csv.DictReader(fh))
    assert {r['avatar_file'] for r in rows} == {str(fitted.resolve())}
    capsys.readouterr()
    assert silpose(['export', str(moved), str(tmp_path / 'elsewhere' / 'a.bvh')]) == 0
    err = capsys.readouterr().err
    assert f'note: using the fitted body {fitted.resolve()}: the body {moved} names' in err, err
    assert (tmp_path / 'elsewhere' / 'a.bvh').read_text() == (tmp_path / 'bag.bvh').read_text()
    # the body moved along with the CSV: found beside it under its name
    fitted.rename(tmp_path / 'elsewhere' / fitted.name)
    assert silpose(['export', str(moved), str(tmp_path / 'elsewhere' / 'b.bvh')]) == 0
    assert (f'{moved} names {fitted.resolve()} (avatar_file), and this is the file of that '
            'name beside it') in capsys.readouterr().err
    assert (tmp_path / 'elsewhere' / 'b.bvh').read_text() == (tmp_path / 'bag.bvh').read_text()
    # gone: the built-in body is not taken silently; the warning names the files and the fix
    (tmp_path / 'elsewhere' / fitted.name).unlink()
    assert silpose(['export', str(moved), str(tmp_path / 'elsewhere' / 'c.bvh')]) == 0
    err = capsys.readouterr().err
    assert (f'warning: {moved} was estimated with the body {fitted.resolve()} (its avatar_file '
            f'column), which is not there (looked for {fitted.resolve()} and '
            f'{tmp_path / "elsewhere" / fitted.name})') in err, err
    assert 'is used for the files, with other proportions' in err and '--avatar FILE' in err
    assert (tmp_path / 'elsewhere' / 'c.bvh').read_text() == (d / 'm.bvh').read_text()


def test_silpose_export_from_a_csv_finds_the_body_of_its_keypoints(processed, world, tmp_path,
                                                                   capsys):
    d, _ = processed
    model, _ = world
    shutil.copytree(d / 'out', tmp_path / 'out')
    model.with_shape(thigh=1.2, shin=1.1).save(tmp_path / 'out.avatar.yaml')
    # another run's fitted body beside it, found first by name, does not give the keypoints
    model.with_shape(thigh=0.9).save(tmp_path / 'a_run.avatar.yaml')
    # the --csv of a run with the fitted body: its keypoints are that body's; written before
    # the avatar_file column was (the body is found by its keypoints)
    assert silpose(['export', str(tmp_path / 'out'), str(tmp_path / 'run.csv'),
                    str(tmp_path / 'bag.bvh')]) == 0
    capsys.readouterr()
    with open(tmp_path / 'run.csv', newline='') as fh:
        rows = [r[:-1] for r in csv.reader(fh)]
    assert rows[0][-1] == 'cameras_missing'
    with open(tmp_path / 'old.csv', 'w', newline='') as fh:
        csv.writer(fh).writerows(rows)
    assert silpose(['export', str(tmp_path / 'old.csv'), str(tmp_path / 'csv.bvh')]) == 0
    err = capsys.readouterr().err
    assert (f'note: using the fitted body {tmp_path / "out.avatar.yaml"}: it reproduces the '
            f'keypoints of {tmp_path / "old.csv"}') in err, err
    assert (tmp_path / 'csv.bvh').read_text() == (tmp_path / 'bag.bvh').read_text()
    # alone in its folder it cannot be told: the built-in body, with a warning naming the fix
    (tmp_path / 'alone').mkdir()
    shutil.copy(tmp_path / 'old.csv', tmp_path / 'alone' / 'old.csv')
    assert silpose(['export', str(tmp_path / 'alone' / 'old.csv'),
                    str(tmp_path / 'alone' / 'x.bvh')]) == 0
    err = capsys.readouterr().err
    assert 'warning: ' in err and 'keypoints are up to ' in err and 'mm off the built-in ' in err
    assert '--avatar OUTPUT.avatar.yaml' in err
    assert (tmp_path / 'alone' / 'x.bvh').read_text() == (d / 'm.bvh').read_text()
    # an --avatar that does not give them is used, with a warning; the built-in CSV has none
    assert silpose(['export', str(tmp_path / 'run.csv'), str(tmp_path / 'y.bvh'), '--avatar',
                    str(tmp_path / 'a_run.avatar.yaml')]) == 0
    assert 'were estimated with another body' in capsys.readouterr().err
    assert silpose(['export', str(d / 'f.csv'), str(tmp_path / 'z.bvh')]) == 0
    assert 'warning' not in capsys.readouterr().err


def test_a_csv_resumed_from_before_the_avatar_file_column_keeps_its_rows(world, tmp_path):
    from types import SimpleNamespace

    from silpose_ros.offline.export import csv_columns, csv_values
    from silpose_ros.offline.output import CsvOutput

    model, _ = world
    q = np.zeros(model.dof)
    path, body = tmp_path / 'f.csv', tmp_path / 'out.avatar.yaml'
    with open(path, 'w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(csv_columns(model)[:-1])
        w.writerow(csv_values(5, q, model.keypoints_of(q[None])[0])[:-1])
    CsvOutput(path, model, SimpleNamespace(estimated={5}), body).close()
    with open(path, newline='') as fh:
        rows = list(csv.DictReader(fh))
    assert [(r['stamp_ns'], r['avatar_file']) for r in rows] == [('5', str(body.resolve()))]
