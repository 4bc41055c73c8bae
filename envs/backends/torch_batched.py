"""Many arms at once in torch: the seed models' generated dynamics, batched and differentiable.

The state is a pair of tensors ``q, qd`` of shape ``(B, n)``; each :meth:`TorchBatchedBackend.step` builds new
tensors (no in-place updates), so a scalar of any later state backpropagates to the torques, to the initial
state and to the parameter tensor (one parameter vector ``(P,)`` for all arms, or one per arm ``(B, P)``).
Forward dynamics: ``q̈ = M(q, p)⁻¹ (τ − h(q, q̇, p))`` by ``torch.linalg.solve`` on the batched ``M``.

Integrators as :class:`armbench.envs.backends.AnalyticBackend` (``"rk4"``, ``"semi-implicit-euler"``); the
torque is held over each step.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from armbench.envs.backends.base import Backend, BackendState, check_dt, rk4_step, semi_implicit_euler_step
from armbench.envs.dynamics.seed_model import SymbolicRobotModel

INTEGRATORS = ("rk4", "semi-implicit-euler")


class TorchBatchedBackend(Backend):
    """``n_arms`` copies of a :class:`SymbolicRobotModel` integrated together in torch.

    :param model: a seed model (``load_model(robot)``), which provides ``torch_functions()``.
    :param n_arms: batch size B.
    :param dt: physics step, s.
    :param integrator: ``"rk4"`` or ``"semi-implicit-euler"``.
    :param dtype: ``torch.float64`` (default) or ``torch.float32``.
    :param params: parameter tensor ``(P,)`` or ``(B, P)`` in the order of ``model.params.names``
        (default: the model's nominal values); it may require grad.
    """

    def __init__(
        self,
        model: SymbolicRobotModel,
        n_arms: int,
        dt: float = 1e-3,
        integrator: str = "rk4",
        dtype: torch.dtype = torch.float64,
        params: Any = None,
    ):
        if not isinstance(model, SymbolicRobotModel):
            raise ValueError(f"model must be a SymbolicRobotModel (a seed model from load_model(robot)), got "
                             f"{type(model).__name__}")
        if integrator not in INTEGRATORS:
            raise ValueError(f"unknown integrator {integrator!r}; accepted: {list(INTEGRATORS)}")
        if dtype not in (torch.float64, torch.float32):
            raise ValueError(f"dtype must be torch.float64 or torch.float32, got {dtype!r}")
        if isinstance(n_arms, bool) or not isinstance(n_arms, (int, np.integer)) or n_arms < 1:
            raise ValueError(f"n_arms must be a positive integer, got {n_arms!r}")
        self.model = model
        self.n_arms = int(n_arms)
        self.n_dof = int(model.n_dof)
        self.dt = check_dt(dt)
        self.integrator = integrator
        self.dtype = dtype
        self._mass, self._bias = model.torch_functions()
        self._shape = (self.n_arms, self.n_dof)
        self.set_params(params)
        self._step_fn = self._rk4 if integrator == "rk4" else self._euler
        zeros = torch.zeros(self._shape, dtype=dtype)
        self.reset(zeros, zeros)

    # -- inputs ----------------------------------------------------------------------------------------------
    def _tensor(self, name: str, value: Any, shapes: tuple[tuple[int, ...], ...], unit: str) -> torch.Tensor:
        if isinstance(value, torch.Tensor):
            t = value if value.dtype == self.dtype else value.to(self.dtype)
        else:
            try:
                t = torch.as_tensor(np.asarray(value, dtype=np.float64), dtype=self.dtype)
            except (TypeError, ValueError):
                raise ValueError(f"{name} must be a tensor or array of shape {' or '.join(map(str, shapes))} "
                                 f"({unit}), got {type(value).__name__}") from None
        if tuple(t.shape) not in shapes:
            raise ValueError(f"{name} must have shape {' or '.join(map(str, shapes))} ({unit}), "
                             f"got shape {tuple(t.shape)}")
        if not bool(torch.isfinite(t.detach()).all()):
            raise ValueError(f"{name} must be finite, got non-finite entries")
        return t

    def set_params(self, params: Any = None) -> None:
        """Parameter tensor ``(P,)`` or ``(B, P)`` (``None``: the model's nominal parameters)."""
        p_dim = len(self.model.params)
        if params is None:
            params = torch.as_tensor(self.model.params.array.copy(), dtype=self.dtype)
        self.params = self._tensor("params", params, ((p_dim,), (self.n_arms, p_dim)),
                                   f"model parameters {list(self.model.params.names)}")

    # -- Backend ---------------------------------------------------------------------------------------------
    def reset(self, q: Any, qd: Any = None) -> None:
        """q (rad) and q̇ (rad/s, default 0) of shape (B, n) (or (n,), broadcast to all arms)."""
        shapes = (self._shape, (self.n_dof,))
        q = self._tensor("q", q, shapes, "rad")
        qd = torch.zeros(self._shape, dtype=self.dtype) if qd is None else self._tensor("qd", qd, shapes, "rad/s")
        self._q = q.expand(self._shape).clone()
        self._qd = qd.expand(self._shape).clone()
        self._steps = 0

    @property
    def q(self) -> torch.Tensor:
        """Current joint positions (B, n), rad (part of the autograd graph)."""
        return self._q

    @property
    def qd(self) -> torch.Tensor:
        """Current joint speeds (B, n), rad/s (part of the autograd graph)."""
        return self._qd

    def state(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Copies (``clone``, still differentiable) of q (rad) and q̇ (rad/s), shape (B, n)."""
        return self._q.clone(), self._qd.clone()

    def get_state(self) -> BackendState:
        """A detached snapshot of q, q̇ and the step count."""
        return BackendState(self._q.detach().clone(), self._qd.detach().clone(), self._steps, "torch")

    def set_state(self, s: BackendState) -> None:
        s = self._check_snapshot(s)
        if s.extra != "torch":
            raise ValueError("set_state expects a snapshot taken by TorchBatchedBackend.get_state()")
        self._q = self._tensor("q", s.q, (self._shape,), "rad").clone()
        self._qd = self._tensor("qd", s.qd, (self._shape,), "rad/s").clone()
        self._steps = int(s.steps)

    def forward_dynamics(self, q: torch.Tensor, qd: torch.Tensor, tau: torch.Tensor) -> torch.Tensor:
        """q̈ = M⁻¹ (τ − h), rad/s², shape (B, n)."""
        p = self.params
        m = self._mass(q, p)
        rhs = tau - self._bias(q, qd, p)
        return torch.linalg.solve(m, rhs.unsqueeze(-1)).squeeze(-1)

    def _euler(self, q, qd, tau):
        return semi_implicit_euler_step(self.forward_dynamics, q, qd, tau, self.dt)

    def _rk4(self, q, qd, tau):
        return rk4_step(self.forward_dynamics, q, qd, tau, self.dt)

    def step(self, tau: Any, check: bool = True) -> tuple[torch.Tensor, torch.Tensor]:
        """One step of :attr:`dt` with ``tau`` (N·m, (B, n) or (n,)) held; returns the new ``(q, qd)``.

        :param check: validate ``tau`` (shape, finite); ``False`` skips the finite check (a host sync).
        """
        if check or not isinstance(tau, torch.Tensor):
            tau = self._tensor("tau", tau, (self._shape, (self.n_dof,)), "N·m")
        self._q, self._qd = self._step_fn(self._q, self._qd, tau)
        self._steps += 1
        return self._q, self._qd

    def rollout(self, taus: Any) -> tuple[torch.Tensor, torch.Tensor]:
        """Step through a torque sequence ``(T, B, n)``; returns the trajectories ``(T, B, n)`` of q and q̇."""
        taus = self._tensor("taus", taus, (tuple(np.shape(taus)),), "N·m") if not isinstance(
            taus, torch.Tensor) else taus
        if taus.ndim != 3 or tuple(taus.shape[1:]) != self._shape:
            raise ValueError(f"taus must have shape (T, {self.n_arms}, {self.n_dof}) (N·m), got "
                             f"{tuple(taus.shape)}")
        qs, qds = [], []
        for k in range(taus.shape[0]):
            q, qd = self.step(taus[k])
            qs.append(q)
            qds.append(qd)
        return torch.stack(qs), torch.stack(qds)
