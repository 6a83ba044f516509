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

"""Fixtures of the offline tests."""

from process_bag_scene import camera_bags
import pytest


@pytest.fixture(scope='module')
def world(model, rig):
    """Return conftest's avatar and default rig."""
    return model, rig


@pytest.fixture(scope='module')
def bags(scene, tmp_path_factory):
    """Return the recording of the module's scene fixture as camera bags, raw and JPEG."""
    return camera_bags(scene[1], tmp_path_factory.mktemp('inputs'))
