"""The contact-response pass: what a wall or body does to the velocity of a particle it pushed.

A particle a shape pushed during a substep (its position projected out, along ``normal``) leaves
with velocity (p − x)/dt, then

    v_n ← max(v_n, e · max(−v_n,in, 0))                     restitution e against the approach
    v_t ← v_t · max(0, 1 − μ · max(−v_n,in, 0) / |v_t|)      Coulomb friction μ on the approach

both relative to the shape's velocity at the particle (``vw``: a moving body's; walls are at
rest). The velocity change m·Δv goes, opposite, to the shape it touched: to the wall's entry of
the contact report, or to the body (``BodyCoupling``) at the contact point p − r·n.

``wall_velocity`` and ``fix_impulses`` are the numpy reference; ``contact_velocity_loop`` is
their compiled twin for a PBF substep (numba, resolved by ``backend.kernel``), which also merges
the contacts of the prediction into those of the last projection in the same pass.
"""

from __future__ import annotations

import numpy as np

__all__ = ["contact_velocity_loop", "fix_impulses", "merge_first_contacts", "wall_velocity"]


def wall_velocity(v: np.ndarray, v_in: np.ndarray, normal: np.ndarray, mu: np.ndarray, restitution: float,
                  vw: np.ndarray | None = None):
    """Coulomb friction and restitution for particles whose position a wall corrected.

    ``v`` (complex px/s) is the velocity after the correction, ``v_in`` the one the particle
    approached with; ``normal`` (complex, 0 for no contact) and ``mu`` per particle; ``vw``
    (complex, or None for walls at rest) is the wall's velocity at each particle: both laws act on
    the velocity relative to it. Returns ``v`` (updated in place), the indices of the particles in
    contact and the velocity change each got (complex).
    """
    hit = np.flatnonzero(normal != 0)
    if len(hit) == 0:
        return v, hit, np.zeros(0, dtype=complex)
    n = normal.take(hit)
    vh = v.take(hit)
    vi = v_in.take(hit)
    if vw is not None:
        w = vw.take(hit)
        vh = vh - w
        vi = vi - w
    vn_in = (vi * np.conj(n)).real  # < 0 when the particle was moving into the wall
    vn = (vh * np.conj(n)).real
    vt = vh - vn * n
    lost = np.maximum(-vn_in, 0.0)
    speed_t = np.abs(vt)
    scale = np.maximum(0.0, 1.0 - mu.take(hit) * lost / np.where(speed_t > 0, speed_t, 1.0))
    vn_out = np.maximum(vn, restitution * lost)
    new = vt * scale + vn_out * n
    v[hit] = new if vw is None else new + w
    return v, hit, new - vh


def fix_impulses(hit: np.ndarray, dv: np.ndarray, owner: np.ndarray, p: np.ndarray, normal: np.ndarray,
                 mass: float, radius: float, n_walls: int, coupling, wall_impulse: np.ndarray,
                 ratio: np.ndarray | None = None) -> None:
    """The velocity fix m·Δv of each contact (``hit``: particle indices, ``dv``: their Δv) goes,
    opposite, to the shape it touched: ``owner`` < ``n_walls`` is a wall (``wall_impulse``, in
    place), larger a body's shape (``coupling.add_particle_impulses`` at p − r·n). ``ratio``:
    (n,) each particle's m_i/m when kinds differ in density, or None."""
    if len(hit) == 0:
        return
    o = owner.take(hit)
    jm = mass * dv
    if ratio is not None:
        jm *= ratio.take(hit)
    on_body = np.flatnonzero(o >= n_walls)
    if len(on_body):
        h = hit.take(on_body)
        coupling.add_particle_impulses(o.take(on_body) - n_walls, jm.take(on_body),
                                       p.take(h) - normal.take(h) * radius)
    on_wall = np.flatnonzero((o >= 0) & (o < n_walls))
    if len(on_wall):
        np.add.at(wall_impulse, o.take(on_wall), -jm.take(on_wall))


def merge_first_contacts(last, first):
    """Contacts (normal, mu, vw, owner) of the last projection, with those of the prediction
    (``first``) where the last found none: a particle that touched a wall at any point of the
    substep feels its friction (the last projection alone misses those resting exactly on the
    surface). ``vw`` may be None (shapes at rest) in either."""
    normal, mu, vw, own = last
    normal0, mu0, vw0, own0 = first
    touched = (normal == 0) & (normal0 != 0)
    normal = np.where(touched, normal0, normal)
    mu = np.where(touched, mu0, mu)
    if own0 is not own:
        own = np.where(touched, own0, own)
    if vw is not None or vw0 is not None:
        vw = np.where(touched, 0 if vw0 is None else vw0, 0 if vw is None else vw)
    return normal, mu, vw, own


# -- compiled twin (numba, the ``fast`` extra; compiled lazily by ``backend.compiled_loop``) -----


def contact_velocity_loop(p, x, v_in, dt, normal, mu, vw, own, normal0, mu0, vw0, own0, restitution, mass,
                          radius, n_walls, body_of, cog_world, body_impulses, body_j, body_tau, wall_impulses, ratio):
    """``merge_first_contacts``, the velocity (p − x)/dt, ``wall_velocity`` and ``fix_impulses``
    as one loop over the particles of a PBF substep:

    * a particle with no contact after the last iteration keeps the one it had after the
      prediction (``normal0``, ``mu0``, ``vw0``, ``own0``): it touched a wall during the substep;
    * its velocity is (p − x)/dt, then Coulomb friction (``mu``) and restitution act on it
      relative to the touched shape's velocity ``vw`` (empty arrays: shapes at rest);
    * the velocity change m·Δv goes, opposite, to the shape it touched: a wall
      (``wall_impulses``) or a body's shape (``own`` ≥ ``n_walls``: ``body_impulses``, and to
      the body through ``body_of``, ``body_j``, ``body_tau`` about ``cog_world``); m is ``mass``
      times the particle's ``ratio`` (m_i/m) when that is not empty (kinds of other density).

    Returns the velocities and the merged normals and owners (complex, complex, intp); the merged
    μ is written into ``mu``.
    """
    n = p.shape[0]
    moving = vw.shape[0] == n
    moving0 = vw0.shape[0] == n
    weighted = ratio.shape[0] == n
    v = np.empty(n, dtype=np.complex128)
    normal_out = np.empty(n, dtype=np.complex128)
    own_out = np.empty(n, dtype=np.intp)
    for k in range(n):
        nk = normal[k]
        muk = mu[k]
        ok = own[k]
        wk = vw[k] if moving else 0j
        if nk == 0 and normal0[k] != 0:
            nk = normal0[k]
            muk = mu0[k]
            mu[k] = muk  # the merged μ, as merge_first_contacts reports it
            ok = own0[k]
            wk = vw0[k] if moving0 else 0j
        normal_out[k] = nk
        own_out[k] = ok
        vk = (p[k] - x[k]) / dt
        if nk == 0:
            v[k] = vk
            continue
        vh = vk - wk
        vi = v_in[k] - wk
        vn_in = vi.real * nk.real + vi.imag * nk.imag  # < 0 when moving into the wall
        vn = vh.real * nk.real + vh.imag * nk.imag
        vt = vh - vn * nk
        lost = max(-vn_in, 0.0)
        speed_t = abs(vt)
        scale = max(0.0, 1.0 - muk * lost / (speed_t if speed_t > 0 else 1.0))
        new = vt * scale + max(vn, restitution * lost) * nk
        v[k] = new + wk
        jm = mass * (new - vh)
        if weighted:
            jm = jm * ratio[k]
        if ok >= n_walls:
            c = ok - n_walls
            b = body_of[c]
            arm = (p[k] - nk * radius) - cog_world[b]
            body_impulses[c] -= jm
            body_j[b] -= jm
            body_tau[b] -= arm.real * jm.imag - arm.imag * jm.real
        elif ok >= 0:
            wall_impulses[ok] -= jm
    return v, normal_out, own_out
