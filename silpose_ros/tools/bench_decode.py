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
What decoding four 640x480 JPEG streams costs per set (``image_transport: compressed``).

``python -m silpose_ros.tools.bench_decode [--sets 200] [--cameras 4]``: encodes a textured
640x480 RGB frame at JPEG quality 90, then decodes one per camera per set with
:func:`silpose_ros.core.images.decode_compressed` (what camera_sync's worker does), one after the
other and on a pool of ``--cameras`` threads as camera_sync's ``workers`` do; prints ms per set.
"""

from __future__ import annotations

import argparse
from concurrent.futures import ThreadPoolExecutor
import time

import cv2
import numpy as np
from silpose_ros.core.images import decode_compressed


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--sets', type=int, default=200)
    ap.add_argument('--cameras', type=int, default=4)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    yy, xx = np.mgrid[0:480, 0:640]
    base = np.stack([60 + 120 * xx / 640, 80 + 80 * yy / 480, 120 + 0 * xx], -1)
    frame = np.clip(base + rng.normal(0, 8, base.shape), 0, 255).astype(np.uint8)
    ok, jpg = cv2.imencode('.jpg', frame[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, 90])
    data = [jpg.reshape(-1).copy() for _ in range(args.cameras)]
    fmt = 'rgb8; jpeg compressed bgr8'
    decode = lambda d: decode_compressed(fmt, d)  # noqa: E731
    for d in data:
        decode(d)
    t0 = time.perf_counter()
    for _ in range(args.sets):
        for d in data:
            decode(d)
    serial = (time.perf_counter() - t0) / args.sets
    with ThreadPoolExecutor(args.cameras) as pool:
        list(pool.map(decode, data))
        t0 = time.perf_counter()
        for _ in range(args.sets):
            list(pool.map(decode, data))
        pooled = (time.perf_counter() - t0) / args.sets
    print(f'{args.cameras} x 640x480 JPEG (q90, {jpg.size / 1024:.0f} KiB each), '
          f'{args.sets} sets: {1e3 * serial:.2f} ms per set one after the other, '
          f'{1e3 * pooled:.2f} ms per set on {args.cameras} threads')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
