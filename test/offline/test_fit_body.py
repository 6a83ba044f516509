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

"""``silpose fit-body`` on small camera bags: the fitted avatar file and URDF, and bad input."""

import json
import shutil
import subprocess
import sys

import bag_fixtures
import numpy as np
import pytest
from silpose_ros.cli import main
from silpose_ros.core.avatar import AvatarModel
from silpose_ros.core.poses import sample_poses
from tf_checks import check_tf_topics

T0 = 1_700_000_000_000_000_000
PERIOD = 40_000_000
N_EMPTY = 5
EST = {'resolution': '160x120', 'mode': 'single', 'nover': 4, 'nlimit': 2, 'restarts': 2,
       'seed': 7}


def _bag(path, rig, model, poses):
    from silpose_ros.sim.scene import room_images

    rng = np.random.default_rng(0)
    frames = {c.name: [] for c in rig}
    for i in range(N_EMPTY + len(poses)):
        imgs = room_images(rig, None if i < N_EMPTY else poses[i - N_EMPTY], rng, model=model)
        for c, img in zip(rig, imgs):
            frames[c.name].append((T0 + i * PERIOD, img))
    return bag_fixtures.write_camera_bag(path, frames, storage='sqlite3')


def _params(tmp_path):
    p = tmp_path / 'params.yaml'
    p.write_text('camera_sync:\n  ros__parameters:\n    resolution: "160x120"\n    slop: 0.02\n'
                 f'    background_frames: {N_EMPTY}\n    workers: 2\n'
                 'estimator:\n  ros__parameters:\n'
                 + ''.join(f'    {k}: {json.dumps(v)}\n' for k, v in EST.items()))
    return p


@pytest.fixture(scope='module')
def person(rig):
    truth = AvatarModel.load().with_shape(thigh=1.1, shin=1.1)
    return truth, sample_poses(truth, rig, 6, seed=3)


def test_fit_body_writes_an_avatar_file_and_its_urdf(person, rig, tmp_path, capsys):
    truth, poses = person
    bag = _bag(tmp_path / 'in', rig, truth, poses)
    out = tmp_path / 'person.yaml'
    rc = main(['fit-body', str(bag), '-o', str(out), '--params', str(_params(tmp_path)),
               '--sets', '6', '--fit-rounds', '1'])
    text = capsys.readouterr()
    assert rc == 0, text.err
    assert 'summed residual' in text.out and 'round 1' in text.err
    fitted = AvatarModel.load(out)
    assert fitted.joint_names == truth.joint_names
    urdf = (tmp_path / 'person.urdf').read_text()
    assert urdf.split('\n', 2)[2] == fitted.to_urdf().split('\n', 2)[2]  # past the source line
    assert set(fitted.shape) == set(truth.shape)
    rc = main(['fit-body', str(bag), '-o', str(out), '--params', str(_params(tmp_path))])
    assert rc == 1 and 'exists already' in capsys.readouterr().err


def test_body_height_zero_takes_the_fitted_files_height(tmp_path):
    import argparse

    from silpose_ros.offline.fit_body import add_arguments
    from silpose_ros.offline.settings import resolve_settings

    assert AvatarModel.load().height == 1.75  # the shipped avatar: the model of before
    path = AvatarModel.load().with_shape(thigh=1.1, height=1.83).save(tmp_path / 'person.yaml')
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    for extra, height in (('', 1.83), ('    body_height: 1.6\n', 1.6)):
        p = tmp_path / 'p.yaml'
        p.write_text('estimator:\n  ros__parameters:\n'
                     f'    avatar_file: "{path}"\n' + extra)
        settings, _ = resolve_settings(parser.parse_args(['in', '-o', 'x.yaml', '--params',
                                                          str(p)]))
        model = AvatarModel.load(settings.avatar_file, height=settings.body_height)
        assert model.height == pytest.approx(height)
        assert model.shape['thigh'] == pytest.approx(1.1)


def test_process_bag_fit_body_estimates_with_the_fitted_body(person, rig, tmp_path, capsys):
    truth, poses = person
    bag = _bag(tmp_path / 'in', rig, truth, poses)
    out, js = tmp_path / 'out', tmp_path / 's.json'
    args = ['process-bag', str(bag), str(out), '--params', str(_params(tmp_path)), '--fit-body',
            '--fit-sets', '6', '--fit-rounds', '1', '--json', str(js), '--csv',
            str(tmp_path / 'o.csv')]
    rc = main(args)
    text = capsys.readouterr()
    assert rc == 0, text.err
    assert 'fitted body on 6 sets' in text.err and 'round 1' in text.err
    # the fit's lines are the command's own, not those of a 'silpose fit-body' never run
    assert 'silpose process-bag: round 1' in text.err and 'fit-body:' not in text.err
    summary = json.loads(js.read_text())
    fit = summary['body_fit']
    # the summary's time line accounts for the fit (its seconds were missing from the sum)
    assert f'body fit {fit["wall_seconds"]:.1f} s, estimation' in text.out
    assert summary['sets_estimated'] == 6 and fit['sets'] == 6 and not fit['reused']
    assert fit['residual'] < fit['start_residual']
    yaml_path = tmp_path / 'out.avatar.yaml'
    assert fit['avatar_file'] == str(yaml_path)
    assert fit['urdf'] == str(tmp_path / 'out.avatar.urdf')
    fitted = AvatarModel.load(yaml_path)
    assert fitted.shape == pytest.approx(fit['shape'])
    assert fitted.shape != pytest.approx(AvatarModel.load().shape)  # not the default body
    assert (tmp_path / 'out.avatar.urdf').read_text().split('\n', 2)[2] == \
        fitted.to_urdf().split('\n', 2)[2]
    # The keypoints written are the fitted body's: its forward kinematics of the written joints.
    header, row = (tmp_path / 'o.csv').read_text().splitlines()[:2]
    cols, vals = header.split(','), row.split(',')
    assert vals[cols.index('avatar_file')] == str(yaml_path.resolve())  # export finds it by it
    q = np.array([float(vals[i]) for i in range(2, 2 + fitted.dof)])
    assert cols[2:2 + fitted.dof] == [
        f'{j.name}_{"m" if j.type == "prismatic" else "rad"}' for j in fitted.joints]
    kp = fitted.forward(q).keypoints[0]
    name = fitted.keypoint_names[0]
    got = [float(vals[cols.index(f'{name}_{a}_m')]) for a in 'xyz']
    assert np.allclose(got, kp[0], atol=1e-4)
    # /robot_description is the fitted URDF, /tf the fitted body's links
    assert check_tf_topics(out, fitted, rig, any_source=True) == 6
    # The fitted avatar is not replaced without --overwrite.
    yaml_path.rename(tmp_path / 'kept.yaml')
    shutil.rmtree(out)
    rc = main(['process-bag', str(bag), str(out), '--params', str(_params(tmp_path)),
               '--fit-body'])
    assert rc == 1 and 'out.avatar.urdf exists already' in capsys.readouterr().err
    assert not out.exists()
    rc = main(['process-bag', str(bag), str(tmp_path / 'o2'), '--fit-sets', '6'])
    assert rc == 1 and '--fit-sets needs --fit-body' in capsys.readouterr().err


def test_a_recording_too_short_is_refused(person, rig, tmp_path, capsys):
    truth, poses = person
    bag = _bag(tmp_path / 'short', rig, truth, poses[:2])
    rc = main(['fit-body', str(bag), '-o', str(tmp_path / 'p.yaml'), '--params',
               str(_params(tmp_path))])
    assert rc == 1 and 'recording too short' in capsys.readouterr().err
    # a --range past the end says how long the bag is
    rc = main(['fit-body', str(bag), '-o', str(tmp_path / 'p.yaml'), '--params',
               str(_params(tmp_path)), '--range', '50:60'])
    assert rc == 1 and ('recording too short for a body fit: 0 synchronised sets in the range '
                        f'50:60 (the bag spans {(N_EMPTY + 1) * PERIOD * 1e-9:.2f} s)') \
        in capsys.readouterr().err


def test_too_few_sets_with_a_person_are_refused(person, rig, tmp_path, capsys):
    truth, poses = person
    bag = _bag(tmp_path / 'empty', rig, truth, [None] * 6)
    rc = main(['fit-body', str(bag), '-o', str(tmp_path / 'p.yaml'), '--params',
               str(_params(tmp_path))])
    assert rc == 1 and 'too few sets with a person' in capsys.readouterr().err


def test_background_sets_with_the_person_are_refused_unless_forced(person, rig, tmp_path,
                                                                   capsys):
    # the refusal named --force-background, which fit-body did not have
    truth, poses = person
    bag = _bag(tmp_path / 'in', rig, truth, poses)
    base = ['fit-body', str(bag), '-o', str(tmp_path / 'p.yaml'), '--params',
            str(_params(tmp_path)), '--background-sets', str(N_EMPTY + 3)]
    assert main(base) == 1
    err = capsys.readouterr().err
    assert 'do not show an empty scene' in err and 'The count is --background-sets N, else' \
        in err and 'pass --force-background to learn them anyway' in err, err
    assert main(base + ['--force-background']) == 1  # learnt; 3 sets left are too few to fit
    assert 'recording too short for a body fit: 3 synchronised sets' in capsys.readouterr().err


@pytest.mark.parametrize('extra, text', [
    (['--range', '50:10'], "--range needs 0 <= START < END, got '50:10'"),
    (['--range', 'soon'], "--range must look like START:END in seconds, got 'soon'"),
    (['--sets', '2'], '--sets must be >= 5, got 2'),
    (['--fit-rounds', '0'], '--fit-rounds must be >= 1, got 0'),
])
def test_bad_fit_options_are_refused_before_any_work(tmp_path, capsys, extra, text):
    # The input does not exist: the options are checked before it is opened.
    rc = main(['fit-body', str(tmp_path / 'no_bag'), '-o', str(tmp_path / 'p.yaml'), *extra])
    err = capsys.readouterr().err
    assert rc == 1 and len(err.strip().splitlines()) == 1, err
    assert text in err and '--background-range' not in err
    assert not (tmp_path / 'p.yaml').exists()


def test_the_helps_give_the_least_number_of_sets_the_fit_takes(capsys):
    # the helps read the least number from the fit's schedule without importing the fit (numba)
    code = ('import sys; import silpose_ros.offline.fit_body; '
            "assert 'silpose_ros.core.body_fit' not in sys.modules")
    assert subprocess.run([sys.executable, '-c', code]).returncode == 0
    for cmd in (['fit-body'], ['process-bag'], ['process-video']):
        with pytest.raises(SystemExit):
            main([*cmd, '--help'])
        text = ' '.join(capsys.readouterr().out.split())
        assert 'spread over the recording (at least 5, default 10)' in text, cmd
    assert main(['process-bag', 'no_bag', 'out', '--fit-body', '--fit-sets', '2']) == 1
    assert '--fit-sets must be >= 5, got 2' in capsys.readouterr().err
