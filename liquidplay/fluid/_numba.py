"""Compiled pair loops for the fluid (numba), the same equations as ``pbf.py`` and ``sph.py``.

Optional: installed with the ``fast`` extra. The numpy modules are the reference; these loops
compute the same sums without the temporaries (one pass over the pairs instead of ~40 array
operations), which is what makes 10,000 particles fit in a 60 fps frame. Tests check both
backends agree. Compiled once and cached on disk where a cache can be written (``backend.njit_cached``).
"""

from __future__ import annotations

import math

import numpy as np

from liquidplay.fluid.backend import njit_cached

GOLDEN = 2.399963229728653


@njit_cached
def ranges_from_keys(keys, ncols):
    """``neighbors.ranges_from_keys`` from a dense table of where each cell's run starts (three
    branch-free lookups per particle), or by a linear merge when the grid is too sparse for a
    table (more than 8 cells per particle)."""
    n = keys.shape[0]
    own_end = np.empty(n, dtype=np.intp)
    lo = np.empty(n, dtype=np.intp)
    hi = np.empty(n, dtype=np.intp)
    if n == 0:
        return own_end, lo, hi
    # The lookups reach two columns right and one row down: keys up to last + ncols + 3.
    cells = keys[n - 1] + ncols + 4
    if cells <= 8 * n + 1024:
        start = np.empty(cells + 1, dtype=np.intp)
        k = 0
        for cell in range(cells + 1):
            while k < n and keys[k] < cell:
                k += 1
            start[cell] = k
        for k in range(n):
            key = keys[k]
            col = key % ncols
            row_next = key - col + ncols
            own_end[k] = max(start[key + 3], k + 1)
            lo[k] = start[row_next + max(col - 2, 0)]
            hi[k] = start[row_next + col + 3]
        return own_end, lo, hi
    a = 0
    b = 0
    c = 0
    for k in range(n):
        key = keys[k]
        col = key % ncols
        t_own = key + 2
        t_lo = key - col + ncols + max(col - 2, 0)
        t_hi = key - col + ncols + col + 2
        if a < k + 1:
            a = k + 1
        while a < n and keys[a] <= t_own:
            a += 1
        while b < n and keys[b] < t_lo:
            b += 1
        if c < b:
            c = b
        while c < n and keys[c] <= t_hi:
            c += 1
        own_end[k] = a
        lo[k] = b
        hi[k] = c
    return own_end, lo, hi


@njit_cached
def pairs_from_ranges(x, y, own_end, lo, hi, radius):
    """Unique pairs closer than ``radius`` from the candidate ranges of ``candidate_ranges``."""
    n = x.shape[0]
    total = 0
    for k in range(n):
        total += own_end[k] - k - 1 + hi[k] - lo[k]
    pi = np.empty(total, dtype=np.intp)
    pj = np.empty(total, dtype=np.intp)
    r2max = radius * radius
    m = 0
    for k in range(n):
        xk = x[k]
        yk = y[k]
        # Branch-free compaction: write every candidate, keep it by advancing m. In moving water
        # the distance test is a coin flip the branch predictor cannot learn.
        for q in range(k + 1, own_end[k]):
            dx = xk - x[q]
            dy = yk - y[q]
            pi[m] = k
            pj[m] = q
            m += dx * dx + dy * dy < r2max
        for q in range(lo[k], hi[k]):
            dx = xk - x[q]
            dy = yk - y[q]
            pi[m] = k
            pj[m] = q
            m += dx * dx + dy * dy < r2max
    return pi[:m].copy(), pj[:m].copy()


@njit_cached
def density(z, pi, pj, h, mass):
    """ρ_i = Σ m W_poly6, self term included."""
    n = z.shape[0]
    c6 = 4.0 / (math.pi * h**8)
    h2 = h * h
    rho = np.full(n, c6 * h2 * h2 * h2)
    for m in range(pi.shape[0]):
        a = pi[m]
        b = pj[m]
        d = z[a] - z[b]
        q = h2 - (d.real * d.real + d.imag * d.imag)
        if q > 0.0:
            w = c6 * q * q * q
            rho[a] += w
            rho[b] += w
    for k in range(n):
        rho[k] *= mass
    return rho


@njit_cached
def pbf_iteration(z, pi, pj, h, mass, rho0, relaxation, scorr_k, scorr_dq, scorr_n, grad_ref, omega,
                  work_n, work_pairs, clamp, clamped, clamped_previous, previous, weight):
    """One Jacobi PBF density iteration, in place on ``z``; returns the densities it saw.

    ``work_n`` (8, n) and ``work_pairs`` (3, pairs) are scratch arrays the caller reuses across
    iterations (allocating and zeroing them every iteration cost ~10 % of the step). ``clamp``
    (x_lo, y_lo, x_hi, y_hi) keeps the moved particles in that box (np.clip's rule), or is
    empty: the fluid's bounds between iterations, without two more passes over the particles.
    ``clamped`` (complex, n, or empty) accumulates each particle's move by that clamp.
    ``previous`` (complex, n, or empty) is the iterate before ``z`` for the Chebyshev step
    z ← previous + weight·(ẑ − previous), applied before the clamp; it then holds z's old value.
    The clamp's share of each position goes through the same step (``clamped_previous`` holds
    its value one iterate back), so ``clamped`` stays the part of the position the clamp caused.
    """
    n = z.shape[0]
    npairs = pi.shape[0]
    c6 = 4.0 / (math.pi * h**8)
    cs = -30.0 / (math.pi * h**5)
    h2 = h * h
    vol = mass / rho0
    x = work_n[0]
    y = work_n[1]
    gxs = work_n[2]
    gys = work_n[3]
    g2sum = work_n[4]
    lam = work_n[5]
    dx_acc = work_n[6]
    dy_acc = work_n[7]
    gx = work_pairs[0]
    gy = work_pairs[1]
    wpair = work_pairs[2]
    w0 = c6 * h2 * h2 * h2
    rho = np.empty(n)
    for k in range(n):
        x[k] = z[k].real
        y[k] = z[k].imag
        rho[k] = w0
        gxs[k] = 0.0
        gys[k] = 0.0
        g2sum[k] = 0.0
        dx_acc[k] = 0.0
        dy_acc[k] = 0.0
    for m in range(npairs):
        a = pi[m]
        b = pj[m]
        dx = x[a] - x[b]
        dy = y[a] - y[b]
        r2 = dx * dx + dy * dy
        q = h2 - r2
        if q <= 0.0:
            gx[m] = 0.0
            gy[m] = 0.0
            wpair[m] = 0.0
            continue
        w = c6 * q * q * q
        wpair[m] = w
        rho[a] += w
        rho[b] += w
        r = math.sqrt(r2)
        if r < 1e-9:
            ux = math.cos(GOLDEN * a)
            uy = math.sin(GOLDEN * a)
        else:
            inv = 1.0 / r
            ux = dx * inv
            uy = dy * inv
        s = h - r
        g = vol * cs * s * s
        vx = g * ux
        vy = g * uy
        gx[m] = vx
        gy[m] = vy
        gxs[a] += vx
        gys[a] += vy
        gxs[b] -= vx
        gys[b] -= vy
        g2 = g * g
        g2sum[a] += g2
        g2sum[b] += g2
    ref = grad_ref * vol * vol
    soft = relaxation * ref
    for k in range(n):
        rho[k] *= mass
        c = rho[k] / rho0 - 1.0
        if c < 0.0:
            c = 0.0
        lam[k] = -omega * c / (gxs[k] * gxs[k] + gys[k] * gys[k] + g2sum[k] + soft)
    use_scorr = scorr_k > 0.0
    scorr_scale = 0.0
    inv_wdq = 0.0
    if use_scorr:
        qd = h2 - scorr_dq * scorr_dq
        inv_wdq = 1.0 / (c6 * qd * qd * qd)
        scorr_scale = omega * scorr_k / ref
    for m in range(npairs):
        a = pi[m]
        b = pj[m]
        coef = lam[a] + lam[b]
        if use_scorr:
            ratio = wpair[m] * inv_wdq
            power = 1.0
            for _ in range(scorr_n):
                power *= ratio
            coef -= scorr_scale * power
        dx_acc[a] += coef * gx[m]
        dy_acc[a] += coef * gy[m]
        dx_acc[b] -= coef * gx[m]
        dy_acc[b] -= coef * gy[m]
    if previous.shape[0] == n:
        for k in range(n):
            old = previous[k]
            nx = x[k] + dx_acc[k]
            ny = y[k] + dy_acc[k]
            if weight != 1.0:
                nx = old.real + weight * (nx - old.real)
                ny = old.imag + weight * (ny - old.imag)
            previous[k] = complex(x[k], y[k])
            dx_acc[k] = nx - x[k]
            dy_acc[k] = ny - y[k]
            if clamped_previous.shape[0] == n:
                c_now = clamped[k]
                c_old = clamped_previous[k]
                clamped[k] = c_old + weight * (c_now - c_old)
                clamped_previous[k] = c_now
    if clamp.shape[0] == 4:
        x_lo, y_lo, x_hi, y_hi = clamp[0], clamp[1], clamp[2], clamp[3]
        track = clamped.shape[0] == n
        for k in range(n):
            fx = x[k] + dx_acc[k]
            fy = y[k] + dy_acc[k]
            zx = min(max(fx, x_lo), x_hi)
            zy = min(max(fy, y_lo), y_hi)
            z[k] = complex(zx, zy)
            if track:
                clamped[k] += complex(zx - fx, zy - fy)
    else:
        for k in range(n):
            z[k] += complex(dx_acc[k], dy_acc[k])
    return rho


@njit_cached
def xsph(v, z, pi, pj, rho, h, mass, strength):
    """XSPH smoothing with the pair's mean density (momentum-conserving); returns new v."""
    c6 = 4.0 / (math.pi * h**8)
    h2 = h * h
    out = v.copy()
    for m in range(pi.shape[0]):
        a = pi[m]
        b = pj[m]
        d = z[a] - z[b]
        q = h2 - (d.real * d.real + d.imag * d.imag)
        if q <= 0.0:
            continue
        w = strength * mass * c6 * q * q * q * 2.0 / (rho[a] + rho[b])
        dv = w * (v[b] - v[a])
        out[a] += dv
        out[b] -= dv
    return out


@njit_cached
def sph_accelerations(z, v, pi, pj, h, mass, rho0, stiffness, viscosity, clamp_negative, monaghan, central):
    """Müller 2003 pressure + viscosity accelerations and densities (see sph.py)."""
    n = z.shape[0]
    rho = density(z, pi, pj, h, mass)
    p = np.empty(n)
    for k in range(n):
        p[k] = stiffness * (rho[k] - rho0)
        if clamp_negative and p[k] < 0.0:
            p[k] = 0.0
    cs = -30.0 / (math.pi * h**5)
    cv = 40.0 / (math.pi * h**5)
    eta2 = 0.01 * h * h
    acc = np.zeros(n, dtype=np.complex128)
    for m in range(pi.shape[0]):
        a = pi[m]
        b = pj[m]
        d = z[a] - z[b]
        r = math.sqrt(d.real * d.real + d.imag * d.imag)
        if r >= h:
            continue
        if r < 1e-9:
            u = complex(math.cos(GOLDEN * a), math.sin(GOLDEN * a))
        else:
            u = d / r
        inv = 1.0 / (rho[a] * rho[b])
        s = h - r
        if monaghan:
            pp = p[a] / (rho[a] * rho[a]) + p[b] / (rho[b] * rho[b])
        else:
            pp = 0.5 * (p[a] + p[b]) * inv
        f = -mass * pp * cs * s * s * u
        if central:
            vab = v[a] - v[b]
            approach = (vab.real * d.real + vab.imag * d.imag) / (r * r + eta2)
            f += 8.0 * viscosity * mass * inv * approach * cs * s * s * u
        else:
            f += viscosity * mass * inv * cv * s * (v[b] - v[a])
        acc[a] += f
        acc[b] -= f
    return acc, rho

