"""Any :class:`Controller` as a policy of the armbench environments, or as their sub-step controller.

- :class:`ControllerPolicy`: ``policy(obs) -> action`` in [-1, 1] for ``gym.make("armbench/…")`` (no special case in
  the env): it reads q, q̇ and the reference from the observation, the time from the env, and normalises the
  torque by the env's ``torque_scale``.
- :class:`ControllerDrive` and :func:`attach_controller`: the controller as the env's sub-step controller, run at
  every physics step from the measured state and the env's reference (:mod:`armbench.envs.substep`; the base of
  the residual agents, whose action is then added on top).

A controller built on a model (``controller.model``, a :class:`~armbench.envs.dynamics.RobotModel`) must be built on
the env's robot: putting it on another robot's env raises ``ValueError`` (both robots have six joints, so nothing
else would catch it).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from armbench.baselines.base import Controller, Ref

#: the observation terms a controller needs
REQUIRED_TERMS = ("q", "qd", "q_ref", "qd_ref", "qdd_ref")


def _check_controller(controller: Any) -> Controller:
    if not (callable(getattr(controller, "compute", None)) and callable(getattr(controller, "reset", None))):
        raise ValueError(f"controller must implement reset() and compute(t, q, qd, ref) (see "
                         f"armbench.baselines.Controller), got {type(controller).__name__}")
    return controller


def controller_robot(controller: Any) -> str | None:
    """The robot of the model ``controller`` was built on (``controller.model.robot``), ``None`` if it has none."""
    robot = getattr(getattr(controller, "model", None), "robot", None)
    return robot if isinstance(robot, str) else None


def check_same_robot(controller: Any, robot: Any, n_dof: Any, where: str) -> None:
    """``ValueError`` if ``controller`` was built on another robot's model than ``robot`` or for another number of
    joints than ``n_dof`` (either ``None``: not checked)."""
    mine = controller_robot(controller)
    if isinstance(robot, str) and mine is not None and mine != robot:
        raise ValueError(f"{where}: the {type(controller).__name__} was built on the {mine!r} model but the env is "
                         f"the {robot!r} robot; build it on the env's model (env.unwrapped.controller_model())")
    n = getattr(controller, "n_dof", None)
    if isinstance(n, int) and isinstance(n_dof, int) and n != n_dof:
        raise ValueError(f"{where}: the {type(controller).__name__} drives {n} joints but the env's robot has "
                         f"{n_dof}")


class ControllerPolicy:
    """``obs -> action``: a controller driving a :class:`~armbench.envs.tracking_env.TrackingEnv`.

    The observation's ``q, qd, q_ref, qd_ref, qdd_ref`` terms (over the active joints; found through
    ``env.unwrapped.observation_terms``) give the active joints' state and reference; locked joints take their
    measured state (``env.unwrapped.measured_state``) as both state and reference, at rest. The time is
    ``env.unwrapped.time``. The action is τ_active / ``torque_scale``, clipped to [-1, 1] (float32).

    The controller is reset when the env's time goes back (a new episode) or by :meth:`reset`.

    :param controller: any :class:`Controller`.
    :param env: the (possibly wrapped) armbench environment.
    """

    def __init__(self, controller: Controller, env: Any):
        self.controller = _check_controller(controller)
        self.env = env
        base = env.unwrapped
        for attr in ("observation_terms", "active", "torque_scale", "time", "measured_state"):
            if not (hasattr(type(base), attr) or hasattr(base, attr)):
                raise ValueError(f"env must be an armbench TrackingEnv (missing {attr!r}), got "
                                 f"{type(base).__name__}")
        check_same_robot(controller, getattr(base, "robot", None), getattr(base, "n_dof", None), "ControllerPolicy")
        terms = tuple(base.observation_terms)
        missing = [t for t in REQUIRED_TERMS if t not in terms]
        if missing:
            raise ValueError(f"the env's observation lacks term(s) {missing} a controller needs; make it with "
                             f"observation including {list(REQUIRED_TERMS)} (it has {list(terms)})")
        self._base = base
        self._active = np.asarray(base.active, dtype=np.intp)
        k = self._active.size
        self._slices = {name: slice(terms.index(name) * k, (terms.index(name) + 1) * k) for name in REQUIRED_TERMS}
        self._obs_size = k * len(terms)
        self._scale = np.asarray(base.torque_scale, dtype=np.float64)
        self._t_last: float | None = None

    def reset(self) -> None:
        """Reset the controller (called automatically when the env's time goes back)."""
        self.controller.reset()
        self._t_last = None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        if obs.shape != (self._obs_size,):
            raise ValueError(f"observation must have shape ({self._obs_size},) (terms "
                             f"{list(self._base.observation_terms)} over joints {self._active.tolist()}), got "
                             f"{obs.shape}")
        t = float(self._base.time)
        if self._t_last is not None and t < self._t_last:
            self.controller.reset()
        self._t_last = t
        q_m, qd_m = self._base.measured_state
        q, qd = np.array(q_m, dtype=np.float64), np.array(qd_m, dtype=np.float64)
        q_ref, qd_ref, qdd_ref = q.copy(), np.zeros_like(q), np.zeros_like(q)
        a, sl = self._active, self._slices
        q[a], qd[a] = obs[sl["q"]], obs[sl["qd"]]
        q_ref[a], qd_ref[a], qdd_ref[a] = obs[sl["q_ref"]], obs[sl["qd_ref"]], obs[sl["qdd_ref"]]
        tau = np.asarray(self.controller.compute(t, q, qd, (q_ref, qd_ref, qdd_ref)), dtype=np.float64)
        if tau.shape != q.shape or not np.all(np.isfinite(tau)):
            raise ValueError(f"{type(self.controller).__name__}.compute returned {tau!r}; expected {q.size} finite "
                             "joint torques (N·m)")
        return np.clip(tau[a] / self._scale, -1.0, 1.0).astype(np.float32)

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        """Stable-Baselines3-style ``predict`` (one observation), for evaluation code written for SB3 models."""
        return self(observation), None


class ControllerDrive:
    """A controller as the env's sub-step controller (:class:`armbench.envs.substep.SubStepController`): at every
    physics step it computes the controller's torque from the measured state and the reference, zeroes the locked
    joints' and, with ``clip``, clips each joint's to ± its limit (as a drive saturates; the env adds the action on
    top).

    The controller's torque must be ``n`` values (``ValueError`` otherwise); a non-finite one is passed on (the env
    then reports a divergence).

    :param controller: any :class:`Controller`.
    :param torque_limit: each joint's limit, N·m (n,), finite and > 0.
    :param locked: 0-based indices of the env's locked joints.
    :param clip: clip at the limits.
    """

    def __init__(self, controller: Controller, torque_limit: np.ndarray, locked: Sequence[int] = (),
                 clip: bool = True):
        self.controller = _check_controller(controller)
        try:
            raw = np.asarray(torque_limit)
        except (TypeError, ValueError):  # e.g. a ragged list
            raw = np.asarray(None)
        limit = np.array(raw, dtype=np.float64) if raw.dtype.kind in "iuf" else np.full(1, np.nan)
        if limit.ndim != 1 or limit.size == 0 or not np.all(np.isfinite(limit)) or np.any(limit <= 0):
            raise ValueError(f"ControllerDrive: torque_limit must be one finite limit > 0 per joint (N·m), got "
                             f"{torque_limit!r}")
        n = limit.size
        n_ctrl = getattr(controller, "n_dof", None)
        if isinstance(n_ctrl, int) and n_ctrl != n:
            raise ValueError(f"ControllerDrive: torque_limit has {n} values but the {type(controller).__name__} "
                             f"drives {n_ctrl} joints")
        if isinstance(locked, (str, bytes)) or any(isinstance(j, bool) or not isinstance(j, (int, np.integer))
                                                   or not 0 <= j < n for j in locked):
            raise ValueError(f"ControllerDrive: locked must be 0-based joint indices in 0..{n - 1}, got {locked!r}")
        if not isinstance(clip, (bool, np.bool_)):
            raise ValueError(f"ControllerDrive: clip must be True or False, got {clip!r}")
        self._limit = limit
        self._neg_limit = -limit
        self._shape = limit.shape
        self._locked = [int(j) for j in locked]
        self._locked_idx = np.array(self._locked, dtype=np.intp)
        self._clip = bool(clip)

    @property
    def robot(self) -> str | None:
        """The robot of the controller's model (the env refuses a drive of another robot), ``None`` if unknown."""
        return controller_robot(self.controller)

    @property
    def n_dof(self) -> int:
        """Number of joints driven."""
        return self._limit.size

    @classmethod
    def for_env(cls, controller: Controller, env: Any, clip: bool = True) -> ControllerDrive:
        """The drive of ``controller`` on ``env``'s limits and locked joints."""
        base = env.unwrapped
        if not (callable(getattr(base, "set_substep_controller", None)) and hasattr(base, "limits")):
            raise ValueError(f"env must be an armbench TrackingEnv (with set_substep_controller and limits), got "
                             f"{type(base).__name__}")
        check_same_robot(controller, getattr(base, "robot", None), getattr(base, "n_dof", None), "ControllerDrive")
        return cls(controller, base.limits.torque, getattr(base, "locked", ()), clip)

    def reset(self) -> None:
        """Reset the controller (the env calls this at every reset)."""
        self.controller.reset()

    def torque(self, t: float, q: np.ndarray, qd: np.ndarray, ref: Ref) -> np.ndarray:
        """The controller's torque at ``t`` (s), N·m (n,), clipped and with locked joints zeroed."""
        tau = np.asarray(self.controller.compute(t, q, qd, ref), dtype=np.float64)
        if tau.shape != self._shape:
            raise ValueError(f"{type(self.controller).__name__}.compute returned shape {tau.shape}; expected "
                             f"{self._shape} joint torques (N·m)")
        if self._clip:  # np.clip's values (NaN passed on), without its Python-level dispatch
            tau = np.minimum(np.maximum(tau, self._neg_limit), self._limit)
            if self._locked:
                tau[self._locked_idx] = 0.0
        elif self._locked:
            tau = tau.copy()
            tau[self._locked_idx] = 0.0
        return tau


def attach_controller(controller: Controller, env: Any, clip: bool = True) -> ControllerDrive:
    """Run ``controller`` at every physics step of ``env`` (its sub-step controller, :class:`ControllerDrive`);
    returns the drive. Detach with ``env.unwrapped.set_substep_controller(None)``."""
    drive = ControllerDrive.for_env(controller, env, clip)
    controller.reset()
    env.unwrapped.set_substep_controller(drive)
    return drive


__all__ = ["REQUIRED_TERMS", "ControllerDrive", "ControllerPolicy", "attach_controller", "check_same_robot",
           "controller_robot"]
