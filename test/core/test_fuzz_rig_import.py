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
Property-based fuzz tests of `silpose rig import`'s readers (issue 10).

OpenCV FileStorage (XML, YAML), Pose2Sim TOML and Qualisys .qca.txt files written from the
default rig are mutated; :func:`import_rig` must import them or raise CalibrationError in one line
that names the file (and the field, for a field problem), never another exception.
"""

import json
import math
import tomllib
import xml.etree.ElementTree as ET

import cv2
from fuzz_mutations import check_error, FUZZ, JUNK, mutated, mutated_text
from hypothesis import given, strategies as st
import numpy as np
import pytest
from rig_fixtures import qca_text, RIG, toml_text, write_filestorage
from silpose_ros.core.calibration import CalibrationError
from silpose_ros.core.rig_import import import_rig
import yaml


CAM = RIG[0]
OPENCV = {
    'CameraMatrix': CAM.K.reshape(-1).tolist(),
    'DistortionCoeffs': [-0.1, 0.05, 0.001, -0.001, 0.0],
    'RotationVector': cv2.Rodrigues(CAM.R)[0].reshape(-1).tolist(),
    'TranslationVector': (1000 * CAM.t).tolist(),
    'image_width': CAM.width, 'image_height': CAM.height,
}
TOML = tomllib.loads(toml_text(RIG))
QCA = qca_text(RIG)


def _import(fmt, files, keys=()):
    try:
        import_rig(fmt, files)
    except Exception as exc:  # noqa: B902 - the property: only CalibrationError, naming the file
        check_error(exc, CalibrationError, files[0], keys)


def _toml_value(v):
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float) and not math.isfinite(v):
        return 'nan' if math.isnan(v) else ('inf' if v > 0 else '-inf')
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return '[' + ', '.join(_toml_value(x) for x in v if x is not None) + ']'
    return '{' + ', '.join(f'{k} = {_toml_value(x)}' for k, x in v.items() if x is not None) + '}'


def toml_dump(spec) -> str:
    """Return ``spec`` as TOML (None, which TOML cannot hold, is left out)."""
    if not isinstance(spec, dict):
        return f'x = {_toml_value(spec)}\n' if spec is not None else ''
    out = [f'{k} = {_toml_value(v)}' for k, v in spec.items()
           if not isinstance(v, dict) and v is not None]
    for k, v in spec.items():
        if isinstance(v, dict):
            out += [f'[{k}]'] + [f'{n} = {_toml_value(x)}' for n, x in v.items() if x is not None]
    return '\n'.join(out) + '\n'


def test_valid_files_import(tmp_path):
    (tmp_path / 'cam1').mkdir()
    (tmp_path / 'cam1' / 'config.yaml').write_text(
        '%YAML:1.0\n---\n' + yaml.safe_dump(OPENCV, default_flow_style=True))
    assert len(import_rig('opencv', [tmp_path / 'cam1' / 'config.yaml']).cameras) == 1
    (tmp_path / 'calib.toml').write_text(toml_dump(TOML))
    assert len(import_rig('toml', [tmp_path / 'calib.toml']).cameras) == 4
    (tmp_path / 'c.qca.txt').write_text(QCA)
    assert len(import_rig('qualisys', [tmp_path / 'c.qca.txt']).cameras) == 4


@FUZZ
@given(st.data())
def test_mutated_opencv_yaml(tmp_path, data):
    spec, keys = mutated(data.draw, OPENCV)
    path = tmp_path / 'cam1' / 'config.yaml'
    path.parent.mkdir(exist_ok=True)
    path.write_text('%YAML:1.0\n---\n' + yaml.safe_dump(spec, default_flow_style=True))
    _import('opencv', [path], keys)


@FUZZ
@given(st.data(), st.sampled_from(['.xml', '.yaml', '.json']))
def test_mutated_opencv_text(tmp_path, data, suffix):
    path = tmp_path / 'cam1' / f'config{suffix}'
    path.parent.mkdir(exist_ok=True)
    text = write_filestorage(path, CAM).read_text()
    path.write_bytes(mutated_text(data.draw, text))
    _import('opencv', [path])


@FUZZ
@given(st.data())
def test_mutated_toml(tmp_path, data):
    spec, keys = mutated(data.draw, TOML)
    path = tmp_path / 'calib.toml'
    path.write_text(toml_dump(spec))
    _import('toml', [path], keys)


@FUZZ
@given(st.data())
def test_mutated_toml_text(tmp_path, data):
    path = tmp_path / 'calib.toml'
    path.write_bytes(mutated_text(data.draw, toml_dump(TOML)))
    _import('toml', [path])


@FUZZ
@given(st.data())
def test_mutated_qualisys(tmp_path, data):
    """Attributes dropped or replaced by junk text, elements dropped."""
    root = ET.fromstring(QCA)
    elems = [e for e in root.iter() if e is not root]
    keys = []
    for _ in range(data.draw(st.integers(1, 3))):
        elem = data.draw(st.sampled_from(elems))
        attrs = sorted(elem.attrib)
        if not attrs or data.draw(st.integers(0, 5)) == 0:
            for parent in root.iter():
                if elem in list(parent):
                    parent.remove(elem)
            keys.append(elem.tag)
            continue
        key = data.draw(st.sampled_from(attrs))
        if data.draw(st.booleans()):
            del elem.attrib[key]
        else:
            value = data.draw(JUNK)
            elem.attrib[key] = str(value)
        keys += [key, elem.tag]
    path = tmp_path / 'calib.qca.txt'
    path.write_bytes(ET.tostring(root))
    _import('qualisys', [path], keys)


@FUZZ
@given(st.data())
def test_mutated_qualisys_text(tmp_path, data):
    path = tmp_path / 'calib.qca.txt'
    path.write_bytes(mutated_text(data.draw, QCA))
    _import('qualisys', [path])


def test_filestorage_matrix_of_wrong_shape(tmp_path):
    """A FileStorage matrix of the wrong shape names the node."""
    path = tmp_path / 'cam1' / 'config.xml'
    path.parent.mkdir()
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write('CameraMatrix', np.zeros((2, 5)))
    fs.write('RotationVector', np.zeros((3, 1)))
    fs.write('TranslationVector', np.zeros((3, 1)))
    fs.release()
    with pytest.raises(CalibrationError, match='CameraMatrix'):
        import_rig('opencv', [path], size=(640, 480))
