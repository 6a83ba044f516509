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

"""``silpose compare-trc`` on a tiny synthetic TRC: units, axes, frame matching, the mapping."""

import csv
import json

import numpy as np
import pytest
from silpose_ros.cli import main
from silpose_ros.core.anatomy import avatar_keypoints, KEYPOINTS
from silpose_ros.core.avatar import AvatarModel
from silpose_ros.core.poses import sample_poses
from silpose_ros.offline.export import csv_columns, csv_values
from silpose_ros.tools import compare_trc as ct

NAMES = ['RHip', 'LHip', 'Head', 'LShoulder', 'RShoulder', 'LElbow', 'RElbow', 'LWrist',
         'RWrist', 'LKnee', 'RKnee', 'LAnkle', 'RAnkle', 'Nose']


def _trc(path, pos_mm, rate=60):
    """pos_mm: (F, M, 3), Y-up, millimetres."""
    f = pos_mm.shape[0]
    head = ['PathFileType\t4\t(X/Y/Z)\tt.trc',
            'DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate',
            f'{rate}\t{rate}\t{f}\t{len(NAMES)}\tmm\t{rate}',
            'Frame#\tTime\t' + '\t\t\t'.join(NAMES) + '\t\t',
            '\t\t' + '\t'.join(f'{a}{i + 1}' for i in range(len(NAMES)) for a in 'XYZ'), '']
    rows = [f'{i + 1}\t{(i + 1) / rate}\t' + '\t'.join(f'{v:.3f}' for v in pos_mm[i].ravel())
            for i in range(f)]
    path.write_text('\n'.join(head + rows) + '\n')


def _csv(path, stamps, poses, model, keypoints=False, avatar=''):
    """Write a --csv; ``keypoints``: with its keypoint columns, as process-bag writes them."""
    if keypoints:
        with open(path, 'w', newline='') as fh:
            w = csv.writer(fh)
            w.writerow(csv_columns(model))
            for s, q, kp in zip(stamps, poses, model.keypoints_of(poses)):
                w.writerow(csv_values(int(round(s * 1e9)), q, kp, avatar=avatar))
        return
    cols = ['stamp_ns', 'stamp_s'] + [
        f'{j.name}_{"m" if j.type == "prismatic" else "rad"}' for j in model.joints]
    with open(path, 'w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for s, q in zip(stamps, poses):
            w.writerow([int(s * 1e9), f'{s:.9f}'] + [repr(float(v)) for v in q])


def _reference(path, model, poses, rate=60):
    """Write the avatar's anatomical keypoints of ``poses`` as a Y-up TRC in mm."""
    kps = avatar_keypoints(model, poses)
    zup = np.zeros((len(poses), len(NAMES), 3))
    for k, ms in ct.MARKERS.items():
        for m in ms:
            zup[:, NAMES.index(m)] = kps[:, KEYPOINTS.index(k)]
    _trc(path, 1000 * zup[..., [1, 2, 0]], rate)


def test_matches_frames_axes_units_and_maps_markers(rig, tmp_path, capsys):
    model = AvatarModel.load()
    poses = sample_poses(model, rig, 6, seed=2)
    kps = avatar_keypoints(model, poses)  # (6, 12, 3), rig world
    zup = np.zeros((6, len(NAMES), 3))
    for k, ms in ct.MARKERS.items():
        for m in ms:
            zup[:, NAMES.index(m)] = kps[:, KEYPOINTS.index(k)]
    zup[:, NAMES.index('Head'), 2] += np.array([0, 0, 0, 0.3, 0, 0])  # frame 3: head 30 cm up
    _trc(tmp_path / 'r.trc', 1000 * zup[..., [1, 2, 0]])  # TRC X, Y, Z = our y, z, x; in mm
    _csv(tmp_path / 'o.csv', [1 / 60, 3 / 60, 5 / 60], poses[[1, 3, 5]], model)
    assert main(['compare-trc', str(tmp_path / 'o.csv'), str(tmp_path / 'r.trc'), '--json',
                 str(tmp_path / 'c.json')]) == 0
    out, err = capsys.readouterr()
    assert '3 frames matched (60 Hz' in out and '| head | Head |' in out
    assert err == ''  # joint values only (no keypoint columns): nothing to check the avatar by
    res = json.loads((tmp_path / 'c.json').read_text())
    assert res['per_keypoint']['head']['mean_m'] == pytest.approx(0.1, abs=1e-5)
    assert res['per_keypoint']['pelvis']['mean_m'] < 1e-5
    assert res['per_keypoint']['right_ankle']['n'] == 3
    # one frame off: every keypoint far off
    bad = ct.compare(tmp_path / 'o.csv', tmp_path / 'r.trc', offset=1)
    assert bad['per_keypoint']['pelvis']['mean_m'] > 0.1
    assert main(['compare-trc', str(tmp_path / 'o.csv'), str(tmp_path / 'r.trc'), '--axes',
                 'X,X,Y']) == 1
    assert 'name each of X, Y, Z once' in capsys.readouterr().err
    assert main(['compare-trc', str(tmp_path / 'o.csv'), str(tmp_path / 'r.trc'), '--offset',
                 '100']) == 1
    assert 'no row of' in capsys.readouterr().err


def test_files_it_cannot_use_are_one_line_naming_them(tmp_path, capsys):
    model = AvatarModel.load()
    ours = tmp_path / 'o.csv'
    _csv(ours, np.arange(6) / 60, np.zeros((6, len(model.joints))), model)
    trc = tmp_path / 'r.trc'
    _trc(trc, np.zeros((2, len(NAMES), 3)))
    binary = tmp_path / 'v.avi'
    binary.write_bytes(bytes(range(128, 256)) * 8)
    for args, says in (
        ([ours, tmp_path / 'none.trc'], f'{tmp_path / "none.trc"}: cannot read TRC file (No such'),
        ([tmp_path / 'none.csv', trc], f'{tmp_path / "none.csv"}: cannot read CSV file (No such'),
        ([ours, ours], f'{ours}: not a TRC file: its second line names no DataRate'),  # swapped
        ([ours, binary], f'{binary}: not a TRC file (binary data)'),
        ([binary, trc], f'{binary}: not a CSV file (binary data)'),
        ([trc, trc], f'{trc}: no stamp_ns column (not a --csv of process-bag or process-video)'),
    ):
        assert main(['compare-trc', *map(str, args)]) == 1
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and says in err, err
        assert len(err) < 300  # not the file's first row


def test_the_fitted_body_beside_the_csv_gives_its_keypoints(rig, tmp_path, capsys):
    fitted = AvatarModel.load().with_shape(thigh=1.2, shin=1.1)
    poses = sample_poses(fitted, rig, 4, seed=5)
    _reference(tmp_path / 'r.trc', fitted, poses)
    _csv(tmp_path / 'o.csv', np.arange(4) / 60, poses, fitted, keypoints=True)
    fitted.save(tmp_path / 'run.avatar.yaml')
    assert main(['compare-trc', str(tmp_path / 'o.csv'), str(tmp_path / 'r.trc'), '--json',
                 str(tmp_path / 'c.json')]) == 0
    assert 'note: using the fitted body' in capsys.readouterr().err
    res = json.loads((tmp_path / 'c.json').read_text())
    assert res['avatar'] == str(tmp_path / 'run.avatar.yaml') and res['mean_m'] < 1e-5
    (tmp_path / 'run.avatar.yaml').unlink()
    assert main(['compare-trc', str(tmp_path / 'o.csv'), str(tmp_path / 'r.trc')]) == 0
    assert 'warning: ' in capsys.readouterr().err


def test_the_body_the_csv_names_is_compared_and_its_absence_said(rig, tmp_path, capsys):
    fitted = AvatarModel.load().with_shape(thigh=1.2, shin=1.1)
    poses = sample_poses(fitted, rig, 4, seed=5)
    _reference(tmp_path / 'r.trc', fitted, poses)
    (tmp_path / 'bags').mkdir()
    body = fitted.save(tmp_path / 'bags' / 'out.avatar.yaml')
    _csv(tmp_path / 'o.csv', np.arange(4) / 60, poses, fitted, keypoints=True, avatar=str(body))
    args = ['compare-trc', str(tmp_path / 'o.csv'), str(tmp_path / 'r.trc'), '--json',
            str(tmp_path / 'c.json')]
    assert main(args) == 0
    assert f'the body {tmp_path / "o.csv"} names (avatar_file)' in capsys.readouterr().err
    assert json.loads((tmp_path / 'c.json').read_text())['avatar'] == str(body)
    body.unlink()
    assert main(args) == 0
    err = capsys.readouterr().err
    assert f'which is not there (looked for {body} and {tmp_path / "out.avatar.yaml"})' in err
    assert 'the built-in one is used for the comparison, with other proportions' in err, err
    assert '--avatar FILE' in err and '--body-height' not in err


def test_the_csv_is_parsed_once_whatever_bodies_are_tried(rig, tmp_path, monkeypatch, capsys):
    fitted = AvatarModel.load().with_shape(thigh=1.2, shin=1.1)
    poses = sample_poses(fitted, rig, 4, seed=5)
    _reference(tmp_path / 'r.trc', fitted, poses)
    _csv(tmp_path / 'o.csv', np.arange(4) / 60, poses, fitted, keypoints=True)
    # the built-in avatar and another run's body are tried before the one that fits
    AvatarModel.load().with_shape(thigh=0.9).save(tmp_path / 'a.avatar.yaml')
    fitted.save(tmp_path / 'run.avatar.yaml')
    reads, reader = [], csv.reader

    def counted(fh, *args, **kwargs):
        reads.append(fh.name)
        return reader(fh, *args, **kwargs)

    monkeypatch.setattr(csv, 'reader', counted)
    assert main(['compare-trc', str(tmp_path / 'o.csv'), str(tmp_path / 'r.trc')]) == 0
    assert 'note: using the fitted body' in capsys.readouterr().err
    assert reads == [str(tmp_path / 'o.csv')]


def test_a_csv_of_another_rate_is_refused_naming_both_unless_forced(rig, tmp_path, capsys):
    model = AvatarModel.load()
    poses = sample_poses(model, rig, 10, seed=4)
    _reference(tmp_path / 'r.trc', model, poses, rate=60)
    # 50 Hz rows (another recording): 8 of 10 fall between the TRC's 60 Hz frames
    _csv(tmp_path / 'o50.csv', np.arange(10) / 50, poses, model)
    args = ['compare-trc', str(tmp_path / 'o50.csv'), str(tmp_path / 'r.trc')]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert 'its rows are 20 ms apart (50 Hz) and 8 of 10 fall between the 60 Hz frames' in err
    assert '--force' in err
    assert main(args + ['--force', '--json', str(tmp_path / 'c.json')]) == 0
    assert 'warning: ' in capsys.readouterr().err
    res = json.loads((tmp_path / 'c.json').read_text())
    assert res['csv_rate_hz'] == pytest.approx(50) and res['rate_hz'] == 60
    # every 3rd frame of the TRC's own 60 Hz grid: matched, no warning
    _csv(tmp_path / 'o20.csv', np.arange(0, 10, 3) / 60, poses[::3], model)
    assert main(['compare-trc', str(tmp_path / 'o20.csv'), str(tmp_path / 'r.trc')]) == 0
    out, err = capsys.readouterr()
    assert '4 frames matched (60 Hz' in out and err == ''


def test_the_avatar_warning_names_the_comparison_and_the_height_given(rig, tmp_path, capsys):
    from silpose_ros.offline.export import motion_avatar, read_results_csv

    fitted = AvatarModel.load().with_shape(thigh=1.2, shin=1.1)
    poses = sample_poses(fitted, rig, 4, seed=5)
    _reference(tmp_path / 'r.trc', fitted, poses)
    _csv(tmp_path / 'o.csv', np.arange(4) / 60, poses, fitted, keypoints=True)
    assert main(['compare-trc', str(tmp_path / 'o.csv'), str(tmp_path / 'r.trc')]) == 0
    err = capsys.readouterr().err
    # compare-trc writes no motion files, and has no --body-height to suggest
    assert 'the built-in one is used for the comparison' in err and 'files' not in err, err
    assert '--body-height' not in err
    # a height given: the body used is the scaled one, and the height is a fix too
    _, _, notes = motion_avatar(read_results_csv(tmp_path / 'o.csv'), height=1.8)
    (level, text), = notes
    assert level == 'warning' and "the built-in avatar's (scaled to 1.8 m)" in text, text
    assert 'is used for the files' in text
    assert '(--body-height; 1.8 m is not it)' in text


def test_the_csv_is_read_as_silpose_export_reads_it(rig, tmp_path, capsys):
    model = AvatarModel.load()
    poses = sample_poses(model, rig, 4, seed=3)
    _reference(tmp_path / 'r.trc', model, poses)
    # an old --csv: unit-less joint columns and no stamp_s (export takes it; stamps are stamp_ns)
    with open(tmp_path / 'old.csv', 'w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(['stamp_ns'] + [j.name for j in model.joints])
        for k, q in enumerate(poses):
            w.writerow([round(k * 1e9 / 60)] + [repr(float(v)) for v in q])
    assert main(['compare-trc', str(tmp_path / 'old.csv'), str(tmp_path / 'r.trc'), '--json',
                 str(tmp_path / 'c.json')]) == 0
    assert '4 frames matched (60 Hz' in capsys.readouterr().out
    assert json.loads((tmp_path / 'c.json').read_text())['mean_m'] < 1e-5
    # a joint column missing: one line naming the file and the joint
    rows = (tmp_path / 'old.csv').read_text().splitlines()
    cut = [','.join(r.split(',')[:-1]) for r in rows]
    (tmp_path / 'cut.csv').write_text('\n'.join(cut) + '\n')
    assert main(['compare-trc', str(tmp_path / 'cut.csv'), str(tmp_path / 'r.trc')]) == 1
    err = capsys.readouterr().err
    assert f"{tmp_path / 'cut.csv'}: no column for joint {model.joints[-1].name!r}" in err, err


def test_a_csv_of_wall_clock_stamps_is_told_they_do_not_start_at_0(rig, tmp_path, capsys):
    model = AvatarModel.load()
    poses = sample_poses(model, rig, 4, seed=4)
    _reference(tmp_path / 'r.trc', model, poses)
    t0 = 1_700_000_000.005  # a process-bag CSV of a recorded bag: its rows at 60 Hz from t0
    _csv(tmp_path / 'w.csv', t0 + np.arange(4) / 60, poses, model)
    args = ['compare-trc', str(tmp_path / 'w.csv'), str(tmp_path / 'r.trc')]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert 'its stamps do not start at 0' in err and 'wall-clock' in err, err
    assert 'another recording or another rate' not in err
    n = int(round(t0 * 60))
    assert f'--force --offset {{N - {n}}}' in err
    assert main(args + ['--force', '--offset', str(-n), '--json', str(tmp_path / 'c.json')]) == 0
    assert json.loads((tmp_path / 'c.json').read_text())['mean_m'] < 1e-3


def test_a_csv_given_by_a_relative_name_looks_for_its_missing_body_once(
        rig, tmp_path, monkeypatch):
    from silpose_ros.offline.export import motion_avatar, read_results_csv

    fitted = AvatarModel.load().with_shape(thigh=1.2, shin=1.1)
    poses = sample_poses(fitted, rig, 2, seed=5)
    body = tmp_path / 'out.avatar.yaml'  # named by the CSV beside it, then deleted
    _csv(tmp_path / 'o.csv', np.arange(2) / 60, poses, fitted, keypoints=True, avatar=str(body))
    monkeypatch.chdir(tmp_path)
    _, _, notes = motion_avatar(read_results_csv('o.csv'))
    (level, text), = notes
    # it said '(looked for /…/out.avatar.yaml and out.avatar.yaml)', the same file
    assert level == 'warning' and f'which is not there (looked for {body});' in text, text
