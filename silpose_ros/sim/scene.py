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
Synthetic colour camera images of the capture room, with or without the avatar, for the live demo.

No ROS here.

The room is the paper's 8 m x 4 m lab (world frame of the default rig: x along the room, y across,
z up, floor at z = 0, origin at the centre), 3 m high: a tiled floor with a rug, painted walls with
a skirting board, a door, a window and a picture, a ceiling, and a few pieces of furniture kept
along the walls, out of the capture volume and below the cameras' lines of sight to it. Textures
are procedural (fragment shader, filtered with screen-space derivatives so tile joints do not
alias), lighting is two ceiling lamps plus ambient light, and the camera adds vignetting, gamma and
seeded Gaussian sensor noise.

The avatar wears clothing-like colours (shirt, trousers, skin, shoes) chosen to differ from
everything in the room. It casts no shadows and nothing in the room changes when it enters, so an
image with the avatar differs from the empty room exactly where its silhouette is (up to the
antialiased edge pixels), plus noise: what an ideal background model sees. With the same seed the
noise is identical, so the difference is exactly the silhouette.
"""

from __future__ import annotations

import threading

import numpy as np
from silpose_ros.core.avatar import AvatarModel
from silpose_ros.core.cameras import Rig
from silpose_ros.sim.meshes import avatar_mesh
from silpose_ros.sim.render import _Tiles, GLRenderer
from silpose_ros.sim.shaders import SHADED_CAPSULE_VS


ROOM_LOWER = (-4.0, -2.0, 0.0)
ROOM_UPPER = (4.0, 2.0, 3.0)

# Materials (the fragment shader's branches).
FLOOR, WALL, CEILING, WOOD, FABRIC, DARK_WOOD = range(6)

# Furniture: (lower corner, upper corner, material), metres, world frame.
FURNITURE = (
    ((-1.3, 1.50, 0.0), (0.5, 1.95, 0.42), FABRIC),  # sofa seat against the +y wall
    ((-1.3, 1.80, 0.42), (0.5, 1.95, 0.80), FABRIC),  # its backrest
    ((0.6, -1.95, 0.0), (1.6, -1.55, 1.05), WOOD),  # cabinet against the -y wall
    ((-3.75, -0.55, 0.70), (-3.05, 0.55, 0.76), WOOD),  # table top at the -x end
    ((-3.72, -0.52, 0.0), (-3.66, -0.46, 0.70), DARK_WOOD),  # its legs
    ((-3.72, 0.46, 0.0), (-3.66, 0.52, 0.70), DARK_WOOD),
    ((-3.14, -0.52, 0.0), (-3.08, -0.46, 0.70), DARK_WOOD),
    ((-3.14, 0.46, 0.0), (-3.08, 0.52, 0.70), DARK_WOOD),
    ((3.60, -0.60, 0.0), (3.95, 0.60, 1.80), DARK_WOOD),  # shelf against the +x wall
)

# Clothing colours per body part (sRGB 0..1): red shirt, dark blue trousers, skin, near-black
# shoes.
SHIRT, TROUSERS, SKIN, SHOES = (
    (0.72, 0.12, 0.10),
    (0.10, 0.16, 0.40),
    (0.86, 0.62, 0.48),
    (0.07, 0.07, 0.08),
)


def clothing_colors(model: AvatarModel) -> np.ndarray:
    colors = []
    for part in model.parts:
        n = part.name
        if n in ('head',) or 'hand' in n or 'forearm' in n:
            colors.append(SKIN)
        elif 'foot' in n:
            colors.append(SHOES)
        elif n == 'pelvis' or 'thigh' in n or 'shin' in n:
            colors.append(TROUSERS)
        else:
            colors.append(SHIRT)
    return np.array(colors)


def _box_faces(lo, hi, inward: bool, skip_bottom: bool):
    """
    Triangles of an axis-aligned box.

    (T*3, 3) positions and normals, CCW seen from the side the normal faces.
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    pos, nrm = [], []
    for axis in range(3):
        for side in (0, 1):
            if skip_bottom and axis == 2 and side == 0:
                continue
            n = np.zeros(3)
            n[axis] = 1.0 if side else -1.0
            if inward:
                n = -n
            u, v = (axis + 1) % 3, (axis + 2) % 3
            c = np.where(np.arange(3) == axis, hi if side else lo, 0.0)
            quad = []
            for a, b in ((0, 0), (1, 0), (1, 1), (0, 1)):
                p = c.copy()
                p[u] = hi[u] if a else lo[u]
                p[v] = hi[v] if b else lo[v]
                quad.append(p)
            quad = np.array(quad)
            # Orient the quad so that its winding agrees with the normal.
            if np.dot(np.cross(quad[1] - quad[0], quad[2] - quad[0]), n) < 0:
                quad = quad[::-1]
            pos += [quad[0], quad[1], quad[2], quad[0], quad[2], quad[3]]
            nrm += [n] * 6
    return np.array(pos), np.array(nrm)


def room_mesh(lower=ROOM_LOWER, upper=ROOM_UPPER, furniture=FURNITURE) -> np.ndarray:
    """(V, 7) float32 vertices: position, normal, material."""
    rows = []
    pos, nrm = _box_faces(lower, upper, inward=True, skip_bottom=False)
    mat = np.full(len(pos), WALL, float)
    mat[nrm[:, 2] > 0.5] = FLOOR
    mat[nrm[:, 2] < -0.5] = CEILING
    rows.append(np.column_stack([pos, nrm, mat]))
    for lo, hi, m in furniture:
        pos, nrm = _box_faces(lo, hi, inward=False, skip_bottom=True)
        rows.append(np.column_stack([pos, nrm, np.full(len(pos), m, float)]))
    return np.concatenate(rows).astype('f4')


# Lighting shared by the room and the avatar, so both look lit by the same lamps. Linear colour
# space.
_LIGHTING = """
vec3 srgb_to_linear(vec3 c) { return pow(c, vec3(2.2)); }
// The camera's exposure and gamma, applied before the 8-bit buffers so that dark tones keep
// their levels.
vec3 exposure(vec3 linear) { return pow(clamp(1.1 * linear, 0.0, 1.0), vec3(1.0 / 2.2)); }
vec3 lighting(vec3 p, vec3 n) {
    // sky-like ambient, brighter from above
    vec3 light = vec3(0.30, 0.31, 0.33) * (0.75 + 0.25 * n.z);
    vec3 lamps[2] = vec3[2](vec3(-1.8, 0.0, 2.9), vec3(1.8, 0.0, 2.9));
    for (int i = 0; i < 2; ++i) {
        vec3 d = lamps[i] - p;
        float r2 = dot(d, d);
        light += vec3(1.0, 0.95, 0.85) * 2.2 * max(dot(n, d * inversesqrt(r2)), 0.0)
                 / (1.0 + 0.6 * r2);
    }
    vec3 window = normalize(vec3(0.3, -1.0, 0.4));  // daylight through the window in the -y wall
    light += vec3(0.35, 0.40, 0.48) * max(dot(n, window), 0.0);
    return light;
}
"""

_ROOM_VS = """
#version 330
uniform mat4 clip_from_world;
in vec3 in_pos;
in vec3 in_normal;
in float in_material;
out vec3 v_world;
out vec3 v_normal;
flat out int v_material;
void main() {
    v_world = in_pos;
    v_normal = in_normal;
    v_material = int(in_material + 0.5);
    gl_Position = clip_from_world * vec4(in_pos, 1.0);
}
"""

_ROOM_FS = (
    """
#version 330
in vec3 v_world;
in vec3 v_normal;
flat in int v_material;
out vec4 color;
"""
    + _LIGHTING
    + """
float hash21(vec2 p) {
    uvec2 q = uvec2(ivec2(floor(p)) + 4096);
    uint h = q.x * 1597334677u ^ q.y * 3812015801u;
    h = (h ^ (h >> 16)) * 2246822519u;
    return float(h >> 8) / 16777216.0;
}
float value_noise(vec2 p) {
    vec2 i = floor(p), f = fract(p);
    f = f * f * (3.0 - 2.0 * f);
    return mix(mix(hash21(i), hash21(i + vec2(1, 0)), f.x),
               mix(hash21(i + vec2(0, 1)), hash21(i + vec2(1, 1)), f.x), f.y);
}
float fbm(vec2 p) {
    return 0.5 * value_noise(p) + 0.3 * value_noise(2.03 * p) + 0.2 * value_noise(4.11 * p);
}
// 1 on a line of half-width w around integer values of x, filtered over the pixel footprint.
float grid_line(float x, float w) {
    float d = abs(fract(x + 0.5) - 0.5);
    float fw = fwidth(x);
    return 1.0 - smoothstep(w - fw, w + fw, d);
}
float rect(vec2 p, vec2 lo, vec2 hi) {
    vec2 fw = fwidth(p);
    vec2 a = smoothstep(lo - fw, lo + fw, p) * (1.0 - smoothstep(hi - fw, hi + fw, p));
    return a.x * a.y;
}
vec3 floor_albedo(vec2 xy) {
    vec2 t = xy / 0.5;                                   // 50 cm tiles
    vec2 cell = floor(t);
    float checker = mod(cell.x + cell.y, 2.0);
    vec3 c = mix(vec3(0.70, 0.66, 0.58), vec3(0.56, 0.52, 0.46), checker);
    c *= 0.92 + 0.16 * hash21(cell + 17.0) + 0.10 * (fbm(xy * 3.0) - 0.5);
    float grout = max(grid_line(t.x, 0.025), grid_line(t.y, 0.025));
    c = mix(c, vec3(0.36, 0.35, 0.33), grout);
    // A rug under the capture area: olive field, cream border, thin pattern lines.
    float rug = rect(xy, vec2(-1.7, -0.95), vec2(1.7, 0.95));
    float inner = rect(xy, vec2(-1.5, -0.75), vec2(1.5, 0.75));
    vec3 field = vec3(0.42, 0.46, 0.30) * (0.9 + 0.2 * fbm(xy * 6.0));
    field = mix(field, vec3(0.55, 0.55, 0.38),
                0.6 * max(grid_line(xy.x * 2.0, 0.03), grid_line(xy.y * 2.0, 0.03)));
    vec3 rugc = mix(vec3(0.80, 0.76, 0.62), field, inner);
    return mix(c, rugc, rug);
}
vec3 wall_albedo(vec3 p, vec3 n) {
    // pale blue-grey paint, lighter upwards
    vec3 c = vec3(0.74, 0.78, 0.80) * (0.96 + 0.06 * p.z / 3.0);
    vec2 w = abs(n.x) > 0.5 ? p.yz : p.xz;                        // the wall's own 2D coordinates
    c *= 0.97 + 0.06 * fbm(w * 1.7);
    c = mix(c, c * 0.9, 0.5 * grid_line(w.x / 0.6, 0.01));        // faint wallpaper stripes
    if (n.x > 0.5) {  // the -x end wall: a door
        float door = rect(p.yz, vec2(-1.4, 0.0), vec2(-0.5, 2.05));
        vec3 dc = vec3(0.46, 0.30, 0.18) * (0.9 + 0.2 * fbm(vec2(p.y * 2.0, p.z * 30.0)));
        c = mix(c, dc, door);
    }
    if (n.y > 0.5) {  // the -y long wall: a window with frame
        float frame = rect(p.xz, vec2(-3.0, 1.0), vec2(-1.4, 2.3));
        float glass = rect(p.xz, vec2(-2.93, 1.07), vec2(-1.47, 2.23));
        float bar = rect(p.xz, vec2(-2.23, 1.0), vec2(-2.17, 2.3));
        c = mix(c, vec3(0.93, 0.93, 0.90), frame);
        c = mix(c, vec3(0.62, 0.78, 0.92) * (0.85 + 0.25 * (p.z - 1.0)), glass * (1.0 - bar));
    }
    if (n.y < -0.5) {  // the +y long wall: a picture above the sofa
        float frame = rect(p.xz, vec2(-0.9, 1.25), vec2(0.1, 1.95));
        float art = rect(p.xz, vec2(-0.85, 1.30), vec2(0.05, 1.90));
        vec3 ac = mix(vec3(0.20, 0.35, 0.55), vec3(0.85, 0.65, 0.25),
                      smoothstep(1.4, 1.8, p.z + 0.3 * sin(p.x * 5.0)));
        c = mix(c, vec3(0.15, 0.12, 0.10), frame);
        c = mix(c, ac, art);
    }
    float skirting = 1.0 - smoothstep(0.10 - fwidth(p.z), 0.10 + fwidth(p.z), p.z);
    return mix(c, vec3(0.90, 0.89, 0.85), skirting);
}
void main() {
    vec3 n = normalize(v_normal);
    vec3 p = v_world;
    vec3 albedo;
    if (v_material == 0) albedo = floor_albedo(p.xy);
    else if (v_material == 1) albedo = wall_albedo(p, n);
    else if (v_material == 2) albedo = vec3(0.90, 0.90, 0.88) * (0.97 + 0.06 * fbm(p.xy));
    else if (v_material == 3) {
        float grain = fbm(vec2(p.x * 1.5 + p.y * 1.5, p.z * 40.0 + 3.0 * fbm(p.xy * 2.0)));
        albedo = vec3(0.60, 0.42, 0.25) * (0.8 + 0.35 * grain);
    } else if (v_material == 4)
        albedo = vec3(0.48, 0.50, 0.56) * (0.9 + 0.2 * fbm(p.xy * 25.0 + p.z * 25.0));
    else albedo = vec3(0.30, 0.21, 0.14) * (0.85 + 0.3 * fbm(vec2(p.x + p.y, p.z * 20.0)));
    color = vec4(exposure(srgb_to_linear(albedo) * lighting(p, n)), 1.0);
}
"""
)

_AVATAR_FS = (
    """
#version 330
uniform vec3 part_color[NPARTS];
in vec3 v_world;
in vec3 v_normal;
flat in int v_part;
out vec4 color;
"""
    + _LIGHTING
    + """
void main() {
    vec3 n = normalize(v_normal);
    // A faint weave so clothing is not perfectly flat.
    float weave = 0.96 + 0.04 * sin(v_world.z * 900.0) * sin(dot(v_world.xy, vec2(900.0)));
    color = vec4(exposure(srgb_to_linear(part_color[v_part]) * weave * lighting(v_world, n)), 1.0);
}
"""
)

_POST_VS = """
#version 330
in vec2 in_pos;
void main() { gl_Position = vec4(in_pos, 0.0, 1.0); }
"""

# Camera: vignetting, exposure, gamma, then Gaussian noise in 8-bit levels from a counter-based
# hash of (pixel, camera, seed), so a seed gives the same images on every run.
_POST_FS = """
#version 330
#if MSAA
uniform sampler2DMS frame;   // the room copy with the avatar, multisampled: resolved here
#else
uniform sampler2D frame;
#endif
uniform vec4 tile;           // x, y, width, height of this camera's tile in the atlas
uniform uint camera;
uniform uint seed;
uniform float sigma;         // noise standard deviation, 8-bit levels
out vec4 color;
uint pcg(uint v) {
    uint s = v * 747796405u + 2891336453u;
    uint w = ((s >> ((s >> 28u) + 4u)) ^ s) * 277803737u;
    return (w >> 22u) ^ w;
}
float uniform01(inout uint state) {
    state = pcg(state);
    return (float(state >> 8) + 0.5) / 16777216.0;
}
void main() {
    ivec2 ij = ivec2(gl_FragCoord.xy);
#if MSAA
    vec3 c = vec3(0.0);
    for (int i = 0; i < MSAA; ++i) c += texelFetch(frame, ij, i).rgb;
    c /= float(MSAA);
#else
    vec3 c = texelFetch(frame, ij, 0).rgb;
#endif
    vec2 q = (gl_FragCoord.xy - tile.xy) / tile.zw - 0.5;
    // vignetting (on display values, about cos^4 falloff of the lens)
    c *= 1.0 - 0.18 * dot(q, q);
    ivec2 local = ij - ivec2(tile.xy);
    uint state = pcg(uint(local.x) + pcg(uint(local.y) + pcg(camera + pcg(seed))));
    float u1 = uniform01(state), u2 = uniform01(state);
    float u3 = uniform01(state), u4 = uniform01(state);
    float ra = sqrt(-2.0 * log(u1)), rb = sqrt(-2.0 * log(u3));
    vec3 g = vec3(ra * cos(6.283185307 * u2), ra * sin(6.283185307 * u2),
                  rb * cos(6.283185307 * u4));
    color = vec4(clamp(floor(255.0 * c + sigma * g + 0.5), 0.0, 255.0) / 255.0, 1.0);
}
"""


class SceneRenderer(GLRenderer):
    """
    Colour images of the room seen by every camera of ``rig``.

    With the avatar when a pose is given.

    ``samples``: multisampling of geometry edges (0: none). ``max_error_px``: avatar tessellation
    tolerance (a bound; measured errors are about a fifth of it). Coarser than the mask renderer's
    0.1 px because the avatar's vertices are most of a frame's cost on llvmpipe and these images go
    through background subtraction and downscaling before anyone looks at a quarter pixel. ``ctx``:
    share a context (e.g. ``Renderer.ctx``) instead of creating one.

    Per frame: the room, rendered once (its lighting never changes and the avatar casts no shadow),
    is copied into the frame buffer with its depth, the avatar is drawn over it with depth test,
    and one post pass resolves the multisamples and applies vignetting and noise. The room's
    textures, the costly part, are thus shaded once, not per frame.
    """

    def __init__(
        self,
        rig: Rig,
        model: AvatarModel | None = None,
        samples: int = 4,
        max_error_px: float = 0.5,
        near: float = 0.05,
        far: float = 100.0,
        ctx=None,
        clothing: np.ndarray | None = None,
        room_lower=ROOM_LOWER,
        room_upper=ROOM_UPPER,
        furniture=FURNITURE,
    ):
        self.rig = rig
        self.model = model if model is not None else AvatarModel.load()
        self._init_gl(rig, ctx, samples, near, far)
        self.tiles = _Tiles(rig.cameras, 1)
        colors = clothing_colors(self.model) if clothing is None else np.asarray(clothing, float)
        verts, part_index, tris, _ = avatar_mesh(self.model, rig, max_error_px)
        room = room_mesh(room_lower, room_upper, furniture)
        size = (self.tiles.width, self.tiles.height)
        ns = self.samples
        with self.ctx:
            ctx = self.ctx
            nparts = str(len(self.model.parts))
            self._room_prog = ctx.program(vertex_shader=_ROOM_VS, fragment_shader=_ROOM_FS)
            self._avatar_prog = ctx.program(
                vertex_shader=SHADED_CAPSULE_VS.replace('NPARTS', nparts),
                fragment_shader=_AVATAR_FS.replace('NPARTS', nparts),
            )
            self._post_prog = ctx.program(
                vertex_shader=_POST_VS, fragment_shader=_POST_FS.replace('MSAA', str(ns))
            )
            self._avatar_prog['part_color'].write(colors.astype('f4').tobytes())
            self._buffers = [
                ctx.buffer(room.tobytes()),
                ctx.buffer(verts.tobytes()),
                ctx.buffer(part_index.tobytes()),
                ctx.buffer(tris.tobytes()),
                ctx.buffer(np.array([-1, -1, 3, -1, -1, 3], 'f4').tobytes()),
            ]
            rb, av, pi, ib, tri = self._buffers
            self._room_vao = ctx.vertex_array(
                self._room_prog, [(rb, '3f 3f 1f', 'in_pos', 'in_normal', 'in_material')]
            )
            self._avatar_vao = ctx.vertex_array(
                self._avatar_prog, [(av, '4f', 'tmpl'), (pi, 'i', 'part')], ib
            )
            self._post_vao = ctx.vertex_array(self._post_prog, [(tri, '2f', 'in_pos')])
            self._frame_tex = ctx.texture(size, 4, samples=ns)
            self._frame = ctx.framebuffer(
                [self._frame_tex], ctx.depth_renderbuffer(size, samples=ns)
            )
            self._room = ctx.framebuffer(
                [ctx.renderbuffer(size, 4, samples=ns)], ctx.depth_renderbuffer(size, samples=ns)
            )
            self._out = ctx.framebuffer(color_attachments=[ctx.renderbuffer(size, 4)])
            self._post_prog['frame'].value = 0
            self._render_room()

    def _render_room(self):
        import moderngl

        ctx = self.ctx
        ctx.enable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        ctx.disable(moderngl.BLEND)
        ctx.front_face = 'cw'  # see Renderer: the y-down projection mirrors windows
        self._room.use()
        ctx.scissor = None
        self._room.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)
        for c in range(len(self.rig.cameras)):
            rect = self.tiles.rect(0, c)
            ctx.viewport = rect
            ctx.scissor = rect
            self._room_prog['clip_from_world'].write(self._clip[c])
            self._room_vao.render(moderngl.TRIANGLES)
        ctx.scissor = None
        ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)

    def _release_gl(self):
        for fbo in (self._frame, self._room, self._out):
            for a in list(fbo.color_attachments) + [fbo.depth_attachment]:
                if a is not None:
                    a.release()
            fbo.release()
        for o in [
            self._room_vao,
            self._avatar_vao,
            self._post_vao,
            self._room_prog,
            self._avatar_prog,
            self._post_prog,
        ] + self._buffers:
            o.release()

    def render(self, pose=None, rng=None, noise_sigma: float = 2.0) -> list[np.ndarray]:
        """
        One (H, W, 3) uint8 RGB image per camera.

        ``rng``: a numpy Generator or an int seed (None: fresh entropy); one 32-bit seed is drawn
        from it. ``noise_sigma``: sensor noise std in 8-bit levels.
        """
        import moderngl

        if noise_sigma < 0:
            raise ValueError(f'noise_sigma must be >= 0, got {noise_sigma}')
        rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        seed = int(rng.integers(0, 2**32))
        cams = self.rig.cameras
        spheres = None
        if pose is not None:
            pose = np.asarray(pose, dtype=float)
            if pose.shape != (self.model.dof,):
                raise ValueError(f'pose must have shape ({self.model.dof},), got {pose.shape}')
            kin = self.model.forward(pose[None])
            spheres = np.empty(kin.centers.shape[1:2] + (2, 4), 'f4')
            spheres[..., :3] = kin.centers[0]
            spheres[..., 3] = kin.radii
        tiles = self.tiles
        with self._lock, self.ctx:
            ctx = self.ctx
            ctx.copy_framebuffer(self._frame, self._room)
            if spheres is not None:
                ctx.enable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
                ctx.disable(moderngl.BLEND)
                ctx.front_face = 'cw'
                self._frame.use()
                self._upload_pose(self._avatar_prog, spheres)
                for c in range(len(cams)):
                    rect = tiles.rect(0, c)
                    ctx.viewport = rect
                    ctx.scissor = rect
                    self._avatar_prog['clip_from_world'].write(self._clip[c])
                    self._avatar_vao.render(moderngl.TRIANGLES)
                ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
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
        return [tiles.split(buf, c)[0] for c in range(len(cams))]


_CACHE: dict = {}
_CACHE_LOCK = threading.Lock()


def _rig_key(rig: Rig, model: AvatarModel | None):
    cams = tuple(
        (c.name, c.width, c.height, c.K.tobytes(), c.R.tobytes(), c.t.tobytes())
        for c in rig.cameras
    )
    return cams, (None if model is None else id(model))


def room_images(
    rig: Rig,
    pose=None,
    rng=None,
    noise_sigma: float = 2.0,
    model: AvatarModel | None = None,
    samples: int = 4,
) -> list[np.ndarray]:
    """
    Camera images of the room (the empty room when ``pose`` is None), one.

    (H, W, 3) uint8 RGB per camera.

    Keeps one :class:`SceneRenderer` per rig (and model) alive between calls, since creating the
    context and compiling the shaders costs far more than a frame. See :meth:`SceneRenderer.render`
    for ``rng``.
    """
    key = _rig_key(rig, model) + (int(samples),)
    with _CACHE_LOCK:
        scene = _CACHE.get(key)
        if scene is None:
            scene = _CACHE[key] = SceneRenderer(rig, model, samples=samples)
    return scene.render(pose, rng, noise_sigma)
