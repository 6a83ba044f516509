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
process-bag --cluster on a local Dask cluster of 2 worker processes: the local run's output.

Single mode (sets) and tracking (overlapping segments, stitched): the same output bag message for
message and the same CSV byte for byte (but ``compute_s``, the time each set took) as a run in this
process; the same for process-video (tracking in segments); an interrupted cluster run resumes on
the cluster to the uninterrupted result. The segmentation and the stitch are checked without a
cluster too.
"""

import json
import os
from pathlib import Path
import signal
import subprocess
import sys

import bag_fixtures
import numpy as np
from process_bag_scene import params_file, person_stamps, render
import pytest
from silpose_ros import bag as b
from silpose_ros.core.poses import sample_poses
from silpose_ros.offline import process_bag as pb
from silpose_ros.offline import process_video as pv
from silpose_ros.offline import segments
from silpose_ros.offline.processor import FrameResult, SetTask
from silpose_ros.offline.settings import PROG
from test_process_bag_resume import _wait_for_frames
from test_process_video import write_video


@pytest.fixture(scope='module')
def cluster():
    distributed = pytest.importorskip('distributed')
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, silence_logs=40) as c:
        yield c.scheduler_address


@pytest.fixture(scope='module')
def frames(world):
    model, rig = world
    return render(world, sample_poses(model, rig, 3, seed=3)[np.arange(7) % 3], seed=2)


@pytest.fixture(scope='module')
def walk(frames, tmp_path_factory):
    return bag_fixtures.write_camera_bag(
        tmp_path_factory.mktemp('walk') / 'walk', frames, storage='mcap', compressed='jpeg'
    ), person_stamps(frames)


def _run(bag, out, params, *extra, command=pb):
    csv = out.with_suffix('.csv')
    js = out.with_suffix('.json')
    argv = [str(bag), str(out), '--params', str(params), '--csv', str(csv), '--json', str(js),
            '--quiet', *extra]
    assert command.main(argv) == 0
    return csv, json.loads(js.read_text())


def _messages(out):
    with b.open_reader(out) as r:
        return [(m.topic, m.log_time_ns, m.data) for m in r.messages()]


def _csv_without_times(path):
    """Return the CSV's bytes, less its compute_s field (seconds measured, never the same)."""
    lines = Path(path).read_bytes().split(b'\r\n')
    col = lines[0].split(b',').index(b'compute_s')  # the fields before it hold no commas
    return [line.split(b',')[:col] + line.split(b',')[col + 1:] for line in lines]


def _same(local, remote, interleaving=True):
    """
    Assert the same CSV (but compute_s) and bag, message for message.

    ``interleaving``: also the order of the topics' messages at one stamp (a resumed bag writes
    the static topics after the frames it copied, so there only each topic's order is the same).
    """
    assert _csv_without_times(local[0]) == _csv_without_times(remote[0])
    a, c = _messages(local[1]), _messages(remote[1])
    assert len(a) == len(c) and sorted(a) == sorted(c)
    assert a == c or not interleaving


@pytest.mark.parametrize('mode', ['single', 'tracking'])
def test_cluster_writes_what_a_local_run_writes(mode, cluster, walk, tmp_path):
    bag, stamps = walk
    params = params_file(tmp_path, mode=mode, nover=3, nlimit=2)
    seg = ['--segment-length', '3', '--segment-overlap', '1'] if mode == 'tracking' else []
    local_csv, local = _run(bag, tmp_path / 'local', params, *seg)
    remote_csv, remote = _run(bag, tmp_path / 'remote', params, '--cluster', cluster, *seg)
    _same((local_csv, tmp_path / 'local'), (remote_csv, tmp_path / 'remote'))
    assert remote['sets_estimated'] == local['sets_estimated'] == len(stamps)
    assert remote['cluster']['workers'] == 2 and 'cluster' not in local
    if mode == 'tracking':
        # 7 sets in segments of 3 overlapping by 1: [0,3) [2,6) [5,7), two stitches, checked
        assert local['segments'] == remote['segments']
        assert remote['segments']['stitches'] == 2 and remote['segments']['unchecked'] == 0
        # segments over --jobs processes: the same again
        jobs_csv, _ = _run(bag, tmp_path / 'jobs', params, *seg, '--jobs', '2')
        _same((local_csv, tmp_path / 'local'), (jobs_csv, tmp_path / 'jobs'))
        # and it is not one unbroken track: the segments' fresh searches change estimates
        whole_csv, _ = _run(bag, tmp_path / 'whole', params)
        assert _csv_without_times(whole_csv) != _csv_without_times(local_csv)


def test_process_video_on_the_cluster_writes_what_a_local_run_writes(cluster, frames, tmp_path):
    folder = tmp_path / 'videos'
    for cam, seq in frames.items():
        write_video(folder / f'{cam}.avi', [img for _, img in seq])
    params = params_file(tmp_path, mode='tracking', nover=3, nlimit=2)
    seg = ['--segment-length', '4', '--segment-overlap', '2']
    local_csv, local = _run(folder, tmp_path / 'local', params, *seg, command=pv)
    remote_csv, remote = _run(folder, tmp_path / 'remote', params, '--cluster', cluster, *seg,
                              command=pv)
    _same((local_csv, tmp_path / 'local'), (remote_csv, tmp_path / 'remote'))
    assert remote['sets_estimated'] == 7 and remote['segments']['stitches'] == 1


def test_interrupted_cluster_run_resumes_on_the_cluster(cluster, walk, tmp_path):
    bag, stamps = walk
    out = tmp_path / 'out'
    # slow enough per set that SIGINT after the second frame lands before the last one
    params = params_file(tmp_path, nover=40, nlimit=20, restarts=2, mode='single')
    args = [str(bag), str(out), '--params', str(params), '--csv', str(tmp_path / 'f.csv'),
            '--cluster', cluster]
    proc = subprocess.Popen([sys.executable, '-m', 'silpose_ros.offline.process_bag', *args],
                            env={**os.environ, 'PYTHONUNBUFFERED': '1'}, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)

    _wait_for_frames(out, 2, proc, timeout=180.0)
    proc.send_signal(signal.SIGINT)
    log = proc.communicate(timeout=120)[0]
    assert proc.returncode == 130, log
    with b.open_reader(out) as r:
        got = [m.log_time_ns for m in r.messages(['/joint_states'])]
    assert 2 <= len(got) < len(stamps) and got == stamps[:len(got)]
    res = subprocess.run([sys.executable, '-m', 'silpose_ros.offline.process_bag', *args,
                          '--resume', '--json', str(tmp_path / 's.json')],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    s = json.loads((tmp_path / 's.json').read_text())
    assert s['sets_already_done'] == len(got) and s['sets_estimated'] == len(stamps) - len(got)
    full_csv, _ = _run(bag, tmp_path / 'full', params)
    _same((full_csv, tmp_path / 'full'), (tmp_path / 'f.csv', out), interleaving=False)


def test_cluster_without_distributed_is_one_line(walk, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, 'distributed', None)  # import distributed -> ImportError
    bag, _ = walk
    argv = [str(bag), str(tmp_path / 'o'), '--params', str(params_file(tmp_path)),
            '--cluster', 'tcp://127.0.0.1:1', '--quiet']
    assert pb.main(argv) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f'{PROG}: error: --cluster needs'), err
    assert "'distributed'" in err[0] and 'pip install distributed' in err[0]
    assert not (tmp_path / 'o').exists()


def test_bad_segment_options_are_refused_by_name(walk, tmp_path, capsys):
    bag, _ = walk
    for opts, name in ((['--segment-length', '1'], '--segment-length'),
                       (['--segment-length', '4', '--segment-overlap', '4'], '--segment-overlap'),
                       (['--stitch-tolerance', '0'], '--stitch-tolerance')):
        argv = [str(bag), str(tmp_path / 'o'), '--params', str(params_file(tmp_path)), *opts]
        assert pb.main(argv) == 1
        err = capsys.readouterr().err.strip()
        assert err.count('\n') == 0 and name in err, err


# ------------------------------------------------------------------ segments and stitches alone
def _tasks(n):
    return [SetTask(i, 1000 + i, ()) for i in range(n)]


def test_segments_depend_on_length_and_overlap_only():
    plan = segments.Plan(4, 2, 5.0)
    cut = list(segments.cut(plan, iter(_tasks(11)), set()))
    assert [(s.index, s.start, [t.index for t in s.tasks]) for s in cut] == [
        (0, 0, [0, 1, 2, 3]), (1, 2, [2, 3, 4, 5, 6, 7]), (2, 6, [6, 7, 8, 9, 10])]
    # resumed with sets 0..4 in OUTPUT: segment 0 is all done, segment 1 still has sets to write
    again = list(segments.cut(plan, iter(_tasks(11)), {1000 + i for i in range(5)}))
    assert [s.index for s in again] == [1, 2]
    # an exact multiple leaves no empty segment behind
    assert [s.index for s in segments.cut(plan, iter(_tasks(8)), set())] == [0, 1]


def _result(i, x, residual):
    return FrameResult(i, 1000 + i, 'ok', residual=residual,
                       keypoints=np.full((12, 3), x, dtype=float))


def test_stitch_keeps_the_earlier_segment_where_they_agree_else_the_lower_residual():
    plan = segments.Plan(4, 2, 5.0)
    earlier, later = segments.Segment(0, 0, []), segments.Segment(1, 2, [])
    a = [_result(i, 0.0, 0.2) for i in range(4)]
    near = [_result(i, 0.01, 0.1) for i in range(2, 8)]  # 1.7 cm apart: agree, earlier kept
    tail, rec = segments.stitch(plan, earlier, a, later, near)
    assert rec['agree'] and rec['kept'] == 'earlier' and tail == a[2:4]
    assert rec['distance_cm'] == pytest.approx(np.sqrt(3), abs=1e-3)  # rounded to 10 µm
    far = [_result(i, 0.5, 0.1) for i in range(2, 8)]  # 87 cm apart, lower residual: later kept
    tail, rec = segments.stitch(plan, earlier, a, later, far)
    assert not rec['agree'] and rec['kept'] == 'later' and tail == far[:2]
    worse = [_result(i, 0.5, 0.3) for i in range(2, 8)]
    tail, rec = segments.stitch(plan, earlier, a, later, worse)
    assert not rec['agree'] and rec['kept'] == 'earlier' and tail == a[2:4]


class _Fake:
    """An executor whose segments' estimates depend on the set and the segment's start."""

    slots = 1

    def submit_segment(self, segment):
        from silpose_ros.offline.dispatch import _Done

        return _Done([_result(t.index, 0.001 * t.index + (0.2 if segment.index else 0.0),
                              0.1 + 0.01 * segment.index) for t in segment.tasks])


def test_a_resumed_segmented_run_writes_what_an_uninterrupted_one_does():
    plan = segments.Plan(4, 2, 5.0)

    said = []

    def run(done):
        out = []
        report = segments.run_segments(_Fake(), plan, iter(_tasks(11)), done, out.append,
                                       None, said.append)
        return [(r.index, float(r.keypoints[0, 0])) for r in out], report

    full, report = run(set())
    assert said == [
        'warning: segments 0 and 1 disagree at the stitch before set 4 (stamp 1003): keypoints '
        '34.6 cm apart (tolerance 5), residual 0.1000 vs 0.1100; kept the earlier segment there',
        'note: tracking in segments of 4 sets overlapping by 2: 2 stitches, 1 agree, 1 disagree; '
        'keypoints at most 34.6 cm apart']
    assert [i for i, _ in full] == list(range(11))
    # segments 1 and 2 are 20 cm off segment 0 at their overlap and has the higher residual:
    # segment 0 keeps sets 2, 3; segments 1 and 2 agree at theirs
    assert report['stitches'] == 2 and report['agreed'] == 1 and len(report['disagreed']) == 1
    assert report['disagreed'][0]['kept'] == 'earlier' and full[3][1] == pytest.approx(0.003)
    for n in (1, 3, 5, 7, 10):
        tail, _ = run({1000 + i for i in range(n)})
        assert tail == full[n:], n
