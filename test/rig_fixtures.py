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
Other tools' calibration files, written from the default rig (for the rig import tests).

OpenCV FileStorage (XML, YAML, JSON), a Pose2Sim / anipose TOML and a Qualisys .qca.txt.
"""

import cv2
import numpy as np
from silpose_ros.core.cameras import default_rig


RIG = default_rig()


def write_filestorage(path, cam, names=('CameraMatrix', 'DistortionCoeffs', 'RotationVector',
                                        'TranslationVector'), scale=1000.0, flip=None, size=True):
    """One camera of the default rig as an OpenCV FileStorage file (mm, optional world flip)."""
    R = cam.R if flip is None else cam.R @ flip.T
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write(names[0], cam.K)
    fs.write(names[1], np.array([[-0.1, 0.05, 0.001, -0.001, 0.0]]))
    fs.write(names[2], cv2.Rodrigues(R)[0])
    fs.write(names[3], (scale * cam.t).reshape(3, 1))
    if size:
        fs.write('image_width', cam.width)
        fs.write('image_height', cam.height)
    fs.release()
    return path


def opencv_files(tmp_path, suffix='.xml', **kw):
    files = []
    for i, cam in enumerate(RIG):
        d = tmp_path / f'cam{i + 1}'
        d.mkdir(parents=True, exist_ok=True)
        files.append(write_filestorage(d / f'config{suffix}', cam, **kw))
    return files


def toml_text(cams, fisheye=False):
    out = []
    for i, cam in enumerate(cams):
        out += [
            f'[cam_{i + 1:02d}]', f'name = "cam_{i + 1:02d}"',
            f'size = [ {float(cam.width)}, {float(cam.height)}]',
            f'matrix = {cam.K.tolist()}',
            'distortions = [ -0.05, 0.1, 0.0, 0.0]',
            f'rotation = {cv2.Rodrigues(cam.R)[0].reshape(-1).tolist()}',
            f'translation = {cam.t.tolist()}',
            f'fisheye = {str(fisheye).lower()}', '',
        ]
    return '\n'.join(out + ['[metadata]', 'adjusted = false', 'error = 0.0', ''])


def qca_text(cams, left=0):
    """Write the default rig as a Qualisys export: 1/64-px intrinsics, camera pose in world mm."""
    out = ['<?xml version="1.0"?>', '<calibration><cameras>']
    for i, cam in enumerate(cams):
        M = (cam.R.T @ np.diag([1.0, -1.0, -1.0])).T  # stored column by column
        r = ' '.join(f'r{a + 1}{b + 1}="{float(M[a, b])!r}"' for a in range(3) for b in range(3))
        x, y, z = 1000 * cam.position
        k = cam.K * 64
        out += [
            f'<camera active="1" serial="cam_{i + 1:02d}" viewrotation="0">',
            f'<fov_video left="{left}" top="0" right="{cam.width - 1 + left}" '
            f'bottom="{cam.height - 1}"/>',
            f'<transform {r} x="{float(x)!r}" y="{float(y)!r}" z="{float(z)!r}"/>',
            f'<intrinsic focalLengthU="{k[0, 0]}" focalLengthV="{k[1, 1]}" '
            f'centerPointU="{k[0, 2] + 64 * left}" centerPointV="{k[1, 2]}" '
            'radialDistortion1="-0.05" radialDistortion2="0.1" radialDistortion3="0" '
            'tangentalDistortion1="0.001" tangentalDistortion2="-0.002"/>',
            '</camera>',
        ]
    return '\n'.join(out + ['</cameras></calibration>'])


def pose_only_rig(tmp_path):
    """Return the path of the default rig written without intrinsics (poses only)."""
    from importlib import resources
    import yaml

    spec = yaml.safe_load((resources.files('silpose_ros') / 'data' / 'default_rig.yaml')
                          .read_text())
    for cam in spec['cameras']:
        cam.pop('camera_info')
    path = tmp_path / 'poses.yaml'
    path.write_text(yaml.safe_dump(spec))
    return path
