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
The built-in seeded motion of ``silpose demo`` (:mod:`silpose_ros.tools.demo`).

Walking along a loop, turning with the path, swinging and now and then waving the arms, feet on
the floor, every frame in the default rig's views.
"""

import math

import numpy as np


FRAME_INTERVAL_S = (
    1.0 / 15.0
)  # simulated time between two sets of the motion (stamps advance by wall time)


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def demo_motion(
    model, rig, n_frames: int, seed: int = 0, dt: float = FRAME_INTERVAL_S
) -> np.ndarray:
    """
    Return a smooth, seeded walk.

    (n_frames, D) poses, each fully visible in every camera, feet on the floor.

    The person walks along an ellipse around the capture volume's centre (heading = direction of
    travel, so they turn continuously), with a gait whose phase follows the distance walked: hips
    swing in antiphase, knees flex in the swing, arms swing against the legs, the spine
    counter-rotates. One arm waves now and then (raised sideways, elbow oscillating), blended in
    and out smoothly.
    """
    from silpose_ros.core.poses import fully_visible, on_floor

    rng = np.random.default_rng(seed)
    cx, cy = rig.volume.center[:2]
    ax, ay = rng.uniform(0.9, 1.3), rng.uniform(0.45, 0.65)
    speed = rng.uniform(0.6, 0.8)  # m/s
    stride = rng.uniform(1.1, 1.3)  # m per gait cycle
    s = rng.uniform(0, 2 * np.pi)  # position on the ellipse
    direction = 1.0 if rng.random() < 0.5 else -1.0
    hip_amp, knee_amp, arm_amp = (
        rng.uniform(0.3, 0.45),
        rng.uniform(0.5, 0.8),
        rng.uniform(0.25, 0.45),
    )
    wave_side = 'left' if rng.random() < 0.5 else 'right'
    wave_period = rng.uniform(3.0, 4.0)  # s between waves
    wave_start = rng.uniform(0.0, 0.5)
    phase = rng.uniform(0, 2 * np.pi)
    for shrink in (1.0, 0.8, 0.6, 0.4):
        poses = []
        s_k, phase_k = s, phase
        for k in range(n_frames):
            t = k * dt
            x, y = cx + shrink * ax * np.cos(s_k), cy + shrink * ay * np.sin(s_k)
            dx, dy = -shrink * ax * np.sin(s_k) * direction, shrink * ay * np.cos(s_k) * direction
            heading = math.atan2(dy, dx)
            sin_g, cos_g = math.sin(phase_k), math.cos(phase_k)
            q = {
                'root_x': x,
                'root_y': y,
                'root_yaw': heading,
                'left_hip_pitch': 0.1 + hip_amp * sin_g,
                'right_hip_pitch': 0.1 - hip_amp * sin_g,
                'left_knee': 0.15 + knee_amp * max(0.0, -cos_g),
                'right_knee': 0.15 + knee_amp * max(0.0, cos_g),
                'left_hip_roll': 0.05,
                'right_hip_roll': 0.05,
                'left_shoulder_pitch': -arm_amp * sin_g,
                'right_shoulder_pitch': arm_amp * sin_g,
                'left_shoulder_roll': 0.15,
                'right_shoulder_roll': 0.15,
                'left_elbow': 0.35 + 0.15 * max(0.0, -sin_g),
                'right_elbow': 0.35 + 0.15 * max(0.0, sin_g),
                'spine_yaw': -0.12 * sin_g,
                'spine_pitch': 0.05,
                'neck_pitch': 0.05 + 0.05 * math.sin(0.7 * t),
            }
            # waving: up within 0.5 s, 1.5 s of waving, down within 0.5 s, once per wave period
            u = (t - wave_start) % wave_period
            w = float(_smoothstep(u / 0.5) * (1.0 - _smoothstep((u - 2.0) / 0.5)))
            if w > 0:
                q[f'{wave_side}_shoulder_roll'] = (1 - w) * 0.15 + w * 2.3
                q[f'{wave_side}_shoulder_pitch'] = (1 - w) * q[
                    f'{wave_side}_shoulder_pitch'
                ] + w * 0.3
                q[f'{wave_side}_elbow'] = (1 - w) * q[f'{wave_side}_elbow'] + w * (
                    0.9 + 0.6 * math.sin(2 * np.pi * 1.5 * t)
                )
            poses.append(model.pose(**q))
            # advance along the path by speed * dt (arc length), and the gait by the distance
            # walked
            ds = speed * dt / max(math.hypot(dx, dy), 1e-6)
            s_k += direction * ds
            phase_k += 2 * np.pi * speed * dt / stride
        q = model.clip(on_floor(model, np.array(poses)))
        if fully_visible(model, rig, q).all():
            return q
    raise RuntimeError(f'the demo motion does not fit into the views of {rig.source}')
