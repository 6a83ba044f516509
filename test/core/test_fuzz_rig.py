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
Property-based fuzz tests of the rig file loader and the calibration files it reads (issue 10).

Each test starts from a valid file (the shipped default rig, a cameracalibrator file) and mutates
it; :func:`load_rig` must then load it or raise CalibrationError in one line that names the file
and the field, never another exception.
"""

from importlib import resources

from fuzz_mutations import check_error, FUZZ, mutated, mutated_text
from hypothesis import given, strategies as st
from silpose_ros.core.calibration import CalibrationError, load_camera_info
from silpose_ros.core.cameras import load_rig
import yaml


DEFAULT_RIG = yaml.safe_load(
    (resources.files('silpose_ros') / 'data' / 'default_rig.yaml').read_text())
CALIBRATION = {
    'image_width': 640, 'image_height': 480, 'camera_name': 'cam_a',
    'camera_matrix': {'rows': 3, 'cols': 3, 'data': [560.0, 0, 319.5, 0, 560.0, 239.5, 0, 0, 1]},
    'distortion_model': 'plumb_bob',
    'distortion_coefficients': {'rows': 1, 'cols': 5, 'data': [-0.1, 0.05, 0.001, 0.0, 0.0]},
    'rectification_matrix': {'rows': 3, 'cols': 3, 'data': [1.0, 0, 0, 0, 1, 0, 0, 0, 1]},
    'projection_matrix': {'rows': 3, 'cols': 4,
                          'data': [560.0, 0, 319.5, 0, 0, 560.0, 239.5, 0, 0, 0, 1, 0]},
}


def _load(loader, path, keys=()):
    try:
        loader(path)
    except Exception as exc:  # noqa: B902 - the property: only CalibrationError, naming the file
        check_error(exc, CalibrationError, path, keys)


def test_valid_files_load(tmp_path):
    (tmp_path / 'rig.yaml').write_text(yaml.safe_dump(DEFAULT_RIG))
    assert len(load_rig(tmp_path / 'rig.yaml')) == 4
    (tmp_path / 'cal.yaml').write_text(yaml.safe_dump(CALIBRATION))
    assert load_camera_info(tmp_path / 'cal.yaml')[0] == 'cam_a'


@FUZZ
@given(st.data())
def test_mutated_rig(tmp_path, data):
    spec, keys = mutated(data.draw, DEFAULT_RIG)
    path = tmp_path / 'rig.yaml'
    path.write_text(yaml.safe_dump(spec))
    _load(load_rig, path, keys)


@FUZZ
@given(st.data())
def test_mutated_rig_text(tmp_path, data):
    path = tmp_path / 'rig.yaml'
    path.write_bytes(mutated_text(data.draw, yaml.safe_dump(DEFAULT_RIG)))
    _load(load_rig, path)
    _load(lambda p: load_rig(p, intrinsics_optional=True), path)


@FUZZ
@given(st.data())
def test_mutated_calibration_file(tmp_path, data):
    """A rig whose camera's ``calibration:`` file is broken names the rig, camera and field."""
    spec, keys = mutated(data.draw, CALIBRATION)
    cal = tmp_path / 'cams' / 'cam_a.yaml'
    cal.parent.mkdir(exist_ok=True)
    cal.write_text(yaml.safe_dump(spec))
    _load(load_camera_info, cal, keys)
    rig = {'cameras': [{'name': 'cam_a', 'calibration': 'cams/cam_a.yaml',
                        'pose': {'position': [3.9, 1.9, 2.6], 'look_at': [0, 0, 0.9]}}]}
    (tmp_path / 'rig.yaml').write_text(yaml.safe_dump(rig))
    try:
        load_rig(tmp_path / 'rig.yaml')
    except Exception as exc:  # noqa: B902 - the property: only CalibrationError, naming both
        # the rig's own check (the camera must see the capture volume) names the rig only
        check_error(exc, CalibrationError, 'rig.yaml' if 'cannot see' in str(exc) else cal, keys)
        assert str(tmp_path / 'rig.yaml') in str(exc) and "camera 'cam_a'" in str(exc)


@FUZZ
@given(st.data())
def test_mutated_calibration_text(tmp_path, data):
    path = tmp_path / 'cal.yaml'
    path.write_bytes(mutated_text(data.draw, yaml.safe_dump(CALIBRATION)))
    _load(load_camera_info, path)
