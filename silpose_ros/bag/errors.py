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

"""The bag library's exceptions."""

from __future__ import annotations


class BagError(RuntimeError):
    """A bag could not be opened, read or written; the message names the file and what failed."""


class ImageDecodeError(ValueError):
    """One image message could not be turned into an array."""


class BagFullError(BagError):
    """
    The disk under a bag being written filled up (or a quota or file-size limit was reached).

    The writer has rolled the bag back to its last flush; closing it then leaves a readable bag.
    """
