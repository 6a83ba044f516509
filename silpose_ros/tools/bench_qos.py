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
``silpose bench --qos``: how many camera images each QoS pairing loses, on this host.

A publisher process stands in for four camera drivers: 640x480 bgr8 images on
``/<camera>/image_raw`` at ``--qos-rate`` Hz for ``--qos-seconds``, offered best effort or
reliable. A subscriber process takes them as camera_sync does (one subscription per camera, a
callback that copies the image, and worker threads that keep both cores busy like the silhouette
and pose stages do) with each subscription QoS under test. Every pairing runs twice: over Fast
DDS's default transports (shared memory between processes of one host) and over UDPv4 only
(``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``), the path data takes between hosts, here over loopback.
A pairing DDS refuses (a reliable subscription to a best-effort publisher) is reported as
incompatible, with what it received (nothing). The table gives images received / sent per
camera; loss is what the default image QoS must keep low.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time

from silpose_ros.ros.security import keep_discovery_local

QOS_DOMAIN_ID = '64'
CAMERAS = ('cam_front_left', 'cam_front_right', 'cam_back_left', 'cam_back_right')
PUBLISHERS = ('best_effort', 'reliable')
# (name, reliability, depth): sensor data (camera_sync's default until now) and reliable ones
SUBSCRIPTIONS = (('best_effort/5', 'best_effort', 5), ('reliable/1', 'reliable', 1),
                 ('reliable/10', 'reliable', 10))
TRANSPORTS = ('default', 'UDPv4')


def add_arguments(parser):
    g = parser.add_argument_group('image QoS (--qos)')
    g.add_argument('--qos-rate', type=float, default=30.0,
                   help='--qos: image sets per second (default 30)')
    g.add_argument('--qos-seconds', type=float, default=8.0,
                   help='--qos: seconds each pairing publishes (default 8)')
    g.add_argument('--qos-load', type=int, default=2,
                   help='--qos: busy worker threads in the subscriber (default 2: both cores)')


def _profile(reliability: str, depth: int):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth, durability=DurabilityPolicy.VOLATILE,
        reliability=(ReliabilityPolicy.RELIABLE if reliability == 'reliable'
                     else ReliabilityPolicy.BEST_EFFORT))


def _publish(reliability: str, rate: float, seconds: float) -> None:
    """Run the stand-in drivers (a child process): publish, then print how many were sent."""
    import numpy as np
    import rclpy
    from sensor_msgs.msg import Image

    rclpy.init()
    node = rclpy.create_node('qos_bench_drivers')
    pubs = [node.create_publisher(Image, f'/{c}/image_raw', _profile(reliability, 10))
            for c in CAMERAS]
    img = np.random.default_rng(0).integers(0, 255, (480, 640, 3), np.uint8)
    msg = Image(height=480, width=640, encoding='bgr8', step=640 * 3, data=img.tobytes())
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline and not all(p.get_subscription_count() for p in pubs):
        time.sleep(0.05)
    time.sleep(1.0)  # discovery settles on both sides
    sent, t0 = 0, time.monotonic()
    while time.monotonic() - t0 < seconds:
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(sent * 1e9 // rate), 10**9)
        for p in pubs:
            p.publish(msg)
        sent += 1
        time.sleep(max(0.0, t0 + sent / rate - time.monotonic()))
    time.sleep(2.0)  # let a reliable writer repair what it can
    print(json.dumps({'sent': sent}), flush=True)
    node.destroy_node()
    rclpy.shutdown()


def _subscribe(reliability: str, depth: int, load: int, seconds: float) -> dict:
    """Count what each camera subscription receives while ``load`` threads keep the cores busy."""
    import numpy as np
    import rclpy
    from rclpy.executors import MultiThreadedExecutor
    from sensor_msgs.msg import Image

    rclpy.init()
    node = rclpy.create_node('qos_bench_camera_sync')
    got = dict.fromkeys(CAMERAS, 0)
    incompatible = dict.fromkeys(CAMERAS, 0)

    def on_image(cam, msg):
        np.frombuffer(msg.data, np.uint8).reshape(480, 640, 3).copy()
        got[cam] += 1

    def on_incompatible(cam, _event):
        incompatible[cam] += 1

    from rclpy.event_handler import SubscriptionEventCallbacks

    for c in CAMERAS:
        node.create_subscription(
            Image, f'/{c}/image_raw', lambda m, c=c: on_image(c, m), _profile(reliability, depth),
            event_callbacks=SubscriptionEventCallbacks(
                incompatible_qos=lambda e, c=c: on_incompatible(c, e)))
    stop = threading.Event()

    def burn():  # the silhouette and pose stages: numpy work that releases the GIL in bursts
        a = np.random.default_rng(1).random((256, 256))
        while not stop.is_set():
            a = np.sqrt(a @ a.T / 256.0)

    workers = [threading.Thread(target=burn, daemon=True) for _ in range(load)]
    for w in workers:
        w.start()
    ex = MultiThreadedExecutor(num_threads=4)
    ex.add_node(node)
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        ex.spin_once(timeout_sec=0.05)
    stop.set()
    node.destroy_node()
    rclpy.shutdown()
    return {'received': got, 'incompatible_events': sum(incompatible.values())}


def _pairing(pub: str, sub: tuple, transport: str, args) -> dict:
    env = dict(os.environ)
    if transport != 'default':
        env['FASTDDS_BUILTIN_TRANSPORTS'] = transport
    code = (f'from silpose_ros.tools.bench_qos import _publish; '
            f'_publish({pub!r}, {args.qos_rate!r}, {args.qos_seconds!r})')
    proc = subprocess.Popen([sys.executable, '-c', code], env=env, stdout=subprocess.PIPE,
                            text=True)
    sub_code = (f'import json; from silpose_ros.tools.bench_qos import _subscribe; '
                f'print(json.dumps(_subscribe({sub[1]!r}, {sub[2]!r}, {args.qos_load!r}, '
                f'{args.qos_seconds + 8.0!r})))')
    res = subprocess.run([sys.executable, '-c', sub_code], env=env, capture_output=True,
                         text=True, timeout=args.qos_seconds + 90)
    out = proc.communicate(timeout=60)[0]
    sent = json.loads(out.strip().splitlines()[-1])['sent'] if out.strip() else 0
    got = json.loads(res.stdout.strip().splitlines()[-1]) if res.stdout.strip() else {}
    received = got.get('received', {})
    total = sum(received.values())
    return {
        'publisher': pub, 'subscription': sub[0], 'transport': transport, 'sent_per_camera': sent,
        'received': received,
        'loss': (1.0 - total / (sent * len(CAMERAS))) if sent else None,
        'incompatible': bool(got.get('incompatible_events')),
        'error': None if res.returncode == 0 else res.stderr.strip().splitlines()[-1:],
    }


def run(args) -> int:
    keep_discovery_local(QOS_DOMAIN_ID)
    rows = []
    print(f'4 x 640x480 bgr8 at {args.qos_rate:g} Hz for {args.qos_seconds:g} s per pairing, '
          f'{args.qos_load} busy threads in the subscriber')
    print(f'{"transport":9} {"publisher":11} {"subscription":13} {"sent":>5} '
          f'{"received per camera":>22} {"loss":>6}')
    for transport in TRANSPORTS:
        for pub in PUBLISHERS:
            for sub in SUBSCRIPTIONS:
                r = _pairing(pub, sub, transport, args)
                rows.append(r)
                rec = '/'.join(str(v) for v in r['received'].values()) or '-'
                loss = ('incompatible' if r['incompatible'] and not any(r['received'].values())
                        else f'{100 * r["loss"]:5.1f}%' if r['loss'] is not None else 'n/a')
                print(f'{transport:9} {pub:11} {sub[0]:13} {r["sent_per_camera"]:5d} '
                      f'{rec:>22} {loss:>6}', flush=True)
    if args.json:
        with open(args.json, 'w') as f:
            json.dump({'rate_hz': args.qos_rate, 'seconds': args.qos_seconds,
                       'load_threads': args.qos_load, 'pairings': rows}, f, indent=2)
    return 0
