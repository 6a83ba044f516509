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
What the camera_sync and estimator nodes share.

The process entry point, parameter descriptors, QoS profiles, per-key throttled warnings and the
diagnostics status they publish.
"""

from __future__ import annotations

import faulthandler
import signal
import sys
import time
import traceback

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidHandle, ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    qos_profile_sensor_data,
    QoSProfile,
    ReliabilityPolicy,
)
from silpose_ros.ros.security import discovery_warning


HARDWARE_ID = 'silpose_ros'
# What a spin raises when Ctrl-C shuts the context down while the executor builds its wait set
# ("the given context is not valid"): a shutdown too, unless the context is still up.
RCLError = _rclpy.RCLError


def enable_stack_dumps() -> None:
    """
    ``kill -USR1 <pid>`` prints every thread's Python stack to stderr.

    The way to see where a node that stopped publishing is waiting, without stopping it.
    """
    if hasattr(signal, 'SIGUSR1'):
        faulthandler.register(signal.SIGUSR1, all_threads=True)


def run_node(node_class, node_name: str, args=None) -> int:
    """
    Return a node's ``main``: spin ``node_class()`` until Ctrl-C or shutdown.

    a bad configuration (ValueError, ParameterException: the message names the parameter) is logged
    as fatal and gives exit status 1.
    """
    enable_stack_dumps()
    rclpy.init(args=args)
    nodes = []

    def start():
        nodes.append(node_class())
        exposed = discovery_warning()
        if exposed:
            nodes[0].get_logger().warning(exposed)
        rclpy.spin(nodes[0])

    try:
        return spin_until_shutdown(start, node_name)
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()


def spin_until_shutdown(start, logger_name: str, prefix: str = '') -> int:
    """
    Run ``start`` (it makes the nodes and spins them) until Ctrl-C or shutdown; return the status.

    0 on a shutdown; a bad configuration (ValueError, ParameterException: the message names the
    parameter) is logged as fatal after ``prefix`` and gives 1. The caller destroys its nodes.
    """
    try:
        start()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        if rclpy.ok():
            raise
    except (ValueError, ParameterException) as exc:
        rclpy.logging.get_logger(logger_name).fatal(f'{prefix}{exc}')
        return 1
    return 0


def executor_race(exc: BaseException) -> bool:
    """
    Return whether ``exc`` is rclpy's race with an entity destroyed while the executor waits.

    A MultiThreadedExecutor walks its nodes' subscriptions in its own thread while callbacks run
    in others; one that destroys a subscription (``image_qos: auto`` replacing one) can make the
    walk raise InvalidHandle (ros2/rclpy#1206, #1142). Only that walk's frame counts: an
    InvalidHandle from a callback is a real error.
    """
    return isinstance(exc, InvalidHandle) and any(
        f.name == '_wait_for_ready_callbacks' for f in traceback.extract_tb(exc.__traceback__)
    )


def spin_once(executor, timeout_sec: float | None = None) -> bool:
    """Spin ``executor`` once; return True if it met :func:`executor_race` (nothing is lost)."""
    try:
        executor.spin_once(timeout_sec=timeout_sec)
    except InvalidHandle as exc:
        if not executor_race(exc):
            raise
        # The walk's generator is spent; the next spin makes a new wait set, in which whatever
        # was ready is ready again.
        return True
    return False


def spin(executor, running=None) -> int:
    """
    Spin ``executor`` as rclpy does, past :func:`executor_race`; return how many it met.

    Until its context shuts down, the executor is shut down, or ``running()`` turns False (then
    it is polled every 0.1 s).
    """
    races = 0
    timeout = None if running is None else 0.1
    # rclpy's own spin() loops on the same private flag: shutdown() sets it
    while executor.context.ok() and not getattr(executor, '_is_shutdown', False):
        if running is not None and not running():
            break
        races += spin_once(executor, timeout)
    return races


def descriptor(description, rng=None, read_only=False, type_=None) -> ParameterDescriptor:
    """
    Return a ParameterDescriptor.

    ``rng`` = (lo, hi) gives a floating-point range if either end is a float, else an integer
    range.
    """
    d = ParameterDescriptor(description=description, read_only=read_only)
    if type_ is not None:
        d.type = type_
    if rng is not None:
        lo, hi = rng
        if isinstance(lo, float) or isinstance(hi, float):
            d.floating_point_range = [
                FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)
            ]
        else:
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
    return d


# rclpy applies qos_overrides.* parameters by mutating the profile object it is given, so these
# return a fresh profile for every entity: passing the shared qos_profile_sensor_data would change
# it for the whole process.
def sensor_qos() -> QoSProfile:
    q = qos_profile_sensor_data
    return QoSProfile(
        history=q.history, depth=q.depth, reliability=q.reliability, durability=q.durability
    )


def reliable_qos(depth: int = 10) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


def policy_name(v) -> str:
    return getattr(v, 'name', str(v))


class ThrottledWarnings:
    """
    Mixin for a Node (which sets ``self._warned = {}``).

    :meth:`_warn_every` logs at most once per ``period`` seconds per key (topic, encoding, camera,
    kind of problem), not per call site as ``throttle_duration_sec`` does.
    """

    def _warn_every(self, key, period: float, text: str, level: str = 'warning') -> None:
        now = time.monotonic()
        last = self._warned.get(key)
        if last is not None and now - last < period:
            return
        self._warned[key] = now
        log_safely(self.get_logger(), level, text)


def log_safely(logger, level: str, text: str) -> None:
    """
    Log ``text`` at ``level`` ('info', 'warning' or 'error') and never raise.

    rclpy remembers the severity of each call site and raises ValueError when one site logs at
    another level, so each level has a call site of its own here. A worker that reports its own
    failure must not die of the report: a logging error goes to stderr instead.
    """
    try:
        if level == 'error':
            logger.error(text)
        elif level == 'info':
            logger.info(text)
        else:
            logger.warning(text)
    except Exception as exc:  # noqa: BLE001 - the report must never end the worker that makes it
        print(f'[{level}] {text} (rclpy logging failed: {exc})', file=sys.stderr, flush=True)


def diagnostic_status(level, name: str, message: str, values) -> DiagnosticStatus:
    """
    Return the nodes' /diagnostics entry.

    ``level`` an int (pipeline.health) or the message's byte constant; ``values``: (key, text)
    pairs.
    """
    # The level field is a byte: an int is accepted by the setter but serialised as garbage.
    if isinstance(level, int):
        level = bytes([level])
    return DiagnosticStatus(
        level=level,
        name=name,
        message=message,
        hardware_id=HARDWARE_ID,
        values=[KeyValue(key=k, value=v) for k, v in values],
    )


def health_timers(node, values: dict, on_diagnostics, on_watchdog) -> tuple:
    """
    Return a node's diagnostics and silence-watchdog timers, both on one steady clock.

    With ``use_sim_time`` and no ``/clock`` (or a paused bag) the ROS clock stands still; health
    must not. Periods: ``values['diagnostics_period']`` and ``min(1, silent_timeout / 2)`` s.
    """
    steady = Clock(clock_type=ClockType.STEADY_TIME)
    return (
        node.create_timer(values['diagnostics_period'], on_diagnostics, clock=steady),
        node.create_timer(min(1.0, values['silent_timeout'] / 2), on_watchdog, clock=steady),
    )


def diagnostic_array(statuses, stamp) -> DiagnosticArray:
    """
    ``statuses``: pipeline.health.Status records.

    (or DiagnosticStatus messages) -> one DiagnosticArray.
    """
    arr = DiagnosticArray(
        status=[
            s
            if isinstance(s, DiagnosticStatus)
            else diagnostic_status(s.level, s.name, s.message, s.values)
            for s in statuses
        ]
    )
    arr.header.stamp = stamp
    return arr


def qos_text(qos, with_history: bool = True) -> str:
    # Discovery does not carry a remote endpoint's history and depth, so they are left out for
    # publishers.
    text = f'reliability={policy_name(qos.reliability)}, durability={policy_name(qos.durability)}'
    return text + (
        f', history={policy_name(qos.history)}, depth={qos.depth}' if with_history else ''
    )


def qos_mismatch(offered, requested) -> str:
    """
    Why a publisher's offered QoS cannot reach a subscription.

    ('' if the usual policies are compatible).
    """
    why = []
    if (
        requested.reliability == ReliabilityPolicy.RELIABLE
        and offered.reliability == ReliabilityPolicy.BEST_EFFORT
    ):
        why.append(
            'the subscription asks RELIABLE but the publisher offers BEST_EFFORT (set '
            'qos_overrides.<topic>.subscription.reliability: best_effort)'
        )
    if (
        requested.durability == DurabilityPolicy.TRANSIENT_LOCAL
        and offered.durability == DurabilityPolicy.VOLATILE
    ):
        why.append('the subscription asks TRANSIENT_LOCAL but the publisher offers VOLATILE')
    return '; '.join(why)


def silent_topic_details(node, sub, msg_type: str) -> str:
    """
    Why a subscription hears nothing, from the graph.

    No publishers, or each publisher's QoS and type against the subscription's (a QoS mismatch
    silently delivers nothing).
    """
    infos = node.get_publishers_info_by_topic(sub.topic_name)
    if not infos:
        return f'{sub.topic_name}: no publishers'
    offers = []
    for info in infos:
        who = (info.node_namespace.rstrip('/') + '/' + info.node_name) if info.node_name else '?'
        why = qos_mismatch(info.qos_profile, sub.qos_profile)
        if info.topic_type != msg_type:
            why = (why + '; ' if why else '') + f'its type is {info.topic_type}'
        offers.append(
            f'{who} offers {qos_text(info.qos_profile, False)}'
            + (f' -> incompatible: {why}' if why else ' (compatible, not publishing yet?)')
        )
    return (
        f'{sub.topic_name}: {len(infos)} publisher(s), nothing arrived: {"; ".join(offers)}; '
        f'this subscription asks {qos_text(sub.qos_profile)}'
    )
