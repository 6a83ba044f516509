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
The segmentation kernels of :mod:`silpose_ros.core.background`.

The per-pixel decision (kernel density below the threshold, shadows and highlights relabelled) as a
numpy backend, plane by plane over the still-undecided pixels, and a numba backend, pixel by pixel
without the GIL; and the conversions to the 8-bit units and plane layout they read. Images and
samples may each be uint8 or float32 (8-bit units): the kernels read every value as float32, so
bytes and floats holding the same 8-bit integers decide alike. The model, its layouts and the maths
are described in the background module.
"""

import math

import numpy as np

# exp(-88) is below float32's smallest normal number: terms past it add nothing, so they are
# skipped.
_EXP_CUTOFF = 88.0

# numba is a package dependency; the numpy path keeps the module usable (and testable) without it.
try:
    import numba as _numba
except ImportError:  # pragma: no cover - exercised only where numba is missing
    _numba = None

HAVE_NUMBA = _numba is not None


# ------------------------------------------------------------------------- units and layouts
def as_8bit_units(a: np.ndarray) -> np.ndarray:
    """
    Return an image or stack in 8-bit intensity units: uint8 stays uint8 (compact, exact).

    Anything else becomes float32 in 8-bit intensity units.
    """
    if a.dtype == np.uint8:
        return a
    if a.dtype == np.uint16:
        return a.astype(np.float32) / np.float32(257.0)
    if np.issubdtype(a.dtype, np.floating):
        # float images in [0, 1] (the usual OpenCV/ROS convention for 32FC*)
        return a.astype(np.float32) * np.float32(255.0)
    return a.astype(np.float32)


def bytes_if_exact(units: np.ndarray) -> np.ndarray:
    """
    Return ``units`` as uint8 when every value is an 8-bit integer, else unchanged.

    Exact either way (the kernels read both as float32); bytes take a quarter of the memory.
    """
    if units.dtype == np.uint8:
        return units
    with np.errstate(invalid='ignore'):  # NaN or out of range: caught by the comparison
        as8 = units.astype(np.uint8)
    return as8 if np.array_equal(as8, units) else units


def frames_from_units(units: np.ndarray, dtype) -> np.ndarray:
    """Return the uint8 or uint16 values whose 8-bit units are ``units`` (as_8bit_units undone)."""
    if dtype == np.uint8:
        return units.astype(np.uint8, copy=False)
    # x / 257 in float32 is off by at most 2e-3 once multiplied back: rint gives x again
    return np.rint(units.astype(np.float64) * 257.0).astype(np.uint16)


def to_cp(img: np.ndarray) -> np.ndarray:
    """
    (H, W[, C]) -> (C, P).

    per-channel planes, so per-channel arithmetic runs over contiguous memory.
    """
    if img.ndim == 2:
        return img.reshape(1, -1)
    return np.ascontiguousarray(np.moveaxis(img, 2, 0)).reshape(img.shape[2], -1)


def stack_cp(stack: np.ndarray) -> np.ndarray:
    """(N, H, W[, C]) -> (N, C, P)."""
    return np.stack([to_cp(f) for f in stack])


# ------------------------------------------------------------------------------------ kernels
def _outside(x, lo, hi):
    """Distance of x from the interval [lo, hi] (0 inside)."""
    return np.maximum(np.maximum(lo - x, x - hi), np.float32(0.0))


def segment_numpy(
    x, samples, k, target, log_target, box, shadow, kc, target_s, log_target_s, cbox, lo, hi, log_n
):
    """
    Plane layout: x (C, P), samples (N, C, P), k (C, P) = 1/(2 sigma^2), target.

    (P,) = N thr^C / norm, box (2, C, P) per-pixel sample min/max, cbox (6, P) chromaticity r, g
    and brightness s min/max -> fg (P,).
    """
    n, c, p = samples.shape
    xf = x.astype(np.float32)
    e = np.zeros(p, np.float32)
    for j in range(c):
        d = xf[j] - samples[0, j]
        e += d * d * k[j]
    # exp(-e) >= target <=> e <= -log(target): decides most background pixels without an exp pass
    idx = np.flatnonzero(e > log_target)
    xs, ks = xf[:, idx], k[:, idx]
    # Every sample lies inside the per-pixel box, so the distance to the box bounds every e_i from
    # below: far outside it the whole sum is below the threshold and the samples need not be read
    # (most of a person).
    eb = np.zeros(idx.size, np.float32)
    for j in range(c):
        d = _outside(xs[j], box[0, j, idx].astype(np.float32), box[1, j, idx].astype(np.float32))
        eb += d * d * ks[j]
    sure = eb > log_n + log_target[idx]
    fg_idx = [idx[sure]]
    keep = ~sure
    idx, xs, ks, ts, accs = (
        idx[keep],
        xs[:, keep],
        ks[:, keep],
        target[idx[keep]],
        np.exp(-e[idx[keep]]),
    )
    for i in range(1, n):
        if idx.size == 0:
            break
        s = samples[i][:, idx]
        e = np.zeros(idx.size, np.float32)
        for j in range(c):
            d = xs[j] - s[j]
            e += d * d * ks[j]
        accs += np.exp(-e)
        # Compacting costs a gather; doing it every few samples keeps most of the gain.
        if i % 3 == 0 or i == n - 1:
            keep = accs < ts
            idx, xs, ks, ts, accs = idx[keep], xs[:, keep], ks[:, keep], ts[keep], accs[keep]
    idx = np.concatenate(fg_idx + [idx])
    fg = np.zeros(p, bool)
    fg[idx] = True
    if shadow and idx.size:
        fg[idx] = ~_shadow_numpy(
            xf[:, idx],
            samples,
            idx,
            kc[:, idx],
            log_target_s[idx],
            target_s[idx],
            cbox[:, idx],
            lo,
            hi,
            log_n,
        )
    return fg


def chroma(v):
    """(..., 3, M) -> r*255, g*255, s for the first two channels' chromaticity."""
    v = v.astype(np.float32)
    s = v[..., 0, :] + v[..., 1, :] + v[..., 2, :]
    inv = np.float32(255.0) / np.maximum(s, np.float32(1e-3))
    return v[..., 0, :] * inv, v[..., 1, :] * inv, s


def _shadow_numpy(xs, samples, idx, kc, log_ts, target_s, cbox, lo, hi, log_n):
    """
    Which of the pixels idx (values xs (3, M)) are shadows or highlights.

    (see the module doc).
    """
    rt, gt, st = chroma(xs)
    out = np.zeros(idx.size, bool)
    # no sample in the brightness-ratio window, or chromaticity far outside the samples' range: not
    # a shadow
    dr = _outside(rt, cbox[0], cbox[1])
    dg = _outside(gt, cbox[2], cbox[3])
    possible = (
        (st >= lo * cbox[4])
        & (st <= hi * cbox[5])
        & (dr * dr * kc[0] + dg * dg * kc[1] <= log_n + log_ts)
    )
    sel = np.flatnonzero(possible)
    if sel.size == 0:
        return out
    ri, gi, si = chroma(samples[:, :, idx[sel]])  # (N, M')
    ratio = st[sel][None, :] / np.maximum(si, np.float32(1e-3))
    inside = (ratio >= lo) & (ratio <= hi)
    e = (rt[sel] - ri) ** 2 * kc[0, sel] + (gt[sel] - gi) ** 2 * kc[1, sel]
    dens = np.where(inside, np.exp(-e), np.float32(0)).sum(axis=0)
    out[sel] = dens >= target_s[sel]
    return out


def _segment_numba_py(
    ys,
    xs,
    by,
    bx,
    x,
    first,
    samples,
    sidx,
    klut,
    llut,
    log_t0,
    box,
    shadow,
    kc,
    target_s,
    log_target_s,
    cbox,
    lo,
    hi,
    log_n,
    out,
    hits,
):
    """
    Decide the pixels of the listed blocks: out[q] (P,) for those pixels, hits[b] their count.

    Block b spans rows ys[by[b]] .. ys[by[b] + 1] - 1 and columns xs[bx[b]] .. xs[bx[b] + 1] - 1
    of the image (width xs[-1]; the whole image is one block). Pixel layout: x (P, C), first
    (P, C) = sample 0, samples (P, N, C), sidx (P, C) bandwidth level, box (P, 2, C), kc (P, 2),
    cbox (P, 6). klut/llut: 1/(2 sigma^2) and log(sqrt(2 pi) sigma) per level; log_t0 = log N + C
    log thr. A pixel's samples are contiguous, so an undecided pixel reads straight on; a
    background pixel reads 3 bytes each of x, sample 0 and bandwidth levels, which keeps the memory
    traffic of four cameras' models out of the way of each other.
    """
    n, c = samples.shape[1], samples.shape[2]
    kq = np.empty(c, np.float32)
    width = xs[xs.size - 1]
    for b in range(by.size):
        count = 0
        for yy in range(ys[by[b]], ys[by[b] + 1]):
            for q in range(yy * width + xs[bx[b]], yy * width + xs[bx[b] + 1]):
                log_t = log_t0
                e = 0.0
                for j in range(c):
                    lv = sidx[q, j]
                    kq[j] = klut[lv]
                    log_t += llut[lv]
                    d = np.float32(x[q, j]) - np.float32(first[q, j])
                    e += d * d * kq[j]
                if e <= -log_t:  # exp(-e) >= target = exp(log_t), without computing exp
                    out[q] = False
                    continue
                # lower bound of every sample's e from the per-pixel sample box (see segment_numpy)
                eb = 0.0
                for j in range(c):
                    xv = np.float32(x[q, j])
                    d = max(np.float32(box[q, 0, j]) - xv, xv - np.float32(box[q, 1, j]), 0.0)
                    eb += d * d * kq[j]
                fg = True
                if eb <= log_n - log_t:
                    acc = math.exp(-e) if e < _EXP_CUTOFF else 0.0
                    tq = math.exp(log_t)
                    for i in range(1, n):
                        e = 0.0
                        for j in range(c):
                            d = np.float32(x[q, j]) - np.float32(samples[q, i, j])
                            e += d * d * kq[j]
                        if e < _EXP_CUTOFF:
                            acc += math.exp(-e)
                            if acc >= tq:
                                fg = False
                                break
                if fg and shadow:
                    st = np.float32(x[q, 0]) + np.float32(x[q, 1]) + np.float32(x[q, 2])
                    inv = 255.0 / max(st, 1e-3)
                    rt = np.float32(x[q, 0]) * inv
                    gt = np.float32(x[q, 1]) * inv
                    dr = max(cbox[q, 0] - rt, rt - cbox[q, 1], 0.0)
                    dg = max(cbox[q, 2] - gt, gt - cbox[q, 3], 0.0)
                    if (
                        st >= lo * cbox[q, 4]
                        and st <= hi * cbox[q, 5]
                        and dr * dr * kc[q, 0] + dg * dg * kc[q, 1] <= log_n + log_target_s[q]
                    ):
                        acc = 0.0
                        tq = target_s[q]
                        for i in range(n):
                            si = (
                                np.float32(samples[q, i, 0])
                                + np.float32(samples[q, i, 1])
                                + np.float32(samples[q, i, 2])
                            )
                            if st < lo * si or st > hi * si:
                                continue
                            inv = 255.0 / max(si, 1e-3)
                            dr = rt - np.float32(samples[q, i, 0]) * inv
                            dg = gt - np.float32(samples[q, i, 1]) * inv
                            e = dr * dr * kc[q, 0] + dg * dg * kc[q, 1]
                            if e < _EXP_CUTOFF:
                                acc += math.exp(-e)
                                if acc >= tq:
                                    fg = False
                                    break
                out[q] = fg
                count += fg
        hits[b] = count


def coverage_numpy(ys, xs, by, bx, x, samples, k, target, log_target, box, shadow, kc, target_s,
                   log_target_s, cbox, lo, hi, log_n):
    """
    :func:`segment_numpy` for the pixels of the listed blocks only -> their count per block (B,).

    Blocks as :func:`_segment_numba_py`'s; the arrays in segment_numpy's plane layout.
    """
    # a label per pixel: the (unique) listed block it lies in, else -1
    ids, back = np.unique(by * (xs.size - 1) + bx, return_inverse=True)
    block = np.full((ys.size - 1) * (xs.size - 1), -1, np.int64)
    block[ids] = np.arange(ids.size)
    label = block.reshape(ys.size - 1, xs.size - 1)[
        np.repeat(np.arange(ys.size - 1), np.diff(ys))][
        :, np.repeat(np.arange(xs.size - 1), np.diff(xs))].ravel()
    idx = np.flatnonzero(label >= 0)
    # without the shadow test its tables are empty, and not read
    shadow_tables = (kc[:, idx], target_s[idx], log_target_s[idx], cbox[:, idx]) if shadow else (
        kc, target_s, log_target_s, cbox)
    fg = segment_numpy(
        x[:, idx], samples[:, :, idx], k[:, idx], target[idx], log_target[idx], box[:, :, idx],
        shadow, *shadow_tables, lo, hi, log_n)
    return np.bincount(label[idx], weights=fg, minlength=ids.size).astype(np.int64)[back]


if _numba is not None:
    segment_numba = _numba.njit(cache=True, nogil=True, fastmath=False)(_segment_numba_py)
else:  # pragma: no cover
    segment_numba = None
