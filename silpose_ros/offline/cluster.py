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
``--cluster ADDRESS``: the sets (single mode) or segments (tracking) on a Dask distributed cluster.

The driving process (``process-bag`` / ``process-video``) reads the input, learns the background,
and keeps the one writer; the cluster's workers only estimate. The processor's spec goes to every
worker once (``scatter``), with the rig and the avatar loaded here, so the workers need this
package installed but not the rig, calibration or avatar files. Each worker thread builds its own
processor from it on its first task. ``distributed`` is imported only here, only for ``--cluster``.
"""

from __future__ import annotations

import atexit
import collections
from dataclasses import replace
import os
import threading
from urllib.parse import urlparse
import uuid

from silpose_ros.offline.settings import ProcessBagError


MISSING = ("--cluster needs the Python package 'distributed' (Dask distributed), which is not "
           'installed: pip install distributed')
CONNECT_TIMEOUT_S = 30


def connect(address: str):
    """Return a Dask client of the scheduler at ``address``; ProcessBagError, one line, if not."""
    try:
        from distributed import Client
    except ImportError:
        raise ProcessBagError(MISSING) from None
    try:
        client = Client(address, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ProcessBagError(f'--cluster {address}: cannot reach a Dask scheduler there: '
                              f'{type(exc).__name__}: {exc}') from None
    try:
        client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError) as exc:
        client.close()
        raise ProcessBagError(f'--cluster {address}: the scheduler has no workers '
                              f'({type(exc).__name__}: {exc}); start some with: dask worker '
                              f'{address}') from None
    # closed by the run (ClusterExecutor.close); this covers a command that fails before it
    atexit.register(client.close)
    return client


class ClusterExecutor:
    """An executor (see :mod:`silpose_ros.offline.dispatch`) on a Dask client."""

    def __init__(self, client, address: str, spec):
        from silpose_ros.core.avatar import AvatarModel
        from silpose_ros.offline.settings import load_cameras

        self.client, self.address = client, address
        workers = client.scheduler_info(n_workers=-1)['workers'].values()
        self.threads = sum(int(w['nthreads']) for w in workers)
        self.workers = len(workers)
        self.slots = max(1, self.threads)
        # worker threads per host: each task's numba threads share that host's cores
        hosts = collections.Counter()
        for w in workers:
            hosts[w['host']] += int(w['nthreads'])
        self._hosts = dict(hosts)
        spec = replace(
            spec, rig=load_cameras(spec.rig_file, spec.cameras, prog=None),  # warned already
            model=AvatarModel.load(spec.avatar_file, height=spec.body_height), threads=None,
            camera_threads=1)
        self._spec = client.scatter(spec, broadcast=True, hash=False)
        self._token = uuid.uuid4().hex

    def describe(self) -> dict:
        return {'address': self.address, 'workers': self.workers, 'threads': self.threads,
                'hosts': self._hosts}

    def submit_set(self, task):
        return self.client.submit(cluster_set, self._token, self._spec, self._hosts, task,
                                  pure=False)

    def submit_segment(self, segment):
        return self.client.submit(cluster_segment, self._token, self._spec, self._hosts, segment,
                                  pure=False)

    def close(self) -> None:
        self.client.close()


# ------------------------------------------------------------------------------- on the workers
_LOCAL = threading.local()


def _processor(token: str, spec, hosts: dict):
    """Return this worker thread's processor of the run ``token``, built on its first task."""
    from distributed import get_worker

    from silpose_ros.offline.processor import SetProcessor

    cached = getattr(_LOCAL, 'processor', None)
    if cached is None or cached[0] != token:
        _LOCAL.processor = (token, SetProcessor(spec))
    host = urlparse(get_worker().address).hostname
    share = max(1, (os.cpu_count() or 1) // max(1, hosts.get(host, 1)))
    try:
        import numba

        numba.set_num_threads(max(1, min(share, numba.config.NUMBA_NUM_THREADS)))
    except ImportError:  # pragma: no cover
        pass
    return _LOCAL.processor[1]


def cluster_set(token: str, spec, hosts: dict, task):
    return _processor(token, spec, hosts).process(task)


def cluster_segment(token: str, spec, hosts: dict, segment):
    from silpose_ros.offline.dispatch import run_segment

    return run_segment(_processor(token, spec, hosts), segment)
