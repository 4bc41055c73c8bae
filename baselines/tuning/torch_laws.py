"""The control laws of :mod:`armbench.baselines` written again in torch: batched over arms and differentiable in
the gains, for the gradient-descent tuner.

Each law mirrors its numpy controller line for line (same equations, same integral update: ∫e ← ∫e + e·Δt with
Δt the time since the previous call, no update on the first call after :meth:`TorchLaw.reset`), and
``tests/test_tuning.py`` checks that both give the same torque to ~1e-10 N·m for the same inputs and gains, so
the two implementations cannot drift apart:

| name | numpy class | torque (e = q_d − q, M̂, ĥ = Ĉq̇ + Ĝ: the nominal seed model) |
|---|---|---|
| ``pd``, ``pid`` | ``PIDController`` | Kp e + Kv ė + Ki ∫e (+ Ĝ) |
| ``ctc-pd``, ``ctc-pid`` | ``ComputedTorqueController`` | M̂ (q̈_d + Kv ė + Kp e + Ki ∫e) + ĥ |
| ``smc`` | ``SlidingModeController`` | M̂ q̈_r + ĥ + K sw(S) |
| ``smc-cf`` | ``ChatteringFreeSMC`` | M̂ q̈_r + ĥ + Ka sw(S) + Kb S |

The only intended difference: with ``smooth_eps = ε`` (rad/s) the switching function ``"sign"`` becomes the
smooth surrogate tanh(S/ε), so that the cost has a useful gradient; the tuner uses it during tuning only and
evaluates every reported cost with the exact law. ``"sat"`` switching (sat(S/φ)) is already continuous and is
kept as it is.

Gains are tensors broadcastable to the state's shape: (n,) for one gain vector, (B, n) or (B, 1) for one per arm
(e.g. one per particle of a swarm). Gains that are not tuned come from the ``fixed`` mapping given at
construction (the controller's keyword arguments, e.g. from ``gains.yaml``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
import torch
from armbench.envs.dynamics.seed_model import SymbolicRobotModel

Tensor = torch.Tensor


class _FloatParams:
    """The model's parameter vector as Python floats indexed like ``p[..., i]`` (the generated code then
    multiplies tensors by plain numbers: fewer autograd nodes than indexing a parameter tensor)."""

    __slots__ = ("values",)

    def __init__(self, values: np.ndarray):
        self.values = [float(v) for v in values]

    def __getitem__(self, key: Any) -> float:
        return self.values[key[-1]]


class TorchLaw:
    """Base class: a controller's law on batched torch tensors.

    :param model: the controller's nominal model (a seed model, :class:`SymbolicRobotModel`).
    :param fixed: the controller's keyword arguments that are not tuned (gains and options; numbers, per-joint
        lists or strings).
    :param smooth_eps: ε (rad/s) of the surrogate tanh(S/ε) for ``"sign"`` switching; ``None``: exact sign.
    :param dtype: torch dtype (float64 by default).
    """

    #: options read from ``fixed`` with their defaults (as in the numpy classes)
    defaults: ClassVar[dict[str, Any]] = {}

    def __init__(self, model: SymbolicRobotModel, fixed: Mapping[str, Any] | None = None,
                 smooth_eps: float | None = None, dtype: torch.dtype = torch.float64):
        if not isinstance(model, SymbolicRobotModel):
            raise ValueError(f"torch laws need a seed model (SymbolicRobotModel from load_model(robot)), got "
                             f"{type(model).__name__}")
        if smooth_eps is not None and not (np.isfinite(smooth_eps) and smooth_eps > 0):
            raise ValueError(f"smooth_eps must be None or a positive number (rad/s), got {smooth_eps!r}")
        self.model = model
        self.n_dof = int(model.n_dof)
        self.dtype = dtype
        self.smooth_eps = None if smooth_eps is None else float(smooth_eps)
        self.fixed = {**self.defaults, **dict(fixed or {})}
        self._mass, self._bias = model.torch_functions()
        self._p = _FloatParams(model.params.array)
        self.last_mass: Tensor | None = None
        self.last_bias: Tensor | None = None
        self.last_state: tuple[Tensor, Tensor] | None = None
        self.reset()

    # -- helpers -------------------------------------------------------------------------------------------
    def reset(self) -> None:
        """Clear the integral and the step clock (call before every episode)."""
        self._t_prev: float | None = None
        self.integral: Tensor | float = 0.0

    def _dt(self, t: float) -> float:
        t = float(t)
        if self._t_prev is None:
            self._t_prev = t
            return 0.0
        dt = t - self._t_prev
        if not dt >= 0.0:
            raise ValueError(f"t = {t} s is earlier than the previous call's {self._t_prev} s: call reset()")
        self._t_prev = t
        return dt

    def integrate(self, e: Tensor, dt: float) -> Tensor | float:
        """∫e ← ∫e + e·Δt (no update when Δt = 0: the first call after :meth:`reset`); returns ∫e."""
        if dt > 0.0:
            self.integral = self.integral + e * dt
        return self.integral

    def gain(self, name: str, gains: Mapping[str, Tensor]) -> Tensor | float:
        """A gain: the tensor in ``gains`` if tuned, else the fixed value (a float or a (n,) tensor)."""
        if name in gains:
            g = gains[name]
            if not isinstance(g, torch.Tensor):
                return torch.as_tensor(np.asarray(g, dtype=np.float64), dtype=self.dtype)
            return g if g.dtype == self.dtype else g.to(self.dtype)
        value = self.fixed[name]
        arr = np.asarray(value, dtype=np.float64)
        return float(arr) if arr.ndim == 0 else torch.as_tensor(arr, dtype=self.dtype)

    def nominal(self, q: Tensor, qd: Tensor) -> tuple[Tensor, Tensor]:
        """M̂(q) (…, n, n) and ĥ(q, q̇) = Ĉ q̇ + Ĝ (…, n) of the nominal model; kept in :attr:`last_mass`,
        :attr:`last_bias` with the state they were evaluated at (:attr:`last_state`)."""
        m = self._mass(q, self._p)
        h = self._bias(q, qd, self._p)
        self.last_mass, self.last_bias, self.last_state = m, h, (q, qd)
        return m, h

    def switch(self, s: Tensor, phi: Tensor | float, kind: str) -> Tensor:
        """sw(S): sign (or its surrogate tanh(S/ε)) or sat(S/φ)."""
        if kind == "sign":
            return torch.sign(s) if self.smooth_eps is None else torch.tanh(s / self.smooth_eps)
        if kind == "sat":
            return torch.clamp(s / phi, -1.0, 1.0)
        raise ValueError(f"unknown switching {kind!r}; accepted: ['sign', 'sat']")

    def __call__(self, t: float, q: Tensor, qd: Tensor, ref: tuple[Tensor, Tensor, Tensor],
                 gains: Mapping[str, Tensor]) -> Tensor:
        """Joint torques (…, n), N·m, at time ``t`` (s) for state ``q`` (rad), ``qd`` (rad/s) and reference
        ``(q_d, qd_d, qdd_d)`` (rad, rad/s, rad/s²)."""
        raise NotImplementedError


def _matvec(m: Tensor, v: Tensor) -> Tensor:
    return (m @ v.unsqueeze(-1)).squeeze(-1)


class TorchPID(TorchLaw):
    """``pd`` / ``pid``: τ = Kp e + Kv ė + Ki ∫e (+ Ĝ(q) with ``gravity_compensation``)."""

    defaults = {"ki": 0.0, "gravity_compensation": False}

    def __call__(self, t, q, qd, ref, gains):
        dt = self._dt(t)
        q_d, qd_d, _ = ref
        e = q_d - q
        tau = self.gain("kp", gains) * e + self.gain("kv", gains) * (qd_d - qd)
        tau = tau + self.gain("ki", gains) * self.integrate(e, dt)
        if self.fixed["gravity_compensation"]:
            tau = tau + self._bias(q, torch.zeros_like(qd), self._p)  # Ĝ(q) = ĥ(q, 0)
        return tau


class TorchCTC(TorchLaw):
    """``ctc-pd`` / ``ctc-pid``: τ = M̂(q)(q̈_d + Kv ė + Kp e + Ki ∫e) + ĥ(q, q̇)."""

    defaults = {"ki": 0.0}

    def __call__(self, t, q, qd, ref, gains):
        dt = self._dt(t)
        q_d, qd_d, qdd_d = ref
        e = q_d - q
        v = qdd_d + self.gain("kv", gains) * (qd_d - qd) + self.gain("kp", gains) * e
        v = v + self.gain("ki", gains) * self.integrate(e, dt)
        m, h = self.nominal(q, qd)
        return _matvec(m, v) + h


class TorchSMC(TorchLaw):
    """``smc`` / ``smc-cf``: τ = M̂ q̈_r + ĥ + K sw(S) + Kb S (``smc``: Kb = 0; ``smc-cf``: K is ``ka``).

    Surfaces S = λe + ė (``"pd"``), λe + (λ/2)²∫e (``"pi"``), λe + ė + (λ/2)²∫e (``"pid"``); q̈_r = q̈_d + λė
    (+ (λ/2)² e for ``"pi"``/``"pid"``), as :class:`armbench.baselines.smc.SlidingModeController`.
    """

    defaults = {"kb": 0.0, "surface": "pd", "switching": "sign", "phi": 0.05}

    def __init__(self, model, fixed=None, smooth_eps=None, dtype=torch.float64, switch_gain: str = "k"):
        super().__init__(model, fixed, smooth_eps, dtype)
        if switch_gain not in ("k", "ka"):
            raise ValueError(f"switch_gain must be 'k' (smc) or 'ka' (smc-cf), got {switch_gain!r}")
        self.switch_gain = switch_gain
        if self.fixed["surface"] not in ("pd", "pi", "pid"):
            raise ValueError(f"unknown surface {self.fixed['surface']!r}; accepted: ['pd', 'pi', 'pid']")

    def __call__(self, t, q, qd, ref, gains):
        dt = self._dt(t)
        q_d, qd_d, qdd_d = ref
        surface = self.fixed["surface"]
        lam = self.gain("lam", gains)
        e = q_d - q
        ed = qd_d - qd
        qdd_r = qdd_d + lam * ed
        if surface == "pd":
            s = lam * e + ed
        else:
            ki = (0.5 * lam) ** 2
            qdd_r = qdd_r + ki * e
            s = lam * e + ki * self.integrate(e, dt)
            if surface == "pid":
                s = s + ed
        m, h = self.nominal(q, qd)
        sw = self.switch(s, self.gain("phi", gains), self.fixed["switching"])
        return _matvec(m, qdd_r) + h + self.gain(self.switch_gain, gains) * sw + self.gain("kb", gains) * s


#: the torch laws by controller name: (class, constructor extras, values the name fixes)
TORCH_LAWS: dict[str, tuple[type[TorchLaw], dict[str, Any], dict[str, Any]]] = {
    "pd": (TorchPID, {}, {"ki": 0.0}),
    "pid": (TorchPID, {}, {}),
    "ctc-pd": (TorchCTC, {}, {"ki": 0.0}),
    "ctc-pid": (TorchCTC, {}, {}),
    "smc": (TorchSMC, {"switch_gain": "k"}, {"kb": 0.0}),
    "smc-cf": (TorchSMC, {"switch_gain": "ka"}, {}),
}


def make_torch_law(name: str, model: SymbolicRobotModel, fixed: Mapping[str, Any] | None = None,
                   smooth_eps: float | None = None, dtype: torch.dtype = torch.float64) -> TorchLaw:
    """The torch law of controller ``name`` (one of :data:`TORCH_LAWS`).

    :param fixed: the controller's keyword arguments (as for ``make_controller``); values the name fixes
        (e.g. ``ki = 0`` for ``ctc-pd``) are applied on top.
    """
    if name not in TORCH_LAWS:
        raise ValueError(f"controller {name!r} has no torch law; torch laws exist for {list(TORCH_LAWS)} "
                         f"(tune other controllers with method 'pso' or 'spsa')")
    cls, extra, name_fixed = TORCH_LAWS[name]
    return cls(model, {**dict(fixed or {}), **name_fixed}, smooth_eps=smooth_eps, dtype=dtype, **extra)


__all__ = ["TORCH_LAWS", "TorchCTC", "TorchLaw", "TorchPID", "TorchSMC", "make_torch_law"]
