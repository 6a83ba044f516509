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
What the graph tests share outside fixtures (harness classes, subprocesses, test/bag).

a private DDS domain on loopback, an rclpy context spun by a background executor, and polling for a
condition (``wait_for``, also the conftest fixture of that name). Nothing here imports rclpy at
import time. Every test module keeps its own ROS_DOMAIN_ID, so modules run in parallel (or next to
other rigs on the machine) do not see each other's nodes.
"""

import contextlib
import os
import sys
import threading
import time


def domain(domain_id: str) -> str:
    """
    ``domain_id`` moved by ``SILPOSE_TEST_DOMAIN_OFFSET``.

    (default 0), so two checkouts can run the graph tests on one machine at once without their
    nodes meeting.
    """
    return str(int(domain_id) + int(os.environ.get('SILPOSE_TEST_DOMAIN_OFFSET', '0')))


def graph_env(domain_id: str) -> dict:
    """
    Return the environment of a private graph.

    Discovery on loopback only, in domain ``domain(domain_id)``.
    """
    return {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_DOMAIN_ID': domain(domain_id)}


@contextlib.contextmanager
def environment(values: dict):
    """
    Set these environment variables for the block.

    (and the processes it starts), then restore them.
    """
    saved = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def cli(*args) -> list[str]:
    """Return the command line of ``silpose ARGS`` with this interpreter (no PATH lookup)."""
    return [sys.executable, '-m', 'silpose_ros.cli', *args]


@contextlib.contextmanager
def probe_graph(name: str):
    """
    (node, executor, context).

    a probe node in a fresh context, spun by the test itself with spin_once.
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    context = rclpy.context.Context()
    rclpy.init(context=context)
    node = rclpy.create_node(name, context=context)
    ex = SingleThreadedExecutor(context=context)
    ex.add_node(node)
    try:
        yield node, ex, context
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


@contextlib.contextmanager
def spinning_context(num_threads: int = 4):
    """
    (context, executor).

    a fresh rclpy context whose MultiThreadedExecutor spins on a daemon thread
    (``ros.common.spin``, as silpose run's); nodes join with ``executor.add_node``. Shut down and
    joined afterwards.
    """
    import rclpy
    from rclpy.executors import MultiThreadedExecutor
    from silpose_ros.ros.common import spin

    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    exe = MultiThreadedExecutor(num_threads=num_threads, context=ctx)
    thread = threading.Thread(target=spin, args=(exe,), daemon=True)  # as silpose run
    thread.start()
    try:
        yield ctx, exe
    finally:
        exe.shutdown(timeout_sec=5.0)
        ctx.try_shutdown()
        thread.join(timeout=5.0)


def retire(exe, *nodes, settle: float = 0.5) -> None:
    """
    Take ``nodes`` off a spinning executor, then destroy them.

    A MultiThreadedExecutor may still run a callback of a node just removed (its wait set was
    made before); destroyed under it, the callback raises InvalidHandle on the executor's thread,
    and the module's spinning thread stops: every later test of the module then waited in vain.
    So the nodes are destroyed ``settle`` s after they were removed and the executor woken.
    """
    for n in nodes:
        exe.remove_node(n)
    exe.wake()
    time.sleep(settle)
    for n in nodes:
        n.destroy_node()


def wait_for(
    pred,
    timeout: float = 20.0,
    period: float = 0.02,
    *,
    spin=None,
    procs=(),
    what: str | None = None,
) -> bool:
    """
    Poll ``pred`` every ``period`` s until it is true or ``timeout`` s have passed.

    ``spin``: an executor to ``spin_once`` between polls (for a test that spins its own node)
    instead of sleeping. ``procs``: subprocesses that must keep running; one that exits fails the
    wait with its output. ``what``: a timeout raises AssertionError naming it; without it the
    result is pred's last value.
    """
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        for p in procs:
            if p.poll() is not None:
                out = p.communicate()[0] if p.stdout else ''
                raise AssertionError(
                    f'a subprocess exited ({p.returncode}) while waiting for '
                    f'{what or "a condition"}:\n{out or ""}'
                )
        if spin is not None:
            spin.spin_once(timeout_sec=period)
        else:
            time.sleep(period)
    if pred():
        return True
    if what is not None:
        raise AssertionError(f'timed out after {timeout} s waiting for {what}')
    return False
