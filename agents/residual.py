"""Residual policy learning on a baseline controller: :class:`ResidualWrapper` and :func:`make_residual_env`.

The base controller runs as the env's sub-step controller (:mod:`armbench.envs.substep`) at every physics step
(1 ms) from the measured state; the agent's action a ∈ [-1, 1]^k (k active joints) is held over its control
period (the env's ``control_dt``, 10 ms by default) and the wrapper's sub-step controller
(:class:`ResidualDrive`) applies, on each active joint j::

    τ_base,j  = clip(base_j(t, q_meas, q̇_meas, ref), ±τ_max,j)        (the drive saturates the base alone too)
    τ_res,j   = alpha · τ_max,j · a_j                                    (|τ_res,j| ≤ alpha · τ_max,j always)
    τ_total,j = clip(τ_base,j + τ_res,j, ±τ_max,j)                      (the drive's saturation)

and the inner env's own action is always 0, so the env's saturation never adds anything. ``base="none"`` is pure
RL through the same interface (τ_base = 0; ``alpha`` then defaults to 1, the full torque range).

Observation (float32; :attr:`ResidualWrapper.observation_terms` lists them in order): the env's terms (default
q, q̇, q_ref, q̇_ref, q̈_ref, e, ė, ∫e over the active joints, SI units), then τ_base / τ_max of the last physics
step, then the base's sliding variable S (rad/s; only for bases that expose one, ``"s"`` in their
:attr:`~armbench.baselines.Controller.signals`: smc, smc-cf, fuzzy-hybrid, dob-ismc), then the episode phase
t / T. After a reset τ_base and S are 0 (the base has not run yet).

Reward: the env's reward with its weights, with the effort and rate terms taken on the residual action a (the env
sees a zero action, so its own effort and rate terms are 0):
r = − (w_error ‖e‖² + w_effort ‖a‖² + w_rate ‖Δa‖²), and on divergence the env's − 100 plus the cost of the
remaining steps of the episode at an error of :data:`DIVERGED_ERROR` (π/2 rad) on every active joint. Without that
term ending the episode early by divergence costs less than tracking badly for its rest (P-Rob: ~480 per step
under ctc-pd with the payload), and a first pure-SAC run on the P-Rob scored best by diverging early.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

#: the error (rad, every active joint) a diverged episode is charged for each of its remaining steps
DIVERGED_ERROR = np.pi / 2
#: default residual bound, fraction of each torque limit: residual bases / pure RL
DEFAULT_ALPHA = {"residual": 0.2, "none": 1.0}


def default_alpha(base: str) -> float:
    """The default residual bound (fraction of the torque limit) for ``base``."""
    return DEFAULT_ALPHA["none"] if base == "none" else DEFAULT_ALPHA["residual"]


class ResidualDrive:
    """The residual wrapper's sub-step controller: the base's drive (clipped, locked joints zeroed) plus the held
    residual, clipped at the limits; it logs both torques of every physics step.

    :param base: the base's :class:`~armbench.baselines.ControllerDrive`, or ``None`` (pure RL: τ_base = 0).
    :param torque_limit: each joint's limit, N·m (n,).
    """

    def __init__(self, base: Any, torque_limit: np.ndarray):
        self.base = base
        self._limit = np.asarray(torque_limit, dtype=np.float64)
        #: the residual torque held over the control period, N·m (n,)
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
    """

    def __init__(self, env: gym.Env, base: Any = "ctc-pd", alpha: float | None = None,
                 gains: Mapping[str, Any] | None = None, model: str = "plant"):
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
        terms.append("phase")
        #: the observation's terms, in order (each over the active joints except "phase", a scalar)
        self.observation_terms = tuple(terms)
        size = env.observation_space.shape[0] + k * (len(terms) - len(inner.observation_terms) - 1) + 1
        bound = float(np.max(np.abs(env.observation_space.high)))
        self.observation_space = spaces.Box(-bound, bound, (size,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (k,), dtype=np.float32)
        self._zero_action = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
        self._prev_action = np.zeros(k)
        base_drive = None
        if self.controller is not None:
            from armbench.baselines import ControllerDrive

            base_drive = ControllerDrive.for_env(self.controller, env)
        self.drive = ResidualDrive(base_drive, self._limit)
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

    # -- gym API --------------------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if self.controller is not None:
            self.controller.reset()
        self.drive.residual = np.zeros_like(self._limit)
        self._prev_action = np.zeros(self._active.size)
        self.drive.tau_base = np.zeros_like(self._limit)
        obs, info = self.env.reset(seed=seed, options=options)
        return self._observation(obs), info

    def step(self, action):
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be {self.action_space.shape[0]} finite values in [-1, 1] (residual "
                             f"torque / (alpha · torque limit) of joints {self._active.tolist()}), got {action!r}")
        a = np.clip(a, -1.0, 1.0)
        residual = np.zeros_like(self._limit)
        residual[self._active] = a * self._res_scale[self._active]
        self.drive.residual = residual
        self.drive.log_base, self.drive.log_total = [], []
        obs, reward, terminated, truncated, info = self.env.step(self._zero_action)
        w = self._inner.reward_weights
        da = a - self._prev_action
        reward = float(reward) - w["effort"] * float(a @ a) - w["rate"] * float(da @ da)
        if terminated and info.get("diverged", False):
            inner = self._inner
            remaining = inner.episode_steps - int(round(inner.time / inner.control_dt))
            reward -= max(remaining, 0) * w["error"] * self._active.size * DIVERGED_ERROR**2
        self._prev_action = a
        info = dict(info)
        info["residual_torque"] = residual.copy()
        info["base_torque_steps"] = np.array(self.drive.log_base)    # (physics steps, n), N·m, after the base's clip
        info["total_torque_steps"] = np.array(self.drive.log_total)  # (physics steps, n), N·m, sent to the env
        return self._observation(obs), reward, terminated, truncated, info

    def _observation(self, obs: np.ndarray) -> np.ndarray:
        a = self._active
        parts = [np.asarray(obs, dtype=np.float64)]
        if self.controller is not None:
            parts.append(self.drive.tau_base[a] / self._limit[a])
        if self._has_s:
            parts.append(np.asarray(self.controller.s, dtype=np.float64)[a])
        inner = self._inner
        parts.append(np.array([inner.time / (inner.episode_steps * inner.control_dt)]))
        out = np.concatenate(parts)
        bound = self.observation_space.high[0]
        return np.clip(out, -bound, bound).astype(np.float32)

    def close(self):
        self._inner.set_substep_controller(None)
        super().close()


def make_residual_env(robot: str, scenario: str, base: Any = "ctc-pd", *, alpha: float | None = None,
                      gains: Mapping[str, Any] | None = None, model: str = "plant", backend: str = "pybullet",
                      control_dt: float = 0.01, **env_overrides: Any) -> ResidualWrapper:
    """The scenario env of ``robot`` (``armbench.envs.scenarios``) on ``backend``, wrapped by :class:`ResidualWrapper`.
    """
    from armbench.envs.scenarios import make_scenario_env

    env = make_scenario_env(robot, scenario, backend=backend, control_dt=control_dt, **env_overrides)
    return ResidualWrapper(env, base=base, alpha=alpha, gains=gains, model=model)


__all__ = ["DEFAULT_ALPHA", "DIVERGED_ERROR", "ResidualDrive", "ResidualWrapper", "default_alpha", "make_residual_env"]
