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
Render any triangle mesh (a benchmark body) as silhouettes or into the textured room.

No ROS here. ``silpose_ros.sim.render`` draws the avatar's capsules from their sphere centres in
the vertex shader; a body of another shape has no such parameters, so these renderers take the mesh
itself: fixed triangles, and vertex positions uploaded per frame. They share render.py's projection
(a pixel is set when its centre lies inside the projected triangles, the same pixel convention as
``Camera.project``) and scene.py's room, lamps, camera noise and post pass, so a body's images
differ from the avatar's only by its shape and clothes.
"""
from __future__ import annotations

import numpy as np

from silpose_ros.core.cameras import Rig
from silpose_ros.sim import render, scene

_MASK_VS = """
#version 330
uniform mat4 clip_from_world;
in vec3 in_pos;
void main() { gl_Position = clip_from_world * vec4(in_pos, 1.0); }
"""
_MASK_FS = """
#version 330
out float mask;
void main() { mask = 1.0 / 255.0; }
"""
_SHADED_VS = """
#version 330
uniform mat4 clip_from_world;
in vec3 in_pos;
in vec3 in_normal;
in vec3 in_color;
out vec3 v_world;
out vec3 v_normal;
out vec3 v_color;
void main() {
    v_world = in_pos;
    v_normal = in_normal;
    v_color = in_color;
    gl_Position = clip_from_world * vec4(in_pos, 1.0);
}
"""
_SHADED_FS = """
#version 330
uniform vec3 eye;
in vec3 v_world;
in vec3 v_normal;
in vec3 v_color;
out vec4 color;
""" + scene._LIGHTING + """
void main() {
    vec3 n = normalize(v_normal);
    // The mesh's winding is not relied on: the normal is taken on the side facing the camera.
    if (dot(n, eye - v_world) < 0.0) n = -n;
    float weave = 0.96 + 0.04 * sin(v_world.z * 900.0) * sin(dot(v_world.xy, vec2(900.0)));
    color = vec4(exposure(srgb_to_linear(v_color) * weave * lighting(v_world, n)), 1.0);
}
"""


def _check(vertices, count):
    v = np.ascontiguousarray(vertices, dtype='f4')
    if v.shape != (count, 3):
        raise ValueError(f'expected vertices of shape ({count}, 3), got {v.shape}')
    return v


class MeshMasks(render.GLRenderer):
    """Silhouettes of a mesh: ``masks(vertices)`` -> one (H, W) bool array per camera."""

    def __init__(self, rig: Rig, triangles: np.ndarray, vertex_count: int, ctx=None,
                 near: float = 0.05,
                 far: float = 100.0):
        self.rig = rig
        self.vertex_count = int(vertex_count)
        self._init_gl(rig, ctx, 0, near, far)
        self.tiles = render._Tiles(rig.cameras, 1)
        with self.ctx:
            ctx = self.ctx
            self._prog = ctx.program(vertex_shader=_MASK_VS, fragment_shader=_MASK_FS)
            self._vbo = ctx.buffer(reserve=self.vertex_count * 12, dynamic=True)
            self._ibo = ctx.buffer(np.ascontiguousarray(triangles, dtype='u4').tobytes())
            self._vao = ctx.vertex_array(self._prog, [(self._vbo, '3f', 'in_pos')], self._ibo)
            size = (self.tiles.width, self.tiles.height)
            self._fbo = ctx.framebuffer(color_attachments=[ctx.renderbuffer(size, components=1)])

    def _release_gl(self):
        self._fbo.color_attachments[0].release()
        for o in (self._fbo, self._vao, self._vbo, self._ibo, self._prog):
            o.release()

    def masks(self, vertices: np.ndarray) -> list[np.ndarray]:
        """Return one (H, W) bool mask per camera of the mesh at these vertex positions (V, 3)."""
        import moderngl
        v = _check(vertices, self.vertex_count)
        tiles = self.tiles
        with self._lock, self.ctx:
            ctx = self.ctx
            ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)
            self._vbo.write(v.tobytes())
            self._fbo.use()
            ctx.scissor = None
            self._fbo.clear(0.0)
            for c in range(len(self.rig.cameras)):
                rect = tiles.rect(0, c)
                ctx.viewport = rect
                ctx.scissor = rect
                self._prog['clip_from_world'].write(self._clip[c])
                self._vao.render(moderngl.TRIANGLES)
            ctx.scissor = None
            buf = np.empty((tiles.height, tiles.width), np.uint8)
            self._fbo.read_into(buf, components=1, alignment=1)
        return [tiles.split(buf, c)[0].view(bool).copy() for c in range(len(self.rig.cameras))]


class MeshScene(scene.SceneRenderer):
    """
    Colour camera images of scene.py's room with a mesh in it, one (H, W, 3) uint8 RGB per camera.

    ``render(vertices, normals, rng, noise_sigma)``: the room (rendered once), the mesh drawn over
    it with depth test and per-vertex colours, then the camera's vignetting, gamma and seeded
    noise; ``vertices=None`` gives the empty room, what a background model learns from.
    """

    def __init__(self, rig: Rig, triangles: np.ndarray, colors: np.ndarray, samples: int = 4,
                 ctx=None,
                 near: float = 0.05, far: float = 100.0):
        super().__init__(rig, None, samples=samples, max_error_px=2.0, near=near, far=far, ctx=ctx)
        colors = np.ascontiguousarray(colors, dtype='f4')
        self.vertex_count = len(colors)
        with self.ctx:
            ctx = self.ctx
            self._mesh_prog = ctx.program(vertex_shader=_SHADED_VS, fragment_shader=_SHADED_FS)
            self._mesh_pos = ctx.buffer(reserve=self.vertex_count * 12, dynamic=True)
            self._mesh_nrm = ctx.buffer(reserve=self.vertex_count * 12, dynamic=True)
            self._mesh_col = ctx.buffer(colors.tobytes())
            self._mesh_ibo = ctx.buffer(np.ascontiguousarray(triangles, dtype='u4').tobytes())
            self._mesh_vao = ctx.vertex_array(self._mesh_prog, [(self._mesh_pos, '3f', 'in_pos'),
                                                                (self._mesh_nrm, '3f',
                                                                 'in_normal'),
                                                                (self._mesh_col, '3f',
                                                                 'in_color')],
                                              self._mesh_ibo)

    def _release_gl(self):
        for o in (self._mesh_vao, self._mesh_pos, self._mesh_nrm, self._mesh_col, self._mesh_ibo,
                  self._mesh_prog):
            o.release()
        super()._release_gl()

    def render(self, vertices=None, normals=None, rng=None,
               noise_sigma: float = 2.0) -> list[np.ndarray]:
        """Return one RGB image per camera: the room, and the mesh at ``vertices`` if given."""
        import moderngl
        if noise_sigma < 0:
            raise ValueError(f'noise_sigma must be >= 0, got {noise_sigma}')
        rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        seed = int(rng.integers(0, 2**32))
        cams = self.rig.cameras
        tiles = self.tiles
        with self._lock, self.ctx:
            ctx = self.ctx
            ctx.copy_framebuffer(self._frame, self._room)
            if vertices is not None:
                self._mesh_pos.write(_check(vertices, self.vertex_count).tobytes())
                self._mesh_nrm.write(_check(normals, self.vertex_count).tobytes())
                ctx.enable(moderngl.DEPTH_TEST)
                ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
                self._frame.use()
                for c, cam in enumerate(cams):
                    rect = tiles.rect(0, c)
                    ctx.viewport = rect
                    ctx.scissor = rect
                    self._mesh_prog['clip_from_world'].write(self._clip[c])
                    self._mesh_prog['eye'].value = tuple(float(x) for x in cam.position)
                    self._mesh_vao.render(moderngl.TRIANGLES)
                ctx.disable(moderngl.DEPTH_TEST)
            self._out.use()
            self._frame_tex.use(0)
            self._post_prog['seed'].value = seed
            self._post_prog['sigma'].value = float(noise_sigma)
            for c in range(len(cams)):
                rect = tiles.rect(0, c)
                ctx.viewport = rect
                ctx.scissor = rect
                self._post_prog['tile'].value = tuple(float(v) for v in rect)
                self._post_prog['camera'].value = c
                self._post_vao.render(moderngl.TRIANGLES)
            ctx.scissor = None
            buf = np.empty((tiles.height, tiles.width, 3), np.uint8)
            self._out.read_into(buf, components=3, alignment=1)
        return [tiles.split(buf, c)[0].copy() for c in range(len(cams))]
