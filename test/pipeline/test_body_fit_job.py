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

"""The live body fit's job without ROS: the sets it takes, its thread, its refusals, the swap."""

from dataclasses import replace
import time
from types import SimpleNamespace

import numpy as np
import pytest
from silpose_ros.core.avatar import AvatarModel
from silpose_ros.core.poses import on_floor, sample_poses
from silpose_ros.core.raster import render_pose
from silpose_ros.pipeline import health
from silpose_ros.pipeline.body_fit_job import (
    BodyFitJob, default_body_file, FitSettings, implausible, SetCollection,
)

RES = (160, 120)


@pytest.fixture(scope='module')
def other_body(model, rig):
    """Return (truth body, 6 sets of its exact silhouettes at RES): longer legs, shorter arms."""
    truth = model.with_shape(thigh=1.1, shin=1.1, upper_arm=0.92)
    poses = on_floor(truth, sample_poses(truth, rig, 6, seed=3))
    return truth, [render_pose(rig.at_resolution(RES), truth, q) for q in poses]


def _wait_idle(job, timeout=120.0):
    end = time.monotonic() + timeout
    while job.state != 'idle' and time.monotonic() < end:
        time.sleep(0.05)
    assert job.state == 'idle', f'the fit did not end in {timeout} s ({job.state})'


def test_a_set_needs_a_person_in_two_cameras_and_whole(rig, other_body):
    _, sets = other_body
    s = SetCollection(rig.names)
    assert s.add(sets[0])
    empty = [np.zeros_like(m) for m in sets[0]]
    assert not s.add(empty)
    one = [sets[0][0]] + empty[1:]
    assert not s.add(one)  # one camera is not enough
    cut = [m.copy() for m in sets[0]]
    cols = np.flatnonzero(cut[2].any(axis=0))
    mid = (cols[0] + cols[-1]) // 2
    cut[2] = np.roll(cut[2], -mid, axis=1)  # the person's left half out of camera 2's view
    cut[2][:, cut[2].shape[1] - mid:] = False
    assert not s.add(cut)
    assert (len(s.sils), s.empty, s.partly, s.looked) == (1, 2, [[rig.names[2]]], 4)
    assert s.refusal(1, 'x') == ''
    assert s.refusal(5, 'x').startswith('too few sets with a person for a body fit: 1 of 4')
    assert 'background' not in s.refusal(5, 'x')  # a person was seen: no hint
    nobody = SetCollection(rig.names)
    nobody.add(empty)
    assert nobody.refusal(5, 'x') == (
        'too few sets with a person for a body fit: 0 of 1 sets usable (1 without a person in '
        'two cameras), need at least 5; none shows a person: was the person in view when the '
        'background was learnt?')
    s.add(cut)
    s.add(cut)
    assert 'only partly in view in 3 of 6 sets' in s.refusal(5, 'choose better')
    assert s.refusal(5, 'choose better').endswith('choose better')


def test_a_blob_at_the_border_that_is_not_the_person_cuts_nothing(rig, other_body):
    # studio_4cam_background: a floor patch at cam2's left edge, a lamp at cam3's right, in
    # every frame; fit-body refused the whole recording as a person only partly in view
    _, sets = other_body
    s = SetCollection(rig.names)
    blob = [m.copy() for m in sets[0]]
    assert not blob[1][:8, :8].any()
    blob[1][:8, :8] = True  # 64 px in the corner, apart from the person
    assert s.add(blob) and s.partly == []


def test_the_job_fits_beside_the_estimation_and_swaps_between_sets(
        model, rig, other_body, cheap_estimator, tmp_path):
    truth, sets = other_body
    logs, published = [], []
    job = BodyFitJob(rig, lambda level, text: logs.append((level, text)), published.append)
    config = replace(cheap_estimator, resolution=RES)
    settings = FitSettings(str(tmp_path / 'fit' / 'person.yaml'), sets=5, rounds=1, interval=0.5,
                           timeout=60.0)
    ok, text = job.start(model, config, settings)
    assert ok and 'collecting the next 5 sets' in text
    again, why = job.start(model, config, settings)
    assert not again and 'running already' in why
    bad = replace(settings, path=str(tmp_path / 'person.urdf'))
    assert job.start(model, config, bad) == (
        False, f"parameter 'body_fit_file': {bad.path} must end in .yaml")
    stage = SimpleNamespace(config=config, estimator=None)
    for k, sil in enumerate(sets):
        job.offer(k * 10**9, sil)
        job.offer(k * 10**9 + 10**8, sil)  # 0.1 s later: closer than the interval, not taken
    assert job.status('estimator').message.startswith(('collecting sets: 5 of 5', 'fitting on 5'))
    assert job.on_set(stage, 0, sets[0]) is None  # nothing fitted yet: the body stays
    _wait_idle(job)
    status = job.status('estimator')
    assert status.level == health.OK, status.message
    assert 'in use, saved to' in status.message and status.name == 'estimator: body fit'
    fitted = job.on_set(stage, 1, sets[1])
    assert fitted is not None and published == [fitted]
    assert stage.estimator.model is fitted and stage.estimator.config is config
    assert job.swap(stage) is None  # taken once
    saved = AvatarModel.load(tmp_path / 'fit' / 'person.yaml')
    assert saved.shape == pytest.approx(fitted.shape, abs=1e-4)  # the file keeps 5 digits
    assert saved.shape != model.shape
    assert (tmp_path / 'fit' / 'person.urdf').read_text() == fitted.to_urdf()
    assert any('round 1' in t for _, t in logs) and logs[-1][0] == 'info'


def test_a_fit_without_a_person_is_refused_and_the_body_kept(
        model, rig, other_body, cheap_estimator, tmp_path):
    _, sets = other_body
    logs = []
    job = BodyFitJob(rig, lambda level, text: logs.append((level, text)))
    settings = FitSettings(str(tmp_path / 'no.yaml'), sets=5, rounds=1, interval=0.0,
                           timeout=0.3)
    assert job.start(model, replace(cheap_estimator, resolution=RES), settings)[0]
    for k in range(3):
        job.offer(k, [np.zeros_like(m) for m in sets[0]])
    _wait_idle(job, timeout=10.0)
    status = job.status('estimator')
    assert status.level == health.WARN
    assert 'refused, the body is kept: too few sets with a person' in status.message
    assert '0 of 3 sets usable (3 without a person' in status.message
    assert logs[-1] == ('warning', status.message)
    assert job.swap(SimpleNamespace(config=None, estimator='old')) is None
    assert not (tmp_path / 'no.yaml').exists()
    assert job.start(model, replace(cheap_estimator, resolution=RES), settings)[0]  # again
    job.stop()


def test_a_shape_at_its_bounds_or_a_residual_not_lowered_is_implausible():
    good = SimpleNamespace(residual=1.0, start_residual=2.0, at_bounds=[])
    assert implausible(good) == ''
    assert 'shape at its bounds (thigh)' in implausible(replace_ns(good, at_bounds=['thigh']))
    assert 'not lowered' in implausible(replace_ns(good, residual=2.0))


def replace_ns(ns, **changes):
    return SimpleNamespace(**{**vars(ns), **changes})


def test_the_default_file_is_under_ros_home(monkeypatch, tmp_path):
    monkeypatch.setenv('ROS_HOME', str(tmp_path))
    assert default_body_file() == tmp_path / 'silpose_ros' / 'fitted_avatar.yaml'
    values = {'body_fit_file': '', 'body_fit_sets': 7, 'body_fit_rounds': 2,
              'body_fit_interval': 0.25, 'body_fit_timeout': 9.0}
    s = FitSettings.from_values(values)
    assert (s.path, s.sets, s.rounds, s.interval, s.timeout) == (
        str(default_body_file()), 7, 2, 0.25, 9.0)
    monkeypatch.delenv('ROS_HOME')
    assert str(default_body_file()).endswith('.ros/silpose_ros/fitted_avatar.yaml')
