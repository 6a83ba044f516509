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

"""Benchmark bodies: a closed surface that is not capsules, drawn by the mesh renderers."""
from collections import Counter

import numpy as np
import pytest

from silpose_ros.core import anatomy
from silpose_ros.core.avatar import AvatarModel
from silpose_ros.core.cameras import default_rig
from silpose_ros.core.poses import sample_poses
from silpose_ros.sim import body_mesh
from silpose_ros.sim.body_mesh import BodyMesh, limb_vertices


AROUND = body_mesh.SEGMENTS_AROUND


@pytest.fixture(scope='module')
def posed():
    model = AvatarModel.load()
    poses = sample_poses(model, default_rig(), 3, seed=2)
    body = anatomy.make_body('t', 1.8, {'leg': 1.1, 'shoulder_width': 0.9}, girth=1.05)
    # posed in place (no retargeting of the root), so that it overlaps the avatar in the same poses
    return model, poses, body, anatomy.pose_body(body, anatomy.source_from_avatar(model, poses))


def test_mesh_is_closed_and_fixed(posed):
    _, _, body, p = posed
    mesh = BodyMesh(body)
    verts = mesh.vertices(p)
    assert verts.shape == (3, mesh.vertex_count, 3) and mesh.colors.shape == (mesh.vertex_count, 3)
    assert mesh.triangles.max() == mesh.vertex_count - 1
    edges = Counter()
    for a, b, c in mesh.triangles.tolist():
        edges.update(tuple(sorted(e)) for e in ((a, b), (b, c), (c, a)))
    # every edge is shared by two triangles: closed surfaces only
    assert set(edges.values()) == {2}
    assert np.isfinite(verts).all()


def test_sections_are_elliptical_and_profiles_not_conical():
    f = 1
    start, end = np.zeros((f, 3)), np.array([[0.0, 0.0, -0.4]])
    side = np.array([[0.0, 1.0, 0.0]])
    shin = limb_vertices(start, end, side, body_mesh._SHIN, 1.0)[0, 1:-1].reshape(-1, AROUND, 3)
    radius = np.linalg.norm(shin[..., :2], axis=-1).max(axis=1)
    # the calf is thicker at 30 % of the shin than at the knee: no tapered capsule has that
    z = shin[:, 0, 2]
    at = lambda depth: radius[np.argmin(np.abs(z + depth))]  # noqa: E731
    assert at(0.12) > at(0.0) + 0.004
    fore = limb_vertices(start, end, side, body_mesh._FOREARM, 1.0)[0, 1:-1].reshape(-1, AROUND, 3)
    ring = fore[len(fore) // 2]
    extent = np.ptp(ring[:, :2], axis=0)
    assert extent.min() < 0.8 * extent.max()  # a flat forearm


def _ctx_or_skip():
    try:
        from silpose_ros.sim.render import RendererUnavailable, create_context
    except Exception as exc:  # noqa: BLE001
        pytest.skip(f'silpose_ros.sim.render cannot be imported: {exc}')
    try:
        return create_context()
    except RendererUnavailable as exc:
        pytest.skip(str(exc))


def test_masks_cover_the_keypoints_and_differ_from_the_avatar(posed):
    model, poses, body, p = posed
    ctx = _ctx_or_skip()
    from silpose_ros.sim.mesh_render import MeshMasks, MeshScene
    from silpose_ros.sim.render import Renderer
    rig = default_rig()
    mesh = BodyMesh(body)
    verts = mesh.vertices(p)
    masks = MeshMasks(rig, mesh.triangles, mesh.vertex_count, ctx=ctx)
    avatar = Renderer(rig, model, ctx=ctx)
    kp = p.keypoints()
    for f in range(len(poses)):
        got = masks.masks(verts[f])
        ref = avatar.silhouettes(poses[f])
        inter = sum(int((a & b).sum()) for a, b in zip(got, ref))
        union = sum(int((a | b).sum()) for a, b in zip(got, ref))
        assert 0.3 < inter / union < 0.95  # the same motion, another body
        for cam, m in zip(rig.cameras, got):
            uv, _ = cam.project(kp[f])
            inside = [m[int(round(v)), int(round(u))] for u, v in uv
                      if 0 <= round(u) < cam.width and 0 <= round(v) < cam.height]
            assert np.mean(inside) > 0.9
    scene = MeshScene(rig, mesh.triangles, mesh.colors, samples=0, ctx=ctx)
    from silpose_ros.sim.body_mesh import vertex_normals
    empty = scene.render(None, rng=1, noise_sigma=0)
    full = scene.render(verts[0], vertex_normals(verts[0], mesh.triangles), rng=1, noise_sigma=0)
    changed = np.any(full[0] != empty[0], axis=-1)
    m0 = masks.masks(verts[0])[0]
    # the colour image changes where the silhouette is, and (nearly) nowhere else
    assert (changed & m0).sum() > 0.9 * m0.sum() and (changed & ~m0).sum() < 0.05 * m0.sum()
    for r in (scene, masks, avatar):
        r.release()
