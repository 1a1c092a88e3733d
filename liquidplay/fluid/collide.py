"""The end of a collision pass: the walls' contacts recorded per particle, then the bounds box.

After the bodies and the static walls have projected the particles (``coupling``, ``boundary``),
each particle a wall pushed takes that wall's contact: its normal, μ = the wall's friction × the
fluid's, its owner (the wall's index in the contact report), and the wall's entry of the report
gets the impulse −m·Δz/dt of the push. Then every particle is clamped into the bounds box; one
the clamp moves by more than ``TOUCH_TOLERANCE`` touches the bound instead (the bounds have the
last word). A particle a shape has just put exactly at its reach of a segment lying on a bound
sits within rounding of the bound too: the shape keeps that contact.

``settle_contacts`` is the numpy reference; ``settle_contacts_loop`` is its compiled twin (numba,
resolved by ``backend.kernel``): the same arithmetic in the same order, without the reference's
dozen temporaries the length of the fluid (eight collision passes a frame).
"""

from __future__ import annotations

import numpy as np

from liquidplay.fluid.boundary import TOUCH_TOLERANCE

__all__ = ["settle_contacts", "settle_contacts_loop"]


def settle_contacts(z, normal, mu, owner, vw, contacts, wall_mu, friction, wall_impulse, per_dt, box,
                    bounds_friction, ratio=None):
    """Record the walls' ``contacts`` (``boundary.Contacts``) and clamp ``z`` (complex px, in
    place) into ``box`` = (x_lo, y_lo, x_hi, y_hi), the bounds less the particle radius.

    ``normal`` (complex), ``mu``, ``owner`` (intp, or None) and ``vw`` (complex, or None) are
    the per-particle contact arrays, updated in place; ``wall_mu`` each wall's friction,
    ``friction`` the fluid's, ``wall_impulse`` (complex, per wall) gets −``per_dt``·Δz of each
    push (``per_dt`` = m/dt, kg/s; times the particle's ``ratio`` m_i/m, (n,), when kinds differ
    in density, or None). Returns ``owner``, allocated (−1 everywhere else) at the
    first wall contact when it was None."""
    n = len(z)
    if len(contacts.particles):
        normal[contacts.particles] = contacts.normal
        mu[contacts.particles] = wall_mu.take(contacts.collider) * friction
        if owner is None:
            owner = np.full(n, -1, dtype=np.intp)
        owner[contacts.particles] = contacts.collider
        if vw is not None:
            vw[contacts.particles] = 0
        push = -per_dt * contacts.displacement
        if ratio is not None:
            push *= ratio.take(contacts.particles)
        np.add.at(wall_impulse, contacts.collider, push)
    x_lo, y_lo, x_hi, y_hi = box
    xr = np.clip(z.real, x_lo, x_hi)
    yr = np.clip(z.imag, y_lo, y_hi)
    hit_x = np.flatnonzero(np.abs(xr - z.real) > TOUCH_TOLERANCE)
    hit_y = np.flatnonzero(np.abs(yr - z.imag) > TOUCH_TOLERANCE)
    if len(hit_x) or len(hit_y):
        normal[hit_x] = np.where(z.real[hit_x] < x_lo, 1.0, -1.0)
        normal[hit_y] = np.where(z.imag[hit_y] < y_lo, 1j, -1j)
        mu[hit_x] = bounds_friction
        mu[hit_y] = bounds_friction
        if owner is not None:
            owner[hit_x] = -1
            owner[hit_y] = -1
        if vw is not None:
            vw[hit_x] = 0
            vw[hit_y] = 0
        z[:] = xr + 1j * yr
    return owner


def settle_contacts_loop(z, normal, mu, owner, vw, particles, collider, contact_normal, displacement, wall_mu,
                         friction, wall_impulse, per_dt, x_lo, y_lo, x_hi, y_hi, bounds_friction, tolerance,
                         ratio):
    """``settle_contacts`` as loops, for numba: ``owner``, ``vw`` and ``ratio`` are empty arrays
    for None (the caller allocates ``owner`` when there are wall contacts), the contacts come as
    their four arrays. Returns nothing; everything is updated in place."""
    n = z.shape[0]
    weighted = ratio.shape[0] == n
    has_owner = owner.shape[0] == n
    has_vw = vw.shape[0] == n
    for m in range(particles.shape[0]):
        k = particles[m]
        c = collider[m]
        normal[k] = contact_normal[m]
        mu[k] = wall_mu[c] * friction
        if has_owner:
            owner[k] = c
        if has_vw:
            vw[k] = 0
        if weighted:
            wall_impulse[c] += ((-per_dt) * displacement[m]) * ratio[k]
        else:
            wall_impulse[c] += (-per_dt) * displacement[m]
    any_hit = False
    for k in range(n):
        x = z[k].real
        y = z[k].imag
        xr = min(max(x, x_lo), x_hi)
        yr = min(max(y, y_lo), y_hi)
        if abs(xr - x) > tolerance or abs(yr - y) > tolerance:
            any_hit = True
            break
    if not any_hit:
        return
    for k in range(n):
        x = z[k].real
        y = z[k].imag
        xr = min(max(x, x_lo), x_hi)
        yr = min(max(y, y_lo), y_hi)
        if abs(xr - x) > tolerance:
            normal[k] = 1.0 if x < x_lo else -1.0
            mu[k] = bounds_friction
            if has_owner:
                owner[k] = -1
            if has_vw:
                vw[k] = 0
        if abs(yr - y) > tolerance:
            normal[k] = 1j if y < y_lo else -1j
            mu[k] = bounds_friction
            if has_owner:
                owner[k] = -1
            if has_vw:
                vw[k] = 0
        # numpy's xr + 1j*yr, signed zeros included: the real part is xr + (0·yr − 1·0).
        z[k] = complex(xr + (0.0 * yr - 0.0), yr)
