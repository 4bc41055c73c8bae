"""The :class:`Backend` interface every simulator implements, and the input checks they share.

A backend integrates the joint-space equation of motion of one arm (or a batch of arms) with a joint torque
held constant over each physics step of ``dt`` seconds. Conventions as in :mod:`armbench.envs.dynamics.base`:
SI units and radians, joint order 1…n.
"""

from __future__ import annotations

import dataclasses
import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any

import numpy as np


@dataclasses.dataclass(frozen=True)
class BackendState:
    """A snapshot taken by :meth:`Backend.get_state`: joint positions (rad), speeds (rad/s), the number of
    physics steps taken since :meth:`Backend.reset` and any backend-specific extra data."""

    q: Any
    qd: Any
    steps: int
    extra: Any = None


def check_dt(dt: float) -> float:
    """``dt`` as a float; it must be finite and positive (seconds)."""
    try:
        value = float(dt)
    except (TypeError, ValueError):
        raise ValueError(f"dt must be a positive number of seconds, got {dt!r}") from None
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f"dt must be a positive finite number of seconds, got {dt!r}")
    return value


def check_array(name: str, value: Any, shape: tuple[int, ...], unit: str = "") -> np.ndarray:
    """``value`` as a float64 array of exactly ``shape`` with finite entries, else a ``ValueError`` that says
    what was received and what is accepted. Returns a fresh copy."""
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be an array of real numbers of shape {shape}{unit and f' ({unit})'}, "
            f"got {type(value).__name__}: {value!r}"
        ) from None
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}{unit and f' ({unit})'}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[:5].tolist()
        raise ValueError(f"{name} must be finite; non-finite entries at {bad}: {arr[~np.isfinite(arr)][:5]}")
    return arr


def semi_implicit_euler_step(f: Callable, q: Any, qd: Any, tau: Any, h: float) -> tuple[Any, Any]:
    """One semi-implicit Euler step of q̈ = f(q, q̇, τ) over ``h`` s (numpy arrays or torch tensors alike)."""
    qd1 = qd + h * f(q, qd, tau)
    return q + h * qd1, qd1


def rk4_step(f: Callable, q: Any, qd: Any, tau: Any, h: float) -> tuple[Any, Any]:
    """One classical Runge–Kutta step of q̈ = f(q, q̇, τ) with τ held over ``h`` s (numpy arrays or torch tensors)."""
    a1 = f(q, qd, tau)
    v2 = qd + 0.5 * h * a1
    a2 = f(q + 0.5 * h * qd, v2, tau)
    v3 = qd + 0.5 * h * a2
    a3 = f(q + 0.5 * h * v2, v3, tau)
    v4 = qd + h * a3
    a4 = f(q + h * v3, v4, tau)
    q1 = q + (h / 6.0) * (qd + 2.0 * v2 + 2.0 * v3 + v4)
    qd1 = qd + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return q1, qd1


class Backend(ABC):
    """One simulated arm (or batch of arms): reset it, step it with a held joint torque, read its state.

    Subclasses set :attr:`n_dof` and :attr:`dt` and keep a step counter, so :attr:`time` is exactly
    ``steps * dt`` (no accumulated rounding).
    """

    #: number of joints
    n_dof: int
    #: physics step, s
    dt: float
    _steps: int = 0

    @property
    def time(self) -> float:
        """Simulated time since the last :meth:`reset`, s."""
        return self._steps * self.dt

    @property
    def steps(self) -> int:
        """Physics steps taken since the last :meth:`reset`."""
        return self._steps

    @abstractmethod
    def reset(self, q: Any, qd: Any = None) -> None:
        """Put the arm at joint positions ``q`` (rad) with speeds ``qd`` (rad/s, default zero); time restarts."""

    @abstractmethod
    def step(self, tau: Any) -> Any:
        """Advance one physics step of :attr:`dt` with the joint torque ``tau`` (N·m) held constant."""

    @abstractmethod
    def state(self) -> tuple[Any, Any]:
        """Copies of the joint positions (rad) and speeds (rad/s)."""

    def step_state(self, tau: Any) -> tuple[Any, Any]:
        """:meth:`step`, then :meth:`state`: the new joint positions (rad) and speeds (rad/s), in one call."""
        self.step(tau)
        return self.state()

    @abstractmethod
    def get_state(self) -> BackendState:
        """A snapshot from which :meth:`set_state` restores the simulation exactly (bit for bit)."""

    @abstractmethod
    def set_state(self, s: BackendState) -> None:
        """Restore a snapshot taken by :meth:`get_state` of this backend."""

    def close(self) -> None:  # noqa: B027 - optional hook, deliberately not abstract
        """Release external resources (no-op unless the backend holds some)."""

    def __enter__(self) -> Backend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _check_snapshot(self, s: Any) -> BackendState:
        if not isinstance(s, BackendState):
            raise ValueError(
                f"set_state expects a BackendState from {type(self).__name__}.get_state(), got {type(s).__name__}"
            )
        return s
