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

"""The residual (our reading of Eq. 1), its picture, and the exact reference rasteriser."""

from dataclasses import replace

import numpy as np
import pytest
from silpose_ros.core import raster, residual
from silpose_ros.core.avatar import AvatarModel
from silpose_ros.core.cameras import default_rig, look_at_rotation


def _m(rows):
    return np.array(rows, dtype=bool)


# ----------------------------------------------------------------------------------------------
# residual
def test_identical_masks_give_zero_and_disjoint_give_one():
    a = _m([[1, 1, 0], [0, 1, 0]])
    b = _m([[0, 0, 1], [1, 0, 1]])
    assert residual.silhouette_residual([a], [a]) == 0.0
    assert residual.silhouette_residual([a], [b]) == 1.0


def test_xor_over_union():
    r = _m([[1, 1, 1, 1, 0, 0]])
    s = _m([[0, 0, 1, 1, 1, 0]])
    # XOR = 3 pixels, AND = 2, OR = 5.
    assert residual.silhouette_residual([r], [s]) == pytest.approx(3 / 5)


def test_counts_are_pooled_over_cameras_not_averaged():
    r1, s1 = _m([[1, 1, 1, 1]]), _m([[1, 1, 1, 1]])  # perfect, 4 px
    r2, s2 = _m([[1, 0, 0, 0]]), _m([[0, 1, 0, 0]])  # all wrong, 2 px union
    pooled = residual.silhouette_residual([r1, r2], [s1, s2])
    assert pooled == pytest.approx(2 / 6)
    assert pooled != pytest.approx(0.5)  # the mean of per-camera residuals


def test_empty_union_is_zero_and_empty_observation_is_one():
    z = np.zeros((3, 4), bool)
    s = z.copy()
    s[1, 1] = True
    assert residual.silhouette_residual([z, z], [z, z]) == 0.0
    assert residual.silhouette_residual([z], [s]) == 1.0
    assert residual.silhouette_residual([s], [z]) == 1.0


def test_uint8_masks_and_counts():
    r = np.array([[0, 255, 7]], np.uint8)
    s = np.array([[1, 1, 0]], np.uint8)
    assert residual.silhouette_counts([r], [s]) == (2, 2, 1)
    assert residual.silhouette_residual([r], [s]) == pytest.approx(2 / 3)


def test_residual_from_counts_vectorised():
    out = residual.residual_from_counts(np.array([10, 0]), np.array([10, 0]), np.array([5, 0]))
    np.testing.assert_allclose(out, [10 / 15, 0.0])


def test_mismatched_inputs_name_the_problem():
    a = np.zeros((2, 3), bool)
    with pytest.raises(ValueError, match='2 camera masks .* 1'):
        residual.silhouette_residual([a, a], [a])
    with pytest.raises(
        ValueError, match=r'camera 0: observed mask is \(2, 3\) but rendered mask is \(3, 2\)'
    ):
        residual.silhouette_residual([a], [a.T])
    with pytest.raises(ValueError, match='2-D'):
        residual.silhouette_residual([np.zeros((2, 3, 1))], [np.zeros((2, 3, 1))])


def test_residual_image_colours():
    r = _m([[1, 1, 0, 0]])
    s = _m([[1, 0, 1, 0]])
    img = residual.residual_image(r, s)
    assert img.shape == (1, 4, 3) and img.dtype == np.uint8
    assert tuple(img[0, 0]) == residual.COLOR_OVERLAP
    assert tuple(img[0, 1]) == residual.COLOR_OBSERVED_ONLY
    assert tuple(img[0, 2]) == residual.COLOR_RENDERED_ONLY
    assert tuple(img[0, 3]) == residual.COLOR_BACKGROUND
    colours = {
        residual.COLOR_OVERLAP,
        residual.COLOR_OBSERVED_ONLY,
        residual.COLOR_RENDERED_ONLY,
        residual.COLOR_BACKGROUND,
    }
    assert len(colours) == 4


def test_tile_side_by_side():
    a = np.full((2, 3, 3), 10, np.uint8)
    b = np.ones((4, 2), bool)
    t = residual.tile([a, b], gap=1)
    assert t.shape == (4, 3 + 1 + 2, 3)
    assert (t[:2, :3] == 10).all() and (t[2:, :3] == 0).all()
    assert (t[:, 3] == 255).all()
    assert (t[:, 4:] == 255).all()
    assert residual.tile([np.zeros((2, 2), np.uint8)] * 3, gap=0).shape == (2, 6)
    with pytest.raises(ValueError, match='at least one'):
        residual.tile([])


# ----------------------------------------------------------------------------------------------
# raster
def _brute_force_margin(cam, centers, radii, samples=501):
    """
    Return min over parts and sampled t of dist(pixel ray, c(t)) - r(t), per pixel.

    (solids in front of the camera).

    Sampling can only overestimate the true minimum, by at most L h / 2 with h the spacing and L <=
    |c2 - c1| + |r2 - r1| the Lipschitz constant of the convex function (well under 1 m for any
    avatar part).
    """
    Kinv = np.linalg.inv(cam.K)
    vv, uu = np.mgrid[0:cam.height, 0:cam.width]
    u, v = uu.ravel().astype(float), vv.ravel().astype(float)
    d = np.stack([Kinv[i, 0] * u + Kinv[i, 1] * v + Kinv[i, 2] for i in range(3)], axis=1)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    ts = np.linspace(0.0, 1.0, samples)
    margin = np.full(uu.size, np.inf)
    for k in range(centers.shape[0]):
        C = np.einsum('ij,kj->ki', cam.R, centers[k]) + cam.t
        c = C[0][None] + ts[:, None] * (C[1] - C[0])[None]
        r = radii[k, 0] + ts * (radii[k, 1] - radii[k, 0])
        s = d[:, :1] * c[None, :, 0] + d[:, 1:2] * c[None, :, 1] + d[:, 2:] * c[None, :, 2]
        dist = np.sqrt(np.maximum((c**2).sum(1)[None] - s**2, 0.0))
        margin = np.minimum(margin, (dist - r[None]).min(1))
    return margin.reshape(cam.height, cam.width)


def test_raster_matches_brute_force_sampling():
    model = AvatarModel.load()
    rig = default_rig((80, 60))
    q = model.pose(left_shoulder_pitch=1.3, right_elbow=1.5, left_hip_pitch=0.6, root_yaw=0.7)
    masks = raster.render_pose(rig, model, q)
    kin = model.forward(q[None])
    bound = 1.0 / (2 * (501 - 1))  # L h / 2 with L < 1 m
    for cam, mask in zip(rig, masks):
        margin = _brute_force_margin(cam, kin.centers[0], kin.radii)
        assert mask[margin <= 0.0].all()
        assert not mask[margin > bound].any()
        assert mask.sum() > 20


def test_raster_single_sphere_is_the_exact_cone():
    rig = default_rig((160, 120))
    cam = rig[0]
    c = np.array([0.3, -0.2, 1.0])
    r = 0.12
    mask = raster.render_masks([cam], np.array([[c, c]]), np.array([[r, r]]))[0]
    # Pixel rays within the sphere's angular radius of its centre direction.
    Kinv = np.linalg.inv(cam.K)
    vv, uu = np.mgrid[0:cam.height, 0:cam.width]
    d = np.stack([uu, vv, np.ones_like(uu)], -1) @ Kinv.T
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    C = cam.R @ c + cam.t
    cosang = d @ (C / np.linalg.norm(C))
    expected = cosang >= np.sqrt(1.0 - (r / np.linalg.norm(C)) ** 2)
    assert (mask == expected).all()


def test_raster_camera_inside_a_part_and_part_behind():
    rig = default_rig((80, 60))
    cam = rig[0]
    pos = cam.position
    fwd = cam.R[2]  # optical axis in the world
    inside = np.array([[pos - 0.1 * fwd, pos + 0.1 * fwd]])
    full = raster.render_masks([cam], inside, np.array([[0.2, 0.2]]))[0]
    assert full.all()
    behind = np.array([[pos - 1.0 * fwd, pos - 0.8 * fwd]])
    assert not raster.render_masks([cam], behind, np.array([[0.2, 0.2]]))[0].any()
    # Straddling the camera plane off to the side: only the part in front may show, nothing behind
    # leaks in.
    side = np.array([[pos - 0.5 * fwd + 0.3 * cam.R[0], pos + 0.5 * fwd + 0.3 * cam.R[0]]])
    m = raster.render_masks([cam], side, np.array([[0.05, 0.05]]))[0]
    assert m[:, cam.width // 2:].any() and not m[:, : cam.width // 4].any()


def test_raster_cameras_of_their_own_size_and_bad_input():
    rig = default_rig((80, 60))
    small = replace(rig[1], width=40, height=30)
    model = AvatarModel.load()
    kin = model.forward(model.default_pose[None])
    masks = raster.render_masks([rig[0], small], kin.centers[0], kin.radii)
    assert masks[0].shape == (60, 80) and masks[1].shape == (30, 40)
    with pytest.raises(ValueError, match=r'centers must have shape \(P, 2, 3\)'):
        raster.render_masks(rig, kin.centers, kin.radii)
    with pytest.raises(ValueError, match='radii must have shape'):
        raster.render_masks(rig, kin.centers[0], kin.radii[:, :1])
    with pytest.raises(ValueError, match='one pose'):
        raster.render_pose(rig, model, np.stack([model.default_pose] * 2))


def test_look_at_rotation_is_used_by_rig_consistently():
    # A camera on the optical axis above the avatar sees it centred: guards the R/t convention
    # raster relies on.
    rig = default_rig((80, 60))
    cam = rig[0]
    pos = np.array([0.0, 0.0, 5.0])
    R = look_at_rotation(pos, [0, 0, 0.9], up=(1, 0, 0)).T
    top = replace(cam, R=R, t=-R @ pos)
    c = np.array([[[0.0, 0.0, 0.9], [0.0, 0.0, 0.9]]])
    m = raster.render_masks([top], c, np.array([[0.2, 0.2]]))[0]
    ys, xs = np.nonzero(m)
    assert abs(xs.mean() - cam.K[0, 2]) < 0.5 and abs(ys.mean() - cam.K[1, 2]) < 0.5
