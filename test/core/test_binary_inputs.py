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

"""A binary file where a text file belongs: an error that names the file, not a traceback."""

import numpy as np
import pytest
from silpose_ros.core.avatar import AvatarError, AvatarModel
from silpose_ros.core.calibration import CalibrationError, load_camera_info
from silpose_ros.core.cameras import load_rig
from silpose_ros.pipeline import params


@pytest.fixture
def binary(tmp_path):
    path = tmp_path / 'not_text.yaml'
    path.write_bytes(np.random.default_rng(0).integers(128, 256, 300, dtype=np.uint8).tobytes())
    return path


@pytest.mark.parametrize(
    'load, error, what',
    [
        (load_rig, CalibrationError, 'rig file'),
        (load_camera_info, CalibrationError, 'calibration file'),
        (AvatarModel.load, AvatarError, 'avatar file'),
    ],
)
def test_binary_file_is_named(binary, load, error, what):
    with pytest.raises(error, match=f'{binary.name}: not a text {what}'):
        load(binary)


def test_binary_parameter_file_is_named(binary):
    with pytest.raises(params.ParamFileError, match=f'{binary.name}: not a text parameter file'):
        params.read_param_files([binary])
