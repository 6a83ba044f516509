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

"""The synthetic room recordings the process-bag tests share: frames, parameter files, CSV rows."""

import csv
import json
from pathlib import Path

import numpy as np


T0 = 1_700_000_000_000_000_000
PERIOD = 40_000_000  # 25 Hz
N_EMPTY = 5
# Small per-camera stamp offsets (well inside the 20 ms slop), as free-running cameras have.
OFFSETS = (0, 1_000_000, 3_000_000, 2_000_000)
CHEAP = {
    'resolution': '160x120',
    'mode': 'single',
    'nover': 2,
    'nlimit': 1,
    'restarts': 1,
    'seed': 7,
}


def render(world, poses, seed=0):
    """Per camera [(stamp, image)]: N_EMPTY frames of the empty room, then one frame per pose."""
    from silpose_ros.sim.scene import room_images

    model, rig = world
    rng = np.random.default_rng(seed)
    frames = {c.name: [] for c in rig}
    for i in range(N_EMPTY + len(poses)):
        imgs = room_images(rig, None if i < N_EMPTY else poses[i - N_EMPTY], rng, model=model)
        for c, off, img in zip(rig, OFFSETS, imgs):
            frames[c.name].append((T0 + i * PERIOD + off, img))
    return frames


def person_scene(world, n: int, seed: int = 3):
    """Return (poses, frames): ``n`` poses the cheap schedule finds, after the empty room."""
    from silpose_ros.core.poses import sample_poses

    poses = sample_poses(*world, n, seed=seed)
    return poses, render(world, poses)


def camera_bags(frames, root) -> dict:
    """Return the recording of ``frames`` as two camera bags: sqlite3 raw and MCAP JPEG."""
    import bag_fixtures

    return {
        'sqlite3-raw': bag_fixtures.write_camera_bag(root / 'raw_db3', frames, storage='sqlite3'),
        'mcap-jpeg': bag_fixtures.write_camera_bag(
            root / 'jpeg_mcap', frames, storage='mcap', compressed='jpeg'
        ),
    }


def params_file(tmp_path, **over) -> Path:
    """Return a parameter file in the nodes' format: camera_sync and estimator sections."""
    est = {**CHEAP, **over}
    text = (
        'camera_sync:\n  ros__parameters:\n    resolution: "160x120"\n    slop: 0.02\n'
        f'    background_frames: {N_EMPTY}\n    workers: 2\n    diagnostics_period: 1.0\n'
        'estimator:\n  ros__parameters:\n'
        + ''.join(f'    {k}: {json.dumps(v)}\n' for k, v in est.items())
    )
    p = tmp_path / 'params.yaml'
    p.write_text(text)
    return p


def person_stamps(frames):
    first = next(iter(frames.values()))  # the first camera's stamps are the set stamps
    return [s for s, _ in first[N_EMPTY:]]


def read_csv(path):
    with open(path, newline='') as fh:
        return list(csv.DictReader(fh))


def repeating_bag(world, folder, n: int):
    """Return (an MCAP/JPEG camera bag of n person sets cycling 3 poses, their stamps)."""
    import bag_fixtures
    from silpose_ros.core.poses import sample_poses

    model, rig = world
    poses = sample_poses(model, rig, 3, seed=3)[np.arange(n) % 3]
    frames = render(world, poses, seed=1)
    return bag_fixtures.write_camera_bag(folder, frames, storage='mcap', compressed='jpeg'), \
        person_stamps(frames)
