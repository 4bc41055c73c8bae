"""The :class:`Controller` interface every baseline implements, and the helpers the
baselines share: per-joint gain vectors, choice and model checks, the time step taken from successive calls."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np
from armbench.envs.dynamics import RobotModel

#: a reference sample (q_d, qd_d, qdd_d): rad, rad/s, rad/s²
Ref = tuple[np.ndarray, np.ndarray, np.ndarray]


class Controller(ABC):
    """A joint-torque feedback law. It sees only the measured state, the reference and its own nominal model.

    :attr:`signals` names the internal signals a controller exposes as attributes after each :meth:`compute`, each
    an (n,) array: ``"s"``, its sliding variable (rad/s); ``"d_hat"``, its disturbance estimate (N·m).
    """

    #: the internal signals this controller exposes as attributes (see the class docstring)
    signals: ClassVar[tuple[str, ...]] = ()

    def reset(self) -> None:  # noqa: B027 - stateless controllers need no reset
        """Clear internal state (integrators, observers) before an episode."""

    @abstractmethod
    def compute(self, t: float, q: np.ndarray, qd: np.ndarray, ref: Ref) -> np.ndarray:
        """Joint torques τ (N·m) at time ``t`` (s) for state ``q, qd`` and reference ``(q_d, qd_d, qdd_d)``."""



def gain_vector(name: str, value: Any, n: int, unit: str, *, positive: bool = False) -> np.ndarray:
    """``value`` (a scalar, broadcast, or ``n`` per-joint values) as a read-only float64 array of shape ``(n,)``.

    Every entry must be finite and ``>= 0`` (``> 0`` when ``positive``); else ``ValueError`` saying what was
    received and what is accepted.
    """
    bound = "> 0" if positive else ">= 0"
    accepted = f"a real number or {n} per-joint real numbers {bound} ({unit})"
    if isinstance(value, (str, bytes, bool)):
        raise ValueError(f"gain {name!r} must be {accepted}; got {type(value).__name__} {value!r}")
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"gain {name!r} must be {accepted}; got {type(value).__name__} {value!r}") from None
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    elif arr.shape != (n,):
        raise ValueError(f"gain {name!r} must be {accepted}; got an array of shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"gain {name!r} must be finite ({accepted}); got {arr.tolist()}")
    if np.any(arr <= 0) if positive else np.any(arr < 0):
        raise ValueError(f"gain {name!r} must be {accepted}; got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


def check_choice(name: str, value: Any, accepted: tuple[str, ...]) -> str:
    """``value`` if it is one of ``accepted``, else ``ValueError`` listing them."""
    if not isinstance(value, str) or value not in accepted:
        raise ValueError(f"unknown {name} {value!r}; accepted: {list(accepted)}")
    return value


def check_model(model: Any) -> RobotModel:
    """``model`` if it is a :class:`RobotModel`, else ``ValueError``."""
    if not isinstance(model, RobotModel):
        raise ValueError(f"model must be a RobotModel (e.g. armbench.envs.dynamics.load_model(robot)), got "
                         f"{type(model).__name__}")
    return model


class StepClock:
    """The time step between successive controller calls: 0 on the first call after :meth:`reset`, then
    ``t_k − t_{k−1}`` (s). A time earlier than the previous call raises ``ValueError`` (call ``reset()`` between
    episodes)."""

    __slots__ = ("t_prev",)

    def __init__(self) -> None:
        self.t_prev: float | None = None

    def reset(self) -> None:
        self.t_prev = None

    def step(self, t: float) -> float:
        t = float(t)
        prev = self.t_prev
        if prev is None:
            if not math.isfinite(t):
                raise ValueError(f"t must be a finite time in s, got {t!r}")
            self.t_prev = t
            return 0.0
        dt = t - prev
        if not dt >= 0.0 or not math.isfinite(dt):
            raise ValueError(f"t = {t!r} s is earlier than the previous call's t = {prev!r} s (or not finite); "
                             "times must not decrease: call reset() before a new episode")
        self.t_prev = t
        return dt
