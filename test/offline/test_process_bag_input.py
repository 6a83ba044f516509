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
silpose process-bag refuses what would ruin a run, and keeps what it can of bad input.

An output that exists, side outputs over the input, nothing estimated, inputs that are no bag or a
damaged one, undecodable or wrong messages, a background with the person in it, a background range
past the end; each with its message and exit code. The recordings are process_bag_scene's.
"""

import json
import shutil

import bag_fixtures
import numpy as np
from process_bag_scene import N_EMPTY, OFFSETS, params_file, person_scene, person_stamps, render
import pytest
from silpose_ros import bag as b
from silpose_ros.offline import process_bag as pb


@pytest.fixture(scope='module')
def scene(world):
    return person_scene(world, 3)


def test_refuses_to_overwrite(bags, tmp_path, capsys):
    out = tmp_path / 'out'
    out.mkdir()
    (out / 'keep.txt').write_text('mine')
    assert pb.main([str(bags['mcap-jpeg']), str(out)]) == 1
    assert '--overwrite' in capsys.readouterr().err
    assert (out / 'keep.txt').read_text() == 'mine'
    # the input itself is never a valid output, --overwrite or not
    assert pb.main([str(bags['mcap-jpeg']), str(bags['mcap-jpeg']), '--overwrite']) == 1


def test_side_outputs_never_replace_the_input_or_a_file(bags, tmp_path, capsys):
    """--json and --csv pointed at the input's storage file, into the output bag or over a file."""
    src = bags['sqlite3-raw']
    db3 = next(src.glob('*.db3'))
    before = db3.read_bytes()
    params = str(params_file(tmp_path))
    for option in ('--json', '--csv'):
        assert pb.main([str(src), str(tmp_path / 'o1'), option, str(db3), '--params', params]) == 1
        assert 'lies in the input' in capsys.readouterr().err
    assert db3.read_bytes() == before
    assert (
        pb.main(
            [
                str(src),
                str(tmp_path / 'o2'),
                '--json',
                str(tmp_path / 'o2' / 's.json'),
                '--params',
                params,
            ]
        )
        == 1
    )
    assert 'inside the output bag' in capsys.readouterr().err
    mine = tmp_path / 'mine.csv'
    mine.write_text('keep me')
    assert pb.main([str(src), str(tmp_path / 'o3'), '--csv', str(mine), '--params', params]) == 1
    assert '--overwrite' in capsys.readouterr().err and mine.read_text() == 'keep me'
    assert not (tmp_path / 'o1').exists() and not (tmp_path / 'o3').exists()
    # with --overwrite it is replaced, through a temporary name that is gone afterwards
    args = [str(src), str(tmp_path / 'o4'), '--csv', str(mine), '--json', str(tmp_path / 's.json')]
    assert pb.main([*args, '--params', params, '--overwrite', '--quiet']) == 0
    assert mine.read_text().startswith('stamp_ns,stamp_s,')
    assert json.loads((tmp_path / 's.json').read_text())['exit_code'] == 0
    assert not list(tmp_path.glob('*.partial'))


def test_nothing_estimated_and_failed_sets_have_exit_codes_of_their_own(
    bags, world, tmp_path, capsys, monkeypatch
):
    """Exit 0 only when a set was estimated and nothing failed; the summary carries the code."""
    from silpose_ros.core.estimator import PoseEstimator

    src = str(bags['sqlite3-raw'])
    params = str(params_file(tmp_path))
    # every set fails: nothing estimated and errors -> 'finished with errors'
    monkeypatch.setattr(PoseEstimator, 'estimate', lambda *a, **k: 1 / 0)
    js = tmp_path / 'a.json'
    assert (
        pb.main([src, str(tmp_path / 'a'), '--params', params, '--json', str(js), '--quiet']) == 4
    )
    s = json.loads(js.read_text())
    assert s['status'] == 'finished_with_errors' and s['exit_code'] == 4
    assert s['sets_estimated'] == 0 and 'ZeroDivisionError' in s['skip_examples']['error']
    monkeypatch.undo()
    # a recording of the empty room only: nothing estimated, nothing failed -> a code of its own
    empty = bag_fixtures.write_camera_bag(
        tmp_path / 'empty_in', render(world, []), storage='sqlite3'
    )
    js = tmp_path / 'b.json'
    rc = pb.main(
        [
            str(empty),
            str(tmp_path / 'b'),
            '--params',
            params,
            '--background-sets',
            '2',
            '--json',
            str(js),
            '--quiet',
        ]
    )
    s = json.loads(js.read_text())
    assert rc == 3 and s['status'] == 'nothing_estimated' and s['exit_code'] == 3
    assert s['sets_skipped'] == {'no_silhouette': N_EMPTY - 2}
    out = capsys.readouterr().out
    assert 'nothing estimated (exit code 3)' in out and 'background took all' not in out
    # nobody in any set: the summary asks after the commonest cause (a person seated or still
    # through the background sets, learnt as background: the studio bag without its plate)
    assert (f'no set showed a person (no silhouette in all {N_EMPTY - 2}); was the person in '
            'view in the 2 background sets? Learn it from frames of the empty scene '
            '(--background-range, --background-dir)') in out
    # more background sets than the recording holds: the summary says that is why
    rc = pb.main([str(empty), str(tmp_path / 'c'), '--params', params, '--background-sets',
                  str(N_EMPTY + 5), '--quiet'])
    out = capsys.readouterr().out
    assert rc == 3 and (f'nothing estimated (exit code 3): the background took all {N_EMPTY} '
                        'synchronised sets of the recording, none was left to estimate') in out


def test_output_beside_a_bare_storage_file(bags, tmp_path):
    # a bare .mcap protects itself and the folders holding it, not the files beside it
    bare = tmp_path / 'run.mcap'
    shutil.copy(b.bag_files(bags['mcap-jpeg'])[0], bare)
    out = tmp_path / 'out'
    assert pb.main([str(bare), str(out), '--params', str(params_file(tmp_path)), '--quiet']) == 0
    with b.open_reader(out) as r:
        assert len(list(r.messages(['/joint_states']))) == 3
    for bad in (bare, tmp_path):
        assert pb.main([str(bare), str(bad), '--overwrite']) == 1
    with b.open_reader(bare) as r:
        assert r.warnings == []


def test_missing_topic_names_the_topics_there(tmp_path, capsys):
    """Fewer cameras with a topic than min_cameras (3 by default): refused, naming them."""
    frames = bag_fixtures.synthetic_frames(3, 64, 48, cameras=bag_fixtures.CAMERA_NAMES[:2])
    bag = bag_fixtures.write_camera_bag(tmp_path / 'two', frames, storage='mcap')
    assert pb.main([str(bag), str(tmp_path / 'out')]) == 1
    err = capsys.readouterr().err
    assert (
        'cam_back_left' in err and 'cam_back_right' in err
        and '/cam_front_left/image_raw [sensor_msgs/msg/Image, 3 msgs]' in err
        and 'only 2 of 4 cameras have one and min_cameras is 3' in err
    )
    assert not (tmp_path / 'out').exists()


def test_corrupt_and_unknown_inputs(bags, tmp_path, capsys):
    garbage = tmp_path / 'garbage.db3'
    garbage.write_bytes(b'this is not a database' * 100)
    assert pb.main([str(garbage), str(tmp_path / 'o1')]) == 1
    assert 'garbage.db3' in capsys.readouterr().err
    src = bags['mcap-jpeg'] / f'{bags["mcap-jpeg"].name}.mcap'
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(src.read_bytes()[: src.stat().st_size // 2])
    assert pb.main([str(cut), str(tmp_path / 'o2')]) == 1
    assert 'truncated' in capsys.readouterr().err
    other = tmp_path / 'bag.bag'
    other.write_bytes(b'#ROSBAG V2.0\n')
    assert pb.main([str(other), str(tmp_path / 'o3')]) == 1
    assert 'unknown storage format' in capsys.readouterr().err
    assert not any((tmp_path / n).exists() for n in ('o1', 'o2', 'o3'))


def test_damage_inside_the_input_keeps_what_was_good(bags, tmp_path, capsys):
    """
    Garbage over the last part of a .db3.

    The sets before it are estimated and written, the command fails naming the damage, and the
    output is a valid bag.
    """
    src = next(bags['sqlite3-raw'].glob('*.db3')).read_bytes()
    bad = bytearray(src)
    at = int(len(bad) * 0.8)
    bad[at:at + 65536] = (
        np.random.default_rng(0)
        .integers(0, 256, min(65536, len(bad) - at), dtype=np.uint8)
        .tobytes()
    )
    (tmp_path / 'in').mkdir()
    (tmp_path / 'in' / 'in.db3').write_bytes(bytes(bad))
    out = tmp_path / 'out'
    params = str(params_file(tmp_path))
    rc = pb.main([str(tmp_path / 'in' / 'in.db3'), str(out), '--params', params, '--quiet'])
    text = capsys.readouterr()
    # finished with errors: a code of its own, and the summary says so
    assert rc == 4 and 'corrupt' in text.out + text.err and 'finished with errors' in text.out
    with b.open_reader(out) as r:
        assert r.warnings == []
        assert 1 <= r.topics['/joint_states'].count < 3


def test_bad_messages_are_skipped_and_counted(scene, tmp_path, capsys):
    """
    Check that the sets are estimated around bad images; each problem is counted, reported.

    One set has an undecodable JPEG, one an image of the wrong size, one a raw image of the wrong
    size. Each such set is estimated from its other three cameras (degraded, min_cameras 3), and
    skipped with --min-cameras 4.
    """
    import cv2

    _, frames = scene
    bag = tmp_path / 'bad'
    person = person_stamps(frames)
    cams = list(frames)
    with b.BagWriter(bag, 'mcap') as w:
        for cam in cams:
            w.add_topic(f'/{cam}/image_raw/compressed', b.COMPRESSED_TYPE)
        for i in range(len(frames[cams[0]])):
            for ci, cam in enumerate(cams):
                stamp, img = frames[cam][i]
                msg = b.compressed_image_msg(img, stamp, f'{cam}_optical_frame')
                if stamp == person[0] + OFFSETS[ci] and ci == 1:
                    msg.data = np.frombuffer(b'\xff\xd8 broken jpeg', np.uint8)
                if stamp == person[1] + OFFSETS[ci] and ci == 2:
                    msg = b.compressed_image_msg(
                        cv2.resize(img, (320, 240)), stamp, f'{cam}_optical_frame'
                    )
                w.write(f'/{cam}/image_raw/compressed', stamp + 1_000_000, msg)

    def run(out, name, *extra):
        argv = [str(bag), str(tmp_path / out), '--params', str(params_file(tmp_path)),
                '--json', str(tmp_path / name), '--quiet', *extra]
        assert pb.main(argv) == 0
        return json.loads((tmp_path / name).read_text())

    s = run('out', 's.json')
    assert s['sets_estimated'] == 3 and s['degraded_sets'] == 2 and s['sets_skipped'] == {}
    assert s['sets_without_camera'] == {cams[1]: 1, cams[2]: 1}
    assert 'undecodable' in s['degraded_example']
    text = capsys.readouterr().out
    assert '3 estimated (2 degraded, from fewer cameras)' in text
    with b.open_reader(tmp_path / 'out') as r:
        assert [m.log_time_ns for m in r.messages(['/joint_states'])] == person

    s = run('out4', 's4.json', '--min-cameras', '4')
    assert s['sets_estimated'] == 1 and s['sets_skipped'] == {'too_few_cameras': 2}
    assert 'undecodable' in s['skip_examples']['too_few_cameras']
    assert 'skipped (too few cameras 2)' in capsys.readouterr().out
    with b.open_reader(tmp_path / 'out4') as r:
        assert [m.log_time_ns for m in r.messages(['/joint_states'])] == [person[2]]

    # raw images of the wrong size are refused before synchronisation, as camera_sync refuses
    # them; their set goes on without that camera
    raw = {c: list(v) for c, v in frames.items()}
    stamp, img = raw[cams[3]][N_EMPTY + 1]
    raw[cams[3]][N_EMPTY + 1] = (stamp, cv2.resize(img, (320, 240)))
    bag = bag_fixtures.write_camera_bag(tmp_path / 'raw_bad', raw, storage='sqlite3')
    s = run('out2', 's2.json')
    assert s['images_wrong_size'][cams[3]] == 1 and s['sets_estimated'] == 3
    assert s['degraded_sets'] == 1 and '320x240' in s['degraded_example']
    assert s['images_unsynchronised'] == {}  # the other cameras' images of that instant are used


def test_background_sets_with_the_person_in_them_are_refused_unless_forced(bags, tmp_path, capsys):
    """Two of seven background sets show the person walking in: refused, the output not started."""
    src, params = str(bags['sqlite3-raw']), str(params_file(tmp_path))
    out = tmp_path / 'out'
    assert pb.main([src, str(out), '--params', params, '--background-sets', '7', '--quiet']) == 1
    err = capsys.readouterr().err
    assert 'do not show an empty scene' in err and 'moves between frames' in err
    assert '--force-background' in err and not out.exists()
    rc = pb.main(
        [
            src,
            str(out),
            '--params',
            params,
            '--background-sets',
            '7',
            '--force-background',
            '--quiet',
        ]
    )
    assert rc in (0, 3)  # learnt as asked; the person is then part of the background


def test_a_background_range_past_the_end_is_refused_naming_the_bags_sets(bags, tmp_path, capsys):
    """Refused before the bag is read, in process-video's words (the one helper)."""
    out = tmp_path / 'out'
    rc = pb.main([str(bags['sqlite3-raw']), str(out), '--params', str(params_file(tmp_path)),
                  '--background-range', '50:60', '--quiet'])
    err = capsys.readouterr().err
    assert rc == 1 and not out.exists() and len(err.strip().splitlines()) == 1, err
    assert (f'--background-range 50:60 is past the end: the bag has at most {N_EMPTY + 3} sets '
            'over ') in err
    assert 'images per camera: ' in err and 'give 0 <= START < END within it' in err
