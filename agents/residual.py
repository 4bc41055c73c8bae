"""Residual policy learning on a baseline controller: :class:`ResidualWrapper` and :func:`make_residual_env`.

The base controller runs as the env's sub-step controller (:mod:`armbench.envs.substep`) at every physics step
(1 ms) from the measured state; the agent's action a ∈ [-1, 1]^k (k active joints) is held over its control
period (the env's ``control_dt``, 10 ms by default) and the wrapper's sub-step controller
(:class:`ResidualDrive`) applies, on each active joint j::

    τ_base,j  = clip(base_j(t, q_meas, q̇_meas, ref), ±τ_max,j)        (the drive saturates the base alone too)
    τ_res,j   = alpha · τ_max,j · a_j · g_j   (held)                     (|τ_res,j| ≤ alpha · τ_max,j always)
    τ_total,j = clip(τ_base,j + τ_res,j, ±τ_max,j)                      (the drive's saturation)

with the gate g_j of the residual mode (:data:`RESIDUAL_MODES`):

- ``"gated"`` (default with a base): g_j = min(1, (|e_j| + |E_j| / T_i) / gate_j), e_j = q_ref,j − q_meas,j the
  measured error the agent's observation holds at the start of the control period, E_j the sum of those errors
  times the control period since the reset (a running ∫e), T_i = ``gate_integral_time`` (g is held with the
  action, so sensor noise does not switch the residual at every physics step). The residual's authority vanishes
  with the error: exploration noise or a small bias of the policy cannot create an error floor near a precise
  base, while a disturbance that drives the error up meets a growing bound, and one that persists keeps it
  through E after the residual has cancelled it (what an integral term does; without it the residual could only
  stiffen the base, never remove a constant disturbance's error). ``gate="auto"`` (default) sets each joint's
  gate from the base's own position stiffness K_j (∂τ_base,j / ∂e_j at the reference's start, by central
  differences of 1 mrad): gate_j = alpha τ_max,j / (κ K_j), κ = :data:`GATE_STIFFNESS`, so that below the gate
  |τ_res,j| ≤ κ K_j (|e_j| + |E_j| / T_i): the residual's proportional gain never exceeds κ times the base's,
  whatever the policy does. A number gives one gate for all joints, rad.
- ``"torque"``: g_j = 1, the plain additive residual (pure RL, ``base="none"``, always uses it).

In either mode a zero action is exactly the base: τ_res = 0 and τ_total = τ_base, bit for bit. The inner env's own
action is always 0, so the env's saturation never adds anything. ``base="none"`` is pure RL through the same
interface (τ_base = 0; ``alpha`` then defaults to 1, the full torque range).

Observation (float32; :attr:`ResidualWrapper.observation_terms` lists them in order):

- ``"scaled"`` (default): the env's terms (q, q̇, q_ref, q̇_ref, q̈_ref, e, ė, ∫e over the active joints) with
  fixed scales (:data:`OBSERVATION_SCALES`): q, q_ref, q̇, q̇_ref, q̈_ref divided by their scale; e, ė, ∫e and
  the base's sliding variable S as asinh(x / scale), linear below the scale (10 µrad for e) and logarithmic above
  it, so that a 0.03 mrad error (1.8) and a 1 rad error (12) are both a few units from 0; then τ_base / τ_max.
  No episode phase (the agent cannot learn a time-indexed bias), no running statistics (VecNormalize does not
  normalise it).
- ``"raw"``: the env's terms in SI units, τ_base / τ_max, S, the episode phase t / T; normalised by VecNormalize
  during training (the layout of runs made before the scaled observation).

τ_base and S in the reset observation are those the base computes at the reset state: the wrapper calls the base
once there and resets it again, so its internal state at the first step is the one the env's reset left.

Reward (``reward``): with e the true error at the end of the step over the active joints and a, Δa the residual
action and its change:

- ``"log"`` (default): r = − log(1 + mean_j (e_j / e0)²) − w_effort ‖a‖² − w_rate ‖Δa‖², e0 = ``error_scale``
  (0.1 mrad by default). Its slope does not vanish near a precise base the way the quadratic's does: halving the
  error gains about log 4 ≈ 1.4 per step at any error above e0. The log is of the joints' mean square, not a mean
  of per-joint logs: the latter is scale-free per joint, so it pays to cut two joints' errors fourfold while
  another's grows sevenfold (a PPO residual on the PUMA learned exactly that, RMS 4× worse than its base at a
  better reward); the mean square trades joints as the RMS does.
- ``"quadratic"``: the env's r = − (w_error ‖e‖² + w_effort ‖a‖² + w_rate ‖Δa‖²).

The weights are the env's (``reward_weights``). On divergence the remaining steps of the episode (and the
diverging one) are charged at an error of :data:`DIVERGED_ERROR` (π/2 rad) on every active joint (quadratic: plus
the env's −100). Without that term ending the episode early by divergence costs less than tracking badly for its
rest (P-Rob: ~480 per step under ctc-pd with the payload), and a first pure-SAC run on the P-Rob scored best by
diverging early.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from armbench.baselines.base import check_choice
from armbench.core.errors import is_finite_real
from gymnasium import spaces

#: the error (rad, every active joint) a diverged episode is charged for each of its remaining steps
DIVERGED_ERROR = np.pi / 2
#: default residual bound, fraction of each torque limit: residual bases / pure RL
DEFAULT_ALPHA = {"residual": 0.2, "none": 1.0}
RESIDUAL_MODES = ("gated", "torque")
OBSERVATION_MODES = ("scaled", "raw")
REWARD_MODES = ("log", "quadratic")
#: the gated residual's full-authority error: "auto" (from the base's stiffness, :data:`GATE_STIFFNESS`) or rad
DEFAULT_GATE: float | str = "auto"
#: κ of ``gate="auto"``: the residual's largest proportional gain, as a multiple of the base's stiffness
GATE_STIFFNESS = 1.0
#: T_i of the gate's integral term, s (0: the gate sees |e| only, as runs made before it)
DEFAULT_GATE_INTEGRAL_TIME = 0.5
#: the position step of the base's stiffness estimate (central differences), rad
STIFFNESS_STEP = 1e-3
#: e0 of the log reward, rad
DEFAULT_ERROR_SCALE = 1e-4
#: the scaled observation's fixed scales (SI units of each term), the same for both robots. The asinh terms map
#: 1 µrad … 1 rad of error to 0.1 … 12 (PUMA nominal under ctc-pd: ~0.03 mrad RMS, i.e. ~1.8; P-Rob under a
#: constant torque: ~2 rad peak, i.e. ~13), ė over 10 µrad/s … 10 rad/s, ∫e over 1 µrad·s … 10 rad·s likewise
OBSERVATION_SCALES: dict[str, float] = {"q": 1.0, "qd": 1.0, "q_ref": 1.0, "qd_ref": 1.0, "qdd_ref": 10.0,
                                        "e": 1e-5, "ed": 1e-4, "ie": 1e-6, "s": 1e-4, "tau_base": 1.0}
#: the terms of the scaled observation taken as asinh(x / scale) (the others: x / scale)
LOG_SCALED_TERMS = ("e", "ed", "ie", "s")


def default_alpha(base: str) -> float:
    """The default residual bound (fraction of the torque limit) for ``base``."""
    return DEFAULT_ALPHA["none"] if base == "none" else DEFAULT_ALPHA["residual"]


def default_residual(base: str) -> str:
    """The default residual mode for ``base``: ``"gated"`` with a base, ``"torque"`` for pure RL."""
    return "torque" if base == "none" else "gated"


def tracking_costs(e: np.ndarray, error_scale: float = DEFAULT_ERROR_SCALE) -> np.ndarray:
    """The log reward's tracking cost log(1 + mean_j (e_j / e0)²) of errors ``e`` (rad) over their last axis (the
    joints), ≥ 0: one per row of a batch (the same bits as :func:`tracking_cost` of each row)."""
    x = np.asarray(e, dtype=np.float64) / error_scale
    return np.log1p(np.mean(x * x, axis=-1))


def tracking_cost(e: np.ndarray, error_scale: float = DEFAULT_ERROR_SCALE) -> float:
    """The log reward's tracking cost log(1 + mean_j (e_j / e0)²) of the joints' errors ``e`` (rad, 1-D), ≥ 0."""
    return float(tracking_costs(e, error_scale))


def action_costs(a: np.ndarray, prev: np.ndarray, weights: Mapping[str, float]) -> np.ndarray:
    """w_effort ‖a‖² + w_rate ‖a − prev‖² over the last axis of actions ``a`` and the previous ones (one per row of a
    batch, the same bits as a single row's: numpy's sums, not a BLAS dot, whose order may differ by shape)."""
    d = a - prev
    return weights["effort"] * np.sum(a * a, axis=-1) + weights["rate"] * np.sum(d * d, axis=-1)


def _positive(name: str, value: Any, unit: str) -> float:
    if not (is_finite_real(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0 ({unit}), got {value!r}")
    return float(value)


class ResidualDrive:
    """The residual wrapper's sub-step controller: the base's drive (clipped, locked joints zeroed) plus the held
    residual, clipped at the limits; it logs both torques of every physics step.

    :param base: the base's :class:`~armbench.baselines.ControllerDrive`, or ``None`` (pure RL: τ_base = 0).
    :param torque_limit: each joint's limit, N·m (n,).
    """

    def __init__(self, base: Any, torque_limit: np.ndarray):
        self.base = base
        self._limit = np.asarray(torque_limit, dtype=np.float64)
        #: the residual torque held over the control period (gate applied), N·m (n,)
        self.residual = np.zeros_like(self._limit)
        #: the base's torque of the last physics step, N·m (n,)
        self.tau_base = np.zeros_like(self._limit)
        self.log_base: list[np.ndarray] = []
        self.log_total: list[np.ndarray] = []

    def reset(self) -> None:
        if self.base is not None:
            self.base.reset()

    def torque(self, t: float, q: np.ndarray, qd: np.ndarray, ref: Any) -> np.ndarray:
        limit = self._limit
        tau_base = self.base.torque(t, q, qd, ref) if self.base is not None else np.zeros_like(limit)
        total = np.clip(tau_base + self.residual, -limit, limit)
        self.tau_base = tau_base
        self.log_base.append(tau_base)
        self.log_total.append(total)
        return total


class ResidualWrapper(gym.Wrapper):
    """A bounded residual torque on top of a baseline controller (module docstring).

    :param env: an armbench tracking env (``TrackingEnv``, possibly wrapped by ``gym.make``); its sub-step
        controller is this wrapper's :class:`ResidualDrive`.
    :param base: a controller name of :mod:`armbench.baselines` (``"ctc-pd"``, ``"smc"``, …), ``"none"`` (pure RL),
        or a ready :class:`~armbench.baselines.Controller` object.
    :param alpha: residual bound as a fraction of each joint's torque limit, in (0, 1]; ``None`` → 0.2 with a base,
        1.0 without.
    :param gains: overrides of the base's default gains (``baselines/gains.yaml``); only with a base name.
    :param model: the base's model with a base name: ``"plant"`` (the env's plant's own nominal model) or
        ``"paper"`` (:data:`armbench.envs.dynamics.CONTROLLER_MODELS`).
    :param residual: ``"gated"`` or ``"torque"`` (:data:`RESIDUAL_MODES`); ``None`` → gated with a base, torque
        without (pure RL cannot be gated: its torque must hold the arm at zero error).
    :param gate: the gated residual's full-authority error: ``"auto"`` (each joint's from the base's stiffness) or
        a number, rad.
    :param gate_integral_time: T_i of the gate's integral term, s (0: |e| alone).
    :param observation: ``"scaled"`` or ``"raw"`` (:data:`OBSERVATION_MODES`).
    :param reward: ``"log"`` or ``"quadratic"`` (:data:`REWARD_MODES`).
    :param error_scale: e0 of the log reward, rad.
    """

    def __init__(self, env: gym.Env, base: Any = "ctc-pd", alpha: float | None = None,
                 gains: Mapping[str, Any] | None = None, model: str = "plant", *, residual: str | None = None,
                 gate: float | str = DEFAULT_GATE, gate_integral_time: float = DEFAULT_GATE_INTEGRAL_TIME,
                 observation: str = "scaled", reward: str = "log", error_scale: float = DEFAULT_ERROR_SCALE):
        super().__init__(env)
        inner = env.unwrapped
        for attr in ("set_substep_controller", "limits", "active", "observation_terms", "reference", "episode_steps"):
            if not hasattr(inner, attr):
                raise ValueError(f"env must be an armbench TrackingEnv (missing {attr!r}), got {type(inner).__name__}")
        self.base_name, self.controller = self._make_base(base, inner, gains, model)
        alpha = default_alpha(self.base_name) if alpha is None else alpha
        if isinstance(alpha, bool) or not isinstance(alpha, (int, float)) or not (0.0 < float(alpha) <= 1.0):
            raise ValueError(f"alpha must be a number in (0, 1] (residual bound, fraction of the torque limit), "
                             f"got {alpha!r}")
        self.alpha = float(alpha)
        mode = default_residual(self.base_name) if residual is None else residual
        self.residual_mode = check_choice("residual", mode, RESIDUAL_MODES)
        if self.residual_mode == "gated" and self.controller is None:
            raise ValueError("residual 'gated' needs a base controller (with base='none' the residual is the whole "
                             "torque); use residual='torque'")
        if gate != "auto":
            _positive("gate", gate, "rad, or 'auto'")
        if not (is_finite_real(gate_integral_time) and gate_integral_time >= 0):
            raise ValueError(f"gate_integral_time must be a finite number >= 0 (s), got {gate_integral_time!r}")
        self.gate_integral_time = float(gate_integral_time)
        self.observation_mode = check_choice("observation", observation, OBSERVATION_MODES)
        self.reward_mode = check_choice("reward", reward, REWARD_MODES)
        self.error_scale = _positive("error_scale", error_scale, "rad")
        self._inner = inner
        n = inner.n_dof
        self._active = np.asarray(inner.active, dtype=np.intp)
        self._limit = np.asarray(inner.limits.torque, dtype=np.float64)
        self._res_scale = np.zeros(n)
        self._res_scale[self._active] = self.alpha * self._limit[self._active]
        self._has_s = self.controller is not None and "s" in getattr(self.controller, "signals", ())
        k = self._active.size
        terms = [*inner.observation_terms]
        if self.base_name != "none":
            terms.append("tau_base")
        if self._has_s:
            terms.append("s")
        if self.observation_mode == "raw":
            terms.append("phase")
        #: the observation's terms, in order (each over the active joints except "phase", a scalar)
        self.observation_terms = tuple(terms)
        size = k * sum(1 for t in terms if t != "phase") + ("phase" in terms)
        bound = float(np.max(np.abs(env.observation_space.high)))
        self.observation_space = spaces.Box(-bound, bound, (size,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (k,), dtype=np.float32)
        self._zero_action = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
        self._prev_action = np.zeros(k)
        self._scales = self._observation_scales(k)
        self._reset_s: np.ndarray | None = None
        base_drive = None
        if self.controller is not None:
            from armbench.baselines import ControllerDrive

            base_drive = ControllerDrive.for_env(self.controller, env)
        self.drive = ResidualDrive(base_drive, self._limit)
        #: each joint's gate, rad (n,): the full-authority error of the gated residual (inf on inactive joints)
        self.gate = np.full(n, np.inf)
        if self.residual_mode == "gated":
            self.gate[self._active] = self._auto_gate() if gate == "auto" else float(gate)
        #: the gate's running ∫e (rad·s, n): the errors seen at the control periods' starts times the period
        self._gate_integral = np.zeros(n)
        inner.set_substep_controller(self.drive)

    # -- construction ---------------------------------------------------------------------------------------------
    @staticmethod
    def _make_base(base: Any, inner: Any, gains: Mapping[str, Any] | None, model: str) -> tuple[str, Any]:
        from armbench.baselines import CONTROLLERS, make_controller

        if isinstance(base, str):
            if base == "none":
                if gains:
                    raise ValueError(f"gains {dict(gains)} given with base='none' (pure RL has no controller)")
                return "none", None
            if base not in CONTROLLERS:
                raise ValueError(f"unknown base {base!r}; accepted: {['none', *CONTROLLERS]}")
            return base, make_controller(base, inner.controller_model(model), **dict(gains or {}))
        if callable(getattr(base, "compute", None)) and callable(getattr(base, "reset", None)):
            if gains:
                raise ValueError("gains can only be given with a base controller name, not a controller object")
            return type(base).__name__, base
        raise ValueError(f"base must be a controller name ({['none', *CONTROLLERS]}) or a Controller, got {base!r}")

    def base_stiffness(self) -> np.ndarray:
        """The base's position stiffness K_j = ∂τ_base,j / ∂e_j on the active joints (N·m/rad, (k,)): the base,
        reset, computes once on the reference's start (at rest on it, zero error), then one physics step later on
        that reference with joint j's measured position moved by ±:data:`STIFFNESS_STEP` (central differences). The
        first call sets what a law initialises from the first sample (an integral sliding surface starts at 0
        whatever the error), so K is the law's response to an error that appears, as a disturbance makes one."""
        inner, drive = self._inner, self.drive.base
        dt = float(inner.physics_dt)
        ref0, ref1 = inner.reference(0.0), inner.reference(dt)
        q0, qd0 = np.array(ref0[0], dtype=np.float64), np.array(ref0[1], dtype=np.float64)
        k = np.empty(self._active.size)
        for m, j in enumerate(self._active):
            tau = []
            for sign in (1.0, -1.0):  # e_j = −sign·step
                drive.reset()
                drive.torque(0.0, q0.copy(), qd0.copy(), ref0)
                q = np.array(ref1[0], dtype=np.float64)
                q[j] += sign * STIFFNESS_STEP
                tau.append(float(drive.torque(dt, q, np.array(ref1[1], dtype=np.float64), ref1)[j]))
            k[m] = (tau[1] - tau[0]) / (2.0 * STIFFNESS_STEP)
        drive.reset()
        return k

    def _auto_gate(self) -> np.ndarray:
        """``gate="auto"``: alpha τ_max,j / (κ K_j) on the active joints, rad."""
        k = self.base_stiffness()
        bad = [int(j) for j, v in zip(self._active, k, strict=True) if not (np.isfinite(v) and v > 0)]
        if bad:
            raise ValueError(f"gate='auto': the base {self.base_name!r} has no positive position stiffness on "
                             f"joint(s) {bad} (K = {np.round(k, 6).tolist()} N·m/rad); give the gate in rad")
        return self._res_scale[self._active] / (GATE_STIFFNESS * k)

    def _observation_scales(self, k: int) -> tuple[np.ndarray, np.ndarray] | None:
        """(divisor, asinh mask) per entry of the scaled observation; ``None`` for the raw one."""
        if self.observation_mode != "scaled":
            return None
        div, log = [], []
        for term in self.observation_terms:
            div.append(np.full(k, OBSERVATION_SCALES[term]))
            log.append(np.full(k, term in LOG_SCALED_TERMS))
        return np.concatenate(div), np.concatenate(log)

    # -- gym API --------------------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if self.controller is not None:
            self.controller.reset()
        self.drive.residual = np.zeros_like(self._limit)
        self._gate_integral = np.zeros_like(self._limit)
        self._prev_action = np.zeros(self._active.size)
        self.drive.tau_base = np.zeros_like(self._limit)
        obs, info = self.env.reset(seed=seed, options=options)
        self._reset_s = None
        if self.drive.base is not None:
            # the base's torque at the reset state, then its reset again: its first step starts as the env left it
            inner = self._inner
            q, qd = inner.measured_state
            self.drive.tau_base = self.drive.base.torque(0.0, np.array(q), np.array(qd), inner.reference(0.0))
            if self._has_s:
                self._reset_s = np.array(self.controller.s, dtype=np.float64)
            self.drive.base.reset()
        return self._observation(obs), info

    def step(self, action):
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be {self.action_space.shape[0]} finite values in [-1, 1] (residual "
                             f"torque / (alpha · torque limit) of joints {self._active.tolist()}), got {action!r}")
        a = np.clip(a, -1.0, 1.0)
        act = self._active
        residual = np.zeros_like(self._limit)
        residual[act] = a * self._res_scale[act]
        gate = np.ones_like(self._limit)
        if self.residual_mode == "gated":  # from the error the agent observed at the period's start
            inner = self._inner
            error = inner.reference(inner.time)[0] - inner.measured_state[0]
            self._gate_integral = self._gate_integral + error * inner.control_dt
            size = np.abs(error[act])
            if self.gate_integral_time > 0:
                size = size + np.abs(self._gate_integral[act]) / self.gate_integral_time
            gate[act] = np.minimum(1.0, size / self.gate[act])
        self.drive.residual = residual * gate
        self.drive.log_base, self.drive.log_total = [], []
        obs, reward, terminated, truncated, info = self.env.step(self._zero_action)
        self._reset_s = None
        inner = self._inner
        action_cost = float(action_costs(a, self._prev_action, inner.reward_weights))
        diverged = bool(terminated and info.get("diverged", False))
        remaining = max(inner.episode_steps - int(round(inner.time / inner.control_dt)), 0) if diverged else 0
        if self.reward_mode == "log":
            e = np.asarray(info["tracking_error"], dtype=np.float64)[self._active]
            reward = -tracking_cost(e, self.error_scale) - action_cost
            if diverged:
                reward -= (remaining + 1) * tracking_cost(np.full(1, DIVERGED_ERROR), self.error_scale)
        else:
            reward = float(reward) - action_cost
            if diverged:
                reward -= remaining * inner.reward_weights["error"] * self._active.size * DIVERGED_ERROR**2
        self._prev_action = a
        info = dict(info)
        info["residual_torque"] = self.drive.residual.copy()  # N·m, held over the period (gate applied)
        info["residual_gate"] = gate                          # g of every joint (1 in "torque" mode)
        info["base_torque_steps"] = np.array(self.drive.log_base)    # (physics steps, n), N·m, after the base's clip
        info["total_torque_steps"] = np.array(self.drive.log_total)  # (physics steps, n), N·m, sent to the env
        return self._observation(obs), reward, terminated, truncated, info

    def _observation(self, obs: np.ndarray) -> np.ndarray:
        a = self._active
        parts = [np.asarray(obs, dtype=np.float64)]
        if self.controller is not None:
            parts.append(self.drive.tau_base[a] / self._limit[a])
        if self._has_s:
            s = self._reset_s if self._reset_s is not None else self.controller.s
            parts.append(np.asarray(s, dtype=np.float64)[a])
        inner = self._inner
        bound = self.observation_space.high[0]
        if self._scales is not None:
            div, log = self._scales
            x = np.concatenate(parts) / div
            out = np.where(log, np.arcsinh(x), x)
        else:
            parts.append(np.array([inner.time / (inner.episode_steps * inner.control_dt)]))
            out = np.concatenate(parts)
        return np.clip(out, -bound, bound).astype(np.float32)

    def close(self):
        self._inner.set_substep_controller(None)
        super().close()


def make_residual_env(robot: str, scenario: str, base: Any = "ctc-pd", *, alpha: float | None = None,
                      gains: Mapping[str, Any] | None = None, model: str = "plant", backend: str = "pybullet",
                      control_dt: float = 0.01, residual: str | None = None, gate: float | str = DEFAULT_GATE,
                      gate_integral_time: float = DEFAULT_GATE_INTEGRAL_TIME, observation: str = "scaled",
                      reward: str = "log", error_scale: float = DEFAULT_ERROR_SCALE,
                      **env_overrides: Any) -> ResidualWrapper:
    """The scenario env of ``robot`` (``armbench.envs.scenarios``) on ``backend``, wrapped by :class:`ResidualWrapper`.
    """
    from armbench.envs.scenarios import make_scenario_env

    env = make_scenario_env(robot, scenario, backend=backend, control_dt=control_dt, **env_overrides)
    return ResidualWrapper(env, base=base, alpha=alpha, gains=gains, model=model, residual=residual, gate=gate,
                           gate_integral_time=gate_integral_time, observation=observation, reward=reward,
                           error_scale=error_scale)


__all__ = ["DEFAULT_ALPHA", "DEFAULT_ERROR_SCALE", "DEFAULT_GATE", "DIVERGED_ERROR", "LOG_SCALED_TERMS",
           "OBSERVATION_MODES", "OBSERVATION_SCALES", "RESIDUAL_MODES", "REWARD_MODES", "ResidualDrive",
           "ResidualWrapper", "action_costs", "default_alpha", "default_residual", "make_residual_env", "tracking_cost",
           "tracking_costs"]
