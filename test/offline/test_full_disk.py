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
process-bag on a disk that fills up: exit code 4, a readable partial bag, a true summary.

Then ``--resume``, once there is room, completes the output. The disk is a real tmpfs of a few
hundred kB, mounted in a mount namespace of its own (``unshare -m``), so nothing is left mounted;
where this machine allows no mount (not root) the test is skipped, and
``test/bag/test_bag_full_disk.py`` still checks the writer's part with simulated full disks.
"""

import json
import shlex
import subprocess
import sys

from process_bag_scene import params_file, read_csv, repeating_bag
import pytest
from silpose_ros import bag as b


def _can_mount() -> bool:
    try:
        return subprocess.run(['unshare', '-m', 'sh', '-c', 'mount -t tmpfs tmpfs /mnt'],
                              capture_output=True, timeout=20).returncode == 0
    except (OSError, subprocess.SubprocessError):
        return False


@pytest.fixture(scope='module')
def bag_in(world, tmp_path_factory):
    return repeating_bag(world, tmp_path_factory.mktemp('full') / 'in', 12)


@pytest.mark.skipif(not _can_mount(), reason='needs a tmpfs mount in a mount namespace (root)')
@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_full_disk_partial_bag_and_resume(bag_in, tmp_path, storage):
    bag, stamps = bag_in
    disk = tmp_path / 'disk'
    disk.mkdir()
    # slow enough that the run flushes (every second) before the disk is full
    params = params_file(tmp_path, nover=40, nlimit=20, restarts=2)
    run = [sys.executable, '-m', 'silpose_ros.offline.process_bag', str(bag), str(disk / 'out'),
           '--params', str(params), '--storage', storage, '--silhouettes', '--quiet',
           '--csv', str(disk / 'f.csv')]
    first, second = tmp_path / 'first', tmp_path / 'second'
    # The full run, a copy of what it left, "free space" (a bigger disk), --resume, a copy.
    script = ' && '.join([
        f'mount -t tmpfs -o size=640k tmpfs {disk}',
        f'{{ {shlex.join(run + ["--json", str(tmp_path / "s1.json")])}; '
        f'echo $? > {tmp_path / "rc1"}; }}',
        f'cp -a {disk} {first}',
        f'mount -o remount,size=64m {disk}',
        f'{{ {shlex.join(run + ["--resume", "--json", str(tmp_path / "s2.json")])}; '
        f'echo $? > {tmp_path / "rc2"}; }}',
        f'cp -a {disk} {second}',
    ])
    res = subprocess.run(['unshare', '-m', 'sh', '-c', script], capture_output=True, text=True,
                         timeout=900)
    log = res.stdout + res.stderr
    assert res.returncode == 0, log

    # The full disk: exit code 4, a clear error, a bag readable as it is, a summary that agrees
    assert (tmp_path / 'rc1').read_text().strip() == '4', log
    s1 = json.loads((tmp_path / 's1.json').read_text())
    assert s1['status'] == 'finished_with_errors' and s1['exit_code'] == 4
    assert 'the disk is full' in s1['error'] and '--resume' in s1['error'], s1['error']
    assert 'Traceback' not in log, log
    with b.open_reader(first / 'out') as r:
        assert r.warnings == []
        kept = [m.log_time_ns for m in r.messages(['/joint_states'])]
    assert kept == stamps[:len(kept)] and len(kept) < len(stamps), (kept, stamps)
    assert s1['sets_estimated'] == len(kept), s1
    assert not (first / 'f.csv').exists() and (first / 'f.csv.partial').exists()

    # After freeing space: --resume completes it, every set exactly once
    assert (tmp_path / 'rc2').read_text().strip() == '0', log
    s2 = json.loads((tmp_path / 's2.json').read_text())
    assert s2['sets_already_done'] == len(kept)
    assert s2['sets_estimated'] == len(stamps) - len(kept)
    with b.open_reader(second / 'out') as r:
        assert r.warnings == []
        assert [m.log_time_ns for m in r.messages(['/joint_states'])] == stamps
        assert r.topics['/silhouettes/cam_front_left'].count == len(stamps)
    assert [int(row['stamp_ns']) for row in read_csv(second / 'f.csv')] == stamps
