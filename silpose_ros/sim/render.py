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
OpenGL (moderngl) rendering of the avatar: exact-silhouette masks, shaded views and overlays.

No ROS here.

Used for the ground-truth silhouettes of the paper-reproduction benchmark, for figures and
overlays, and (through ``silpose_ros.sim.scene``) for the synthetic camera images of the live demo.
The estimator's own residual does not render meshes (see DESIGN.md: analytic scanline spans are far
faster on a CPU); this module is the reference picture of the same shape.

Geometry. Each body part is a tapered capsule, the convex hull of two spheres, i.e. two sphere caps
joined by the cone tangent to both. With the axis unit vector ``d`` from centre ``a`` to centre
``b`` (distance ``L``), the tangent cone touches both spheres along the circles of latitude
``alpha`` with ``sin(alpha) = (r_a - r_b) / L`` (the common outward normal ``n`` satisfies
``n . d = sin(alpha)``). Cap ``a`` spans latitudes ``[-pi/2, alpha]``, cap ``b`` spans
``[alpha, pi/2]``, and the quad strip between the two tangent circles is the cone. When one sphere
contains the other, ``alpha`` clamps to +-pi/2 and the mesh degenerates to the larger sphere, which
is the hull. The mesh of every part is a fixed template of (end, latitude fraction, longitude)
triples; the vertex shader turns it into world positions from the pose's sphere centres and radii,
so one upload of 2 x P vec4 per pose suffices.

Tessellation is chosen per part from the rig (largest focal length, nearest approach of a camera to
the capture volume) so that the worst chord of the polygonal surface deviates from the true surface
by at most ``max_error_px`` pixels; vertices are pushed outwards by half that sagitta so the mesh
straddles the true surface and the silhouette error is within +-max_error_px / 2 instead of always
inside.

Projection. ``clip_from_camera`` maps the optical frame (z forward, x right, y down) to OpenGL clip
space so that the OpenGL window coordinate of a point is exactly ``(u + 0.5, v + 0.5)`` with
``(u, v)`` from :meth:`Camera.project` (OpenCV: pixel centres at integers). Window rows therefore
run top-down in image order and a ``glReadPixels`` of a tile is the image without flipping. Masks
are rasterised without antialiasing, so a pixel is set exactly when its centre lies inside the
(tessellated) projection, like any pixel-centre rasteriser.
"""

from __future__ import annotations

import threading
from typing import Sequence

import numpy as np
from silpose_ros.core.avatar import AvatarModel
from silpose_ros.core.cameras import Camera, Rig
from silpose_ros.sim.meshes import avatar_mesh
from silpose_ros.sim.shaders import MASK_FS, MASK_VS, SHADED_CAPSULE_VS, SHADED_FS


class RendererUnavailable(RuntimeError):
    """No headless OpenGL context could be created; the message says what to install."""


INSTALL_HINT = (
    'silpose_ros renders with moderngl on a headless EGL context (OpenGL >= 3.3). Install '
    'moderngl '
    "(pip install moderngl) and an EGL/OpenGL driver: on Debian/Ubuntu 'apt-get install libegl1 "
    "libgl1-mesa-dri' (Mesa llvmpipe works without a GPU); with an NVIDIA GPU the driver's libEGL."
)


def create_context():
    """
    One standalone EGL context (no window, no display server).

    Raises :class:`RendererUnavailable`.
    """
    try:
        import moderngl
    except ImportError as exc:
        raise RendererUnavailable(f'cannot import moderngl ({exc}). {INSTALL_HINT}') from None
    try:
        ctx = moderngl.create_standalone_context(require=330, backend='egl')
    except (
        Exception
    ) as exc:  # glcontext raises bare Exceptions whose text names the missing library
        raise RendererUnavailable(
            f'cannot create a headless EGL OpenGL context ({exc}). {INSTALL_HINT}'
        ) from None
    return ctx


def context_lock(ctx) -> threading.RLock:
    """
    Return the lock that serialises every renderer drawing with ``ctx``.

    a GL context is current on one thread at a time, so renderers sharing a context must also share
    its lock.
    """
    lock = getattr(ctx, '_silpose_lock', None)
    if lock is None:
        with _LOCKS_LOCK:
            lock = getattr(ctx, '_silpose_lock', None)
            if lock is None:
                lock = threading.RLock()
                ctx._silpose_lock = lock
    return lock


_LOCKS_LOCK = threading.Lock()


# ----------------------------------------------------------------------------------------------
# projection
def clip_from_camera(cam: Camera, near: float, far: float) -> np.ndarray:
    """
    4x4 matrix: optical-frame point (x, y, z, 1) -> OpenGL clip coordinates, w = z.

    ``x_ndc = 2 (u + 0.5) / W - 1`` and ``y_ndc = 2 (v + 0.5) / H - 1`` with
    ``u = (fx x + s y) / z + cx``, ``v = fy y / z + cy``; depth maps ``z = near`` to -1 and
    ``z = far`` to +1.
    """
    K = cam.K
    W, H = float(cam.width), float(cam.height)
    M = np.zeros((4, 4))
    M[0, 0] = 2.0 * K[0, 0] / W
    M[0, 1] = 2.0 * K[0, 1] / W
    M[0, 2] = 2.0 * (K[0, 2] + 0.5) / W - 1.0
    M[1, 1] = 2.0 * K[1, 1] / H
    M[1, 2] = 2.0 * (K[1, 2] + 0.5) / H - 1.0
    M[2, 2] = (far + near) / (far - near)
    M[2, 3] = -2.0 * far * near / (far - near)
    M[3, 2] = 1.0
    return M


def clip_from_world(cam: Camera, near: float, far: float) -> np.ndarray:
    V = np.eye(4)
    V[:3, :3] = cam.R
    V[:3, 3] = cam.t
    return clip_from_camera(cam, near, far) @ V


def _gl_mat(M: np.ndarray) -> bytes:
    # GLSL mat4 uniforms are column-major.
    return np.ascontiguousarray(M.T, dtype='f4').tobytes()


def _part_palette(model: AvatarModel) -> np.ndarray:
    """
    Colours for figures.

    Trunk and head neutral, the person's left warm, right cool, so sides read at once.
    """
    colors = []
    for part in model.parts:
        name = part.name
        if name.startswith('left_'):
            base = np.array([0.90, 0.42, 0.25])
        elif name.startswith('right_'):
            base = np.array([0.25, 0.50, 0.90])
        elif name == 'head':
            base = np.array([0.92, 0.78, 0.62])
        else:
            base = np.array([0.70, 0.72, 0.66])
        # Successive segments of a limb alternate in lightness so elbows and knees show.
        if any(k in name for k in ('forearm', 'shin')):
            base = base * 0.78
        elif any(k in name for k in ('hand', 'foot')):
            base = 0.6 * base + 0.4
        colors.append(base)
    return np.clip(np.array(colors), 0.0, 1.0)


class _Tiles:
    """
    Tiles of an atlas stacked top to bottom (image row order).

    Camera c of batch item i at row offset ``i * block + offsets[c]``; the width is the widest
    camera's.
    """

    def __init__(self, cameras: Sequence[Camera], count: int):
        self.sizes = [(c.width, c.height) for c in cameras]
        self.offsets = np.concatenate([[0], np.cumsum([h for _, h in self.sizes])[:-1]]).astype(
            int
        )
        self.block = int(sum(h for _, h in self.sizes))
        self.width = max(w for w, _ in self.sizes)
        self.count = count
        self.height = self.block * count

    def rect(self, item: int, cam: int) -> tuple[int, int, int, int]:
        w, h = self.sizes[cam]
        return 0, item * self.block + int(self.offsets[cam]), w, h

    def split(self, arr: np.ndarray, cam: int) -> np.ndarray:
        """(height, width, ...) atlas -> (count, h, w, ...) view of one camera's tiles."""
        w, h = self.sizes[cam]
        blocks = arr.reshape((self.count, self.block) + arr.shape[1:])
        o = int(self.offsets[cam])
        return blocks[:, o:o + h, :w]


class GLRenderer:
    """
    The GL set-up :class:`Renderer` and :class:`silpose_ros.sim.scene.SceneRenderer` share.

    a standalone context of their own or the given one (with that context's lock), the multisample
    count the context allows, the cameras' projection matrices, sphere uploads; ``release()`` (also
    on leaving a ``with`` block) frees what :meth:`_release_gl` names and an own context.
    """

    def _init_gl(self, rig: Rig, ctx, samples: int, near: float, far: float) -> None:
        self._own_ctx = ctx is None
        self.ctx = create_context() if ctx is None else ctx
        self.samples = int(min(max(samples, 0), self.ctx.max_samples)) if samples > 1 else 0
        self._lock = context_lock(self.ctx)
        self._clip = [_gl_mat(clip_from_world(c, near, far)) for c in rig.cameras]

    def _release_gl(self) -> None:
        """Release the renderer's GL objects (the context is current)."""
        raise NotImplementedError

    def release(self):
        with self._lock:
            if self.ctx is None:
                return
            with self.ctx:
                self._release_gl()
            if self._own_ctx:
                self.ctx.release()
            self.ctx = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()

    @staticmethod
    def _upload_pose(prog, spheres: np.ndarray):
        """One pose's (P, 2, 4) sphere centres and radii into the capsule shader's uniforms."""
        prog['part_a'].write(np.ascontiguousarray(spheres[:, 0]).tobytes())
        prog['part_b'].write(np.ascontiguousarray(spheres[:, 1]).tobytes())


class Renderer(GLRenderer):
    """
    Renders the avatar into every camera of a rig.

    - ``silhouettes(pose)``: one (H, W) bool mask per camera, pixel-centre sampled, no
      antialiasing.
    - ``silhouettes_batch(poses)``: per camera an (N, H, W) bool array, N poses per read-back.
    - ``shaded(pose, background)``: lit (H, W, 3) uint8 RGB per camera, per-part colours,
      ``samples``-fold MSAA.
    - ``overlay(images, pose, alpha)``: the shaded avatar blended over camera images.

    ``samples`` is the multisample count of shaded and overlay images (0 or 1: none); masks never
    use it. ``max_error_px`` bounds the tessellation error of silhouettes (see the module notes).
    One standalone EGL context per renderer (or the given ``ctx``, shared with e.g. a
    :class:`~silpose_ros.sim.scene.SceneRenderer`); calls are serialised by the context's lock and
    make the context current on the calling thread, so renderers may be used from worker threads.
    """

    def __init__(
        self,
        rig: Rig,
        model: AvatarModel,
        samples: int = 4,
        max_error_px: float = 0.1,
        near: float = 0.05,
        far: float = 100.0,
        ctx=None,
        part_colors: np.ndarray | None = None,
    ):
        if not 0 < near < far:
            raise ValueError(f'near/far planes must satisfy 0 < near < far, got {near}, {far}')
        if max_error_px <= 0:
            raise ValueError(f'max_error_px must be positive, got {max_error_px}')
        self.rig = rig
        self.model = model
        self.near, self.far = float(near), float(far)
        self.max_error_px = float(max_error_px)
        self._init_gl(rig, ctx, samples, self.near, self.far)
        self.part_colors = (
            _part_palette(model) if part_colors is None else np.asarray(part_colors, float)
        )
        if self.part_colors.shape != (len(model.parts), 3):
            raise ValueError(
                f'part_colors must have shape ({len(model.parts)}, 3), got '
                f'{self.part_colors.shape}'
            )
        self._fbos: dict = {}
        verts, part_index, tris, self.part_ranges = avatar_mesh(model, rig, self.max_error_px)
        self.triangle_count = len(tris)
        with self.ctx:
            ctx = self.ctx
            nparts = str(len(model.parts))
            self._mask_prog = ctx.program(
                vertex_shader=MASK_VS.replace('NPARTS', nparts), fragment_shader=MASK_FS
            )
            self._shaded_prog = ctx.program(
                vertex_shader=SHADED_CAPSULE_VS.replace('NPARTS', nparts),
                fragment_shader=SHADED_FS.replace('NPARTS', nparts),
            )
            self._vbo = ctx.buffer(np.ascontiguousarray(verts).tobytes())
            self._pbo = ctx.buffer(np.ascontiguousarray(part_index).tobytes())
            self._ibo = ctx.buffer(np.ascontiguousarray(tris).tobytes())
            content = [(self._vbo, '4f', 'tmpl'), (self._pbo, 'i', 'part')]
            self._mask_vao = ctx.vertex_array(self._mask_prog, content, self._ibo)
            self._shaded_vao = ctx.vertex_array(self._shaded_prog, content, self._ibo)
            self._shaded_prog['part_color'].write(self.part_colors.astype('f4').tobytes())

    # ------------------------------------------------------------------ lifetime
    def _release_gl(self):
        for obj in list(self._fbos.values()):
            for o in obj if isinstance(obj, tuple) else (obj,):
                o.release()
        for o in (
            self._mask_vao,
            self._shaded_vao,
            self._vbo,
            self._pbo,
            self._ibo,
            self._mask_prog,
            self._shaded_prog,
        ):
            o.release()
        self._fbos.clear()

    # ------------------------------------------------------------------ helpers
    def _spheres(self, pose) -> np.ndarray:
        """(N, P, 2, 4) sphere centres and radii of N poses."""
        kin = self.model.forward(pose)
        n, p = kin.centers.shape[:2]
        out = np.empty((n, p, 2, 4), 'f4')
        out[..., :3] = kin.centers
        out[..., 3] = np.broadcast_to(kin.radii, (n, p, 2))
        return out

    def _draw(self, vao, parts):
        import moderngl

        if parts is None:
            vao.render(moderngl.TRIANGLES)
            return
        for p in parts:
            first, count = self.part_ranges[p]
            vao.render(moderngl.TRIANGLES, vertices=count, first=first)

    def _part_indices(self, parts) -> list[int] | None:
        if parts is None:
            return None
        names = [p.name for p in self.model.parts]
        out = []
        for p in parts:
            if isinstance(p, str):
                if p not in names:
                    raise KeyError(f'unknown part {p!r}; parts are {", ".join(names)}')
                out.append(names.index(p))
            else:
                out.append(int(p))
        return out

    def _fbo(self, kind: str, width: int, height: int):
        key = (kind, width, height)
        fbo = self._fbos.get(key)
        if fbo is None:
            ctx = self.ctx
            if kind == 'mask':
                fbo = ctx.framebuffer(
                    color_attachments=[ctx.renderbuffer((width, height), components=1)]
                )
            elif kind == 'shaded':
                fbo = ctx.framebuffer(
                    color_attachments=[ctx.renderbuffer((width, height), 4, samples=self.samples)],
                    depth_attachment=ctx.depth_renderbuffer((width, height), samples=self.samples),
                )
            else:  # 'resolve': single-sample target of the multisampled shaded buffer
                fbo = ctx.framebuffer(color_attachments=[ctx.renderbuffer((width, height), 4)])
            self._fbos[key] = fbo
        return fbo

    def _max_batch(self) -> int:
        limit = min(
            int(self.ctx.info['GL_MAX_TEXTURE_SIZE']),
            int(self.ctx.info['GL_MAX_VIEWPORT_DIMS'][1]),
        )
        block = sum(c.height for c in self.rig.cameras)
        # Also cap the atlas at 16 Mpixel so a large batch does not hold hundreds of MB.
        by_pixels = (1 << 24) // max(block * max(c.width for c in self.rig.cameras), 1)
        return max(1, min(limit // block, by_pixels))

    # ------------------------------------------------------------------ masks
    def silhouettes(self, pose, parts=None) -> list[np.ndarray]:
        """
        One (H, W) bool mask per camera.

        ``parts`` (names or indices) restricts the drawn parts.
        """
        pose = np.asarray(pose, dtype=float)
        if pose.ndim != 1:
            raise ValueError(
                f'silhouettes() takes one pose of shape ({self.model.dof},); use silhouettes_batch'
            )
        return [m[0] for m in self.silhouettes_batch(pose[None], parts)]

    def silhouettes_batch(self, poses, parts=None) -> list[np.ndarray]:
        """Masks of N poses: per camera an (N, H, W) bool array."""
        import moderngl

        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        spheres = self._spheres(poses)
        parts = self._part_indices(parts)
        n = len(poses)
        out = [np.empty((n, c.height, c.width), bool) for c in self.rig.cameras]
        chunk = self._max_batch()
        with self._lock, self.ctx:
            ctx = self.ctx
            ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND)
            # The masks are unions of closed convex surfaces: their front faces alone cover them.
            ctx.enable(moderngl.CULL_FACE)
            ctx.front_face = (
                'cw'  # the y-down projection mirrors the window, turning outward CCW into CW
            )
            for start in range(0, n, chunk):
                m = min(chunk, n - start)
                tiles = _Tiles(self.rig.cameras, m)
                fbo = self._fbo('mask', tiles.width, tiles.height)
                fbo.use()
                ctx.scissor = None
                fbo.clear(0.0)
                for i in range(m):
                    self._upload_pose(self._mask_prog, spheres[start + i])
                    for c in range(len(self.rig.cameras)):
                        rect = tiles.rect(i, c)
                        ctx.viewport = rect
                        ctx.scissor = rect
                        self._mask_prog['clip_from_world'].write(self._clip[c])
                        self._draw(self._mask_vao, parts)
                ctx.scissor = None
                buf = np.empty((tiles.height, tiles.width), np.uint8)
                fbo.read_into(buf, components=1, alignment=1)
                for c in range(len(self.rig.cameras)):
                    out[c][start:start + m] = tiles.split(buf, c).view(bool)
            ctx.disable(moderngl.CULL_FACE)
        return out

    # ------------------------------------------------------------------ shaded
    def _rgba(self, pose) -> list[np.ndarray]:
        """Premultiplied RGBA (float32 in [0, 1]) per camera; alpha is the antialiased coverage."""
        import moderngl

        pose = np.asarray(pose, dtype=float)
        if pose.ndim != 1:
            raise ValueError(f'expected one pose of shape ({self.model.dof},), got {pose.shape}')
        spheres = self._spheres(pose[None])[0]
        tiles = _Tiles(self.rig.cameras, 1)
        with self._lock, self.ctx:
            ctx = self.ctx
            fbo = self._fbo('shaded', tiles.width, tiles.height)
            fbo.use()
            ctx.scissor = None
            fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
            ctx.enable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
            ctx.disable(moderngl.BLEND)
            ctx.front_face = 'cw'
            self._upload_pose(self._shaded_prog, spheres)
            for c, cam in enumerate(self.rig.cameras):
                rect = tiles.rect(0, c)
                ctx.viewport = rect
                ctx.scissor = rect
                self._shaded_prog['clip_from_world'].write(self._clip[c])
                self._shaded_prog['eye'].value = tuple(float(x) for x in cam.position)
                self._draw(self._shaded_vao, None)
            ctx.scissor = None
            ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
            src = fbo
            if self.samples:
                src = self._fbo('resolve', tiles.width, tiles.height)
                ctx.copy_framebuffer(src, fbo)
            buf = np.empty((tiles.height, tiles.width, 4), np.uint8)
            src.read_into(buf, components=4, alignment=1)
        return [tiles.split(buf, c)[0] for c in range(len(self.rig.cameras))]

    def _backgrounds(self, background, what: str) -> list[np.ndarray | tuple]:
        cams = self.rig.cameras
        if background is None:
            return [(0, 0, 0)] * len(cams)
        if (
            isinstance(background, (tuple, list))
            and len(background) == 3
            and np.isscalar(background[0])
        ):
            return [tuple(float(v) for v in background)] * len(cams)
        if len(background) != len(cams):
            raise ValueError(
                f'{what}: expected {len(cams)} images (one per camera), got {len(background)}'
            )
        out = []
        for img, cam in zip(background, cams):
            img = np.asarray(img)
            if img.ndim == 2:
                img = np.repeat(img[..., None], 3, axis=2)
            if img.shape != (cam.height, cam.width, 3):
                raise ValueError(
                    f'{what}: image for camera {cam.name!r} has shape {img.shape}, expected '
                    f'({cam.height}, {cam.width}, 3) or ({cam.height}, {cam.width})'
                )
            if img.dtype != np.uint8:
                img = np.clip(img, 0, 255).astype(np.uint8)
            out.append(img)
        return out

    @staticmethod
    def _composite(rgba: np.ndarray, bg, alpha: float) -> np.ndarray:
        h, w = rgba.shape[:2]
        if isinstance(bg, tuple):
            out = np.empty((h, w, 3), np.uint8)
            out[:] = np.asarray(bg, np.uint8)
        else:
            out = bg.copy()
        cover = rgba[..., 3]
        rows = np.flatnonzero(cover.any(axis=1))
        cols = np.flatnonzero(cover.any(axis=0))
        if rows.size == 0:
            return out
        # Only the avatar's bounding box needs blending; the rest is the background as given.
        sl = (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
        a = cover[sl].astype(np.float32)[..., None] * (alpha / 255.0)
        fg = rgba[sl][..., :3].astype(np.float32) * alpha
        out[sl] = np.clip(out[sl].astype(np.float32) * (1.0 - a) + fg + 0.5, 0, 255).astype(
            np.uint8
        )
        return out

    def shaded(self, pose, background=None) -> list[np.ndarray]:
        """
        Lit avatar, one (H, W, 3) uint8 RGB per camera, over ``background``.

        None (black), an RGB colour (0..255) or one image per camera (RGB or grey).
        """
        rgba = self._rgba(pose)
        bgs = self._backgrounds(background, 'shaded')
        return [self._composite(f, b, 1.0) for f, b in zip(rgba, bgs)]

    def overlay(self, images, pose, alpha: float = 0.5) -> list[np.ndarray]:
        """
        Return the shaded avatar blended with weight ``alpha`` over one image per camera.

        (for figures).
        """
        if not 0.0 <= alpha <= 1.0:
            raise ValueError(f'alpha must be within [0, 1], got {alpha}')
        rgba = self._rgba(pose)
        bgs = self._backgrounds(images, 'overlay')
        return [self._composite(f, b, alpha) for f, b in zip(rgba, bgs)]
