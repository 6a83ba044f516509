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
GLSL sources of the avatar programs in :mod:`silpose_ros.sim.render` (and ``sim.scene``).

``NPARTS`` in a source is replaced by the avatar's part count before it is compiled.
"""

# The vertex code every avatar program shares: template vertex + the pose's spheres -> world
# position, normal.
CAPSULE_GLSL = """
uniform vec4 part_a[NPARTS];  // centre a (world), radius a
uniform vec4 part_b[NPARTS];  // centre b (world), radius b
const float HALF_PI = 1.5707963267948966;

void capsule_vertex(int p, vec4 tmpl, out vec3 pos, out vec3 nrm) {
    vec4 A = part_a[p];
    vec4 B = part_b[p];
    vec3 d = B.xyz - A.xyz;
    float L = length(d);
    float sin_alpha;
    if (L > 1e-9) {
        d /= L;
        sin_alpha = clamp((A.w - B.w) / L, -1.0, 1.0);
    } else {
        d = vec3(0.0, 0.0, 1.0);
        sin_alpha = A.w >= B.w ? 1.0 : -1.0;
    }
    float alpha = asin(sin_alpha);
    vec3 e1 = normalize(cross(d, abs(d.x) < 0.9 ? vec3(1.0, 0.0, 0.0) : vec3(0.0, 1.0, 0.0)));
    vec3 e2 = cross(d, e1);
    bool end_b = tmpl.x > 0.5;
    float lat = end_b ? mix(alpha, HALF_PI, tmpl.y) : mix(-HALF_PI, alpha, tmpl.y);
    nrm = cos(lat) * (cos(tmpl.z) * e1 + sin(tmpl.z) * e2) + sin(lat) * d;
    vec4 S = end_b ? B : A;
    pos = S.xyz + (S.w * tmpl.w) * nrm;
}
"""

MASK_VS = (
    """
#version 330
uniform mat4 clip_from_world;
in vec4 tmpl;
in int part;
"""
    + CAPSULE_GLSL
    + """
void main() {
    vec3 pos, nrm;
    capsule_vertex(part, tmpl, pos, nrm);
    gl_Position = clip_from_world * vec4(pos, 1.0);
}
"""
)

MASK_FS = """
#version 330
out float mask;
void main() { mask = 1.0 / 255.0; }  // stores byte 1, which numpy can view as bool without a copy
"""

# Lit capsules: world position, normal and part index for the fragment shader (also
# scene.SceneRenderer's avatar).
SHADED_CAPSULE_VS = (
    """
#version 330
uniform mat4 clip_from_world;
in vec4 tmpl;
in int part;
out vec3 v_world;
out vec3 v_normal;
flat out int v_part;
"""
    + CAPSULE_GLSL
    + """
void main() {
    vec3 pos, nrm;
    capsule_vertex(part, tmpl, pos, nrm);
    v_world = pos;
    v_normal = nrm;
    v_part = part;
    gl_Position = clip_from_world * vec4(pos, 1.0);
}
"""
)

SHADED_FS = """
#version 330
uniform vec3 part_color[NPARTS];
uniform vec3 eye;
in vec3 v_world;
in vec3 v_normal;
flat in int v_part;
out vec4 color;
void main() {
    vec3 n = normalize(v_normal);
    vec3 view = normalize(eye - v_world);
    vec3 key = normalize(vec3(0.4, 0.3, 1.0));
    float diffuse = 0.55 * max(dot(n, key), 0.0) + 0.35 * max(dot(n, view), 0.0);
    float rim = pow(1.0 - max(dot(n, view), 0.0), 3.0);
    float spec = pow(max(dot(reflect(-key, n), view), 0.0), 24.0);
    vec3 c = part_color[v_part] * (0.28 + diffuse) + 0.12 * spec + 0.08 * rim;
    color = vec4(clamp(c, 0.0, 1.0), 1.0);
}
"""
