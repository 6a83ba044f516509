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
process-bag on degraded sets: a camera's image missing, refused or corrupt, or no topic at all.

As live, a set is estimated from the cameras present when there are at least ``min_cameras``,
counted as degraded and its missing cameras named (CSV, JSON, summary line); with fewer it is
skipped as ``too_few_cameras`` naming the cameras and why. Complete sets give the same results
bit for bit as in a recording without the damage.
"""

import json

import bag_fixtures
import cv2
from process_bag_scene import N_EMPTY, params_file, person_scene, person_stamps, read_csv
import pytest
from silpose_ros import bag as b
from silpose_ros.offline import process_bag as pb


@pytest.fixture(scope='module')
def scene(world):
    return person_scene(world, 4)


def _write(path, frames, damage=None, skip_cameras=()):
    """
    Write a raw sqlite3 bag; ``damage[(camera index, frame index)]`` is 'drop', 'size' or 'short'.

    'drop': the image is not in the recording; 'size': it is 320x240 (refused on its header);
    'short': its data is cut to 100 bytes (undecodable).
    """
    damage = damage or {}
    cams = [c for c in frames if c not in skip_cameras]
    with b.BagWriter(path, 'sqlite3') as w:
        for cam in cams:
            w.add_topic(f'/{cam}/image_raw', b.IMAGE_TYPE)
        for i in range(len(frames[cams[0]])):
            for cam in cams:
                ci = list(frames).index(cam)
                stamp, img = frames[cam][i]
                what = damage.get((ci, i))
                if what == 'drop':
                    continue
                if what == 'size':
                    img = cv2.resize(img, (320, 240))
                msg = b.image_msg(img, stamp, f'{cam}_optical_frame')
                if what == 'short':
                    msg.data = msg.data[:100]
                w.write(f'/{cam}/image_raw', stamp + bag_fixtures.LOG_DELAY_NS, msg)
    return path


def _run(src, out, tmp_path, *extra, name='s'):
    rc = pb.main([str(src), str(out), '--params', str(params_file(tmp_path)), '--quiet',
                  '--csv', str(tmp_path / f'{name}.csv'), '--json', str(tmp_path / f'{name}.json'),
                  *extra])
    return rc, json.loads((tmp_path / f'{name}.json').read_text()), read_csv(
        tmp_path / f'{name}.csv')


# The first three person sets lose one camera each, by three different faults; the fourth is whole.
DAMAGE = {(1, N_EMPTY): 'drop', (2, N_EMPTY + 1): 'size', (3, N_EMPTY + 2): 'short'}


def test_degraded_sets_are_estimated_from_the_cameras_present(scene, tmp_path, capsys):
    _, frames = scene
    cams = list(frames)
    person = person_stamps(frames)
    whole = _write(tmp_path / 'whole', frames)
    rc, s0, rows0 = _run(whole, tmp_path / 'out0', tmp_path, name='whole')
    assert rc == 0 and s0['degraded_sets'] == 0 and s0['sets_without_camera'] == {}
    assert [r['cameras_missing'] for r in rows0] == [''] * 4
    capsys.readouterr()

    bad = _write(tmp_path / 'bad', frames, DAMAGE)
    rc, s, rows = _run(bad, tmp_path / 'out', tmp_path, name='bad')
    printed = capsys.readouterr().out
    assert rc == 0 and s['status'] == 'ok'
    assert s['sets_estimated'] == 4 and s['degraded_sets'] == 3 and s['sets_skipped'] == {}
    assert s['sets_without_camera'] == {cams[1]: 1, cams[2]: 1, cams[3]: 1}
    assert s['images_wrong_size'][cams[2]] == 1 and s['images_unsynchronised'] == {}
    # which camera each degraded set lacked, in the CSV and the summary line
    assert [int(r['stamp_ns']) for r in rows] == person
    assert [r['cameras_missing'] for r in rows] == [cams[1], cams[2], cams[3], '']
    assert '4 estimated (3 degraded, from fewer cameras)' in printed
    assert f'sets without {cams[1]} 1, {cams[2]} 1, {cams[3]} 1' in printed
    assert 'e.g. degraded' in printed and 'no image of this instant' in s['degraded_example']
    for r in rows[:3]:
        assert 0.0 <= float(r['residual']) < 0.6  # an estimate, from three views

    # the complete set: bit for bit what the undamaged recording gives
    def strip(r):
        return {k: v for k, v in r.items() if k != 'compute_s'}

    assert strip(rows[3]) == strip(rows0[3])
    with b.open_reader(tmp_path / 'out') as r:
        assert [m.log_time_ns for m in r.messages(['/joint_states'])] == person


def test_too_few_cameras_skips_the_set_naming_why(scene, tmp_path):
    _, frames = scene
    cams = list(frames)
    bad = _write(tmp_path / 'bad', frames, DAMAGE)
    rc, s, rows = _run(bad, tmp_path / 'out', tmp_path, '--min-cameras', '4')
    assert rc == 0 and s['sets_estimated'] == 1 and s['degraded_sets'] == 0
    assert s['sets_skipped'] == {'too_few_cameras': 3}
    example = s['skip_examples']['too_few_cameras']
    assert f'3 of 4 cameras in the set (without {cams[1]}); min_cameras is 4' in example
    assert [r['cameras_missing'] for r in rows] == ['']


def test_a_camera_missing_from_the_whole_recording(scene, tmp_path, capsys):
    _, frames = scene
    cams = list(frames)
    three = _write(tmp_path / 'three', frames, skip_cameras=(cams[2],))
    rc, s, rows = _run(three, tmp_path / 'out', tmp_path)
    err = capsys.readouterr().err
    assert rc == 0 and s['sets_estimated'] == 4 and s['degraded_sets'] == 4
    assert s['cameras_without_topic'] == [cams[2]]
    assert f'no image topic for {cams[2]}: every set is estimated from the other 3' in err
    assert [r['cameras_missing'] for r in rows] == [cams[2]] * 4
    # the background is learnt from the three cameras' sets: none is degraded by a missing image
    assert s['background_sets'] == N_EMPTY

    # below min_cameras the input is refused before anything is written
    assert pb.main([str(three), str(tmp_path / 'out2'), '--params', str(params_file(tmp_path)),
                    '--min-cameras', '4', '--quiet']) == 1
    err = capsys.readouterr().err
    assert f'no image topic for camera(s) {cams[2]}' in err and 'min_cameras is 4' in err
    assert not (tmp_path / 'out2').exists()


def test_silhouettes_of_a_degraded_set_mark_the_missing_camera(scene, tmp_path):
    """--silhouettes: a camera left out gets a 0x0 image, as camera_sync publishes it."""
    _, frames = scene
    cams = list(frames)
    bad = _write(tmp_path / 'bad', frames, {(1, N_EMPTY): 'drop'})
    rc, s, _ = _run(bad, tmp_path / 'out', tmp_path, '--silhouettes', '--jobs', '2')
    assert rc == 0 and s['degraded_sets'] == 1
    first = person_stamps(frames)[0]
    with b.open_reader(tmp_path / 'out') as r:
        sizes = {m.topic: (m.msg.width, m.msg.height)
                 for m in r.messages([f'/silhouettes/{c}' for c in cams], decode=True)
                 if m.log_time_ns == first}
    assert sizes[f'/silhouettes/{cams[1]}'] == (0, 0)
    assert sizes[f'/silhouettes/{cams[0]}'] == (160, 120)
