"""What ``silpose record`` and ``silpose play`` share: message classes by type name,
Ctrl-C / SIGTERM handling and a private rclpy context. rclpy is imported only when a context is made."""
from __future__ import annotations

import importlib
import signal
import threading


def msg_class(msgtype: str):
    """The rclpy message class of a type name such as ``sensor_msgs/msg/Image``."""
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def catch_stop_signals():
    """(stop, restore): an Event that SIGINT and SIGTERM set from now on (handlers installed on the main thread
    only), and the function that puts the previous handlers back."""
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
    """A fresh, initialised rclpy context with ``args.ros_args``. Without rclpy's signal handlers, which would
    shut the context down under a callback that is writing: :func:`catch_stop_signals` stops the loop instead."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    context = rclpy.context.Context()
    rclpy.init(args=[name, *getattr(args, "ros_args", [])], context=context,
               signal_handler_options=SignalHandlerOptions.NO)
    return context
