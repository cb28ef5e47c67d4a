"""Energy and wear, charged for the commanded motion (spec sections 2 and 4)."""
from __future__ import annotations

from numba import njit


@njit(cache=True, nogil=True, error_model='numpy')
def charge(S, R, i, v, w, cmd):
    """Add one tick's energy for forward speed v (m/tick) and turn w (rad/tick): the table of
    Chapter 4 (forward, turning, stationary, +carrying, per second) or Eq. 6.1's polynomial per
    wheel; wear (Eq. 6.10) for the commanded speed ``cmd`` (cm/s) while driving."""
    charge_in(S, R.energy, R.carry, R.wear, i, v, w, cmd)


@njit(cache=True, nogil=True, error_model='numpy')
def charge_in(S, energy, carry, wear, i, v, w, cmd):
    """:func:`charge` on the robots' arrays (see :func:`physics.free_in`).

    Wear (Eq. 6.10) slows the wheels, not the motors: the energy is charged for the speed the
    robot would drive at unworn, ``v / M_c`` (spec section 4). Without wear M_c stays 1."""
    dt = S.dt
    if S.energy_poly:
        m = wear[i]
        s = v / (0.01 * dt) if v > 0 else (abs(w) / dt * S.axle / 2 * 100.0 if w != 0 else 0.0)
        if m > 0.0 and m < 1.0:
            s = s / m
        p = S.p0 + s * (S.p1 + s * (S.p2 + s * (S.p3 + s * S.p4)))
        energy[i] += 2.0 * p * dt
    else:
        e = S.e_fwd if v > 0 else (S.e_turn if w != 0 else S.e_still)
        if carry[i] >= 0:
            e += S.e_carry
        energy[i] += e * dt
    if S.zeta > 0 and v > 0:
        wear[i] = max(0.0, wear[i] - cmd * dt / S.zeta)
