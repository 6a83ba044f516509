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

"""Frames lost on the way, told by the gaps in a camera's stamps, and what camera_sync says."""

import numpy as np
from silpose_ros.pipeline import health
from silpose_ros.pipeline.sync_input import SetIntake, StampGaps

PERIOD = 33_333_333  # 30 Hz


def test_gaps_in_stamps_count_the_lost_frames():
    g = StampGaps(2)
    for k in range(90):
        g.add(0, k * PERIOD)  # every frame
        if k % 3 != 2:
            g.add(1, k * PERIOD + 1000)  # one in three lost
    assert g.lost[0] == 0 and g.recent_loss(0) == 0.0
    assert abs(g.recent_loss(1) - 1 / 3) < 0.05
    assert 25 <= g.lost[1] <= 30  # 29 lost after the first ten steps set the period


def test_too_few_stamps_say_nothing():
    g = StampGaps(1)
    for k in range(5):
        g.add(0, 2 * k * PERIOD)
    assert g.recent_loss(0) is None


def _intake():
    names = ['a', 'b']
    hl = health.Health(names, silent_after=1.0)
    return SetIntake(names, queue_size=10, slop=0.02, missing_after=1.0, min_cameras=2,
                     worker_queue=4, hl=hl)


def test_loss_warning_names_the_camera_and_the_fix():
    intake = _intake()
    intake.reliability[:] = ['reliable', 'best_effort']
    for k in range(80):
        intake.add(0, k * PERIOD, None, 10**12 + k * PERIOD)
        if k % 2 == 0:
            intake.add(1, k * PERIOD, None, 10**12 + k * PERIOD)
    warnings = intake.loss_warnings()
    assert len(warnings) == 1 and warnings[0].startswith('b lost 5')
    assert 'best effort' in warnings[0] and 'publish reliable' in warnings[0]
    intake.reliability[1] = 'reliable'
    assert 'lower the camera rate' in intake.loss_warnings()[0]


def test_clock_offsets_use_the_transport_time_not_the_wait_in_a_queue():
    # camera b's callbacks run 0.9 s late (its reliable queue waits for a busy executor), but DDS
    # received its images on time: no clock offset, nothing refused
    intake = _intake()
    t0 = 10**12
    for k in range(40):
        t = k * PERIOD
        intake.add(0, t, None, t0 + t, received_ns=t0 + t)
        intake.add(1, t, None, t0 + t + 900_000_000, received_ns=t0 + t + 1_000_000)
    assert intake.offset_warnings() == []
    assert all(abs(o) < 0.005 for o in intake.offsets.offsets())
    # without the transport time the wait reads as a camera clock 0.9 s off, and it is refused
    late = _intake()
    for k in range(40):
        t = k * PERIOD
        late.add(0, t, None, t0 + t)
        late.add(1, t, None, t0 + t + 900_000_000)
    assert any('refused' in w for w in late.offset_warnings())


def test_a_stream_without_a_steady_rate_reports_no_loss():
    # sets sent whenever the last was done (the demo): irregular steps are not lost frames
    g = StampGaps(1)
    rng = np.random.default_rng(0)
    t = 0
    for _ in range(60):
        t += int(rng.uniform(0.15, 0.6) * 1e9)
        g.add(0, t)
    assert g.recent_loss(0) is None and g.lost[0] < 10


# the stamps one camera of silpose demo --frames 5 sent on a fresh clone (ns steps, measured): ten
# empty-room sets paced by camera_sync, 3 s to the first frame, 52 s while the estimator compiled
# its kernels, then frames sent as the estimates came back. The old rule read 45 lost frames
# (86 %) into the 3 s, and ~1000 into a 36 s compile pause.
DEMO_STEPS = [1150537581, 71039266, 67790705, 71550483, 63529890, 68154537, 64360023, 68670308,
              67142903, 3087927898, 52249974852, 1629824332, 245425020, 498383099]


def _feed(intake, steps):
    t = 10**12
    for step in [0, *steps]:
        t += step
        for i in range(len(intake.sync.names)):
            intake.add(i, t, None, t)
        yield t


def test_the_demo_pausing_is_not_frames_lost():
    for steps in (DEMO_STEPS, [*DEMO_STEPS[:9], 36 * 10**9, *DEMO_STEPS[11:]]):
        intake = _intake()
        intake.reliability[:] = ['best_effort'] * 2
        for _ in _feed(intake, steps):
            assert intake.loss_warnings() == []
        assert intake.gaps.lost == [0, 0]


def test_a_steady_stream_that_stops_now_and_then_lost_nothing():
    # 30 Hz with one gap of 20 periods and a pause of 10 s: the publisher stopped, twice
    g = StampGaps(1)
    stamps = [k * PERIOD for k in range(40)]
    stamps += [stamps[-1] + 20 * PERIOD + k * PERIOD for k in range(40)]
    stamps += [stamps[-1] + 10**10 + k * PERIOD for k in range(40)]
    for t in stamps:
        g.add(0, t)
        assert g.recent_loss(0) in (None, 0.0)
    assert g.recent_loss(0) == 0.0 and g.lost[0] == 0


def test_loss_is_told_across_a_pause_and_the_pause_is_not_counted():
    g = StampGaps(1)
    ks = [k for k in range(90) if k % 3 != 2]  # one in three lost
    for k in ks:
        g.add(0, k * PERIOD)
    for k in ks:  # the publisher paused 5 s (150 periods), then went on losing the same
        g.add(0, 5 * 10**9 + 90 * PERIOD + k * PERIOD)
    assert abs(g.recent_loss(0) - 1 / 3) < 0.05
    assert 50 <= g.lost[0] <= 60  # 59 lost after the period was set, none for the pause


def test_runs_of_lost_frames_of_a_busy_best_effort_subscription_are_told():
    # a camera's steps (in frame periods) under load, as silpose bench --qos' driver and
    # subscriber measured them (best effort, 79 % lost): mostly short runs, some of 10-14 frames
    runs = [1, 2, 4, 5, 1, 3, 14, 2, 4, 12, 5, 1, 6, 2, 4, 8, 10, 3, 11, 1, 2, 12, 4, 5, 14, 1, 2,
            3, 13, 4, 14, 5, 1, 4, 2, 1, 3, 8, 5, 4]
    intake = _intake()
    intake.reliability[:] = ['reliable', 'best_effort']
    t = 10**12
    for n in runs:
        for k in range(n):
            intake.add(0, t + k * PERIOD, None, t + k * PERIOD)
        t += n * PERIOD
        intake.add(1, t, None, t)
    assert intake.gaps.recent_loss(1) > 0.7
    warnings = intake.loss_warnings()
    assert len(warnings) == 1 and warnings[0].startswith('b lost') and 'best effort' in warnings[0]
