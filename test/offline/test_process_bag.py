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
silpose process-bag without a ROS graph.

Synthetic room recordings (empty frames, then a person in known poses) in both storage formats, raw
and compressed; outputs read back with our reader and, for MCAP, with the mcap library; determinism
across --jobs; refusals and bad input; interruption (SIGINT, SIGKILL) and --resume.
"""

import json
from pathlib import Path
import shutil

import bag_fixtures
import numpy as np
from process_bag_scene import N_EMPTY, OFFSETS, params_file, person_stamps, read_csv, render
import pytest
from silpose_ros import bag as b
from silpose_ros.core.poses import sample_poses
from silpose_ros.core.stamps import stamp_to_ns
from silpose_ros.offline import process_bag as pb
from silpose_ros.offline.summary import fresh_searches_line
from tf_checks import check_tf_topics


REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope='module')
def scene(world):
    model, rig = world
    # stand, walk, reach: poses the cheap schedule finds reliably from silhouettes alone
    poses = sample_poses(model, rig, 3, seed=3)
    return poses, render(world, poses)


@pytest.fixture(scope='module')
def bags(scene, tmp_path_factory):
    _, frames = scene
    root = tmp_path_factory.mktemp('inputs')
    return {
        'sqlite3-raw': bag_fixtures.write_camera_bag(root / 'raw_db3', frames, storage='sqlite3'),
        'mcap-jpeg': bag_fixtures.write_camera_bag(
            root / 'jpeg_mcap', frames, storage='mcap', compressed='jpeg'
        ),
    }


# ------------------------------------------------------------------------------------------- end
# to end
@pytest.mark.parametrize('kind', ['sqlite3-raw', 'mcap-jpeg'])
def test_end_to_end(kind, bags, scene, world, tmp_path, capsys):
    poses, frames = scene
    model, rig = world
    out = tmp_path / 'out'
    extra = (
        ['--background-range', '0:0.17'] if kind == 'sqlite3-raw' else []
    )  # 5 empty sets at 0..0.16 s
    argv = [
        str(bags[kind]),
        str(out),
        '--params',
        str(params_file(tmp_path)),
        '--csv',
        str(tmp_path / 'f.csv'),
        '--json',
        str(tmp_path / 's.json'),
        '--silhouettes',
        '--residual-images',
        *extra,
    ]
    assert pb.main(argv) == 0
    printed = capsys.readouterr().out
    assert '3 estimated' in printed and '5 background' in printed

    stamps = person_stamps(frames)
    storage = kind.split('-')[0]
    ts = b.jazzy_typestore()
    static = {'/tf_static': 'tf2_msgs/msg/TFMessage', '/robot_description': 'std_msgs/msg/String'}
    expect = {
        **static,
        '/joint_states': 'sensor_msgs/msg/JointState',
        '/tf': 'tf2_msgs/msg/TFMessage',
        '/estimator/residual': 'std_msgs/msg/Float64',
        '/estimator/keypoints': 'visualization_msgs/msg/MarkerArray',
        '/estimator/residual_image': 'sensor_msgs/msg/Image',
        **{f'/silhouettes/{c.name}': 'sensor_msgs/msg/Image' for c in rig},
    }
    with b.open_reader(out) as r:
        assert r.storage == storage and r.warnings == []
        assert {n: t.msgtype for n, t in r.topics.items()} == expect
        for t in r.topics.values():
            assert t.count == (1 if t.name in static else 3)
            assert t.type_hash == ts.hash_rihs01(t.msgtype)
        js = list(r.messages(['/joint_states'], decode=True))
        assert [m.log_time_ns for m in js] == stamps
        assert [stamp_to_ns(m.msg.header.stamp) for m in js] == stamps
        for m, truth in zip(js, poses):
            assert list(m.msg.name) == model.joint_names
            q = np.asarray(m.msg.position)
            assert np.linalg.norm(q[:2] - truth[:2]) < 0.15, (q[:3], truth[:3])
        for m in r.messages(decode=True):
            assert m.log_time_ns in stamps
            if hasattr(m.msg, 'header'):
                assert stamp_to_ns(m.msg.header.stamp) == m.log_time_ns
        kp = next(r.messages(['/estimator/keypoints'], decode=True)).msg
        assert [m.ns for m in kp.markers] == model.keypoint_names + [
            'skeleton'
        ]  # the node's layout
        assert (
            all(m.header.frame_id == 'world' for m in kp.markers)
            and len(kp.markers[-1].points) == 26
        )
        assert js[0].msg.header.frame_id == 'world'
        sil = next(r.messages([f'/silhouettes/{rig[1].name}'], decode=True)).msg
        assert (sil.width, sil.height, sil.encoding, sil.step) == (160, 120, 'mono8', 160)
        assert sil.header.frame_id == rig[1].frame_id and set(np.unique(sil.data)) <= {0, 255}
        res = [m.msg.data for m in r.messages(['/estimator/residual'], decode=True)]
        assert all(0.0 < v < 0.6 for v in res)

    rows = read_csv(tmp_path / 'f.csv')
    cols = list(rows[0])
    units = ['m' if j.type == 'prismatic' else 'rad' for j in model.joints]
    assert cols[:2] == ['stamp_ns', 'stamp_s']
    assert cols[2:2 + model.dof] == [f'{n}_{u}' for n, u in zip(model.joint_names, units)]
    assert cols[2:6] == ['root_x_m', 'root_y_m', 'root_z_m', 'root_yaw_rad']
    assert cols[2 + model.dof:2 + model.dof + 3] == ['head_x_m', 'head_y_m', 'head_z_m']
    assert (
        cols[-4:] == ['residual', 'evaluations', 'compute_s', 'cameras_missing']
        and len(cols) == 2 + model.dof + 36 + 4
    )
    assert all(r['cameras_missing'] == '' for r in rows)  # every set whole
    assert [int(r['stamp_ns']) for r in rows] == stamps
    # stamp_s is stamp_ns exactly, in decimal (a float product was up to 305 ns off)
    assert [r['stamp_s'].replace('.', '').lstrip('0') for r in rows] == [str(s) for s in stamps]
    assert [float(r['residual']) for r in rows] == pytest.approx(res, abs=0)
    summary = json.loads((tmp_path / 's.json').read_text())
    assert summary['sets_synchronised'] == 8 and summary['sets_estimated'] == 3
    assert summary['background_sets'] == 5 and summary['sets_skipped'] == {}
    assert summary['fresh_searches'] is None and 'fresh searches' not in printed  # single mode

    if storage == 'mcap':  # an independent reader: the mcap library itself
        from mcap.reader import make_reader

        with open(out / f'{out.name}.mcap', 'rb') as fh:
            reader = make_reader(fh)
            seen = {}
            for schema, channel, message in reader.iter_messages():
                assert channel.message_encoding == 'cdr' and schema.encoding == 'ros2msg'
                assert schema.name == expect[channel.topic]
                seen.setdefault(channel.topic, []).append(message.log_time)
        assert set(seen) == set(expect)
        assert all(v == ([stamps[0]] if k in static else stamps) for k, v in seen.items())
    # TF and the URDF: the rig's cameras, the avatar's links per estimate, the body in use
    assert check_tf_topics(out, model, rig) == 3


def test_tracking_counts_its_fresh_searches_by_the_check_that_started_them(bags, tmp_path,
                                                                           capsys):
    # the other checks off, recovery_interval 1: every set after the first is searched afresh,
    # started by that check
    params = params_file(tmp_path, mode='tracking', recovery_interval=1,
                         recovery_residual_ratio=0.0, recovery_max_root_step=0.0,
                         recovery_max_joint_step=0.0, recovery_min_limb_support=0.0)
    rc = pb.main([str(bags['sqlite3-raw']), str(tmp_path / 'out'), '--params', str(params),
                  '--json', str(tmp_path / 's.json'), '--quiet'])
    assert rc == 0
    s = json.loads((tmp_path / 's.json').read_text())
    f = s['fresh_searches']
    assert s['sets_estimated'] == 3 and f['sets'] == 2 and f['by_trigger'] == {'periodic': 2}
    assert 0 <= f['kept'] <= 2
    assert f'fresh searches on 2 of 3 sets ({f["kept"]} kept the fresh pose; started by: ' \
        'periodic 2)' in capsys.readouterr().out


def test_a_tracking_run_without_fresh_searches_says_so_plainly():
    assert fresh_searches_line({'sets': 0, 'kept': 0, 'by_trigger': {}}, 12) == (
        'fresh searches on 0 of 12 sets')
    assert fresh_searches_line({'sets': 3, 'kept': 2, 'by_trigger': {'root_step': 3}}, 12) == (
        'fresh searches on 3 of 12 sets (2 kept the fresh pose; started by: root step 3)')


def test_jobs_two_gives_the_same_results(bags, tmp_path):
    rows = {}
    for jobs in (1, 2):
        out = tmp_path / f'out{jobs}'
        argv = [
            str(bags['sqlite3-raw']),
            str(out),
            '--params',
            str(params_file(tmp_path)),
            '--jobs',
            str(jobs),
            '--csv',
            str(tmp_path / f'{jobs}.csv'),
            '--quiet',
        ]
        assert pb.main(argv) == 0
        with b.open_reader(out) as r:
            pos = [np.asarray(m.msg.position) for m in r.messages(['/joint_states'], decode=True)]
        rows[jobs] = (
            [
                {k: v for k, v in r.items() if k != 'compute_s'}
                for r in read_csv(tmp_path / f'{jobs}.csv')
            ],
            pos,
        )
    assert len(rows[1][0]) == 3 and rows[1][0] == rows[2][0]
    for a, c in zip(rows[1][1], rows[2][1]):
        np.testing.assert_array_equal(a, c)


# -------------------------------------------------------------------------------------------
# refusals, bad input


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


def test_background_from_files(scene, bags, tmp_path):
    """
    --background-dir (camera_sync's background_dir layouts).

    Then every set is estimated, the empty ones are skipped as having no person.
    """
    from silpose_ros.core.background_files import save_frames

    _, frames = scene
    for cam, seq in frames.items():
        save_frames(tmp_path / 'bg' / f'{cam}.npz', np.stack([img for _, img in seq[:N_EMPTY]]))
    assert (
        pb.main(
            [
                str(bags['sqlite3-raw']),
                str(tmp_path / 'out'),
                '--params',
                str(params_file(tmp_path)),
                '--background-dir',
                str(tmp_path / 'bg'),
                '--json',
                str(tmp_path / 's.json'),
                '--quiet',
            ]
        )
        == 0
    )
    s = json.loads((tmp_path / 's.json').read_text())
    assert (
        s['background_sets'] == 0
        and s['sets_estimated'] == 3
        and s['sets_skipped'] == {'no_silhouette': 5}
    )


def test_progress_bar_and_log_lines():
    import io

    class Tty(io.StringIO):

        def isatty(self):
            return True

    tty, log = Tty(), io.StringIO()
    bar, lines = pb.Progress(10, every=4, stream=tty), pb.Progress(10, every=4, stream=log)
    for i in range(1, 11):
        bar.update(i, i, 0, final=i == 10)
        lines.update(i, i - 1, 1, final=i == 10)
    assert '\r[' in tty.getvalue() and 'sets/s' in tty.getvalue() and 'ETA' in tty.getvalue()
    assert tty.getvalue().endswith('\n')
    out = log.getvalue().splitlines()
    assert '\r' not in log.getvalue() and len(out) == 3  # sets 4 and 8, and the final line
    assert out[0].startswith('silpose process-bag: 4/10 sets') and 'ETA' in out[0]


# -------------------------------------------------------------------------------------------
# parameters


def test_parameter_files(tmp_path):
    p = tmp_path / 'p.yaml'
    p.write_text(
        "/**:\n  ros__parameters:\n    resolution: '80x60'\n"
        '/rig/camera_sync:\n  ros__parameters:\n    slop: 0.01\n    threshold: 0.001\n    bogus: '
        '1\n'
        'estimator:\n  ros__parameters:\n    nover: 3\n    start_temperature: 0.0\n    mode: '
        'tracking\n'
    )
    parser = pb.argparse.ArgumentParser()
    pb.add_arguments(parser)
    with pytest.raises(pb.ProcessBagError) as info:  # a typo in a node's section stops the run
        pb.resolve_settings(parser.parse_args(['in', 'out', '--params', str(p)]))
    assert f"{p}: section 'camera_sync': unknown parameter 'bogus'" in str(info.value)
    assert '--allow-unknown-params' in str(info.value)
    s, notes = pb.resolve_settings(parser.parse_args(
        ['in', 'out', '--params', str(p), '--nlimit', '2', '--allow-unknown-params']
    ))
    assert s.resolution == (80, 60) and s.slop == 0.01 and s.background_params().threshold == 0.001
    a = s.estimator_config().anneal
    assert (a.nover, a.nlimit, a.start_temperature, s.mode) == (3.0, 2.0, None, 'tracking')
    assert any('camera_sync.bogus' in n for n in notes), notes
    # the nodes' own checks: a float where the node declares an integer, a value out of range
    for text, words in (
        ('nover: 2.5', ["'nover'", 'integer']),
        ('cooling: 1.5', ["'cooling'", '0.01 .. 0.999']),
        ('nvoer: 3', None),
    ):
        p.write_text(f'estimator:\n  ros__parameters:\n    {text}\n')
        if words is None:  # a typo is named, with the parameter it probably meant
            with pytest.raises(pb.ProcessBagError, match=r"'nvoer' \(did you mean nover\?\)"):
                pb.resolve_settings(parser.parse_args(['in', 'out', '--params', str(p)]))
            _, notes = pb.resolve_settings(
                parser.parse_args(['in', 'out', '--params', str(p), '--allow-unknown-params'])
            )
            assert any('estimator.nvoer' in n and 'did you mean nover' in n for n in notes), notes
            continue
        with pytest.raises(pb.ProcessBagError) as info:
            pb.resolve_settings(parser.parse_args(['in', 'out', '--params', str(p)]))
        assert all(w in str(info.value) for w in words), str(info.value)
    p.write_text(
        "camera_sync:\n  ros__parameters:\n    resolution: '80x60'\n"
        "estimator:\n  ros__parameters:\n    resolution: '160x120'\n"
    )
    with pytest.raises(pb.ProcessBagError, match='differ'):
        pb.resolve_settings(parser.parse_args(['in', 'out', '--params', str(p)]))
    s, _ = pb.resolve_settings(
        parser.parse_args(['in', 'out', '--params', str(p), '--resolution', '320x240'])
    )
    assert s.resolution == (320, 240)
    shipped = REPO / 'config' / 'camera_sync.yaml'
    if shipped.exists():  # the node's own file is accepted as it is
        s, notes = pb.resolve_settings(parser.parse_args(['in', 'out', '--params', str(shipped)]))
        assert notes == [], notes
