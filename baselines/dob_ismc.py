"""Seed 002's nonlinear disturbance observer (eqs 62–72) with its integral sliding-mode controller (eqs 76–90):
"dob-ismc".

Plant (seed eq 61): M(q) q̈ + C(q, q̇) q̇ + G(q) = τ + d, with d the total of model error and external torque.

Disturbance observer (no acceleration measurement; M̂, ĥ = Ĉ q̇ + Ĝ: the nominal model)::

    ż = L(q) [ĥ(q, q̇) − τ − z − p(q̇)],   d̂ = z + p(q̇),   L(q) = X M̂⁻¹(q),   p(q̇) = X q̇     (eqs 67–72)

so that ḋ̂ = L (d − d̂) (eq 62 with L M̂ q̈ = dp/dt, eq 68): for constant d the estimation error obeys
d̃̇ = −X M̂⁻¹(q) d̃. z starts at −X q̇(0) (d̂(0) = 0) and is integrated over the time since the previous call by
the trapezoidal rule (with τ and d̂ held over the step)::

    z_k = z_{k−1} + Δt/2 · X [M̂⁻¹(q_{k−1})(ĥ_{k−1} − τ_{k−1} − d̂_{k−1}) + M̂⁻¹(q_k)(ĥ_k − τ_{k−1} − d̂_{k−1})],
    d̂_k = z_k + X q̇_k

with τ_{k−1} the torque this controller returned at the previous call (clipped to the model's torque limits, as
the plant's drives and the env's action clipping deliver it) and ĥ = Ĉ q̇ + Ĝ. Why trapezoidal: X q̇ integrates
q̈ exactly, so the ż update must integrate M̂⁻¹(ĥ − τ) = M̂⁻¹ d − q̈ to the same order; explicit Euler leaves a
bias ≈ Δt · M q⃛ / 2 amplified by the observer's slowest rate (0.06 N·m, 2%, on the seed-002 sine at 1 ms;
first order in Δt), the trapezoid one of order Δt².

Choice of X (the seed leaves it open, requiring only an invertible matrix with c_ii > 0, eq 71)::

    X = Ω^½ M̂(q_x) Ω^½,   Ω = diag(ω_o),   q_x = ``observer_pose`` (default: all joints at 0 rad)

Why: (1) any symmetric positive definite X makes V = ½ d̃ᵀ X⁻¹ d̃ a Lyapunov function of the error dynamics, with
V̇ = −d̃ᵀ M⁻¹(q) d̃ < 0 for every trajectory q(t) (the seed's "L > 0" condition, made precise), so the estimate of a
constant disturbance converges exponentially from any state; (2) with X proportional to the inertia at a
typical pose, L = X M̂⁻¹(q) ≈ ω_o I near q_x: every joint's estimate is a first-order filter of bandwidth ≈ ω_o
rad/s whatever its inertia (X = ω_o I would give the P-Rob's light wrist joints rates up to 200× faster than its
shoulder, too fast for a 1 ms step, or the shoulder too slow). The worst-case rate is ω_o over the largest
eigenvalue of M̂(q_x)^-½ M̂(q) M̂(q_x)^-½ along the motion. Default ω_o = 20 rad/s: a constant disturbance is
estimated within 2% in ≈ ln(50)/ω_o = 0.2 s near q_x (the acceptance asks for < 1 s; on the seed-002 sine the
P-Rob's slowest rate is 7.5 1/s, 0.5 s to 2%), and sensor noise on q̇ reaches d̂ through X mainly above ω_o. The
step needs Δt · λ_max(X M̂⁻¹) < 2: 0.37 for the P-Rob on that sine at 1 ms (λ_max = 366 1/s).

Integral sliding surface (eq 77, s(0) = 0) and control law (eq 90, in torque: τ = M̂ τ̄)::

    s = c e + ė + k ∫e dt − c e(0) − ė(0)                                    (rad/s)
    τ = M̂(q) (q̈_d + c ė + k e + ζ s + μ sw(s)) + ĥ(q, q̇) − d̂

c (1/s), k (1/s²), ζ (1/s), μ (rad/s²: the seed's law is in the acceleration domain τ̄ = M⁻¹τ, so its gains mean
the same on any arm). sw = sgn (``switching="sign"``, the seed) or sat(s/φ). With the exact model the sliding
variable obeys ṡ = −ζ s − μ sw(s) − M⁻¹ d̃ (eqs 79–87): once the observer has converged (|M⁻¹ d̃| < μ), s reaches 0
and, with sign switching at sample time Δt, stays in the quasi-sliding band |s| ≲ μ Δt.

Corrections to seed 002 (OCR):

- eq 62: the observer state is d̂ (printed "d̊"); eq 63: ḋ̂ = L d̃ with d̃ = d − d̂; eq 66: d̃̇ + L d̃ = h(t)
  (printed "ä + L ä"); eq 67: z = d̂ − P(θ, θ̇) (printed P(θ, θ̂)).
- eq 69: the middle line of the derivation subtracts L M₀ q̈ = X q̈ (eq 68), leaving ż = L[C₀θ̇ + G₀ − τ − z − P].
- eq 70: M⁻¹ is the nominal M₀⁻¹ (the only inertia the observer knows).
- eq 77: e(0), ė(0) are the initial tracking error and its rate (the text says "initial values of θ_i1, θ_i2").
- eq 86 then 90: τ̄_sw = ζ s + μ sign(s) − d̄ with d̄ = M₀⁻¹ d̂, so τ = M₀ τ̄ adds −d̂ (not −M₀ d̂).
- eqs 88–89: the bound is V̇ ≤ −2ζV − √2 (μ − D) V^½ (the seed drops the 2 and √2, and prints −D‖s‖ where the
  Cauchy–Schwarz step gives +D‖s‖; the conclusion, finite-time reaching for μ > D, is unchanged).
- Section IV: "μ = diag(10, 10, 10, 10, 10)" has five entries (six joints: μ = 10 on each); "ξ = diag(6, …)" is ζ.
"""

from __future__ import annotations

import numpy as np
from armbench.baselines.base import Controller, Ref, StepClock, check_model, checked_errors, gain_vector
from armbench.baselines.smc import Switch
from armbench.envs.dynamics import RobotModel


def observer_matrix(model: RobotModel, omega: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """X = Ω^½ M̂(pose) Ω^½ (kg·m²/s): symmetric positive definite (module docstring)."""
    root = np.sqrt(omega)
    x = root[:, None] * np.asarray(model.mass_matrix(pose), dtype=np.float64) * root[None, :]
    return 0.5 * (x + x.T)


class DisturbanceObserver:
    """Seed 002's nonlinear disturbance observer (eqs 67–72) on a nominal model; see the module docstring.

    :param model: the nominal model.
    :param omega: observer bandwidths ω_o, rad/s (scalar or per joint, > 0).
    :param pose: the pose q_x at which X = Ω^½ M̂(q_x) Ω^½ is taken, rad (default all zeros).
    """

    def __init__(self, model: RobotModel, omega: float | np.ndarray = 20.0, pose: np.ndarray | None = None):
        self.model = check_model(model)
        n = self.n_dof = int(model.n_dof)
        self.omega = gain_vector("omega_o", omega, n, "rad/s", positive=True)
        try:
            pose_arr = np.zeros(n) if pose is None else np.array(pose, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"observer_pose must be {n} joint angles (rad), got {pose!r}") from None
        if pose_arr.shape != (n,) or not np.all(np.isfinite(pose_arr)):
            raise ValueError(f"observer_pose must be {n} finite joint angles (rad), got {pose!r}")
        self.pose = pose_arr
        self.x = observer_matrix(model, self.omega, pose_arr)
        self.tau_limit = np.asarray(model.limits.torque, dtype=np.float64)
        self.reset()

    def reset(self) -> None:
        self.z: np.ndarray | None = None
        #: the current estimate d̂, N·m
        self.d_hat = np.zeros(self.n_dof)

    def update(self, dt: float, qd: np.ndarray, m: np.ndarray, h: np.ndarray, tau: np.ndarray | None) -> np.ndarray:
        """Advance by ``dt`` (s) to the measurement (``qd``; ``m`` = M̂(q), ``h`` = ĥ(q, q̇) already evaluated)
        given the torque ``tau`` (N·m) held since the previous update; returns d̂ (N·m)."""
        x = self.x
        m_inv = np.linalg.inv(m)
        if self.z is None:
            self.z = -(x @ qd)
        elif dt > 0.0 and tau is not None:
            # ż = X M̂⁻¹ (ĥ − τ − d̂) (eq 69), trapezoidal over the step with τ and d̂ held
            d_hat = self.d_hat
            rate = self._m_inv_prev @ (self._h_prev - tau - d_hat) + m_inv @ (h - tau - d_hat)
            self.z = self.z + (0.5 * dt) * (x @ rate)
        self._m_inv_prev, self._h_prev = m_inv, h
        self.d_hat = self.z + x @ qd
        return self.d_hat


class DOBIntegralSMC(Controller):
    """Seed 002's anti-disturbance integral sliding-mode controller with its disturbance observer.

    τ = M̂ (q̈_d + c ė + k e + ζ s + μ sw(s)) + ĥ − d̂ (module docstring).

    :param model: the controller's nominal model.
    :param c: surface gain on e, 1/s (> 0).
    :param k: surface gain on ∫e, 1/s² (> 0).
    :param zeta: reaching gain ζ on s, 1/s (≥ 0).
    :param mu: switching gain μ, rad/s² (≥ 0; the bound on the observer's residual M⁻¹ d̃).
    :param switching: ``"sign"`` (the seed) or ``"sat"``.
    :param phi: boundary-layer half-width, rad/s (``"sat"`` only).
    :param omega_o: observer bandwidth, rad/s (> 0).
    :param observer_pose: the pose of X = Ω^½ M̂(q_x) Ω^½, rad (default zeros).
    :param observer: ``False`` runs the ISMC without the observer (d̂ = 0), for ablations.
    """

    signals = ("s", "d_hat")

    def __init__(
        self,
        model: RobotModel,
        c: float | np.ndarray,
        k: float | np.ndarray,
        zeta: float | np.ndarray,
        mu: float | np.ndarray,
        switching: str = "sign",
        phi: float | np.ndarray = 0.05,
        omega_o: float | np.ndarray = 20.0,
        observer_pose: np.ndarray | None = None,
        observer: bool = True,
    ):
        self.model = check_model(model)
        n = self.n_dof = int(model.n_dof)
        self.c = gain_vector("c", c, n, "1/s", positive=True)
        self.k = gain_vector("k", k, n, "1/s²", positive=True)
        self.zeta = gain_vector("zeta", zeta, n, "1/s")
        self.mu = gain_vector("mu", mu, n, "rad/s²")
        self.switch = Switch(switching, phi, n)
        if not isinstance(observer, bool | np.bool_):
            raise ValueError(f"observer must be True or False, got {observer!r}")
        self.use_observer = bool(observer)
        self.observer = DisturbanceObserver(model, omega_o, observer_pose)
        self._tau_limit = self.observer.tau_limit
        self._clock = StepClock()
        self.reset()

    def reset(self) -> None:
        self._clock.reset()
        self.observer.reset()
        self.integral = np.zeros(self.n_dof)
        self._s0 = np.zeros(self.n_dof)
        self._tau_prev: np.ndarray | None = None
        #: the last sliding variable s (rad/s)
        self.s = np.zeros(self.n_dof)

    @property
    def d_hat(self) -> np.ndarray:
        """The observer's current disturbance estimate d̂, N·m."""
        return self.observer.d_hat

    def compute(self, t: float, q: np.ndarray, qd: np.ndarray, ref: Ref) -> np.ndarray:
        _, _, qdd_d, e, ed = checked_errors(self, t, q, qd, ref)
        dt = self._clock.step(t)
        ce = self.c * e
        if self._tau_prev is None:  # first call: s(0) = 0 (eq 77)
            self._s0 = ce + ed
        elif dt > 0.0:
            self.integral += e * dt
        ke = self.k * e
        s = ce + ed + self.k * self.integral - self._s0
        self.s = s
        m = self.model.mass_matrix(q)
        h = self.model.bias(q, qd)
        tau = m @ (qdd_d + self.c * ed + ke + self.zeta * s + self.mu * self.switch(s)) + h
        if self.use_observer:
            tau -= self.observer.update(dt, qd, m, h, self._tau_prev)
        self._tau_prev = np.clip(tau, -self._tau_limit, self._tau_limit)
        return tau
