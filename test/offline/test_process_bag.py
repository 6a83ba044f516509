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
across --jobs; background files; parameters. Refusals and bad input are in
test_process_bag_input.py, interruption and --resume in test_process_bag_resume.py.
"""

import json
from pathlib import Path

import numpy as np
from process_bag_scene import N_EMPTY, params_file, person_scene, person_stamps, read_csv
import pytest
from silpose_ros import bag as b
from silpose_ros.core.stamps import stamp_to_ns
from silpose_ros.offline import process_bag as pb
from silpose_ros.offline.summary import fresh_searches_line
from tf_checks import check_tf_topics


REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope='module')
def scene(world):
    # stand, walk, reach: poses the cheap schedule finds reliably from silhouettes alone
    return person_scene(world, 3)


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
        cols[-5:] == ['residual', 'evaluations', 'compute_s', 'cameras_missing', 'avatar_file']
        and len(cols) == 2 + model.dof + 36 + 5
    )
    assert all(r['cameras_missing'] == '' for r in rows)  # every set whole
    assert all(r['avatar_file'] == '' for r in rows)  # the built-in avatar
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


def test_a_run_that_compiles_the_kernels_says_so(bags, tmp_path, capsys, monkeypatch):
    # a fresh install compiles them for a minute before the first set, which looked like a hang
    import time

    from silpose_ros.core import estimator

    monkeypatch.setattr(estimator, 'warmup', lambda: time.sleep(2.2))  # over the 2 s patience
    rc = pb.main([str(bags['sqlite3-raw']), str(tmp_path / 'out'), '--params',
                  str(params_file(tmp_path)), '--quiet'])
    err = capsys.readouterr().err
    assert rc == 0 and ("silpose process-bag: compiling the estimator's kernels (the first run "
                        'after an install or an update') in err, err
    assert 'silpose process-bag: compiled them in 2 s' in err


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


def test_background_from_files(scene, bags, tmp_path, capsys):
    """
    --background-dir (camera_sync's background_dir layouts).

    Then every set is estimated, the empty ones are skipped as having no person. A truncated
    background file is one error line naming it.
    """
    from silpose_ros.core.background_files import save_frames

    _, frames = scene
    for cam, seq in frames.items():
        save_frames(tmp_path / 'bg' / f'{cam}.npz', np.stack([img for _, img in seq[:N_EMPTY]]))
    args = [str(bags['sqlite3-raw']), str(tmp_path / 'out'), '--params',
            str(params_file(tmp_path)), '--background-dir', str(tmp_path / 'bg'), '--json',
            str(tmp_path / 's.json'), '--quiet']
    good = (tmp_path / 'bg' / f'{cam}.npz').read_bytes()
    (tmp_path / 'bg' / f'{cam}.npz').write_bytes(good[: len(good) // 2])
    assert pb.main(args) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f'{cam}.npz: not a background .npz' in err, err
    (tmp_path / 'bg' / f'{cam}.npz').write_bytes(good)
    assert pb.main(args) == 0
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
