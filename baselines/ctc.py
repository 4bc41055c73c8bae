"""Computed-torque control, PD ("ctc-pd", seed 001 eq 56) and PID ("ctc-pid", its integral form).

    τ = M̂(q) (q̈_d + Kv ė + Kp e + Ki ∫e dt) + Ĉ(q, q̇) q̇ + Ĝ(q),    e = q_d − q

(M̂, Ĉ, Ĝ: the controller's nominal model; Ĉ q̇ + Ĝ = N̂(q, q̇) of the seeds). Kp in 1/s², Kv in 1/s, Ki in 1/s³:
the gains act on the error's acceleration, so they mean the same on every joint and robot. With the exact model
(M̂ = M, …) the closed loop is, on every joint, ë + Kv ė + Kp e = 0 (PD; stable for Kp, Kv > 0) or
e⃛ + Kv ë + Kp ė + Ki e = 0 (PID; stable when Kv Kp > Ki, Routh–Hurwitz).

The integral is updated at each call with the time since the previous call (∫e ← ∫e + e·Δt; the first call after
:meth:`reset` does not integrate).

Corrections to seed 001 (OCR) — eq 51: e(t) = q_d(t) − q_a(t) ("q_q"); eq 54: U = q̈_d + M⁻¹(q)(N(q, q̇) − τ)
("ä_d", "a"); eq 55: τ = M(q)(q̈_d − U) + N(q, q̇) ("q̇_d"); eq 56 and the text after it: the law is
M(q)(q̈_d + K_v ė + K_p e) + N (the OCR prints K_v twice and "K_p and K_p"); Section IV's gain lists print
"K_p = 70, K_p = 15, K_i = 75": the second is K_v (Table 3 row 3: k_p = 70, k_v = 15, k_i = 75). The PID form,
which the seed uses (Tables 3–4) without printing its law, is the PD law with Ki ∫e added to the outer loop.
"""

from __future__ import annotations

import math

import numpy as np
from armbench.baselines.base import Controller, Ref, StepClock, check_model, checked_errors, gain_vector, plain_state
from armbench.envs.dynamics import RobotModel
from armbench.envs.dynamics.jit import jit


@jit
def outer_loop(q, qd, q_d, qd_d, qdd_d, kv, kp, e, v):  # pragma: no cover - compiled
    """Fills ``e`` with q_d − q (rad) and ``v`` with q̈_d + Kv ė + Kp e (rad/s², ė = q̇_d − q̇), numpy's operations
    in numpy's order; returns Σe + Σė + Σq̈_d, each summed from 0 in joint order as :func:`checked_errors`' check
    sums them (not finite iff an entry is not, or a sum overflows)."""
    se = 0.0
    sed = 0.0
    sa = 0.0
    for j in range(q.shape[0]):
        x = q_d[j] - q[j]
        y = qd_d[j] - qd[j]
        e[j] = x
        v[j] = (qdd_d[j] + kv[j] * y) + kp[j] * x
        se += x
        sed += y
        sa += qdd_d[j]
    return se + sed + sa


class ComputedTorqueController(Controller):
    """PD (``ki = 0``) or PID computed-torque control on a nominal :class:`RobotModel`.

    :param model: the controller's nominal model (never the plant's true parameters).
    :param kp: proportional gains, 1/s² (scalar or per joint, ≥ 0).
    :param kv: derivative gains, 1/s (scalar or per joint, ≥ 0).
    :param ki: integral gains, 1/s³ (scalar or per joint, ≥ 0; 0: PD-CTC).
    """

    def __init__(
        self,
        model: RobotModel,
        kp: float | np.ndarray,
        kv: float | np.ndarray,
        ki: float | np.ndarray = 0.0,
    ):
        self.model = check_model(model)
        n = self.n_dof = int(model.n_dof)
        self.kp = gain_vector("kp", kp, n, "1/s²")
        self.kv = gain_vector("kv", kv, n, "1/s")
        self.ki = gain_vector("ki", ki, n, "1/s³")
        self._integral_on = bool(np.any(self.ki > 0))
        self._clock = StepClock()
        self.integral = np.zeros(n)
        # the per-call fast path: scratch e, v, and M, h filled in place by models that can (GeneratedUrdfModel)
        self._shape = (n,)
        self._e, self._v = np.empty(n), np.empty(n)
        self._terms_into = getattr(model, "mass_matrix_bias_into", None)
        self._m, self._h = np.empty((1, n, n)), np.empty((1, n))

    def reset(self) -> None:
        self._clock.reset()
        self.integral = np.zeros(self.n_dof)

    def compute(self, t: float, q: np.ndarray, qd: np.ndarray, ref: Ref) -> np.ndarray:
        # float64 inputs: e and v by one compiled call (the same bits); anything else, or a failed check, takes the
        # general route, which raises the check's error
        fast = plain_state(q, qd, ref, self._shape) and math.isfinite(
            outer_loop(q, qd, ref[0], ref[1], ref[2], self.kv, self.kp, self._e, self._v))
        if fast:
            e, v = self._e, self._v
        else:
            _, _, qdd_d, e, ed = checked_errors(self, t, q, qd, ref)
            v = qdd_d + self.kv * ed + self.kp * e
        dt = self._clock.step(t)
        if self._integral_on:
            if dt > 0.0:
                self.integral += e * dt
            v += self.ki * self.integral
        if fast and self._terms_into is not None:
            m, h = self._m, self._h
            self._terms_into(q[None], qd[None], m, h)
            tau = m[0].dot(v)  # .dot: matmul's BLAS call, less dispatch
            tau += h[0]
            return tau
        return self.model.mass_matrix(q).dot(v) + self.model.bias(q, qd)
