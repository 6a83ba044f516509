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
Incremental silhouette evaluation for proposals that change one joint.

An annealing proposal changes one joint, so only the body parts below it in the kinematic tree
move. This module keeps, per camera, every part's covered interval in every row, every row's sorted
list of intervals (with the part each came from) and every row's counts (covered pixels, covered
observed pixels) of the current pose. For a proposal that changes joint ``j`` it re-rasterises only
the parts of ``j``'s subtree (with the full evaluator's
:func:`~silpose_ros.core.evaluator_kernels._part_rows`), finds the rows where one of those parts'
intervals changed, merges just those rows again (the kept parts' intervals from the row list, the
moved parts' new ones inserted) and updates ``|s|`` and ``|r AND s|`` by those rows' differences.
The counts are integers and the union of a row's intervals is the same set of pixels whichever way
it is merged, so the residual is exactly the full evaluation's
(:func:`~silpose_ros.core.evaluator_kernels.residual_kernel`, with the same
:func:`~silpose_ros.core.evaluator_kernels._row_counts`); tests hold them equal over many random
proposals, and the chains equal with this on or off.

:func:`propose` leaves the current pose's state untouched, so rejecting a proposal costs nothing;
:func:`commit` makes the last proposal the current pose, copying only its moved parts' intervals
and its changed rows. :func:`score` and :func:`accept`, which the annealing chains call, do the
same but score a joint that moves more than half of the parts (the root, the spine) in full and
rebuild the state when such a proposal is accepted: re-merging nearly every row costs more than
merging them once (measured 1.5-2.5x a full evaluation for a root move at 640x480).

State, one tuple per chain (:func:`scratch`), C cameras, H rows, P parts: ``pk`` (C, P, H) each
part's interval per row, packed ``start << 16 | end`` as int32 or ``EMPTY``; ``ry`` (C, P, 2) its
row range; ``rk`` (C, H, P + 1) each row's count then sorted intervals (the full evaluator's int64
keys) and ``rp`` the part of each; ``rows`` (C, H, 2) each row's counts; ``tot`` (5,) the current
and proposed (|s|, |r AND s|) and whether the last :func:`score` was in full; the proposal's
``nk``, ``nry``, row lists ``prk``, ``prp``, changed rows ``drows`` (C, H) with their number ``nd``
(C,) and counts ``dcnt`` (C, H, 2); ``flag`` (H,) and ``moved`` (P,) scratch; the joints' subtrees
``sub`` (J, P) with their sizes ``nsub`` (J,); and the forward kinematics' Rl, pl, cen, fl, fr.
"""

from numba import njit
import numpy as np
from silpose_ros.core.evaluator_kernels import (
    _fk,
    _FM,
    _part_rows,
    _row_counts,
    pooled_residual,
    residual_kernel,
)

EMPTY = -1  # a row a part does not cover (packed keys of covered rows are >= 0)
# Per-part keys are int32, ``start << 16 | end`` (images up to 32767 pixels wide), to keep a
# chain's state in cache; row lists hold the full evaluator's int64 keys.
MAX_WIDTH = 32767


@njit(cache=True, nogil=True)
def subtrees(jint, plink):
    """
    Return the parts each joint moves: ``sub[j, :nsub[j]]`` (J, P), ``nsub`` (J,).

    Joint j's child is link j + 1 and parents come before children (as in ``_fk``).
    """
    nj = jint.shape[0]
    nparts = plink.shape[0]
    sub = np.zeros((nj, nparts), dtype=np.int64)
    nsub = np.zeros(nj, dtype=np.int64)
    inside = np.zeros(nj + 1, dtype=np.bool_)
    for j in range(nj):
        inside[:] = False
        inside[j + 1] = True
        for k in range(j + 1, nj):
            if inside[jint[k, 0]]:
                inside[k + 1] = True
        for p in range(nparts):
            if inside[plink[p]]:
                sub[j, nsub[j]] = p
                nsub[j] += 1
    return sub, nsub


@njit(cache=True, nogil=True)
def scratch(jint, plink, ncams, hmax):
    """Allocate one chain's state (see the module doc); ``hmax`` rows per camera."""
    nparts = plink.shape[0]
    nlinks = jint.shape[0] + 1
    pk = np.full((ncams, nparts, hmax), EMPTY, dtype=np.int32)
    ry = np.zeros((ncams, nparts, 2), dtype=np.int64)
    ry[:, :, 1] = -1
    rk = np.zeros((ncams, hmax, nparts + 1), dtype=np.int64)
    rp = np.zeros((ncams, hmax, nparts + 1), dtype=np.int8)
    rows = np.zeros((ncams, hmax, 2), dtype=np.int64)
    tot = np.zeros(5, dtype=np.int64)
    nk = np.empty((ncams, nparts, hmax), dtype=np.int32)
    nry = np.zeros((ncams, nparts, 2), dtype=np.int64)
    prk = np.zeros((ncams, hmax, nparts + 1), dtype=np.int64)
    prp = np.zeros((ncams, hmax, nparts + 1), dtype=np.int8)
    drows = np.empty((ncams, hmax), dtype=np.int64)
    nd = np.zeros(ncams, dtype=np.int64)
    dcnt = np.empty((ncams, hmax, 2), dtype=np.int64)
    flag = np.zeros(hmax, dtype=np.bool_)
    moved = np.zeros(nparts, dtype=np.bool_)
    sub, nsub = subtrees(jint, plink)
    Rl = np.empty((nlinks, 3, 3))
    pl = np.empty((nlinks, 3))
    cen = np.empty((nparts, 2, 3))
    fl = np.empty(hmax)
    fr = np.empty(hmax)
    return (
        pk, ry, rk, rp, rows, tot, nk, nry, prk, prp, drows, nd, dcnt, flag, moved, sub, nsub,
        Rl, pl, cen, fl, fr,
    )


@njit(cache=True, fastmath=_FM, nogil=True, inline='always')
def _spans_into(cen, rad, k, cam, W, H, fl, fr, out):
    """
    Part k's packed intervals (or EMPTY) into ``out[k, y]`` for its rows; returns them (y0, y1).

    (No array views per part: each costs reference counting, measured 40 % of the rasterisation
    at 160x120.)
    """
    y0, y1 = _part_rows(cen, rad, k, cam, W, H, fl, fr)
    for i in range(y1 - y0 + 1):
        out[k, y0 + i] = (int(fl[i]) << 16) | int(fr[i]) if fl[i] <= fr[i] else EMPTY
    return y0, y1


@njit(cache=True, nogil=True, inline='always')
def _insert(keys, parts, y, k32, k):
    """
    Insert part ``k``'s interval into the sorted row list ``keys[y]`` (count in ``keys[y, 0]``).

    ``k32``: the per-part int32 key, repacked as the full evaluator's int64 key.
    """
    key = ((np.int64(k32) >> 16) << 32) | (np.int64(k32) & 0xFFFF)
    n = keys[y, 0]
    i = n + 1
    while i > 1 and keys[y, i - 1] > key:
        keys[y, i] = keys[y, i - 1]
        parts[y, i] = parts[y, i - 1]
        i -= 1
    keys[y, i] = key
    parts[y, i] = k
    keys[y, 0] = n + 1


@njit(cache=True, fastmath=_FM, nogil=True)
def build(q, jint, jflt, plink, pflt, rad, cams, dims, pref, nr, st):
    """Make pose ``q`` the current one, from scratch; return its residual."""
    pk, ry, rk, rp, rows, tot = st[0], st[1], st[2], st[3], st[4], st[5]
    Rl, pl, cen, fl, fr = st[17], st[18], st[19], st[20], st[21]
    if dims[:, 0].max() > MAX_WIDTH or plink.shape[0] > 127:
        raise ValueError('incremental evaluation: images up to 32767 wide, up to 127 parts')
    _fk(q, jint, jflt, plink, pflt, Rl, pl, cen)
    ns = 0
    nrs = 0
    for c in range(cams.shape[0]):
        W, H = dims[c, 0], dims[c, 1]
        pc, pkc, rkc, rpc, cam = pref[c], pk[c], rk[c], rp[c], cams[c]
        rkc[:, 0] = 0
        rows[c] = 0
        lo = H
        hi = -1
        for k in range(plink.shape[0]):
            for y in range(ry[c, k, 0], ry[c, k, 1] + 1):
                pkc[k, y] = EMPTY
            y0, y1 = _spans_into(cen, rad, k, cam, W, H, fl, fr, pkc)
            ry[c, k, 0], ry[c, k, 1] = y0, y1
            for y in range(y0, y1 + 1):
                if pkc[k, y] >= 0:
                    _insert(rkc, rpc, y, pkc[k, y], k)
            if y0 <= y1:
                lo = min(lo, y0)
                hi = max(hi, y1)
        for y in range(lo, hi + 1):
            a, b = _row_counts(pc, y, rkc, y, 1, rkc[y, 0] + 1)
            rows[c, y, 0], rows[c, y, 1] = a, b
            ns += a
            nrs += b
    tot[0], tot[1] = ns, nrs
    return pooled_residual(nr, ns, nrs)


@njit(cache=True, fastmath=_FM, nogil=True)
def propose(q, j, jint, jflt, plink, pflt, rad, cams, dims, pref, nr, st):
    """
    Residual of pose ``q``, which differs from the current pose in joint ``j`` only.

    The current pose's state stays as it is; :func:`commit` adopts the proposal.
    """
    pk, ry, rk, rp, rows, tot, nk, nry, prk, prp = st[:10]
    drows, nd, dcnt, flag, moved, sub, nsub = st[10:17]
    Rl, pl, cen, fl, fr = st[17], st[18], st[19], st[20], st[21]
    _fk(q, jint, jflt, plink, pflt, Rl, pl, cen)
    moved[:] = False
    for i in range(nsub[j]):
        moved[sub[j, i]] = True
    ns = tot[0]
    nrs = tot[1]
    for c in range(cams.shape[0]):
        W, H = dims[c, 0], dims[c, 1]
        pc, pkc, nkc, rkc, rpc, prkc, prpc = pref[c], pk[c], nk[c], rk[c], rp[c], prk[c], prp[c]
        cam = cams[c]
        m = 0
        # The rows where a moved part's interval changed.
        for i in range(nsub[j]):
            k = sub[j, i]
            y0, y1 = _spans_into(cen, rad, k, cam, W, H, fl, fr, nkc)
            nry[c, k, 0], nry[c, k, 1] = y0, y1
            oy0, oy1 = ry[c, k, 0], ry[c, k, 1]
            for y in range(y0, y1 + 1):
                if nkc[k, y] != pkc[k, y] and not flag[y]:
                    flag[y] = True
                    drows[c, m] = y
                    m += 1
            for y in range(oy0, oy1 + 1):
                if (y < y0 or y > y1) and pkc[k, y] >= 0 and not flag[y]:
                    flag[y] = True
                    drows[c, m] = y
                    m += 1
        nd[c] = m
        # Those rows again: the kept parts' intervals, then the moved parts' new ones.
        for i in range(m):
            y = drows[c, i]
            n = 0
            for t in range(1, rkc[y, 0] + 1):
                if not moved[rpc[y, t]]:
                    n += 1
                    prkc[y, n] = rkc[y, t]
                    prpc[y, n] = rpc[y, t]
            prkc[y, 0] = n
        for i in range(nsub[j]):
            k = sub[j, i]
            for y in range(nry[c, k, 0], nry[c, k, 1] + 1):
                if flag[y] and nkc[k, y] >= 0:
                    _insert(prkc, prpc, y, nkc[k, y], k)
        for i in range(m):
            y = drows[c, i]
            flag[y] = False
            a, b = _row_counts(pc, y, prkc, y, 1, prkc[y, 0] + 1)
            dcnt[c, y, 0], dcnt[c, y, 1] = a, b
            ns += a - rows[c, y, 0]
            nrs += b - rows[c, y, 1]
    tot[2], tot[3] = ns, nrs
    return pooled_residual(nr, ns, nrs)


@njit(cache=True, nogil=True)
def commit(j, st):
    """Make the last :func:`propose` of joint ``j`` the current pose."""
    pk, ry, rk, rp, rows, tot, nk, nry, prk, prp = st[:10]
    drows, nd, dcnt, sub, nsub = st[10], st[11], st[12], st[15], st[16]
    for c in range(pk.shape[0]):
        for i in range(nsub[j]):
            k = sub[j, i]
            y0, y1 = nry[c, k, 0], nry[c, k, 1]
            for y in range(ry[c, k, 0], ry[c, k, 1] + 1):
                pk[c, k, y] = EMPTY
            for y in range(y0, y1 + 1):
                pk[c, k, y] = nk[c, k, y]
            ry[c, k, 0], ry[c, k, 1] = y0, y1
        for i in range(nd[c]):
            y = drows[c, i]
            for t in range(prk[c, y, 0] + 1):
                rk[c, y, t] = prk[c, y, t]
                rp[c, y, t] = prp[c, y, t]
            rows[c, y, 0], rows[c, y, 1] = dcnt[c, y, 0], dcnt[c, y, 1]
    tot[0], tot[1] = tot[2], tot[3]


@njit(cache=True, nogil=True)
def counts(st, proposed):
    """Return (|s|, |r AND s|) of the current pose, or of the last proposal if ``proposed``."""
    return (st[5][2], st[5][3]) if proposed else (st[5][0], st[5][1])


@njit(cache=True, nogil=True)
def score(q, j, jint, jflt, plink, pflt, rad, cams, dims, pref, nr, st, buf):
    """
    Residual of proposal ``q`` (the current pose but for joint ``j``), the cheaper way.

    Joints that move more than half of the parts (the root, the spine) are scored in full with
    :func:`~silpose_ros.core.evaluator_kernels.residual_kernel` (``buf``: its row lists), since
    re-merging nearly every row costs more than merging them once; the others with
    :func:`propose`. :func:`accept` then adopts the proposal either way.
    """
    if 2 * st[16][j] > plink.shape[0]:
        st[5][4] = 1
        return residual_kernel(
            q, jint, jflt, plink, pflt, rad, cams, dims, pref, nr, st[17], st[18], st[19], buf,
            st[20], st[21],
        )
    st[5][4] = 0
    return propose(q, j, jint, jflt, plink, pflt, rad, cams, dims, pref, nr, st)


@njit(cache=True, nogil=True)
def accept(q, j, jint, jflt, plink, pflt, rad, cams, dims, pref, nr, st):
    """Make the last :func:`score`'s proposal ``q`` (joint ``j``) the current pose."""
    if st[5][4]:
        build(q, jint, jflt, plink, pflt, rad, cams, dims, pref, nr, st)
    else:
        commit(j, st)
