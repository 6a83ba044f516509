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
The silhouette evaluator's numba kernels and the flat arrays they read.

The method, its approximation and its error are described in
:mod:`silpose_ros.core.evaluator`, which drives these kernels; compiled functions are cached
on disk (numba ``cache=True``).
"""

import math

from numba import njit, prange
import numpy as np
from silpose_ros.core.avatar import AvatarModel
from silpose_ros.core.cameras import Rig


# Metres. Parts with a sphere nearer than this to the camera plane are skipped in that camera (see
# the evaluator's module doc).
ZNEAR = 0.01

# No 'nnan'/'ninf': the kernels rely on comparisons behaving with large sentinels and skip
# degenerate parts by explicit tests, which those flags would let LLVM assume away.
_FM = {'nsz', 'arcp', 'contract', 'afn', 'reassoc'}
_BIG = 1e30
# Pixels. A disc reaching beyond this is treated like one behind the camera; only a sphere almost
# touching the camera plane, or a pose far outside any limit, gets there.
_FAR = 1e8

# No reference counting in the per-pose kernels, which only index arrays they are given (allocate
# nothing, keep nothing): with it each call and each inlined helper took and dropped a reference to
# every array it touched, 1.2-1.5x the time of a full evaluation (measured, 640x480 and 160x120).
_NO_RC = {'_nrt': False}

# Layout of the packed per-camera float row (see _camera_rows).
_CAM_R, _CAM_T, _CAM_FY, _CAM_CY, _CAM_CX, _CAM_A, _CAM_B, _CAM_C = 0, 9, 12, 13, 14, 15, 16, 17
_CAM_FLOATS = 18


# ----------------------------------------------------------------------------------------------
# kernels
@njit(cache=True, fastmath=_FM, nogil=True, inline='always')
def _fk_joint(q, j, jint, jflt, Rs, ps, Rd, pd):
    """
    Joint j's child link (j + 1) from its parent link: read in ``Rs, ps``, written to ``Rd, pd``.

    The one place this arithmetic is written: :func:`_fk` (``Rs is Rd``) and the incremental
    evaluator's forward kinematics of a subtree (the parent from the current pose) both inline it,
    so both give the same floats bit for bit.
    """
    pi = jint[j, 0]
    ci = j + 1
    o0, o1, o2 = jflt[j, 0], jflt[j, 1], jflt[j, 2]
    for r in range(3):
        pd[ci, r] = ps[pi, r] + (Rs[pi, r, 0] * o0 + Rs[pi, r, 1] * o1 + Rs[pi, r, 2] * o2)
    x, y, z = jflt[j, 3], jflt[j, 4], jflt[j, 5]
    if jint[j, 1] == 0:
        cs = math.cos(q[j])
        sn = math.sin(q[j])
        C = 1.0 - cs
        m00 = cs + x * x * C
        m01 = x * y * C - z * sn
        m02 = x * z * C + y * sn
        m10 = y * x * C + z * sn
        m11 = cs + y * y * C
        m12 = y * z * C - x * sn
        m20 = z * x * C - y * sn
        m21 = z * y * C + x * sn
        m22 = cs + z * z * C
        for r in range(3):
            a0, a1, a2 = Rs[pi, r, 0], Rs[pi, r, 1], Rs[pi, r, 2]
            Rd[ci, r, 0] = a0 * m00 + a1 * m10 + a2 * m20
            Rd[ci, r, 1] = a0 * m01 + a1 * m11 + a2 * m21
            Rd[ci, r, 2] = a0 * m02 + a1 * m12 + a2 * m22
    else:
        v = q[j]
        for r in range(3):
            Rd[ci, r, 0] = Rs[pi, r, 0]
            Rd[ci, r, 1] = Rs[pi, r, 1]
            Rd[ci, r, 2] = Rs[pi, r, 2]
            pd[ci, r] += (Rs[pi, r, 0] * x + Rs[pi, r, 1] * y + Rs[pi, r, 2] * z) * v


@njit(cache=True, fastmath=_FM, nogil=True, inline='always')
def _fk_part(k, plink, pflt, Rl, pl, cen):
    """Part k's two sphere centres into ``cen[k]`` from its link's pose (see :func:`_fk_joint`)."""
    li = plink[k]
    for e in range(2):
        a0, a1, a2 = pflt[k, 3 * e], pflt[k, 3 * e + 1], pflt[k, 3 * e + 2]
        for r in range(3):
            cen[k, e, r] = pl[li, r] + (Rl[li, r, 0] * a0 + Rl[li, r, 1] * a1 + Rl[li, r, 2] * a2)


@njit(cache=True, fastmath=_FM, nogil=True, **_NO_RC)
def _fk(q, jint, jflt, plink, pflt, Rl, pl, cen):
    """
    Forward kinematics of one pose into ``cen`` (P, 2, 3).

    Link 0 is the world; joint j's child is link j+1.

    ``jint[j] = (parent link, type)`` with type 0 revolute, 1 prismatic;
    ``jflt[j] = origin(3), axis(3)``; ``pflt[k] = a(3), b(3)`` in the frame of link ``plink[k]``.
    Mirrors AvatarModel.forward operation by operation so the two agree to rounding.
    """
    for r in range(3):
        pl[0, r] = 0.0
        for c in range(3):
            Rl[0, r, c] = 1.0 if r == c else 0.0
    for j in range(jint.shape[0]):
        _fk_joint(q, j, jint, jflt, Rl, pl, Rl, pl)
    for k in range(plink.shape[0]):
        _fk_part(k, plink, pflt, Rl, pl, cen)


@njit(cache=True, fastmath=_FM, nogil=True, inline='always')
def _part_rows(cen, rad, k, cam, W, H, fl, fr):
    """
    Covered columns of part ``k`` in one camera, row by row.

    Returns the rows (iy0, iy1) it may cover (iy0 > iy1: none, the part is skipped) and writes
    ``fl[i]``, ``fr[i]``, the first and last covered column of row iy0 + i as floats (fl > fr for
    a row it misses). The one rasterisation of a part: the full and the incremental evaluation
    both call it.
    """
    fy, cy, A, B, Cc = cam[_CAM_FY], cam[_CAM_CY], cam[_CAM_A], cam[_CAM_B], cam[_CAM_C]
    cx = cam[_CAM_CX]
    wmax = W - 1.0
    wf = W * 1.0
    # Project both spheres: X isotropic (fy-scaled) so discs stay discs; Y is the pixel row
    # coordinate.
    zs0 = (
        cam[6] * cen[k, 0, 0] + cam[7] * cen[k, 0, 1] + cam[8] * cen[k, 0, 2] + cam[_CAM_T + 2]
    )
    zs1 = (
        cam[6] * cen[k, 1, 0] + cam[7] * cen[k, 1, 1] + cam[8] * cen[k, 1, 2] + cam[_CAM_T + 2]
    )
    r1 = rad[k, 0]
    r2 = rad[k, 1]
    if zs0 - r1 < ZNEAR or zs1 - r2 < ZNEAR:
        return 0, -1
    xs0 = cam[0] * cen[k, 0, 0] + cam[1] * cen[k, 0, 1] + cam[2] * cen[k, 0, 2] + cam[_CAM_T]
    ys0 = (
        cam[3] * cen[k, 0, 0] + cam[4] * cen[k, 0, 1] + cam[5] * cen[k, 0, 2] + cam[_CAM_T + 1]
    )
    xs1 = cam[0] * cen[k, 1, 0] + cam[1] * cen[k, 1, 1] + cam[2] * cen[k, 1, 2] + cam[_CAM_T]
    ys1 = (
        cam[3] * cen[k, 1, 0] + cam[4] * cen[k, 1, 1] + cam[5] * cen[k, 1, 2] + cam[_CAM_T + 1]
    )
    iz0 = fy / zs0
    iz1 = fy / zs1
    X1 = xs0 * iz0 + cx
    Y1 = ys0 * iz0 + cy
    R1 = r1 * iz0
    X2 = xs1 * iz1 + cx
    Y2 = ys1 * iz1 + cy
    R2 = r2 * iz1
    ylo = min(Y1 - R1, Y2 - R2)
    yhi = max(Y1 + R1, Y2 + R2)
    xlo = min(X1 - R1, X2 - R2)
    xhi = max(X1 + R1, X2 + R2)
    # Written so that NaN fails it too: nothing non-finite or absurdly far reaches an int
    # conversion.
    if not (
        yhi >= 0.0
        and ylo <= H - 1.0
        and ylo > -_FAR
        and yhi < _FAR
        and xlo > -_FAR
        and xhi < _FAR
    ):
        return 0, -1
    bmin = min(B * ylo, B * yhi)
    bmax = max(B * ylo, B * yhi)
    if A * xhi + bmax + Cc < 0.0 or A * xlo + bmin + Cc > wmax:
        return 0, -1
    iy0 = int(math.ceil(max(ylo, 0.0)))
    iy1 = int(math.floor(min(yhi, H - 1.0)))
    if iy0 > iy1:
        return 0, -1

    dx = X2 - X1
    dy = Y2 - Y1
    d2 = dx * dx + dy * dy
    dr = R1 - R2
    # Tangent segments: y-range [sa, sb] (empty when sa > sb), x(y) = sx + y * sm.
    sa1, sb1, sx1, sm1 = 1.0, 0.0, 0.0, 0.0
    sa2, sb2, sx2, sm2 = 1.0, 0.0, 0.0, 0.0
    if d2 <= dr * dr:
        # One disc contains the other: the bigger one is the outline. Use it as both discs.
        if R2 > R1:
            X1, Y1, R1 = X2, Y2, R2
        else:
            X2, Y2, R2 = X1, Y1, R1
    else:
        d = math.sqrt(d2)
        ex = dx / d
        ey = dy / d
        s = dr / d
        ct = math.sqrt(max(1.0 - s * s, 0.0))
        # m = s e +- ct n, n = (-ey, ex); tangent points c_i + R_i m.
        mx = s * ex - ct * ey
        my = s * ey + ct * ex
        ax, ay, bx, by = X1 + R1 * mx, Y1 + R1 * my, X2 + R2 * mx, Y2 + R2 * my
        if abs(by - ay) > 1e-12:
            sm1 = (bx - ax) / (by - ay)
            sx1 = ax - ay * sm1
            sa1, sb1 = min(ay, by), max(ay, by)
        mx = s * ex + ct * ey
        my = s * ey - ct * ex
        ax, ay, bx, by = X1 + R1 * mx, Y1 + R1 * my, X2 + R2 * mx, Y2 + R2 * my
        if abs(by - ay) > 1e-12:
            sm2 = (bx - ax) / (by - ay)
            sx2 = ax - ay * sm2
            sa2, sb2 = min(ay, by), max(ay, by)
    R1s = R1 * R1
    R2s = R2 * R2
    # No branches in this pass, so LLVM vectorises it (sqrt included); the callers then insert
    # the non-empty intervals in a scalar pass.
    nrow = iy1 - iy0 + 1
    for i in range(nrow):
        y = float(iy0 + i)
        t = y - Y1
        h2 = R1s - t * t
        h = math.sqrt(max(h2, 0.0))
        ok = h2 >= 0.0
        lo = X1 - h if ok else _BIG
        hi = X1 + h if ok else -_BIG
        t = y - Y2
        h2 = R2s - t * t
        h = math.sqrt(max(h2, 0.0))
        ok = h2 >= 0.0
        lo = min(lo, X2 - h if ok else _BIG)
        hi = max(hi, X2 + h if ok else -_BIG)
        x = sx1 + y * sm1
        ok = (y >= sa1) & (y <= sb1)
        lo = min(lo, x if ok else _BIG)
        hi = max(hi, x if ok else -_BIG)
        x = sx2 + y * sm2
        ok = (y >= sa2) & (y <= sb2)
        lo = min(lo, x if ok else _BIG)
        hi = max(hi, x if ok else -_BIG)
        # Clamped to [-1, W] before rounding: a row the part misses by rounding (lo, hi still
        # at the sentinels) comes out as the empty interval [W, -1], and no float beyond int
        # range is ever converted.
        fl[i] = np.ceil(min(max(A * lo + B * y + Cc, 0.0), wf))
        fr[i] = np.floor(max(min(A * hi + B * y + Cc, wmax), -1.0))
    return iy0, iy1


@njit(cache=True, nogil=True, inline='always')
def insert_sorted(rows, y, key):
    """Insert ``key`` into row ``y``'s sorted list (``rows[y, 0]`` its length, then the keys)."""
    n = rows[y, 0]
    j = n + 1
    while j > 1 and rows[y, j - 1] > key:
        rows[y, j] = rows[y, j - 1]
        j -= 1
    rows[y, j] = key
    rows[y, 0] = n + 1


@njit(cache=True, fastmath=_FM, nogil=True, **_NO_RC)
def _camera_rows(cen, rad, cam, W, H, buf, fl, fr):
    """
    Covered column intervals of every part in one camera, inserted into the row lists of ``buf``.

    ``buf[y, 0]`` is the number of intervals in row y and ``buf[y, 1:n + 1]`` the intervals, each
    packed as ``start << 32 | end`` (inclusive columns) and kept sorted, so a row is one cache line
    and one compare orders two intervals. Returns the (first, last) row touched, first > last if
    none.
    """
    ylo_all = H
    yhi_all = -1
    for k in range(cen.shape[0]):
        iy0, iy1 = _part_rows(cen, rad, k, cam, W, H, fl, fr)
        if iy0 > iy1:
            continue
        nrow = iy1 - iy0 + 1
        for i in range(nrow):
            if fl[i] > fr[i]:
                continue
            cl = int(fl[i])
            cr = int(fr[i])
            iy = iy0 + i
            insert_sorted(buf, iy, (cl << 32) | cr)
        ylo_all = min(ylo_all, iy0)
        yhi_all = max(yhi_all, iy1)
    return ylo_all, yhi_all


@njit(cache=True, fastmath=_FM, nogil=True, **_NO_RC)
def _row_counts(pref, iy, keys, ky, j0, j1):
    """
    Return (covered pixels, covered observed pixels) of image row ``iy``.

    Its intervals are ``keys[ky, j0:j1]``, packed and sorted by start; ``pref[iy]`` holds the row's
    prefix sums of the observed mask. Indices, not row views: with views made in the row loop the
    full evaluation measured up to 2x slower at 640x480.
    """
    if j1 <= j0:
        return 0, 0
    ns = 0
    nrs = 0
    k = keys[ky, j0]
    s = k >> 32
    e = k & 0xFFFFFFFF
    for j in range(j0 + 1, j1):
        k = keys[ky, j]
        a = k >> 32
        b = k & 0xFFFFFFFF
        if a <= e + 1:
            if b > e:
                e = b
        else:
            ns += e - s + 1
            nrs += pref[iy, e + 1] - pref[iy, s]
            s = a
            e = b
    ns += e - s + 1
    nrs += pref[iy, e + 1] - pref[iy, s]
    return ns, nrs


@njit(cache=True, fastmath=_FM, nogil=True, **_NO_RC)
def _count_rows(pref, y0, y1, buf):
    """
    Merge each row's sorted intervals.

    Return (|s|, |r AND s|) and clear the row lists for the next camera.
    """
    ns = 0
    nrs = 0
    for iy in range(y0, y1 + 1):
        n = buf[iy, 0]
        if n == 0:
            continue
        a, b = _row_counts(pref, iy, buf, iy, 1, n + 1)
        ns += a
        nrs += b
        buf[iy, 0] = 0
    return ns, nrs


@njit(cache=True, nogil=True)
def kernel_scratch(jint, plink, hmax):
    """
    Working memory of the per-pose kernels, one set per thread.

    Link rotations and positions, sphere centres, and per image row the span list (count, then
    packed (left, right) keys) with the spans' edges.
    """
    nlinks = jint.shape[0] + 1
    nparts = plink.shape[0]
    Rl = np.empty((nlinks, 3, 3))
    pl = np.empty((nlinks, 3))
    cen = np.empty((nparts, 2, 3))
    buf = np.zeros((hmax, nparts + 1), dtype=np.int64)
    fl = np.empty(hmax)
    fr = np.empty(hmax)
    return Rl, pl, cen, buf, fl, fr


@njit(cache=True, fastmath=_FM, nogil=True, inline='always')
def pooled_residual(nr, ns, nrs):
    """Return ``|r XOR s| / |r OR s|`` from the counts |r|, |s|, |r AND s| (0 if no pixel)."""
    union = nr + ns - nrs
    return (union - nrs) / union if union > 0 else 0.0


@njit(cache=True, fastmath=_FM, nogil=True, **_NO_RC)
def residual_kernel(
    q, jint, jflt, plink, pflt, rad, cams, dims, pref, nr, Rl, pl, cen, buf, fl, fr
):
    """
    Return the silhouette residual.

    (1 - IoU pooled over the cameras) of one pose ``q`` against the observation (``pref`` row
    prefix sums, ``nr`` observed pixels), in the scratch memory of :func:`kernel_scratch`. The one
    per-pose energy: the evaluator's batches and the compiled annealing chains (anneal_kernel) both
    call it.
    """
    _fk(q, jint, jflt, plink, pflt, Rl, pl, cen)
    ns = 0
    nrs = 0
    for c in range(cams.shape[0]):
        y0, y1 = _camera_rows(cen, rad, cams[c], dims[c, 0], dims[c, 1], buf, fl, fr)
        a, b = _count_rows(pref[c], y0, y1, buf)
        ns += a
        nrs += b
    return pooled_residual(nr, ns, nrs)


@njit(cache=True, fastmath=_FM, nogil=True)
def _eval_range(Q, lo, hi, jint, jflt, plink, pflt, rad, cams, dims, pref, nr, out):
    """
    Residuals of poses Q[lo:hi] into out[lo:hi], with scratch memory of its own.

    (one call per thread).

    Returns how many poses were not finite (their residual is NaN); checking here is cheaper than a
    numpy pass in the caller, which matters for the annealer's small batches.
    """
    Rl, pl, cen, buf, fl, fr = kernel_scratch(jint, plink, pref.shape[1])
    bad = 0
    for i in range(lo, hi):
        finite = True
        for j in range(Q.shape[1]):
            finite &= math.isfinite(Q[i, j])
        if not finite:
            out[i] = np.nan
            bad += 1
            continue
        out[i] = residual_kernel(
            Q[i], jint, jflt, plink, pflt, rad, cams, dims, pref, nr, Rl, pl, cen, buf, fl, fr
        )
    return bad


@njit(cache=True, nogil=True)
def _evaluate_serial(Q, jint, jflt, plink, pflt, rad, cams, dims, pref, nr, out):
    return _eval_range(Q, 0, Q.shape[0], jint, jflt, plink, pflt, rad, cams, dims, pref, nr, out)


@njit(cache=True, parallel=True, nogil=True)
def _evaluate_parallel(Q, jint, jflt, plink, pflt, rad, cams, dims, pref, nr, out, nchunks):
    n = Q.shape[0]
    bad = 0
    for c in prange(nchunks):
        bad += _eval_range(
            Q,
            c * n // nchunks,
            (c + 1) * n // nchunks,
            jint,
            jflt,
            plink,
            pflt,
            rad,
            cams,
            dims,
            pref,
            nr,
            out,
        )
    return bad


@njit(cache=True, nogil=True)
def _paint(q, jint, jflt, plink, pflt, rad, cams, dims, masks):
    """
    Paint the evaluator's coverage of one pose as masks (C, Hmax, Wmax) uint8.

    The same rows as in evaluation.
    """
    Rl, pl, cen, buf, fl, fr = kernel_scratch(jint, plink, masks.shape[1])
    _fk(q, jint, jflt, plink, pflt, Rl, pl, cen)
    for c in range(cams.shape[0]):
        y0, y1 = _camera_rows(cen, rad, cams[c], dims[c, 0], dims[c, 1], buf, fl, fr)
        for iy in range(y0, y1 + 1):
            for j in range(1, buf[iy, 0] + 1):
                for x in range(buf[iy, j] >> 32, (buf[iy, j] & 0xFFFFFFFF) + 1):
                    masks[c, iy, x] = 1
            buf[iy, 0] = 0


@njit(cache=True, nogil=True)
def _fk_batch(Q, jint, jflt, plink, pflt, out):
    nlinks = jint.shape[0] + 1
    Rl = np.empty((nlinks, 3, 3))
    pl = np.empty((nlinks, 3))
    for i in range(Q.shape[0]):
        _fk(Q[i], jint, jflt, plink, pflt, Rl, pl, out[i])


# ----------------------------------------------------------------------------------------------
# packing
def model_arrays(model: AvatarModel) -> dict[str, np.ndarray]:
    """
    Return the model as flat arrays for the kernels.

    Jint (J, 2), jflt (J, 6), plink (P,), pflt (P, 6), rad (P, 2).
    """
    link_index = {model.world_frame: 0}
    for j, joint in enumerate(model.joints):
        link_index[joint.child] = j + 1
    jint = np.array(
        [[link_index[j.parent], 0 if j.type == 'revolute' else 1] for j in model.joints],
        dtype=np.int64,
    ).reshape(-1, 2)
    jflt = np.array(
        [np.concatenate([j.origin, j.axis]) for j in model.joints], dtype=np.float64
    ).reshape(-1, 6)
    plink = np.array([link_index[p.link] for p in model.parts], dtype=np.int64)
    pflt = np.array(
        [np.concatenate([p.a[:3], p.b[:3]]) for p in model.parts], dtype=np.float64
    ).reshape(-1, 6)
    rad = np.ascontiguousarray(model.radii, dtype=np.float64).reshape(-1, 2)
    return {'jint': jint, 'jflt': jflt, 'plink': plink, 'pflt': pflt, 'rad': rad}


def camera_arrays(rig: Rig) -> tuple[np.ndarray, np.ndarray]:
    """
    Per camera: floats (C, 18) = R (9), t.

    (3), fy, cy, cx, A, B, Cc with column u = A X + B Y + Cc for isotropic X = fy x/z + cx and row
    Y = v; ints (C, 2) = width, height.
    """
    cams = np.zeros((len(rig), _CAM_FLOATS))
    dims = np.zeros((len(rig), 2), dtype=np.int64)
    for i, cam in enumerate(rig):
        K = np.asarray(cam.K, dtype=np.float64)
        fx, s, cx, fy, cy = K[0, 0], K[0, 1], K[0, 2], K[1, 1], K[1, 2]
        if not (fx > 0 and fy > 0 and K[1, 0] == 0 and np.allclose(K[2], [0, 0, 1])):
            raise ValueError(
                f'camera {cam.name!r}: K must be upper triangular with fx, fy > 0 and last row 0 '
                '0 1, '
                f'got {K.tolist()}'
            )
        A = fx / fy
        B = s / fy
        cams[i, _CAM_R:_CAM_R + 9] = np.asarray(cam.R, dtype=np.float64).reshape(9)
        cams[i, _CAM_T:_CAM_T + 3] = np.asarray(cam.t, dtype=np.float64).reshape(3)
        cams[i, _CAM_FY], cams[i, _CAM_CY], cams[i, _CAM_CX] = fy, cy, cx
        cams[i, _CAM_A], cams[i, _CAM_B], cams[i, _CAM_C] = A, B, cx - A * cx - B * cy
        dims[i] = cam.width, cam.height
    return cams, dims


def forward_centers(model_or_arrays, poses: np.ndarray) -> np.ndarray:
    """
    Return the kernels' forward kinematics.

    (N, D) poses -> (N, P, 2, 3) sphere centres (for tests).
    """
    arr = (
        model_arrays(model_or_arrays)
        if isinstance(model_or_arrays, AvatarModel)
        else model_or_arrays
    )
    Q = np.ascontiguousarray(np.atleast_2d(poses), dtype=np.float64)
    out = np.empty((Q.shape[0], arr['plink'].shape[0], 2, 3))
    _fk_batch(Q, arr['jint'], arr['jflt'], arr['plink'], arr['pflt'], out)
    return out
