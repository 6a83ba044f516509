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

"""The signal guard of ``silpose process-bag``: no bag ends in half a frame."""

from __future__ import annotations

import contextlib
import signal


class SignalGuard:
    """
    SIGINT and SIGTERM raise KeyboardInterrupt, except while a frame is being written.

    (the signal then waits until the frame is complete, so a bag never ends in half a frame) or
    while the output is being closed (then it is ignored: a second Ctrl-C must not break the
    closing).
    """

    def __init__(self):
        self.pending: str | None = None
        self.depth = 0
        self.closing = False
        self._old: dict = {}

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[sig] = signal.signal(sig, self._handle)
            except ValueError:  # not the main thread: leave signals to whoever owns them
                pass
        return self

    def __exit__(self, *exc):
        for sig, handler in self._old.items():
            signal.signal(sig, handler)
        return False

    def _handle(self, signum, frame):
        name = signal.Signals(signum).name
        if self.closing:
            return
        if self.depth:
            self.pending = self.pending or name
            return
        raise KeyboardInterrupt(name)

    @contextlib.contextmanager
    def critical(self):
        self.depth += 1
        try:
            yield
        finally:
            self.depth -= 1
        if not self.depth and self.pending and not self.closing:
            name, self.pending = self.pending, None
            raise KeyboardInterrupt(name)
