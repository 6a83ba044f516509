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
The live edge cue without ROS: camera_sync's mono8 maps and the estimator's pairing by stamp.

A set pairs with the maps of exactly its stamp; a set without them is Eq. 1 alone and the
diagnostics say so, naming the topics and the fix; a set waits for maps on their way only while
maps have been coming.
"""

import threading

import numpy as np
from silpose_ros.core.edge_cue import edge_maps, from_mono8
from silpose_ros.pipeline import health
from silpose_ros.pipeline.edges import edge_images, EdgeInbox, map_problem, MISSING


CAMS = ['a', 'b', 'c']
TOPICS = [f'/edges/{c}' for c in CAMS]
NS = 1_000_000_000


def _map(v=7):
    return np.full((120, 160), v, np.uint8)


def _inbox(**kw):
    return EdgeInbox(CAMS, TOPICS, **kw)


def test_a_set_pairs_with_the_maps_of_exactly_its_stamp():
    box = _inbox(wait_s=0.0)
    for i in range(3):
        box.add(i, NS, _map(i))
        box.add(i, NS + 1, _map(10 + i))  # a stamp 1 ns later is another set
    maps = box.take(NS + 1, [True] * 3)
    assert [int(m[0, 0]) for m in maps] == [10, 11, 12]
    # the older stamp was given up with the newer set; a map arriving for it now is late
    assert box.take(NS, [True] * 3) is None
    box.add(0, NS, _map())
    c = box.counters()
    assert c['sets_with_edges'] == 1 and c['sets_without_edges'] == 1 and c['edge_maps_late'] == 1
    assert c['edge_maps_received'] == {'a': 3, 'b': 2, 'c': 2}


def test_a_camera_missing_from_the_set_needs_no_map():
    box = _inbox(wait_s=0.0)
    box.add(0, NS, _map())
    box.add(1, NS, MISSING)  # camera_sync's 0x0: the camera is not in this set
    box.add(2, NS, _map())
    maps = box.take(NS, [True, False, True])
    assert maps[1] is None and maps[0].shape == (120, 160) and maps[2].shape == (120, 160)
    # a present camera whose map is 0x0 (or absent) has no map: Eq. 1 alone
    box.add(0, NS + 5, _map())
    box.add(1, NS + 5, MISSING)
    assert box.take(NS + 5, [True, True, False]) is None


def test_without_maps_the_status_warns_naming_the_topics_and_the_fix():
    box = _inbox(wait_s=0.0)
    assert box.status('estimator', 2.0, 'edges/{camera}').message.endswith('waiting for sets')
    for k in range(4):
        for i in (0, 2):  # camera b's maps never come
            box.add(i, NS + k, _map())
        assert box.take(NS + k, [True] * 3) is None
    s = box.status('estimator', 2.0, 'edges/{camera}')
    assert s.level == health.WARN and s.name == 'estimator: edges'
    assert s.message.startswith('edge_weight 2 but no /edges/b for 4 of the last 4 sets')
    assert 'Eq. 1 alone' in s.message and "edge_topic 'edges/{camera}'" in s.message
    assert 'camera_sync publishes them while subscribed' in s.message
    # once the maps come the window recovers
    for k in range(4, 4 + 30):
        for i in range(3):
            box.add(i, NS + k, _map())
        assert box.take(NS + k, [True] * 3) is not None
        box.refined()
    s = box.status('estimator', 2.0, 'edges/{camera}')
    assert s.level == health.OK and s.message == 'refining with edge maps: 30 of the last 30 sets'
    assert dict(s.values)['sets refined with edges'] == '30'
    assert dict(s.values)['sets without edges'] == '4'


def test_a_refused_map_is_named():
    assert "must be mono8, got 'rgb8'" in map_problem('/edges/a', 'rgb8', 160, 120, (160, 120))
    assert 'is 80x60' in map_problem('/edges/a', 'mono8', 80, 60, (160, 120))
    assert map_problem('/edges/a', 'mono8', 0, 0, (160, 120)) == ''
    assert map_problem('/edges/a', 'mono8', 160, 120, (160, 120)) == ''
    box = _inbox(wait_s=0.0)
    box.refuse(map_problem('/edges/a', 'rgb8', 160, 120, (160, 120)))
    box.take(NS, [True] * 3)
    s = box.status('estimator', 1.0, 'edges/{camera}')
    assert s.level == health.WARN
    assert 'Last refused: /edges/a: edge maps must be mono8' in s.message


def test_a_set_waits_for_maps_on_their_way_only_while_maps_come():
    box = _inbox(wait_s=5.0)
    for i in range(3):
        box.add(i, NS, _map())
    assert box.take(NS, [True] * 3) is not None and box.totals['waits'] == 0
    late = threading.Timer(0.05, lambda: [box.add(i, NS + 1, _map()) for i in range(3)])
    late.start()
    assert box.take(NS + 1, [True] * 3) is not None  # waited for them
    late.join()
    assert box.totals['waits'] == 1
    box.wait_s = 0.05
    assert box.take(NS + 2, [True] * 3) is None  # they do not come: one wait of wait_s
    assert box.take(NS + 3, [True] * 3) is None  # and no wait after that
    assert box.totals['waits'] == 2
    box.add(0, NS + 4, _map())  # maps come again: a set may wait again
    assert box.take(NS + 4, [True] * 3) is None and box.totals['waits'] == 3


def test_the_inbox_keeps_a_bounded_number_of_stamps_and_clears():
    box = _inbox(keep=5, wait_s=0.0)
    for k in range(20):
        box.add(0, NS + k, _map())
    assert len(box._maps) == 5 and min(box._maps) == NS + 15
    box.clear()
    assert not box._maps and box.status('e', 1.0, 'x').message.endswith('waiting for sets')


def test_stamps_that_jump_back_start_over():
    box = _inbox(wait_s=0.0)
    for i in range(3):
        box.add(i, 100 * NS, _map())
    assert box.take(100 * NS, [True] * 3) is not None
    box.add(0, 100 * NS - 1, _map())  # within a second behind the last set: late
    for i in range(3):  # the bag played again from its start
        box.add(i, 5 * NS, _map())
    assert box.take(5 * NS, [True] * 3) is not None
    assert box.counters()['edge_maps_late'] == 1


def test_camera_sync_maps_are_the_edge_cues_in_mono8(scene):
    model, rig, truth, sils = scene
    cams = list(rig.cameras)
    rng = np.random.default_rng(1)
    frames = [rng.integers(0, 255, (c.height, c.width, 3), dtype=np.uint8) for c in cams]
    masks = [np.where(s, np.uint8(255), np.uint8(0)) for s in sils[0]]
    masks[2] = None  # a camera missing from the set
    got = edge_images(cams, frames, masks)
    want = edge_maps(cams, frames, masks)
    assert got[2] is None and want[2] is None
    for g, w in zip(got[:2], want[:2]):
        assert g.dtype == np.uint8 and g.shape == w.shape == (120, 160)
        np.testing.assert_allclose(from_mono8(g), w, atol=0.5 / 255 + 1e-7)
