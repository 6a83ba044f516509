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
``silpose play``: publish a rosbag2 with its original timing and /clock, without the ros2 CLI.

Messages go out serialised, exactly as stored, with the recorded types. Timing follows the bag's
log time (receive time for ``ros2 bag record`` and ``silpose record``) scaled by ``--rate``. With
``--clock`` (on by default) ``/clock`` carries the bag's log time, published at ``--clock-rate`` Hz
and once right before every message, so nodes with ``use_sim_time:=true`` see each message at the
time it was recorded.

Publishers are reliable and volatile with a deep queue: reliable-volatile matches reliable and
best-effort subscribers alike, and volatile keeps late joiners from getting a burst of stale
frames. Playback ends after the last message (or loops with ``--loop``); Ctrl-C / SIGTERM stop it
cleanly.

Before it exits, the player waits (``--wait-for-all-acked``, default 10 s) until every reliable
subscriber has acknowledged every message. Without the wait the last frames of a recording can be
lost: a full-size image is sent in fragments, a lost fragment is repaired only after the next Fast
DDS heartbeat (seconds apart), and a publisher that is gone repairs nothing. Topics still
unacknowledged at the deadline are named in a warning and in the summary (``unacknowledged``; None
with ``--wait-for-all-acked 0``, which neither waits nor checks).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from silpose_ros.bag import BagError, BagReader, open_reader
from silpose_ros.bag import cli as bag_cli
from silpose_ros.core.stamps import from_ns


MAX_ACK_WAIT_S = 3600.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('bag', help='rosbag2 directory or .db3/.mcap file')
    parser.add_argument(
        '--rate', type=float, default=1.0, help='playback speed factor (default 1.0)'
    )
    clock = parser.add_mutually_exclusive_group()
    clock.add_argument(
        '--clock',
        dest='clock',
        action='store_true',
        default=True,
        help="publish /clock from the bag's time (default)",
    )
    clock.add_argument(
        '--no-clock', dest='clock', action='store_false', help='do not publish /clock'
    )
    parser.add_argument(
        '--clock-rate',
        type=float,
        default=100.0,
        metavar='HZ',
        help='/clock publishing frequency between messages (default 100)',
    )
    parser.add_argument(
        '--topics', nargs='+', metavar='TOPIC', default=None, help='play only these topics'
    )
    parser.add_argument('--loop', action='store_true', help='start over after the last message')
    parser.add_argument(
        '--start-offset',
        type=float,
        default=0.0,
        metavar='S',
        help='skip the first S seconds of the recording',
    )
    parser.add_argument(
        '--delay',
        type=float,
        default=0.0,
        metavar='S',
        help='wait S seconds after creating the publishers (for discovery)',
    )
    parser.add_argument(
        '--wait-for-subscribers',
        type=float,
        default=0.0,
        metavar='S',
        help='wait up to S seconds until every topic has a subscriber',
    )
    parser.add_argument(
        '--qos-depth', type=int, default=100, metavar='N', help='publisher queue depth'
    )
    parser.add_argument(
        '--wait-for-all-acked',
        type=float,
        default=10.0,
        metavar='S',
        help='at the end, wait up to S seconds until reliable subscribers acknowledged every '
        'message, so the last frames are not lost (default 10; 0: do not wait or check)',
    )
    parser.add_argument('--json', action='store_true', help='print the summary as JSON')


def _validate(args) -> str | None:
    if not args.rate > 0:
        return f'--rate must be > 0, got {args.rate}'
    if not args.clock_rate > 0:
        return f'--clock-rate must be > 0, got {args.clock_rate}'
    for name in ('start_offset', 'delay', 'wait_for_subscribers'):
        if not getattr(args, name) >= 0:
            return f'--{name.replace("_", "-")} must be >= 0, got {getattr(args, name)}'
    if not 0 <= args.wait_for_all_acked <= MAX_ACK_WAIT_S:
        return (
            f'--wait-for-all-acked must be 0 .. {MAX_ACK_WAIT_S:g} s, '
            f'got {args.wait_for_all_acked}'
        )
    if args.qos_depth < 1:
        return f'--qos-depth must be >= 1, got {args.qos_depth}'
    return None


def run(args) -> int:
    problem = _validate(args)
    if problem:
        print(f'silpose play: {problem}', file=sys.stderr)
        return 2
    try:
        reader = open_reader(args.bag)
    except (BagError, FileNotFoundError) as err:
        print(f'silpose play: {err}', file=sys.stderr)
        return 1
    with reader:
        for w in reader.warnings:
            print(f'silpose play: warning: {w}', file=sys.stderr)
        try:
            topics = reader.resolve_topics(args.topics)
        except BagError as err:
            print(f'silpose play: {err}', file=sys.stderr)
            return 1
        return _play(args, reader, topics)


def _play(args, reader: BagReader, topics: list[str]) -> int:
    import rclpy
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    stop, restore_signals = bag_cli.catch_stop_signals()
    context = bag_cli.init_context('silpose_play', args)
    node = rclpy.create_node('silpose_player', context=context)
    log = node.get_logger()
    qos = QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=args.qos_depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )
    infos = reader.topics
    pubs, skipped = {}, {}
    for name in topics:
        msgtype = infos[name].msgtype
        try:
            pubs[name] = node.create_publisher(bag_cli.msg_class(msgtype), name, qos)
        except (ImportError, AttributeError, ValueError) as err:
            skipped[name] = f'{msgtype} not importable ({err})'
            log.error(f'not playing {name}: {skipped[name]}')
    clock_pub = None
    if args.clock:
        from rosgraph_msgs.msg import Clock

        clock_pub = node.create_publisher(Clock, '/clock', qos)
        clock_msg = Clock()

    def publish_clock(t_ns: int):
        if clock_pub is not None:
            clock_msg.clock.sec, clock_msg.clock.nanosec = from_ns(t_ns)
            clock_pub.publish(clock_msg)

    sent = dict.fromkeys(pubs, 0)
    clocks = 0
    t_start = time.monotonic()
    try:
        if args.wait_for_subscribers > 0:
            deadline = time.monotonic() + args.wait_for_subscribers
            while not stop.is_set() and time.monotonic() < deadline:
                if all(p.get_subscription_count() > 0 for p in pubs.values()):
                    break
                time.sleep(0.02)
            else:
                lonely = [n for n, p in pubs.items() if p.get_subscription_count() == 0]
                if lonely:
                    log.warning(
                        f'no subscribers after {args.wait_for_subscribers} s on: '
                        f'{", ".join(lonely)}'
                    )
        if args.delay > 0:
            stop.wait(args.delay)
        begin = reader.start_ns + int(round(args.start_offset * 1e9))
        clock_period = 1.0 / args.clock_rate
        while not stop.is_set():
            wall0 = time.monotonic()
            bag0 = begin
            publish_clock(bag0)
            clocks += 1
            next_clock = wall0 + clock_period
            for m in reader.messages(list(pubs), start_ns=begin):
                target = wall0 + (m.log_time_ns - bag0) / args.rate * 1e-9
                while not stop.is_set():
                    now = time.monotonic()
                    if now >= target:
                        break
                    if clock_pub is not None and now >= next_clock:
                        publish_clock(bag0 + int((now - wall0) * args.rate * 1e9))
                        clocks += 1
                        next_clock += clock_period * max(
                            1, int((now - next_clock) / clock_period) + 1
                        )
                    wake = min(target, next_clock) if clock_pub is not None else target
                    time.sleep(max(0.0, min(wake - time.monotonic(), 0.05)))
                if stop.is_set():
                    break
                publish_clock(m.log_time_ns)
                clocks += clock_pub is not None
                pubs[m.topic].publish(m.data)
                sent[m.topic] += 1
            if not args.loop or not any(sent.values()):
                break
        unacked = _wait_for_acks(pubs, args.wait_for_all_acked, stop)
        if unacked:
            log.warning(
                f'not acknowledged by every subscriber within --wait-for-all-acked '
                f'{args.wait_for_all_acked:g} s, the last messages may be lost on: '
                f'{", ".join(unacked)}'
            )
    except BagError as err:
        log.error(str(err))
        return 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        restore_signals()
    summary = {
        'bag': str(reader.path),
        'seconds': round(time.monotonic() - t_start, 3),
        'rate': args.rate,
        'published': sent,
        'clock_messages': clocks if args.clock else 0,
        'not_played': skipped,
        'unacknowledged': unacked,
        'interrupted': stop.is_set(),
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(
            f'played {sum(sent.values())} messages from {summary["bag"]} in {summary["seconds"]} s'
            + (f', {clocks} /clock' if args.clock else '')
        )
    return 0 if not skipped else 1


def _wait_for_acks(pubs: dict, budget_s: float, stop) -> list[str] | None:
    """
    Wait, within one shared budget, until every publisher's messages are acknowledged.

    Returns the topics that are not, or None when not asked to wait (budget 0). Ctrl-C ends the
    wait within 0.1 s.
    """
    from rclpy.duration import Duration

    if budget_s <= 0:
        return None
    deadline = time.monotonic() + budget_s
    pending = dict(pubs)
    while pending and not stop.is_set() and time.monotonic() < deadline:
        slice_s = min(0.1, max(0.0, deadline - time.monotonic()))
        for name in list(pending):
            if pending[name].wait_for_all_acked(
                Duration(nanoseconds=int(slice_s * 1e9 / len(pending)))
            ):
                del pending[name]
    return list(pending)


def main(argv=None) -> int:
    from silpose_ros.cli import standalone

    return standalone('silpose play', __doc__, add_arguments, run, argv)


if __name__ == '__main__':
    sys.exit(main())
