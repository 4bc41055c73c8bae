"""The analytic backend: a :class:`RobotModel`'s forward dynamics integrated in float64 numpy.

The torque is held over each step (zero-order hold) and the plant is::

    M(q) q̈ + C(q, q̇) q̇ + G(q) = τ − D q̇ − F tanh(q̇ / v_s)

(the damping/friction terms are optional and match :class:`armbench.envs.backends.PyBulletBackend`'s).

Integrators:

- ``"rk4"``: classical fourth-order Runge–Kutta on (q, q̇) with τ constant over the step (4 dynamics calls).
- ``"semi-implicit-euler"``: ``q̇ ← q̇ + dt q̈(q, q̇)``, then ``q ← q + dt q̇`` (symplectic Euler, 1 call): the
  scheme PyBullet uses, so with the URDF model it reproduces the PyBullet plant step for step.

The state may be one arm ``(n,)`` or a batch ``(B, n)`` (chosen by the shape given to :meth:`reset`); every
RobotModel method is batch-capable, so a batch costs one vectorised call per stage.

Payload (``payload_mass`` = m > 0, kg): the model is wrapped in a
:class:`~armbench.envs.dynamics.payload.PayloadModel` with a private
:class:`~armbench.envs.robot_view.RobotView` of the model's robot (the URDF's kinematics: the model's own
``urdf_path`` if it has one, else the packaged URDF) and the payload inertia the PyBullet plant uses
(:func:`~armbench.envs.dynamics.payload.payload_inertia`), so both backends integrate the same plant. The wrapper
loops over a batch's rows and costs a few PyBullet queries per call: slow for large batches.

Locked joints (``locked_joints``, 0-based indices; set L, the others A): every dynamics evaluation solves the
reduced equation ``M_AA(q) q̈_A = τ_A − h_A(q, q̇)`` (q̇_L = 0; damping/friction on the active joints) and sets
``q̈_L = 0``; since the state keeps ``q̇_L = 0`` exactly, both integrators leave ``q_L`` bit for bit at its value of
:meth:`~AnalyticBackend.reset` (whose ``qd`` is set to 0 on the locked joints). The torque given for a locked
joint is ignored. The path without locked joints is unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from armbench.envs.backends.base import (
    Backend,
    BackendState,
    check_array,
    check_dt,
    rk4_step,
    semi_implicit_euler_step,
)
from armbench.envs.dynamics.base import RobotModel
from armbench.envs.dynamics.payload import PayloadModel, check_payload_mass, payload_inertia
from armbench.envs.robot_view import RobotView

INTEGRATORS = ("rk4", "semi-implicit-euler")


def check_locked_joints(locked_joints: Any, n: int) -> tuple[int, ...]:
    """``locked_joints`` (0-based joint indices) as a sorted tuple; each must be an integer in ``[0, n)`` and
    appear once, else ``ValueError``."""
    if isinstance(locked_joints, (str, bytes)) or not isinstance(locked_joints, Sequence | np.ndarray | set
                                                                  | frozenset | range):
        raise ValueError(f"locked_joints must be a sequence of 0-based joint indices in [0, {n}), "
                         f"got {locked_joints!r}")
    out = []
    for j in locked_joints:
        if isinstance(j, bool) or not isinstance(j, int | np.integer) or not 0 <= int(j) < n:
            raise ValueError(f"unknown joint index {j!r} in locked_joints; accepted: integers 0..{n - 1} "
                             f"(0-based, joint1 = 0)")
        out.append(int(j))
    if len(set(out)) != len(out):
        raise ValueError(f"locked_joints lists a joint more than once: {list(locked_joints)!r}")
    return tuple(sorted(out))


def _per_joint(name: str, value: Any, n: int, unit: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    arr = np.full(n, float(arr)) if arr.ndim == 0 else check_array(name, arr, (n,), unit)
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"{name} must be finite and non-negative ({unit}), got {arr.tolist()}")
    return arr


class AnalyticBackend(Backend):
    """Integrates ``model.forward_dynamics`` with a held torque (see the module docstring).

    :param model: any :class:`RobotModel` (seed or URDF).
    :param dt: physics step, s.
    :param integrator: ``"rk4"`` or ``"semi-implicit-euler"``.
    :param joint_damping: viscous damping per joint (scalar or n values), N·m·s/rad.
    :param joint_friction: Coulomb friction per joint (scalar or n values), N·m, smoothed as F tanh(q̇/v_s).
    :param friction_velocity: ``v_s``, rad/s.
    :param payload_mass: a point mass at the ``ee_link`` origin, kg (module docstring, "Payload").
    :param locked_joints: 0-based indices of joints held at their :meth:`reset` position with zero speed; the
        torque given for them is ignored (module docstring, "Locked joints").
    """

    def __init__(
        self,
        model: RobotModel,
        dt: float = 1e-3,
        integrator: str = "rk4",
        joint_damping: float | Sequence[float] = 0.0,
        joint_friction: float | Sequence[float] = 0.0,
        friction_velocity: float = 0.01,
        payload_mass: float = 0.0,
        locked_joints: Sequence[int] = (),
    ):
        if not isinstance(model, RobotModel):
            raise ValueError(f"model must be a RobotModel (see armbench.envs.dynamics.load_model), got "
                             f"{type(model).__name__}")
        if integrator not in INTEGRATORS:
            raise ValueError(f"unknown integrator {integrator!r}; accepted: {list(INTEGRATORS)}")
        self.payload_mass = check_payload_mass(payload_mass)
        self.locked_joints = check_locked_joints(locked_joints, int(model.n_dof))
        self._view = None
        if self.payload_mass > 0:
            self._view = RobotView(model.robot, getattr(model, "urdf_path", None))
            model = PayloadModel(model, self.payload_mass, self._view, inertia=payload_inertia(self.payload_mass))
        self.model = model
        self.n_dof = int(model.n_dof)
        self.dt = check_dt(dt)
        self.integrator = integrator
        n = self.n_dof
        self.joint_damping = _per_joint("joint_damping", joint_damping, n, "N·m·s/rad")
        self.joint_friction = _per_joint("joint_friction", joint_friction, n, "N·m")
        self.friction_velocity = float(friction_velocity)
        if not (math.isfinite(self.friction_velocity) and self.friction_velocity > 0):
            raise ValueError(f"friction_velocity must be a positive number of rad/s, got {friction_velocity!r}")
        self._extra = bool(np.any(self.joint_damping > 0) or np.any(self.joint_friction > 0))
        self._step_fn = self._rk4 if integrator == "rk4" else self._euler
        self._locked_idx = np.array(self.locked_joints, dtype=np.intp) if self.locked_joints else None
        self._active_idx = np.array([i for i in range(n) if i not in self.locked_joints], dtype=np.intp)
        self.reset(np.zeros(n))

    def close(self) -> None:
        """Disconnect the private PyBullet client of the payload's kinematics, if any."""
        if getattr(self, "_view", None) is not None:
            self._view.close()

    @property
    def n_arms(self) -> int | None:
        """Batch size B, or ``None`` for a single arm."""
        return None if self._q.ndim == 1 else self._q.shape[0]

    def reset(self, q: Any, qd: Any = None) -> None:
        """q (rad) and q̇ (rad/s, default 0), shape (n,) for one arm or (B, n) for a batch. Locked joints are
        held at their ``q`` from here on, and their ``qd`` is set to 0."""
        arr = np.asarray(q, dtype=np.float64) if not isinstance(q, np.ndarray) else q
        shape = arr.shape
        if len(shape) not in (1, 2) or shape[-1] != self.n_dof or (len(shape) == 2 and shape[0] < 1):
            raise ValueError(f"q must have shape ({self.n_dof},) or (B, {self.n_dof}) (rad), got shape {shape}")
        self._q = check_array("q", q, shape, "rad")
        self._qd = np.zeros(shape) if qd is None else check_array("qd", qd, shape, "rad/s")
        if self._locked_idx is not None:
            self._qd[..., self._locked_idx] = 0.0
        self._shape = shape
        self._steps = 0

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of q (rad) and q̇ (rad/s)."""
        return self._q.copy(), self._qd.copy()

    def get_state(self) -> BackendState:
        return BackendState(self._q.copy(), self._qd.copy(), self._steps, "analytic")

    def set_state(self, s: BackendState) -> None:
        s = self._check_snapshot(s)
        if s.extra != "analytic":
            raise ValueError("set_state expects a snapshot taken by AnalyticBackend.get_state()")
        q = np.asarray(s.q, dtype=np.float64)
        if q.shape[-1] != self.n_dof:
            raise ValueError(f"snapshot has {q.shape[-1]} joints, this backend {self.n_dof}")
        self._q, self._qd, self._shape = q.copy(), np.asarray(s.qd, dtype=np.float64).copy(), q.shape
        if self._locked_idx is not None:
            self._qd[..., self._locked_idx] = 0.0
        self._steps = int(s.steps)

    def _accel(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        if self._extra:
            tau = tau - self.joint_damping * qd - self.joint_friction * np.tanh(qd / self.friction_velocity)
        if self._locked_idx is not None:
            return self._reduced_accel(q, qd, tau)
        return self.model.forward_dynamics(q, qd, tau)

    def _reduced_accel(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q̈ with the locked joints held: M_AA q̈_A = τ_A − h_A, q̈_L = 0 (rad/s²)."""
        rhs = np.asarray(tau, dtype=np.float64) - self.model.bias(q, qd)
        out = np.zeros(rhs.shape)
        a = self._active_idx
        if a.size:
            m = self.model.mass_matrix(q)[..., a[:, None], a[None, :]]
            if m.ndim < rhs.ndim + 1:  # one configuration, a batch of torques
                m = np.broadcast_to(m, (*rhs.shape[:-1], a.size, a.size))
            out[..., a] = np.linalg.solve(m, rhs[..., a][..., None])[..., 0]
        return out

    def _euler(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return semi_implicit_euler_step(self._accel, q, qd, tau, self.dt)

    def _rk4(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return rk4_step(self._accel, q, qd, tau, self.dt)

    def step(self, tau: Any) -> None:
        """One step of :attr:`dt` with ``tau`` (N·m, the state's shape, or (n,) broadcast to a batch) held."""
        if type(tau) is np.ndarray and tau.dtype == np.float64 and tau.shape == self._shape:
            t = tau
        else:
            t = np.asarray(tau, dtype=np.float64) if not isinstance(tau, np.ndarray) else tau
            if t.shape != self._shape and t.shape != (self.n_dof,):
                raise ValueError(f"tau must have shape {self._shape} or ({self.n_dof},) (N·m), got shape "
                                 f"{t.shape}")
            t = check_array("tau", t, t.shape, "N·m")
        q1, qd1 = self._step_fn(self._q, self._qd, t)
        if not (np.isfinite(q1).all() and np.isfinite(qd1).all()):
            check_array("tau", t, t.shape, "N·m")
            raise ValueError(f"the state became non-finite after a step from q = {self._q.tolist()}, "
                             f"qd = {self._qd.tolist()} with tau = {t.tolist()}")
        self._q, self._qd = q1, qd1
        self._steps += 1
