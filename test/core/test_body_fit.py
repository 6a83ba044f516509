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

"""Shape parameters of the avatar and the body fit that recovers them from silhouettes."""

import numpy as np
import pytest
from silpose_ros.core import anatomy
from silpose_ros.core.anneal import AnnealConfig
from silpose_ros.core.avatar import AvatarError, AvatarModel
from silpose_ros.core.body_fit import BodyFitConfig, BodyFitError, fit_body
from silpose_ros.core.cameras import default_rig
from silpose_ros.core.estimator import EstimatorConfig
from silpose_ros.core.poses import on_floor, sample_poses
from silpose_ros.core.raster import render_pose
import yaml


def test_the_shipped_avatar_declares_the_shape_parameters(model):
    shape = model.shape
    for name in ('height', 'trunk', 'neck_head', 'upper_arm', 'forearm', 'thigh', 'shin', 'foot',
                 'shoulder_width', 'hip_width', 'trunk_radius', 'arm_radius', 'leg_radius'):
        assert name in shape
    assert shape['height'] == 1.75 and shape['thigh'] == 1.0
    assert model.shape_bounds()['thigh'] == (0.75, 1.25)


def test_default_shape_values_reproduce_the_model_exactly(model):
    same = model.with_shape(thigh=1.0, height=1.75)
    q = model.default_pose
    assert np.array_equal(same.forward(q).centers, model.forward(q).centers)
    assert same.to_urdf() == model.to_urdf()


def test_shape_round_trips_through_the_file(model, tmp_path):
    fitted = model.with_shape(thigh=1.1, upper_arm=0.92, shoulder_width=1.07, arm_radius=0.9,
                              height=1.83)
    path = fitted.save(tmp_path / 'person.yaml', comment='fitted')
    again = AvatarModel.load(path)
    assert again.shape == pytest.approx(fitted.shape)
    q = fitted.default_pose
    assert np.allclose(again.forward(q).centers, fitted.forward(q).centers, atol=1e-9)
    assert np.allclose(again.radii, fitted.radii)
    assert again.joint_names == model.joint_names
    assert again.to_urdf().split('\n', 2)[2] == fitted.to_urdf().split('\n', 2)[2]
    # body_height still scales the whole body
    assert AvatarModel.load(path, height=1.5).height == 1.5


def test_a_longer_thigh_moves_its_keypoints_and_children(model):
    longer = model.with_shape(thigh=1.1)
    a, b = model.forward(np.zeros(model.dof)), longer.forward(np.zeros(model.dof))
    names = model.keypoint_names
    knee, foot, hand = (names.index(n) for n in ('left_knee', 'left_foot', 'left_hand'))
    assert b.keypoints[0, knee, 2] == pytest.approx(a.keypoints[0, knee, 2] - 0.043)
    assert b.keypoints[0, foot, 2] == pytest.approx(a.keypoints[0, foot, 2] - 0.043)
    assert np.allclose(b.keypoints[0, hand], a.keypoints[0, hand])  # the arm is not the leg
    seg = anatomy.avatar_segments(longer)
    assert seg['thigh'] == pytest.approx(0.473) and seg['shin'] == pytest.approx(0.43)
    forearm = model.with_shape(forearm=0.9)
    hand_part = [p for p in forearm.parts if p.name == 'left_hand'][0]
    assert hand_part.a[2] == pytest.approx(-0.255 * 0.9)  # the hand moves with the wrist
    assert hand_part.b[2] == pytest.approx(-0.39 + 0.0255)
    wide = model.with_shape(shoulder_width=1.2)
    assert anatomy.avatar_segments(wide)['shoulder_width'] == pytest.approx(0.42)


def test_implausible_shapes_and_unknown_names_are_refused(model):
    with pytest.raises(AvatarError, match='outside its bounds'):
        model.with_shape(thigh=1.4)
    with pytest.raises(AvatarError, match='unknown shape parameter'):
        model.with_shape(tail=1.0)


def test_an_asymmetric_entry_gives_left_and_right_parameters(model):
    spec = yaml.safe_load(model.to_yaml())
    for entry in spec['shape']:
        if entry['name'] == 'thigh':
            entry['symmetric'] = False
    m = AvatarModel(spec)
    assert 'left_thigh' in m.shape and 'thigh' not in m.shape
    m2 = m.with_shape(left_thigh=1.1)
    kin = m2.forward(np.zeros(m.dof))
    names = m.keypoint_names
    lk, rk = names.index('left_knee'), names.index('right_knee')
    assert kin.keypoints[0, lk, 2] < kin.keypoints[0, rk, 2] - 0.04
    again = AvatarModel(yaml.safe_load(m2.to_yaml()))
    assert again.shape == pytest.approx(m2.shape)


@pytest.fixture(scope='module')
def known_body():
    model = AvatarModel.load()
    truth = model.with_shape(thigh=1.1, shin=1.1, upper_arm=0.92)
    rig = default_rig()
    poses = on_floor(truth, sample_poses(truth, rig, 5, seed=3))
    res = (160, 120)
    sets = [render_pose(rig.at_resolution(res), truth, q) for q in poses]
    cfg = EstimatorConfig(resolution=res, anneal=AnnealConfig(nover=10, nlimit=5, seed=0))
    return model, truth, rig, sets, cfg


def test_the_fit_recovers_a_known_shape(known_body):
    model, truth, rig, sets, cfg = known_body
    lines = []
    out = fit_body(rig, model, sets, cfg,
                   BodyFitConfig(rounds=2, min_sets=3, parameters=['thigh', 'shin', 'upper_arm']),
                   progress=lines.append)
    assert out.residual < out.start_residual
    assert len(out.history) == 3 and len(lines) == 3  # round 0 and two rounds (no height)
    s = out.shape
    assert s['upper_arm'] < 0.97
    assert 0.5 * (s['thigh'] + s['shin']) > 1.04
    st, s0 = anatomy.avatar_segments(truth), anatomy.avatar_segments(model)
    sf = anatomy.avatar_segments(out.model)
    before = np.mean([abs(s0[k] - st[k]) for k in st])
    after = np.mean([abs(sf[k] - st[k]) for k in st])
    assert after < 0.7 * before


def test_too_few_sets_with_a_person_are_refused(known_body):
    model, truth, rig, sets, cfg = known_body
    empty = [np.zeros_like(m) for m in sets[0]]
    with pytest.raises(BodyFitError, match='too few sets with a person: 1 of 4'):
        fit_body(rig, model, [sets[0]] + [empty] * 3, cfg, BodyFitConfig(min_sets=3))
