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
