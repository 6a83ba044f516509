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
``silpose record``: record live topics into a rosbag2 without the ros2 CLI (pip installs).

Subscriptions are generic (``raw=True``): the serialised CDR is written exactly as received, so the
bag holds what was on the wire. Types come from the ROS graph; definitions and RIHS01 hashes from
the Jazzy typestore (or, for types it lacks, the hash the publisher announced and an empty
definition).

Log time (the bag timestamp, which ``play`` uses for timing and /clock) is the receive time on the
recorder's clock, as ``ros2 bag record`` does (``use_sim_time:=true`` makes it sim time).
``--log-time header`` uses the message's ``header.stamp`` instead, for messages that have one;
others fall back to the receive time.

Stops on Ctrl-C / SIGTERM, after ``--duration`` seconds or ``--max-messages`` messages, and always
closes the bag properly; a SIGKILL loses at most the last flush interval (see
``silpose_ros.bag.BagWriter``).
"""

from __future__ import annotations

import argparse
import json
import struct
import sys
import threading
import time

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from silpose_ros.bag import BagError, BagFullError, BagWriter, STORAGES
from silpose_ros.bag import cli as bag_cli
from silpose_ros.core.stamps import from_ns, NS_PER_S, to_ns


# The cameras of the default rig (test_bag_roundtrip holds the two equal); recorded unless --topics
# says otherwise.
CAMERA_NAMES = ('cam_front_left', 'cam_front_right', 'cam_back_right', 'cam_back_left')
DEFAULT_TOPICS = tuple(f'{c}/image_raw' for c in CAMERA_NAMES)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('output', help='bag directory to create')
    parser.add_argument(
        '--topics',
        nargs='+',
        metavar='TOPIC',
        default=None,
        help='topics to record (default: the four camera image topics '
        + ', '.join(DEFAULT_TOPICS)
        + ')',
    )
    parser.add_argument(
        '--all', action='store_true', help='record every topic that appears on the graph'
    )
    parser.add_argument('--storage', choices=STORAGES, default='sqlite3', help='storage format')
    parser.add_argument(
        '--duration',
        type=float,
        default=None,
        metavar='S',
        help='stop after S seconds (wall clock)',
    )
    parser.add_argument(
        '--max-messages',
        type=int,
        default=None,
        metavar='N',
        help='stop after N messages in total',
    )
    parser.add_argument(
        '--log-time',
        choices=('receive', 'header'),
        default='receive',
        help='bag timestamp: receive time (like ros2 bag record) or header.stamp',
    )
    parser.add_argument(
        '--flush-interval',
        type=float,
        default=1.0,
        metavar='S',
        help='seconds between flushes to disk: the most a crash can lose',
    )
    parser.add_argument(
        '--overwrite', action='store_true', help='replace an existing bag at OUTPUT'
    )
    parser.add_argument('--json', action='store_true', help='print the summary as JSON')


def _qos_time(duration) -> QosTime:
    ns = int(duration.nanoseconds)
    if ns <= 0 or ns >= 2**63 - 1:  # rclpy's Infinite; 0/0 is what rmw reads as "unset" (infinite)
        return QosTime(0, 0)
    return QosTime(*from_ns(ns))


def _to_bag_qos(profile) -> Qos:
    return Qos(
        QosHistory(int(profile.history)),
        int(profile.depth),
        QosReliability(int(profile.reliability)),
        QosDurability(int(profile.durability)),
        _qos_time(profile.deadline),
        _qos_time(profile.lifespan),
        QosLiveliness(int(profile.liveliness)),
        _qos_time(profile.liveliness_lease_duration),
        bool(profile.avoid_ros_namespace_conventions),
    )


def _header_stamp_ns(data: bytes) -> int | None:
    # CDR: 4-byte encapsulation header, then std_msgs/Header starts with stamp (int32 sec, uint32
    # nanosec).
    if len(data) < 12:
        return None
    little = data[1] == 1
    sec, nsec = struct.unpack_from('<iI' if little else '>iI', data, 4)
    if sec < 0 or nsec >= NS_PER_S:
        return None
    return to_ns(sec, nsec)


class Recorder:
    """Subscribes to the requested topics as they appear; writes what arrives to a BagWriter."""

    def __init__(
        self,
        node,
        writer: BagWriter,
        topics: list[str] | None,
        log_time: str = 'receive',
        max_messages: int | None = None,
    ):
        self.node = node
        self.writer = writer
        self.all = topics is None
        self.wanted = [] if topics is None else [node.resolve_topic_name(t) for t in topics]
        self.log_time = log_time
        self.max_messages = max_messages
        self.counts: dict[str, int] = {}
        self.types: dict[str, str] = {}
        self.subs = {}
        self.skipped: dict[str, str] = {}
        self.done = threading.Event()
        self.error: str | None = None  # why recording stopped early (a full disk)
        self._lock = threading.Lock()
        self._hinted = False
        self._started = time.monotonic()
        self.discover()
        # Fast at first so nothing early is missed, then relaxed; ros2 bag record polls the graph
        # the same way.
        self._timer = node.create_timer(0.1, self._poll)

    def _poll(self):
        self.discover()
        if not self._hinted and time.monotonic() - self._started > 5.0:
            self._hinted = True
            missing = [t for t in self.wanted if t not in self.subs and t not in self.skipped]
            if missing:
                self.node.get_logger().warning(f'waiting for publishers on: {", ".join(missing)}')
            for t, n in self.counts.items():
                if n == 0:
                    infos = self.node.get_publishers_info_by_topic(t)
                    self.node.get_logger().warning(
                        f'{t}: subscribed but nothing arrived; publishers offer '
                        + '; '.join(str(i.qos_profile) for i in infos)
                    )

    def discover(self):
        graph = dict(self.node.get_topic_names_and_types())
        names = list(graph) if self.all else self.wanted
        for name in names:
            if name in self.subs or name in self.skipped or name not in graph:
                continue
            types = graph[name]
            msgtype = types[0]
            if len(types) > 1:
                self.node.get_logger().warning(
                    f'{name} has several types {types}; recording {msgtype}'
                )
            self._subscribe(name, msgtype)

    def _subscribe(self, name: str, msgtype: str):
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        try:
            cls = bag_cli.msg_class(msgtype)
        except (ImportError, AttributeError, ValueError) as err:
            self.skipped[name] = f'message package for {msgtype} not importable ({err})'
            self.node.get_logger().error(f'not recording {name}: {self.skipped[name]}')
            return
        infos = self.node.get_publishers_info_by_topic(name)
        profiles = [i.qos_profile for i in infos]
        reliable = bool(profiles) and all(
            p.reliability == ReliabilityPolicy.RELIABLE for p in profiles
        )
        latched = bool(profiles) and all(
            p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles
        )
        # Match what is offered: a reliable request would not match best-effort drivers;
        # transient-local only when every publisher latches, like ros2 bag record's QoS adaptation.
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=100,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )
        type_hash = next((str(i.topic_type_hash) for i in infos if str(i.topic_type_hash)), '')
        msgdef = None
        if msgtype not in self.writer.typestore.types:
            # no definition available without the package's .msg files; the hash still identifies
            # it
            msgdef = ''
            self.node.get_logger().warning(
                f'{name}: {msgtype} not in the Jazzy typestore; recording without '
                'a message definition'
            )
        try:
            self.writer.add_topic(
                name,
                msgtype,
                qos=[_to_bag_qos(p) for p in profiles] or None,
                msgdef=msgdef,
                type_hash=type_hash if msgdef is not None else None,
            )
        except BagError as err:
            self.skipped[name] = str(err)
            self.node.get_logger().error(f'not recording {name}: {err}')
            return
        self.counts[name] = 0
        self.types[name] = msgtype
        self.subs[name] = self.node.create_subscription(
            cls, name, lambda data, n=name: self._on_message(n, data), qos, raw=True
        )
        self.node.get_logger().info(
            f'recording {name} [{msgtype}] ({"reliable" if reliable else "best effort"})'
        )

    def _on_message(self, name: str, data: bytes):
        if self.done.is_set():
            return
        t = None
        if self.log_time == 'header':
            t = _header_stamp_ns(data)
        if t is None:
            t = self.node.get_clock().now().nanoseconds
        with self._lock:
            try:
                self.writer.write_raw(name, t, data)
            except BagFullError as err:  # the bag is closed readable; recording stops
                self.error = str(err)
                self.done.set()
                return
            self.counts[name] += 1
            if self.max_messages is not None and sum(self.counts.values()) >= self.max_messages:
                self.done.set()


def run(args) -> int:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    topics = None if args.all else list(args.topics or DEFAULT_TOPICS)
    try:
        writer = BagWriter(
            args.output,
            args.storage,
            overwrite=args.overwrite,
            flush_interval_s=args.flush_interval,
        )
    except BagError as err:
        print(f'silpose record: {err}', file=sys.stderr)
        return 1

    # Our own handlers, not rclpy's: rclpy's would shut the context down under the callback that is
    # writing.
    stop, restore_signals = bag_cli.catch_stop_signals()
    context = bag_cli.init_context('silpose_record', args)
    node = rclpy.create_node('silpose_recorder', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    rec = None
    t0 = time.monotonic()
    try:
        rec = Recorder(
            node, writer, topics, log_time=args.log_time, max_messages=args.max_messages
        )
        node.get_logger().info(f'writing {writer.path} ({args.storage}); Ctrl-C to stop')
        while not stop.is_set() and not rec.done.is_set() and context.ok():
            if args.duration is not None and time.monotonic() - t0 >= args.duration:
                break
            executor.spin_once(timeout_sec=0.05)
            try:
                writer.maybe_flush()  # also when idle, so metadata.yaml stays current
            except BagFullError as err:
                rec.error = str(err)
                break
    finally:
        if rec is not None:
            rec.done.set()
        writer.close()
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)
        restore_signals()
    summary = {
        'output': str(writer.path),
        'storage': args.storage,
        'seconds': round(time.monotonic() - t0, 3),
        'message_count': writer.message_count,
        'topics': {n: {'type': rec.types[n], 'count': c} for n, c in rec.counts.items()}
        if rec
        else {},
        'not_recorded': dict(rec.skipped) if rec else {},
        'error': rec.error if rec else None,
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(
            f'wrote {summary["message_count"]} messages in {summary["seconds"]} s to '
            f'{summary["output"]}'
        )
        for n, t in summary['topics'].items():
            print(f'  {n} [{t["type"]}]: {t["count"]}')
        for n, why in summary['not_recorded'].items():
            print(f'  not recorded {n}: {why}')
    if summary['error']:
        print(f'silpose record: recording stopped: {summary["error"]}', file=sys.stderr)
        return 4
    return 0


def main(argv=None) -> int:
    from silpose_ros.cli import standalone

    return standalone('silpose record', __doc__, add_arguments, run, argv)


if __name__ == '__main__':
    sys.exit(main())
