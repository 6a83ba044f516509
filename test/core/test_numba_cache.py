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

"""The kernels' numba cache: a folder per version of silpose_ros/core, so no stale callee runs."""

import os
from pathlib import Path
import shutil
import subprocess
import sys

from silpose_ros.core import numba_cache

CORE = Path(numba_cache.__file__).resolve().parent


def test_any_change_to_a_core_module_gives_another_folder(tmp_path):
    copy = tmp_path / 'core'
    shutil.copytree(CORE, copy, ignore=shutil.ignore_patterns('__pycache__'))
    before = numba_cache.kernel_sources_digest(copy)
    assert before == numba_cache.kernel_sources_digest(CORE)
    kernels = copy / 'evaluator_kernels.py'
    kernels.write_text(kernels.read_text() + '\n# a callee changed\n')
    assert numba_cache.kernel_sources_digest(copy) != before


def test_the_users_numba_cache_dir_wins(tmp_path):
    env = {'NUMBA_CACHE_DIR': str(tmp_path / 'mine')}
    assert numba_cache.use_versioned_cache(env) is None
    assert env['NUMBA_CACHE_DIR'] == str(tmp_path / 'mine')


def test_numba_in_a_fresh_process_uses_the_versioned_folder(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != 'NUMBA_CACHE_DIR'}
    env['XDG_CACHE_HOME'] = str(tmp_path)
    out = subprocess.run(
        [sys.executable, '-c', 'import silpose_ros.core.evaluator, numba; '
         'print(numba.config.CACHE_DIR)'],
        env=env, capture_output=True, text=True, timeout=300, check=True).stdout.split()[-1]
    assert out == str(tmp_path / 'silpose_ros' / 'numba' / numba_cache.kernel_sources_digest())
