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

"""process-bag interrupted by SIGINT or SIGKILL: the output stays readable; --resume ends it."""

import json
import os
from pathlib import Path
import signal
import subprocess
import sys

import numpy as np
from process_bag_scene import params_file, read_csv, repeating_bag
import pytest
from ros_helpers import wait_for
from silpose_ros import bag as b
from silpose_ros.offline import process_bag as pb
from tf_checks import check_tf_topics


REPO = Path(__file__).resolve().parents[2]


# -------------------------------------------------------------------------------------------
# interruption
@pytest.fixture(scope='module')
def long_bag(world, tmp_path_factory):
    return repeating_bag(world, tmp_path_factory.mktemp('long') / 'long', 14)


def _spawn(args):
    env = {**os.environ, 'PYTHONUNBUFFERED': '1'}
    return subprocess.Popen(
        [sys.executable, '-m', 'silpose_ros.offline.process_bag', *args],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def _wait_for_frames(out: Path, n: int, proc, timeout=60.0) -> None:
    """Until metadata.yaml (rewritten at every flush) counts n joint_states messages."""
    import yaml

    def written():
        assert proc.poll() is None, proc.communicate()[0]
        try:
            info = yaml.safe_load((out / 'metadata.yaml').read_text())[
                'rosbag2_bagfile_information'
            ]
            counts = {
                t['topic_metadata']['name']: t['message_count']
                for t in info['topics_with_message_count']
            }
            return counts.get('/joint_states', 0) >= n
        except (OSError, TypeError, KeyError, yaml.YAMLError):
            return False

    wait_for(written, timeout, period=0.05, what=f'process-bag to write {n} frames')


@pytest.mark.parametrize(
    'sig,storage,mode',
    [(signal.SIGINT, 'sqlite3', 'tracking'), (signal.SIGKILL, 'mcap', 'single')],
)
def test_interrupted_output_is_readable_and_resumes(sig, storage, mode, long_bag, world,
                                                    tmp_path):
    bag, stamps = long_bag
    out = tmp_path / 'out'
    # A schedule far slower than CHEAP (tenths of a second per frame, even tracking), so that the
    # signal sent after the second written frame always lands before the last frame is done.
    params = params_file(tmp_path, nover=40, nlimit=20, restarts=2, mode=mode)
    args = [
        str(bag),
        str(out),
        '--params',
        str(params),
        '--storage',
        storage,
        '--csv',
        str(tmp_path / 'f.csv'),
    ]
    proc = _spawn(args)
    _wait_for_frames(out, 2, proc)
    proc.send_signal(sig)
    log = proc.communicate(timeout=60)[0]
    if sig == signal.SIGINT:
        assert proc.returncode == 130, log
        assert 'interrupted' in log
        reader = b.open_reader(out)  # closed cleanly: readable as it is
        assert reader.warnings == []
    else:
        assert proc.returncode == -signal.SIGKILL
        with pytest.raises(b.BagError):
            b.open_reader(out)  # no MCAP footer: the writer never closed
        b.repair(out)
        reader = b.open_reader(out)
    with reader:
        got = [m.log_time_ns for m in reader.messages(['/joint_states'])]
        n_res = reader.topics['/estimator/residual'].count
    assert 2 <= len(got) < len(stamps) and got == stamps[: len(got)] and n_res == len(got)

    res = subprocess.run(
        [
            sys.executable,
            '-m',
            'silpose_ros.offline.process_bag',
            *args,
            '--resume',
            '--json',
            str(tmp_path / 's.json'),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    s = json.loads((tmp_path / 's.json').read_text())
    assert s['sets_already_done'] == len(got) and s['sets_estimated'] == len(stamps) - len(got)
    with b.open_reader(out) as r:
        assert r.warnings == [] and r.storage == storage
        for topic in ('/joint_states', '/estimator/residual', '/estimator/keypoints'):
            assert [
                m.log_time_ns for m in r.messages([topic])
            ] == stamps  # all, in order, no duplicates
    assert check_tf_topics(out, *world) == len(stamps)  # the static topics once, /tf per set
    assert [int(row['stamp_ns']) for row in read_csv(tmp_path / 'f.csv')] == stamps
    assert not out.with_name(out.name + '.resume-tmp').exists()
    if mode == 'tracking':
        # tracking went on from the last pose in the output: exactly what an uninterrupted run
        # gives
        full = tmp_path / 'full'
        assert pb.main([str(bag), str(full), '--params', str(params), '--quiet']) == 0
        with b.open_reader(out) as r1, b.open_reader(full) as r2:
            for m1, m2 in zip(
                r1.messages(['/joint_states'], decode=True),
                r2.messages(['/joint_states'], decode=True),
            ):
                np.testing.assert_array_equal(m1.msg.position, m2.msg.position)
