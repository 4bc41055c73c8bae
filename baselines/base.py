"""The :class:`Controller` interface every baseline implements, and the helpers the
baselines share: per-joint gain vectors, choice and model checks, the check of every call's state and reference
(:func:`checked_errors`), the time step taken from successive calls."""

from __future__ import annotations

import math
import numbers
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
        """Joint torques τ (N·m) at time ``t`` (s) for state ``q, qd`` and reference ``(q_d, qd_d, qdd_d)``.

        The baselines check every call (:func:`checked_errors`, :class:`StepClock`): a state or reference that is
        not ``n`` finite real numbers, or a time that is not finite or goes back, raises ``ValueError`` before any
        internal state (integral, observer, adaptive weights, clock) changes, so the next good call continues as if
        the bad one had not been made."""



#: the dtype kinds of real arrays
_REAL = "fiu"
#: the one dtype the compiled fast paths of the controllers take
FLOAT64 = np.dtype(np.float64)


def plain_state(q: Any, qd: Any, ref: Any, shape: tuple[int]) -> bool:
    """Whether ``q``, ``qd`` are writable C-contiguous float64 arrays of ``shape`` and ``ref`` a tuple of three
    float64 arrays of ``shape``: the inputs a controller's compiled fast path takes as they are (any other input
    takes the general route, :func:`checked_errors`). Values are not checked."""
    if not (type(q) is np.ndarray and type(qd) is np.ndarray and type(ref) is tuple and len(ref) == 3):
        return False
    q_d, qd_d, qdd_d = ref
    return (type(q_d) is np.ndarray and type(qd_d) is np.ndarray and type(qdd_d) is np.ndarray
            and q.dtype is FLOAT64 and qd.dtype is FLOAT64 and q_d.dtype is FLOAT64 and qd_d.dtype is FLOAT64
            and qdd_d.dtype is FLOAT64 and q.shape == shape and qd.shape == shape and q_d.shape == shape
            and qd_d.shape == shape and qdd_d.shape == shape and q.flags.carray and qd.flags.carray)


def _describe(x: Any) -> str:
    """What ``x`` is, for :func:`state_error`'s message."""
    if not isinstance(x, np.ndarray):
        return f"a {type(x).__name__}"
    if x.dtype.kind not in "iuf":
        return f"an array of dtype {x.dtype}"
    return f"shape {x.shape}" if x.ndim != 1 else f"{x.tolist()}"


def state_error(owner: str, n: int, t: Any, q: Any, qd: Any, ref: Any) -> ValueError | None:
    """The error of a bad call of ``owner``'s ``compute`` (one line naming the first bad input), or ``None`` if
    ``q``, ``qd`` and the three reference vectors are all real arrays of shape ``(n,)`` with finite entries."""
    if not (isinstance(ref, tuple | list) and len(ref) == 3):
        return ValueError(f"{owner}.compute: ref must be a tuple (q_d, qd_d, qdd_d) of {n}-vectors (rad, rad/s, "
                          f"rad/s²), got {type(ref).__name__}")
    for name, x, unit in (("q", q, "rad"), ("qd", qd, "rad/s"), ("q_d", ref[0], "rad"), ("qd_d", ref[1], "rad/s"),
                          ("qdd_d", ref[2], "rad/s²")):
        fine = isinstance(x, np.ndarray) and x.dtype.kind in "iuf" and x.shape == (n,)
        if fine and np.all(np.isfinite(x)):
            continue
        what = "not finite" if fine else "not a real array of shape " + f"({n},)"
        return ValueError(f"{owner}.compute: {name} is {what} at t = {t!r}: {_describe(x)} ({unit}); the call was "
                          "refused and the controller's state is unchanged")
    return None


def checked_errors(controller: Controller, t: float, q: np.ndarray, qd: np.ndarray, ref: Ref,
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(q_d, qd_d, qdd_d, e, ed)`` with e = q_d − q (rad) and ė = qd_d − qd (rad/s), after checking that ``q``,
    ``qd`` and the reference are real ``(n,)`` arrays with finite entries (``n = controller.n_dof``); else
    ``ValueError`` (:func:`state_error`), raised before the controller touches its state.

    The check costs about one sum per call: a non-finite entry anywhere makes Σe + Σė + Σq̈_d non-finite (an
    overflow of finite entries is told apart by the elementwise check that follows); the sums run on Python floats
    (``tolist``), cheaper than numpy reductions on vectors this short."""
    shape = (controller.n_dof,)
    try:
        q_d, qd_d, qdd_d = ref
        e = q_d - q
        ed = qd_d - qd
        fine = (q.shape == shape and qd.shape == shape and q_d.shape == shape and qd_d.shape == shape
                and qdd_d.shape == shape and q.dtype.kind in _REAL and qd.dtype.kind in _REAL
                and q_d.dtype.kind in _REAL and qd_d.dtype.kind in _REAL and qdd_d.dtype.kind in _REAL
                and math.isfinite(sum(e.tolist()) + sum(ed.tolist()) + sum(qdd_d.tolist())))
    except (TypeError, ValueError, AttributeError):
        fine = False
    if not fine:
        error = state_error(type(controller).__name__, shape[0], t, q, qd, ref)
        if error is not None:
            raise error
    return q_d, qd_d, qdd_d, e, ed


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
        if type(t) is not float:
            if isinstance(t, (bool, np.bool_)) or not isinstance(t, numbers.Real):
                raise ValueError(f"t must be a finite time in s, got {type(t).__name__} {t!r}")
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
