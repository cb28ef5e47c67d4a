"""Energy and wear, charged for the commanded motion (spec sections 2 and 4)."""
from __future__ import annotations

from numba import njit

from .core import JIT
from .data import *  # noqa: F401,F403  (the slot constants)


@njit(inline='always', **JIT)   # one call site (act): inlined, no reference counts
def charge(S, energy, carry, wear, i, v, w, cmd):
    """Add one tick's energy for forward speed v (m/tick) and turn w (rad/tick): the table of
    Chapter 4 (forward, turning, stationary, +carrying, per second) or Eq. 6.1's polynomial per
    wheel; wear (Eq. 6.10) for the commanded speed ``cmd`` (cm/s) while driving (``energy``,
    ``carry``, ``wear``: the robots' rows).

    Wear (Eq. 6.10) slows the wheels, not the motors: the energy is charged for the speed the
    robot would drive at unworn, ``v / M_c`` (spec section 4). Without wear M_c stays 1."""
    dt = S[S_DT]
    if S[S_ENERGY_POLY] != 0.0:
        m = wear[i]
        s = v / (0.01 * dt) if v > 0 else (abs(w) / dt * S[S_AXLE] / 2 * 100.0 if w != 0 else 0.0)
        if m > 0.0 and m < 1.0:
            s = s / m
        p = S[S_P0] + s * (S[S_P1] + s * (S[S_P2] + s * (S[S_P3] + s * S[S_P4])))
        energy[i] += 2.0 * p * dt
    else:
        e = S[S_E_FWD] if v > 0 else (S[S_E_TURN] if w != 0 else S[S_E_STILL])
        if carry[i] >= 0:
            e += S[S_E_CARRY]
        energy[i] += e * dt
    zeta = S[S_ZETA]
    if zeta > 0 and v > 0:
        wear[i] = max(0.0, wear[i] - cmd * dt / zeta)
