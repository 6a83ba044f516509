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
The commands that run the graph.

``silpose demo`` end to end (subprocess, real DDS on loopback) and ``silpose run`` (both nodes from
a preset, a bad value refused, SIGUSR1 dumps the stacks, Ctrl-C ends it cleanly); the demo motion.
"""

import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest


pytest.importorskip('rclpy')

from ros_helpers import cli, graph_env  # noqa: E402


ROOT = Path(__file__).resolve().parents[2]
DEMO_DOMAIN_ID = '76'
RUN_DOMAIN_ID = '78'


def _env(domain):
    return dict(os.environ, **graph_env(domain), PYTHONUNBUFFERED='1')


def test_demo_motion_is_smooth_visible_and_on_the_floor():
    from silpose_ros.core.avatar import AvatarModel
    from silpose_ros.core.cameras import default_rig
    from silpose_ros.core.poses import fully_visible
    from silpose_ros.tools.demo_motion import demo_motion

    model, rig = AvatarModel.load(), default_rig()
    q = demo_motion(model, rig, 60, seed=5)
    assert q.shape == (60, model.dof)
    assert fully_visible(model, rig, q).all()
    kin = model.forward(q)
    bottom = (kin.centers[..., 2] - kin.radii[None]).reshape(len(q), -1).min(axis=1)
    assert np.allclose(bottom, 0.0, atol=1e-6)
    step = np.abs(np.diff(q, axis=0)).max(axis=0)
    assert (
        step[model.index('root_x')] < 0.1 and step[model.index('root_y')] < 0.1
    )  # metres per frame
    assert np.ptp(q[:, model.index('root_yaw')]) > 0.3  # it turns
    assert np.ptp(q[:, model.index('left_hip_pitch')]) > 0.4  # it walks
    assert np.array_equal(q, demo_motion(model, rig, 60, seed=5))
    assert not np.array_equal(q, demo_motion(model, rig, 60, seed=6))


def test_demo_says_when_it_compiles_the_kernels(monkeypatch, capsys):
    # a fresh clone compiles them for tens of seconds before the first frame; the demo shows only
    # the nodes' warnings, so it must say so itself, and stay quiet when they load from the cache.
    # The slow warm-up waits until the demo has spoken, so no sleep races its patience
    from silpose_ros.core import estimator
    from silpose_ros.pipeline.estimation import warm_kernels

    spoke = threading.Event()

    def say(*args, **kwargs):
        print(*args, **kwargs)
        spoke.set()

    monkeypatch.setattr(estimator, 'warmup', lambda: spoke.wait(60))
    warm_kernels(say, patience=0.0)
    out = capsys.readouterr().out
    assert "compiling the estimator's kernels" in out and 'compiled them in' in out, out
    # a large patience costs nothing when the kernels load at once: join returns when they do
    monkeypatch.setattr(estimator, 'warmup', lambda: None)
    warm_kernels(say, patience=60.0)
    assert capsys.readouterr().out == ''


def test_demo_runs_end_to_end(tmp_path):
    fig, js, bag = tmp_path / 'demo.png', tmp_path / 'demo.json', tmp_path / 'demo_bag'
    proc = subprocess.run(
        cli(
            'demo', '--frames', '3', '--figure', str(fig), '--json', str(js), '--record', str(bag)
        ),
        cwd=tmp_path,
        env=_env(DEMO_DOMAIN_ID),
        capture_output=True,
        text=True,
        timeout=150,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    # exactly the sets the background needs, so no empty set reaches the estimator
    assert '(10 sent,' in proc.stdout and 'need a silhouette' not in proc.stdout + proc.stderr, (
        proc.stdout
    )
    # --record (sqlite3, written from the executor's threads): the estimates and silhouettes are in
    # the bag
    from silpose_ros.bag import open_reader

    with open_reader(bag) as r:
        counts = {n: t.count for n, t in r.topics.items()}
    assert counts['/joint_states'] == 3 and counts['/silhouettes/cam_front_left'] >= 3, counts
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith('frame ')]
    assert len(lines) == 3, proc.stdout
    assert all('error' in ln and 'cm' in ln and 'residual' in ln for ln in lines), proc.stdout
    assert 'summary: 3/3 frames estimated' in proc.stdout
    assert fig.is_file() and fig.stat().st_size > 10_000
    import cv2

    img = cv2.imread(str(fig))
    assert (
        img.shape[0] > 4 * 240 and img.shape[1] == 4 * 320
    )  # cameras x (image, silhouette, avatar, residual)
    doc = json.loads(js.read_text())
    assert len(doc['frames']) == 3 and doc['summary']['frames_estimated'] == 3
    # honest scores: the errors come from joint_states vs the truth; a walking pose is found within
    # decimetres
    assert doc['summary']['error_cm_median'] < 20.0, doc['summary']
    assert all(0.0 <= f['residual'] < 0.5 for f in doc['frames'])


def test_demo_sets_local_discovery_when_unset(tmp_path):
    env = {
        k: v
        for k, v in _env(DEMO_DOMAIN_ID).items()
        if k not in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')
    }
    code = (
        'import argparse, os; from silpose_ros.tools import demo; notes = '
        'demo.keep_discovery_local(demo.DEFAULT_DOMAIN_ID); '
        "print(os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'], os.environ['ROS_DOMAIN_ID'], "
        'len(notes))'
    )
    out = subprocess.run(
        [sys.executable, '-c', code], env=env, capture_output=True, text=True, timeout=30
    )
    assert out.stdout.split() == ['LOCALHOST', '61', '2'], out.stderr


def _read_until(proc, out: list, needle: str, seconds: float) -> str:
    """Append ``proc``'s output lines to ``out`` up to one with ``needle``; return them all."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        line = proc.stdout.readline()
        if not line:
            break
        out.append(line)
        if needle in line:
            break
    return ''.join(out)


def test_silpose_run_starts_both_nodes_from_a_preset(tmp_path):
    proc = subprocess.Popen(
        cli(
            'run',
            '--params',
            'fast',
            '--cameras',
            'cam_front_left',
            'cam_back_right',
            '--ros-args',
            '-p',
            'estimator:nover:=3',
            '-p',
            'nlimit:=2',  # for every node: the estimator's, which camera_sync must not warn of
            '-p',
            'image_qos:=auto',
        ),
        cwd=ROOT,
        env=_env(RUN_DOMAIN_ID),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    out = []
    try:
        text = _read_until(proc, out, 'parameters from', 60)
        assert 'parameters from' in text and 'preset_fast.yaml' in text, text
        assert '[camera_sync]: cameras cam_front_left, cam_back_right' in text, text
        assert 'nover 3, nlimit 2' in text, text  # the preset, with the --ros-args override on top
        assert 'ignoring parameters' not in text, text
        # the stack dump once the kernels are in: faulthandler walking a thread that is importing
        # or compiling them can crash the process (a fresh clone compiles for tens of seconds)
        text = _read_until(proc, out, "the estimator's kernels in", 180)
        assert "the estimator's kernels in" in text, text
        proc.send_signal(signal.SIGUSR1)  # a stack dump of every thread; the process goes on
        time.sleep(1.0)
        assert proc.poll() is None
        proc.send_signal(signal.SIGINT)
        rest, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, text + rest
    for where in ('camera_sync_node.py', 'estimator_node.py', 'in _work_loop', 'launcher.py'):
        assert where in rest, rest


def _silpose_run(*args):
    return subprocess.run(cli('run', *args), cwd=ROOT, env=_env(RUN_DOMAIN_ID),
                          capture_output=True, text=True, timeout=60)


def test_silpose_run_refuses_bad_values():
    out = _silpose_run('--params', 'fast', '--ros-args', '-p', 'estimator:nover:=0')
    # refused before any node starts, naming the -p (it blamed the preset the nodes were given)
    assert out.returncode == 2, out.stderr
    assert ("silpose run: error: --ros-args -p estimator:nover:=0: parameter 'nover' = 0 is out "
            'of range: allowed 1 .. 1000') in out.stderr and 'preset' not in out.stderr, out.stderr
    missing = ROOT / 'no_such_rig.yaml'  # only the node finds this one out, and names the -p too
    out = _silpose_run('--params', 'fast', '--ros-args', '-p', f'rig_file:={missing}')
    assert out.returncode == 1, out.stderr
    assert (f"--ros-args -p rig_file:={missing}: parameter 'rig_file': {missing}: cannot read"
            in out.stderr) and 'preset_fast' not in out.stderr, out.stderr
    out = _silpose_run('--params', 'no_such_preset')
    assert out.returncode == 2 and 'fast, balanced, accurate, live' in out.stderr
