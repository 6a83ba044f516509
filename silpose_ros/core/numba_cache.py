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
Where numba keeps the package's compiled kernels: one folder per version of their sources.

numba's on-disk cache (``cache=True``) checks only the source file of the function it loads. A
kernel that calls a kernel of another module keeps the old callee's machine code after that module
changes (a ``git pull`` of an editable install, or an edit), which silently runs old code. So,
unless the user set ``NUMBA_CACHE_DIR``, the cache goes to a folder named by a hash of every
module of ``silpose_ros/core`` (where the kernels live): any change there starts a fresh cache.
It must run before numba is first imported; ``silpose_ros/__init__.py`` calls it (this module
imports nothing of numba, and ``silpose_ros.core``'s ``__init__`` imports nothing).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
import sys


def kernel_sources_digest(core: Path | None = None) -> str:
    """Return a short hash of the contents of every module of ``silpose_ros/core``."""
    core = core or Path(__file__).resolve().parent
    h = hashlib.sha256()
    for f in sorted(core.glob('*.py')):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def use_versioned_cache(environ=None) -> str | None:
    """Point NUMBA_CACHE_DIR at this version's folder; return it (None: left as it was)."""
    env = os.environ if environ is None else environ
    if env.get('NUMBA_CACHE_DIR') or 'numba' in sys.modules:
        return None  # the user's choice, or too late to change numba's configuration
    base = Path(env.get('XDG_CACHE_HOME') or Path.home() / '.cache') / 'silpose_ros' / 'numba'
    try:
        folder = base / kernel_sources_digest()
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None  # no writable cache folder: numba's default place, as before
    env['NUMBA_CACHE_DIR'] = str(folder)
    return str(folder)
