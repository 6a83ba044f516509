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
Checks of what an output bag of process-bag / process-video holds for TF and a 3D view.

``/tf_static`` (the rig's cameras), ``/tf`` (the avatar's links per estimated set) and
``/robot_description`` (the URDF), read with our reader and with rosbags' own.
"""

import numpy as np
from rosbags.interfaces import QosDurability
from rosbags.rosbag2 import Reader
from silpose_ros import bag as b
from silpose_ros.core.stamps import stamp_to_ns
from silpose_ros.core.tf_frames import chain, FrameTransform


STATIC = ('/tf_static', '/robot_description')


def _frames(msg) -> list[FrameTransform]:
    out = []
    for ts in msg.transforms:
        tr, q = ts.transform.translation, ts.transform.rotation
        out.append(FrameTransform(ts.header.frame_id, ts.child_frame_id,
                                  np.array([tr.x, tr.y, tr.z]), np.array([q.x, q.y, q.z, q.w])))
    return out


def _body(urdf: str, any_source: bool) -> str:
    return urdf.split('\n', 2)[2] if any_source else urdf  # line 2 names the avatar's source


def check_tf_topics(out, model, rig, world_frame: str = 'world', any_source: bool = False) -> int:
    """
    Check the three topics of ``out`` against ``model`` and ``rig``; return the /tf count.

    ``any_source``: the URDF's comment naming the avatar's source may differ (a fitted body written
    to a file and loaded back).
    """
    with b.open_reader(out) as r:
        assert r.topics['/tf_static'].msgtype == 'tf2_msgs/msg/TFMessage'
        assert r.topics['/tf'].msgtype == 'tf2_msgs/msg/TFMessage'
        assert r.topics['/robot_description'].msgtype == 'std_msgs/msg/String'
        for name in STATIC:  # latched by a player: transient local, as the live nodes offer it
            assert r.topics[name].count == 1
            qos = r.topics[name].qos
            assert [q.durability for q in qos] == [QosDurability.TRANSIENT_LOCAL], qos
        first = min(m.log_time_ns for m in r.messages() if m.topic not in STATIC)
        static = list(r.messages(['/tf_static'], decode=True))
        assert [m.log_time_ns for m in static] == [first]
        cams = {t.child: t for t in _frames(static[0].msg)}
        assert set(cams) == {c.frame_id for c in rig}
        for c in rig:
            t = cams[c.frame_id]
            assert t.parent == world_frame
            np.testing.assert_allclose(t.translation, c.position, atol=1e-9)
            np.testing.assert_allclose(t.matrix()[:3, :3], np.asarray(c.R).T, atol=1e-9)
        urdf = list(r.messages(['/robot_description'], decode=True))
        assert [_body(m.msg.data, any_source) for m in urdf] == [_body(model.to_urdf(),
                                                                       any_source)]
        assert [m.log_time_ns for m in urdf] == [first]
        js = list(r.messages(['/joint_states'], decode=True))
        tf = list(r.messages(['/tf'], decode=True))
        assert [m.log_time_ns for m in tf] == [m.log_time_ns for m in js]
        for m, j in zip(tf, js):
            assert all(stamp_to_ns(ts.header.stamp) == m.log_time_ns for ts in m.msg.transforms)
            kin = model.forward(np.asarray(j.msg.position))
            poses = chain(_frames(m.msg), world_frame)
            for link, p in kin.link_positions.items():
                np.testing.assert_allclose(poses[link][:3, 3], p[0], atol=1e-9)
                np.testing.assert_allclose(poses[link][:3, :3], kin.link_rotations[link][0],
                                           atol=1e-9)
            kps = [poses[kp.link] @ np.append(kp.point, 1.0) for kp in model.keypoints]
            np.testing.assert_allclose(np.array(kps)[:, :3], kin.keypoints[0], atol=1e-9)
    # rosbags itself reads them (its reader, its Jazzy typestore)
    ts = b.jazzy_typestore()
    seen = {}
    with Reader(out) as r:
        conns = [c for c in r.connections if c.topic in ('/tf',) + STATIC]
        for conn, _t, raw in r.messages(conns):
            seen.setdefault(conn.topic, []).append(ts.deserialize_cdr(raw, conn.msgtype))
    assert seen['/robot_description'][0].data == urdf[0].msg.data
    assert len(seen['/tf_static'][0].transforms) == len(rig) and len(seen['/tf']) == len(tf)
    return len(tf)
