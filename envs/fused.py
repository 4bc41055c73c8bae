"""Compiled pieces of :meth:`TrackingEnv.step <armbench.envs.tracking_env.TrackingEnv.step>`: each fuses a run of
small numpy operations into one call.

Every kernel performs the same IEEE operations in the same order as the numpy code it replaces (compiled without
``fastmath``, :mod:`armbench.envs.dynamics.jit`), so the env's numbers are bit for bit those of the plain
operations: elementwise ``+ − ×``, comparisons and sums of squares accumulated from 0 in joint order.
Transcendental functions (a reference's ``sin``) stay outside, in numpy.

The kernels write into arrays they are given and return scalars: a compiled call that returns an array costs a few
µs more (boxing) than one that fills an ``np.empty`` made by the caller.
"""

from __future__ import annotations

import math

from armbench.envs.dynamics.jit import jit

#: the observation terms' codes in the kernels (the order of ``tracking_env.OBSERVATION_TERMS``)
TERM_CODES = {"q": 0, "qd": 1, "q_ref": 2, "qd_ref": 3, "qdd_ref": 4, "e": 5, "ed": 6, "ie": 7}


@jit
def action_torque(raw, scale, active, a, taus):  # pragma: no cover - compiled
    """Fills ``a`` (k,) with the action ``raw`` (k,) as float64 clipped to [-1, 1], and ``taus`` (3, n), N·m,
    with the joint torque ``tau`` (``a · scale`` on the ``active`` joints, 0 elsewhere) and twice ``tau + 0``
    (the start of a running sum). Returns how many entries were clipped, or -1 if an entry is not finite (``a`` and
    ``taus`` are then meaningless)."""
    k = raw.shape[0]
    n = taus.shape[1]
    for j in range(n):
        taus[0, j] = 0.0
    clipped = 0
    finite = True
    for i in range(k):
        x = float(raw[i])
        if not math.isfinite(x):
            finite = False
        if x < -1.0:
            x = -1.0
            clipped += 1
        elif x > 1.0:
            x = 1.0
            clipped += 1
        a[i] = x
        taus[0, active[i]] = x * scale[i]
    for j in range(n):
        taus[1, j] = taus[0, j] + 0.0
        taus[2, j] = taus[0, j] + 0.0
    return clipped if finite else -1


@jit
def add_torques(tau, extra, out):  # pragma: no cover - compiled
    """Fills ``out`` (3, n), N·m, with ``tau + extra`` and twice ``(tau + extra) + 0`` (the start of a running
    sum)."""
    for j in range(tau.shape[0]):
        x = tau[j] + extra[j]
        out[0, j] = x
        out[1, j] = x + 0.0
        out[2, j] = x + 0.0


@jit
def state_ok(q, qd, speed_limit):  # pragma: no cover - compiled
    """Whether every q (rad) is finite and every |q̇| (rad/s) at most ``speed_limit`` (NaN fails)."""
    for j in range(q.shape[0]):
        if not math.isfinite(q[j]):
            return False
        if not abs(qd[j]) <= speed_limit[j]:
            return False
    return True


@jit
def affine_reference(base, dir_q, dir_qd, dir_qdd, p, v, w, lock, q_lock, out):  # pragma: no cover - compiled
    """Fills ``out`` (3, n; rows rad, rad/s, rad/s²) with a reference of the affine form ``(base + p·dir_q,
    v·dir_qd, w·dir_qdd)``, the joints ``lock`` set to ``q_lock`` at rest."""
    for j in range(base.shape[0]):
        out[0, j] = base[j] + p * dir_q[j]
        out[1, j] = v * dir_qd[j]
        out[2, j] = w * dir_qdd[j]
    for j in lock:
        out[0, j] = q_lock[j]
        out[1, j] = 0.0
        out[2, j] = 0.0


@jit
def finish_step(q, qm, qdm, q_ref, qd_ref, qdd_ref, ie, dt, a, prev, w_error, w_effort, w_rate, terms, active,
                low, high, error, obs):  # pragma: no cover - compiled
    """The end of a control step, in place: ``error = q_ref − q`` (true q, rad), ``ie += error · dt`` (rad·s),
    ``obs`` the observation ``terms`` (codes of :data:`TERM_CODES`) over the ``active`` joints from the measured
    ``qm, qdm``, clipped to [low, high]. Returns the reward
    ``−(w_error ‖e_active‖² + w_effort ‖a‖² + w_rate ‖a − prev‖²)``."""
    n = q.shape[0]
    for j in range(n):
        e = q_ref[j] - q[j]
        error[j] = e
        ie[j] = ie[j] + e * dt[j]
    k = active.shape[0]
    pos = 0
    for term in terms:
        for i in range(k):
            j = active[i]
            if term == 0:
                x = qm[j]
            elif term == 1:
                x = qdm[j]
            elif term == 2:
                x = q_ref[j]
            elif term == 3:
                x = qd_ref[j]
            elif term == 4:
                x = qdd_ref[j]
            elif term == 5:
                x = q_ref[j] - qm[j]
            elif term == 6:
                x = qd_ref[j] - qdm[j]
            else:
                x = ie[j]
            # numpy's maximum then minimum: NaN passes, -0.0 stays
            if x < low[pos]:
                x = low[pos]
            if x > high[pos]:
                x = high[pos]
            obs[pos] = x
            pos += 1
    ee = 0.0
    for i in range(k):
        e = error[active[i]]
        ee += e * e
    aa = 0.0
    dd = 0.0
    for i in range(k):
        aa += a[i] * a[i]
        d = a[i] - prev[i]
        dd += d * d
    return -(w_error * ee + w_effort * aa + w_rate * dd)


@jit
def finish_step_affine(q, qm, qdm, ie, a, prev, rows, p, v, w, lock, q_lock, consts, terms, active, ref, error,
                       obs):  # pragma: no cover - compiled
    """:func:`affine_reference` then :func:`finish_step` in one call: fills ``ref`` (3, n) with the affine
    reference ``(rows[0] + p·rows[1], v·rows[2], w·rows[3])`` (locks set), then ends the step on it. ``consts``
    packs finish_step's float operands: ``dt`` (n), ``low`` and ``high`` (the observation's size each), then the
    weights ``w_error, w_effort, w_rate``. Returns the reward."""
    n = q.shape[0]
    size = obs.shape[0]
    affine_reference(rows[0], rows[1], rows[2], rows[3], p, v, w, lock, q_lock, ref)
    return finish_step(q, qm, qdm, ref[0], ref[1], ref[2], ie, consts[:n], a, prev, consts[n + 2 * size],
                       consts[n + 2 * size + 1], consts[n + 2 * size + 2], terms, active, consts[n:n + size],
                       consts[n + size:n + 2 * size], error, obs)


@jit
def add_disturbance(tau, added, out):  # pragma: no cover - compiled
    """Fills ``out`` (3, n), N·m, with ``tau + added``, ``added + 0`` (the start of its running sum) and
    ``(tau + added) + 0`` (the start of the applied torque's)."""
    for j in range(tau.shape[0]):
        x = tau[j] + added[j]
        out[0, j] = x
        out[1, j] = added[j] + 0.0
        out[2, j] = x + 0.0


@jit
def add_noise(q, qd, std, z, out):  # pragma: no cover - compiled
    """Fills ``out`` (2, n) with ``q + std[0]·z[0]`` (rad) and ``qd + std[1]·z[1]`` (rad/s)."""
    for j in range(q.shape[0]):
        out[0, j] = q[j] + std[0, j] * z[0, j]
        out[1, j] = qd[j] + std[1, j] * z[1, j]


@jit
def friction_torque(neg_viscous, qd, coulomb, smooth_sign, out):  # pragma: no cover - compiled
    """Fills ``out`` (n,), N·m, with ``(−viscous)·q̇ − coulomb·smooth_sign`` (``smooth_sign`` = tanh(q̇/v_s),
    computed by numpy)."""
    for j in range(qd.shape[0]):
        out[j] = neg_viscous[j] * qd[j] - coulomb[j] * smooth_sign[j]


__all__ = ["TERM_CODES", "action_torque", "add_disturbance", "add_noise", "add_torques", "affine_reference",
           "finish_step", "finish_step_affine", "friction_torque", "state_ok"]
