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
Degraded operation and honest synchronisation, without ROS.

Cameras left out of the sets after ``missing_after`` (and back with their next image), clock
offsets measured from arrival times with images beyond the slop refused, the reports' levels,
and estimation from the cameras present only.
"""

import numpy as np
import pytest
from silpose_ros.core.anneal import AnnealConfig
from silpose_ros.core.avatar import AvatarModel
from silpose_ros.core.cameras import default_rig
from silpose_ros.core.estimator import EstimatorConfig, PoseEstimator
from silpose_ros.core.poses import sample_poses
from silpose_ros.core.raster import render_pose
from silpose_ros.pipeline import estimation, health, sync_report
from silpose_ros.pipeline.estimation_report import EstimationReport
from silpose_ros.pipeline.sets import ApproximateTimeSynchronizer, CLOCK_OFFSET, SetAssembler
from silpose_ros.pipeline.sync_input import ClockOffsets, SetIntake


S = 1_000_000_000
PERIOD = S // 30
NAMES = ['a', 'b', 'c', 'd']


class FakeClock:

    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


class FakeStage:
    state, source, last_refusal, has_background = 'ready', '', '', True

    def capture_progress(self):
        return None


def feed(intake, frames, skip=lambda i, k: False, ahead=lambda i, k: 0):
    """Send ``frames`` instants of the four cameras; ``ahead`` ns is a camera clock's error."""
    for k in frames:
        t = 1000 * S + k * PERIOD
        for i in range(4):
            if not skip(i, k):
                intake.add(i, t + ahead(i, k), (i, k), t - 990 * S + 1000 * i)


def test_a_silent_camera_is_left_out_after_the_timeout_and_back_with_its_next_image():
    hl = health.Health(NAMES, 3.0)
    intake = SetIntake(NAMES, 10, 0.02, 0.5, 3, 1000, hl)
    feed(intake, range(60), skip=lambda i, k: i == 3 and 20 <= k < 40)
    sets = list(intake.work)
    missing = [s.missing for s in sets]
    assert missing[:20] == [()] * 20 and missing[-19:] == [()] * 19  # full before and after
    degraded = [s for s in sets if s.missing]
    assert degraded and all(s.missing == (3,) and s.items[3] is None for s in degraded)
    # from the timeout on: the newest queue_size frames before it, then every frame until its
    # first image back (the others of that instant came first)
    assert [s.items[0][1] for s in degraded] == list(range(26, 41))
    assert hl.totals['sets_degraded'] == len(degraded) == intake.sync.stats.degraded_sets
    assert all(s.spread <= 0.02 for s in sets)


def test_no_set_below_min_cameras_and_without_a_timeout_nothing_is_left_out():
    hl = health.Health(NAMES, 3.0)
    intake = SetIntake(NAMES, 10, 0.02, 0.5, 3, 1000, hl)
    feed(intake, range(40), skip=lambda i, k: i >= 2 and k >= 10)  # two of four go silent
    assert len(intake.work) == 10 and intake.sync.absent() == [2, 3]
    sync = ApproximateTimeSynchronizer(NAMES, 10, 0.02)  # missing_after 0: the old contract
    for k in range(40):
        for i in range(4 if k < 10 else 3):
            sync.add(i, 1000 * S + k * PERIOD, k)
    assert sync.stats.sets == 10 and sync.absent() == []


def test_clock_offsets_name_the_camera_that_is_off():
    off = ClockOffsets(4, window=30, min_samples=10)
    assert off.offsets() == [None] * 4
    for k in range(30):
        for i in range(4):
            off.add(i, k * PERIOD + (200_000_000 if i == 2 else 0) + 1000 * i, k * PERIOD + 5 * S)
    got = off.offsets()
    assert got[2] == pytest.approx(0.2, abs=1e-4)
    assert all(abs(got[i]) < 1e-4 for i in (0, 1, 3))
    # stamps at their own pace (a test's made-up stamps, a bag at another rate) and a camera that
    # lost images: the images of one burst still agree
    off = ClockOffsets(4, window=30, min_samples=10, every=1)
    for k in range(40):
        for i in range(4):
            if not (i == 0 and k % 7 == 0):
                off.add(i, 10**12 + k * PERIOD + i * 1_500_000, 5 * S + k * k * 10**8 + i * 10**5)
    assert all(abs(o) < 0.003 for o in off.offsets()), off.offsets()


def test_a_camera_off_by_more_than_the_slop_is_refused_and_reported():
    hl = health.Health(NAMES, 3.0, clock=FakeClock())
    intake = SetIntake(NAMES, 10, 0.02, 0.5, 3, 1000, hl)
    feed(intake, range(60), ahead=lambda i, k: 200_000_000 if i == 2 else 0)
    refused = intake.sync.stats.dropped[CLOCK_OFFSET]
    assert refused[2] >= 40 and refused[0] == refused[1] == refused[3] == 0
    late = list(intake.work)[-20:]
    assert all(s.missing == (2,) for s in late)  # estimated without it, not paired wrongly
    assert intake.offset_texts()[2] == '+200.0'
    assert intake.offset_warnings() == ['c clock +200 ms off the rig (its images are refused)']
    c = sync_report.counters(FakeStage(), hl, intake.sync.stats,
                             {'unsupported_encoding': [0] * 4, 'wrong_size': [0] * 4}, intake)
    assert c['dropped_by_camera']['c']['clock_offset'] == refused[2]
    hl._clock.t += 1.0
    main = sync_report.statuses('camera_sync', FakeStage(), hl, hl.take_window(), c)[0]
    values = dict(main.values)
    assert main.level == health.WARN and 'degraded: sets from 3 of 4 cameras, without c' in (
        main.message) and 'c clock +200 ms' in main.message
    assert values['clock offset c (ms)'] == '+200.0'
    assert values['images dropped c'].startswith('clock_offset ')
    warnings = dict(sync_report.Watchdog(NAMES, 0.02).check(hl, intake.sync.stats, intake))
    assert ('offset', 'c') in warnings and 'degraded' in warnings


def test_half_the_slop_warns_without_refusing():
    hl = health.Health(NAMES, 3.0)
    intake = SetIntake(NAMES, 10, 0.02, 0.5, 3, 1000, hl)
    feed(intake, range(40), ahead=lambda i, k: 14_000_000 if i == 1 else 0)
    assert sum(intake.sync.stats.dropped[CLOCK_OFFSET]) == 0
    assert intake.offset_warnings() == ['b clock +14 ms off the rig (refused beyond 100 ms)']


def test_nothing_published_while_images_arrive_is_an_error_even_with_a_silent_camera():
    clock = FakeClock()
    hl = health.Health(NAMES, 1.0, clock=clock)
    intake = SetIntake(NAMES, 10, 0.02, 0.5, 3, 1000, hl)
    clock.t += 2.0
    for _ in range(10):
        hl.received(0)
    c = sync_report.counters(FakeStage(), hl, intake.sync.stats,
                             {'unsupported_encoding': [0] * 4, 'wrong_size': [0] * 4}, intake)
    main = sync_report.statuses('camera_sync', FakeStage(), hl, hl.take_window(), c)[0]
    assert main.level == health.ERROR and 'no silhouette sets come out' in main.message
    assert 'no images from b, c, d' in main.message


# ------------------------------------------------------------------------------------------------
# the estimator
@pytest.fixture(scope='module')
def stage_and_truth():
    model, rig = AvatarModel.load(), default_rig()
    cfg = EstimatorConfig(anneal=AnnealConfig(nover=2, nlimit=1, seed=3), restarts=2,
                          mode='tracking')
    truth = sample_poses(model, rig, 1, seed=5)[0]
    masks = render_pose(rig.at_resolution((160, 120)), model, truth)
    return estimation.EstimationStage(PoseEstimator(rig, model, cfg), min_cameras=3), masks


def test_a_set_without_a_camera_is_estimated_from_the_others_and_says_so(stage_and_truth):
    stage, masks = stage_and_truth
    full = stage.estimate(masks)
    assert full.ok and full.missing == ()
    names = stage.estimator.rig.names
    r = stage.estimate([None, *masks[1:]], residual_image=True)
    assert r.ok and r.missing == (names[0],) and 0.0 <= r.residual < 0.5
    assert len(stage.estimator.rig) == 4  # the full rig is back after the set
    assert (r.residual_image[:, :160] == 96).all()  # the missing camera's tile is plain grey
    # the residual is the pooled one over the three cameras, for this pose
    three = PoseEstimator(stage.estimator.rig.select(names[1:]), stage.estimator.model)
    three.evaluator.set_observation(masks[1:])
    assert r.residual == pytest.approx(three.evaluator.evaluate_one(r.pose))
    ctx = estimation.residual_context(r, names)
    assert ctx.level == health.WARN and ctx.message == (
        f'degraded: from 3 of 4 cameras, without {names[0]}')
    assert dict(ctx.values)['cameras missing'] == names[0]
    assert estimation.residual_context(full, names).message == 'from all 4 cameras'
    back = stage.estimate(masks)
    assert back.ok and back.missing == ()


def test_fewer_than_min_cameras_is_a_failure_with_its_cause(stage_and_truth):
    stage, masks = stage_and_truth
    r = stage.estimate([None, None, *masks[2:]])
    assert r.status == estimation.FAILED and r.cause == estimation.TOO_FEW_CAMERAS
    assert 'min_cameras is 3' in r.detail


def test_the_estimator_report_warns_degraded_and_takes_a_0x0_image():
    clock = FakeClock()
    hl = health.Health(NAMES, 3.0, clock=clock)
    report = EstimationReport(NAMES, hl, SetAssembler(4))
    assert report.check_silhouette(3, 't', 'mono8', 0, 0, (160, 120)) is None
    for i in range(4):
        hl.received(i)
    hl.count('sets_complete')
    report.estimated(0.01, 0.2, 0.02, 100, 0.01, missing=('d',))
    clock.t += 1.0
    s = report.statuses('estimator', 'single', 'all')[0]
    assert s.level == health.WARN
    assert s.message == 'degraded: estimating from 3 of 4 cameras, without d, at 1.0 Hz'
    assert dict(s.values)['cameras missing'] == 'd'


def test_the_estimator_report_flags_a_stall_and_a_slow_output():
    clock = FakeClock()
    hl = health.Health(NAMES, 30.0, clock=clock)
    report = EstimationReport(NAMES, hl, SetAssembler(4))
    report.estimated(0.1, 0.2, 0.02, 100, 0.1)
    report.statuses('estimator', 'single', 'latest')
    clock.t += 1.0
    hl.count('sets_complete', 10)
    hl.count('sets_estimated', 3)
    s = report.statuses('estimator', 'single', 'latest')[0]
    assert s.level == health.WARN and 'under half' in s.message
    clock.t += 2.0
    hl.count('sets_complete', 20)
    s = report.statuses('estimator', 'single', 'latest')[0]
    assert s.level == health.ERROR and 'no estimates come out' in s.message
    np.testing.assert_equal(report.counters()['sets_complete'], 30)


def test_at_a_low_frame_rate_a_camera_whose_image_is_on_its_way_is_not_left_out():
    """Sets seconds apart (the demo on a slow host): the last camera, 30 ms late, is waited for."""
    hl = health.Health(NAMES, 3.0)
    intake = SetIntake(NAMES, 10, 0.02, 0.5, 3, 1000, hl)
    for k in range(12):
        t = 1000 * S + k * 3 * S
        for i in range(4):
            intake.add(i, t, (i, k), t + 10_000_000 * i)  # each image 10 ms after the last
    sets = list(intake.work)
    assert len(sets) == 12 and all(s.missing == () for s in sets)
    assert intake.sync.stats.dropped_total() == 0


def test_transport_delay_within_max_clock_offset_is_not_refused():
    """A camera whose images always arrive 40 ms late: warned about, still paired (slop 20 ms)."""
    hl = health.Health(NAMES, 3.0)
    intake = SetIntake(NAMES, 10, 0.02, 0.5, 3, 1000, hl)
    feed_late = [(k, i) for k in range(60) for i in range(4)]
    for k, i in feed_late:
        t = 1000 * S + k * PERIOD
        intake.add(i, t, (i, k), t + (40_000_000 if i == 3 else 1000 * i))
    assert intake.sync.stats.dropped[CLOCK_OFFSET] == [0, 0, 0, 0]
    assert all(s.missing == () for s in intake.work)
    assert intake.offset_warnings() == ['d clock -40 ms off the rig (refused beyond 100 ms)']
