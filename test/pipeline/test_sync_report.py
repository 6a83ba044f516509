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
The ROS-free report of camera_sync: counters, /diagnostics levels and texts, watchdog warnings.

A fake stage stands in for SilhouetteStage (only its background state is read).
"""

from silpose_ros.pipeline import health, sync_report
from silpose_ros.pipeline.sets import ApproximateTimeSynchronizer


class FakeClock:

    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


class FakeStage:

    def __init__(self, state='ready', has_background=True, progress=None):
        self.state = state
        self.source = ''
        self.last_refusal = ''
        self.has_background = has_background
        self.progress = progress

    def capture_progress(self):
        return self.progress


NAMES = ['cam0', 'cam1']


def report(stage, hl, sync=None, bad=None):
    sync = sync or ApproximateTimeSynchronizer(NAMES, 10, 0.01)
    bad = bad or {'unsupported_encoding': [0, 0], 'wrong_size': [0, 0]}
    w = hl.take_window()
    return sync_report.statuses('camera_sync', stage, hl, w, sync_report.counters(
        stage, hl, sync.stats, bad))


def feed(hl, clock, images_per_s, sets_per_s):
    clock.t += 1.0
    for _ in range(images_per_s):
        hl.received(0)
        hl.received(1)
    hl.count('sets_published', sets_per_s)


def test_counters_keys_and_values():
    clock = FakeClock()
    hl = health.Health(NAMES, 3.0, clock=clock)
    sync = ApproximateTimeSynchronizer(NAMES, 10, 0.01)
    hl.received(0)
    hl.count('sets_synchronised', 2)
    hl.count('worker_busy')
    hl.took(0.004)
    bad = {'unsupported_encoding': [1, 0], 'wrong_size': [0, 2]}
    c = sync_report.counters(FakeStage(progress=(3, 10)), hl, sync.stats, bad)
    assert c['received'] == {'cam0': 1, 'cam1': 0}
    assert c['unsupported_encoding'] == {'cam0': 1, 'cam1': 0}
    assert c['wrong_size'] == {'cam0': 0, 'cam1': 2}
    assert c['sets_synchronised'] == 2 and c['sets_published'] == 0
    assert c['sets_dropped'] == {'worker_busy': 1}
    assert set(c['messages_dropped']) and not any(c['messages_dropped'].values())
    assert abs(c['time_per_set_ms'] - 4.0) < 1e-9
    assert c['background'] == 'ready' and c['capture_progress'] == 3 and c['errors'] == {}


def test_missing_background_warns():
    clock = FakeClock()
    hl = health.Health(NAMES, 3.0, clock=clock)
    feed(hl, clock, 10, 10)
    status = report(FakeStage('missing', has_background=False), hl)[0]
    assert status.level == health.WARN
    assert status.message == 'no background: call ~/capture_background'
    assert status.name == 'camera_sync: synchronisation'


def test_errors_in_the_window_are_an_error():
    clock = FakeClock()
    hl = health.Health(NAMES, 3.0, clock=clock)
    feed(hl, clock, 10, 10)
    hl.error('ValueError', 'bad image')
    statuses = report(FakeStage(), hl)
    assert statuses[0].level == health.ERROR
    assert statuses[0].message == '1 sets failed, see the entries by cause'
    assert statuses[1].name == 'camera_sync: ValueError' and statuses[1].level == health.ERROR


def test_output_under_half_the_input_warns_and_a_good_flow_is_ok():
    clock = FakeClock()
    hl = health.Health(NAMES, 3.0, clock=clock)
    feed(hl, clock, 10, 4)
    status = report(FakeStage(), hl)[0]
    assert status.level == health.WARN and 'under half' in status.message
    feed(hl, clock, 10, 10)
    status = report(FakeStage(), hl)[0]
    assert status.level == health.OK
    assert status.message == 'publishing silhouettes at 10.0 Hz'
    values = dict(status.values)
    assert values['input rate cam0 (Hz)'] == '10.00' and values['set rate (Hz)'] == '10.00'
    assert values['sets published'] == '14' and values['background'] == 'ready'


def test_silent_camera_warns_and_capturing_is_ok():
    clock = FakeClock()
    hl = health.Health(NAMES, 3.0, clock=clock)
    clock.t += 5.0
    hl.received(0)
    status = report(FakeStage(), hl)[0]  # and nothing comes out: an error, with the reason
    assert status.level == health.ERROR and status.message.endswith('; no images from cam1')
    hl.received(0)
    hl.count('sets_published')  # sets still come out (degraded): a warning
    status = report(FakeStage(), hl)[0]
    assert status.level == health.WARN and status.message == 'no images from cam1'
    hl.received(1)
    status = report(FakeStage('capturing', has_background=False, progress=(2, 5)), hl)[0]
    assert status.level == health.OK and status.message == 'capturing the background'
    assert dict(status.values)['background capture'] == '2/5 sets'


def test_watchdog_warns_once_per_increase():
    clock = FakeClock()
    hl = health.Health(NAMES, 3.0, clock=clock)
    sync = ApproximateTimeSynchronizer(NAMES, 10, 0.01)
    dog = sync_report.Watchdog(['/cam0/image_raw', '/cam1/image_raw'], 0.01)
    assert dog.check(hl, sync.stats) == []
    hl.count('worker_busy', 2)
    sync.stats.out_of_order[1] += 1
    sync.stats.dropped['unmatched'][0] += 3
    keys = [k for k, _ in dog.check(hl, sync.stats)]
    assert keys == ['busy', 'unmatched', ('ooo', 'cam1')]
    texts = dict(dog.check(hl, sync.stats))
    assert texts == {}  # nothing rose since
    sync.stats.dropped['unmatched'][0] += 1
    (key, text), = dog.check(hl, sync.stats)
    assert key == 'unmatched' and text.startswith('4 images dropped without a set so far (4 with')


def test_watchdog_silent_asks_the_graph_only_for_cameras_never_heard_of():
    clock = FakeClock()
    hl = health.Health(NAMES, 3.0, clock=clock)
    dog = sync_report.Watchdog(['/cam0/image_raw', '/cam1/image_raw'], 0.01)
    assert dog.silent(hl, lambda i: 'x') == []
    hl.received(0)
    clock.t += 4.0
    asked = []
    (key, text), = dog.silent(hl, lambda i: asked.append(i) or f'no publisher {i}')
    assert key == 'silent' and asked == [1]
    assert text == 'no images for 3 s on: /cam0/image_raw, /cam1/image_raw. no publisher 1'


def test_texts():
    assert sync_report.capture_answer(None, (2, 5)) == (
        False, 'already capturing the background: 2/5 sets'
    )
    ok, text = sync_report.capture_answer(30, None)
    assert ok and text.startswith('capturing the background from the next 30 synchronised sets')
    assert '(none yet)' in sync_report.refused_text('people in view', False)
    text = sync_report.no_background_text('/ns/camera_sync')
    assert '/ns/camera_sync/capture_background' in text and 'set background_dir' in text


def test_the_no_background_warning_names_a_background_dir_that_failed():
    class Stage:
        last_refusal = 'background_dir: bg/cam1.npz: not a background .npz written by silpose'

    text = sync_report.no_background_text('/camera_sync', Stage())
    assert 'bg/cam1.npz: not a background .npz' in text and 'set background_dir' not in text
    assert '/camera_sync/capture_background' in text
    Stage.last_refusal = 'people in view'  # a refused capture: the parameter is still a cure
    assert 'set background_dir' in sync_report.no_background_text('/camera_sync', Stage())
