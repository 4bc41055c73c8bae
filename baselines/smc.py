"""Sliding-mode control of seed 000: "smc" (eqs 98–118) and the chattering-free "PD plus PD partly" SMC, "smc-cf"
(eqs 123–130).

Sliding surfaces (e = q_d − q, λ > 0 in 1/s, S in rad/s; eqs 84, 86, 87)::

    "pd":   S = λ e + ė
    "pi":   S = λ e + (λ/2)² ∫e dt
    "pid":  S = λ e + ė + (λ/2)² ∫e dt

Control laws (M̂, N̂ = Ĉ q̇ + Ĝ: the nominal model)::

    smc     τ = τ_eq + K · sw(S)                   (eqs 98, 103–108, 113, 118)
    smc-cf  τ = τ_eq + Ka · sw(S) + Kb · S         (eqs 123, 125–130)
    τ_eq = M̂(q) q̈_r + N̂(q, q̇),   q̈_r = q̈_d + λ ė               ("pd")
                                   q̈_r = q̈_d + λ ė + (λ/2)² e    ("pi", "pid")

sw(S) = sgn(S) (``switching="sign"``, eq 97) or sat(S/φ) (``"sat"``, boundary layer φ in rad/s, eq 136).
K, Ka in N·m; Kb in N·m·s/rad; the integral ∫e is updated at each call with the time since the previous call
(the first call after :meth:`reset` does not integrate).

With the exact model and the "pd"/"pid" surfaces, τ_eq makes Ṡ = 0 (the equivalent control) and the closed loop
is M Ṡ = −K sw(S) (− Kb S): S reaches 0 and then e decays with ė = −λe ("pd"), or with the critically damped
(d/dt + λ/2)² ∫e = 0 ("pid"). The "pi" surface has no ė, so Ṡ = λė + (λ/2)² e contains no q̈ and there is no
equivalent control in the strict sense; armbench uses the "pid" τ_eq for it, which gives the same critically
damped error dynamics ë + λ ė + (λ/2)² e = 0 with the switching term acting on S_PI. This choice is ours.

Seed 000's FPGA gains Kp = 250, Kv = 60 (Figure 17, the PD block of the proposed controller, eqs 135, 137) are the
linear part Kb S = Kb λ e + Kb ė of "smc-cf": Kb = Kv = 60 N·m·s/rad and λ = Kp/Kv = 4.1667 1/s (gains.yaml).

Corrections to seed 000 (OCR and typesetting):

- eq 99 (and 107–108, 110–118, 129–130): "τ_eq = [A⁻¹(q) × N(q, q̇) + Ṡ] × A(q)" is read as
  τ_eq = A(q) (q̈_r + A⁻¹(q) N(q, q̇)) = A(q) q̈_r + N(q, q̇), with A = M the inertia matrix and "Ṡ" standing for
  the q̈-free part of Ṡ plus q̈_d, i.e. the acceleration that makes Ṡ = 0 (q̈_r above). Taken literally the
  product is a row vector times a matrix, and Ṡ contains the unmeasured q̈.
- eqs 86, 87, 105, 106, 113, 117, 118, 127, 128: "Σe" is the time integral ∫e dt (the sum times the sample time):
  only then has (λ/2)² Σe the unit of λe.
- eq 94: S = (ẋ − ẋ_d) + λ(x − x_d) is −(ė + λe) in the e = x_d − x convention of eqs 82, 84; armbench uses eq 84's
  sign throughout, so K sgn(S) pushes toward the reference.
- eq 109: the switching part of the PD SMC is K × sgn(λe + ė) (eq 109 drops the sgn; eq 112 has it).
- the equivalent parts printed after eqs 109, 113 and 118 and in eqs 112, 117: the inertia matrix shows A_35 but
  not A_53 (M is symmetric), and the Coriolis vector after eq 118 has five rows; armbench uses the full nominal
  model (M̂, Ĉ, Ĝ of :mod:`armbench.envs.dynamics`).
- eq 135: "U_PID = Kp e + Kv ė" is the PD law of the FPGA's PD block (no integral term).
- eq 129: "K_a · sgn(S) + + K_b · S": one "+".
- eqs 91–92: the reaching-time bound uses η and ζ for the same constant: t_reach ≤ |S(0)|/ζ.
- eq 136 (the FPGA's "sgn"): 1 for S/φ > 1, −1 for S/φ < −1 and (missing in the OCR) S/φ in between, i.e. the
  boundary-layer saturation sat(S/φ); eq 137: "U = k·sgn(s) + k·s" has two different gains, Ka and Kb (eq 125).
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
from armbench.envs.dynamics import RobotModel

SURFACES = ("pd", "pi", "pid")
SWITCHING = ("sign", "sat")


class Switch:
    """The switching function sw(S): ``"sign"`` → sgn(S) (sgn(0) = 0, seed 000 eq 97) or ``"sat"`` → sat(S/φ)
    (boundary layer of half-width φ, same unit as S; seed 000 eq 136)."""

    __slots__ = ("kind", "phi", "_inv_phi")

    def __init__(self, kind: str, phi: float | np.ndarray, n: int, unit: str = "rad/s"):
        self.kind = check_choice("switching", kind, SWITCHING)
        self.phi = gain_vector("phi", phi, n, unit, positive=True)
        self._inv_phi = 1.0 / self.phi

    def __call__(self, s: np.ndarray) -> np.ndarray:
        if self.kind == "sign":
            return np.sign(s)
        return np.minimum(np.maximum(s * self._inv_phi, -1.0), 1.0)


class SlidingModeController(Controller):
    """Seed 000's sliding-mode controller τ = M̂ q̈_r + N̂ + K sw(S) + Kb S (module docstring; Kb = 0: "smc").

    :param model: the controller's nominal model.
    :param lam: sliding-surface slope λ, 1/s (scalar or per joint, > 0).
    :param k: switching gain K, N·m (scalar or per joint, ≥ 0).
    :param kb: linear gain on S, N·m·s/rad (scalar or per joint, ≥ 0; 0 for the classical SMC).
    :param surface: ``"pd"``, ``"pi"`` or ``"pid"``.
    :param switching: ``"sign"`` or ``"sat"``.
    :param phi: boundary-layer half-width φ, rad/s (``"sat"`` only; scalar or per joint, > 0).
    """

    signals = ("s",)

    def __init__(
        self,
        model: RobotModel,
        lam: float | np.ndarray,
        k: float | np.ndarray,
        kb: float | np.ndarray = 0.0,
        surface: str = "pd",
        switching: str = "sign",
        phi: float | np.ndarray = 0.05,
    ):
        self.model = check_model(model)
        n = self.n_dof = int(model.n_dof)
        self.lam = gain_vector("lam", lam, n, "1/s", positive=True)
        self.k = gain_vector("k", k, n, "N·m")
        self.kb = gain_vector("kb", kb, n, "N·m·s/rad")
        self.surface = check_choice("surface", surface, SURFACES)
        self.switch = Switch(switching, phi, n)
        self._ki = (0.5 * self.lam) ** 2  # (λ/2)², 1/s²
        self._integral_on = surface != "pd"
        self._derivative_on = surface != "pi"
        self._linear_on = bool(np.any(self.kb > 0))
        self._clock = StepClock()
        self.integral = np.zeros(n)
        #: the last sliding variable S (rad/s), for diagnostics
        self.s = np.zeros(n)

    def reset(self) -> None:
        self._clock.reset()
        self.integral = np.zeros(self.n_dof)
        self.s = np.zeros(self.n_dof)

    def compute(self, t: float, q: np.ndarray, qd: np.ndarray, ref: Ref) -> np.ndarray:
        _, _, qdd_d, e, ed = checked_errors(self, t, q, qd, ref)
        dt = self._clock.step(t)
        lam_e = self.lam * e
        qdd_r = qdd_d + self.lam * ed
        if self._integral_on:
            if dt > 0.0:
                self.integral += e * dt
            qdd_r += self._ki * e
            s = lam_e + self._ki * self.integral
            if self._derivative_on:
                s += ed
        else:
            s = lam_e + ed
        self.s = s
        tau = self.model.mass_matrix(q) @ qdd_r + self.model.bias(q, qd) + self.k * self.switch(s)
        if self._linear_on:
            tau += self.kb * s
        return tau


class ChatteringFreeSMC(SlidingModeController):
    """Seed 000's chattering-free "PD plus PD partly" SMC (eqs 123–130): τ = τ_eq + Ka sw(S) + Kb S.

    :param model: the controller's nominal model.
    :param lam: sliding-surface slope λ, 1/s (> 0).
    :param ka: switching gain Ka, N·m (≥ 0).
    :param kb: linear gain Kb, N·m·s/rad (≥ 0); Kb S = Kb λ e + Kb ė is the parallel PD part.
    :param surface: ``"pd"``, ``"pi"`` or ``"pid"``.
    :param switching: ``"sign"`` (eq 125) or ``"sat"`` (the FPGA's boundary-layer "sgn", eq 136).
    :param phi: boundary-layer half-width, rad/s (``"sat"`` only).
    """

    def __init__(
        self,
        model: RobotModel,
        lam: float | np.ndarray,
        ka: float | np.ndarray,
        kb: float | np.ndarray,
        surface: str = "pd",
        switching: str = "sat",
        phi: float | np.ndarray = 0.05,
    ):
        super().__init__(model, lam=lam, k=gain_vector("ka", ka, int(check_model(model).n_dof), "N·m"), kb=kb,
                         surface=surface, switching=switching, phi=phi)
        self.ka = self.k
