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

"""The estimator's counters and diagnostics, without ROS."""

from silpose_ros.pipeline import health
from silpose_ros.pipeline.estimation_report import EstimationReport
from silpose_ros.pipeline.sets import SetAssembler


class _Clock:

    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def _report(cameras=('left', 'right'), silent_after=5.0):
    clock = _Clock()
    h = health.Health(cameras, silent_after, clock=clock, times_kept=100)
    return EstimationReport(cameras, h, SetAssembler(len(cameras), 2, 1.0)), clock


def _main(report):
    return report.statuses('estimator', 'track', 'latest')[0]


def test_waiting_before_any_input():
    report, _ = _report()
    s = _main(report)
    assert (s.level, s.message) == (health.OK, 'waiting for silhouettes')
    assert s.name == 'estimator: pose estimation'
    assert dict(s.values)['mode'] == 'track' and dict(s.values)['frame policy'] == 'latest'


def test_processing_error_is_an_error_with_its_own_entry():
    report, clock = _report()
    for i in range(2):
        report.health.received(i)
    clock.t = 1.0
    report.failed('ValueError', 'ValueError: bad')
    main, *causes = report.statuses('estimator', 'track', 'latest')
    assert (main.level, main.message) == (health.ERROR, 'estimation failed: ValueError: bad')
    assert dict(main.values)['processing errors'] == '1'
    assert [(c.name, c.level) for c in causes] == [('estimator: ValueError', health.ERROR)]
    assert report.counters()['processing_errors'] == 1


def test_all_cameras_silent_after_input_is_an_error():
    report, clock = _report()
    for i in range(2):
        report.health.received(i)
    clock.t = 10.0
    s = _main(report)
    assert (s.level, s.message) == (
        health.ERROR, 'input stopped: no silhouettes from any camera')


def test_one_camera_silent_is_a_warning_naming_it():
    report, clock = _report()
    clock.t = 10.0
    report.health.received(0)
    s = _main(report)
    assert (s.level, s.message) == (health.WARN, 'no silhouettes from right')


def test_incomplete_sets_warn_naming_the_missing_camera():
    report, _ = _report()
    for ns in (1, 2, 3):  # queue_size 2: the oldest stamp is given up without 'right'
        assert report.check_silhouette(0, 'silhouettes/left', 'mono8', 4, 3, (4, 3)) is None
        complete, stale = report.assemble(0, ns, 'img', 'silhouettes/left')
        assert complete is None and stale == ''
    s = _main(report)
    assert (s.level, s.message) == (
        health.WARN, '1 incomplete sets (missing right), 0 images with old stamps')
    assert report.counters()['missing_from_incomplete_sets'] == {'left': 0, 'right': 1}


def test_old_stamp_is_refused_with_its_warning():
    report, _ = _report()
    for i in range(2):
        complete, _ = report.assemble(i, 2_000_000_000, f'img{i}', 'topic')
    assert complete == (2_000_000_000, ['img0', 'img1'], False)
    complete, stale = report.assemble(0, 1_500_000_000, 'late', 'silhouettes/left')
    assert complete is None
    assert stale == (
        "silhouettes/left: stamp 1.500000 s is not newer than the last set's (2.000000 s); "
        '1 such images so far, skipped'
    )
    assert report.counters()['out_of_order'] == {'left': 1, 'right': 0}


def test_unusable_silhouettes_are_counted_and_named():
    report, _ = _report()
    key, text = report.check_silhouette(0, 't', 'rgb8', 4, 3, (4, 3))
    assert key == ('encoding', 't', 'rgb8')
    assert text == "t: silhouettes must be mono8, got 'rgb8'; skipping these images"
    key, text = report.check_silhouette(1, 't', 'mono8', 5, 3, (4, 3))
    assert key == ('size', 't') and text.startswith('t: silhouette is 5x3, the parameter')
    c = report.counters()
    assert c['unsupported_encoding'] == {'left': 1, 'right': 0}
    assert c['wrong_size'] == {'left': 0, 'right': 1}
    s = _main(report)
    assert (s.level, s.message) == (
        health.WARN, 'unusable silhouettes (encoding or size), see the log')


def test_estimated_set_reports_rate_and_residual():
    report, clock = _report()
    for i in range(2):
        report.health.received(i)
    report.estimated(0.01, 0.25, 0.02, 1000, 0.5)
    clock.t = 1.0
    s = _main(report)
    assert (s.level, s.message) == (health.OK, 'estimating at 1.0 Hz, residual 0.250')
    values = dict(s.values)
    assert values['evaluations per second'] == '2000'
    assert values['latency (s)'] == '0.020'
    assert report.counters()['last_residual'] == 0.25


def test_fresh_searches_are_counted_by_the_check_that_started_them():
    report, clock = _report()
    assert dict(_main(report).values)['fresh searches (tracking)'] == 'none'
    for fresh in (None, ('residual', True), ('joint_step', False), ('residual', True)):
        report.estimated(0.01, 0.25, 0.02, 1000, 0.5, fresh=fresh)
    clock.t = 1.0
    values = dict(_main(report).values)
    assert values['fresh searches (tracking)'] == (
        '3 (2 kept the fresh pose; started by: residual 2, joint step 1)')
    c = report.counters()
    assert (c['fresh_searches'], c['fresh_searches_won'], c['sets_estimated']) == (3, 2, 4)
