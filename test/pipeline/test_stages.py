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
The ROS-free stages every front end shares.

Health (counters on one steady clock), SilhouetteStage (header checks, background capture,
silhouettes) and EstimationStage (estimate, nobody in view -> reset, failures as results).
"""

import numpy as np
import pytest
from silpose_ros.core.anneal import AnnealConfig
from silpose_ros.core.avatar import AvatarModel
from silpose_ros.core.background import BackgroundParams, BackgroundSizeError
from silpose_ros.core.cameras import default_rig
from silpose_ros.core.estimator import EstimatorConfig, PoseEstimator
from silpose_ros.core.poses import sample_poses
from silpose_ros.core.raster import render_pose
from silpose_ros.pipeline import estimation, health, silhouettes


class FakeClock:

    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


# ------------------------------------------------------------------------------------------------
# Health
def test_health_windows_silence_and_rates():
    clock = FakeClock()
    h = health.Health(['a', 'b'], silent_after=2.0, clock=clock)
    assert h.silent() == []  # nothing is silent before silent_after has passed since the start
    clock.t += 1.0
    for _ in range(4):
        h.received(0)
    h.count('sets', 3)
    w = h.take_window()
    assert (
        w.seconds == pytest.approx(1.0) and w.stream_rates == [4.0, 0.0] and w.rate('sets') == 3.0
    )
    clock.t += 2.5
    assert h.silent() == [0, 1]  # 'a' spoke 2.5 s ago, 'b' never
    h.received(0)
    assert h.silent() == [1]
    w = h.take_window()
    assert (
        w.counts['sets'] == 0 and h.totals['sets'] == 3
    )  # a window starts afresh, totals keep counting


def test_health_one_status_per_cause_with_the_last_example():
    clock = FakeClock()
    h = health.Health(['a'], silent_after=1.0, clock=clock)
    h.error('MalformedImage', 'cam_a: data has 10 bytes, expected 20')
    h.error('MalformedImage', 'cam_b: step 3 is smaller')
    h.error('MemoryError', 'unable to allocate')
    w = h.take_window()
    st = {s.name: s for s in h.error_statuses('camera_sync', w)}
    assert set(st) == {'camera_sync: MalformedImage', 'camera_sync: MemoryError'}
    s = st['camera_sync: MalformedImage']
    assert s.level == health.ERROR and '2 in the last' in s.message and 'cam_b' in s.message
    assert dict(s.values)['count'] == '2' and 'cam_b' in dict(s.values)['last example']
    clock.t += 5.0
    quiet = h.take_window()
    assert all(s.level == health.OK for s in h.error_statuses('camera_sync', quiet))
    assert h.totals['errors'] == 3


def test_flow_status_levels():
    assert health.flow_status(0.0, 0.0, 'sets', 'silhouettes') is None
    assert health.flow_status(30.0, 0.0, 'sets', 'silhouettes')[0] == health.ERROR
    assert health.flow_status(30.0, 10.0, 'sets', 'silhouettes')[0] == health.WARN
    assert health.flow_status(30.0, 20.0, 'sets', 'silhouettes') is None


# ------------------------------------------------------------------------------------------------
# silhouettes
def _frames(rig, person: bool, seed: int):
    rng = np.random.default_rng(seed)
    out = []
    for cam in rig:
        img = np.clip(120 + rng.normal(0, 2.0, (cam.height, cam.width, 3)), 0, 255).astype(
            np.uint8
        )
        if person:
            img[160:320, 280:360] = (245, 240, 235)
        out.append(img)
    return out


def test_silhouette_stage_captures_then_cuts_the_person():
    rig = default_rig()
    stage = silhouettes.SilhouetteStage(list(rig)[:2], (160, 120), BackgroundParams(), threads=2)
    try:
        assert stage.check_header(0, 640, 480, '32FC1')[0] == silhouettes.UNSUPPORTED_ENCODING
        assert stage.check_header(1, 320, 240, 'rgb8')[0] == silhouettes.WRONG_SIZE
        assert stage.check_header(0, 640, 480, 'bgr8') is None
        cams = list(rig)[:2]
        assert stage.process(_frames(cams, False, 0)).reason == 'no_background'
        assert stage.start_capture(3) and not stage.start_capture(3)
        assert stage.state == silhouettes.CAPTURING
        outcomes = [stage.process(_frames(cams, False, k)) for k in range(1, 4)]
        # the set that completes the first capture gives no silhouettes either
        assert [o.silhouettes for o in outcomes] == [None] * 3 and outcomes[-1].captured == 3
        assert stage.state == silhouettes.READY and stage.source == 'captured 3 sets'
        out = stage.process(_frames(cams, True, 9))
        assert out.silhouettes is not None and len(out.silhouettes) == 2
        for sil in out.silhouettes:
            assert sil.shape == (120, 160) and set(np.unique(sil)) <= {0, 255}
            assert 0.01 < (sil > 0).mean() < 0.2
        # a re-capture keeps the old background in use meanwhile
        stage.start_capture(2)
        assert stage.process(_frames(cams, True, 10)).silhouettes is not None
        with pytest.raises(BackgroundSizeError, match='320x240'):
            stage.silhouettes([np.zeros((240, 320, 3), np.uint8)] * 2)
    finally:
        stage.close()


def test_a_damaged_background_file_from_camera_info_is_a_refusal(tmp_path):
    """Cameras from camera_info load background_dir: a damaged .npz is reported, not raised."""
    rig = list(default_rig())[:2]
    stage = silhouettes.SilhouetteStage(rig, (160, 120), BackgroundParams())
    bad = tmp_path / 'bg.npz'
    bad.write_bytes(b'PK\x03\x04' + bytes(100))  # a zip's start, the rest lost
    try:
        stage.set_cameras(rig, str(bad))
        assert stage.state == silhouettes.MISSING
        assert stage.last_refusal.startswith(f'background_dir: {bad}: not a background .npz')
    finally:
        stage.close()


def test_a_capture_that_is_not_an_empty_scene_is_refused_unless_forced():
    rig = list(default_rig())[:2]
    stage = silhouettes.SilhouetteStage(rig, (160, 120), BackgroundParams())

    def walking(k):
        frames = _frames(rig, False, k)
        for f in frames:
            f[160:320, 100 + 60 * k:180 + 60 * k] = (245, 240, 235)
        return frames

    try:
        # a person walks through the first capture: refused, still no background
        stage.start_capture(3)
        outcomes = [stage.process(walking(k)) for k in range(3)]
        assert 'moves between frames' in outcomes[-1].refused and not outcomes[-1].captured
        assert stage.state == silhouettes.MISSING and 'moves' in stage.last_refusal
        # the empty room is learnt
        stage.start_capture(3)
        assert [stage.process(_frames(rig, False, k)).captured for k in range(3)] == [0, 0, 3]
        # a person standing still in a re-capture differs from the background in use: refused,
        # and the old background stays in use
        stage.start_capture(3)
        outcomes = [stage.process(_frames(rig, True, 10 + k)) for k in range(3)]
        assert 'differs from the background in use' in outcomes[-1].refused
        assert stage.state == silhouettes.READY and outcomes[-1].silhouettes is not None
        assert (outcomes[-1].silhouettes[0] > 0).mean() > 0.01  # the person is still cut out
        # forced, the same capture is learnt
        stage.force_background = True
        stage.start_capture(3)
        assert [stage.process(_frames(rig, True, 20 + k)).captured for k in range(3)] == [0, 0, 3]
        assert stage.last_refusal == ''
    finally:
        stage.close()


# ------------------------------------------------------------------------------------------------
# estimation
@pytest.fixture(scope='module')
def estimation_stage():
    model = AvatarModel.load()
    rig = default_rig()
    cfg = EstimatorConfig(
        anneal=AnnealConfig(nover=2, nlimit=1, seed=3), restarts=2, mode='tracking'
    )
    return estimation.EstimationStage(PoseEstimator(rig, model, cfg)), model, rig


def test_estimation_stage_ok_no_person_and_failure(estimation_stage):
    stage, model, rig = estimation_stage
    truth = sample_poses(model, rig, 1, seed=5)[0]
    masks = render_pose(rig.at_resolution((160, 120)), model, truth)
    r = stage.estimate(masks, residual_image=True)
    assert r.ok and r.pose.shape == (model.dof,) and 0.0 <= r.residual < 0.5 and r.evaluations > 0
    assert r.residual_image.shape[0] == 120 and r.residual_image.shape[1] >= 160 * len(rig)
    assert stage.estimator.previous is not None
    # nobody in view: no pose, and tracking starts afresh
    r = stage.estimate([np.zeros((120, 160), bool)] * len(rig))
    assert r.status == estimation.NO_PERSON and r.pose is None and stage.estimator.previous is None
    # any other failure is a result with its cause, not an exception
    r = stage.estimate([np.ones((7, 9), bool)] * len(rig))
    assert r.status == estimation.FAILED and r.cause and r.detail
