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
Faults of issue 10's catalogue that process-bag meets, each with the outcome README promises.

A rig of one camera, an avatar with a NaN step, a schedule beyond the budget, one camera at a
wrong size throughout, ``--resume`` on a finished or a foreign bag.
"""

from importlib import resources
import json
import math

import bag_fixtures
import cv2
from process_bag_scene import params_file, person_scene
import pytest
from silpose_ros import bag as b
from silpose_ros.offline import process_bag as pb
import yaml


@pytest.fixture(scope='module')
def scene(world):
    return person_scene(world, 2)


@pytest.fixture(scope='module')
def bag(scene, tmp_path_factory):
    return bag_fixtures.write_camera_bag(tmp_path_factory.mktemp('in') / 'in', scene[1])


def _main(bag, out, tmp_path, *extra):
    return pb.main([str(bag), str(out), '--params', str(params_file(tmp_path)), '--quiet',
                    *extra])


def test_a_rig_of_one_camera_estimates_nothing_with_exit_code_3(bag, tmp_path, capsys):
    """One camera cannot place a person (two views with a silhouette are needed): not 'ok'."""
    js = tmp_path / 's.json'
    rc = _main(bag, tmp_path / 'out', tmp_path, '--cameras', 'cam_front_left', '--json', str(js))
    s = json.loads(js.read_text())
    assert rc == 3 and s['status'] == 'nothing_estimated' and s['sets_estimated'] == 0
    assert 'nothing estimated (exit code 3)' in capsys.readouterr().out


def test_an_avatar_with_a_nan_step_is_refused_naming_file_and_field(bag, tmp_path, capsys):
    spec = yaml.safe_load((resources.files('silpose_ros') / 'data' / 'avatar.yaml').read_text())
    spec['joints'][3]['step'] = math.nan
    avatar = tmp_path / 'nan_step.yaml'
    avatar.write_text(yaml.safe_dump(spec))
    p = tmp_path / 'p.yaml'
    p.write_text(params_file(tmp_path).read_text() + f'    avatar_file: "{avatar}"\n')
    rc = pb.main([str(bag), str(tmp_path / 'out'), '--params', str(p), '--quiet'])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1
    assert 'nan_step.yaml' in err[0] and 'step' in err[0] and 'Traceback' not in err[0]
    assert not (tmp_path / 'out').exists()


def test_a_schedule_beyond_the_budget_is_refused_before_any_work(bag, tmp_path, capsys):
    """--nover 1000000000 once failed every set with MemoryError and exit 0."""
    rc = _main(bag, tmp_path / 'out', tmp_path, '--nover', '1000000000')
    err = capsys.readouterr().err
    assert rc == 1 and "'nover' = 1000000000 is out of range" in err and '1 GiB' in err
    assert not (tmp_path / 'out').exists()


def test_one_camera_at_a_wrong_size_names_the_sizes(scene, tmp_path, capsys):
    """Every image of one camera at 320x240: the background cannot be learnt, and it says why."""
    frames = {c: list(v) for c, v in scene[1].items()}
    cam = list(frames)[2]
    frames[cam] = [(s, cv2.resize(img, (320, 240))) for s, img in frames[cam]]
    bad = bag_fixtures.write_camera_bag(tmp_path / 'bad', frames)
    assert _main(bad, tmp_path / 'out', tmp_path) == 1
    err = capsys.readouterr().err
    assert 'found 0 usable' in err
    assert f'camera {cam}: image is 320x240, the calibration expects 640x480' in err
    assert 'left out with --cameras' in err
    others = [c for c in frames if c != cam]
    assert _main(bad, tmp_path / 'out', tmp_path, '--cameras', *others) == 0  # as it says


def test_resume_of_a_finished_output_adds_nothing(bag, tmp_path, capsys):
    out = tmp_path / 'out'
    assert _main(bag, out, tmp_path) == 0
    with b.open_reader(out) as r:
        before = {n: t.count for n, t in r.topics.items()}
    js = tmp_path / 's.json'
    assert _main(bag, out, tmp_path, '--resume', '--json', str(js)) == 0
    s = json.loads(js.read_text())
    assert s['sets_already_done'] == 2 and s['sets_estimated'] == 0
    with b.open_reader(out) as r:
        assert {n: t.count for n, t in r.topics.items()} == before  # no duplicates


def test_resume_of_a_foreign_bag_is_refused_and_leaves_it(bag, scene, tmp_path, capsys):
    """--resume pointed at a bag this command did not write (here a camera recording)."""
    other = bag_fixtures.write_camera_bag(tmp_path / 'other', scene[1])
    files = {f: f.read_bytes() for f in other.iterdir()}
    assert _main(bag, other, tmp_path, '--resume') == 1
    err = capsys.readouterr().err
    assert '--resume' in err and 'written with other options' in err
    assert {f: f.read_bytes() for f in other.iterdir()} == files


def test_one_camera_far_out_is_warned_about_once_not_by_every_worker(bag, tmp_path, capfd):
    """The command warns when it loads the rig; its workers load it again and say nothing."""
    rig = (resources.files('silpose_ros') / 'data' / 'default_rig.yaml').read_text()
    far = tmp_path / 'far_rig.yaml'
    far.write_text(rig.replace('position: [3.9, 1.9, 2.6]', 'position: [39, 1.9, 2.6]', 1))
    over = tmp_path / 'rig.yaml'
    over.write_text(''.join(f'{n}:\n  ros__parameters:\n    rig_file: "{far}"\n'
                            for n in ('camera_sync', 'estimator')))
    # capfd: the workers are processes of their own
    assert _main(bag, tmp_path / 'out', tmp_path, '--params', str(over), '--jobs', '2') == 0
    err = capfd.readouterr().err
    lines = [line for line in err.splitlines() if 'the camera is 39.1 m from' in line]
    assert len(lines) == 1 and lines[0].startswith('silpose process-bag: warning: '), err
