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
Renderer tests.

Projection convention, silhouettes against an exact analytic reference, shaded images, overlays
and the synthetic room.

They need a headless EGL OpenGL context and skip (with the reason) where none exists.
"""

import numpy as np
import pytest
from silpose_ros.core.avatar import AvatarModel, KEYPOINT_NAMES
from silpose_ros.core.cameras import default_rig


def _context_or_skip():
    try:
        from silpose_ros.sim.render import create_context, RendererUnavailable
    except ImportError as exc:  # moderngl itself missing
        pytest.skip(f'silpose_ros.sim.render cannot be imported: {exc}')
    try:
        ctx = create_context()
    except RendererUnavailable as exc:
        pytest.skip(str(exc))
    return ctx


@pytest.fixture(scope='module')
def ctx():
    c = _context_or_skip()
    yield c
    c.release()


@pytest.fixture(scope='module')
def renderer(ctx, rig, model):
    from silpose_ros.sim.render import Renderer

    r = Renderer(rig, model, ctx=ctx)
    yield r
    r.release()


def ball_model(radius):
    """Return a one-part model: a sphere whose centre is the pose (x, y, z)."""
    joints = [
        {
            'name': f'root_{a}',
            'type': 'prismatic',
            'parent': parent,
            'child': f'root_{a}_link',
            'axis': axis,
            'limits': [-10, 10],
            'default': 0.0,
            'scale': False,
        }
        for a, parent, axis in (
            ('x', 'world', [1, 0, 0]),
            ('y', 'root_x_link', [0, 1, 0]),
            ('z', 'root_y_link', [0, 0, 1]),
        )
    ]
    spec = {
        'nominal_height': 1.75,
        'joints': joints,
        'parts': [
            {'name': 'ball', 'link': 'root_z_link', 'a': [0, 0, 0, radius], 'b': [0, 0, 0, radius]}
        ],
        'keypoints': [
            {'name': n, 'link': 'root_z_link', 'point': [0, 0, 0]} for n in KEYPOINT_NAMES
        ],
    }
    return AvatarModel(spec)


def pose_a(model):
    return model.pose(
        root_x=0.4,
        root_y=-0.3,
        root_yaw=0.7,
        left_elbow=1.3,
        right_shoulder_roll=1.1,
        right_shoulder_pitch=0.8,
        left_hip_pitch=0.6,
        left_knee=1.1,
        spine_pitch=0.25,
        neck_pitch=0.4,
    )


# ----------------------------------------------------------------------------------------------
# exact reference
def exact_signed_px(cam, centers, radii, us, vs):
    """
    Signed distance.

    (about pixels; < 0 inside) from each pixel-centre ray to a union of tapered capsules.

    A tapered capsule (convex hull of two spheres) is the union of the spheres with centre c(t) = a
    + t (b - a) and radius r(t) = r_a + t (r_b - r_a), t in [0, 1]. A ray hits it iff min_t
    dist(ray, c(t)) - r(t) <= 0. With q(t) = |perpendicular part of c(t) - o|^2 = A t^2 + 2 B t +
    C, g(t) = sqrt(q(t)) - r(t) is convex, and its stationary point solves (A t + B) / sqrt(q) =
    dr, i.e. (A t + B)^2 (1 - dr^2 / A) = dr^2 (C - B^2 / A) with A t + B of the sign of dr. The
    minimum over [0, 1] is at that point clipped, or at an end.
    """
    pix = np.stack([us.ravel(), vs.ravel(), np.ones(us.size)], axis=1)
    d = (np.linalg.inv(cam.K) @ pix.T).T @ cam.R  # world ray directions R^T K^-1 (u, v, 1)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = cam.position
    focal = cam.K[0, 0]
    best = np.full(len(d), np.inf)
    for (a, b), (ra, rb) in zip(centers, radii):
        w0, e, dr = a - o, b - a, rb - ra
        pw = w0[None] - (d @ w0)[:, None] * d
        pe = e[None] - (d @ e)[:, None] * d
        A, B, C = (pe * pe).sum(1), (pw * pe).sum(1), (pw * pw).sum(1)
        safe_A = np.maximum(A, 1e-18)
        m = np.maximum(C - B * B / safe_A, 0.0)
        ok = A > dr * dr + 1e-15
        y = np.sign(dr) * np.sqrt(dr * dr * m / np.where(ok, 1.0 - dr * dr / safe_A, 1.0))
        cands = [
            np.zeros(len(d)),
            np.ones(len(d)),
            np.where(ok, np.clip((y - B) / safe_A, 0.0, 1.0), 0.0),
        ]
        for t in cands:
            w = w0[None] + t[:, None] * e[None]
            along = (w * d).sum(1)
            perp = np.sqrt(np.maximum(A * t * t + 2 * B * t + C, 0.0))
            best = np.minimum(best, (perp - (ra + t * dr)) * focal / along)
    return best.reshape(us.shape)


def compare_exact(cam, mask, centers, radii, margin=3):
    """
    Mismatch count, exact area and the largest |signed distance|.

    (px) of a mismatched pixel, over the rendered mask's bounding box plus a margin.
    """
    ys, xs = np.nonzero(mask)
    y0, y1 = max(ys.min() - margin, 0), min(ys.max() + margin + 1, cam.height)
    x0, x1 = max(xs.min() - margin, 0), min(xs.max() + margin + 1, cam.width)
    vs, us = np.mgrid[y0:y1, x0:x1].astype(float)
    sd = exact_signed_px(cam, centers, radii, us, vs)
    exact = sd <= 0
    # The exact shape must not reach the box edge (where the box is not the image edge): else it
    # was cut off.
    edges = [
        (exact[0], y0 > 0),
        (exact[-1], y1 < cam.height),
        (exact[:, 0], x0 > 0),
        (exact[:, -1], x1 < cam.width),
    ]
    assert not any(e.any() and inside for e, inside in edges), (
        'exact silhouette extends beyond the rendered one'
    )
    mis = exact != mask[y0:y1, x0:x1]
    worst = float(np.abs(sd[mis]).max()) if mis.any() else 0.0
    return int(mis.sum()), int(exact.sum()), worst


# ----------------------------------------------------------------------------------------------
# projection
def test_projection_matrix_maps_camera_project_to_pixel_centres(rig):
    from silpose_ros.sim.render import clip_from_world

    cam = rig[0]
    pts = np.random.default_rng(0).uniform(rig.volume.lower, rig.volume.upper, (50, 3))
    uv, _ = cam.project(pts)
    clip = np.c_[pts, np.ones(len(pts))] @ clip_from_world(cam, 0.05, 100.0).T
    ndc = clip[:, :3] / clip[:, 3:]
    window = (ndc[:, :2] + 1.0) / 2.0 * [cam.width, cam.height]
    np.testing.assert_allclose(window, uv + 0.5, atol=1e-9)
    assert np.all(np.abs(ndc[:, 2]) < 1)


@pytest.mark.parametrize('resolution', ['640x480', '160x120'])
def test_rendered_point_lands_on_projected_pixel(ctx, resolution):
    """
    A tiny sphere (0.3 px) around the back-projection of.

    (u, v) lights exactly pixel round(u, v).
    """
    from silpose_ros.sim.render import Renderer

    rig = default_rig(resolution)
    cam = rig[1]
    W, H = cam.width, cam.height
    targets = np.array(
        [
            [0.1, 0.2],
            [W - 1 - 0.15, H - 1 + 0.1],
            [0.0, H - 1],
            [W - 1, 0.0],
            [W // 3 + 0.18, H // 2 - 0.17],
            [W // 2 + 0.05, H // 5 + 0.12],
        ]
    )
    depth = 4.0
    dirs = np.linalg.solve(cam.K, np.c_[targets, np.ones(len(targets))].T).T * depth
    world = (dirs - cam.t) @ cam.R  # R^T (x_cam - t)
    ball = ball_model(0.3 * depth / cam.K[0, 0])
    with Renderer(rig, ball, ctx=ctx) as r:
        masks = r.silhouettes_batch(world)[1]
    for (u, v), mask, p in zip(targets, masks, world):
        uv, _ = cam.project(p)
        np.testing.assert_allclose(uv, [u, v], atol=1e-9)
        assert mask.sum() == 1, f'{resolution}: point at ({u}, {v}) lit {mask.sum()} pixels'
        assert mask[int(round(v)), int(round(u))], (
            f'{resolution}: point at ({u}, {v}) landed elsewhere'
        )


def test_small_sphere_centroid_matches_projection(ctx, rig):
    from silpose_ros.sim.render import Renderer

    ball = ball_model(0.06)
    centres = np.array([[0.0, 0.0, 1.0], [1.7, -0.8, 0.3], [-2.2, 1.0, 1.8], [2.4, 1.1, 0.1]])
    with Renderer(rig, ball, ctx=ctx) as r:
        masks = r.silhouettes_batch(centres)
    for c, cam in enumerate(rig):
        for k, p in enumerate(centres):
            if not cam.sees(p[None], margin=10)[0]:
                assert not masks[c][k].any()
                continue
            ys, xs = np.nonzero(masks[c][k])
            uv, _ = cam.project(p)
            assert len(xs) > 30
            # Sub-pixel: pixel-centre sampling of a 4-6 px radius disc leaves up to ~0.1 px of
            # quantisation, and the perspective ellipse's centre shifts by about rho^2 tan(field
            # angle) / f < 0.05 px.
            assert np.hypot(xs.mean() - uv[0], ys.mean() - uv[1]) < 0.15, (cam.name, p)
            # And it is the exact disc, sampled at pixel centres, up to pixels grazing its outline.
            mis, area, worst = compare_exact(cam, masks[c][k], [(p, p)], [(0.06, 0.06)])
            assert mis <= 2 and worst < BOUNDARY_PX, (cam.name, p, mis, worst)


# ----------------------------------------------------------------------------------------------
# silhouettes Tolerance: mismatched pixels must lie within 0.1 px of the exact boundary (the mesh
# is built for +-0.05 px) and make up at most 1% of the exact silhouette's area.
BOUNDARY_PX = 0.1
AREA_FRACTION = 0.01


@pytest.mark.parametrize(
    'parts',
    [
        ['head'],
        ['chest', 'abdomen'],
        ['left_forearm', 'left_hand'],
        ['right_foot', 'left_thigh', 'right_upper_arm'],
        None,
    ],
)
def test_silhouette_matches_exact_shape(renderer, model, rig, parts):
    pose = pose_a(model)
    kin = model.forward(pose)
    idx = [p.name for p in model.parts]
    sel = range(len(idx)) if parts is None else [idx.index(p) for p in parts]
    centers = kin.centers[0][list(sel)]
    radii = kin.radii[list(sel)]
    masks = renderer.silhouettes(pose, parts=parts)
    for cam, mask in zip(rig, masks):
        assert mask.dtype == bool and mask.shape == (cam.height, cam.width)
        mis, area, worst = compare_exact(cam, mask, centers, radii)
        assert area > 30
        assert mis <= AREA_FRACTION * area, (cam.name, parts, mis, area)
        assert worst < BOUNDARY_PX, (cam.name, parts, worst)


def test_silhouettes_batch_equals_single(renderer, model):
    rng = np.random.default_rng(3)
    poses = model.clip(
        model.default_pose + rng.normal(0, 0.3, (3, model.dof)) * (model.upper - model.lower) / 4
    )
    batch = renderer.silhouettes_batch(poses)
    for i, q in enumerate(poses):
        for c, m in enumerate(renderer.silhouettes(q)):
            assert np.array_equal(batch[c][i], m)


def test_low_resolution_silhouette(ctx, model):
    from silpose_ros.sim.render import Renderer

    rig = default_rig('160x120')
    pose = pose_a(model)
    kin = model.forward(pose)
    with Renderer(rig, model, ctx=ctx) as r:
        masks = r.silhouettes(pose)
    for cam, mask in zip(rig, masks):
        mis, area, worst = compare_exact(cam, mask, kin.centers[0], kin.radii)
        assert mis <= AREA_FRACTION * area + 1 and worst < BOUNDARY_PX, (
            cam.name,
            mis,
            area,
            worst,
        )


# ----------------------------------------------------------------------------------------------
# shaded, overlay
@pytest.fixture(scope='module')
def small(ctx, model):
    """Return a 320x240 rig and renderer: image-level checks need no more pixels."""
    from silpose_ros.sim.render import Renderer

    rig = default_rig('320x240')
    r = Renderer(rig, model, ctx=ctx)
    yield rig, r
    r.release()


def _grow(mask, n):
    import cv2

    return cv2.dilate(mask.astype(np.uint8), np.ones((2 * n + 1, 2 * n + 1), np.uint8)) > 0


def _shrink(mask, n):
    import cv2

    return cv2.erode(mask.astype(np.uint8), np.ones((2 * n + 1, 2 * n + 1), np.uint8)) > 0


def test_shaded_avatar_where_silhouette_is(small, model):
    rig, renderer = small
    pose = pose_a(model)
    masks = renderer.silhouettes(pose)
    rng = np.random.default_rng(5)
    bgs = [rng.integers(0, 256, (c.height, c.width, 3), dtype=np.uint8) for c in rig]
    for images, backs in (
        (renderer.shaded(pose, background=(0, 255, 0)), [np.array([0, 255, 0], np.uint8)] * 4),
        (renderer.shaded(pose, background=bgs), bgs),
    ):
        for img, bg, mask in zip(images, backs, masks):
            assert img.dtype == np.uint8 and img.shape == mask.shape + (3,)
            same = np.all(img == np.broadcast_to(bg, img.shape), axis=-1)
            assert same[~_grow(mask, 1)].all()  # outside: the background untouched
            assert not same[_shrink(mask, 1)].any()  # inside: avatar colours
    # Lit: the shading varies across the body instead of flat part colours.
    img = renderer.shaded(pose)[0]
    assert img[_shrink(masks[0], 1)].std() > 10


def test_overlay_blends(small, model):
    rig, renderer = small
    pose = pose_a(model)
    rng = np.random.default_rng(6)
    images = [rng.integers(0, 256, (c.height, c.width, 3), dtype=np.uint8) for c in rig]
    untouched = renderer.overlay(images, pose, alpha=0.0)
    full = renderer.overlay(images, pose, alpha=1.0)
    half = renderer.overlay(images, pose, alpha=0.5)
    shaded = renderer.shaded(pose, background=images)
    for img, u, f, h, s in zip(images, untouched, full, half, shaded):
        assert np.array_equal(u, img)
        assert np.array_equal(f, s)
        expected = 0.5 * img.astype(float) + 0.5 * s.astype(float)
        assert np.abs(h.astype(float) - expected).max() <= 1.0
    grey = [im[..., 0] for im in images]
    assert renderer.overlay(grey, pose)[0].shape == images[0].shape


def test_bad_inputs(renderer, model):
    with pytest.raises(ValueError, match='shape'):
        renderer.overlay([np.zeros((10, 10, 3), np.uint8)] * 4, model.default_pose)
    with pytest.raises(KeyError, match='unknown part'):
        renderer.silhouettes(model.default_pose, parts=['tail'])


# ----------------------------------------------------------------------------------------------
# room images
@pytest.fixture(scope='module')
def room(ctx, rig, model):
    from silpose_ros.sim.scene import SceneRenderer

    s = SceneRenderer(rig, model, ctx=ctx)
    yield s
    s.release()


def test_room_images_differ_exactly_at_silhouette(room, renderer, model, rig):
    pose = pose_a(model)
    empty = room.render(None, rng=11, noise_sigma=2.0)
    occupied = room.render(pose, rng=11, noise_sigma=2.0)
    masks = renderer.silhouettes(pose)
    for e, o, mask, cam in zip(empty, occupied, masks, rig):
        assert e.shape == o.shape == (cam.height, cam.width, 3) and e.dtype == np.uint8
        changed = np.any(e != o, axis=-1)
        # Same seed, same noise: only the avatar (plus its antialiased edge) changes the image...
        assert not changed[~_grow(mask, 1)].any(), cam.name
        # ...and the clothing differs from whatever it covers nearly everywhere.
        inner = _shrink(mask, 1)
        diff = np.abs(e.astype(int) - o.astype(int)).max(axis=-1)
        assert (diff[inner] > 12).mean() > 0.97, cam.name


def test_room_noise_is_seeded(room, model):
    pose = pose_a(model)
    a = room.render(pose, rng=np.random.default_rng(4), noise_sigma=3.0)
    b = room.render(pose, rng=np.random.default_rng(4), noise_sigma=3.0)
    c = room.render(pose, rng=np.random.default_rng(5), noise_sigma=3.0)
    clean = room.render(pose, rng=0, noise_sigma=0.0)
    for x, y, z, k in zip(a, b, c, clean):
        assert np.array_equal(x, y)
        assert not np.array_equal(x, z)
        noise = x.astype(float) - k.astype(float)
        # Away from saturation the noise has the requested spread and no bias.
        ok = (k > 10) & (k < 245)
        assert abs(noise[ok].std() - 3.0) < 0.3 and abs(noise[ok].mean()) < 0.1


def test_room_images_function_and_empty_room_is_textured(ctx, rig):
    from silpose_ros.sim.scene import room_images

    imgs = room_images(rig, None, rng=1, noise_sigma=0.0)
    again = room_images(rig, None, rng=2, noise_sigma=0.0)
    assert len(imgs) == len(rig)
    for im, im2 in zip(imgs, again):
        assert np.array_equal(im, im2)  # without noise the seed does not matter
        # Texture and lighting: plenty of distinct colours and contrast, no flat fill.
        packed = (
            (im[..., 0].astype(np.int32) << 16) | (im[..., 1].astype(np.int32) << 8) | im[..., 2]
        )
        assert im.std() > 20 and len(np.unique(packed)) > 1000
