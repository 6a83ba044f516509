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
move. Per chain this module keeps the current pose's state: per camera every part's covered
interval in every row, every row's sorted list of intervals (each tagged with its part) and
counts (covered pixels, covered observed pixels), and the pose's link frames. For a proposal of
joint ``j`` it recomputes the forward kinematics of ``j``'s subtree only, from the current frame
of its parent (with the full evaluator's :func:`~silpose_ros.core.evaluator_kernels._fk_joint`),
re-rasterises only that subtree's parts (with
:func:`~silpose_ros.core.evaluator_kernels._part_rows`), finds the rows where one of their
intervals changed, and merges in each the kept parts' intervals with the moved ones' in one pass
that counts the row; ``|s|`` and ``|r AND s|`` change by those rows' differences. A root joint
moves every part: its rows are built again as the full evaluation builds them
(:func:`score` picks the way). The counts are integers and a row's union is the same pixels
however it is merged, so the residual is exactly the full evaluation's
(:func:`~silpose_ros.core.evaluator_kernels.residual_kernel`): tests hold them equal over random
proposals, and the chains the same bit for bit with this on or off.

:func:`propose` leaves the current state as it is, so a rejection costs nothing. Each camera has
two blocks of row lists, the current one and a spare that a proposal writes its rows into;
:func:`commit` copies the changed rows over, or after a root proposal swaps the blocks, and copies
the moved parts' intervals and frames.

The proposal and commit functions are compiled without numba's reference counting (``_NO_RC``):
with it every call took and dropped a reference to each of the state's 29 arrays, and every
inlined helper to each of its arrays, which made a limb proposal 1.6x slower at 160x120 (measured).

State, one tuple per chain (:func:`scratch`; C cameras, H rows, P parts, J joints):
0 ``pk`` (C, P, H) each part's interval per row, int32 ``start << 16 | end``, ``EMPTY`` outside
its row range 1 ``ry`` (C, P, 2); 2 ``rl`` (C, 2, H, P + 1) each camera's two blocks of row lists
(a count, then int32 entries ``start << 19 | end << 7 | part``, sorted), the current one
``cur[c]`` 3; 4 ``rows`` (C, H, 2) each row's counts; 5 ``tot`` (5,) the current and proposed
(|s|, |r AND s|) and whether the last proposal rebuilt; the proposal's 6 ``nk``, 7 ``nry``, 8
``nl`` (H, P + 1) one camera's new entries per row, 9 ``drows`` (C, H) the rows it changed, 10
``nd`` (C,) their number and 11 ``dcnt`` (C, H, 2) their counts; 12 ``chg`` (H,) and 13 ``moved``
(P,) scratch; 14 ``sub`` (J + 1, P) the parts each joint moves (row J: all) and 15 ``nsub``; 16
``dj`` (J, J) each joint's subtree and 17 ``ndj``; 18-20 the current pose's link frames and
sphere centres ``Rl, pl, cen``, 21-23 the proposal's; 24, 25 ``fl, fr`` raster scratch; 26 ``yr``
(C, 2) rows that may hold an interval, 27 ``nyr`` the proposal's and 28 ``dirty`` the spare
block's.
"""

from numba import njit
import numpy as np
from silpose_ros.core.evaluator_kernels import (
    _fk,
    _fk_joint,
    _fk_part,
    _FM,
    _NO_RC,
    _part_rows,
    insert_sorted,
    pooled_residual,
)

EMPTY = -1  # a row a part does not cover (packed keys of covered rows are >= 0)
# Per-part keys are int32, ``start << 16 | end``; row entries int32 too, ``start << 19 | end << 7
# | part``, to keep a chain's state in cache: images up to 4096 pixels wide, up to 128 parts
# (:func:`supports`; the chains score in full beyond).
_ES, _EE, _EMASK, _PMASK = 19, 7, 0xFFF, 0x7F
MAX_WIDTH = 4096
MAX_PARTS = 128


@njit(cache=True, nogil=True)
def subtrees(jint, plink):
    """
    Return the parts each joint moves: ``sub[j, :nsub[j]]`` (J, P), ``nsub`` (J,).

    Joint j's child is link j + 1 and parents come before children (as in ``_fk``).
    """
    dj, ndj = subtree_joints(jint)
    nj = jint.shape[0]
    nparts = plink.shape[0]
    sub = np.zeros((nj, nparts), dtype=np.int64)
    nsub = np.zeros(nj, dtype=np.int64)
    inside = np.zeros(nj + 1, dtype=np.bool_)
    for j in range(nj):
        inside[:] = False
        for t in range(ndj[j]):
            inside[dj[j, t] + 1] = True  # joint k's child link is k + 1
        for p in range(nparts):
            if inside[plink[p]]:
                sub[j, nsub[j]] = p
                nsub[j] += 1
    return sub, nsub


@njit(cache=True, nogil=True)
def subtree_joints(jint):
    """Return the joints of each joint's subtree, itself first, in order: ``dj``, ``ndj``."""
    nj = jint.shape[0]
    dj = np.zeros((nj, nj), dtype=np.int64)
    ndj = np.zeros(nj, dtype=np.int64)
    inside = np.zeros(nj + 1, dtype=np.bool_)
    for j in range(nj):
        inside[:] = False
        inside[j + 1] = True
        dj[j, 0] = j
        ndj[j] = 1
        for k in range(j + 1, nj):
            if inside[jint[k, 0]]:
                inside[k + 1] = True
                dj[j, ndj[j]] = k
                ndj[j] += 1
    return dj, ndj


@njit(cache=True, nogil=True)
def scratch(jint, plink, ncams, hmax):
    """Allocate one chain's state (see the module doc); ``hmax`` rows per camera."""
    nparts = plink.shape[0]
    nj = jint.shape[0]
    nlinks = nj + 1
    pk = np.full((ncams, nparts, hmax), EMPTY, dtype=np.int32)
    ry = np.zeros((ncams, nparts, 2), dtype=np.int64)
    ry[:, :, 1] = -1
    rl = np.zeros((ncams, 2, hmax, nparts + 1), dtype=np.int32)
    cur = np.zeros(ncams, dtype=np.int64)
    rows = np.zeros((ncams, hmax, 2), dtype=np.int64)
    tot = np.zeros(5, dtype=np.int64)
    nk = np.full((ncams, nparts, hmax), EMPTY, dtype=np.int32)
    nry = np.zeros((ncams, nparts, 2), dtype=np.int64)
    nl = np.zeros((hmax, nparts + 1), dtype=np.int32)
    drows = np.zeros((ncams, hmax), dtype=np.int64)
    nd = np.zeros(ncams, dtype=np.int64)
    dcnt = np.zeros((ncams, hmax, 2), dtype=np.int64)
    chg = np.zeros(hmax, dtype=np.uint8)
    moved = np.zeros(nparts, dtype=np.bool_)
    s, ns = subtrees(jint, plink)
    sub = np.zeros((nj + 1, nparts), dtype=np.int64)
    sub[:nj] = s
    sub[nj] = np.arange(nparts)
    nsub = np.zeros(nj + 1, dtype=np.int64)
    nsub[:nj] = ns
    nsub[nj] = nparts
    dj, ndj = subtree_joints(jint)
    yr = np.zeros((ncams, 2), dtype=np.int64)
    yr[:, 0], yr[:, 1] = hmax, -1  # no rows
    return (
        pk, ry, rl, cur, rows, tot, nk, nry, nl, drows, nd, dcnt, chg, moved, sub, nsub, dj, ndj,
        np.empty((nlinks, 3, 3)), np.empty((nlinks, 3)), np.empty((nparts, 2, 3)),
        np.empty((nlinks, 3, 3)), np.empty((nlinks, 3)), np.empty((nparts, 2, 3)),
        np.empty(hmax), np.empty(hmax), yr, yr.copy(), yr.copy(),
    )


@njit(cache=True, nogil=True, inline='always')
def _mark_moved(moved, sub, nsub, g):
    """Flag in ``moved`` the parts of joint ``g``'s subtree, and no others."""
    moved[:] = False
    for i in range(nsub[g]):
        moved[sub[g, i]] = True


@njit(cache=True, fastmath=_FM, nogil=True, **_NO_RC)
def _propose_rebuild(cen, g, rad, cams, dims, pref, nr, st):
    """
    Score the parts ``sub[g]`` at ``cen`` by building every row again.

    As the full evaluation builds its rows (in ``nl``, which every proposal keeps in cache), but
    with the kept parts' intervals taken from the state instead of rasterised; each row is then
    counted and copied to the spare block, which :func:`commit` swaps in.
    """
    pk, ry, rl, cur, rows, tot, nk, nry, nl = st[:9]
    drows, nd, dcnt, moved, sub, nsub = st[9], st[10], st[11], st[13], st[14], st[15]
    fl, fr, yr, nyr, dirty = st[24], st[25], st[26], st[27], st[28]
    _mark_moved(moved, sub, nsub, g)
    tot[4] = 1
    ns = tot[0]
    nrs = tot[1]
    for c in range(cams.shape[0]):
        W, H = dims[c, 0], dims[c, 1]
        cam = cams[c]
        b1 = 1 - cur[c]
        lo = H
        hi = -1
        for k in range(pk.shape[1]):
            if moved[k]:
                y0, y1 = _part_rows(cen, rad, k, cam, W, H, fl, fr)
                nry[c, k, 0], nry[c, k, 1] = y0, y1
                for t in range(y1 - y0 + 1):
                    nk[c, k, y0 + t] = (
                        (int(fl[t]) << 16) | int(fr[t]) if fl[t] <= fr[t] else EMPTY
                    )
                keys = nk
            else:
                y0, y1 = ry[c, k, 0], ry[c, k, 1]
                keys = pk
            for y in range(y0, y1 + 1):
                key = keys[c, k, y]
                if key >= 0:
                    insert_sorted(nl, y, ((key >> 16) << _ES) | ((key & 0xFFFF) << _EE) | k)
            if y0 <= y1:
                lo = min(lo, y0)
                hi = max(hi, y1)
        # Every row that has or had an interval, counted and copied to the spare block.
        ca = min(lo, yr[c, 0])
        cb = max(hi, yr[c, 1])
        for y in range(dirty[c, 0], min(dirty[c, 1], ca - 1) + 1):
            rl[c, b1, y, 0] = 0
        for y in range(max(dirty[c, 0], cb + 1), dirty[c, 1] + 1):
            rl[c, b1, y, 0] = 0
        for y in range(ca, cb + 1):
            nb = nl[y, 0]
            rl[c, b1, y, 0] = nb
            a = 0
            b = 0
            if nb > 0:
                x = nl[y, 1]
                rl[c, b1, y, 1] = x
                cs = x >> _ES
                ce = (x >> _EE) & _EMASK
                for i in range(2, nb + 1):
                    x = nl[y, i]
                    rl[c, b1, y, i] = x
                    xs = x >> _ES
                    xe = (x >> _EE) & _EMASK
                    if xs <= ce + 1:
                        if xe > ce:
                            ce = xe
                    else:
                        a += ce - cs + 1
                        b += pref[c, y, ce + 1] - pref[c, y, cs]
                        cs = xs
                        ce = xe
                a += ce - cs + 1
                b += pref[c, y, ce + 1] - pref[c, y, cs]
                nl[y, 0] = 0
            drows[c, y - ca] = y
            dcnt[c, y - ca, 0], dcnt[c, y - ca, 1] = a, b
            ns += a - rows[c, y, 0]
            nrs += b - rows[c, y, 1]
        nd[c] = cb - ca + 1
        nyr[c, 0], nyr[c, 1] = lo, hi
        dirty[c, 0], dirty[c, 1] = lo, hi
    tot[2], tot[3] = ns, nrs
    return pooled_residual(nr, ns, nrs)


@njit(cache=True, fastmath=_FM, nogil=True, **_NO_RC)
def _propose_merge(cen, g, rad, cams, dims, pref, nr, st):
    """
    Score the parts ``sub[g]`` at ``cen``: merge the rows where one of their intervals changed.

    Each changed row's merged list goes to the spare block, for :func:`commit` to copy over.
    """
    pk, ry, rl, cur, rows, tot, nk, nry, nl, drows, nd, dcnt, chg, moved, sub, nsub = st[:16]
    fl, fr, yr, nyr, dirty = st[24], st[25], st[26], st[27], st[28]
    _mark_moved(moved, sub, nsub, g)
    tot[4] = 0
    ns = tot[0]
    nrs = tot[1]
    for c in range(cams.shape[0]):
        W, H = dims[c, 0], dims[c, 1]
        cam = cams[c]
        b0 = cur[c]
        b1 = 1 - b0
        # The moved parts' new intervals: keys into nk, entries into the sorted row lists nl; flag
        # the rows where one of them changed.
        lo = H
        hi = -1
        ca = H
        cb = -1
        for i in range(nsub[g]):
            k = sub[g, i]
            y0, y1 = _part_rows(cen, rad, k, cam, W, H, fl, fr)
            nry[c, k, 0], nry[c, k, 1] = y0, y1
            for t in range(y1 - y0 + 1):
                y = y0 + t
                key = EMPTY
                if fl[t] <= fr[t]:
                    cl = int(fl[t])
                    cr = int(fr[t])
                    key = (cl << 16) | cr
                    insert_sorted(nl, y, (cl << _ES) | (cr << _EE) | k)
                nk[c, k, y] = key
                chg[y] |= np.uint8(key != pk[c, k, y])
            if y0 <= y1:
                lo = min(lo, y0)
                hi = max(hi, y1)
            oy0, oy1 = ry[c, k, 0], ry[c, k, 1]
            for y in range(oy0, min(oy1, y0 - 1) + 1):
                chg[y] |= np.uint8(pk[c, k, y] >= 0)
            for y in range(max(oy0, y1 + 1), oy1 + 1):
                chg[y] |= np.uint8(pk[c, k, y] >= 0)
            if oy0 <= oy1:
                ca = min(ca, oy0)
                cb = max(cb, oy1)
        ca = min(ca, lo)
        cb = max(cb, hi)
        m = 0
        for y in range(ca, cb + 1):
            drows[c, m] = y
            m += chg[y]
            chg[y] = 0
        nd[c] = m
        nyr[c, 0], nyr[c, 1] = min(lo, yr[c, 0]), max(hi, yr[c, 1])
        # Each such row: the current list without the moved parts, merged with their new entries
        # into the spare block's row, counted as it goes.
        for i in range(m):
            y = drows[c, i]
            na = rl[c, b0, y, 0]
            nb = nl[y, 0]
            ia = 1
            ib = 1
            no = 0
            a = 0
            b = 0
            cs = 0
            ce = -2  # no segment yet
            while True:
                while ia <= na and moved[rl[c, b0, y, ia] & _PMASK]:
                    ia += 1
                if ia <= na:
                    x = rl[c, b0, y, ia]
                    if ib <= nb and nl[y, ib] < x:
                        x = nl[y, ib]
                        ib += 1
                    else:
                        ia += 1
                elif ib <= nb:
                    x = nl[y, ib]
                    ib += 1
                else:
                    break
                no += 1
                rl[c, b1, y, no] = x
                xs = x >> _ES
                xe = (x >> _EE) & _EMASK
                if xs <= ce + 1:
                    if xe > ce:
                        ce = xe
                else:
                    if ce >= 0:
                        a += ce - cs + 1
                        b += pref[c, y, ce + 1] - pref[c, y, cs]
                    cs = xs
                    ce = xe
            if ce >= 0:
                a += ce - cs + 1
                b += pref[c, y, ce + 1] - pref[c, y, cs]
            rl[c, b1, y, 0] = no
            dcnt[c, i, 0], dcnt[c, i, 1] = a, b
            ns += a - rows[c, y, 0]
            nrs += b - rows[c, y, 1]
        dirty[c, 0], dirty[c, 1] = min(dirty[c, 0], ca), max(dirty[c, 1], cb)
        # Empty the new entries' lists for the next camera.
        for i in range(nsub[g]):
            k = sub[g, i]
            for y in range(nry[c, k, 0], nry[c, k, 1] + 1):
                nl[y, 0] = 0
    tot[2], tot[3] = ns, nrs
    return pooled_residual(nr, ns, nrs)


@njit(cache=True, fastmath=_FM, nogil=True, **_NO_RC)
def propose(q, j, jint, jflt, plink, pflt, rad, cams, dims, pref, nr, st, rebuild):
    """
    Residual of pose ``q``, which differs from the current pose in joint ``j`` only.

    The current pose's state stays as it is; :func:`commit` adopts the proposal. ``rebuild``:
    build every row again (:func:`_propose_rebuild`) rather than merge the changed ones (the same
    numbers either way).
    """
    dj, ndj, Rl, pl, Rlp, plp, cenp = st[16], st[17], st[18], st[19], st[21], st[22], st[23]
    sub, nsub = st[14], st[15]
    _fk_joint(q, j, jint, jflt, Rl, pl, Rlp, plp)
    for i in range(1, ndj[j]):
        _fk_joint(q, dj[j, i], jint, jflt, Rlp, plp, Rlp, plp)
    for i in range(nsub[j]):
        _fk_part(sub[j, i], plink, pflt, Rlp, plp, cenp)
    if rebuild:
        return _propose_rebuild(cenp, j, rad, cams, dims, pref, nr, st)
    return _propose_merge(cenp, j, rad, cams, dims, pref, nr, st)


@njit(cache=True, nogil=True, **_NO_RC)
def _commit_rows(g, st):
    pk, ry, rl, cur, rows, tot, nk, nry, nl, drows, nd, dcnt = st[:12]
    sub, nsub, yr, nyr, dirty = st[14], st[15], st[26], st[27], st[28]
    width = rl.shape[3]
    for c in range(pk.shape[0]):
        for i in range(nsub[g]):
            k = sub[g, i]
            y0, y1 = nry[c, k, 0], nry[c, k, 1]
            for y in range(ry[c, k, 0], ry[c, k, 1] + 1):
                pk[c, k, y] = EMPTY
            for y in range(y0, y1 + 1):
                pk[c, k, y] = nk[c, k, y]
            ry[c, k, 0], ry[c, k, 1] = y0, y1
        b0 = cur[c]
        b1 = 1 - b0
        for i in range(nd[c]):
            y = drows[c, i]
            rows[c, y, 0], rows[c, y, 1] = dcnt[c, i, 0], dcnt[c, i, 1]
            if not tot[4]:
                for t in range(width):  # the whole row: a fixed-length copy vectorises
                    rl[c, b0, y, t] = rl[c, b1, y, t]
        if tot[4]:
            # The spare block holds the new rows: swap; the old block may hold rows in yr.
            cur[c] = b1
            dirty[c, 0], dirty[c, 1] = yr[c, 0], yr[c, 1]
        yr[c, 0], yr[c, 1] = nyr[c, 0], nyr[c, 1]
    tot[0], tot[1] = tot[2], tot[3]


@njit(cache=True, nogil=True, **_NO_RC)
def commit(j, st):
    """Make the last :func:`propose` (of joint ``j``) the current pose."""
    _commit_rows(j, st)
    dj, ndj, sub, nsub = st[16], st[17], st[14], st[15]
    Rl, pl, cen, Rlp, plp, cenp = st[18], st[19], st[20], st[21], st[22], st[23]
    for i in range(ndj[j]):
        li = dj[j, i] + 1
        for r in range(3):
            pl[li, r] = plp[li, r]
            for t in range(3):
                Rl[li, r, t] = Rlp[li, r, t]
    for i in range(nsub[j]):
        k = sub[j, i]
        for e in range(2):
            for r in range(3):
                cen[k, e, r] = cenp[k, e, r]


@njit(cache=True, nogil=True)
def supports(dims, plink):
    """Whether the packed row entries hold this rig's images and this model's parts."""
    return dims[:, 0].max() <= MAX_WIDTH and plink.shape[0] <= MAX_PARTS


@njit(cache=True, fastmath=_FM, nogil=True)
def build(q, jint, jflt, plink, pflt, rad, cams, dims, pref, nr, st):
    """Make pose ``q`` the current one, from scratch; return its residual."""
    pk, ry, rl, rows, tot, yr, dirty = st[0], st[1], st[2], st[4], st[5], st[26], st[28]
    if not supports(dims, plink):
        raise ValueError('incremental evaluation: images up to 4096 wide, up to 128 parts')
    for c in range(pk.shape[0]):
        for k in range(pk.shape[1]):
            for y in range(ry[c, k, 0], ry[c, k, 1] + 1):
                pk[c, k, y] = EMPTY
            ry[c, k, 0], ry[c, k, 1] = 0, -1
        yr[c, 0], yr[c, 1] = pk.shape[2], -1
        dirty[c, 0], dirty[c, 1] = pk.shape[2], -1
    rl[:, :, :, 0] = 0
    rows[:] = 0
    tot[0], tot[1] = 0, 0
    _fk(q, jint, jflt, plink, pflt, st[18], st[19], st[20])
    g = jint.shape[0]  # sub's row of all parts
    e = _propose_rebuild(st[20], g, rad, cams, dims, pref, nr, st)
    _commit_rows(g, st)
    return e


@njit(cache=True, nogil=True)
def counts(st, proposed):
    """Return (|s|, |r AND s|) of the current pose, or of the last proposal if ``proposed``."""
    return (st[5][2], st[5][3]) if proposed else (st[5][0], st[5][1])


@njit(cache=True, nogil=True, inline='always')
def rebuilds(j, st):
    """
    Whether :func:`score` builds every row again for joint ``j``: when it moves every part.

    Merging the changed rows measured cheaper even for the spine joints (9 of 16 parts): 0.75
    against 0.81 of a full evaluation at 160x120, 0.90 against 1.06 at 640x480.
    """
    return st[15][j] == st[13].shape[0]


@njit(cache=True, nogil=True, **_NO_RC)
def score(q, j, jint, jflt, plink, pflt, rad, cams, dims, pref, nr, st):
    """Residual of proposal ``q`` (the current pose but for joint ``j``), the cheaper way."""
    return propose(
        q, j, jint, jflt, plink, pflt, rad, cams, dims, pref, nr, st, rebuilds(j, st)
    )
