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
Time stamps as integer nanoseconds, the one form the package computes with.

A ``builtin_interfaces/Time`` (rclpy or rosbags, or anything with ``.sec`` / ``.nanosec``) converts
with :func:`stamp_to_ns`; :func:`from_ns` gives the ``(sec, nanosec)`` to build one, with
``0 <= nanosec < 1e9`` (floor division, as ROS normalises negative times).
"""

from __future__ import annotations


NS_PER_S = 1_000_000_000


def to_ns(sec: int, nanosec: int) -> int:
    return int(sec) * NS_PER_S + int(nanosec)


def stamp_to_ns(stamp) -> int:
    return to_ns(stamp.sec, stamp.nanosec)


def from_ns(ns: int) -> tuple[int, int]:
    return divmod(int(ns), NS_PER_S)
