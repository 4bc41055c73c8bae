"""Baseline laws on N arms at once, for the vector env's sub-step controller
(:class:`armbench.envs.vector_env.BatchedSubStepController`).

:func:`batched_controller` turns one :class:`~armbench.baselines.base.Controller` into its batched form (same gains,
same nominal model): each row of ``compute(t, q, qd, ref)`` on (N, n) arrays is the single law's torque for that
arm, bit for bit (the same floating-point operations in the same order; ``tests/test_vector_env.py``). Batched
forms exist for ``"pd"``/``"pid"`` (:class:`~armbench.baselines.pid.PIDController`, with or without gravity
compensation) and ``"ctc-pd"``/``"ctc-pid"`` (:class:`~armbench.baselines.ctc.ComputedTorqueController`); another
controller raises ``ValueError``. :func:`batched_drive` wraps one as the vector env's sub-step controller, clipped
at the torque limits as :class:`~armbench.baselines.policy.ControllerDrive` does.

Per-arm state: the integral and the step clock (the time since the arm's previous call: 0 on its first call after
``reset(mask)``) are kept per arm; ``reset(mask)`` clears the masked arms only.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from armbench.baselines.base import Controller
from armbench.baselines.ctc import ComputedTorqueController
from armbench.baselines.pid import PIDController
from armbench.baselines.policy import check_same_robot
from armbench.core.errors import is_integer
from armbench.envs.dynamics import RobotModel

__all__ = ["BATCHED_FORMS", "BatchedComputedTorque", "BatchedController", "BatchedDrive", "BatchedPID",
           "batched_controller", "batched_drive"]

BatchRef = tuple[np.ndarray, np.ndarray, np.ndarray]


class BatchedController:
    """A control law on N arms: :meth:`compute` maps (N, n) states and references to (N, n) torques (N·m).

    :param model: the controller's nominal model (the single controller's).
    :param num_envs: number of arms N.
    """

    def __init__(self, model: RobotModel, num_envs: int):
        if not (is_integer(num_envs) and num_envs >= 1):
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        self.model = model
        self.n_dof = int(model.n_dof)
        self.num_envs = int(num_envs)
        self._t_prev = np.full(self.num_envs, np.nan)  # NaN: no call since the arm's reset

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Clear the state of the arms where ``mask`` (bool, (N,)) is True (default: every arm)."""
        mask = self._mask(mask)
        self._t_prev[mask] = np.nan

    def _mask(self, mask: Any) -> np.ndarray:
        if mask is None:
            return np.ones(self.num_envs, dtype=bool)
        m = np.asarray(mask)
        if m.dtype != np.bool_ or m.shape != (self.num_envs,):
            raise ValueError(f"{type(self).__name__}.reset: mask must be a bool array of shape ({self.num_envs},), "
                             f"got {m.dtype} of shape {m.shape}")
        return m

    def _errors(self, t: Any, q: np.ndarray, qd: np.ndarray, ref: BatchRef) -> tuple[np.ndarray, ...]:
        """``(dt, qdd_d, e, ed)`` after checking the inputs (ValueError before any state changes): the time since
        each arm's previous call (0 on its first), s, and the errors e = q_d − q, ė = q̇_d − q̇."""
        shape = (self.num_envs, self.n_dof)
        name = type(self).__name__
        if not (isinstance(ref, tuple | list) and len(ref) == 3):
            raise ValueError(f"{name}.compute: ref must be a tuple (q_d, qd_d, qdd_d) of {shape} arrays")
        t = np.asarray(t, dtype=np.float64)
        if t.shape != (self.num_envs,) or not np.all(np.isfinite(t)):
            raise ValueError(f"{name}.compute: t must be {self.num_envs} finite times (s), got shape {t.shape}")
        for what, x in (("q", q), ("qd", qd), ("q_d", ref[0]), ("qd_d", ref[1]), ("qdd_d", ref[2])):
            if not (isinstance(x, np.ndarray) and x.shape == shape and x.dtype.kind in "fiu"):
                raise ValueError(f"{name}.compute: {what} must be a real array of shape {shape}, got "
                                 f"{getattr(x, 'shape', type(x).__name__)}")
        q_d, qd_d, qdd_d = ref
        e = q_d - q
        ed = qd_d - qd
        if not np.isfinite(e.sum() + ed.sum() + qdd_d.sum()):
            bad = ~(np.isfinite(e).all(axis=1) & np.isfinite(ed).all(axis=1) & np.isfinite(qdd_d).all(axis=1))
            if bad.any():
                raise ValueError(f"{name}.compute: the state or reference of arm(s) {np.flatnonzero(bad)[:8].tolist()} "
                                 "is not finite; the call was refused and the controller's state is unchanged")
        started = ~np.isnan(self._t_prev)
        dt = np.where(started, t - np.where(started, self._t_prev, 0.0), 0.0)
        if np.any(dt < 0.0):
            arm = int(np.flatnonzero(dt < 0.0)[0])
            raise ValueError(f"{name}.compute: arm {arm}: t = {t[arm]!r} s is earlier than its previous call's "
                             f"{self._t_prev[arm]!r} s; reset the arm before a new episode")
        self._t_prev = t.copy()
        return dt, qdd_d, e, ed

    def compute(self, t: np.ndarray, q: np.ndarray, qd: np.ndarray, ref: BatchRef) -> np.ndarray:
        """Joint torques (N·m, (N, n)) at the times ``t`` (s, (N,)) for the states and references of the N arms."""
        raise NotImplementedError


class _Integral(BatchedController):
    def __init__(self, model: RobotModel, num_envs: int, ki: np.ndarray):
        super().__init__(model, num_envs)
        self.ki = ki
        self._integral_on = bool(np.any(ki > 0))
        self.integral = np.zeros((self.num_envs, self.n_dof))

    def reset(self, mask: np.ndarray | None = None) -> None:
        mask = self._mask(mask)
        super().reset(mask)
        self.integral[mask] = 0.0

    def _integrate(self, dt: np.ndarray, e: np.ndarray) -> None:
        self.integral = np.where((dt > 0.0)[:, None], self.integral + e * dt[:, None], self.integral)


class BatchedPID(_Integral):
    """:class:`~armbench.baselines.pid.PIDController` on N arms: τ = Kp e + Kv ė + Ki ∫e dt (+ Ĝ(q))."""

    def __init__(self, controller: PIDController, num_envs: int):
        super().__init__(controller.model, num_envs, controller.ki)
        self.kp, self.kv = controller.kp, controller.kv
        self.gravity_compensation = controller.gravity_compensation

    def compute(self, t: np.ndarray, q: np.ndarray, qd: np.ndarray, ref: BatchRef) -> np.ndarray:
        dt, _, e, ed = self._errors(t, q, qd, ref)
        tau = self.kp * e + self.kv * ed
        if self._integral_on:
            self._integrate(dt, e)
            tau += self.ki * self.integral
        if self.gravity_compensation:
            tau += self.model.gravity(q)
        return tau


class BatchedComputedTorque(_Integral):
    """:class:`~armbench.baselines.ctc.ComputedTorqueController` on N arms:
    τ = M̂(q) (q̈_d + Kv ė + Kp e + Ki ∫e dt) + Ĉ(q, q̇) q̇ + Ĝ(q) (the nominal model's batched M and bias)."""

    def __init__(self, controller: ComputedTorqueController, num_envs: int):
        super().__init__(controller.model, num_envs, controller.ki)
        self.kp, self.kv = controller.kp, controller.kv

    def compute(self, t: np.ndarray, q: np.ndarray, qd: np.ndarray, ref: BatchRef) -> np.ndarray:
        dt, qdd_d, e, ed = self._errors(t, q, qd, ref)
        v = qdd_d + self.kv * ed + self.kp * e
        if self._integral_on:
            self._integrate(dt, e)
            v += self.ki * self.integral
        m = self.model.mass_matrix(q)
        return np.matmul(m, v[:, :, None])[:, :, 0] + self.model.bias(q, qd)


#: the controller classes that have a batched form -> that form
BATCHED_FORMS: dict[type[Controller], type[BatchedController]] = {
    PIDController: BatchedPID,
    ComputedTorqueController: BatchedComputedTorque,
}


def batched_controller(controller: Controller, num_envs: int) -> BatchedController:
    """The batched form of ``controller`` on ``num_envs`` arms (its gains and nominal model), every arm reset;
    ``ValueError`` for a controller that has none."""
    form = BATCHED_FORMS.get(type(controller))
    if form is None:
        raise ValueError(f"{type(controller).__name__} has no batched form; batched forms exist for "
                         f"{sorted(c.__name__ for c in BATCHED_FORMS)} (registry names pd, pid, ctc-pd, ctc-pid); run "
                         "it per arm on single envs (gym.make_vec(..., vectorization_mode='sync'))")
    return form(controller, num_envs)


class BatchedDrive:
    """A batched controller as the vector env's sub-step controller: ``torque`` is its torque, each joint's clipped
    to ± its limit with ``clip`` (as :class:`~armbench.baselines.policy.ControllerDrive`).

    :param controller: a :class:`BatchedController`.
    :param torque_limit: each joint's limit, N·m (n,), finite and > 0.
    :param clip: clip at the limits.
    """

    def __init__(self, controller: BatchedController, torque_limit: np.ndarray, clip: bool = True):
        if not isinstance(controller, BatchedController):
            raise ValueError(f"BatchedDrive: controller must be a BatchedController (batched_controller(...)), got "
                             f"{type(controller).__name__}")
        limit = np.asarray(torque_limit, dtype=np.float64)
        if limit.shape != (controller.n_dof,) or not np.all(np.isfinite(limit)) or np.any(limit <= 0):
            raise ValueError(f"BatchedDrive: torque_limit must be {controller.n_dof} finite limits > 0 (N·m), got "
                             f"{torque_limit!r}")
        if not isinstance(clip, bool | np.bool_):
            raise ValueError(f"BatchedDrive: clip must be True or False, got {clip!r}")
        self.controller = controller
        self._limit = limit
        self._clip = bool(clip)

    @property
    def robot(self) -> str | None:
        """The robot of the controller's model."""
        robot = getattr(self.controller.model, "robot", None)
        return robot if isinstance(robot, str) else None

    @property
    def n_dof(self) -> int:
        return self.controller.n_dof

    @property
    def num_envs(self) -> int:
        return self.controller.num_envs

    def reset(self, mask: np.ndarray) -> None:
        """Reset the controller's arms where ``mask`` is True (the vector env calls this when they reset)."""
        self.controller.reset(mask)

    def torque(self, t: np.ndarray, q: np.ndarray, qd: np.ndarray, ref: BatchRef) -> np.ndarray:
        """The controller's torques (N·m, (N, n)), clipped."""
        tau = self.controller.compute(t, q, qd, ref)
        return np.clip(tau, -self._limit, self._limit) if self._clip else tau


def batched_drive(controller: Controller, env: Any, clip: bool = True) -> BatchedDrive:
    """The batched drive of ``controller`` on the vector env ``env`` (its number of arms and torque limits), for
    ``env.set_substep_controller`` or the ``substep_controller`` option; ``ValueError`` for a controller of another
    robot or without a batched form."""
    base = getattr(env, "unwrapped", env)
    if not (hasattr(base, "num_envs") and hasattr(base, "limits") and callable(getattr(base, "set_substep_controller",
                                                                                          None))):
        raise ValueError(f"env must be an armbench TrackingVectorEnv (num_envs, limits, set_substep_controller), got "
                         f"{type(base).__name__}")
    check_same_robot(controller, getattr(base, "robot", None), getattr(base, "n_dof", None), "batched_drive")
    return BatchedDrive(batched_controller(controller, base.num_envs), base.limits.torque, clip)
