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
What ``silpose record`` and ``silpose play`` share.

Message classes by type name, Ctrl-C / SIGTERM handling and a private rclpy context. rclpy is
imported only when a context is made.
"""

from __future__ import annotations

import importlib
import signal
import threading


def msg_class(msgtype: str):
    """Return the rclpy message class of a type name such as ``sensor_msgs/msg/Image``."""
    pkg, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def catch_stop_signals():
    """
    (stop, restore).

    An Event that SIGINT and SIGTERM set from now on (handlers installed on the main thread only),
    and the function that puts the previous handlers back.
    """
    stop = threading.Event()
    previous = {}
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, lambda *_: stop.set())

    def restore():
        for sig, handler in previous.items():
            signal.signal(sig, handler)

    return stop, restore


def init_context(name: str, args):
    """
    Return a fresh, initialised rclpy context with ``args.ros_args``.

    Without rclpy's signal handlers, which would shut the context down under a callback that is
    writing: :func:`catch_stop_signals` stops the loop instead.
    """
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    context = rclpy.context.Context()
    rclpy.init(
        args=[name, *getattr(args, 'ros_args', [])],
        context=context,
        signal_handler_options=SignalHandlerOptions.NO,
    )
    return context
