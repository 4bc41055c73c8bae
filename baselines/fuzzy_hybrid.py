"""Seed 003's fuzzy hybrid of switching computed torque and sliding mode with adaptive fuzzy compensators:
"fuzzy-hybrid".

Control law (eq 67 in the closed-loop form the seed analyses, eqs 71–72; e = q_d − q)::

    S = ė + λ e,   q̇_r = q̇_d + λ e,   q̈_r = q̈_d + λ ė                                   (eqs 53–54)
    τ = M̂(q) q̈_r + Ĉ(q, q̇) v + Ĝ(q) + F¹(q, q̇) + F²(q, q̈_r) + F³(q, q̈) + K_D S + W sw(S)

M̂ q̈_r + Ĉ v + Ĝ is the computed-torque part on the reference acceleration, K_D S + W sw(S) the sliding part
(sw = sgn, ``switching="sign"``, or sat(S/φ)); the fuzzy compensators F = F¹ + F² + F³ learn the model error
ΔF (− any external torque). The velocity product v is a choice (``coriolis``):

- ``"measured"`` (default): v = q̇, i.e. N̂(q, q̇) = Ĉ q̇ + Ĝ, the "f(q) q̇q̇ + C(q) q̇² + g(q)" eq 67 prints (the
  computed-torque form). With the exact model S obeys M Ṡ = −K_D S − W sw(S) − (F − ΔF), the CTC-like decoupled
  loop; the Lyapunov function of eq 69 then has the extra term ½ sᵀ Ṁ s, dominated by K_D at moderate speed.
- ``"reference"``: v = q̇_r (Slotine–Li). With s = −S = q̇ − q̇_r the closed loop is exactly
  M ṡ + (C + K_D) s + W sw(s) = F − ΔF (eq 72) and V = ½ sᵀ M s + Σ φᵀφ/(2Γ) (eq 69) has
  V̇ = −sᵀ K_D s − W|s| − sᵀω ≤ 0 up to the approximation error ω (eqs 74–77; Ṁ − 2C skew-symmetric). It costs
  one more model call (Ĉ and Ĝ instead of N̂: ≈ 51 instead of ≈ 42 µs per call on the PUMA,
  benchmarks/bench_controllers.py).

Fuzzy compensators (eqs 62–66): joint j's F^k_j = θ^kᵀ_j ε^k(q_j, x^k_j), a first-type fuzzy system (eq 56) on the
joint's own two inputs (the seed's "SISO" decomposition, eq 61), with x¹ = q̇_j (rad/s), x² = q̈_r,j and
x³ = q̈_j (rad/s²). Fuzzy basis functions ε^l = Π_i μ_{A^l_i}(x_i) / Σ_l Π_i μ_{A^l_i}(x_i) over a full 3 × 3 rule
base per joint and compensator (9 rules, so 27 weights per joint, N·m; ``theta`` has shape (3, n, 3, 3):
compensator k, joint j, set a of q_j, set b of x^k_j):

    R^(a,b): IF q_j is A_a AND x^k_j is B_b THEN F^k_j = θ^k_j,(a,b),    a, b ∈ {N, Z, P}

with Gaussian memberships μ(x) = exp(−((x − c)/δ)²) centred at c ∈ {−a, 0, +a} with width δ = a, where a is
``q_scale`` (rad) for q_j, ``qd_scale`` (rad/s) for q̇_j and ``acc_scale`` (rad/s²) for q̈_r,j and q̈_j. Inputs are
saturated at ±2a before fuzzification (beyond that the outer set dominates anyway; it keeps every basis function
finite and the denominator away from 0).

Adaptation (eq 68, in e = q_d − q terms: s_j = −S_j), with leakage σ and projection onto |θ| ≤ θ_max::

    θ̇^k_j = Γ_k,j (S_j ε^k(q_j, x^k_j) − σ_j θ^k_j),   then θ^k_j ← clip(θ^k_j, −θ_max,j, θ_max,j)

Γ in N·m/rad, σ in 1/s, θ_max in N·m; explicit Euler with the time since the previous call (the first call after
:meth:`reset` does not adapt). The box is a convex set containing the ideal weights if θ_max is large enough, so
the projection keeps the Lyapunov argument; leakage (σ-modification) alone bounds each weight by sup|S_j|/σ_j.

q̈ is not measured: F³'s input is a filtered backward difference of the measured q̇ (first-order low-pass of
bandwidth ``acc_filter`` rad/s, backward Euler). This choice is ours; the seed does not say how q̈ is obtained.

Corrections to seed 003 (OCR and typesetting):

- eq 67: "D^{q̇} q̇_r" is D̂(q) q̈_r; "f(q) q̇q̇ + C(q) q̇²" are the Coriolis and centrifugal torques
  B(q)[q̇q̇] + C(q)[q̇²] = Ĉ(q, q̇) q̇ (default); the closed loop of eq 72, (C + K_D) s, and the passivity step of
  eq 74 hold for Ĉ(q, q̇) q̇_r instead (``coriolis="reference"``).
- eq 67's switching argument sgn(K_v((ẍ − ẍ_d) + λ(ẋ − ẋ_d)) + K_p((ẋ − ẋ_d) + λ(x − x_d))) = sgn(K_v ṡ + K_p s)
  needs the unmeasured q̈; armbench uses K_D S + W sw(S), the switching term of eqs 71–72 and of the proof.
- eq 66: F³'s basis is ε(q, q̈) (printed ε(q, q̇) in its second member).
- eq 68: θ̇ = −Γ s ε holds for s = q̇ − q̇_r; with eq 53's S = −s it is θ̇ = +Γ S ε.
- eq 69: "φ^{13}" is φ³; φ = θ* − θ (printed φ* − φ).
- eqs 53–54: s = (ẋ − ẋ_d) + λ(x − x_d) (the OCR splits it over two equations with "ẋ = (x − x_d)").
- eq 39: the skew-symmetry property is Sᵀ(Ḋ − 2C)S = 0 (printed "Ḋ − 2f + C + G").
- eqs 71–73: the closed loop has M̂ q̈_r on the right (printed "D^q̂_r") and, in the Slotine–Li form, (C + K_D) s
  on the left (printed "(f(q)q̇q̇ + C(q)q̇² + g(q) + K_D) s").
"""

from __future__ import annotations

import numpy as np
from armbench.baselines.base import (
    Controller,
    Ref,
    StepClock,
    check_choice,
    check_model,
    checked_errors,
    gain_vector,
)
from armbench.baselines.smc import Switch
from armbench.envs.dynamics import RobotModel

#: linguistic labels of the three Gaussian sets of every input (centres −a, 0, +a)
LABELS = ("N", "Z", "P")
#: the velocity product of the computed-torque part: Ĉ(q, q̇) q̇ (eq 67 as printed) or Ĉ(q, q̇) q̇_r (Slotine–Li)
CORIOLIS = ("measured", "reference")
_UNIT = np.array([-1.0, 0.0, 1.0])


def memberships(u: np.ndarray) -> np.ndarray:
    """The three normalised memberships (N, Z, P) of ``u`` = x/a, the input in units of its sets' spacing a:
    μ_c = exp(−(u − c)²) / Σ_c' exp(−(u − c')²) for the centres c = −1, 0, +1 (widths 1); shape ``u.shape + (3,)``.
    The controller saturates u at ±2 first (module docstring)."""
    mu = np.exp(-np.square(np.asarray(u, dtype=np.float64)[..., None] - _UNIT))
    return mu / mu.sum(axis=-1, keepdims=True)


def membership(u: np.ndarray, index: int) -> np.ndarray:
    """Membership ``index`` (0: N, 1: Z, 2: P) of :func:`memberships`, shape of ``u``."""
    return memberships(u)[..., index]


class FuzzyHybridController(Controller):
    """Seed 003's fuzzy hybrid switching-CTC / sliding-mode controller (module docstring).

    :param model: the controller's nominal model.
    :param lam: sliding-surface slope λ, 1/s (> 0).
    :param kd: linear gain K_D on S, N·m·s/rad (≥ 0).
    :param w: switching gain W, N·m (≥ 0).
    :param gamma1: adaptation rate of F¹(q, q̇), N·m/rad (≥ 0).
    :param gamma2: adaptation rate of F²(q, q̈_r), N·m/rad (≥ 0).
    :param gamma3: adaptation rate of F³(q, q̈), N·m/rad (≥ 0).
    :param theta_max: projection bound on every weight, N·m (> 0).
    :param sigma: leakage σ, 1/s (≥ 0; 0: projection only).
    :param switching: ``"sign"`` or ``"sat"``.
    :param phi: boundary-layer half-width, rad/s (``"sat"`` only).
    :param q_scale: membership centre spacing and width for q, rad (> 0).
    :param qd_scale: the same for q̇, rad/s (> 0).
    :param acc_scale: the same for q̈_r and q̈, rad/s² (> 0).
    :param acc_filter: bandwidth of the q̈ estimate, rad/s (> 0).
    :param coriolis: ``"measured"``: N̂(q, q̇) = Ĉ(q, q̇) q̇ + Ĝ as eq 67 prints it; ``"reference"``: Ĉ(q, q̇) q̇_r + Ĝ.
    """

    signals = ("s",)

    def __init__(
        self,
        model: RobotModel,
        lam: float | np.ndarray,
        kd: float | np.ndarray,
        w: float | np.ndarray,
        gamma1: float | np.ndarray,
        gamma2: float | np.ndarray,
        gamma3: float | np.ndarray,
        theta_max: float | np.ndarray,
        sigma: float | np.ndarray = 0.0,
        switching: str = "sat",
        phi: float | np.ndarray = 0.05,
        q_scale: float | np.ndarray = 1.0,
        qd_scale: float | np.ndarray = 1.0,
        acc_scale: float | np.ndarray = 5.0,
        acc_filter: float | np.ndarray = 50.0,
        coriolis: str = "measured",
    ):
        self.model = check_model(model)
        n = self.n_dof = int(model.n_dof)
        self.lam = gain_vector("lam", lam, n, "1/s", positive=True)
        self.kd = gain_vector("kd", kd, n, "N·m·s/rad")
        self.w = gain_vector("w", w, n, "N·m")
        self.gamma = np.stack([gain_vector(f"gamma{i}", g, n, "N·m/rad")
                               for i, g in enumerate((gamma1, gamma2, gamma3), start=1)])  # (3, n)
        self.theta_max = gain_vector("theta_max", theta_max, n, "N·m", positive=True)
        self.sigma = gain_vector("sigma", sigma, n, "1/s")
        self.switch = Switch(switching, phi, n)
        self.coriolis = check_choice("coriolis", coriolis, CORIOLIS)
        self._coriolis_reference = coriolis == "reference"
        self.q_scale = gain_vector("q_scale", q_scale, n, "rad", positive=True)
        self.qd_scale = gain_vector("qd_scale", qd_scale, n, "rad/s", positive=True)
        self.acc_scale = gain_vector("acc_scale", acc_scale, n, "rad/s²", positive=True)
        self.acc_filter = gain_vector("acc_filter", acc_filter, n, "rad/s", positive=True)
        # precomputed: inputs z = (q, q̇, q̈_r, q̈) of shape (4, n), their inverse set spacings 1/a (4, n) and
        # saturation bounds ±2a (4, n)
        scales = np.stack([self.q_scale, self.qd_scale, self.acc_scale, self.acc_scale])
        self._inv_width = 1.0 / scales
        self._zmax = 2.0 * scales
        self._zmin = -self._zmax
        self._bound = np.broadcast_to(self.theta_max[None, :, None, None], (3, n, 3, 3)).copy()
        self._lower = -self._bound
        self._gamma4 = self.gamma[:, :, None, None]
        self._gamma_sigma4 = (self.gamma * self.sigma[None, :])[:, :, None, None]
        self._leak_on = bool(np.any(self.sigma > 0))
        self._clock = StepClock()
        self.reset()

    @property
    def n_rules(self) -> int:
        """Rules per joint and compensator (3 × 3)."""
        return len(LABELS) ** 2

    def reset(self) -> None:
        self._clock.reset()
        n = self.n_dof
        #: adaptive weights θ^k_j,(a,b), N·m, shape (3 compensators, n joints, 3 sets of q, 3 sets of x): the
        #: consequent of rule "q_j is LABELS[a] and x^k_j is LABELS[b]"
        self.theta = np.zeros((3, n, 3, 3))
        self._qd_prev: np.ndarray | None = None
        self._alpha_dt = -1.0
        #: the filtered estimate of q̈ (F³'s input), rad/s²
        self.qdd_hat = np.zeros(n)
        self.s = np.zeros(n)
        #: the last compensation F¹ + F² + F³, N·m
        self.f = np.zeros(n)

    def basis(self, z: np.ndarray) -> np.ndarray:
        """Fuzzy basis functions ε, shape (3, n, 3, 3), for the inputs ``z`` = (q, q̇, q̈_r, q̈) of shape (4, n)
        (a float64 array, saturated in place at ±2a).

        With the full grid rule base the normalisation factorises: ε_(a,b) = μ_a(q) μ_b(x) / (Σ_a μ_a(q) Σ_b μ_b(x)).
        """
        np.maximum(z, self._zmin, out=z)
        np.minimum(z, self._zmax, out=z)
        mu = memberships(z * self._inv_width)  # (4, n, 3)
        return mu[0][None, :, :, None] * mu[1:, :, None, :]

    def compute(self, t: float, q: np.ndarray, qd: np.ndarray, ref: Ref) -> np.ndarray:
        _, qd_d, qdd_d, e, ed = checked_errors(self, t, q, qd, ref)
        dt = self._clock.step(t)
        lam = self.lam
        qd_r = qd_d + lam * e
        s = qd_r - qd  # S = ė + λe
        self.s = s
        qdd_r = qdd_d + lam * ed
        qd_prev = self._qd_prev
        if dt > 0.0 and qd_prev is not None:  # filtered backward difference of q̇ (backward Euler low-pass)
            if dt != self._alpha_dt:
                self._alpha_dt = dt
                self._alpha = (dt * self.acc_filter) / (1.0 + dt * self.acc_filter)
                self._inv_dt = 1.0 / dt
            self.qdd_hat += self._alpha * ((qd - qd_prev) * self._inv_dt - self.qdd_hat)
        self._qd_prev = qd.copy()
        eps = self.basis(np.array((q, qd, qdd_r, self.qdd_hat)))
        theta = self.theta
        if dt > 0.0:
            step = (self._gamma4 * (dt * s)[:, None, None]) * eps  # Γ S ε Δt
            if self._leak_on:
                step -= (dt * self._gamma_sigma4) * theta  # − Γ σ θ Δt
            theta += step
            np.minimum(theta, self._bound, out=theta)
            np.maximum(theta, self._lower, out=theta)
        f = (theta * eps).sum(axis=(0, 2, 3))
        self.f = f
        model = self.model
        tau = model.mass_matrix(q) @ qdd_r
        if self._coriolis_reference:
            tau += model.coriolis(q, qd) @ qd_r
            tau += model.gravity(q)
        else:
            tau += model.bias(q, qd)
        tau += f
        tau += self.kd * s
        tau += self.w * self.switch(s)
        return tau
